"""Outdoor timelapses: a static RealSense camera watching curved objects through a sunny day.

The sun follows the real sun path (:mod:`lightest.solar`) of a place and date; it is a point
light so far away (10 km) that its rays are parallel to 1e-5, which lets the ordinary
:class:`~lightest.synth.render.Renderer` cast its attached and cast shadows exactly. The sky
is an ambient term whose share ``f = L_a / L_d`` grows as the sun sinks (after the CIE clear
sky curve the paper quotes: 0.2 overhead, 0.5 at 20 degrees), and the auto-exposure wanders
strongly from frame to frame; passing clouds weaken the sun in some frames. Objects:
spheres, upright cylinders, boxes and a bumpy "statue" (a body sphere studded with smaller
spheres, so its surface has bumps and creases) on the base scene's table or on grass, gravel
or asphalt. :func:`varied_outdoor` draws a day per seed: any latitude, season and camera
heading (the heading is drawn from the seed for every config).

``outdoor.json`` beside ``truth.json`` gives the place, the date, north and up in the color
camera frame and, per frame, the UTC time and the unit vector towards the sun; sunlit pixels
per frame are the light's visibility in ``masks.npz`` (shadow = cast + attached).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from datetime import UTC, date, datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lightest.atomic import atomic_path
from lightest.solar import day_samples, enu_basis, solar_position, sun_vector, unix_time
from lightest.synth.config import SceneConfig
from lightest.synth.layout import SceneLight
from lightest.synth.scene import generate_scene as generate_base
from lightest.synth.shapes import Occluder
from lightest.synth.textures import PlaneMaterial
from lightest.synth.timeline import FrameState, LightState, Segment
from lightest.synth.writer import write_synth

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.synth.scene import Scene

    Array = npt.NDArray[np.float64]

OUTDOOR_FILE = "outdoor.json"
#: Distance (m) of the sun stand-in from the plane centre.
SUN_DISTANCE_M = 1.0e4
#: Sunlight and skylight colors (linear RGB, green 1).
SUN_COLOR = (1.0, 0.96, 0.88)
SKY_COLOR = (0.8, 0.9, 1.15)
#: Outdoor grounds (``OutdoorConfig.ground``): texture, linear albedo, tile (m), contrast.
GROUNDS: dict[str, PlaneMaterial] = {
    "grass": PlaneMaterial("grass", (0.22, 0.34, 0.12), 0.4, 0.45),
    "gravel": PlaneMaterial("gravel", (0.42, 0.40, 0.37), 0.3, 0.4),
    "asphalt": PlaneMaterial("gravel", (0.17, 0.17, 0.18), 0.25, 0.25),
}


@dataclass(frozen=True, kw_only=True)
class OutdoorConfig:
    """A day's timelapse; ``hours``: local mean solar time of the first and last frame."""

    scale: float = 1.0
    latitude: float = 47.65
    longitude: float = -122.31
    day: date = date(2024, 6, 21)
    hours: tuple[float, float] = (7.5, 16.5)
    frames: int = 37
    spheres: int = 2
    cylinders: int = 2
    boxes: int = 0
    #: Bumps on the statue's body sphere.
    bumps: int = 9
    #: Auto-exposure wander: gain = exp(u), |u| <= exposure_jitter, on top of the metering.
    exposure_jitter: float = 0.8
    #: The recording's clock runs this far ahead of UTC (s): what the sun path corrects.
    clock_offset_s: float = 5400.0
    #: Share of the frames under a passing cloud, where the sun keeps ``cloud_sun`` of its
    #: irradiance (drawn per frame) and the sky is no brighter.
    cloudy: float = 0.0
    cloud_sun: tuple[float, float] = (0.3, 0.7)
    #: A key of :data:`GROUNDS`, or None for the base scene's patched table.
    ground: str | None = None

    def __post_init__(self) -> None:
        if self.frames < 1:
            msg = "frames must be >= 1"
            raise ValueError(msg)
        if not 0 <= self.hours[0] < self.hours[1] <= 24:
            msg = "hours must be 0 <= first < last <= 24"
            raise ValueError(msg)
        if self.ground is not None and self.ground not in GROUNDS:
            msg = f"unknown ground {self.ground!r} (choose from {', '.join(GROUNDS)})"
            raise ValueError(msg)

    def base(self) -> SceneConfig:
        """The camera, table and sensor part of the scene, drawn as :mod:`scene` does."""
        return SceneConfig(
            scale=self.scale,
            occluders=0,
            lights=1,
            reference_frames=0,
            static_frames=self.frames,
            move_frames=0,
            switch_frames=0,
            dim_frames=0,
            pitch_deg=(40.0, 55.0),
            plane_distance_m=(1.1, 1.3),
        )

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["day"] = self.day.isoformat()
        return data


#: ``lightest synth --preset outdoor``.
OUTDOOR_PRESET = OutdoorConfig()
#: Lowest sun elevation (degrees) of a :func:`varied_outdoor` frame: lower, the whole scene
#: is in the objects' long shadows.
MIN_ELEVATION_DEG = 12.0


