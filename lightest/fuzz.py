"""Seeded hostile inputs for the command line: ``python -m lightest.fuzz --variants N``.

Small valid recordings of every format the readers take are damaged (truncated, bits
flipped, ranges zeroed, files deleted or duplicated, metadata rewritten), given with bad
argument values or unusable output paths, and each variant runs the real ``lightest`` in a
subprocess. A run behaves when it copes (exit 0, its outputs complete) or refuses (exit 2,
one error line naming the file or option, no traceback); anything else is a defect: a
traceback, another exit code, a signal, a hang past the timeout, a temporary left behind or
an input changed (recordings are opened read-only). Variant ``i`` of seed ``s`` is the same
on every machine, so a defect is reproduced by ``--seed s --only i``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Sequence

__all__ = [
    "Outcome",
    "Variant",
    "build_seeds",
    "checksums",
    "judge",
    "make_variant",
    "run_variant",
    "run_variants",
    "table",
]

#: The commands that read a recording, and those that only take options (``composite`` runs
#: until stopped, so only its refusals are tried; ``bench`` is never run here).
RECORDING_COMMANDS = ("info", "ratio", "estimate", "render", "sun", "serve")
COMMANDS = (*RECORDING_COMMANDS, "synth", "composite")
#: Every format the readers take: the writer's formats and the Open3D/Redwood folder.
FORMATS = ("db3", "bag", "ros1", "ros2", "folder", "redwood")
#: The scene the valid render and composite runs use.
SCENE = Path(__file__).resolve().parents[1] / "recordings" / "default" / "scene.json"
#: A logging line (``lightest.cli.main``'s format), the one kind of stderr line besides the error.
_LOG_LINE = re.compile(r"(DEBUG|INFO|WARNING|ERROR|CRITICAL) [\w.]+: ")
#: A progress bar's line (tqdm), the other kind.
_PROGRESS = re.compile(r".*\d+%\|.*\| *\d+/\d+ \[")
_TEMPORARY = re.compile(r"^\..+\.\d+\.[a-z0-9_]{8}\.partial$")
#: The address space of a run: enough for a tiny recording many times over, not for a
#: request that would take the machine's memory.
_MEMORY_LIMIT = 8 << 30

#: Hostile values of each kind of option.
_RANGES = (
    "5:2",
    "-1:3",
    "3:3",
    "nan:",
    ":inf",
    "1e309:",
    "99999999999999999999:",
    ":",
    "a:b",
    "3",
    "",
    "0:1",
    "2:99999999",
    "100:200",
    "0:-1",
    "1:2:3",
    "\u0663:\u0664",
)
_COUNTS = (
    "0",
    "-1",
    "-99999999999999999999",
    "nan",
    "inf",
    "1e9",
    "2.5",
    "",
    "0x10",
    "99999999999999999999",
    "1000000000",
)
_REALS = ("nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "1e-320", "", "x", "1,5")
_VECTORS = ("0,0,0", "nan,1,0", "1,2", "a,b,c", "1e309,0,0", "1,2,3,4", "", ",,", "inf,0,0")
_DATES = ("2026-02-30", "junk", "99999-01-01", "0000-00-00", "2026-13-01", "", "31 Febtober")
_REFERENCES = ("nope.png", "/dev/null", ".", "r" * 300, "/proc/self/status", "scene.json")
_STREAMS = ("", "a/b", "**", "$*", "a b", "x" * 5000, "?", "#")
_ENDPOINTS = ("junk", "tcp/999.0.0.1:1", "tcp/127.0.0.1:99999", "udp/", "tcp/[::1", "", "tls/x:1")
_TEXTS = (
    b"",
    b"\x00" * 64,
    b"{",
    b"[]",
    b'{"a": NaN}',
    b"null",
    b"\xff\xfe\xfd",
    b"- - -\n:\n",
    b'{"objects": 5}',
    b"1e999999",
)

#: Each command's options that take a value: the hostile values tried for it.
OPTIONS: dict[str, dict[str, Sequence[str]]] = {
    "info": {"--color-topic": ("/nope", "", "\udcff"), "--depth-topic": ("/nope", "")},
    "ratio": {
        "--frames": _RANGES,
        "--reference": _REFERENCES,
        "--reference-frames": _RANGES,
        "--geometry-frames": _RANGES,
        "--eps-r": _REALS,
        "--eps-l": _REALS,
        "--variant": ("bogus", ""),
        "--color-topic": ("/nope",),
    },
    "estimate": {
        "--frames": _RANGES,
        "--reference": _REFERENCES,
        "--reference-frames": _RANGES,
        "--max-lights": _COUNTS,
        "--candidates": _COUNTS,
        "--pool": _COUNTS,
        "--budget": _COUNTS,
        "--lag": _COUNTS,
        "--depth-topic": ("/nope",),
    },
    "render": {
        "--frames": _RANGES,
        "--reference": _REFERENCES,
        "--objects": ("nope.json", ".", "/dev/null"),
        "--reference-frames": _RANGES,
        "--exposure": _REALS,
    },
    "sun": {
        "--lat": _REALS,
        "--lon": _REALS,
        "--date": _DATES,
        "--north": _VECTORS,
        "--up": _VECTORS,
    },
    "serve": {
        "--frames": _RANGES,
        "--stream": _STREAMS,
        "--listen": _ENDPOINTS,
        "--budget": _COUNTS,
        "--wait-subscriber": _REALS,
        "--connect": _ENDPOINTS,
        "--config": ("nope.json5", ".", "/dev/null", "in/scene.json", "in/truth.json"),
    },
    "synth": {
        "--scale": (*_REALS, "1e-9", "100"),
        "--lights": _COUNTS,
        "--occluders": _COUNTS,
        "--light-radius": _REALS,
        "--exposure-jitter": _REALS,
        "--seed": ("-1", "2e70", str(2**70), "x"),
        "--static-frames": ("-1", "x", ""),
        "--format": ("bogus",),
        "--preset": ("bogus",),
    },
    "composite": {
        "--exposure": ("nan", "inf", "-1", "x"),
        "--connect": ("junk", "udp/", ""),
        "--stream": ("", "a/b", "**", "$*"),
    },
}
#: Each command's output options, and what each names: a file, a folder with a manifest, a
#: cache folder or synth's recording folder.
OUTPUTS: dict[str, dict[str, str]] = {
    "info": {},
    "ratio": {"--out": "dir"},
    "estimate": {"--out": "file", "--viz": "dir", "--cache": "cache"},
    "render": {"--out": "dir", "--cache": "cache"},
    "sun": {"--out": "file", "--shadows": "dir", "--viz": "dir"},
    "serve": {"--cache": "cache"},
    "synth": {"--out": "synth"},
    "composite": {"--out": "dir"},
}
#: What is done to one file of a recording (or its truth.json, or scene.json).
DAMAGES = (
    "truncate",
    "flip_bits",
    "zero_range",
    "random_range",
    "append",
    "empty",
    "delete",
    "duplicate",
    "text",
)
#: Recording paths that are no recording, or an odd name of one.
BAD_RECORDING_PATHS = (
    "missing",
    "empty_folder",
    "dev_null",
    "dev_zero",
    "long_name",
    "long_path",
    "non_utf8",
    "folder_of_junk",
    "empty_file",
)
#: Output paths no run can write, and odd ones it may (the input itself, missing folders
#: above it, a name that is not UTF-8).
UNUSABLE_OUTPUTS = ("existing_other", "under_file", "proc", "sys", "long_name")
ODD_OUTPUTS = ("input", "missing_parent", "non_utf8")


@dataclass(frozen=True)
class Variant:
    """One hostile run: the arguments after ``lightest`` and what a refusal must name."""

    seed: int
    index: int
    command: str
    fmt: str
    family: str
    what: str
    argv: list[str]
    names: tuple[str, ...]
    outputs: tuple[tuple[str, str], ...]
    folder: Path
    timeout: float

    def command_line(self) -> str:
        """The run as a shell would type it (from the variant's folder)."""
        words = ["python", "-m", "lightest", *self.argv]
        return " ".join(_quote(word) for word in words)


@dataclass(frozen=True)
class Outcome:
    """How a variant ended: ``coped``, ``refused`` or ``defect`` (``why`` says which)."""

    variant: Variant
    verdict: str
    why: str
    returncode: int | None
    stderr: str = field(repr=False)

    @property
    def behaved(self) -> bool:
        return self.verdict != "defect"


def _quote(word: str) -> str:
    text = word.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    if text and re.fullmatch(r"[\w./:=,+-]+", text):
        return text
    return "'" + text.replace("'", "'\\''")[:200] + ("...'" if len(text) > 200 else "'")


# --- seeds: small valid recordings ---------------------------------------------------------


def build_seeds(root: Path) -> dict[str, Path]:
    """A four-frame quarter-scale synthetic recording of each of :data:`FORMATS` in
    ``root/<format>/`` with its ``truth.json`` (two reference frames); the recordings' paths."""
    from lightest.recordings import open_source
    from lightest.recordings.folders import write_folder
    from lightest.recordings.source import RecordingContent
    from lightest.synth import PRESETS, generate_scene, write_synth

    config = PRESETS["default"].replace(
        reference_frames=2,
        static_frames=2,
        move_frames=0,
        switch_frames=0,
        dim_frames=0,
        scale=0.25,
    )
    scene = generate_scene(config, 0)
    seeds = {}
    for fmt in FORMATS[:-1]:
        seeds[fmt] = write_synth(root / fmt, scene, fmt=fmt, progress=False)
    redwood = root / "redwood"
    source = open_source(seeds["folder"])
    try:
        pairs = zip(source.color_images(), source.depth_images(), strict=True)
        write_folder(
            redwood / "recording_redwood", RecordingContent(source.info, pairs), layout="redwood"
        )
    finally:
        source.close()
    shutil.copy(root / "folder" / "truth.json", redwood / "truth.json")
    seeds["redwood"] = redwood / "recording_redwood"
    for fmt in FORMATS:
        shutil.copy(SCENE, root / fmt / "scene.json")
    return seeds


# --- variants --------------------------------------------------------------------------------


def make_variant(
    seed: int, index: int, seeds: dict[str, Path], work: Path, *, timeout: float = 90.0
) -> Variant:
    """Variant ``index`` of ``seed``: its files made in ``work/NNNNN``, nothing run yet."""
    rng = np.random.default_rng([seed, index])
    folder = work / f"{index:05d}"
    fmt = str(rng.choice(FORMATS))
    shutil.copytree(seeds[fmt].parent, folder / "in", symlinks=True)
    (folder / "out").mkdir()
    recording = folder / "in" / seeds[fmt].name
    command = str(rng.choice(COMMANDS))
    family = str(rng.choice(("recording", "argument", "output", "path")))
    if command not in RECORDING_COMMANDS and family in ("recording", "path"):
        family = "objects" if command == "composite" else "argument"
    if not OUTPUTS[command] and family == "output":
        family = "recording"
    argv, outputs = _valid_run(command, recording, folder, rng, index)
    names: tuple[str, ...] = ()
    if family == "recording":
        what, names = _damage(rng, recording, folder / "in")
    elif family == "argument":
        option = str(rng.choice(list(OPTIONS[command])))
        value = str(rng.choice(list(OPTIONS[command][option])))
        argv = _set_option(argv, option, value)
        what, names = f"{option} {value[:40]!r}", (option, *([value] if value else []))
    elif family == "output":
        option = str(rng.choice(list(OUTPUTS[command])))
        kinds: tuple[str, ...] = UNUSABLE_OUTPUTS
        if command != "composite":  # one that can write waits for a stream
            kinds += ODD_OUTPUTS[1:] if command == "synth" else ODD_OUTPUTS  # synth has no input
        kind = str(rng.choice(kinds))
        path = _bad_output(kind, OUTPUTS[command][option], folder, recording, rng)
        replaced = _option_value(argv, option)
        argv = _set_option(argv, option, path)
        outputs = tuple((p, k) for p, k in outputs if p != replaced)
        outputs = (*outputs, (path, OUTPUTS[command][option]))
        what, names = f"{option} {kind}", (option,)
    else:
        kind, path = _bad_recording_path(rng, recording, folder)
        argv[1] = path
        what, names = f"recording {kind}", ("recording", Path(path).name[:60] or path)
    if family == "objects":
        # A valid composite waits for a stream for ever: its damage is to its objects.
        objects = folder / "in" / "scene.json"
        objects.write_bytes(_TEXTS[int(rng.integers(len(_TEXTS)))])
        what, names = "--objects damaged", ("--objects", "scene.json")
    if family == "recording" and "scene.json" in what:
        names = (*names, "--objects")
    return Variant(
        seed,
        index,
        command,
        fmt,
        family,
        what,
        argv,
        (*names, recording.name),
        outputs,
        folder,
        20.0 if command == "composite" else timeout,
    )


def _valid_run(
    command: str, recording: Path, folder: Path, rng: np.random.Generator, index: int
) -> tuple[list[str], tuple[tuple[str, str], ...]]:
    """A run of ``command`` on the pristine seed that exits 0, and its outputs."""
    rec, out, objects = str(recording), folder / "out", str(folder / "in" / "scene.json")
    if command == "info":
        return ["info", rec, *(["--json"] if rng.random() < 0.5 else [])], ()
    if command == "ratio":
        return ["ratio", rec, "--out", f"{out}/ratio"], ((f"{out}/ratio", "dir"),)
    if command == "estimate":
        argv = ["estimate", rec, "--out", f"{out}/lights.jsonl", "--quiet", "--candidates", "64"]
        return argv, ((f"{out}/lights.jsonl", "file"),)
    if command == "render":
        argv = ["render", rec, "--objects", objects, "--out", f"{out}/render", "--quiet"]
        return argv, ((f"{out}/render", "dir"),)
    if command == "sun":
        return ["sun", rec, "--out", f"{out}/sun.jsonl"], ((f"{out}/sun.jsonl", "file"),)
    if command == "serve":
        port = 20000 + (index * 7919 + int(rng.integers(1000))) % 20000
        argv = ["serve", rec, "--as-fast-as-possible", "--listen", f"tcp/127.0.0.1:{port}"]
        return argv, ()
    if command == "synth":
        argv = [
            "synth",
            "--out",
            f"{out}/synth",
            "--scale",
            "0.125",
            "--quiet",
            "--format",
            str(rng.choice(("db3", "bag", "ros1", "ros2", "folder"))),
        ]
        for segment in ("reference", "static", "move", "switch", "dim"):
            argv += [f"--{segment}-frames", "1" if segment in ("reference", "static") else "0"]
        return argv, ((f"{out}/synth", "synth"),)
    argv = [
        "composite",
        "--objects",
        objects,
        "--out",
        f"{out}/composite",
        "--connect",
        "tcp/127.0.0.1:9",
    ]
    return argv, ()


def _option_value(argv: list[str], option: str) -> str | None:
    return argv[argv.index(option) + 1] if option in argv else None


def _set_option(argv: list[str], option: str, value: str) -> list[str]:
    """``argv`` with ``option`` given ``value`` (attached with ``=``, so that values starting
    with a minus stay values), replacing what it had."""
    out, skip = [], False
    for word in argv:
        if skip:
            skip = False
        elif word == option:
            skip = True
        else:
            out.append(word)
    return [*out, f"{option}={value}"]


def _files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file())


