from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from lightest.shadows import (
    ShadowRenderer,
    candidate_lights,
    candidate_shadow_maps,
    occluder_mesh,
    plane_samples,
)
from lightest.shadows.maps import ShadowMaps, default_cache_dir

if TYPE_CHECKING:
    from pathlib import Path

    from conftest import Scene


@pytest.fixture(scope="module")
def setup(scene: Scene) -> tuple:
    mesh = occluder_mesh(
        scene.points, scene.valid, scene.occluder_mask, scene.normal, scene.offset, step=4
    )
    samples = plane_samples(
        scene.plane_mask, scene.intrinsics, scene.normal, scene.offset, factor=4
    )
    lights = candidate_lights(scene.normal, scene.offset, scene.centroid, count=64)
    return mesh, scene.normal, scene.offset, samples, lights


def test_maps_are_the_packed_renderings(setup: tuple, tmp_path: Path) -> None:
    mesh, normal, offset, samples, lights = setup
    maps = candidate_shadow_maps(mesh, normal, offset, samples, lights, cache_dir=tmp_path)
    with ShadowRenderer(mesh, normal, offset, samples) as renderer:
        expected = renderer.render(lights)
    assert maps.count == len(samples) == 4318
    assert maps.packed.shape == (64, 540) and maps.packed.dtype == np.uint8
    assert np.array_equal(maps.visibility, expected)
    assert np.array_equal(maps.lights, lights)
    assert 0.02 < 1 - maps.visibility.mean() < 0.5


def test_cache_file_is_reused_and_keyed(setup: tuple, tmp_path: Path) -> None:
    mesh, normal, offset, samples, lights = setup
    with ShadowRenderer(mesh, normal, offset, samples) as renderer:
        first = candidate_shadow_maps(
            mesh, normal, offset, samples, lights, cache_dir=tmp_path, renderer=renderer
        )
    (path,) = tmp_path.iterdir()  # one file, no temporary left behind
    assert path.name.startswith("shadows-") and path.suffix == ".npz"
    # Replace the cached maps by recognisable ones: a hit returns them instead of rendering.
    marked = ShadowMaps.from_visibility(lights, np.zeros_like(first.visibility))
    np.savez(path, lights=marked.lights, packed=marked.packed, count=marked.count)
    again = candidate_shadow_maps(mesh, normal, offset, samples, lights, cache_dir=tmp_path)
    assert not again.visibility.any()
    # Other lights or other geometry: other keys, fresh renderings.
    fewer = candidate_shadow_maps(mesh, normal, offset, samples, lights[:10], cache_dir=tmp_path)
    assert np.array_equal(fewer.visibility, first.visibility[:10])
    moved = mesh._replace(vertices=mesh.vertices + np.float32(0.001))
    candidate_shadow_maps(moved, normal, offset, samples, lights, cache_dir=tmp_path)
    assert len(list(tmp_path.iterdir())) == 3


def test_unreadable_cache_file_is_recomputed(setup: tuple, tmp_path: Path) -> None:
    mesh, normal, offset, samples, lights = setup
    first = candidate_shadow_maps(mesh, normal, offset, samples, lights, cache_dir=tmp_path)
    (path,) = tmp_path.iterdir()
    path.write_bytes(b"not a zip file")
    again = candidate_shadow_maps(mesh, normal, offset, samples, lights, cache_dir=tmp_path)
    assert np.array_equal(again.packed, first.packed)
    with np.load(path) as data:
        assert np.array_equal(data["packed"], first.packed)


def test_default_cache_dir_follows_xdg(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert default_cache_dir() == tmp_path / "lightest"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "lightest"


def test_samples_lie_on_the_plane_at_block_centres(scene: Scene) -> None:
    samples = plane_samples(
        scene.plane_mask, scene.intrinsics, scene.normal, scene.offset, factor=2
    )
    assert samples.mask.shape == (120, 160)
    blocks = scene.plane_mask.reshape(120, 2, 160, 2).all(axis=(1, 3))
    assert np.array_equal(samples.mask, blocks)
    assert np.abs(samples.points @ scene.normal + scene.offset).max() < 1e-6
    # Block (r, c) is centred on color pixel (2c + 0.5, 2r + 0.5).
    camera = scene.intrinsics
    u = camera.fx * samples.points[:, 0] / samples.points[:, 2] + camera.cx
    v = camera.fy * samples.points[:, 1] / samples.points[:, 2] + camera.cy
    rows, cols = samples.pixels.T
    assert np.allclose(u, 2 * cols + 0.5, atol=1e-3)
    assert np.allclose(v, 2 * rows + 0.5, atol=1e-3)
    with pytest.raises(ValueError, match="do not match"):
        plane_samples(scene.plane_mask[1:], camera, scene.normal, scene.offset)
