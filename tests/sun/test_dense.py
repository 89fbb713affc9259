"""Dense shadow maps (Wehrwein et al. 4.1) against the synthetic day's exact shadows."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import cv2
import numpy as np

from lightest.recordings import open_recording
from lightest.sun import (
    SHADOW,
    SUNLIT,
    ScenePoints,
    SunEstimator,
    dense_shadow_map,
    grid_to_pixels,
    stack_pass,
)
from lightest.synth import load_truth

if TYPE_CHECKING:
    from pathlib import Path


def _grid_points(h: int, w: int) -> ScenePoints:
    """Every pixel of an (h, w) image as a scene point (stride 1); geometry unused here."""
    index = np.arange(h * w)
    pixels = np.stack([index % w, index // w], axis=1)
    zeros = np.zeros((h * w, 3))
    return ScenePoints(1, (h, w), index, pixels, zeros, zeros)


def test_fill_follows_the_color_edge_from_a_few_labels() -> None:
    h, w = 20, 24
    color = np.full((h, w, 3), 200, dtype=np.uint8)
    color[:, :10] = 60  # a shadow over the left columns
    labels = np.zeros(h * w, dtype=np.int8)
    for y, x, label in [(5, 3, SHADOW), (14, 6, SHADOW), (4, 18, SUNLIT), (15, 15, SUNLIT)]:
        labels[y * w + x] = label
    sun = dense_shadow_map(_grid_points(h, w), labels, color)
    assert sun.shape == (h, w) and sun.dtype == np.float32
    inner = slice(2, h - 2)
    assert sun[inner, 1:9].max() < 0.1
    assert sun[inner, 11:-1].min() > 0.9
    # Nothing labeled: the fill's prior, all sunlit.
    none = dense_shadow_map(_grid_points(h, w), np.zeros_like(labels), color)
    assert np.array_equal(none, np.ones((h, w), dtype=np.float32))


def test_grid_to_pixels_keeps_cell_values_at_their_centres() -> None:
    grid = np.arange(12, dtype=np.float32).reshape(3, 4)
    full = grid_to_pixels(grid, 4, (18, 14))  # 2 columns and rows beyond the cells
    assert full.shape == (14, 18)
    # Cell (r, c) covers pixels 4r..4r+3: its centre lies between 4r+1 and 4r+2.
    centres = (full[1::4, 1::4][:3, :4] + full[2::4, 2::4][:3, :4]) / 2
    np.testing.assert_allclose(centres, grid, atol=0.4)
    np.testing.assert_array_equal(full[12:, 16:], grid[-1, -1])


def test_dense_map_agrees_with_truth_and_covers_what_the_labels_leave(outdoor: Path) -> None:
    truth = load_truth(outdoor)
    with open_recording(outdoor / "recording.db3") as recording:
        stack = stack_pass(recording.frames(), recording.color_intrinsics)
        estimator = SunEstimator(stack.points, stack.luminances)
        points = stack.points
        x, y = points.pixels.T
        ground = truth.labels == 0
        ground_points = ground[y, x]
        agreement, sparse_correct, dense_correct, coverage = [], [], [], []
        inter = union = 0
        for frame in recording.frames():
            labels = estimator.estimate(stack.luminances[frame.index]).labels
            height, width = frame.color.shape[:2]
            grid_map = dense_shadow_map(points, labels, frame.color)
            sun = grid_to_pixels(grid_map, points.stride, (width, height))
            lit = truth.visibility(frame.index, 0)
            assert np.isfinite(sun[ground]).all()
            agreement.append(np.mean((sun[ground] > 0.5) == lit[ground]))
            shadow, truly = sun[ground] <= 0.5, ~lit[ground]
            inter += np.sum(shadow & truly)
            union += np.sum(shadow | truly)
            # At the ground's scene points: right answers of the labels (unknown is no answer)
            # against the dense map's, which answers everywhere.
            known = labels[ground_points] != 0
            right = (labels[ground_points] == SUNLIT) == lit[y, x][ground_points]
            coverage.append(known.mean())
            sparse_correct.append(np.mean(known & right))
            dense = grid_map.ravel()[points.index][ground_points] > 0.5
            dense_correct.append(np.mean(dense == lit[y, x][ground_points]))
    iou = inter / union
    print(
        f"ground agreement {np.mean(agreement):.3f} (min {np.min(agreement):.3f}), "
        f"shadow IoU {iou:.3f}, label coverage {np.mean(coverage):.3f}, "
        f"right answers: labels {np.mean(sparse_correct):.3f}, dense {np.mean(dense_correct):.3f}"
    )
    # Measured: agreement 0.994, min 0.988, IoU 0.942, right answers 0.968 and 0.996. The
    # last frame (sun at 32 degrees, sky share 0.41: lit ground only 2.3 times the
    # shadowed, under T = 3) is labeled at a lower threshold; at T = 3 alone its shadowed
    # ground got no votes and its agreement was 0.735 (mean 0.974, IoU 0.745). The scene
    # and the partners are seeded.
    assert np.mean(agreement) >= 0.98
    assert np.min(agreement) >= 0.95
    assert np.median(agreement) >= 0.98
    assert iou >= 0.85
    assert np.mean(dense_correct) >= np.mean(sparse_correct) + 0.02


def test_cli_writes_a_dense_shadow_map_per_frame(outdoor: Path, tmp_path: Path) -> None:
    from lightest.cli import main

    truth = load_truth(outdoor)
    out, shadows, viz = tmp_path / "sun.jsonl", tmp_path / "shadows", tmp_path / "viz"
    args = ["sun", str(outdoor / "recording.db3"), "--out", str(out)]
    assert main([*args, "--shadows", str(shadows), "--viz", str(viz)]) == 0
    lines = [json.loads(text) for text in out.read_text(encoding="utf-8").splitlines()]
    height, width = truth.labels.shape
    surface = truth.labels >= 0
    errors = []
    for line in lines:
        stem = f"shadow_{line['frame']:05d}"
        png = cv2.imread(str(shadows / f"{stem}.png"), cv2.IMREAD_UNCHANGED)
        sun = np.load(shadows / f"{stem}.npy")
        assert png.shape == (height, width) and png.dtype == np.uint8
        assert sun.shape == (height, width) and sun.dtype == np.float32
        assert sun.min() >= 0.0 and sun.max() <= 1.0
        np.testing.assert_array_equal(png, np.rint(255 * sun).astype(np.uint8))
        assert (viz / f"dense_{line['frame']:05d}.png").is_file()
        truly = 1.0 - truth.visibility(line["frame"], 0)[surface].mean()
        errors.append(abs(line["shadow_fraction"] - truly))
    print(f"shadow_fraction error: median {np.median(errors):.3f}, max {np.max(errors):.3f}")
    assert sorted(p.name for p in shadows.iterdir()) == sorted(
        [f"shadow_{line['frame']:05d}.{ext}" for line in lines for ext in ("npy", "png")]
        + ["manifest.json"]
    )
    assert np.median(errors) <= 0.03  # measured 0.007 (max 0.17, the low sun's frame)
    # Without --shadows or --viz: no dense maps, the lines as before.
    assert main(args) == 0
    assert all("shadow_fraction" not in json.loads(t) for t in out.read_text().splitlines())
