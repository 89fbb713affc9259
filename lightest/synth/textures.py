"""Albedo of the synthetic surfaces: photographed textures and colored patches, in metres.

Textures are small CC0 photographs (see ``data/README.md``) and colour pictures of the
dead-leaves model (:data:`PICTURES`), tiled over surfaces with a scale in metres per tile, so
their apparent frequency follows the perspective like a real table top.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib import resources
from typing import TYPE_CHECKING, Any, cast

import cv2
import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.synth.shapes import Occluder

    Array = npt.NDArray[np.float64]

#: Textures shipped in ``lightest/synth/data`` (grayscale PNG).
TEXTURES = ("brick", "grass", "gravel")
#: Colour pictures like photographs: the dead-leaves model (Lee, Mumford & Huang 2001), discs
#: of power-law radii occluding each other, has the sharp edges, the 1/f spectrum and the
#: scale invariance of natural images. Each is drawn from its number, so a name is always the
#: same picture.
PICTURES = tuple(f"leaves{k}" for k in range(8))
#: Side (pixels) of a picture, and the range of its discs' radii.
_PICTURE_PX = 256
_LEAF_RADII_PX = (1.5, 90.0)
#: Discs of a picture: about five layers deep, so under 1% of it is left unpainted.
_LEAVES = 6000

#: Tile size (m) of the light texture on occluders.
OCCLUDER_TILE_M = 0.2


@functools.cache
def texture(name: str) -> npt.NDArray[np.float32]:
    """Texture ``name`` as float32 in [0, 1]: (H, W) for a photograph of :data:`TEXTURES`,
    rescaled to span the whole range; (H, W, 3) linear RGB for one of :data:`PICTURES`."""
    if name in PICTURES:
        return _picture(PICTURES.index(name))
    if name not in TEXTURES:
        msg = f"unknown texture {name!r} (choose from {', '.join(TEXTURES + PICTURES)})"
        raise ValueError(msg)
    data = resources.files("lightest.synth").joinpath(f"data/{name}.png").read_bytes()
    decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_GRAYSCALE)
    if decoded is None:
        msg = f"texture {name!r} is not a readable image"
        raise ValueError(msg)
    pixels = decoded.astype(np.float32)
    lo, hi = np.percentile(pixels, [1, 99])
    image = np.clip((pixels - lo) / max(hi - lo, 1.0), 0.0, 1.0)
    image.setflags(write=False)
    return image


def _picture(number: int) -> npt.NDArray[np.float32]:
    """Dead-leaves picture ``number``: :data:`_LEAVES` discs painted back to front, so the
    first are buried, then blurred by a pixel as a print or a lens would. The colours are
    those of a photograph's palette: hues about one of the picture's, any saturation, and
    brightness from near black to white (linear, dark ones the most common)."""
    rng = np.random.default_rng([number, 23])
    hue = np.mod(rng.random() + rng.uniform(0.05, 0.3) * rng.standard_normal(_LEAVES), 1.0)
    saturation = rng.random(_LEAVES)
    value = rng.random(_LEAVES) ** 1.5
    pure = np.clip(np.abs(np.mod(hue[:, None] * 6 + np.array([0, 4, 2]), 6) - 3) - 1, 0, 1)
    colors = value[:, None] * (1 - saturation[:, None] * (1 - pure))
    lo, hi = _LEAF_RADII_PX
    # Radii of density r^-3 (scale invariance), by inverting its distribution function.
    radii = np.rint((lo**-2 - rng.random(_LEAVES) * (lo**-2 - hi**-2)) ** -0.5).astype(int)
    centres = rng.integers(0, _PICTURE_PX, (_LEAVES, 2))
    canvas = np.zeros((_PICTURE_PX, _PICTURE_PX, 3), dtype=np.float32)
    leaves = zip(centres.tolist(), radii.tolist(), colors.tolist(), strict=True)
    for centre, radius, color in leaves:
        cv2.circle(canvas, centre, radius, color, -1)
    image = cast("npt.NDArray[np.float32]", cv2.GaussianBlur(canvas, (0, 0), 0.8))
    image.setflags(write=False)
    return image


def sample(name: str, uv: Array, tile_m: float) -> npt.NDArray[np.float32]:
    """Texture ``name`` tiled every ``tile_m`` metres, bilinearly sampled at (N, 2) metres:
    (N,) for a photograph, (N, 3) for a picture."""
    image = texture(name)
    h, w = image.shape[:2]
    # cv2.remap takes at most 32767 points per row: sample as a (rows, 4096) map.
    n = len(uv)
    cols = 4096
    rows = max(-(-n // cols), 1)
    flat = np.zeros((rows * cols, 2), dtype=np.float32)
    flat[:n] = np.mod(np.asarray(uv) / tile_m, 1.0) * (w, h)
    grid = flat.reshape(rows, cols, 2)
    out = cv2.remap(image, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    flat_out = cast("npt.NDArray[np.float32]", out).reshape(rows * cols, -1)[:n]
    return flat_out if image.ndim == 3 else flat_out[:, 0]


@dataclass(frozen=True)
class Patch:
    """A rotated rectangle of another albedo on the plane: a sheet, a mat, a painted stripe.

    ``centre``/``size``: in-plane (u, v) metres; ``angle``: radians; ``albedo``: (3,) linear;
    ``texture``: optional texture modulating it (tile ``tile_m``) by ``contrast``, or by the
    table's contrast where None. A printed picture is a patch of one of :data:`PICTURES` at
    contrast 1, its albedo the paper's.
    """

    centre: tuple[float, float]
    size: tuple[float, float]
    angle: float
    albedo: tuple[float, float, float]
    texture: str | None = None
    tile_m: float = 0.3
    contrast: float | None = None

    def contains(self, uv: Array) -> npt.NDArray[np.bool_]:
        c, s = np.cos(self.angle), np.sin(self.angle)
        d = uv - np.asarray(self.centre)
        along = d[:, 0] * c + d[:, 1] * s
        across = -d[:, 0] * s + d[:, 1] * c
        return (np.abs(along) <= self.size[0] / 2) & (np.abs(across) <= self.size[1] / 2)

    def to_dict(self) -> dict[str, Any]:
        """The patch as JSON; ``contrast`` only where it has its own, so the truth of a
        scene without prints reads as it did before patches had one."""
        data: dict[str, Any] = {
            "centre": list(self.centre),
            "size": list(self.size),
            "angle": self.angle,
            "albedo": list(self.albedo),
            "texture": self.texture,
            "tile_m": self.tile_m,
        }
        if self.contrast is not None:
            data["contrast"] = self.contrast
        return data


@dataclass(frozen=True)
class PlaneMaterial:
    """The table top: a tinted texture (``albedo`` × texture in [1 - contrast, 1]) plus patches."""

    texture: str
    albedo: tuple[float, float, float]
    tile_m: float
    contrast: float
    patches: tuple[Patch, ...] = ()

    def __call__(self, uv: Array) -> npt.NDArray[np.float32]:
        """Linear albedo (N, 3) at (N, 2) in-plane coordinates."""
        out = _modulated(self.albedo, sample(self.texture, uv, self.tile_m), self.contrast)
        for patch in self.patches:
            inside = patch.contains(uv)
            if not inside.any():
                continue
            if patch.texture is None:
                out[inside] = patch.albedo
            else:
                shade = sample(patch.texture, uv[inside], patch.tile_m)
                contrast = self.contrast if patch.contrast is None else patch.contrast
                out[inside] = _modulated(patch.albedo, shade, contrast)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "texture": self.texture,
            "albedo": list(self.albedo),
            "tile_m": self.tile_m,
            "contrast": self.contrast,
            "patches": [patch.to_dict() for patch in self.patches],
        }


def occluder_albedo(occluder: Occluder, points: Array, normals: Array) -> npt.NDArray[np.float32]:
    """Linear albedo (N, 3) of surface points of an occluder, lightly textured if it says so.

    The texture is projected along the local axis closest to the normal (triplanar mapping),
    so each face of a box gets an undistorted copy.
    """
    if occluder.texture is None:
        return np.broadcast_to(occluder.albedo.astype(np.float32), (len(points), 3)).copy()
    local = occluder.local(points)
    axis = np.argmax(np.abs(normals @ occluder.rotation), axis=-1)
    pairs = np.array([[1, 2], [0, 2], [0, 1]])[axis]
    uv = np.take_along_axis(local, pairs, axis=-1)
    shade = sample(occluder.texture, uv, OCCLUDER_TILE_M)
    return _modulated(occluder.albedo, shade, 0.2)


def _modulated(
    albedo: tuple[float, ...] | Array, shade: npt.NDArray[np.float32], contrast: float
) -> npt.NDArray[np.float32]:
    """(N, 3) ``albedo`` times ``shade`` (N,) or (N, 3) in [1 - contrast, 1]."""
    factor = (1.0 - contrast) + contrast * shade
    if factor.ndim == 1:
        factor = factor[:, None]
    return cast("npt.NDArray[np.float32]", factor * np.asarray(albedo, dtype=np.float32))
