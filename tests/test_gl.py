"""The one context factory and the shader loader: clear errors for what is missing or broken."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lightest.gl import (
    SHADERS_ENV,
    GLError,
    build_program,
    create_context,
    shader_dir,
    shader_sources,
)
from lightest.interfaces import Intrinsics
from lightest.shadows import Mesh, ShadowRenderer, plane_samples

REPO = Path(__file__).resolve().parents[1]


def test_missing_egl_library_is_one_clear_error() -> None:
    with pytest.raises(GLError, match=r"EGL not available .*apt-get install libegl1"):
        create_context(libegl="/nonexistent/libEGL.so.1")


def test_context_is_headless_gl45_or_better() -> None:
    ctx = create_context()
    try:
        assert ctx.version_code >= 330
        assert ctx.error == "GL_NO_ERROR"
    finally:
        ctx.release()


def test_shaders_found_in_the_checkout(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(SHADERS_ENV, raising=False)
    assert shader_dir() == REPO / "shaders"
    assert set(shader_sources("shadow_atlas")) == {"vertex_shader", "fragment_shader"}


def test_missing_shader_folder_fails_before_any_context(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv(SHADERS_ENV, str(tmp_path / "nowhere"))
    camera = Intrinsics(4, 4, 4.0, 4.0, 1.5, 1.5)
    samples = plane_samples(np.ones((4, 4), bool), camera, (0, 0, -1), 1.0, factor=1)
    empty = Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32))
    with pytest.raises(GLError, match=rf"nowhere \(from \${SHADERS_ENV}\) is missing"):
        ShadowRenderer(empty, (0, 0, -1), 1.0, samples)


def test_shader_folder_missing_a_stage(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    (tmp_path / "shadow_atlas.vert").write_text((REPO / "shaders/shadow_atlas.vert").read_text())
    monkeypatch.setenv(SHADERS_ENV, str(tmp_path))
    with pytest.raises(GLError, match=r"lacks shadow_atlas\.frag"):
        shader_sources("shadow_atlas")


def test_broken_shader_names_the_program(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    (tmp_path / "bad.vert").write_text("#version 330 core\nvoid main() { gl_Position = oops; }\n")
    (tmp_path / "bad.frag").write_text(
        "#version 330 core\nout vec4 c;\nvoid main() { c = vec4(1); }\n"
    )
    monkeypatch.setenv(SHADERS_ENV, str(tmp_path))
    ctx = create_context()
    try:
        with pytest.raises(GLError, match=r"shader program 'bad' .* does not build"):
            build_program(ctx, "bad", shader_sources("bad"))
    finally:
        ctx.release()
