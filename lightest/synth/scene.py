"""Random R200-like scenes: camera pair, textured table, occluders, lights and a timeline.

All randomness of a recording except the per-frame sensor noise is drawn here, from one
``numpy.random.Generator``, so a :class:`Scene` *is* the ground truth; :mod:`render` only
evaluates it. Units: metres, seconds, kelvin; positions in the color camera's optical frame.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lightest.color import cct_to_rgb
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.synth.shapes import KINDS, Occluder, ScenePlane
from lightest.synth.textures import TEXTURES, Patch, PlaneMaterial

if TYPE_CHECKING:
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Timeline segments, in recording order.
SEGMENTS = ("reference", "static", "move", "switch", "dim")

#: Depth units of the R200 (uint16 millimetres).
DEPTH_UNITS = 0.001

_Range = tuple[float, float]


@dataclass(frozen=True, kw_only=True)
class SceneConfig:
    """Everything a scene is drawn from; ranges are sampled uniformly."""

    #: Shrinks both cameras (tests); 1 gives 640x480 color and 480x360 depth.
    scale: float = 1.0
    color_size: tuple[int, int] = (640, 480)
    depth_size: tuple[int, int] = (480, 360)
    color_focal_px: _Range = (580.0, 620.0)
    #: Shorter focal length: the depth camera's wider field of view covers the color view.
    depth_focal_px: _Range = (360.0, 380.0)
    #: Depth-to-color translation along x (m), as the R200's imager spacing.
    baseline_m: _Range = (0.05, 0.06)
    #: Depth-to-color rotation, largest angle about each axis (degrees).
    misalignment_deg: float = 0.4

    #: Distance (m) from the color camera to the plane centre along its optical axis.
    plane_distance_m: _Range = (0.8, 1.6)
    #: Angle of the optical axis below the plane's horizon (degrees).
    pitch_deg: _Range = (35.0, 60.0)
    roll_deg: float = 4.0
    plane_size_m: tuple[float, float] = (2.0, 1.6)

    occluders: int = 3
    occluder_kinds: tuple[str, ...] = KINDS
    occluder_size_m: _Range = (0.05, 0.30)

    lights: int = 2
    #: Distance (m) of each light from the plane centre.
    light_distance_m: _Range = (1.2, 3.0)
    #: Angle of the light above the plane as seen from the plane centre (degrees).
    light_elevation_deg: _Range = (45.0, 80.0)
    #: Smallest azimuth difference between two lights (degrees), so their shadows differ.
    light_separation_deg: float = 50.0
    #: Tinted lights take a color temperature in ``cct_k``; otherwise they are white.
    tint: bool = True
    cct_k: _Range = (2700.0, 6500.0)
    #: Share of the ambient in the total irradiance at the plane centre.
    ambient: _Range = (0.15, 0.35)
    #: Mix of the ambient color towards a bluish sky (0 white, 1 an 8000-10000 K sky).
    ambient_tint: float = 0.4

    reference_frames: int = 10
    static_frames: int = 30
    move_frames: int = 30
    switch_frames: int = 15
    dim_frames: int = 15
    #: Amplitudes of the moving light's loop: azimuth and elevation (degrees).
    move_azimuth_deg: float = 50.0
    move_elevation_deg: float = 12.0
    #: Speed (m/s) of the moving light along a level arc about the plane centre, steadily
    #: away from its home for the whole segment (it is back home in the next one: a jump);
    #: None moves it around the loop above instead.
    move_speed_mps: float | None = None
    #: Lowest intensity factor of the dimmed light.
    dim_floor: float = 0.3

    fps: float = 30.0
    start_time_s: float = 0.0
    #: Depth timestamps lag color by this much (s), plus ``depth_jitter_s`` per frame.
    depth_delay_s: _Range = (0.002, 0.008)
    depth_jitter_s: float = 0.0005

    #: Base linear exposure; the auto-exposure gain multiplies it.
    exposure: float = 0.75
    #: Strength of the auto-exposure wander: gain = exp(jitter * w), |w| <= 1 (0: fixed).
    exposure_jitter: float = 0.25
    #: Sensor noise of the color camera, sigma in 8-bit sRGB levels.
    color_noise: float = 1.5
    #: Linear radiance seen where no surface is (beyond the table).
    background: float = 0.03

    #: Depth noise sigma = ``depth_noise * z**2`` (m).
    depth_noise: float = 0.003
    #: Share of depth pixels dropped at random per frame.
    depth_dropout: float = 0.01
    #: Mean number of hole blobs per depth frame.
    depth_blobs: float = 3.0
    #: Depth is invalid where the view ray meets the surface more obliquely than this.
    depth_grazing_deg: float = 78.0
    depth_range_m: _Range = (0.4, 4.0)
    #: Chance per frame that a pixel at a depth discontinuity takes an in-between depth.
    flying_pixels: float = 0.5
    #: Left-right IR imager spacing (m): points the right imager cannot see get no depth.
    ir_baseline_m: float = 0.07

    def __post_init__(self) -> None:
        checks = {
            "scale must be > 0": self.scale > 0,
            "lights must be 1-8": 1 <= self.lights <= 8,
            "occluders must be 0-8": 0 <= self.occluders <= 8,
            "reference_frames must be >= 0": self.reference_frames >= 0,
            "segment lengths must be >= 0": min(
                self.static_frames, self.move_frames, self.switch_frames, self.dim_frames
            )
            >= 0,
            "the recording needs at least one frame": self.frame_count > 0,
            "exposure_jitter must be >= 0": self.exposure_jitter >= 0,
            "dim_floor must be in [0, 1]": 0 <= self.dim_floor <= 1,
            "fps must be > 0": self.fps > 0,
            "move_speed_mps must be > 0": self.move_speed_mps is None or self.move_speed_mps > 0,
        }
        for message, ok in checks.items():
            if not ok:
                raise ValueError(message)
        unknown = set(self.occluder_kinds) - set(KINDS)
        if unknown or not self.occluder_kinds:
            msg = f"occluder kinds must be among {', '.join(KINDS)}"
            raise ValueError(msg)

    @property
    def segment_lengths(self) -> dict[str, int]:
        return {
            "reference": self.reference_frames,
            "static": self.static_frames,
            "move": self.move_frames,
            "switch": self.switch_frames,
            "dim": self.dim_frames,
        }

    @property
    def frame_count(self) -> int:
        return sum(self.segment_lengths.values())

    def replace(self, **changes: Any) -> SceneConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: Named configurations of ``lightest synth --preset``.
PRESETS: dict[str, SceneConfig] = {
    # The embedded recordings/default: short enough to ship, every segment present.
    "default": SceneConfig(
        reference_frames=6, static_frames=6, move_frames=8, switch_frames=6, dim_frames=6
    ),
    # A longer recording with three tinted lights and five occluders.
    "demo": SceneConfig(lights=3, occluders=5),
    # One white light, one box, fixed exposure: the easiest case for an estimator.
    "easy": SceneConfig(
        lights=1, occluders=1, occluder_kinds=("box",), tint=False, exposure_jitter=0.0
    ),
}


@dataclass(frozen=True, eq=False)
class SceneLight:
    """A point light of a synthetic scene, as the truth has it: its fixed color and its
    home position (the estimated light is :class:`lightest.solve.Light`).

    ``power``: radiant intensity (irradiance × m²) such that, at ``position``, its
    unshadowed irradiance at the plane centre is ``intensity``.
    """

    id: int
    position: Array
    intensity: float
    power: float
    color: tuple[float, float, float]
    cct_k: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "position": np.asarray(self.position).tolist(),
            "intensity": self.intensity,
            "power": self.power,
            "color": list(self.color),
            "cct_k": self.cct_k,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SceneLight:
        return cls(
            int(data["id"]),
            np.asarray(data["position"], dtype=np.float64),
            float(data["intensity"]),
            float(data["power"]),
            tuple(data["color"]),
            data["cct_k"],
        )


@dataclass(frozen=True)
class LightState:
    """One light in one frame; ``intensity`` is its irradiance at the plane centre (0 if off)."""

    id: int
    position: tuple[float, float, float]
    intensity: float
    color: tuple[float, float, float]
    cct_k: float | None
    on: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "position": list(self.position),
            "intensity": self.intensity,
            "color": list(self.color),
            "cct_k": self.cct_k,
            "on": self.on,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LightState:
        return cls(
            int(data["id"]),
            tuple(data["position"]),
            float(data["intensity"]),
            tuple(data["color"]),
            data["cct_k"],
            bool(data["on"]),
        )


@dataclass(frozen=True)
class FrameState:
    """The lighting and camera state of one frame.

    Irradiance of a surface point p: ``E(p) = ambient * ambient_color + sum over ON lights
    of intensity * color * g(p) * O(p)`` with ``g`` the cosine / r² falloff normalized to 1 at
    the plane centre and ``O`` binary visibility. ``exposure``: linear multiplier from
    albedo × E to the sensor value encoded as sRGB.
    """

    index: int
    segment: str
    timestamp: float
    depth_timestamp: float
    exposure: float
    ambient: float
    ambient_color: tuple[float, float, float]
    lights: tuple[LightState, ...]

    @property
    def is_reference(self) -> bool:
        return self.segment == "reference"

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "segment": self.segment,
            "timestamp": self.timestamp,
            "depth_timestamp": self.depth_timestamp,
            "exposure": self.exposure,
            "ambient": self.ambient,
            "ambient_color": list(self.ambient_color),
            "lights": [light.to_dict() for light in self.lights],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FrameState:
        return cls(
            int(data["index"]),
            data["segment"],
            float(data["timestamp"]),
            float(data["depth_timestamp"]),
            float(data["exposure"]),
            float(data["ambient"]),
            tuple(data["ambient_color"]),
            tuple(LightState.from_dict(light) for light in data["lights"]),
        )


@dataclass(frozen=True)
class Segment:
    """Frames ``[start, stop)`` of one kind; ``light``: the light it moves, switches or dims."""

    name: str
    start: int
    stop: int
    light: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "start": self.start, "stop": self.stop, "light": self.light}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Segment:
        return cls(data["name"], int(data["start"]), int(data["stop"]), data.get("light"))


@dataclass(frozen=True, eq=False)
class Scene:
    """A complete synthetic recording before rendering: the ground truth."""

    config: SceneConfig
    color: Intrinsics
    depth: Intrinsics
    depth_to_color: Extrinsics
    plane: ScenePlane
    material: PlaneMaterial
    occluders: tuple[Occluder, ...]
    lights: tuple[SceneLight, ...]
    frames: tuple[FrameState, ...]
    segments: tuple[Segment, ...]
    #: Seeds the per-frame sensor noise of :func:`lightest.synth.render.render`.
    noise_seed: int
    seed: int | None = None
    depth_units: float = DEPTH_UNITS
    device: dict[str, Any] = field(default_factory=dict)

    @property
    def reference_frames(self) -> tuple[int, int]:
        """``[start, stop)`` of the reference (shadowless, E = 1) frames."""
        segment = next(s for s in self.segments if s.name == "reference")
        return segment.start, segment.stop


def generate_scene(config: SceneConfig, rng: np.random.Generator | int) -> Scene:
    """Draw a scene. ``rng``: a generator, or an int seed (then recorded in the truth)."""
    seed = int(rng) if isinstance(rng, int | np.integer) else None
    rng = np.random.default_rng(rng)
    color, depth, depth_to_color = _cameras(config, rng)
    plane = _plane(config, rng)
    material = _material(config, rng)
    occluders = _occluders(config, plane, color, rng)
    lights, ambient, ambient_color = _lights(config, plane, rng)
    segments = _segments(config)
    frames = _timeline(config, plane, lights, ambient, ambient_color, segments, rng)
    return Scene(
        config=config,
        color=color,
        depth=depth,
        depth_to_color=depth_to_color,
        plane=plane,
        material=material,
        occluders=occluders,
        lights=lights,
        frames=frames,
        segments=segments,
        noise_seed=int(rng.integers(2**63)),
        seed=seed,
        # librealsense's camera_info keys, which its recordings store as device info.
        device={
            "Name": "Intel RealSense R200",
            "Serial Number": "lightest-synth",
            "Product Line": "R200",
        },
    )


def _cameras(
    config: SceneConfig, rng: np.random.Generator
) -> tuple[Intrinsics, Intrinsics, Extrinsics]:
    def camera(size: tuple[int, int], focal: _Range) -> Intrinsics:
        w, h = size
        f = rng.uniform(*focal)
        full = Intrinsics(
            width=w,
            height=h,
            fx=f,
            fy=f * rng.uniform(0.998, 1.002),
            cx=(w - 1) / 2 + rng.uniform(-4, 4),
            cy=(h - 1) / 2 + rng.uniform(-4, 4),
        )
        return full if config.scale == 1 else full.scaled(config.scale)

    color = camera(config.color_size, config.color_focal_px)
    depth = camera(config.depth_size, config.depth_focal_px)
    angles = np.radians(rng.uniform(-1, 1, 3) * config.misalignment_deg)
    translation = [
        -rng.uniform(*config.baseline_m),
        rng.uniform(-0.001, 0.001),
        rng.uniform(-0.001, 0.001),
    ]
    return color, depth, Extrinsics(_rotation(angles), translation)


def _rotation(angles: Array) -> Array:
    """Rotation about x, then y, then z by ``angles`` (radians)."""
    ax, ay, az = angles
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _plane(config: SceneConfig, rng: np.random.Generator) -> ScenePlane:
    distance = rng.uniform(*config.plane_distance_m)
    pitch = math.radians(rng.uniform(*config.pitch_deg))
    roll = math.radians(rng.uniform(-1, 1) * config.roll_deg)
    # Up, seen from a camera pitched down by `pitch`, then rolled about its optical axis.
    up = np.array([0.0, -math.cos(pitch), -math.sin(pitch)])
    up = _rotation(np.array([0.0, 0.0, roll])) @ up
    centre = np.array([0.0, 0.0, distance])
    forward = np.array([0.0, 0.0, 1.0]) - up * up[2]
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    return ScenePlane(
        up, -float(up @ centre), centre, np.stack([right, forward]), config.plane_size_m
    )


def _albedo(rng: np.random.Generator, lo: float, hi: float) -> tuple[float, float, float]:
    """A random linear albedo: a brightness in [lo, hi] and a moderate hue."""
    level = rng.uniform(lo, hi)
    hue = rng.uniform(0.55, 1.0, 3)
    rgb = level * hue / hue.max()
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))


def _material(config: SceneConfig, rng: np.random.Generator) -> PlaneMaterial:
    w, h = config.plane_size_m
    patches = []
    for _ in range(int(rng.integers(2, 6))):
        textured = rng.random() < 0.4
        patches.append(
            Patch(
                centre=(float(rng.uniform(-0.45, 0.45) * w), float(rng.uniform(-0.4, 0.4) * h)),
                size=(float(rng.uniform(0.1, 0.45)), float(rng.uniform(0.08, 0.35))),
                angle=float(rng.uniform(0, math.pi)),
                albedo=_albedo(rng, 0.12, 0.65),
                texture=str(rng.choice(TEXTURES)) if textured else None,
                tile_m=float(rng.uniform(0.2, 0.5)),
            )
        )
    # One stripe across the whole table, like a runner or a painted line.
    patches.append(
        Patch(
            centre=(0.0, float(rng.uniform(-0.3, 0.3) * h)),
            size=(2 * w, float(rng.uniform(0.03, 0.1))),
            angle=float(rng.uniform(-0.3, 0.3)),
            albedo=_albedo(rng, 0.1, 0.6),
        )
    )
    return PlaneMaterial(
        texture=str(rng.choice(TEXTURES)),
        albedo=_albedo(rng, 0.35, 0.6),
        tile_m=float(rng.uniform(0.3, 0.6)),
        contrast=float(rng.uniform(0.3, 0.5)),
        patches=tuple(patches),
    )


def _occluders(
    config: SceneConfig, plane: ScenePlane, color: Intrinsics, rng: np.random.Generator
) -> tuple[Occluder, ...]:
    """Occluders standing on the plane, apart from each other, near the image centre."""
    lo, hi = config.occluder_size_m
    placed: list[tuple[Array, float]] = []
    occluders: list[Occluder] = []
    up = plane.normal
    for _ in range(config.occluders):
        for _attempt in range(2000):
            kind = str(rng.choice(config.occluder_kinds))
            uv = rng.uniform(-1, 1, 2) * (0.35, 0.3)
            footprint, occluder = _solid(kind, plane.point(uv[None])[0], up, plane, lo, hi, rng)
            if all(np.hypot(*(uv - c)) > footprint + r + 0.03 for c, r in placed) and _in_view(
                occluder, color
            ):
                placed.append((uv, footprint))
                occluders.append(occluder)
                break
        else:
            msg = f"cannot place {config.occluders} occluders apart on the plane"
            raise ValueError(msg)
    return tuple(occluders)


def _solid(
    kind: str,
    base: Array,
    up: Array,
    plane: ScenePlane,
    lo: float,
    hi: float,
    rng: np.random.Generator,
) -> tuple[float, Occluder]:
    """An occluder of ``kind`` whose bottom touches the plane at ``base``; and its footprint
    radius on the plane."""
    yaw = rng.uniform(0, 2 * math.pi)
    x_axis = math.cos(yaw) * plane.axes[0] + math.sin(yaw) * plane.axes[1]
    rotation = np.stack([x_axis, np.cross(up, x_axis), up], axis=1)
    if kind == "box":
        size = rng.uniform(lo, hi, 3)
        footprint = float(np.hypot(size[0], size[1]) / 2)
    elif kind == "cylinder":
        diameter = rng.uniform(lo, min(hi, 0.2))
        size = np.array([diameter, diameter, rng.uniform(lo, hi)])
        footprint = diameter / 2
    else:
        diameter = rng.uniform(max(lo, 0.08), min(hi, 0.25))
        size = np.full(3, diameter)
        footprint = diameter / 2
    textured = rng.random() < 0.5
    occluder = Occluder(
        kind,
        base + up * size[2] / 2,
        rotation,
        size,
        _albedo(rng, 0.15, 0.7),
        str(rng.choice(TEXTURES)) if textured else None,
    )
    return footprint, occluder


def _in_view(occluder: Occluder, color: Intrinsics) -> bool:
    """Whether the bounding box corners project inside the central 80% of the color image."""
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    corners = occluder.position + (signs * occluder.size / 2) @ occluder.rotation.T
    u = color.fx * corners[:, 0] / corners[:, 2] + color.cx
    v = color.fy * corners[:, 1] / corners[:, 2] + color.cy
    margin_u, margin_v = 0.1 * color.width, 0.1 * color.height
    return bool(
        np.all(corners[:, 2] > 0.2)
        and np.all((u > margin_u) & (u < color.width - margin_u))
        and np.all((v > margin_v) & (v < color.height - margin_v))
    )


def _light_position(plane: ScenePlane, distance: float, azimuth: float, elevation: float) -> Array:
    """Position of a light at ``distance`` from the plane centre; angles in radians,
    azimuth from the plane's u axis towards v (the camera is at azimuth -90°)."""
    u, v = plane.axes
    flat = math.cos(azimuth) * u + math.sin(azimuth) * v
    return plane.centre + distance * (
        math.cos(elevation) * flat + math.sin(elevation) * plane.normal
    )


