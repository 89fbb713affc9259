"""The frame path's bank of directions on a rendered recording: where a light that jumped
went, and that a static frame starts no search."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from lightest.pipeline import EstimatorConfig, open_replay
from lightest.pipeline.estimator import LightEstimator
from lightest.synth import PRESETS, generate_scene, load_truth, write_synth

if TYPE_CHECKING:
    from collections.abc import Iterator

#: One light over two occluders (the motion bench's first configuration), moving 0.65 m in
#: 20 frames, then back home at once.
SCENE = PRESETS["default"].replace(
    lights=1,
    occluders=2,
    reference_frames=3,
    static_frames=3,
    move_frames=20,
    switch_frames=3,
    dim_frames=0,
    move_speed_mps=1.0,
)


@pytest.fixture(scope="module")
def jump(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """The estimator of the recording with its discovery, the frames and the truth."""
    root = tmp_path_factory.mktemp("discover")
    recording = write_synth(root, generate_scene(SCENE, 4), fmt="folder", progress=False)
    config = EstimatorConfig(cache_dir=root / "cache").with_budget(6)
    with open_replay(recording) as replay:
        scene, frames = replay.scene, {f.index: f for f in replay.frames(depth=False)}
        intrinsics = replay.recording.color_intrinsics
    with LightEstimator(scene, intrinsics, config=config) as estimator:
        yield {
            "estimator": estimator,
            "discovery": estimator.discovery(),
            "frames": frames,
            "truth": load_truth(root),
        }


def _ratio(jump: dict[str, Any], index: int) -> np.ndarray:
    ratios = jump["estimator"].sample_ratios(jump["frames"][index].color)
    return jump["discovery"].blocks(ratios.delta)


def _map(jump: dict[str, Any], index: int) -> np.ndarray:
    """The shadow map of the light where it truly is in frame ``index``."""
    position = np.asarray(jump["truth"].frames[index].lights[0].position, dtype=np.float64)
    return jump["estimator"].solver.render(position[None])[0].astype(np.float32)


def test_a_jumped_light_is_found_in_its_new_direction(jump: dict[str, Any]) -> None:
    truth, discovery = jump["truth"], jump["discovery"]
    home = next(s for s in truth.segments if s.name == "switch").start
    before = home - 1
    assert discovery.changed(_ratio(jump, home), _ratio(jump, before))
    found = discovery.moved(_ratio(jump, home), discovery.lit([_map(jump, before)]))
    assert found is not None
    index, direction = found
    assert index == 0
    ray = np.asarray(truth.frames[home].lights[0].position) - discovery.bank.centre
    # The bank's directions lie about 2 degrees apart (4096 over the sky above the plane).
    angle = np.degrees(np.arccos(np.clip(direction @ ray / np.linalg.norm(ray), -1.0, 1.0)))
    assert angle < 3.0, angle


def test_a_static_frame_starts_no_search(jump: dict[str, Any]) -> None:
    truth, discovery = jump["truth"], jump["discovery"]
    static = next(s for s in truth.segments if s.name == "static")
    first, second = static.start, static.start + 1
    assert not discovery.changed(_ratio(jump, second), _ratio(jump, first))
    # Where the light is, its own map explains its shadow as well as any direction does.
    assert discovery.moved(_ratio(jump, second), discovery.lit([_map(jump, second)])) is None
