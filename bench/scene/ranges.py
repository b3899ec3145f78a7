"""The float32 ranges of a scene's lights, colours and tessellation (``bench.base.limits`` says why each).

The dataclasses of ``bench.scene.model`` hold what is true in any frame and of
any scene made from another (eye space, calibrated light colours, the
mapping's conventions); ``check_ranges`` holds a scene as read from a file
to the ranges both renderers can represent.  Messages name the key, e.g.
``lights[0].position: ...``; ``load_scene`` adds the file.
"""

from __future__ import annotations

import math

from bench.base.limits import (
    COLOUR_LIMIT,
    COORDINATE_LIMIT,
    DIRECTION_MAX,
    DIRECTION_MIN,
    MAX_TRIANGLES,
)
from bench.base.messages import shown
from bench.laws import LawError
from bench.scene.model import Color, Material, Scene, SceneError, Shape


def check_ranges(scene: Scene) -> None:
    """Raise SceneError, naming the key and the limit, for a value float32 rendering cannot represent."""
    _colour(scene.light_model.ambient, "light_model.ambient")
    for i, light in enumerate(scene.lights):
        key = f"lights[{i}]"
        *xyz, w = light.position
        if w == 0.0:
            _direction(xyz, f"{key}.position", "a directional light's xyz")
        else:
            where = [c / w for c in xyz]
            if max(abs(c) for c in where) > COORDINATE_LIMIT:
                raise SceneError(
                    f"{key}.position: xyz / w must be within +-{COORDINATE_LIMIT:g} (float32 must hold the squared "
                    f"distance), got {shown(where)}; scale the scene down"
                )
        _direction(light.spot_direction, f"{key}.spot_direction", "the spot direction")
        for name in ("ambient", "diffuse", "specular"):
            _colour(getattr(light, name), f"{key}.{name}")
        try:
            light.falloff.check_float32(key)
        except LawError as err:
            raise SceneError(str(err)) from None
    _stand_ins(scene)
    for i, shape in enumerate(scene.shapes):
        for name in ("material", "back_material"):
            material = getattr(shape, name)
            if material is not None:
                _material(material, f"shapes[{i}].{name}")
    triangles = sum(triangle_count(shape) for shape in scene.shapes)
    if triangles > MAX_TRIANGLES:
        raise SceneError(
            f"shapes: the shapes tessellate into {triangles} triangles, more than the limit {MAX_TRIANGLES}; "
            "lower slices, stacks or subdivisions"
        )


def _stand_ins(scene: Scene) -> None:
    """Each stand-in light names one shape of the scene, by its unique name, and that shape emits light."""
    names = [shape.name for shape in scene.shapes]
    for i, light in enumerate(scene.lights):
        target = light.stands_in_for
        if not target:
            continue
        if names.count(target) != 1:
            found = "no shape" if target not in names else f"{names.count(target)} shapes"
            raise SceneError(f"lights[{i}].stands_in_for: {found} named {shown(target)}; it names one shape")
        if max(scene.shapes[names.index(target)].material.emission[:3]) <= 0.0:
            raise SceneError(f"lights[{i}].stands_in_for: shape {shown(target)} has no emission to stand in for")


def triangle_count(shape: Shape) -> int:
    """The triangles ``shape`` tessellates into, before degenerate ones are dropped (0 for a mesh file: unknown)."""
    if shape.type == "sphere":
        return 2 * shape.slices * (shape.stacks - 1)
    if shape.type == "teapot":
        return 32 * 2 * shape.subdivisions**2
    return {"rectangle": 2, "cube": 12}.get(shape.type, 0)


def _material(material: Material, key: str) -> None:
    for name in ("ambient", "diffuse", "specular", "emission"):
        _colour(getattr(material, name), f"{key}.{name}")


def _colour(c: Color, key: str) -> None:
    if max(abs(v) for v in c) > COLOUR_LIMIT:
        raise SceneError(
            f"{key}: components must be within +-{COLOUR_LIMIT:g} (float32 must hold their squares), "
            f"got {shown(list(c))}"
        )


def _direction(v, key: str, what: str) -> None:
    length = math.hypot(*v)
    if not DIRECTION_MIN <= length <= DIRECTION_MAX:
        raise SceneError(
            f"{key}: {what} must have a length in [{DIRECTION_MIN:g}, {DIRECTION_MAX:g}] to be normalised in "
            f"float32, got {length:.3g}"
        )