def centre_irradiance(plane: ScenePlane, position: Array) -> float:
    """Unshadowed cosine / r² factor of a unit-power light at ``position`` on the plane centre."""
    to_light = np.asarray(position) - plane.centre
    r = float(np.linalg.norm(to_light))
    return float(plane.normal @ to_light) / r**3


def _lights(
    config: SceneConfig, plane: ScenePlane, rng: np.random.Generator
) -> tuple[tuple[SceneLight, ...], float, tuple[float, float, float]]:
    ambient = float(rng.uniform(*config.ambient))
    weights = 1.0 + rng.random(config.lights)
    intensities = (1.0 - ambient) * weights / weights.sum()
    azimuths: list[float] = []
    separation = math.radians(config.light_separation_deg)
    behind_camera = -math.pi / 2
    for _attempt in range(10000):
        a = rng.uniform(-math.pi, math.pi)
        gaps = [abs(math.remainder(a - b, 2 * math.pi)) for b in [*azimuths, behind_camera]]
        limits = [separation] * len(azimuths) + [math.radians(30)]
        if all(g >= lim for g, lim in zip(gaps, limits, strict=True)):
            azimuths.append(a)
            if len(azimuths) == config.lights:
                break
    else:
        msg = f"cannot keep {config.lights} lights {config.light_separation_deg}° apart"
        raise ValueError(msg)
    lights = []
    for i, azimuth in enumerate(azimuths):
        distance = rng.uniform(*config.light_distance_m)
        elevation = math.radians(rng.uniform(*config.light_elevation_deg))
        position = _light_position(plane, distance, azimuth, elevation)
        cct = float(rng.uniform(*config.cct_k)) if config.tint else None
        rgb = cct_to_rgb(cct) if cct is not None else np.ones(3)
        intensity = float(intensities[i])
        lights.append(
            SceneLight(
                id=i,
                position=position,
                intensity=intensity,
                power=intensity / centre_irradiance(plane, position),
                color=(float(rgb[0]), float(rgb[1]), float(rgb[2])),
                cct_k=cct,
            )
        )
    sky = cct_to_rgb(rng.uniform(8000, 10000)) if config.tint else np.ones(3)
    mix = (1 - config.ambient_tint) + config.ambient_tint * sky
    mix /= mix.max()
    return tuple(lights), ambient, (float(mix[0]), float(mix[1]), float(mix[2]))


