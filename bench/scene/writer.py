"""The one scene writer: a ``Scene`` as the text of a scene file (``bench.scene.loader``'s format).

What ``run-bench import`` writes, the fit's ``fitted.toml`` and the lab's
"save scene" hold.  ``scene_toml`` checks the text by loading it again: the
same scene (the same ``scene_hash``) or ``SceneError``.  A light's laws are
written as the file holds them (``bench.laws``: GL's at the light's own
level).  Shapes and lights leave out the fields that are at their defaults
(a shape keeps its ``type`` and ``name``); a named material refers to its
``[materials]`` table or to GL's table by name.  ``comments`` adds a comment
to a section's header line, by the section's key (``camera``,
``light_model``, ``lights[0]``, ``materials.NAME``, ``shapes[0]``), and
``header`` comment lines at the top.
"""

from __future__ import annotations

import dataclasses
import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path

import tomli_w

from bench.scene.loader import gl_materials, scene_from_dict, scene_hash
from bench.scene.model import Light, LightModel, Scene, SceneError, Shape, to_plain

_NUMBER_ARRAY = re.compile(r"\[\n(?:[ ]+[-+0-9.eE]+,\n)+\]")
_ALWAYS = {"type", "name"}  # a shape's fields written even at their defaults


_COLOURS = ("ambient", "diffuse", "specular", "emission")


def _plain(value):
    """Scene data as TOML can hold it: no None (a missing back material); colours of alpha 1 as RGB."""
    if isinstance(value, dict):
        return {k: v[:3] if k in _COLOURS and isinstance(v, list) and len(v) == 4 and v[3] == 1.0 else _plain(v)
                for k, v in value.items() if v is not None}  # fmt: skip
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


_SHAPE_DEFAULTS = _plain({f.name: to_plain(f.default if f.default is not dataclasses.MISSING else f.default_factory())
                          for f in dataclasses.fields(Shape) if f.name != "type"})  # fmt: skip


def _without_defaults(data: dict, default: dict) -> dict:
    return {k: v for k, v in data.items() if k in _ALWAYS or k not in default or default[k] != v}


def _scene_data(scene: Scene) -> dict:
    """``scene`` as scene-file data.  A named material keeps its name as the loader gives it: by name alone where
    it is a ``[materials]`` table written for the purpose, through ``base`` where it is GL's table's."""
    data = _plain(to_plain(scene))
    light_default = _plain(to_plain(Light()))
    data["lights"] = [_without_defaults(light, light_default) for light in data["lights"]]
    model_default = _plain(to_plain(LightModel()))
    data["light_model"] = {k: v for k, v in data["light_model"].items() if k == "ambient" or model_default[k] != v}
    known = gl_materials()
    tables: dict[str, dict] = {}
    shapes = []
    for shape_data in data["shapes"]:
        out = _without_defaults(shape_data, _SHAPE_DEFAULTS)
        for side in ("material", "back_material"):
            material = shape_data.get(side)
            if material is None:
                continue
            material = dict(material)
            name = material.pop("name", "")
            if name and name not in known and tables.setdefault(name, material) == material:
                out[side] = name
            elif name:
                out[side] = {"base": name, **material}
            else:
                out[side] = material
        shapes.append(out)
    data["shapes"] = shapes
    if tables:
        data["materials"] = tables
    return data


def scene_toml(
    scene: Scene,
    path: Path,
    *,
    absolute_paths: bool = True,
    header: Sequence[str] = (),
    comments: Mapping[str, str] | None = None,
) -> str:
    """``scene`` as the text of a scene file to be saved at ``path``, checked by loading it back.

    ``absolute_paths``: mesh files are referred to by absolute path (the scene
    written lives elsewhere than the original), else relative to ``path``'s
    folder.  ``header`` and ``comments``: the module docstring.
    """
    data = _scene_data(scene)
    origin = Path(scene.path).parent if scene.path else Path(".")
    for shape in data["shapes"]:
        if shape.get("filename"):
            mesh = (origin / shape["filename"]).resolve()
            relative = Path(os.path.relpath(mesh, path.resolve().parent)).as_posix()
            shape["filename"] = str(mesh) if absolute_paths else relative
    text = _sections(data, header, comments or {})
    again = scene_from_dict(tomllib.loads(text), path)
    if scene_hash(_resolved(again)) != scene_hash(_resolved(scene)):
        raise SceneError(f"{path}: the scene does not load back as the same scene")
    return text


def _resolved(scene: Scene) -> Scene:
    """``scene`` with its mesh files by absolute path: the same scene wherever its file is."""
    origin = Path(scene.path).parent if scene.path else Path(".")
    shapes = tuple(dataclasses.replace(s, filename=str((origin / s.filename).resolve())) if s.filename else s
                   for s in scene.shapes)  # fmt: skip
    return dataclasses.replace(scene, shapes=shapes)


def _sections(data: dict, header: Sequence[str], comments: Mapping[str, str]) -> str:
    """The file's text, a section at a time, each header line with its comment."""

    def dump(part: dict, key: str) -> list[str]:
        lines = _inline_numbers(tomli_w.dumps(part)).rstrip("\n").split("\n")
        if key in comments and lines and lines[0].startswith("["):
            lines[0] += f"  # {comments[key]}"
        return ["", *lines]

    out = [f"# {line}" for line in header]
    top = {k: data[k] for k in ("name", "description") if k in data}
    out += _inline_numbers(tomli_w.dumps(top)).rstrip("\n").split("\n")
    for key in ("camera", "light_model"):
        if key in data:
            out += dump({key: data[key]}, key)
    for i, light in enumerate(data.get("lights", [])):
        out += dump({"lights": [light]}, f"lights[{i}]")
    for name, table in data.get("materials", {}).items():
        out += dump({"materials": {name: table}}, f"materials.{name}")
    for i, shape in enumerate(data.get("shapes", [])):
        out += dump({"shapes": [shape]}, f"shapes[{i}]")
    return "\n".join(out).lstrip("\n") + "\n"


def _inline_numbers(text: str) -> str:
    """tomli-w's one-number-per-line arrays as one line each, ``[0.0, 6.0, 6.0]``, as scene files write them."""
    return _NUMBER_ARRAY.sub(lambda m: "[" + ", ".join(re.findall(r"[-+0-9.eE]+(?:inf|nan)?", m[0])) + "]", text)
