"""Against ground truth: a virtual sphere in a synth scene shadows where the truth lights say,
and ``lightest render`` writes one composite per processed frame."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from lightest.cli import main
from lightest.composite import Compositor, Lighting, PointLight, VirtualObject
from lightest.pipeline import EstimatorConfig, LightEstimator, prepare_scene
from lightest.recordings import open_recording
from lightest.synth import PRESETS, Occluder, generate_scene, load_truth, write_synth

#: One white light over one box, half resolution, a few static frames.
CONFIG = PRESETS["easy"].replace(
    scale=0.5, reference_frames=3, static_frames=3, move_frames=0, switch_frames=0, dim_frames=0
)
SPHERE = VirtualObject("sphere", (0.15, -0.1), (0.12, 0.12, 0.12), (0.6, 0.6, 0.6))


@pytest.fixture(scope="module")
def synth(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("synth")
    return write_synth(root, generate_scene(CONFIG, 3), fmt="folder", progress=False)


def _truth_shadow(truth, plane_frame, frame: int) -> np.ndarray:
    """Plane pixels whose segment to any lit truth light crosses the sphere (ray casting with
    the synth's analytic solids, on the truth plane)."""
    intr = truth.color
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    rays = np.stack(
        [(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], axis=-1
    ).reshape(-1, 3)
    t = -truth.plane.offset / (rays @ truth.plane.normal)
    points = rays * t[:, None]
    radius = SPHERE.size[0] / 2
    centre = plane_frame.apply(np.array([*SPHERE.position, radius]))
    solid = Occluder("sphere", centre, plane_frame.rotation, [2 * radius] * 3, [1, 1, 1])
    shadow = np.zeros(len(rays), dtype=bool)
    for light in truth.frames[frame].lights:
        if light.on:
            shadow |= solid.blocks(points, np.asarray(light.position) - points)
    seen = np.isinf(solid.hit(np.zeros((1, 3)), rays))  # not hidden behind the sphere
    return (shadow & seen & (t > 0)).reshape(intr.height, intr.width)


def _drawn_shadow(compositor: Compositor, lighting: Lighting) -> np.ndarray:
    intr = compositor.intrinsics
    out = compositor.render(np.full((intr.height, intr.width, 3), 200, np.uint8), lighting)
    return (out.image[..., 1] < 190) & ~out.objects


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def test_virtual_shadow_matches_truth_lights(synth: Path, tmp_path: Path) -> None:
    truth = load_truth(synth.parent)
    with open_recording(synth) as recording:
        scene = prepare_scene(recording)
        frame_plane = scene.geometry.plane.frame
        config = EstimatorConfig(cache_dir=tmp_path / "cache")
        with (
            LightEstimator(scene, recording.color_intrinsics, config=config) as estimator,
            Compositor(recording.color_intrinsics, frame_plane, [SPHERE]) as compositor,
        ):
            stop = scene.reference_frames[1]
            for frame in recording.frames(stop):
                reference = _truth_shadow(truth, frame_plane, frame.index)
                state = truth.frames[frame.index]
                truth_lighting = Lighting(
                    tuple(
                        PointLight(light.position, light.intensity, np.asarray(light.color))
                        for light in state.lights
                        if light.on
                    ),
                    state.ambient,
                )
                estimated = Lighting.from_estimate(estimator.estimate(frame))
                assert reference.sum() > 100
                assert _iou(_drawn_shadow(compositor, truth_lighting), reference) >= 0.9
                assert _iou(_drawn_shadow(compositor, estimated), reference) >= 0.8


def test_render_command_writes_every_processed_frame(synth: Path, tmp_path: Path) -> None:
    scene_json = tmp_path / "scene.json"
    scene_json.write_text(
        json.dumps(
            {
                "objects": [
                    {
                        "shape": "sphere",
                        "position": [0.15, -0.1],
                        "size": [0.12] * 3,
                        "albedo": [0.6, 0.6, 0.6],
                    },
                    {
                        "shape": "capsule",
                        "position": [-0.15, 0.0],
                        "size": [0.05, 0.05, 0.15],
                        "yaw_deg": 10,
                        "albedo": [0.7, 0.1, 0.1],
                    },
                ]
            }
        )
    )
    out = tmp_path / "out"
    args = ["render", str(synth), "--objects", str(scene_json), "--out", str(out)]
    assert main([*args, "--cache", str(tmp_path / "cache"), "--quiet"]) == 0
    truth = load_truth(synth.parent)
    stop = truth.reference_frames[1]
    expected = [f"composite_{i:05d}.png" for i in range(stop, len(truth.frames))]
    assert sorted(p.name for p in out.iterdir()) == [*expected, "manifest.json"]
    with open_recording(synth) as recording:
        original = next(iter(recording.frames(stop, stop + 1))).color
    picture = cv2.cvtColor(cv2.imread(str(out / expected[0])), cv2.COLOR_BGR2RGB)
    assert picture.shape == original.shape
    changed = np.abs(picture.astype(int) - original).max(axis=2) > 8
    assert 0.005 < changed.mean() < 0.3  # objects and their shadows, the rest untouched
