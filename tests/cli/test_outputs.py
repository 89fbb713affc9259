"""Output paths: checked before any work, one line and exit 2 when unusable; temporaries
removed on errors, SIGTERM and the next run; folder outputs say whether they are complete."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lightest.atomic import write_atomic
from lightest.cli import main
from lightest.cli.options import MANIFEST, writable_file

DEFAULT = Path(__file__).resolve().parents[2] / "recordings" / "default"
RECORDING = str(DEFAULT / "recording.db3")
#: A pid no process has (above Linux's largest pid_max), for a killed run's temporaries.
GONE = 999_999_999


def _bad_paths(tmp: Path) -> dict[str, tuple[Path, str]]:
    """Unusable output paths by kind, and what the error says (tests may run as root, where
    a read-only folder is still writable: /proc and /sys are not)."""
    (tmp / "a_folder").mkdir()
    (tmp / "a_file").write_text("not a folder")
    return {
        "folder": (tmp / "a_folder", "is a folder"),
        "file": (tmp / "a_file", "is a file"),
        "under_file": (tmp / "a_file" / "deeper" / "x", "a_file is a file, not a folder"),
        "proc": (Path("/proc/lightest-test/x"), "cannot create files in /proc"),
        "sys": (Path("/sys/lightest-test"), "cannot create files in /sys"),
        "long_name": (tmp / ("n" * 300) / "x", "File name too long"),
    }


#: Each output option: the command line around it, and whether it names a file or a folder.
OUTPUTS = {
    "estimate --out": (["estimate", RECORDING, "--out", "{}"], "file"),
    "estimate --viz": (["estimate", RECORDING, "--out", "{tmp}/o.jsonl", "--viz", "{}"], "dir"),
    "estimate --cache": (["estimate", RECORDING, "--out", "{tmp}/o.jsonl", "--cache", "{}"], "dir"),
    "sun --out": (["sun", RECORDING, "--out", "{}"], "file"),
    "sun --viz": (["sun", RECORDING, "--out", "{tmp}/o.jsonl", "--viz", "{}"], "dir"),
    "sun --shadows": (["sun", RECORDING, "--out", "{tmp}/o.jsonl", "--shadows", "{}"], "dir"),
    "ratio --out": (["ratio", RECORDING, "--out", "{}"], "dir"),
    "render --out": (
        ["render", RECORDING, "--objects", str(DEFAULT / "scene.json"), "--out", "{}"],
        "dir",
    ),
    "composite --out": (
        ["composite", "--objects", str(DEFAULT / "scene.json"), "--out", "{}"],
        "dir",
    ),
    "synth --out": (["synth", "--out", "{}"], "dir"),
    "serve --cache": (["serve", RECORDING, "--cache", "{}"], "dir"),
}


@pytest.mark.parametrize("kind", ["folder_or_file", "under_file", "proc", "sys", "long_name"])
@pytest.mark.parametrize("output", OUTPUTS)
def test_unusable_output_is_one_line_exit_2_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], output: str, kind: str
) -> None:
    bad = _bad_paths(tmp_path)
    template, expects = OUTPUTS[output]
    if kind == "folder_or_file":
        kind = "folder" if expects == "file" else "file"
    path, problem = bad[kind]
    before = sorted(tmp_path.rglob("*"))
    args = [arg.format(path, tmp=tmp_path) for arg in template]
    start = time.monotonic()
    assert main(args) == 2
    # The set-up (reference, plane, shadow maps) takes seconds: the check comes before it.
    assert time.monotonic() - start < 1.0
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"lightest {output.split()[0]}: error: {output.split()[1]} {path}:")
    assert problem in line
    assert sorted(tmp_path.rglob("*")) == before, "no folder, cache or temporary appeared"


def test_missing_folders_are_created(tmp_path: Path) -> None:
    out = tmp_path / "new" / "deeper" / "sun.jsonl"
    writable_file(out, "--out")
    assert not (tmp_path / "new").exists(), "the writer creates them, once the work is done"


def test_stale_temporaries_of_the_same_output_only_are_removed(tmp_path: Path) -> None:
    out = tmp_path / "lights.jsonl"
    stale = tmp_path / f".lights.jsonl.{GONE}.abcd_123.partial"
    stale_dir = tmp_path / f".lights.jsonl.{GONE}.efgh_456.partial"
    running = tmp_path / f".lights.jsonl.{os.getpid()}.abcd_123.partial"
    others = [
        tmp_path / f".other.jsonl.{GONE}.abcd_123.partial",
        tmp_path / ".lights.jsonl.notes",
        tmp_path / "lights.jsonl.partial",
    ]
    for path in [stale, running, *others]:
        path.write_text("x")
    stale_dir.mkdir()
    (stale_dir / "lights.jsonl").write_text("x")
    writable_file(out, "--out")
    assert not stale.exists() and not stale_dir.exists()
    assert running.exists() and all(p.exists() for p in others)


def _ratio(out: Path) -> list[str]:
    return ["ratio", RECORDING, "--out", str(out), "--frames", "0:3", "--reference-frames", "0:2"]


def test_a_folder_output_is_complete_only_after_a_complete_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "ratio"
    out.mkdir()
    (out / "ratio_00099.png").write_bytes(b"an earlier run's")
    (out / f".ratio_00000.npy.{GONE}.abcd_123.partial").write_bytes(b"a killed run's")
    assert main(_ratio(out)) == 0
    manifest = json.loads((out / MANIFEST).read_text())
    written = [f"ratio_{i:05d}.{ext}" for i in range(3) for ext in ("npy", "png")]
    assert manifest == {"command": ["lightest", *_ratio(out)], "complete": True, "files": written}
    assert sorted(p.name for p in out.iterdir()) == sorted([*written, MANIFEST, "ratio_00099.png"])
    old = {name: (out / name).read_bytes() for name in written}
    # A run failing midway: the manifest says so, what it did not reach stays, no temporary.
    import lightest.cli.ratio

    calls = []

    def fail_on_the_third(path: Path, array: object) -> None:
        calls.append(path)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        write_atomic(path, lambda stream: stream.write(b"new"))

    monkeypatch.setattr(lightest.cli.ratio, "save_npy", fail_on_the_third)
    with pytest.raises(OSError, match="No space"):
        main(_ratio(out))
    assert json.loads((out / MANIFEST).read_text())["complete"] is False
    assert (out / "ratio_00002.npy").read_bytes() == old["ratio_00002.npy"]
    assert not [p for p in out.iterdir() if p.name.endswith(".partial")]


def test_sigterm_exits_143_and_leaves_no_temporary_and_the_old_output(tmp_path: Path) -> None:
    out, viz, cache = tmp_path / "lights.jsonl", tmp_path / "viz", tmp_path / "cache"
    command = [sys.executable, "-m", "lightest", "estimate", RECORDING, "--out", str(out)]
    command += ["--cache", str(cache), "--quiet"]
    # A first run fills the cache; the second, drawing --viz and logging --rerun, is slower
    # per frame.
    assert subprocess.run(command, capture_output=True, timeout=300).returncode == 0
    out.write_text("the previous output\n")
    stale = tmp_path / f".lights.jsonl.{GONE}.abcd_123.partial"
    stale.write_text("a killed run's")
    rrd = tmp_path / "run.rrd"
    process = subprocess.Popen(
        [*command, "--viz", str(viz), "--rerun", str(rrd)], stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".lights.jsonl.*.partial")) or stale.exists():
        assert process.poll() is None, process.stderr.read() if process.stderr else ""
        assert time.monotonic() < deadline
        time.sleep(0.005)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "Traceback" not in stderr
    assert out.read_text() == "the previous output\n"
    assert not rrd.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    assert not [p for p in cache.iterdir() if p.name.endswith(".partial")]
    assert json.loads((viz / MANIFEST).read_text())["complete"] is False
    assert not [p for p in viz.iterdir() if p.name.endswith(".partial")]
