"""A synthetic scene over time: its segments, and each frame's lights, exposure and stamps."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lightest.synth.layout import centre_irradiance, light_position

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.synth.config import SceneConfig
    from lightest.synth.layout import SceneLight
    from lightest.synth.shapes import ScenePlane

    Array = npt.NDArray[np.float64]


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
    the plane centre and ``O`` the share of the light that p sees (0 or 1 for a point light;
    :mod:`lightest.synth.render`). ``exposure``: linear multiplier from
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


def segments_of(config: SceneConfig) -> tuple[Segment, ...]:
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


def _level_heading(plane: ScenePlane, rng: np.random.Generator) -> Array:
    """A unit direction parallel to the plane, any way round."""
    angle = rng.uniform(0, 2 * math.pi)
    u, v = plane.axes
    return np.asarray(math.cos(angle) * u + math.sin(angle) * v, dtype=np.float64)


def draw_timeline(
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
    heading = _level_heading(plane, rng) if config.move_path == "line" else None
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
                    travelled = config.move_speed_mps * k / config.fps
                    if heading is not None:
                        position = mover.position + travelled * heading
                    else:  # arc length over the radius of the level circle it runs on
                        turn = travelled / (distance * math.cos(elevation))
                        position = light_position(plane, distance, azimuth + turn, elevation)
                elif segment.name == "move" and light.id == segment.light:
                    position = light_position(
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
