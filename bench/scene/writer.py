"""A scene written back as a scene file: ``scene_toml``, what the fit's ``fitted.toml`` and the lab's "save scene" hold.

The text is the scene file format of ``bench.scene.loader``, checked by
loading it again: the same scene (the same ``scene_hash``) or ``SceneError``.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import tomli_w

from bench.scene.loader import gl_materials, scene_from_dict, scene_hash
from bench.scene.model import Scene, SceneError, to_plain

_NUMBER_ARRAY = re.compile(r"\[\n(?:[ ]+[-+0-9.eE]+,\n)+\]")


def _plain(value):
    """Scene data as TOML can hold it: no None (a missing back material)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def _scene_data(scene: Scene) -> dict:
    """``scene`` as scene-file data.  A named material keeps its name as the loader gives it: through ``base``
    (a GL material by name, or one of a ``[materials]`` table written for the purpose)."""
    data = _plain(to_plain(scene))
    known = gl_materials()
    tables = {}
    for shape in data["shapes"]:
        for side in ("material", "back_material"):
            material = shape.get(side)
            if material is None:
                continue
            name = material.pop("name", "")
            if name:
                if name not in known:
                    tables[name] = dict(material)
                shape[side] = {"base": name, **material}
    if tables:
        data["materials"] = tables
    return data


def scene_toml(scene: Scene, path: Path) -> str:
    """``scene`` as the text of a scene file to be saved at ``path``, checked by loading it back.

    Mesh files are referred to by absolute path (the scene written lives
    elsewhere than the original).
    """
    data = _scene_data(scene)
    origin = Path(scene.path).parent if scene.path else Path(".")
    for shape in data["shapes"]:
        if shape.get("filename"):
            shape["filename"] = str((origin / shape["filename"]).resolve())
    text = _inline_numbers(tomli_w.dumps(data))
    again = scene_from_dict(tomllib.loads(text), path)
    if scene_hash(again) != scene_hash(scene):
        raise SceneError(f"{path}: the scene does not load back as the same scene")
    return text


def _inline_numbers(text: str) -> str:
    """tomli-w's one-number-per-line arrays as one line each, ``[0.0, 6.0, 6.0]``, as scene files write them."""
    return _NUMBER_ARRAY.sub(lambda m: "[" + ", ".join(re.findall(r"[-+0-9.eE]+(?:inf|nan)?", m[0])) + "]", text)
