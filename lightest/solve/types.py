"""Result types of the light solver: one estimate per frame, one record per light."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt


def _frozen_vector(value: Any) -> npt.NDArray[np.float64]:
    array = np.array(value, dtype=np.float64).reshape(3)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Light:
    """A point light.

    ``id``: stable across frames while the light is tracked. ``position``: (3,) metres, in the
    frame of the candidate positions. ``intensity``: share of the fully lit irradiance, in
    [0, 1] (with the ambient the shares sum to 1), ``intensity * color`` being its RGB
    irradiance. ``color``: (3,) linear RGB, largest channel 1. ``cct_k``: correlated color
    temperature in kelvin (NaN without color data).
    ``correlation``: Pearson coefficient of its shadow map with the illumination ratio map.
    """

    id: int
    position: npt.NDArray[np.float64]
    intensity: float
    color: npt.NDArray[np.float64]
    cct_k: float
    correlation: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _frozen_vector(self.position))
        object.__setattr__(self, "color", _frozen_vector(self.color))
        for name in ("intensity", "cct_k", "correlation"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "position": self.position.tolist(),
            "intensity": self.intensity,
            "color": self.color.tolist(),
            "cct_k": None if np.isnan(self.cct_k) else self.cct_k,
            "correlation": self.correlation,
        }


@dataclass(frozen=True)
class LightEstimate:
    """The lighting of one frame: point lights plus ambient, with per-stage timings (ms).

    ``held``: the scene had not changed since the last selection but in the depth of its
    shadows (lights dimming), so the lights are those of the previous frame (intensities and
    colors fitted anew).
    """

    frame: int
    timestamp: float
    lights: tuple[Light, ...]
    ambient: float
    ambient_color: npt.NDArray[np.float64]
    timing_ms: dict[str, float] = field(default_factory=dict)
    held: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "lights", tuple(self.lights))
        object.__setattr__(self, "ambient", float(self.ambient))
        object.__setattr__(self, "ambient_color", _frozen_vector(self.ambient_color))

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame": self.frame,
            "timestamp": self.timestamp,
            "lights": [light.to_dict() for light in self.lights],
            "ambient": self.ambient,
            "ambient_color": self.ambient_color.tolist(),
            "timing_ms": dict(self.timing_ms),
            "held": self.held,
        }