def _damage(rng: np.random.Generator, recording: Path, inputs: Path) -> tuple[str, tuple[str, ...]]:
    """Damage one file of the recording (or its truth.json or scene.json) in place."""
    files = _files(recording) if recording.is_dir() else [recording]
    extras = [inputs / "truth.json", inputs / "scene.json"]
    target = extras[int(rng.integers(2))] if rng.random() < 0.2 else files[rng.integers(len(files))]
    data = bytearray(target.read_bytes())
    how = str(rng.choice(DAMAGES))
    if how == "delete":
        target.unlink()
    elif how == "duplicate":
        twin = target.with_name(f"{target.stem}_copy{target.suffix}")
        shutil.copy(target, twin)
        _list_twin(target, twin)
    elif how == "text":
        target.write_bytes(_TEXTS[int(rng.integers(len(_TEXTS)))])
    else:
        target.write_bytes(_mangled(rng, data, how))
    relative = target.relative_to(inputs)
    return f"{how} {relative}", (target.name, recording.name, *relative.parts)


def _list_twin(target: Path, twin: Path) -> None:
    """A duplicated TUM frame listed once more, with the same timestamp as the original."""
    listing = target.parent.parent / f"{target.parent.name}.txt"
    if target.parent.name in ("rgb", "depth") and listing.is_file():
        stamp = target.stem
        with listing.open("a", encoding="utf-8") as stream:
            stream.write(f"{stamp} {target.parent.name}/{twin.name}\n")


