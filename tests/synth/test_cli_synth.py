"""``lightest synth``: options to a recording with its truth, and bad options refused."""

from __future__ import annotations

from lightest.cli import main
from lightest.synth import load_truth


def test_cli_writes_a_recording_and_rejects_bad_options(tmp_path, capsys) -> None:
    out = tmp_path / "synth"
    args = ["synth", "--out", str(out), "--format", "folder", "--scale", "0.25", "--quiet"]
    segments = [
        "--reference-frames",
        "1",
        "--static-frames",
        "1",
        "--move-frames",
        "2",
        "--switch-frames",
        "0",
        "--dim-frames",
        "0",
    ]
    assert main([*args, *segments, "--lights", "1", "--white", "--seed", "5"]) == 0
    truth = load_truth(out)
    assert len(truth.frames) == 4 and len(truth.lights) == 1 and truth.seed == 5
    assert truth.lights[0].cct_k is None
    assert "recording_tum" in capsys.readouterr().out
    assert main([*args, "--lights", "0"]) == 2
    assert "lights" in capsys.readouterr().err
