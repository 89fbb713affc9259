"""``lightest ratio`` end to end on small synthetic recordings written to tmp_path."""

from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

from lightest.cli import main
from lightest.pipeline import open_replay
from lightest.ratio import MAP_VARIANTS, RatioConfig, RatioEstimator, SoftRatioMaps
from lightest.recordings import RecordingContent, StampedImage, write_recording
from lightest.synth import PRESETS, Renderer, generate_scene, load_truth, source_info, write_synth


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A 160x120 TUM-folder synth recording with truth.json next to it."""
    out = tmp_path_factory.mktemp("synth")
    scene = generate_scene(PRESETS["default"].replace(scale=0.25), 3)
    return write_synth(out, scene, fmt="folder", progress=False)


def test_writes_one_map_and_picture_per_frame(recording, tmp_path, capsys) -> None:
    out = tmp_path / "ratio"
    assert main(["ratio", str(recording), "--out", str(out), "--frames", "8:12"]) == 0
    truth = load_truth(recording.parent)
    names = sorted(p.name for p in out.iterdir())
    written = [f"ratio_{i:05d}.{ext}" for i in range(8, 12) for ext in ("npy", "png")]
    assert names == ["manifest.json", *written]
    for index in range(8, 12):
        delta = np.load(out / f"ratio_{index:05d}.npy")
        assert delta.dtype == np.float32
        assert delta.shape == (truth.color.height, truth.color.width)
        known = np.isfinite(delta)
        assert (known & truth.plane_mask).sum() >= 0.9 * truth.plane_mask.sum()
        assert (known & ~truth.plane_mask).sum() <= 0.05 * known.sum()
        shadow = truth.shadow[index]
        on_plane = known & truth.plane_mask
        assert ((delta < 0.7) == shadow)[on_plane].mean() >= 0.93  # 160x120: coarse edges
        picture = cv2.imread(str(out / f"ratio_{index:05d}.png"))
        assert picture.shape == (*delta.shape, 3)
    assert "wrote 4 ratio maps" in capsys.readouterr().out


@pytest.fixture(scope="module")
def three_lights(tmp_path_factory):
    """A 160x120 synth recording of three lights, the weakest of share 0.23 (frames 6-11:
    the static segment)."""
    out = tmp_path_factory.mktemp("three")
    scene = generate_scene(PRESETS["default"].replace(scale=0.25, lights=3), 5)
    return write_synth(out, scene, fmt="folder", progress=False)


def _maps(recording, tmp_path, *variant: str) -> dict[int, np.ndarray]:
    out = tmp_path / "-".join(["maps", *variant])
    options = ["--variant", *variant] if variant else []
    assert main(["ratio", str(recording), "--out", str(out), "--frames", "6:12", *options]) == 0
    return {index: np.load(out / f"ratio_{index:05d}.npy") for index in range(6, 12)}


def test_default_map_keeps_the_shadow_of_one_of_three_lights(three_lights, tmp_path) -> None:
    truth = load_truth(three_lights.parent)
    soft, paper = _maps(three_lights, tmp_path), _maps(three_lights, tmp_path, "paper")
    with open_replay(three_lights, estimated=False) as replay:
        scene, frames = replay.scene, list(replay.recording.frames(6, 12))
    # What the library makes of the same frames: the soft map, and the paper's votes.
    soft_maps = SoftRatioMaps(scene.geometry, scene.reference)
    paper_maps = RatioEstimator(
        scene.geometry, scene.reference, config=RatioConfig(variant="paper")
    )
    for frame in frames:
        index = frame.index
        np.testing.assert_array_equal(soft[index], soft_maps(frame.color).delta)
        np.testing.assert_array_equal(paper[index], paper_maps(frame.color).delta)
        shares = [light.intensity for light in truth.frames[index].lights]
        weakest = int(np.argmin(shares))
        assert shares[weakest] < 0.25
        # Plane pixels in the weakest light's shadow alone, the other two shining.
        seen = [truth.visibility(index, light) for light in range(len(shares))]
        others = np.logical_and.reduce([v for light, v in enumerate(seen) if light != weakest])
        partial = truth.plane_mask & ~seen[weakest] & others & np.isfinite(soft[index])
        assert partial.sum() > 300
        assert (soft[index][partial] < 0.9).mean() > 0.85
        assert (paper[index][partial] == 1.0).mean() > 0.9


def test_help_names_the_default_and_every_variant(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["ratio", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: soft)" in text
    for variant in MAP_VARIANTS:
        assert f"{variant} = " in text


def test_dense_and_variants_run(recording, tmp_path) -> None:
    for variant in ("paper", "ratio"):
        out = tmp_path / variant
        args = ["ratio", str(recording), "--out", str(out), "--frames", "9:10"]
        assert main([*args, "--variant", variant, "--dense", "--reference-frames", "0:8"]) == 0
        assert np.isfinite(np.load(out / "ratio_00009.npy")).any()


def test_missing_reference_is_a_usage_error(recording, tmp_path, capsys) -> None:
    alone = tmp_path / "alone"
    shutil.copytree(recording, alone)  # no truth.json beside it
    assert main(["ratio", str(alone), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--reference-frames" in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_reference_of_another_size_is_rejected(recording, tmp_path, capsys) -> None:
    image = tmp_path / "small.png"
    cv2.imwrite(str(image), np.zeros((10, 10, 3), np.uint8))
    assert main(["ratio", str(recording), "--reference", str(image), "--out", str(tmp_path)]) == 2
    assert "10x10" in capsys.readouterr().err


def test_frames_beyond_the_recording(recording, tmp_path, capsys) -> None:
    assert main(["ratio", str(recording), "--out", str(tmp_path), "--frames", "500:600"]) == 2
    assert "select no frame" in capsys.readouterr().err


@pytest.mark.parametrize("frames", ["3:1", "x", "-1:4"])
def test_malformed_frame_ranges(recording, tmp_path, frames: str) -> None:
    with pytest.raises(SystemExit) as info:
        main(["ratio", str(recording), "--out", str(tmp_path), f"--frames={frames}"])
    assert info.value.code == 2


def test_no_plane_is_a_usage_error(tmp_path, capsys) -> None:
    scene = generate_scene(PRESETS["default"].replace(scale=0.25, reference_frames=2), 4)
    frames = []
    for frame in Renderer(scene).frames():
        frames.append(
            (
                StampedImage(frame.timestamp, frame.color),
                StampedImage(frame.depth_timestamp, np.zeros_like(frame.depth)),
            )
        )
        if len(frames) == 4:
            break
    info = source_info(scene)
    path = tmp_path / "nodepth"
    write_recording(path, RecordingContent(info, frames), fmt="folder")
    code = main(["ratio", str(path), "--reference-frames", "0:2", "--out", str(tmp_path / "o")])
    assert code == 2
    assert "valid depth" in capsys.readouterr().err
