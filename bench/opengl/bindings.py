"""Where a program's uniform values come from (``bench.opengl.program``): matrices, scene keys and literals.

A source is one of:

- a matrix: ``model`` (the identity: the meshes are in world space), ``view``
  (world to eye, the scene's camera), ``projection`` (gluPerspective of the
  camera, near and far as ``bench.opengl.mesa_render.depth_range`` brackets the
  scene), ``model_view``, ``model_view_projection``, ``normal_matrix`` (the
  inverse transpose of model's upper 3 x 3), ``normal_matrix_eye`` (of
  model_view's), ``view_inverse``;
- a scene key as sweep and fit name them: ``camera.eye`` and
  ``camera.target``; ``lights[i].FIELD`` with every glLight parameter and
  GL's derived ``spot_cos_cutoff`` (the cosine of the cutoff, -1 for 180);
  ``light_model.ambient``; ``material.FIELD`` and ``back_material.FIELD``,
  the material of the shape being drawn (its front one where it has no back
  material), or ``shapes[i].material.FIELD`` for one shape's.  Positions and
  directions are in world space; ``@eye`` after a key gives them in eye space,
  as GL stores its light positions (the position by the view matrix, the spot
  direction by its upper 3 x 3);
- a literal number or array.

``value`` gives a source's numbers; ``fill`` fits them to a uniform's GLSL
type: a float takes a number, a vec3 the first three components of a value,
a vec4 all four (colours with alpha 1, positions with their w, camera.eye
with w = 1, a direction with w = 0), an int or bool an integral number, mat3
and mat4 matrices of that size.  Anything else is ``ProgramError``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from bench.base.messages import shown
from bench.laws import ATTENUATION_KEYS, SPOT_KEYS
from bench.opengl.program import ProgramError
from bench.scene.model import Material, Scene, Shape

MATRICES = ("model", "view", "projection", "model_view", "model_view_projection", "normal_matrix",
            "normal_matrix_eye", "view_inverse")  # fmt: skip
# A light's values a binding names: its own fields and its laws' (GL's: ``spot_exponent`` ... ``quadratic_attenuation``)
LIGHT_FIELDS = ("position", "ambient", "diffuse", "specular", "spot_direction", *SPOT_KEYS, "spot_cos_cutoff",
                *ATTENUATION_KEYS)  # fmt: skip
MATERIAL_FIELDS = ("ambient", "diffuse", "specular", "emission", "shininess")
# the GLSL types a value can fill: GL enum -> (name, components)
FLOAT, VEC3, VEC4, INT, BOOL, MAT3, MAT4, SAMPLER_2D = 0x1406, 0x8B51, 0x8B52, 0x1404, 0x8B56, 0x8B5B, 0x8B5C, 0x8B5E
TYPES = {FLOAT: "float", VEC3: "vec3", VEC4: "vec4", INT: "int", BOOL: "bool", MAT3: "mat3", MAT4: "mat4",
         SAMPLER_2D: "sampler2D"}  # fmt: skip

_KEY = re.compile(
    r"(?:camera\.(?P<camera>eye|target)"
    r"|lights\[(?P<light>[0-9]+)\]\.(?P<light_field>[a-z_]+)"
    r"|light_model\.(?P<model_field>ambient)"
    r"|(?:shapes\[(?P<shape>[0-9]+)\]\.)?(?P<side>material|back_material)\.(?P<material_field>[a-z_]+))"
    r"(?P<eye>@eye)?"
)


@dataclass(frozen=True)
class Frame:
    """The matrices of one render: world to eye and eye to clip."""

    view: np.ndarray  # (4, 4) float64
    projection: np.ndarray  # (4, 4) float64

    def matrix(self, name: str) -> np.ndarray:
        model = np.eye(4)
        model_view = self.view @ model
        return {
            "model": model,
            "view": self.view,
            "projection": self.projection,
            "model_view": model_view,
            "model_view_projection": self.projection @ model_view,
            "normal_matrix": np.linalg.inv(model[:3, :3]).T,
            "normal_matrix_eye": np.linalg.inv(model_view[:3, :3]).T,
            "view_inverse": np.linalg.inv(self.view),
        }[name]


def per_shape(source: object) -> bool:
    """True when ``source`` depends on the shape being drawn (``material.*``, ``back_material.*``)."""
    return isinstance(source, str) and source.split(".", 1)[0] in ("material", "back_material")


def value(source: str | float | tuple[float, ...], scene: Scene, frame: Frame, shape: Shape | None) -> np.ndarray:
    """The numbers of ``source`` (module docstring): a vector, or a matrix for a matrix name; ValueError naming
    the key when the scene lacks it (``lights[3]`` in a one-light scene) or it names nothing."""
    if not isinstance(source, str):
        return np.atleast_1d(np.asarray(source, dtype=np.float64))
    if source in MATRICES:
        return frame.matrix(source)
    m = _KEY.fullmatch(source)
    if not m:
        raise ValueError(f"{shown(source)}: not a matrix ({', '.join(MATRICES)}) or scene key (camera.eye, "
                         "lights[0].position, light_model.ambient, material.diffuse, ...)")  # fmt: skip
    vec, kind = _scene_value(m, scene, shape, source)
    if m["eye"]:
        if kind == "point":
            vec = frame.view @ vec
        elif kind == "direction":
            vec = np.append(frame.view[:3, :3] @ vec[:3], 0.0)
        else:
            raise ValueError(f"{shown(source)}: @eye moves positions and directions; this value is neither")
    return vec


def _scene_value(m: re.Match, scene: Scene, shape: Shape | None, source: str) -> tuple[np.ndarray, str]:
    """(homogeneous value, "point" / "direction" / "colour" / "number") of a scene key."""
    if m["camera"]:
        return np.append(np.asarray(getattr(scene.camera, m["camera"]), dtype=np.float64), 1.0), "point"
    if m["light"] is not None:
        i, field = int(m["light"]), m["light_field"]
        if i >= len(scene.lights):
            has = f"lights[0] to lights[{len(scene.lights) - 1}]" if scene.lights else "none"
            raise ValueError(f"{source}: the scene has {len(scene.lights)} light(s): {has}")
        if field not in LIGHT_FIELDS:
            raise ValueError(f"{source}: a light has {', '.join(LIGHT_FIELDS)}")
        light = scene.lights[i]
        if field == "spot_cos_cutoff":
            return np.array([light.cone.cos_cutoff if light.is_spot else -1.0]), "number"
        laws = {**light.cone.parameters(), **light.falloff.parameters()}
        v = laws[field] if field in laws else getattr(light, field)
        if field == "position":
            return np.asarray(v, dtype=np.float64), "point" if v[3] != 0.0 else "direction"
        if field == "spot_direction":
            return np.append(np.asarray(v, dtype=np.float64), 0.0), "direction"
        return np.atleast_1d(np.asarray(v, dtype=np.float64)), "colour" if isinstance(v, tuple) else "number"
    if m["model_field"]:
        return np.asarray(scene.light_model.ambient, dtype=np.float64), "colour"
    return _material_value(m, scene, shape, source)


def _material_value(m: re.Match, scene: Scene, shape: Shape | None, source: str) -> tuple[np.ndarray, str]:
    if m["shape"] is not None:
        i = int(m["shape"])
        if i >= len(scene.shapes):
            raise ValueError(f"{source}: the scene has {len(scene.shapes)} shape(s)")
        shape = scene.shapes[i]
    if shape is None:
        raise ValueError(f"{source}: names the material of the shape being drawn, and no shape is")
    field = m["material_field"]
    if field not in MATERIAL_FIELDS:
        raise ValueError(f"{source}: a material has {', '.join(MATERIAL_FIELDS)}")
    material: Material = shape.back_material if m["side"] == "back_material" and shape.back_material else shape.material
    v = getattr(material, field)
    return np.atleast_1d(np.asarray(v, dtype=np.float64)), "colour" if isinstance(v, tuple) else "number"


def fill(numbers: np.ndarray, gl_type: int, where: str) -> np.ndarray:
    """``numbers`` as a uniform of ``gl_type`` takes them (module docstring); ProgramError naming ``where``."""
    name = TYPES.get(gl_type)
    if numbers.ndim == 2:  # a matrix
        size = {MAT3: 3, MAT4: 4}.get(gl_type)
        if size is None or numbers.shape != (size, size):
            raise ProgramError(f"{where}: a {numbers.shape[0]} x {numbers.shape[1]} matrix cannot fill a "
                               f"{name or 'uniform of this type'}")  # fmt: skip
        return numbers.astype(np.float32)
    count = {FLOAT: 1, INT: 1, BOOL: 1, VEC3: 3, VEC4: 4, MAT3: 9, MAT4: 16}.get(gl_type)
    if count is None:
        raise ProgramError(f"{where}: the testbench fills float, vec3, vec4, int, bool, mat3, mat4 and sampler2D "
                           "uniforms; this one is of another type")  # fmt: skip
    if gl_type in (VEC3,) and len(numbers) >= 3:
        numbers = numbers[:3]
    if len(numbers) != count:
        raise ProgramError(f"{where}: a value of {len(numbers)} number(s) cannot fill a {name}")
    if gl_type in (INT, BOOL) and not float(numbers[0]).is_integer():
        raise ProgramError(f"{where}: an {name} takes an integral number, got {numbers[0]:g}")
    if gl_type in (MAT3, MAT4):
        side = math.isqrt(count)
        return numbers.reshape(side, side).T.astype(np.float32)  # a literal array is column-major, as GLSL's
    return numbers.astype(np.float32)