def varied_outdoor(seed: int, *, frames: int = 37, scale: float = 1.0) -> OutdoorConfig:
    """A day drawn from ``seed``: latitude in [-55, 60], any day of 2024, the hours with the
    sun above :data:`MIN_ELEVATION_DEG` (a 4-10 h stretch of them), a ground, object counts
    and clouds; days whose sun stays low are drawn again."""
    rng = np.random.default_rng([seed, 8])
    while True:
        latitude = float(rng.uniform(-55.0, 60.0))
        longitude = float(rng.uniform(-180.0, 180.0))
        day = date(2024, 1, 1) + timedelta(days=int(rng.integers(0, 366)))
        midnight = datetime(day.year, day.month, day.day, tzinfo=UTC)
        jd = day_samples(midnight, longitude, step_s=600.0)
        hours = np.arange(len(jd)) / 6.0
        up = hours[solar_position(jd, latitude, longitude).elevation >= MIN_ELEVATION_DEG]
        if len(up) and up[-1] - up[0] >= 4.0:
            break
    span = float(rng.uniform(4.0, min(10.0, up[-1] - up[0])))
    first = float(rng.uniform(up[0], up[-1] - span))
    return OutdoorConfig(
        scale=scale,
        latitude=latitude,
        longitude=longitude,
        day=day,
        hours=(first, first + span),
        frames=frames,
        spheres=int(rng.integers(0, 3)),
        cylinders=int(rng.integers(0, 3)),
        boxes=int(rng.integers(0, 3)),
        bumps=int(rng.integers(5, 13)),
        cloudy=float(rng.choice([0.0, 0.2, 0.4])),
        ground=str(rng.choice(list(GROUNDS))),
    )


@dataclass(frozen=True)
class Outdoor:
    """A rendered-to-be outdoor scene: the synth :class:`Scene` and the sun's truth.

    ``enu``: (3, 3) columns east, north, up in the color camera frame. ``times``: (F,) UTC
    Unix seconds; ``sun``: (F, 3) unit vectors towards the sun in the color camera frame.
    """

    config: OutdoorConfig
    scene: Scene
    enu: Array
    times: Array
    sun: Array
    elevation: Array
    azimuth: Array

    def to_dict(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "latitude": self.config.latitude,
            "longitude": self.config.longitude,
            "date": self.config.day.isoformat(),
            "north": self.enu[:, 1].tolist(),
            "up": self.enu[:, 2].tolist(),
            "clock_offset_s": self.config.clock_offset_s,
            "frames": [
                {
                    "frame": i,
                    "time_utc": datetime.fromtimestamp(t, UTC).isoformat(),
                    "unix_time": float(t),
                    "sun_direction": self.sun[i].tolist(),
                    "elevation_deg": float(self.elevation[i]),
                    "azimuth_deg": float(self.azimuth[i]),
                }
                for i, t in enumerate(self.times)
            ],
        }


def sky_ratio(elevation: npt.ArrayLike) -> Array:
    """Sky-to-sun illuminance ratio ``f`` at sun ``elevation`` (degrees), CIE clear sky-like."""
    s = np.sin(np.radians(np.clip(np.asarray(elevation, dtype=np.float64), 1.0, 90.0)))
    return 0.2 + 0.3 * (1.0 - s) / (1.0 - math.sin(math.radians(20.0)))


def generate_outdoor(config: OutdoorConfig, seed: int) -> Outdoor:
    """Draw an outdoor scene: base cameras and ground from ``seed``, objects, sun path."""
    rng = np.random.default_rng([seed, 6])
    base = generate_base(config.base(), seed)
    plane = base.plane
    up = plane.normal
    # North: a random direction along the ground.
    heading = rng.uniform(0, 2 * math.pi)
    north = math.cos(heading) * plane.axes[0] + math.sin(heading) * plane.axes[1]
    enu = enu_basis(north, up)
    jd0 = day_samples(datetime(config.day.year, config.day.month, config.day.day), config.longitude)
    hours = np.linspace(*config.hours, config.frames)
    jd = jd0[0] + hours / 24.0
    position = solar_position(jd, config.latitude, config.longitude)
    sun = sun_vector(position.elevation, position.azimuth) @ enu.T
    occluders = _objects(config, base, rng)
    times = unix_time(jd)
    # Its own stream, so clouds leave the rest of a seed's scene as it was.
    clouds = np.random.default_rng([seed, 7])
    under = clouds.random(config.frames) < config.cloudy
    share = np.where(under, clouds.uniform(*config.cloud_sun, config.frames), 1.0)
    frames = _timeline(config, base, sun, position.elevation, share, times, rng)
    light = SceneLight(0, plane.centre + SUN_DISTANCE_M * sun[0], 1.0, 1.0, SUN_COLOR, None)
    material = base.material if config.ground is None else GROUNDS[config.ground]
    scene = dataclasses.replace(
        base,
        material=material,
        occluders=occluders,
        lights=(light,),
        frames=frames,
        segments=(Segment("reference", 0, 0), Segment("static", 0, config.frames)),
    )
    return Outdoor(config, scene, enu, times, sun, position.elevation, position.azimuth)


