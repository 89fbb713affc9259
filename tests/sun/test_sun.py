from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from lightest.camera import pixel_rays
from lightest.recordings import open_recording
from lightest.sun import SHADOW, ScenePoints, SunEstimator, SunPath, stack_pass
from lightest.sun.boundary import BoundaryFinder
from lightest.sun.labels import LabelConfig, ShadowLabeler
from lightest.synth import load_outdoor, load_truth


def _setup(out: Path) -> tuple:
    truth, meta = load_truth(out), load_outdoor(out)
    with open_recording(out / "recording.db3") as recording:
        stack = stack_pass(recording.frames(), recording.color_intrinsics)
    path = SunPath.from_place(meta)
    return truth, meta, stack, SunEstimator(stack.points, stack.luminances, path=path)


def test_truth_sun_is_on_the_sun_path(outdoor: Path) -> None:
    _, meta, _, estimator = _setup(outdoor)
    directions, times = estimator.path.candidates()
    for frame in meta["frames"]:
        nearest = np.argmin(np.abs(times - frame["unix_time"]))
        assert directions[nearest] @ frame["sun_direction"] > np.cos(np.radians(0.5))


def test_shadow_labels_match_truth_whatever_the_exposure(outdoor: Path) -> None:
    truth, _, stack, estimator = _setup(outdoor)
    x, y = stack.points.pixels.T
    accuracy, coverage = [], []
    for i, luminance in enumerate(stack.luminances):
        labels = estimator.labeler.labels(estimator.labeler.scores(luminance))
        # Ratio of ratios: a 3x exposure change leaves the labels unchanged.
        brighter = estimator.labeler.labels(estimator.labeler.scores(3.0 * luminance))
        assert np.array_equal(labels, brighter)
        lit = truth.visibility(i, 0)[y, x]
        known = labels != 0
        accuracy.append(np.mean((labels[known] == 1) == lit[known]))
        coverage.append(known.mean())
    assert np.mean(accuracy) >= 0.96  # measured 0.99
    # Measured 0.91; 0.88 at T = 3 alone, 0.65 with the paper's mean proxy.
    assert np.mean(coverage) >= 0.8


def test_a_low_sun_frame_is_labeled_at_a_lower_threshold() -> None:
    # Points of any albedo, a third shadowed at random per frame, at any exposure; sunlit
    # ground 5 times the shadowed but in the last frame only 2.2 times (a 30 degree sun
    # under a bright sky), under T = 4 and the first two fallbacks.
    rng = np.random.default_rng(0)
    frames, n = 8, 3000
    shadowed = rng.random((frames, n)) < 0.3
    contrast = np.append(np.full(frames - 1, 5.0), 2.2)[:, None]
    stack = rng.uniform(0.1, 0.8, n) * np.where(shadowed, 1.0, contrast)
    stack *= rng.uniform(0.5, 2.0, (frames, 1)) * rng.normal(1.0, 0.02, (frames, n))
    stack = stack.astype(np.float32)
    for config, least in ((LabelConfig(), 0.8), (LabelConfig(fallback=()), 0.0)):
        labeler = ShadowLabeler(stack, config=config)
        labels = labeler.labels(labeler.scores(stack[-1]))
        known = labels != 0
        assert known.mean() >= least  # min_coverage, once a threshold reaches it
        if least:
            assert np.mean((labels[known] == 1) == ~shadowed[-1][known]) >= 0.99  # measured 1.0
        else:  # T = 4 alone: hardly any (measured 0.08)
            assert known.mean() < 0.2


def test_a_high_sun_frame_keeps_the_dim_sunlit_band_out_of_the_shadow() -> None:
    # Sunlit ground 6 times the shadowed (a high sun); a tenth of the points are sunlit at
    # n.L = 0.15, by a terminator (1 + 5 * 0.15 = 1.75 times the shadowed). At the paper's
    # T = 3 the lit ground votes them shadowed (6 / 1.75 > 3), which moves the boundary
    # towards the sun; at T = 4, which this frame's contrast allows, none is.
    rng = np.random.default_rng(1)
    frames, n = 8, 3000
    dim = np.arange(n) < n // 10
    shadowed = (rng.random((frames, n)) < 0.3) & ~dim
    level = np.where(shadowed, 1.0, 6.0)
    level[-1, dim] = 1.75
    stack = (rng.uniform(0.1, 0.8, n) * level).astype(np.float32)
    for config, wrong in ((LabelConfig(), 0.0), (LabelConfig(threshold=3.0, fallback=()), 0.9)):
        labeler = ShadowLabeler(stack, config=config)
        labels = labeler.labels(labeler.scores(stack[-1]))
        assert np.mean(labels[~dim & shadowed[-1]] == SHADOW) >= 0.99
        if wrong:
            assert np.mean(labels[dim] == SHADOW) >= wrong
        else:
            assert not np.any(labels[dim] == SHADOW)