def _segments(config: SceneConfig) -> tuple[Segment, ...]:
    n = config.lights
    acting = {"move": 0, "switch": min(1, n - 1), "dim": min(2, n - 1)}
    segments, start = [], 0
    for name, length in config.segment_lengths.items():
        segments.append(Segment(name, start, start + length, acting.get(name)))
        start += length
    return tuple(segments)


def _exposures(config: SceneConfig, rng: np.random.Generator) -> Array:
    """Auto-exposure gains: a smooth wander plus two jumps, within exp(±jitter)."""
    n = config.frame_count
    t = np.arange(n) / config.fps
    periods = rng.uniform(2.0, 6.0, 2)
    phases = rng.uniform(0, 2 * math.pi, 2)
    smooth = 0.4 * np.sin(2 * math.pi * t / periods[0] + phases[0]) + 0.25 * np.sin(
        2 * math.pi * t / periods[1] + phases[1]
    )
    jumps = np.zeros(n)
    for at in rng.integers(0, n, 2):
        jumps[at:] += rng.uniform(-0.35, 0.35)
    wander = np.clip(smooth + jumps, -1.0, 1.0)
    return config.exposure * np.exp(config.exposure_jitter * wander)


def _timeline(
    config: SceneConfig,
    plane: ScenePlane,
    lights: tuple[SceneLight, ...],
    ambient: float,
    ambient_color: tuple[float, float, float],
    segments: tuple[Segment, ...],
    rng: np.random.Generator,
) -> tuple[FrameState, ...]:
    exposures = _exposures(config, rng)
    delay = rng.uniform(*config.depth_delay_s)
    jitter = rng.uniform(-1, 1, config.frame_count) * config.depth_jitter_s
    # The moving light loops around its home position and returns to it.
    mover = lights[0]
    home = mover.position - plane.centre
    distance = float(np.linalg.norm(home))
    elevation = math.asin(float(plane.normal @ home) / distance)
    azimuth = math.atan2(float(plane.axes[1] @ home), float(plane.axes[0] @ home))
    rise = 1.0 if elevation < math.radians(60) else -1.0
    frames = []
    for segment in segments:
        length = segment.stop - segment.start
        for k in range(length):
            index = segment.start + k
            s = (k + 0.5) / length
            states = []
            for light in lights:
                position, factor, on = light.position, 1.0, segment.name != "reference"
                if segment.name == "move" and light.id == segment.light and config.move_speed_mps:
                    # Arc length over the radius of the level circle the light runs on.
                    turn = config.move_speed_mps * k / config.fps
                    turn /= distance * math.cos(elevation)
                    position = _light_position(plane, distance, azimuth + turn, elevation)
                elif segment.name == "move" and light.id == segment.light:
                    position = _light_position(
                        plane,
                        distance,
                        azimuth + math.radians(config.move_azimuth_deg) * math.sin(2 * math.pi * s),
                        elevation
                        + rise
                        * math.radians(config.move_elevation_deg)
                        * (1 - math.cos(2 * math.pi * s))
                        / 2,
                    )
                elif segment.name == "switch" and light.id == segment.light:
                    on = not (1 / 3 <= s < 2 / 3)
                elif segment.name == "dim" and light.id == segment.light:
                    factor = 1.0 - (1.0 - config.dim_floor) * math.sin(math.pi * s) ** 2
                intensity = light.power * factor * centre_irradiance(plane, position) if on else 0.0
                states.append(
                    LightState(
                        light.id,
                        (float(position[0]), float(position[1]), float(position[2])),
                        float(intensity),
                        light.color,
                        light.cct_k,
                        on,
                    )
                )
            timestamp = config.start_time_s + index / config.fps
            reference = segment.name == "reference"
            frames.append(
                FrameState(
                    index=index,
                    segment=segment.name,
                    timestamp=timestamp,
                    depth_timestamp=timestamp + delay + float(jitter[index]),
                    exposure=float(exposures[index]),
                    ambient=1.0 if reference else ambient,
                    ambient_color=(1.0, 1.0, 1.0) if reference else ambient_color,
                    lights=tuple(states),
                )
            )
    return tuple(frames)
