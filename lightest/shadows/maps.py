"""Shadow maps of the candidate lights, computed once per static geometry and cached.

The maps are stored bit-packed (one bit per plane sample), in memory and on disk under a
cache folder, keyed by a hash of the mesh, plane, samples and lights: a recording's geometry
is fixed, so later runs skip the rendering. Files are written atomically (temporary sibling,
then ``os.replace``) so a concurrent reader never sees half a file.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lightest.atomic import write_atomic
from lightest.shadows.render import ShadowRenderer

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.shadows.mesh import Mesh
    from lightest.shadows.samples import PlaneSamples

#: Bumped whenever the meaning of a cached file changes.
CACHE_VERSION = 2


@dataclass(frozen=True)
class ShadowMaps:
    """Visibility of N plane samples from M candidate ``lights`` ((M, 3) float32, metres).

    ``packed``: (M, ceil(N / 8)) uint8, ``np.packbits`` of the visibility along the samples
    (1 lit, 0 in shadow); ``count``: N.
    """

    lights: npt.NDArray[np.float32]
    packed: npt.NDArray[np.uint8]
    count: int

    @cached_property
    def visibility(self) -> npt.NDArray[np.uint8]:
        """(M, N) uint8 unpacked visibility (computed once), for per-frame correlation."""
        out = np.unpackbits(self.packed, axis=1, count=self.count)
        out.setflags(write=False)
        return out

    @classmethod
    def from_visibility(
        cls, lights: npt.ArrayLike, visibility: npt.NDArray[np.uint8]
    ) -> ShadowMaps:
        return cls(
            lights=np.asarray(lights, dtype=np.float32).reshape(-1, 3),
            packed=np.packbits(visibility.astype(bool), axis=1),
            count=visibility.shape[1],
        )


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/lightest`` (``~/.cache/lightest`` when unset)."""
    root = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(root) / "lightest"


def candidate_shadow_maps(
    mesh: Mesh,
    normal: npt.ArrayLike,
    offset: float,
    samples: PlaneSamples,
    lights: npt.ArrayLike,
    *,
    cache_dir: Path | None = None,
    renderer: ShadowRenderer | None = None,
) -> ShadowMaps:
    """Shadow maps of (M, 3) ``lights`` on ``samples``, from the cache when present.

    ``cache_dir``: default :func:`default_cache_dir`. ``renderer``: an existing renderer of
    the same mesh, plane and samples (kept for continuous refinement); default a temporary one.
    """
    lights = np.asarray(lights, dtype=np.float32).reshape(-1, 3)
    key = _key(mesh, normal, offset, samples, lights)
    path = (cache_dir or default_cache_dir()) / f"shadows-{key}.npz"
    cached = _load(path, lights, len(samples))
    if cached is not None:
        return cached
    if renderer is None:
        with ShadowRenderer(mesh, normal, offset, samples) as temporary:
            visibility = temporary.render(lights)
    else:
        visibility = renderer.render(lights)
    maps = ShadowMaps.from_visibility(lights, visibility)
    _save(path, maps)
    return maps


def _key(
    mesh: Mesh,
    normal: npt.ArrayLike,
    offset: float,
    samples: PlaneSamples,
    lights: npt.NDArray[np.float32],
) -> str:
    digest = hashlib.sha256(f"lightest-shadows-{CACHE_VERSION}".encode())
    camera = samples.intrinsics
    parts = (
        np.ascontiguousarray(mesh.vertices, np.float32),
        np.ascontiguousarray(mesh.faces, np.int32),
        np.array([mesh.closed]),
        np.append(np.asarray(normal, np.float64).reshape(3), float(offset)),
        np.array([camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy]),
        np.packbits(samples.mask),
        np.ascontiguousarray(samples.points, np.float32),
        lights,
    )
    for part in parts:
        digest.update(str(part.shape).encode())
        digest.update(part.tobytes())
    return digest.hexdigest()[:32]


def _load(path: Path, lights: npt.NDArray[np.float32], count: int) -> ShadowMaps | None:
    """The cached maps, or None when absent or unreadable (then they are recomputed)."""
    try:
        with np.load(path) as data:
            maps = ShadowMaps(data["lights"], data["packed"], int(data["count"]))
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    if (
        maps.count != count
        or not np.array_equal(maps.lights, lights)
        or maps.packed.shape != (len(lights), -(-count // 8))
    ):
        return None
    return maps


def _save(path: Path, maps: ShadowMaps) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(
        path,
        lambda file: np.savez(file, lights=maps.lights, packed=maps.packed, count=maps.count),
    )
