"""A user's own GLSL program and its bindings file (``PROGRAM.toml``), as ``run-bench shader --program`` reads it.

A program is written in its own interface: its vertex inputs, its matrices,
its uniforms (struct members and array elements by their GL names, e.g.
``light.position``, ``lights[0].diffuse``).  The bindings file says which of
the testbench's data fills each::

    vertex = "materials.vs"          # paths relative to this file
    fragment = "materials.fs"
    output = "FragColor"             # optional: the fragment output read

    [attributes]                     # the testbench's per-vertex data -> the program's inputs
    position = "aPos"                # world-space positions
    normal = "aNormal"               # world-space normals

    [uniforms]                       # the program's uniform -> a matrix, a scene key or a literal
    model = "model"
    viewPos = "camera.eye"
    "light.position" = "lights[0].position"
    "light.cutOff" = 0.9563

    [textures]                       # sampler2D uniforms -> a 1 x 1 texture holding a scene colour
    "material.diffuse" = "material.diffuse"

The sources a uniform can take are ``bench.opengl.bindings``'.  The GLSL version
chooses the context (``Program.profile``): 3.30 and above run in a
core-profile context unless declared ``compatibility``, older versions in a
compatibility context, where GL 2.1's built-in state (gl_LightSource,
gl_ModelViewMatrix, ...) is set too.  Mistakes are ``ProgramError``, one line
naming the file and the key.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.base.messages import BadInput, shown, shown_path
from bench.scene.loader import read_toml
from bench.scene.model import SceneError

ATTRIBUTES = ("position", "normal")  # the testbench's per-vertex data, world space
KEYS = ("vertex", "fragment", "output", "attributes", "uniforms", "textures")
MAX_SOURCE_BYTES = 1 << 20  # a shader is text; anything larger is a wrong file
_VERSION = re.compile(r"^[ \t]*#[ \t]*version[ \t]+([0-9]+)(?:[ \t]+([a-z]+))?", re.MULTILINE)
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?)*")

Source = str | float | tuple[float, ...]  # a matrix name or scene key, or a literal number or array


class ProgramError(BadInput, ValueError):
    """A bindings file, or a program against its bindings, is invalid; the message names the file and the key."""


@dataclass(frozen=True)
class Program:
    """A loaded program: its sources and its bindings, as the file says (``bench.opengl.bindings`` resolves them)."""

    path: Path  # the bindings file
    vertex_path: Path
    fragment_path: Path
    vertex: str
    fragment: str
    output: str | None
    attributes: dict[str, str]  # "position" / "normal" -> the program's vertex input
    uniforms: dict[str, Source]  # the program's uniform (GL name) -> where its value comes from
    textures: dict[str, str]  # the program's sampler uniform -> the scene colour its 1 x 1 texture holds

    @property
    def version(self) -> tuple[int, str | None]:
        """The vertex shader's ``#version`` number and profile (110 and None without a line)."""
        m = _VERSION.search(self.vertex)
        return (int(m.group(1)), m.group(2)) if m else (110, None)

    @property
    def profile(self) -> str:
        """ "core" for GLSL 3.30 and above unless declared ``compatibility``; "compatibility" otherwise."""
        number, profile = self.version
        return "core" if number >= 330 and profile != "compatibility" else "compatibility"

    def where(self, key: str) -> str:
        """``file: key``, the start of a message about ``key``."""
        return f"{shown_path(self.path)}: {key}"


def load_program(path: str | Path) -> Program:
    """Read a bindings file and the two shaders it names; ``ProgramError`` (one line, file and key) if it is bad."""
    path = Path(path)
    try:
        data = read_toml(path, kind="program")
    except SceneError as err:
        raise ProgramError(str(err)) from None
    where = shown_path(path)
    for key in data:
        if key not in KEYS:
            raise ProgramError(f"{where}: {shown(key)}: not a key of a bindings file (expected {', '.join(KEYS)})")
    for key in ("vertex", "fragment"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise ProgramError(f"{where}: {key}: expected the path of the {key} shader, relative to this file")
    output = data.get("output")
    if output is not None and not (isinstance(output, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", output)):
        raise ProgramError(f"{where}: output: expected the name of a fragment shader output, got {shown(output)}")
    vertex_path, fragment_path = (path.parent / data[k] for k in ("vertex", "fragment"))
    return Program(
        path=path,
        vertex_path=vertex_path,
        fragment_path=fragment_path,
        vertex=_source(vertex_path, f"{where}: vertex"),
        fragment=_source(fragment_path, f"{where}: fragment"),
        output=output,
        attributes=_attributes(data.get("attributes", {}), where),
        uniforms=_uniforms(data.get("uniforms", {}), where),
        textures=_textures(data.get("textures", {}), where),
    )


def _source(path: Path, where: str) -> str:
    if not path.is_file():
        raise ProgramError(f"{where}: no such shader file: {shown_path(path)}")
    data = path.read_bytes()
    if len(data) > MAX_SOURCE_BYTES:
        raise ProgramError(f"{where}: {shown_path(path)}: {len(data)} bytes; a shader is at most "
                           f"{MAX_SOURCE_BYTES} bytes of text")  # fmt: skip
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ProgramError(f"{where}: {shown_path(path)}: not UTF-8 text ({err.reason} at byte {err.start})") from None


def _table(value: Any, key: str, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ProgramError(f"{where}: {key}: expected a table, got {shown(value)}")
    for name in value:
        if not _NAME.fullmatch(name):
            raise ProgramError(f"{where}: {key}.{shown(name)}: not a GLSL name (struct members and array elements "
                               "by their GL names, e.g. light.position or lights[0].diffuse)")  # fmt: skip
    return value


def _attributes(value: Any, where: str) -> dict[str, str]:
    table = _table(value, "attributes", where)
    for name, target in table.items():
        if name not in ATTRIBUTES:
            raise ProgramError(f"{where}: attributes.{name}: the testbench has per-vertex {' and '.join(ATTRIBUTES)}")
        if not isinstance(target, str) or not _NAME.fullmatch(target):
            raise ProgramError(f"{where}: attributes.{name}: expected the name of a vertex input, got {shown(target)}")
    return dict(table)


def _uniforms(value: Any, where: str) -> dict[str, Source]:
    out: dict[str, Source] = {}
    for name, source in _table(value, "uniforms", where).items():
        at = f"{where}: uniforms.{name}"
        if isinstance(source, str) and source:
            out[name] = source
        elif _finite_number(source):
            out[name] = float(source)
        elif isinstance(source, list) and 0 < len(source) <= 16 and all(map(_finite_number, source)):
            out[name] = tuple(float(c) for c in source)
        else:
            raise ProgramError(f"{at}: expected a matrix name, a scene key, or a finite number or array of up to "
                               f"16 numbers, got {shown(source)}")  # fmt: skip
    return out


def _finite_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _textures(value: Any, where: str) -> dict[str, str]:
    table = _table(value, "textures", where)
    for name, source in table.items():
        if not isinstance(source, str) or not source:
            raise ProgramError(f"{where}: textures.{name}: expected a scene colour key such as "
                               f"material.diffuse, got {shown(source)}")  # fmt: skip
    return dict(table)