def _mangled(rng: np.random.Generator, data: bytearray, how: str) -> bytes:
    size = len(data)
    if how == "truncate":
        return bytes(data[: int(rng.integers(size + 1))])
    if how == "append":
        return bytes(data) + rng.bytes(int(rng.integers(1, 4096)))
    if how == "empty" or not size:
        return b""
    if how == "flip_bits":
        for _ in range(int(rng.integers(1, 64))):
            data[rng.integers(size)] ^= 1 << int(rng.integers(8))
        return bytes(data)
    start = int(rng.integers(size))
    stop = min(size, start + int(rng.integers(1, max(2, size // 4))))
    data[start:stop] = bytes(stop - start) if how == "zero_range" else rng.bytes(stop - start)
    return bytes(data)


def _bad_output(
    kind: str, expects: str, folder: Path, recording: Path, rng: np.random.Generator
) -> str:
    """An output path of ``kind`` for an option that names a file or a folder."""
    out = folder / "out"
    if kind == "existing_other":
        if expects == "file":
            (out / "a_folder").mkdir(exist_ok=True)
            return str(out / "a_folder")
        (out / "a_file").write_text("not a folder")
        return str(out / "a_file")
    if kind == "under_file":
        (out / "a_file").write_text("not a folder")
        return str(out / "a_file" / "deeper" / "x")
    if kind == "proc":
        return "/proc/lightest-fuzz/x"
    if kind == "sys":
        return "/sys/lightest-fuzz"
    if kind == "long_name":
        return str(out / ("n" * int(rng.choice((256, 300, 5000)))))
    if kind == "input":
        return str(recording if rng.random() < 0.5 else recording.parent)
    if kind == "missing_parent":
        return str(out / "new" / "deeper" / ("x.jsonl" if expects == "file" else "x"))
    return str(out / "caf\udce9")


def _bad_recording_path(rng: np.random.Generator, recording: Path, folder: Path) -> tuple[str, str]:
    """A recording path that is missing, not a recording, too long or not UTF-8."""
    kind = str(rng.choice(BAD_RECORDING_PATHS))
    if kind == "missing":
        return kind, str(folder / "in" / "nope.bag")
    if kind == "empty_folder":
        (folder / "in" / "empty").mkdir()
        return kind, str(folder / "in" / "empty")
    if kind in ("dev_null", "dev_zero"):
        return kind, f"/dev/{kind[4:]}"
    if kind == "long_name":
        return kind, str(folder / "in" / ("r" * 300))
    if kind == "long_path":
        return kind, str(folder / "/".join(["d" * 200] * 25))
    if kind == "non_utf8":
        renamed = recording.with_name("rec\udcff" + recording.suffix)
        recording.rename(renamed)
        return kind, str(renamed)
    if kind == "folder_of_junk":
        junk = folder / "in" / "junk"
        junk.mkdir()
        for name in ("rgb.txt", "depth.txt", "metadata.yaml", "x.db3"):
            (junk / name).write_bytes(rng.bytes(int(rng.integers(0, 200))))
        return kind, str(junk)
    (folder / "in" / "empty.db3").write_bytes(b"")
    return kind, str(folder / "in" / "empty.db3")


# --- running and judging ---------------------------------------------------------------------


def checksums(folder: Path) -> dict[str, str]:
    """Each file under ``folder``: its relative path and SHA-256."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in _files(folder)
    }


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (_MEMORY_LIMIT, _MEMORY_LIMIT))


def run_variant(variant: Variant) -> Outcome:
    """Run ``variant`` in a subprocess (its own session, killed whole on a timeout)."""
    inputs = variant.folder / "in"
    before = checksums(inputs)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    argv = [sys.executable, "-m", "lightest", *variant.argv]
    with subprocess.Popen(
        [os.fsencode(word) for word in argv],
        cwd=variant.folder,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=_limit_memory,
    ) as process:
        try:
            stdout, stderr = process.communicate(timeout=variant.timeout)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            stdout, stderr = process.communicate()
            return _outcome(variant, "defect", f"hang past {variant.timeout:.0f} s", None, stderr)
    return judge(variant, process.returncode, stdout, stderr, before)


def judge(
    variant: Variant, code: int, stdout: bytes, stderr: bytes, before: dict[str, str]
) -> Outcome:
    """The verdict on a finished run of ``variant`` whose input folder held ``before``
    (relative path: SHA-256) when it started."""
    inputs = variant.folder / "in"
    text = stderr.decode("utf-8", "backslashreplace")
    if "Traceback" in text or b"Traceback" in stdout:
        return _outcome(variant, "defect", "traceback", code, stderr)
    after = checksums(inputs) if inputs.exists() else {}
    changed = sorted(name for name, digest in before.items() if after.get(name) != digest)
    if changed:
        return _outcome(variant, "defect", f"input changed: {changed[0]}", code, stderr)
    added = [name for name in after.keys() - before.keys() if not _is_output(variant, name)]
    if added:
        return _outcome(variant, "defect", f"input added: {added[0]}", code, stderr)
    left = [p for p in variant.folder.rglob("*") if _TEMPORARY.match(p.name)]
    if left:
        return _outcome(variant, "defect", f"temporary left: {left[0].name}", code, stderr)
    if code == 0:
        missing = [path for path, kind in variant.outputs if not _complete(Path(path), kind)]
        if missing:
            return _outcome(variant, "defect", f"exit 0, incomplete {missing[0]}", code, stderr)
        return _outcome(variant, "coped", "exit 0", code, stderr)
    if code != 2:
        return _outcome(variant, "defect", f"exit {code}", code, stderr)
    lines = [
        line
        for line in text.splitlines()
        if line.strip() and not _LOG_LINE.match(line) and not _PROGRESS.match(line)
    ]
    if len(lines) != 1:
        return _outcome(variant, "defect", f"exit 2 with {len(lines)} error lines", code, stderr)
    if not re.match(rf"lightest {variant.command}: error: ", lines[0]):
        return _outcome(variant, "defect", "exit 2, not a lightest error line", code, stderr)
    shown = lines[0].casefold()
    if not any(_shown(name).casefold() in shown for name in variant.names):
        return _outcome(variant, "defect", "exit 2, names no file or option", code, stderr)
    return _outcome(variant, "refused", "exit 2", code, stderr)


def _is_output(variant: Variant, name: str) -> bool:
    """Whether the input file ``name`` (relative) lies in one of the run's output folders."""
    path = variant.folder / "in" / name
    given = [_option_value_attached(variant.argv, option) for option in OUTPUTS[variant.command]]
    return any(value and Path(value) in path.parents for value in given)


def _option_value_attached(argv: list[str], option: str) -> str | None:
    """The value of ``option``, given as ``OPTION VALUE`` or ``OPTION=VALUE``."""
    for word in argv:
        if word.startswith(f"{option}="):
            return word.partition("=")[2]
    return _option_value(argv, option)


def _shown(name: str) -> str:
    """``name`` as an error line shows it (stderr escapes what is not UTF-8)."""
    return name.encode("utf-8", "backslashreplace").decode()


def _outcome(variant: Variant, verdict: str, why: str, code: int | None, stderr: bytes) -> Outcome:
    return Outcome(variant, verdict, why, code, stderr.decode("utf-8", "backslashreplace"))


def _complete(path: Path, kind: str) -> bool:
    """A file output is there, a cache folder too, synth's folder holds a truth.json, a
    folder output's manifest says it is complete."""
    if kind == "file":
        return path.is_file()
    if kind == "cache":
        return path.is_dir()
    if kind == "synth":
        return (path / "truth.json").is_file()
    try:
        manifest = json.loads((path / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return manifest.get("complete") is True


def run_variants(
    seed: int,
    indices: Iterable[int],
    work: Path,
    *,
    jobs: int = 2,
    timeout: float = 90.0,
    keep: bool = False,
    done: Callable[[Outcome], None] | None = None,
) -> list[Outcome]:
    """Build the seeds in ``work``, then make and run each variant, ``jobs`` at a time; a
    variant's folder is removed once it behaved unless ``keep``."""
    seeds = build_seeds(work / "seeds")

    def one(index: int) -> Outcome:
        outcome = run_variant(make_variant(seed, index, seeds, work, timeout=timeout))
        if outcome.behaved and not keep:
            shutil.rmtree(outcome.variant.folder, ignore_errors=True)
        if done is not None:
            done(outcome)
        return outcome

    with ThreadPoolExecutor(jobs) as pool:
        return list(pool.map(one, indices))


def table(outcomes: Sequence[Outcome]) -> str:
    """Tried, coped, refused, behaved and defects per command, then the defects' reproducers."""
    rows = [
        f"{'command':<10} {'tried':>6} {'coped':>6} {'refused':>8} {'behaved':>8} {'defects':>8}"
    ]
    for command in (*COMMANDS, "all"):
        mine = [o for o in outcomes if command in ("all", o.variant.command)]
        verdicts = Counter(o.verdict for o in mine)
        rows.append(
            f"{command:<10} {len(mine):>6} {verdicts['coped']:>6} {verdicts['refused']:>8} "
            f"{verdicts['coped'] + verdicts['refused']:>8} {verdicts['defect']:>8}"
        )
    for o in outcomes:
        if not o.behaved:
            v = o.variant
            tail = o.stderr.strip().splitlines()[-1:] or [""]
            rows.append(
                f"DEFECT seed {v.seed} variant {v.index} ({v.command}, {v.family}: "
                f"{_shown(v.what)}): {_shown(o.why)}\n  {v.command_line()}\n"
                f"  stderr: {tail[0][:300]}"
            )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lightest.fuzz", description=__doc__)
    parser.add_argument("--variants", type=int, default=3000, help="variants to run")
    parser.add_argument("--seed", type=int, default=0, help="the variants' seed (default 0)")
    parser.add_argument("--only", type=int, nargs="+", metavar="ID", help="just these variants")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    parser.add_argument("--timeout", type=float, default=90.0, help="seconds a run may take")
    parser.add_argument("--work", type=Path, help="keep every variant's files here")
    args = parser.parse_args(argv)
    indices = args.only or range(args.variants)
    with tempfile.TemporaryDirectory(prefix="lightest-fuzz-") as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)

        def done(outcome: Outcome) -> None:
            v = outcome.variant
            print(
                f"{v.index:>5} {v.command:<9} {outcome.verdict:<7} {v.family}: "
                f"{_shown(v.what)} ({_shown(outcome.why)})",
                flush=True,
            )

        outcomes = run_variants(
            args.seed,
            indices,
            work,
            jobs=args.jobs,
            timeout=args.timeout,
            keep=args.work is not None,
            done=done,
        )
    print(table(outcomes))
    return 1 if any(not o.behaved for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
