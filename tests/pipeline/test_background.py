"""The solver in its own process, the frame path here: a real child process, its own EGL."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from lightest.evaluate import evaluate
from lightest.interfaces import FrameRatios
from lightest.pipeline import (
    BackgroundSolver,
    EstimatorConfig,
    LightEstimator,
    LiveEstimator,
    prepare_scene,
)
from lightest.pipeline.background import BackgroundError
from lightest.recordings import open_recording
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

#: One white light over one box at half size: three reference frames, then six static.
SCENE = PRESETS["easy"].replace(
    scale=0.5, reference_frames=3, static_frames=6, move_frames=0, switch_frames=0, dim_frames=0
)


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[LiveEstimator, Path, list]]:
    """A live estimator of the scene, its recording and its frames."""
    root = tmp_path_factory.mktemp("background")
    recording = write_synth(root, generate_scene(SCENE, 3), fmt="folder", progress=False)
    config = EstimatorConfig(cache_dir=root / "cache").with_budget(6)
    with open_recording(recording) as source:
        scene = prepare_scene(source)
        frames = [f for f in source.frames(depth=False) if f.index not in scene.skipped]
        intrinsics = source.color_intrinsics
    with (
        LightEstimator(scene, intrinsics, config=config) as estimator,
        BackgroundSolver(scene, intrinsics, config) as background,
    ):
        yield LiveEstimator(estimator, background), root, frames


def test_every_frame_is_estimated_from_its_first(live: tuple) -> None:
    estimator, root, frames = live
    estimates = [estimator.estimate(frame) for frame in frames]
    assert [e.frame for e in estimates] == [f.index for f in frames]
    # The first frame waited for the solver: its lights are its own.
    assert len(estimates[0].lights) == 1
    summary = evaluate(estimates, load_truth(root)).summary()
    assert summary["precision"] == summary["recall"] == 1.0
    assert summary["median_position_error_m"] < 0.05
    assert summary["intensity_mae"] < 0.05


def test_after_a_reset_the_next_frame_waits_for_the_solver(live: tuple) -> None:
    estimator, _, frames = live
    estimator.estimate(frames[0])
    estimator.reset()
    assert estimator.solved_frame == -1
    estimate = estimator.estimate(frames[1])
    assert estimator.solved_frame == frames[1].index
    assert len(estimate.lights) == 1


def test_a_failing_solver_is_an_error_here(live: tuple) -> None:
    estimator, _, _ = live
    background = estimator.background
    background.wait()  # whatever is in flight
    wrong = np.ones(7, dtype=np.float32)  # not the scene's samples
    assert background.submit(FrameRatios(wrong, None, None, None), frame=0, timestamp=0.0)
    with pytest.raises(BackgroundError, match="the solver process failed: ValueError"):
        background.wait()
