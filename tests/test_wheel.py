"""The wheel built from the checkout works on its own, run from another folder with no
``LIGHTEST_SHADERS``: its shaders, schemas and zenoh config travel inside it.

The wheel is built offline (``--no-build-isolation``: the dev extra brings setuptools) from a
copy of the sources, so the checkout gets no ``build/``. It is installed with ``--no-deps``
into a fresh venv without system site-packages, and the dependencies come from this
interpreter's site-packages through one ``.pth`` file there. A folder named in a ``.pth`` file
is only appended to ``sys.path``: the ``.pth`` files inside it are not run, so the editable
install's finder (``__editable__.lightest-*.pth``) never loads, and the venv's own
site-packages, earlier on ``sys.path``, gives ``lightest`` and ``app`` from the wheel. The test
checks that from ``lightest.__file__`` and ``app.__file__``, and that the wheel holds every
module of the checkout (pyproject.toml lists the packages by hand).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "recordings" / "default"

#: What the build reads: pyproject.toml, the readme and the folders it packages.
SOURCES = ("pyproject.toml", "README.md", "lightest", "app", "shaders")

#: Where each checkout folder lands in the wheel.
LAYOUT = {"lightest": "lightest", "app": "app", "shaders": "lightest/shaders"}

PROBE = """
import json
import app.compositor, app.estimator, lightest
from lightest.gl import shader_dir
from lightest.service.serve import DEFAULT_CONFIG
print(json.dumps({
    "lightest": lightest.__file__,
    "app": app.__file__,
    "shaders": str(shader_dir()),
    "zenoh_config": DEFAULT_CONFIG.is_file(),
}))
"""


def _run(*args: str | Path, cwd: Path, env: dict[str, str] | None = None) -> str:
    result = subprocess.run(
        [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, f"{args}: {result.stderr[-3000:]}"
    return result.stdout


def _build_wheel(tmp_path: Path) -> Path:
    src, dist = tmp_path / "src", tmp_path / "dist"
    src.mkdir()
    for name in SOURCES:
        if (REPO / name).is_dir():
            ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
            shutil.copytree(REPO / name, src / name, ignore=ignore)
        else:
            shutil.copy2(REPO / name, src / name)
    pip = (sys.executable, "-m", "pip", "--disable-pip-version-check")
    _run(*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-w", dist, src, cwd=src)
    (wheel,) = dist.glob("lightest-*.whl")
    return wheel


def _venv_with_wheel(tmp_path: Path, wheel: Path) -> tuple[Path, Path]:
    """A venv holding the wheel, and its site-packages; dependencies from this interpreter's."""
    venv = tmp_path / "venv"
    _run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp_path)
    python = venv / "bin" / "python"
    site = Path(
        _run(
            python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))", cwd=tmp_path
        ).strip()
    )
    ours = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    (site / "lightest-test-dependencies.pth").write_text("\n".join(sorted(ours)) + "\n")
    pip = (sys.executable, "-m", "pip", "--disable-pip-version-check", "--python", python)
    _run(*pip, "install", "--no-deps", "--no-index", wheel, cwd=tmp_path)
    return venv, site


def test_wheel_holds_every_module_and_the_shaders(tmp_path: Path) -> None:
    wheel = _build_wheel(tmp_path)
    names = set(zipfile.ZipFile(wheel).namelist())
    for folder, target in LAYOUT.items():
        for path in (REPO / folder).rglob("*"):
            if path.suffix in {".py", ".vert", ".frag", ".geom", ".json", ".json5"}:
                assert f"{target}/{path.relative_to(REPO / folder).as_posix()}" in names
    assert "lightest/synth/data/gravel.png" in names
    assert not any(name.startswith(("shaders/", "lightest/data/")) for name in names)

    venv, site = _venv_with_wheel(tmp_path, wheel)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in {"PYTHONPATH", "LIGHTEST_SHADERS"}}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")  # no cached shadow maps: the shaders run
    probe = json.loads(_run(venv / "bin" / "python", "-c", PROBE, cwd=elsewhere, env=env))
    for key in ("lightest", "app", "shaders"):
        assert Path(probe[key]).is_relative_to(site), probe
    assert probe["zenoh_config"]

    lightest = venv / "bin" / "lightest"
    info = _run(lightest, "info", DEFAULT, cwd=elsewhere, env=env)
    assert "format      librealsense-ros2" in info
    assert "--publish-frames" in _run(lightest, "serve", "--help", cwd=elsewhere, env=env)
    out = elsewhere / "lights.jsonl"
    frames = ("--frames", "6:9", "--out", out, "--quiet")
    _run(lightest, "estimate", DEFAULT, *frames, cwd=elsewhere, env=env)
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert [line["frame"] for line in lines] == [6, 7, 8]
    assert all(line["lights"] for line in lines)
    # The rest of the demo: ratio maps, and virtual objects rendered with their shadows.
    ratio, composite = elsewhere / "ratio", elsewhere / "composite"
    _run(lightest, "ratio", DEFAULT, "--frames", "6:8", "--out", ratio, cwd=elsewhere, env=env)
    assert len(list(ratio.glob("*.png"))) >= 2
    objects = DEFAULT / "scene.json"
    render = ("--objects", objects, "--frames", "6:8", "--out", composite)
    _run(lightest, "render", DEFAULT, *render, cwd=elsewhere, env=env)
    assert len(list(composite.glob("*.png"))) >= 2
