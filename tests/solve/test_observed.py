"""Shadow maps whose edge pixels the measured shading decides, on a synthetic image grid."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.shadows import edge_band
from lightest.solve import observed
from lightest.solve.observed import MAX_LIGHTS, observed_maps

SIZE = 48


def _grid() -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.mgrid[:SIZE, :SIZE]
    return rows.ravel().astype(float), cols.ravel().astype(float)


def _scene(rng: np.random.Generator):
    """Two lights' true and mesh-like maps (the mesh's one sample too wide all round, the
    way the completed occluder mesh overfills), falloff gains and the measured shading."""
    rows, cols = _grid()
    disc = np.hypot(rows - 18, cols - 18) <= 9
    square = (rows >= 22) & (rows < 36) & (cols >= 24) & (cols < 40)  # overlaps the disc's rim
    true = np.stack([~disc, ~square]).astype(float)
    mask = np.ones((SIZE, SIZE), dtype=bool)
    wide = np.stack([edge_band(mask, shadow, 1) | shadow for shadow in (disc, square)])
    mesh = (~wide).astype(float)
    gains = np.stack([1.0 + 0.3 * cols / SIZE, 1.2 - 0.4 * rows / SIZE])
    ambient, lights, scale = 0.3, np.array([0.45, 0.25]), 0.8
    shading = scale * (ambient + np.einsum("p,pn->n", lights, gains * true))
    shading += rng.normal(0.0, 0.004, shading.shape)
    return mask, true, mesh, gains, shading


def test_edge_pixels_take_the_state_the_shading_shows() -> None:
    mask, true, mesh, gains, shading = _scene(np.random.default_rng(0))
    unsure = np.stack([edge_band(mask, m < 0.5, 2) for m in mesh])
    seen = observed_maps(mesh, gains, shading, unsure)
    assert (mesh != true).sum() > 100  # the mesh maps are visibly wrong
    assert np.array_equal(seen.visibility, true)
    assert seen.excluded.sum() <= 0.01 * shading.size
    # Without unsure pixels nothing changes.
    same = observed_maps(mesh, gains, shading, np.zeros_like(unsure))
    assert np.array_equal(same.visibility, mesh)


def test_pixels_no_state_explains_are_left_out() -> None:
    mask, _, mesh, gains, shading = _scene(np.random.default_rng(1))
    rows, cols = _grid()
    # A partly covered sample on the disc's edge: halfway between lit and shadowed.
    edge = np.flatnonzero((np.abs(np.hypot(rows - 18, cols - 18) - 9.5) < 0.5) & (rows < 12))
    lit = 0.8 * (0.3 + 0.45 * gains[0, edge] + 0.25 * gains[1, edge])
    shadowed = 0.8 * (0.3 + 0.25 * gains[1, edge])
    shading[edge] = (lit + shadowed) / 2
    unsure = np.stack([edge_band(mask, m < 0.5, 2) for m in mesh])
    seen = observed_maps(mesh, gains, shading, unsure)
    assert seen.excluded[edge].all()
    assert seen.excluded.sum() <= len(edge) + 0.01 * shading.size


def test_chunks_of_pixels_decide_alike(monkeypatch: pytest.MonkeyPatch) -> None:
    mask, _, mesh, gains, shading = _scene(np.random.default_rng(2))
    unsure = np.stack([edge_band(mask, m < 0.5, 2) for m in mesh])
    whole = observed_maps(mesh, gains, shading, unsure)
    monkeypatch.setattr(observed, "CHUNK_ENTRIES", 97)  # chunks of 12 pixels
    chunked = observed_maps(mesh, gains, shading, unsure)
    assert np.array_equal(chunked.visibility, whole.visibility)
    assert np.array_equal(chunked.excluded, whole.excluded)


def test_too_many_lights_are_refused() -> None:
    maps = np.ones((MAX_LIGHTS + 1, 4))
    with pytest.raises(ValueError, match="at most"):
        observed_maps(maps, maps, np.ones(4), maps > 0)


def test_edge_band_covers_both_sides_of_the_edge() -> None:
    mask = np.ones((12, 12), dtype=bool)
    mask[0] = False  # samples are the mask's True pixels in row-major order
    shadow = np.zeros((12, 12), dtype=bool)
    shadow[4:8, 4:8] = True
    band = edge_band(mask, shadow[mask], 1)
    expected = np.zeros((12, 12), dtype=bool)
    expected[3:9, 3:9] = True
    expected[5:7, 5:7] = False  # the inner core is two samples from the edge
    assert np.array_equal(band, expected[mask])
