"""Value types shared by every stage: cameras, frames, poses, the lights estimated.

Conventions: metres; camera optical frames (x right, y down, z forward); images as numpy
arrays in row-major (H, W[, C]) order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

#: Distortion models, with librealsense's names (rs2_distortion).
DISTORTION_MODELS = (
    "none",
    "brown_conrady",
    "modified_brown_conrady",
    "inverse_brown_conrady",
    "kannala_brandt4",
)


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera with optional lens distortion (pixel centres at integer coordinates)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    model: str = "none"
    coeffs: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.model not in DISTORTION_MODELS:
            msg = f"unknown distortion model {self.model!r}"
            raise ValueError(msg)
        object.__setattr__(self, "coeffs", tuple(float(c) for c in self.coeffs))
        if len(self.coeffs) != 5:
            msg = f"{len(self.coeffs)} distortion coefficients, not 5"
            raise ValueError(msg)

    @property
    def matrix(self) -> npt.NDArray[np.float64]:
        """The 3x3 camera matrix K."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )

    @property
    def distorted(self) -> bool:
        return self.model != "none" and any(c != 0.0 for c in self.coeffs)

    def scaled(self, factor: float) -> Intrinsics:
        """Intrinsics of the same camera at ``factor`` times the resolution."""
        return Intrinsics(
            width=round(self.width * factor),
            height=round(self.height * factor),
            fx=self.fx * factor,
            fy=self.fy * factor,
            cx=(self.cx + 0.5) * factor - 0.5,
            cy=(self.cy + 0.5) * factor - 0.5,
            model=self.model,
            coeffs=self.coeffs,
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Intrinsics:
        """The inverse of :meth:`to_dict` (the form of truth files and camera messages);
        raises KeyError, TypeError or ValueError on a malformed dict, whatever its values."""
        distortion = (data.get("distortion") or {}) if isinstance(data, dict) else None
        if not isinstance(distortion, dict):
            msg = "intrinsics and their distortion must be dicts"
            raise TypeError(msg)
        try:
            return cls(
                width=int(data["width"]),
                height=int(data["height"]),
                fx=float(data["fx"]),
                fy=float(data["fy"]),
                cx=float(data["cx"]),
                cy=float(data["cy"]),
                model=str(distortion.get("model", "none")),
                coeffs=tuple(distortion.get("coeffs", (0.0,) * 5)),
            )
        except OverflowError as err:  # int(inf)
            msg = f"intrinsics out of range ({err})"
            raise ValueError(msg) from err

    def to_dict(self) -> dict[str, Any]:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "distortion": {"model": self.model, "coeffs": list(self.coeffs)},
        }


def _identity_rotation() -> npt.NDArray[np.float64]:
    return np.eye(3)


def _zero_translation() -> npt.NDArray[np.float64]:
    return np.zeros(3)


@dataclass(frozen=True)
class Extrinsics:
    """Rigid transform taking points from a source frame to a target: ``p_t = R p_s + t``."""

    rotation: npt.NDArray[np.float64] = field(default_factory=_identity_rotation)
    translation: npt.NDArray[np.float64] = field(default_factory=_zero_translation)

    def __post_init__(self) -> None:
        rotation = np.asarray(self.rotation, dtype=np.float64).reshape(3, 3)
        translation = np.asarray(self.translation, dtype=np.float64).reshape(3)
        rotation.setflags(write=False)
        translation.setflags(write=False)
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "translation", translation)

    @property
    def is_identity(self) -> bool:
        return bool(np.allclose(self.rotation, np.eye(3)) and not np.any(self.translation))

    def inverse(self) -> Extrinsics:
        rotation_t = self.rotation.T
        return Extrinsics(rotation_t, -rotation_t @ self.translation)

    def compose(self, first: Extrinsics) -> Extrinsics:
        """The transform applying ``first`` and then ``self``."""
        return Extrinsics(
            self.rotation @ first.rotation, self.rotation @ first.translation + self.translation
        )

    def apply(self, points: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
        """Transform (..., 3) points."""
        return points @ self.rotation.T + self.translation

    def to_dict(self) -> dict[str, Any]:
        return {"rotation": self.rotation.tolist(), "translation": self.translation.tolist()}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Extrinsics):
            return NotImplemented
        return bool(
            np.array_equal(self.rotation, other.rotation)
            and np.array_equal(self.translation, other.translation)
        )

    def __hash__(self) -> int:
        return hash((self.rotation.tobytes(), self.translation.tobytes()))


@dataclass(frozen=True)
class RGBDFrame:
    """One color frame with the depth registered to it.

    ``color``: (H, W, 3) uint8 RGB. ``depth``: (H, W) float32 metres in the color camera,
    0 or NaN where invalid. ``index``: 0-based color frame index in the recording.
    ``timestamp``: seconds.
    """

    index: int
    timestamp: float
    color: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]


class FrameRatios(NamedTuple):
    """What the light solver needs of one frame, on its N working samples.

    ``delta`` (N,): illumination ratio (1 = fully lit), NaN where unknown, which the lights
    are selected on. ``shading`` (N,) and ``shading_rgb`` (N, 3): linear irradiance over
    the reference's, relative to the lit level at the plane centre (per channel also over
    ``lit_rgb``): the physical model the intensities and distances are fitted to; None
    without a lit level (the fit is then the paper's, on ``delta`` and ``delta_rgb``).
    ``lit_rgb`` (3,): linear irradiance color of fully lit samples, up to scale (None:
    white). ``delta_rgb`` (N, 3): the ratio per linear RGB channel, for colors in the
    paper's fit.
    """

    delta: npt.NDArray[np.float32]
    shading: npt.NDArray[np.float32] | None = None
    shading_rgb: npt.NDArray[np.float32] | None = None
    lit_rgb: npt.NDArray[np.float32] | None = None
    delta_rgb: npt.NDArray[np.float32] | None = None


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
