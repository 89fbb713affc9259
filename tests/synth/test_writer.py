"""Synthetic recordings in every format read back the rendered frames."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.recordings import WRITE_FORMATS, open_recording
from lightest.synth import SceneConfig, generate_scene, load_truth, write_synth
from lightest.synth.render import render


@pytest.mark.parametrize("fmt", WRITE_FORMATS)
def test_every_format_reads_back_the_rendered_frames(tmp_path, tiny: SceneConfig, fmt: str) -> None:
    scene = generate_scene(tiny.replace(move_frames=1, switch_frames=1, dim_frames=1), 6)
    path = write_synth(tmp_path, scene, fmt=fmt, progress=False)
    assert load_truth(tmp_path).recording == path.name
    frames = list(render(scene))
    with open_recording(path) as recording:
        assert len(recording) == len(frames)
        for got, want in zip(recording.frames(), frames, strict=True):
            np.testing.assert_array_equal(got.color, want.color)
