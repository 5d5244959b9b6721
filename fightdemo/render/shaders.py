"""Load the GLSL sources under ``shaders/`` (with a minimal ``#include "file"``) and build programs."""

from __future__ import annotations

import re
from pathlib import Path

import moderngl

from fightdemo import resources

SHADER_DIR = resources.shader_dir()
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)


def load_source(name: str, shader_dir: Path = SHADER_DIR) -> str:
    """Source text of ``name`` with its includes expanded (one level deep is all the shaders use, any depth works)."""
    text = (shader_dir / name).read_text()
    return _INCLUDE.sub(lambda m: load_source(m.group(1), shader_dir), text)


def with_defines(source: str, defines: dict[str, object] | None) -> str:
    """``source`` with ``#define NAME VALUE`` lines inserted after its ``#version`` line."""
    if not defines:
        return source
    head, _, rest = source.partition("\n")
    return "\n".join([head, *(f"#define {k} {v}" for k, v in defines.items()), rest])


def program(
    ctx: moderngl.Context,
    vertex: str,
    fragment: str | None = None,
    varyings: tuple[str, ...] = (),
    defines: dict[str, object] | None = None,
    shader_dir: Path = SHADER_DIR,
) -> moderngl.Program:
    """A program from shader file names; ``varyings`` with no fragment shader gives a transform-feedback program."""
    return ctx.program(
        vertex_shader=with_defines(load_source(vertex, shader_dir), defines),
        fragment_shader=with_defines(load_source(fragment, shader_dir), defines) if fragment else None,
        varyings=varyings,
    )
