"""Analytic geometry of a synthetic scene: the table plane and convex occluders standing on it.

Everything is in the color camera's optical frame (metres). Rays are ``origin + t * dir`` with
arrays of shape (N, 3); no loop runs over rays. Occluders are convex, so a ray meets one in a
single interval ``[t_in, t_out]``, which answers both the nearest-hit query of camera rays and
the any-hit query of shadow rays. The dataclasses hold arrays, so they compare by identity:
compare ``to_dict()`` for equal values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Occluder kinds, with ``size`` read as full extents along their local axes.
KINDS = ("box", "cylinder", "sphere")

#: Ray parameter below which a shadow ray is still on the surface it starts from.
SHADOW_EPS = 1e-7

_TINY = 1e-15


def _frozen(values: Any, shape: tuple[int, ...]) -> Array:
    array = np.array(values, dtype=np.float64).reshape(shape)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ScenePlane:
    """The table of a synthetic scene: a rectangle of the plane ``normal·x + offset = 0``
    (normal towards the camera); the fitted plane is :class:`lightest.geometry.Plane`.

    ``centre``: (3,) the point where the color camera's optical axis meets the plane.
    ``axes``: (2, 3) unit in-plane axes u (image right) and v (away from the camera), with
    ``u × v = normal``. ``size``: full extents (m) along u and v, centred on ``centre``.
    """

    normal: Array
    offset: float
    centre: Array
    axes: Array
    size: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", _frozen(self.normal, (3,)))
        object.__setattr__(self, "centre", _frozen(self.centre, (3,)))
        object.__setattr__(self, "axes", _frozen(self.axes, (2, 3)))
        object.__setattr__(self, "offset", float(self.offset))
        object.__setattr__(self, "size", (float(self.size[0]), float(self.size[1])))

    def coords(self, points: Array) -> Array:
        """In-plane (u, v) metres of (N, 3) points, relative to ``centre``."""
        return (points - self.centre) @ self.axes.T

    def point(self, uv: Array) -> Array:
        """(N, 3) points of (N, 2) in-plane coordinates."""
        return self.centre + np.asarray(uv, dtype=np.float64) @ self.axes

    def hit(self, origins: Array, dirs: Array) -> Array:
        """Ray parameter (N,) of the first hit from the camera side, inf where none."""
        towards = dirs @ self.normal
        height = origins @ self.normal + self.offset
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -height / towards
        ok = (towards < -_TINY) & (height > 0) & (t > 0)
        uv = self.coords(origins + np.where(ok, t, 0.0)[..., None] * dirs)
        ok &= (np.abs(uv[..., 0]) <= self.size[0] / 2) & (np.abs(uv[..., 1]) <= self.size[1] / 2)
        return np.where(ok, t, np.inf)

    def to_dict(self) -> dict[str, Any]:
        return {
            "normal": self.normal.tolist(),
            "offset": self.offset,
            "centre": self.centre.tolist(),
            "axes": self.axes.tolist(),
            "size": list(self.size),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ScenePlane:
        return cls(data["normal"], data["offset"], data["centre"], data["axes"], data["size"])


@dataclass(frozen=True, eq=False)
class Occluder:
    """A convex solid: a box, an upright cylinder or a sphere.

    ``position``: (3,) centre of its bounding box. ``rotation``: (3, 3) columns are its local
    x, y, z axes in the camera frame (z up, along the plane normal). ``size``: (3,) full
    extents along those axes (a cylinder's x and y extent is its diameter). ``albedo``: (3,)
    linear base albedo; ``texture``: name of a texture that lightly modulates it, or None.
    """

    kind: str
    position: Array
    rotation: Array
    size: Array
    albedo: Array
    texture: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            msg = f"unknown occluder kind {self.kind!r} (choose from {', '.join(KINDS)})"
            raise ValueError(msg)
        object.__setattr__(self, "position", _frozen(self.position, (3,)))
        object.__setattr__(self, "rotation", _frozen(self.rotation, (3, 3)))
        object.__setattr__(self, "size", _frozen(self.size, (3,)))
        object.__setattr__(self, "albedo", _frozen(self.albedo, (3,)))

    @property
    def radius(self) -> float:
        """Half the x extent: the radius of a cylinder or sphere."""
        return float(self.size[0] / 2)

    def local(self, points: Array) -> Array:
        """(N, 3) points in the occluder's frame (origin at ``position``)."""
        return (points - self.position) @ self.rotation

    def interval(self, origins: Array, dirs: Array) -> tuple[Array, Array]:
        """``(t_in, t_out)`` (N,) of each ray inside the solid; ``t_in > t_out`` for a miss."""
        o, d = np.broadcast_arrays(self.local(origins), dirs @ self.rotation)
        half = self.size / 2
        if self.kind == "box":
            return _slabs(o, d, half)
        if self.kind == "sphere":
            return _quadric(o, d, self.radius)
        t_in, t_out = _quadric(o[..., :2], d[..., :2], self.radius)
        z_in, z_out = _slabs(o[..., 2:], d[..., 2:], half[2:])
        return np.maximum(t_in, z_in), np.minimum(t_out, z_out)

    def hit(self, origins: Array, dirs: Array) -> Array:
        """Ray parameter (N,) where rays from outside enter the solid, inf where none."""
        t_in, t_out = self.interval(origins, dirs)
        return np.where((t_in <= t_out) & (t_in > 0), t_in, np.inf)

    def blocks(self, origins: Array, dirs: Array) -> npt.NDArray[np.bool_]:
        """Whether the solid cuts each open segment ``origin + t * dir``, 0 < t < 1.

        A segment starting on the surface and leaving outwards is not blocked, one
        entering the solid is: this is the self-shadowing of the occluder.
        """
        t_in, t_out = self.interval(origins, dirs)
        return np.maximum(t_in, SHADOW_EPS) < np.minimum(t_out, 1.0 - SHADOW_EPS)

    def normals(self, points: Array) -> Array:
        """Outward unit normals (N, 3) at surface points."""
        q = self.local(points)
        half = self.size / 2
        if self.kind == "sphere":
            local = q / np.linalg.norm(q, axis=-1, keepdims=True)
        elif self.kind == "box":
            face = np.argmax(np.abs(q) / half, axis=-1)
            local = np.zeros_like(q)
            rows = np.arange(len(q))
            local[rows, face] = np.sign(q[rows, face])
        else:
            radial = np.hypot(q[:, 0], q[:, 1])
            cap = np.abs(q[:, 2]) / half[2] >= radial / half[0]
            side = np.stack([q[:, 0], q[:, 1], np.zeros(len(q))], axis=-1)
            side /= np.maximum(radial, _TINY)[:, None]
            top = np.zeros_like(q)
            top[:, 2] = np.sign(q[:, 2])
            local = np.where(cap[:, None], top, side)
        return local @ self.rotation.T

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "type": self.kind,
            "position": self.position.tolist(),
            "rotation": self.rotation.tolist(),
            "size": self.size.tolist(),
            "albedo": self.albedo.tolist(),
            "texture": self.texture,
        }
        if self.kind != "box":
            data["radius"] = self.radius
        if self.kind == "cylinder":
            data["height"] = float(self.size[2])
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Occluder:
        return cls(
            data["type"],
            data["position"],
            data["rotation"],
            data["size"],
            data["albedo"],
            data.get("texture"),
        )


