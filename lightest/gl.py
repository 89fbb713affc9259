"""The one place that creates OpenGL contexts, and the loader of the GLSL files in ``shaders/``.

Contexts are headless EGL (Mesa llvmpipe on a CPU-only machine, the GPU driver when present).
Shaders live as files, one per stage (``NAME.vert``, ``NAME.frag``, optional ``NAME.geom``),
in the ``shaders/`` folder at the root of the source checkout, which a wheel carries as the
package's ``lightest/shaders/`` (pyproject.toml maps it there); the environment variable
``LIGHTEST_SHADERS`` names another folder instead.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import moderngl

if TYPE_CHECKING:
    from collections.abc import Mapping
    from importlib.resources.abc import Traversable

#: Environment variable naming the shader folder (overrides the package's or checkout's).
SHADERS_ENV = "LIGHTEST_SHADERS"

#: System packages providing headless EGL rendering on Debian/Ubuntu.
EGL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"

#: Shader stages by file suffix, as moderngl's ``Context.program`` names them.
_STAGES = {".vert": "vertex_shader", ".geom": "geometry_shader", ".frag": "fragment_shader"}


class GLError(RuntimeError):
    """OpenGL cannot be used: no EGL, no shader folder, or a shader that does not compile."""


def create_context(*, require: int = 330, libegl: str | None = None) -> moderngl.Context:
    """A standalone headless EGL context of at least GL ``require`` (e.g. 330 for 3.3).

    ``libegl``: the EGL library to load instead of the system's ``libEGL.so.1``.
    Raises :class:`GLError` saying what is missing and how to install it.
    """
    # Any: moderngl's stubs type each of ``**settings`` as a dict; these are strings.
    settings: dict[str, Any] = {"backend": "egl"}
    if libegl is not None:
        settings["libegl"] = libegl
    try:
        return moderngl.create_context(standalone=True, require=require, **settings)
    except Exception as err:  # moderngl/glcontext raise bare Exception
        library = libegl or "libEGL.so.1"
        msg = (
            f"EGL not available ({library} / Mesa llvmpipe: {err}); "
            f"install it with: apt-get install {EGL_PACKAGES}"
        )
        raise GLError(msg) from err


def shader_dir() -> Traversable:
    """The folder holding the GLSL files; raises :class:`GLError` if it is missing.

    Installed from a wheel, the package's ``shaders`` resource; else the ``shaders/`` of the
    source checkout holding this module (editable install, or the checkout on ``sys.path``):
    both belong to the ``lightest`` actually imported, never to another copy.
    """
    override = os.environ.get(SHADERS_ENV)
    if override:
        places: tuple[Traversable, ...] = (Path(override),)
        origin = f"${SHADERS_ENV}"
    else:
        checkout = Path(__file__).resolve().parent.parent / "shaders"
        places = (resources.files("lightest") / "shaders", checkout)
        origin = "the installed package, else the source checkout"
    for path in places:
        if path.is_dir():
            return path
    msg = (
        f"shader folder {' or '.join(map(str, places))} (from {origin}) is missing: "
        f"set {SHADERS_ENV} to the shaders/ folder of a lightest checkout"
    )
    raise GLError(msg)


def shader_sources(name: str) -> Mapping[str, str]:
    """The stages of program ``name`` as ``Context.program`` keyword arguments.

    Read before any context exists, so a missing folder or file fails at start-up.
    """
    folder = shader_dir()
    sources = {
        stage: (folder / f"{name}{suffix}").read_text(encoding="utf-8")
        for suffix, stage in _STAGES.items()
        if (folder / f"{name}{suffix}").is_file()
    }
    missing = [
        f"{name}{suffix}"
        for suffix, stage in _STAGES.items()
        if stage != "geometry_shader" and stage not in sources
    ]
    if missing:
        msg = f"shader folder {folder} lacks {', '.join(missing)}"
        raise GLError(msg)
    return sources


def build_program(ctx: moderngl.Context, name: str, sources: Mapping[str, str]) -> moderngl.Program:
    """Compile and link ``sources`` (from :func:`shader_sources`); errors name the program."""
    try:
        return ctx.program(
            vertex_shader=sources["vertex_shader"],
            fragment_shader=sources["fragment_shader"],
            geometry_shader=sources.get("geometry_shader"),
        )
    except moderngl.Error as err:
        msg = f"shader program {name!r} in {shader_dir()} does not build: {err}"
        raise GLError(msg) from err


def uniform(program: moderngl.Program, name: str) -> moderngl.Uniform:
    """The uniform ``name`` of ``program`` (moderngl types members as any kind of member)."""
    member = program[name]
    if not isinstance(member, moderngl.Uniform):
        msg = f"{name!r} is not a uniform of the program"
        raise GLError(msg)
    return member