def test_truth_sun_and_clock_conventions(outdoor: Path) -> None:
    # Exact sphere normals from the truth geometry: the attached shadow must begin at n.L = 0
    # with the recorded sun direction (camera frame), and the recording clock runs
    # clock_offset_s ahead of the truth UTC.
    truth, meta, stack, _ = _setup(outdoor)
    assert np.allclose(
        np.array(stack.timestamps) - meta["clock_offset_s"],
        [f["unix_time"] for f in meta["frames"]],
        atol=1e-3,
    )
    rays = pixel_rays(truth.color).reshape(-1, 3).astype(np.float64)
    labels = truth.labels.ravel()
    facing_lit = []
    for k, occluder in enumerate(truth.occluders):
        on = np.flatnonzero(labels == k + 1)
        if occluder.kind != "sphere" or len(on) < 200:
            continue
        d, c, radius = rays[on], np.asarray(occluder.position), occluder.size[0] / 2
        a, b = np.einsum("ij,ij->i", d, d), d @ c
        t = (b - np.sqrt(np.maximum(b * b - a * (c @ c - radius**2), 0.0))) / a
        normals = (t[:, None] * d - c) / radius
        for i, frame in enumerate(meta["frames"]):
            n_dot_l = normals @ frame["sun_direction"]
            lit = truth.visibility(i, 0).ravel()[on]
            assert not lit[n_dot_l < -0.03].any()  # attached shadow: exactly n.L < 0
            facing_lit.append(lit[n_dot_l > 0.03])
    # The side facing the sun is lit but where other objects cast shadows (a minority).
    assert len(facing_lit) >= len(meta["frames"])
    assert np.concatenate(facing_lit).mean() > 0.8


def _angles(estimates: list, meta: dict) -> np.ndarray:
    want = np.array([f["sun_direction"] for f in meta["frames"]])
    return np.array(
        [
            180.0 if e.direction is None else np.degrees(np.arccos(np.clip(e.direction @ w, -1, 1)))
            for e, w in zip(estimates, want, strict=True)
        ]
    )


def test_sun_direction_and_time_of_day_are_accurate(outdoor: Path) -> None:
    _, meta, stack, estimator = _setup(outdoor)
    results = [estimator.estimate(row) for row in stack.luminances]
    ransac = _angles([r.ransac for r in results], meta)
    path = _angles([r.best for r in results], meta)
    minutes = [
        abs(r.time - f["unix_time"]) / 60 if r.time is not None else np.inf
        for r, f in zip(results, meta["frames"], strict=True)
    ]
    print(
        f"median ransac {np.median(ransac):.1f}, sun path {np.median(path):.1f} deg, "
        f"time {np.median(minutes):.1f} min"
    )
    assert np.median(ransac) <= 10.0  # measured 8.1 (59 before the fixes of issue 6)
    assert np.median(path) <= 5.0  # measured 3.4
    assert np.median(minutes) <= 20.0  # measured 15
    # Boundary points lie on the curved objects, not on the flat ground's cast-shadow edges.
    x, y = stack.points.pixels.T
    on_objects = load_truth(outdoor).labels[y, x] > 0
    index = np.concatenate([r.boundary.index for r in results])
    assert on_objects[index].mean() > 0.7  # measured 0.85 (about 0.25 before)