def _slabs(o: Array, d: Array, half: Array) -> tuple[Array, Array]:
    """Interval inside the axis-aligned box ``|x_k| <= half_k`` (Kay-Kajiya slabs)."""
    d = np.where(np.abs(d) < _TINY, _TINY, d)
    t1 = (-half - o) / d
    t2 = (half - o) / d
    return np.minimum(t1, t2).max(axis=-1), np.maximum(t1, t2).min(axis=-1)


def _quadric(o: Array, d: Array, radius: float) -> tuple[Array, Array]:
    """Interval inside the ball (or, in 2-D, the infinite cylinder) ``|x| <= radius``."""
    a = np.einsum("...i,...i->...", d, d)
    b = np.einsum("...i,...i->...", o, d)
    c = np.einsum("...i,...i->...", o, o) - radius * radius
    disc = b * b - a * c
    parallel = a < _TINY
    safe_a = np.where(parallel, 1.0, a)
    root = np.sqrt(np.maximum(disc, 0.0))
    t_in = np.where(disc >= 0, (-b - root) / safe_a, np.inf)
    t_out = np.where(disc >= 0, (-b + root) / safe_a, -np.inf)
    # A ray along the axis of a cylinder is inside everywhere or nowhere.
    t_in = np.where(parallel, np.where(c <= 0, -np.inf, np.inf), t_in)
    t_out = np.where(parallel, np.where(c <= 0, np.inf, -np.inf), t_out)
    return t_in, t_out


def nearest_hit(
    plane: ScenePlane, occluders: Sequence[Occluder], origins: Array, dirs: Array
) -> tuple[Array, npt.NDArray[np.int16]]:
    """Ray parameter (N,) and label (N,) of the first surface: -1 none, 0 plane, k+1 occluder k."""
    t = plane.hit(origins, dirs)
    label = np.where(np.isfinite(t), 0, -1).astype(np.int16)
    for k, occluder in enumerate(occluders):
        t_k = occluder.hit(origins, dirs)
        nearer = t_k < t
        t = np.where(nearer, t_k, t)
        label[nearer] = k + 1
    return t, label


def surface_normals(
    plane: ScenePlane, occluders: Sequence[Occluder], points: Array, labels: npt.NDArray[np.int16]
) -> Array:
    """Outward unit normals (N, 3) of surface points with their :func:`nearest_hit` labels."""
    normals = np.zeros_like(points)
    normals[labels == 0] = plane.normal
    for k, occluder in enumerate(occluders):
        on = labels == k + 1
        if on.any():
            normals[on] = occluder.normals(points[on])
    return normals


def segment_blocked(
    occluders: Sequence[Occluder], points: Array, target: Array
) -> npt.NDArray[np.bool_]:
    """Whether any occluder cuts the segment from each of (N, 3) ``points`` to ``target``.

    The plane never does: targets (lights, imagers) are above it and so are the occluders.
    """
    target = np.asarray(target, dtype=np.float64)
    dirs = target - points
    length = np.linalg.norm(dirs, axis=1)
    blocked = np.zeros(len(points), dtype=bool)
    for occluder in occluders:
        # Only segments inside the cone from the target around the bounding ball can hit.
        to_centre = occluder.position - target
        distance = float(np.linalg.norm(to_centre))
        radius = float(np.linalg.norm(occluder.size)) / 2
        if distance > radius:
            near = -(dirs @ to_centre) >= length * np.sqrt(distance**2 - radius**2)
            candidates = np.flatnonzero(near)
            blocked[candidates] |= occluder.blocks(points[candidates], dirs[candidates])
        else:
            blocked |= occluder.blocks(points, dirs)
    return blocked
