"""What a fit writes: the fitted scene as TOML that ``run-bench`` loads, and the GL 2.1 calls that set the values.

``scene_toml`` turns a ``Scene`` back into the scene file format
(``bench.scene.loader``) and checks, by loading it again, that it is the same
scene (the same ``scene_hash``).  ``gl_calls`` writes the fitted values as C:
glLightfv / glLightf for a light (GL_LIGHTi), glMaterialfv / glMaterialf for a
material (GL_FRONT, GL_BACK, or GL_FRONT_AND_BACK for a one-sided shape), and
glLightModelfv for the global ambient.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import tomli_w

from bench.fit.parameters import configured_value, key_parts
from bench.fit.solve import FitResult
from bench.scene import Scene, scene_from_dict, scene_hash
from bench.scene.loader import gl_materials
from bench.scene.model import SceneError, to_plain

_GL_NAMES = {
    "diffuse": "GL_DIFFUSE",
    "specular": "GL_SPECULAR",
    "ambient": "GL_AMBIENT",
    "constant_attenuation": "GL_CONSTANT_ATTENUATION",
    "linear_attenuation": "GL_LINEAR_ATTENUATION",
    "quadratic_attenuation": "GL_QUADRATIC_ATTENUATION",
    "spot_exponent": "GL_SPOT_EXPONENT",
    "spot_cutoff": "GL_SPOT_CUTOFF",
    "shininess": "GL_SHININESS",
}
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

    Mesh files are referred to by absolute path (the fitted scene lives in
    the output folder, not beside the original).
    """
    data = _scene_data(scene)
    origin = Path(scene.path).parent if scene.path else Path(".")
    for shape in data["shapes"]:
        if shape.get("filename"):
            shape["filename"] = str((origin / shape["filename"]).resolve())
    text = _inline_numbers(tomli_w.dumps(data))
    again = scene_from_dict(tomllib.loads(text), path)
    if scene_hash(again) != scene_hash(scene):
        raise SceneError(f"{path}: the fitted scene does not load back as the same scene")
    return text


def _inline_numbers(text: str) -> str:
    """tomli-w's one-number-per-line arrays as one line each, ``[0.0, 6.0, 6.0]``, as scene files write them."""
    return _NUMBER_ARRAY.sub(lambda m: "[" + ", ".join(re.findall(r"[-+0-9.eE]+(?:inf|nan)?", m[0])) + "]", text)


def _c_float(v: float) -> str:
    """A C float literal (9 significant digits: float32 round-trips)."""
    text = f"{float(v):.9g}"
    return (text if any(c in text for c in ".en") else text + ".0") + "f"


def _floats(values) -> str:
    return ", ".join(_c_float(v) for v in values)


def gl_calls(scene: Scene, fit: FitResult, term: str) -> str:
    """The fitted values as the OpenGL 2.1 calls that set them (C), one block per light, material and model.

    ``scene`` is the fitted scene: the values are read from it, as ``fitted.toml`` writes them.
    """
    lines = [
        f"/* GL 2.1 state of {scene.name}: the values fitted to the path-traced {term} */",
        "/* Light positions and spot directions are as in the scene (set them with the camera's modelview). */",
    ]
    for p in fit.parameters:
        kind, index, side, field = key_parts(p.key)
        written = configured_value(scene, p.key)
        value = list(written) if p.is_colour else written[0]
        gl = _GL_NAMES[field]
        if kind == "lights":
            light = f"GL_LIGHT{index}"
            if isinstance(value, list):
                alpha = getattr(scene.lights[int(index)], field)[3]
                lines.append(f"glLightfv({light}, {gl}, (const GLfloat[]){{{_floats([*value, alpha])}}});")
            else:
                lines.append(f"glLightf({light}, {gl}, {_c_float(value)});")
        elif kind == "shapes":
            shape = scene.shapes[int(index)]
            face = "GL_BACK" if side == "back_material" else "GL_FRONT" if shape.back_material else "GL_FRONT_AND_BACK"
            lines.append(f"/* shapes[{index}] ({shape.name or shape.type}) */")
            if isinstance(value, list):
                alpha = getattr(getattr(shape, side), field)[3]
                lines.append(f"glMaterialfv({face}, {gl}, (const GLfloat[]){{{_floats([*value, alpha])}}});")
            else:
                lines.append(f"glMaterialf({face}, {gl}, {_c_float(value)});")
        else:
            alpha = scene.light_model.ambient[3]
            lines.append(f"glLightModelfv(GL_LIGHT_MODEL_AMBIENT, (const GLfloat[]){{{_floats([*value, alpha])}}});")
    return "\n".join(lines) + "\n"
