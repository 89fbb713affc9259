"""The JSON messages of ``lightest serve``, built from an estimate: pure functions, no zenoh.

Frames: the color camera optical frame (x right, y down, z forward, metres) and the plane
frame of :attr:`lightest.geometry.Plane.frame` (origin the centroid of the plane inliers, z the
plane normal toward the camera, x the camera x projected onto the plane, y = z × x). The
spherical harmonics use the *SH frame*, the plane frame relabelled y-up as ARCore and WebXR
expect: X = plane x, Y = plane z (the normal), Z = X × Y = −plane y.
"""

from __future__ import annotations

import json
import math
import re
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.geometry import Plane
    from lightest.interfaces import Intrinsics, LightEstimate

LIGHTS_SCHEMA = "lightest/lights/1"
CAMERA_SCHEMA = "lightest/camera/1"
PLANE_SCHEMA = "lightest/plane/1"

#: A stream name is one key-expression chunk with no wildcard or reserved character, at most
#: as long as the schemas allow.
STREAM_PATTERN = re.compile(r"[A-Za-z0-9_.\-]{1,256}")

#: Smallest cosine of incidence used to turn a light's share of the plane irradiance into its
#: irradiance at normal incidence (keeps grazing lights finite).
MIN_COSINE = 0.05

#: Plane frame -> SH frame (rows: the SH axes X, Y, Z written in plane-frame coordinates).
PLANE_TO_SH = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: The plane normal in the SH frame.
SH_UP = np.array([0.0, 1.0, 0.0])


class StreamKeys(NamedTuple):
    """The key expressions of one stream, all under ``lightest/<stream>/``."""

    lights: str
    camera: str
    plane: str
    frame: str
    composite: str


def stream_keys(stream: str) -> StreamKeys:
    """Keys of ``stream``; raises ValueError unless it is one chunk of ``[A-Za-z0-9_.-]``."""
    if not STREAM_PATTERN.fullmatch(stream):
        msg = f"stream name {stream!r} must be 1 to 256 letters, digits, '_', '.' or '-'"
        raise ValueError(msg)
    return StreamKeys(*(f"lightest/{stream}/{name}" for name in StreamKeys._fields))


def frame_attachment(frame: int, timestamp: float) -> bytes:
    """The zenoh attachment of a JPEG frame or composite (schema ``frame_attachment.json``)."""
    return json.dumps({"frame": int(frame), "timestamp": float(timestamp)}).encode()


def camera_message(stream: str, intrinsics: Intrinsics) -> dict[str, Any]:
    """``lightest/<stream>/camera``: resolution (pixels) and pinhole + distortion model."""
    return {"schema": CAMERA_SCHEMA, "stream": stream, **intrinsics.to_dict()}


def plane_message(stream: str, plane: Plane) -> dict[str, Any]:
    """``lightest/<stream>/plane``: ``normal . x + offset = 0`` (camera frame, metres) and
    the plane frame as the plane-to-camera transform ``p_cam = R p_plane + t``."""
    return {
        "schema": PLANE_SCHEMA,
        "stream": stream,
        "normal": plane.normal.tolist(),
        "offset": plane.offset,
        "centroid": plane.centroid.tolist(),
        "plane_to_camera": plane.frame.to_dict(),
    }


def lights_message(
    stream: str, estimate: LightEstimate, plane: Plane, *, published_at: float
) -> dict[str, Any]:
    """``lightest/<stream>/lights`` of one frame; ``published_at`` is ``time.time()`` (s)."""
    to_plane = plane.frame.inverse()
    lights = []
    for light in estimate.lights:
        entry = light.to_dict()
        entry["position_plane"] = to_plane.apply(light.position).tolist()
        lights.append(entry)
    return {
        "schema": LIGHTS_SCHEMA,
        "stream": stream,
        "frame": estimate.frame,
        "timestamp": estimate.timestamp,
        "published_at": published_at,
        "lights": lights,
        "ambient": estimate.ambient,
        "ambient_color": estimate.ambient_color.tolist(),
        "primary_light": primary_light(estimate, plane),
        "ambient_spherical_harmonics": ambient_harmonics(estimate, plane).ravel().tolist(),
    }


def primary_light(estimate: LightEstimate, plane: Plane) -> dict[str, Any] | None:
    """The strongest light as a directional light, or None without lights.

    ``direction``: unit vector from the plane centroid toward the light (camera frame);
    ``direction_plane``: the same in the plane frame; ``intensity``: RGB irradiance at normal
    incidence in shares of the fully lit plane irradiance, so that a renderer's
    ``intensity * max(n . direction, 0)`` gives back the light's share on the plane.
    """
    if not estimate.lights:
        return None
    light = max(estimate.lights, key=lambda item: item.intensity)
    direction, irradiance = _directional(light.position, light.intensity, light.color, plane)
    return {
        "direction": direction.tolist(),
        "direction_plane": (plane.frame.rotation.T @ direction).tolist(),
        "intensity": irradiance.tolist(),
    }


def ambient_harmonics(estimate: LightEstimate, plane: Plane) -> npt.NDArray[np.float64]:
    """(9, 3) RGB radiance coefficients of order-2 real spherical harmonics, in the SH frame.

    Order L00, L1-1, L10, L11, L2-2, L2-1, L20, L21, L22 (the layout of WebXR's
    ``sphericalHarmonicsCoefficients`` and ARCore's ambient harmonics). The ambient is uniform
    radiance ``ambient * ambient_color / pi`` over the hemisphere above the plane (its
    irradiance on the plane is the ambient share); every light but the primary one adds a
    delta of its irradiance at normal incidence. Not convolved with the cosine lobe.
    """
    radiance = estimate.ambient * estimate.ambient_color / math.pi
    # Hemisphere integrals of the basis about the normal: 2 pi Y00, pi Y1m(up), 0 for l = 2.
    weights = sh_basis(SH_UP) * np.array([2 * math.pi] + [math.pi] * 3 + [0.0] * 5)
    coefficients = np.outer(weights, radiance)
    primary = max(estimate.lights, key=lambda item: item.intensity, default=None)
    to_sh = PLANE_TO_SH @ plane.frame.rotation.T
    for light in estimate.lights:
        if light is primary:
            continue
        direction, irradiance = _directional(light.position, light.intensity, light.color, plane)
        coefficients += np.outer(sh_basis(to_sh @ direction), irradiance)
    return coefficients


def sh_basis(direction: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
    """The 9 real SH basis functions at a unit ``direction`` (x, y, z), in the order above."""
    x, y, z = np.asarray(direction, dtype=np.float64)
    return np.array(
        [
            0.282095,
            0.488603 * y,
            0.488603 * z,
            0.488603 * x,
            1.092548 * x * y,
            1.092548 * y * z,
            0.315392 * (3 * z * z - 1),
            1.092548 * x * z,
            0.546274 * (x * x - y * y),
        ]
    )


def _directional(
    position: npt.NDArray[np.float64],
    share: float,
    color: npt.NDArray[np.float64],
    plane: Plane,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Unit direction centroid -> light (camera frame) and RGB irradiance at normal incidence."""
    offset = position - plane.centroid
    direction = offset / np.linalg.norm(offset)
    cosine = max(float(direction @ plane.normal), MIN_COSINE)
    return direction, share * color / cosine
