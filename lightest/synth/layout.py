"""The fixed layout of a synthetic scene, drawn at random: the camera pair, the textured
table, the occluders standing on it and the lights at their home positions."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lightest.color import cct_to_rgb
from lightest.interfaces import Extrinsics, Intrinsics
from lightest.synth.shapes import Occluder, ScenePlane
from lightest.synth.textures import PICTURES, Patch, PlaneMaterial

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.synth.config import Range, SceneConfig

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SceneLight:
    """A light of a synthetic scene, as the truth has it: its fixed color, size and home
    position (the estimated light is :class:`lightest.solve.Light`).

    ``power``: radiant intensity (irradiance × m²) such that, at ``position``, its
    unshadowed irradiance at the plane centre is ``intensity``. ``radius``: 0 for a point
    light, else the radius (m) of a spherical lamp centred on ``position``.
    """

    id: int
    position: Array
    intensity: float
    power: float
    color: tuple[float, float, float]
    cct_k: float | None
    radius: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The truth's light; ``radius`` only for a lamp with a size (absent reads as 0)."""
        data: dict[str, Any] = {
            "id": self.id,
            "position": np.asarray(self.position).tolist(),
            "intensity": self.intensity,
            "power": self.power,
            "color": list(self.color),
            "cct_k": self.cct_k,
        }
        if self.radius > 0:
            data["radius"] = self.radius
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SceneLight:
        return cls(
            int(data["id"]),
            np.asarray(data["position"], dtype=np.float64),
            float(data["intensity"]),
            float(data["power"]),
            tuple(data["color"]),
            data["cct_k"],
            float(data.get("radius", 0.0)),
        )


def draw_cameras(
    config: SceneConfig, rng: np.random.Generator
) -> tuple[Intrinsics, Intrinsics, Extrinsics]:
    def camera(size: tuple[int, int], focal: Range) -> Intrinsics:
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
    translation = np.array(
        [-rng.uniform(*config.baseline_m), rng.uniform(-0.001, 0.001), rng.uniform(-0.001, 0.001)]
    )
    return color, depth, Extrinsics(_rotation(angles), translation)


def _rotation(angles: Array) -> Array:
    """Rotation about x, then y, then z by ``angles`` (radians)."""
    ax, ay, az = angles
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def draw_plane(config: SceneConfig, rng: np.random.Generator) -> ScenePlane:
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


#: Side (m) of a printed picture: from a photograph to a magazine page.
PRINT_M = (0.1, 0.3)
#: Width and height (m) of a thin and tall occluder.
THIN_M = (0.01, 0.03)
TALL_M = (0.25, 0.4)


def _albedo(
    rng: np.random.Generator, lo: float, hi: float, hue_floor: float
) -> tuple[float, float, float]:
    """A random linear albedo: a brightness in [lo, hi] and a hue whose channels are at
    least ``hue_floor`` of the brightest."""
    level = rng.uniform(lo, hi)
    hue = rng.uniform(hue_floor, 1.0, 3)
    rgb = level * hue / hue.max()
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))


def draw_material(config: SceneConfig, rng: np.random.Generator) -> PlaneMaterial:
    w, h = config.plane_size_m
    floor = config.hue_floor
    patches = []
    for _ in range(int(rng.integers(2, 6))):
        textured = rng.random() < 0.4
        patches.append(
            Patch(
                centre=(float(rng.uniform(-0.45, 0.45) * w), float(rng.uniform(-0.4, 0.4) * h)),
                size=(float(rng.uniform(0.1, 0.45)), float(rng.uniform(0.08, 0.35))),
                angle=float(rng.uniform(0, math.pi)),
                albedo=_albedo(rng, 0.12, 0.65, floor),
                texture=str(rng.choice(config.textures)) if textured else None,
                tile_m=float(rng.uniform(0.2, 0.5)),
            )
        )
    # One stripe across the whole table, like a runner or a painted line.
    patches.append(
        Patch(
            centre=(0.0, float(rng.uniform(-0.3, 0.3) * h)),
            size=(2 * w, float(rng.uniform(0.03, 0.1))),
            angle=float(rng.uniform(-0.3, 0.3)),
            albedo=_albedo(rng, 0.1, 0.6, floor),
        )
    )
    material = PlaneMaterial(
        texture=str(rng.choice(config.textures)),
        albedo=_albedo(rng, *config.table_albedo, floor),
        tile_m=float(rng.uniform(0.3, 0.6)),
        contrast=float(rng.uniform(*config.table_contrast)),
        patches=tuple(patches),
    )
    if config.prints[1] == 0:  # nothing drawn: the scene is that of a table without prints
        return material
    prints = tuple(_print(rng) for _ in range(int(rng.integers(*config.prints, endpoint=True))))
    return dataclasses.replace(material, patches=material.patches + prints)