def _surface(z: np.ndarray, spacing: float) -> ScenePoints:
    """A height field z(x, y) sampled on a grid, as scene points with upward unit normals."""
    h, w = z.shape
    gy, gx = np.mgrid[0:h, 0:w] * spacing
    points = np.stack([gx, gy, z], axis=-1).reshape(-1, 3)
    dz_dy, dz_dx = np.gradient(z, spacing)
    normals = np.stack([-dz_dx, -dz_dy, np.ones_like(z)], axis=-1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    index = np.arange(h * w)
    pixels = np.stack([index % w, index // w], axis=1)
    return ScenePoints(1, (h, w), index, pixels, points, normals)


def test_boundary_strength_is_one_at_an_ideal_edge_and_flat_edges_drop() -> None:
    spacing, columns, rows = 0.01, 19, 41
    labels = np.where(np.arange(rows * columns) % columns < 9, -1, 1).astype(np.int8)
    shading = np.where(labels > 0, 1.0, 0.3).astype(np.float32)
    # A cylinder (axis along y, radius 10 cm) over the straight edge between columns 8 and 9.
    x = (np.arange(columns) - 8.5) * spacing
    curved = _surface(np.tile(np.sqrt(0.1**2 - x**2), (rows, 1)), spacing)
    boundary = BoundaryFinder(curved).find(labels, shading)
    column, row = curved.pixels[boundary.index].T
    interior = (row > 4) & (row < rows - 5)
    assert set(column[interior]) == {7, 8}  # shadowed points only
    strength = np.linalg.norm(boundary.vectors[interior], axis=1)
    assert strength.max() == pytest.approx(1.0, abs=0.2)
    assert (boundary.vectors[interior, 0] > 0).all()  # towards the sunny side (+x)
    # Across the edge the normal turns towards +x, the sunny side.
    assert (boundary.turns[interior, 0] > 0).all()
    # The same edge on flat ground: no orthogonality information, no boundary points.
    flat = _surface(np.zeros((rows, columns)), spacing)
    assert len(BoundaryFinder(flat).find(labels, shading).index) == 0


@pytest.mark.parametrize("constrained", [False, True])
def test_cli_lines_follow_the_contract(outdoor: Path, tmp_path: Path, constrained: bool) -> None:
    from lightest.cli import main

    meta = load_outdoor(outdoor)
    out = tmp_path / "sun.jsonl"
    args = ["sun", str(outdoor / "recording.db3"), "--out", str(out)]
    if constrained:
        args += ["--lat", str(meta["latitude"]), "--lon", str(meta["longitude"])]
        args += ["--date", meta["date"], "--north=" + ",".join(map(str, meta["north"]))]
        args += ["--up=" + ",".join(map(str, meta["up"]))]
    assert main(args) == 0
    lines = [json.loads(text) for text in out.read_text(encoding="utf-8").splitlines()]
    assert [line["frame"] for line in lines] == list(range(len(meta["frames"])))
    found = [line for line in lines if line["sun_direction"] is not None]
    print(f"{len(found)} of {len(lines)} frames with a direction")
    assert len(found) >= len(lines) // 2
    for line in lines:
        assert {"frame", "timestamp", "sun_direction", "inliers", "method"} <= line.keys()
        assert isinstance(line["inliers"], int)
        # The paper's RANSAC of the frame alone, beside the constrained sun_direction.
        frame = line["frame_sun_direction"]
        assert frame is None or np.linalg.norm(frame) == pytest.approx(1.0, abs=1e-6)
    for line in found:
        assert np.linalg.norm(line["sun_direction"]) == pytest.approx(1.0, abs=1e-6)
        assert line["method"] == ("sun_path" if constrained else "ransac")
        if constrained:
            datetime.fromisoformat(line["estimated_time_utc"])
    assert not list(tmp_path.glob(".sun.jsonl.*"))  # the temporary file was renamed


def test_the_stack_keeps_the_sun_on_one_day_path(outdoor: Path) -> None:
    _, meta, stack, estimator = _setup(outdoor)
    results = estimator.estimate_stack(stack.luminances, stack.timestamps)
    frame = _angles([r.ransac for r in results], meta)
    constrained = _angles([r.constrained for r in results], meta)
    path = _angles([r.best for r in results], meta)
    minutes = [
        abs(r.time - f["unix_time"]) / 60 for r, f in zip(results, meta["frames"], strict=True)
    ]
    print(
        f"per frame {np.median(frame):.1f}/{np.percentile(frame, 90):.1f}, constrained "
        f"{np.median(constrained):.1f}/{np.percentile(constrained, 90):.1f}, sun path "
        f"{np.median(path):.1f} deg, time {np.median(minutes):.1f} min"
    )
    assert all(r.steady is not None for r in results)
    assert np.median(constrained) <= 10.0  # measured 3.4 (8.1 per frame)
    assert np.percentile(constrained, 90) <= 25.0  # measured 3.9
    assert np.percentile(constrained, 90) < np.percentile(frame, 90)  # 10.6 per frame
    assert np.median(path) <= 5.0  # measured 1.8
    assert np.median(minutes) <= 20.0  # measured 8
    # One clock offset for the stack: the estimated times keep the frames' spacing.
    offsets = np.array([r.time for r in results]) - np.array(stack.timestamps)
    assert np.ptp(offsets) <= estimator.path.step_s