def _objects(config: OutdoorConfig, base: Scene, rng: np.random.Generator) -> tuple[Occluder, ...]:
    """The statue in the middle, spheres, cylinders and boxes on a ring around it."""
    plane = base.plane
    up = plane.normal
    rotation = np.stack([plane.axes[0], plane.axes[1], up], axis=1)
    body = 0.14
    centre = plane.point(np.zeros((1, 2)))[0] + up * (body + 0.02)
    grey = np.array([0.55, 0.52, 0.48])
    objects = [Occluder("sphere", centre, rotation, np.full(3, 2 * body), grey)]
    # Bumps: spheres centred on the body surface, over its upper hemisphere (Fibonacci spiral).
    k = np.arange(config.bumps) + 0.5
    z = 1.0 - k / config.bumps * 1.2
    ring = np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
    phi = k * math.pi * (3.0 - math.sqrt(5.0)) + rng.uniform(0, 2 * math.pi)
    local = np.stack([ring * np.cos(phi), ring * np.sin(phi), z], axis=1)
    for direction, size in zip(local, rng.uniform(0.05, 0.08, config.bumps), strict=True):
        position = centre + body * (rotation @ direction)
        objects.append(Occluder("sphere", position, rotation, np.full(3, size), grey))
    count = config.spheres + config.cylinders + config.boxes
    angles = rng.uniform(0, 2 * math.pi) + 2 * math.pi * np.arange(count) / max(count, 1)
    for i, angle in enumerate(angles):
        uv = 0.36 * np.array([math.cos(angle), 0.75 * math.sin(angle)])
        foot = plane.point(uv[None])[0]
        albedo = rng.uniform(0.3, 0.7, 3)
        if i < config.spheres:
            d = rng.uniform(0.16, 0.22)
            objects.append(Occluder("sphere", foot + up * d / 2, rotation, np.full(3, d), albedo))
        elif i < config.spheres + config.cylinders:
            d, height = rng.uniform(0.10, 0.14), rng.uniform(0.2, 0.3)
            size = np.array([d, d, height])
            objects.append(Occluder("cylinder", foot + up * height / 2, rotation, size, albedo))
        else:
            size = np.append(rng.uniform(0.08, 0.16, 2), rng.uniform(0.1, 0.25))
            objects.append(Occluder("box", foot + up * size[2] / 2, rotation, size, albedo))
    return tuple(objects)


def _timeline(
    config: OutdoorConfig,
    base: Scene,
    sun: Array,
    elevation: Array,
    share: Array,
    times: Array,
    rng: np.random.Generator,
) -> tuple[FrameState, ...]:
    """Per frame: sun irradiance on the ground (``share`` of it through clouds), sky ambient,
    a metered and jittered exposure."""
    centre = base.plane.centre
    frames = []
    for i, direction in enumerate(sun):
        # Unit direct normal irradiance: the ground gets sin(elevation), the sky f of it.
        ground = max(math.sin(math.radians(elevation[i])), 0.0) * float(share[i])
        ambient = float(sky_ratio(elevation[i]))
        metered = 0.45 / (ground + ambient)
        gain = math.exp(rng.uniform(-1.0, 1.0) * config.exposure_jitter)
        stamp = float(times[i] + config.clock_offset_s)
        sunlight = LightState(
            0,
            tuple((centre + SUN_DISTANCE_M * direction).tolist()),
            ground,
            SUN_COLOR,
            None,
            bool(elevation[i] > 0),
        )
        frames.append(
            FrameState(
                index=i,
                segment="static",
                timestamp=stamp,
                depth_timestamp=stamp + 0.004,
                exposure=metered * gain,
                ambient=ambient,
                ambient_color=SKY_COLOR,
                lights=(sunlight,),
            )
        )
    return tuple(frames)


def write_outdoor(
    out_dir: str | Path, outdoor: Outdoor, *, fmt: str = "db3", progress: bool = True
) -> Path:
    """Write the recording, ``truth.json``, ``masks.npz`` and ``outdoor.json``; returns the
    recording's path. ``outdoor.json`` goes last, so it exists only beside a complete set."""
    out_dir = Path(out_dir)
    (out_dir / OUTDOOR_FILE).unlink(missing_ok=True)
    path = write_synth(out_dir, outdoor.scene, fmt=fmt, progress=progress)
    with atomic_path(out_dir / OUTDOOR_FILE) as tmp:
        tmp.write_text(json.dumps(outdoor.to_dict(), indent=1) + "\n", encoding="utf-8")
    return path


def load_outdoor(directory: str | Path) -> dict[str, Any]:
    """The ``outdoor.json`` of a folder written by :func:`write_outdoor`."""
    return json.loads((Path(directory) / OUTDOOR_FILE).read_text(encoding="utf-8"))
