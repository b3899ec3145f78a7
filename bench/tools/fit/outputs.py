"""What a fit writes: the fitted scene as TOML that ``run-bench`` loads, and the GL 2.1 calls that set the values.

``scene_toml`` (``bench.scene.writer``) turns a ``Scene`` back into the scene
file format and checks, by loading it again, that it is the same scene.
``gl_calls`` writes the fitted values as C:
glLightfv / glLightf for a light (GL_LIGHTi), glMaterialfv / glMaterialf for a
material (GL_FRONT, GL_BACK, or GL_FRONT_AND_BACK for a one-sided shape), and
glLightModelfv for the global ambient.
"""

from __future__ import annotations

from bench.analysis.fitting.parameters import configured_value, key_parts
from bench.analysis.fitting.solve import FitResult
from bench.laws import LIGHT_LEVEL_KEYS
from bench.scene import Scene

__all__ = ["gl_calls"]

_GL_NAMES = {
    "diffuse": "GL_DIFFUSE",
    "specular": "GL_SPECULAR",
    "ambient": "GL_AMBIENT",
    **{key: "GL_" + key.upper() for key in LIGHT_LEVEL_KEYS},  # GL_SPOT_EXPONENT ... GL_QUADRATIC_ATTENUATION
    "shininess": "GL_SHININESS",
}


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
        if field not in _GL_NAMES:  # an engine's law: GL has no call for it
            lines.append(f"/* lights[{index}].{field} = {_c_float(value)}: a parameter of the light's "
                         f"{scene.lights[int(index)].falloff.NAME if field.startswith('falloff') else 'cone'} law, "
                         "which GL 2.1 has no state for */")  # fmt: skip
            continue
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