def _print(rng: np.random.Generator) -> Patch:
    """A printed picture near the middle of the table (where the occluders stand): white
    paper of 0.75-0.9 albedo, within 30 degrees of upright, the picture spanning it once."""
    size = rng.uniform(*PRINT_M, 2)
    return Patch(
        centre=(float(rng.uniform(-0.4, 0.4)), float(rng.uniform(-0.35, 0.35))),
        size=(float(size[0]), float(size[1])),
        angle=float(rng.uniform(-0.5, 0.5)),
        albedo=(float(rng.uniform(0.75, 0.9)),) * 3,
        texture=str(rng.choice(PICTURES)),
        tile_m=float(size.max()),
        contrast=1.0,
    )


def draw_occluders(
    config: SceneConfig, plane: ScenePlane, color: Intrinsics, rng: np.random.Generator
) -> tuple[Occluder, ...]:
    """Occluders standing on the plane, apart from each other, near the image centre."""
    placed: list[tuple[Array, float]] = []
    occluders: list[Occluder] = []
    up = plane.normal
    for _ in range(config.occluders):
        for _attempt in range(2000):
            kind = str(rng.choice(config.occluder_kinds))
            uv = rng.uniform(-1, 1, 2) * (0.35, 0.3)
            base = plane.point(uv[None])[0]
            footprint, occluder = _solid(kind, base, up, plane, config, rng)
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
    config: SceneConfig,
    rng: np.random.Generator,
) -> tuple[float, Occluder]:
    """An occluder of ``kind`` whose bottom touches the plane at ``base``; and its footprint
    radius on the plane."""
    lo, hi = config.occluder_size_m
    yaw = rng.uniform(0, 2 * math.pi)
    x_axis = math.cos(yaw) * plane.axes[0] + math.sin(yaw) * plane.axes[1]
    rotation = np.stack([x_axis, np.cross(up, x_axis), up], axis=1)
    # Drawn only when asked for, so that a scene without thin occluders is what it was.
    thin = kind != "sphere" and config.thin_occluders > 0 and rng.random() < config.thin_occluders
    if thin:
        width, height = rng.uniform(*THIN_M), rng.uniform(*TALL_M)
        # A cylinder is a pole; a box a board or a book on its edge, up to half as long as
        # it is high.
        depth = width if kind == "cylinder" else rng.uniform(width, height / 2)
        size = np.array([width, depth, height])
        footprint = float(np.hypot(width, depth) / 2)
    elif kind == "box":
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
        np.array(_albedo(rng, 0.15, 0.7, config.hue_floor)),
        str(rng.choice(config.textures)) if textured else None,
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


def light_position(plane: ScenePlane, distance: float, azimuth: float, elevation: float) -> Array:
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


def draw_lights(
    config: SceneConfig, plane: ScenePlane, rng: np.random.Generator
) -> tuple[tuple[SceneLight, ...], float, tuple[float, float, float]]:
    ambient = float(rng.uniform(*config.ambient))
    weights = 1.0 + rng.random(config.lights)
    if config.weak_light is not None and config.lights > 1:
        weak = int(rng.integers(config.lights))
        share = rng.uniform(*config.weak_light)
        weights[weak] = share / (1 - share) * (weights.sum() - weights[weak])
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
        position = light_position(plane, distance, azimuth, elevation)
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


def draw_radii(
    config: SceneConfig, lights: tuple[SceneLight, ...], rng: np.random.Generator
) -> tuple[SceneLight, ...]:
    """``lights`` with radii drawn in ``config.light_radius_m``; point lights draw nothing."""
    if not config.area_lights:
        return lights
    radii = rng.uniform(*config.light_radius_m, len(lights))
    return tuple(
        dataclasses.replace(light, radius=float(r)) for light, r in zip(lights, radii, strict=True)
    )
