"""The scene data model: cameras, lights, materials and shapes in OpenGL terms.

Scenes are TOML files (see ``scenes/`` and the README for the format, and
``bench.scene.loader`` for reading them).  Every
field name follows the OpenGL 2.1 fixed-function state it stands for, and every
default is OpenGL's own:

* ``Light`` defaults are GL_LIGHT0's: position (0, 0, 1, 0) (directional, from
  +z), ambient black, diffuse and specular white, spot direction (0, 0, -1),
  exponent 0, cutoff 180 (no spot), attenuation (1, 0, 0).
* ``Material`` defaults: ambient 0.2, diffuse 0.8, specular 0, emission 0,
  shininess 0.
* ``LightModel`` defaults: global ambient 0.2, infinite viewer, one-sided,
  single colour, clamped colours, Blinn-Phong specular, per-fragment shading
  and at most 8 lights (GL_MAX_LIGHTS).

Light positions and spot directions in a scene file are given in world space,
as if set with glLight after the camera transform; ``bench.gl`` moves them to
eye space.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.base.limits import (
    COORDINATE_LIMIT,
    DIRECTION_MAX,
    DIRECTION_MIN,
    FOV_MAX,
    FOV_MIN,
    MAX_LIGHTS_LIMIT,
    MAX_PIXELS,
    MAX_RESOLUTION,
    MAX_SHAPES,
    MAX_SLICES,
    MAX_STACKS,
    MAX_SUBDIVISIONS,
    SCALE_MAX,
    SCALE_MIN,
    TARGET_SEPARATION,
    UP_SEPARATION,
)
from bench.base.messages import BadInput, shown
from bench.laws import (
    ATTENUATION_KEYS,
    LIGHT_LEVEL_KEYS,
    SPOT_KEYS,
    ConeLaw,
    DistanceLaw,
    GLAttenuation,
    GLSpot,
    LawError,
)
from bench.laws.base import finite_number
from bench.laws.windowed import in_scene_units

Color = tuple[float, float, float, float]

MAX_LIGHTS = 8  # GL_MAX_LIGHTS of the reference implementation (Mesa)
SHAPE_TYPES = ("sphere", "rectangle", "cube", "mesh", "teapot")
NORMAL_MODES = ("face", "vertex", "area", "analytic", "file")


class SceneError(BadInput, ValueError):
    """A scene file or scene value is invalid; the message names file and key."""


class ModelError(SceneError):
    """A bad model file (``bench.scene.formats``); the message names the file (and the line or key)."""


def _is_number(c: Any) -> bool:
    return isinstance(c, numbers.Real) and not isinstance(c, bool)


def _floats(value: Any, what: str, expected: str) -> list[float]:
    """The numbers of a list-like ``value`` as floats, or SceneError naming ``what``."""
    try:
        items = list(value) if not isinstance(value, (str, bytes, dict)) else None
    except TypeError:
        items = None
    if items is None or not all(_is_number(c) for c in items):
        raise SceneError(f"{what}: expected {expected}, got {shown(value)}")
    try:
        comps = [float(c) for c in items]
    except OverflowError:  # an integer beyond float64
        comps = [math.inf]
    if not all(math.isfinite(c) for c in comps):
        raise SceneError(f"{what}: expected {expected}, got {shown(value)}")
    return comps


def _color(value: Any, what: str = "colour") -> Color:
    """Turn 3 or 4 numbers into an RGBA tuple (alpha defaults to 1, as in GL)."""
    comps = _floats(value, what, "3 or 4 finite numbers")
    if len(comps) == 3:
        comps.append(1.0)
    if len(comps) != 4:
        raise SceneError(f"{what}: expected 3 or 4 finite numbers, got {shown(value)}")
    return (comps[0], comps[1], comps[2], comps[3])


def _vec(value: Any, n: int, what: str) -> tuple[float, ...]:
    comps = _floats(value, what, f"{n} finite numbers")
    if len(comps) != n:
        raise SceneError(f"{what}: expected {n} finite numbers, got {shown(value)}")
    return tuple(comps)


def _scalar(value: Any, what: str) -> float:
    """A finite number, or SceneError naming ``what`` (``bench.laws.base.finite_number``, the one check)."""
    try:
        return finite_number(value, what)
    except LawError as err:
        raise SceneError(str(err)) from None


def _coordinates(v: tuple[float, ...], what: str) -> None:
    if max(abs(c) for c in v) > COORDINATE_LIMIT:
        raise SceneError(
            f"{what}: coordinates must be within +-{COORDINATE_LIMIT:g} (float32 must hold their squared distances), "
            f"got {shown(list(v))}; scale the scene down"
        )


def _direction(v: tuple[float, ...], what: str) -> None:
    length = math.hypot(*v)
    if not DIRECTION_MIN <= length <= DIRECTION_MAX:
        raise SceneError(
            f"{what}: the direction's length must be in [{DIRECTION_MIN:g}, {DIRECTION_MAX:g}] to normalise it "
            f"in float32, got {length:.3g}"
        )


@dataclass(frozen=True, init=False)
class Light:
    """One GL light source (glLight parameters), position in world space.

    ``position`` is homogeneous: w = 0 is a directional light shining from
    direction xyz, w != 0 a positional light at xyz / w.  ``cone`` and
    ``falloff`` are the light's laws (``bench.laws``), one value each: GL's by
    default, ``GLSpot`` (``spot_cutoff`` in degrees, in [0, 90] or exactly
    180, no spot, and ``spot_exponent``) and ``GLAttenuation``
    (``constant/linear/quadratic_attenuation``).  GL's fields may be given as
    keywords, as glLight names them: ``Light(spot_cutoff=30,
    quadratic_attenuation=1)`` is ``Light(cone=GLSpot(30),
    falloff=GLAttenuation(0, 0, 1))`` with GL's defaults for the rest.
    ``stands_in_for`` names an emissive shape whose area light GL cannot
    render: GL lights the scene with this light in its place, and the
    physical side leaves it out (the shape's emission is the light there), so
    the light is counted once.
    """

    position: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 0.0)
    ambient: Color = (0.0, 0.0, 0.0, 1.0)
    diffuse: Color = (1.0, 1.0, 1.0, 1.0)
    specular: Color = (1.0, 1.0, 1.0, 1.0)
    spot_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    cone: ConeLaw = GLSpot()
    falloff: DistanceLaw = GLAttenuation()
    stands_in_for: str = ""  # the name of the emissive shape this GL light stands in for ("": a light of its own)

    def __init__(self, position=(0.0, 0.0, 1.0, 0.0), ambient=(0.0, 0.0, 0.0, 1.0), diffuse=(1.0, 1.0, 1.0, 1.0),
                 specular=(1.0, 1.0, 1.0, 1.0), spot_direction=(0.0, 0.0, -1.0), cone: ConeLaw | None = None,
                 falloff: DistanceLaw | None = None, stands_in_for: str = "", **gl_fields: float) -> None:  # fmt: skip
        unknown = sorted(set(gl_fields) - set(LIGHT_LEVEL_KEYS))
        if unknown:
            raise TypeError(f"Light() got an unexpected keyword argument {unknown[0]!r}")
        try:
            cone = _with_gl_fields(cone, GLSpot, SPOT_KEYS, gl_fields)
            falloff = _with_gl_fields(falloff, GLAttenuation, ATTENUATION_KEYS, gl_fields)
        except LawError as err:
            raise SceneError(str(err)) from None
        for name, value in (("position", position), ("ambient", ambient), ("diffuse", diffuse),
                            ("specular", specular), ("spot_direction", spot_direction), ("cone", cone),
                            ("falloff", falloff), ("stands_in_for", stands_in_for)):  # fmt: skip
            object.__setattr__(self, name, value)
        self.__post_init__()

    def __post_init__(self) -> None:
        if not isinstance(self.stands_in_for, str):
            raise SceneError(f"stands_in_for: expected a shape's name, got {shown(self.stands_in_for)}")
        if not isinstance(self.cone, ConeLaw) or not isinstance(self.falloff, DistanceLaw):
            raise SceneError("cone, falloff: expected a cone law and a distance law (bench.laws)")
        pos = _vec(self.position, 4, "position")
        object.__setattr__(self, "position", pos)
        if pos[3] == 0.0 and math.hypot(*pos[:3]) == 0.0:
            raise SceneError("position: a directional light (w = 0) shines from direction xyz, which must not be zero")
        if pos[3] != 0.0 and not all(math.isfinite(c / pos[3]) for c in pos[:3]):
            raise SceneError(f"position: xyz / w overflows, got {shown(list(pos))}")
        for name in ("ambient", "diffuse", "specular"):
            object.__setattr__(self, name, _color(getattr(self, name), name))
        spot = _vec(self.spot_direction, 3, "spot_direction")
        object.__setattr__(self, "spot_direction", spot)
        if math.hypot(*spot) == 0.0:
            raise SceneError("spot_direction: must not be the zero vector")

    @property
    def is_directional(self) -> bool:
        return self.position[3] == 0.0

    def towards(self, points: Any) -> tuple[Any, Any]:
        """Unit directions (N, 3) from ``points`` (N, 3) to the light and their distances (N,), inf if directional."""
        import numpy as np

        points = np.asarray(points, dtype=np.float64)
        x, y, z, w = self.position
        if w == 0.0:
            d = np.array([x, y, z]) / math.hypot(x, y, z)
            return np.broadcast_to(d, points.shape), np.full(len(points), np.inf)
        to_light = np.array([x, y, z]) / w - points
        dist = np.sqrt(np.einsum("nk,nk->n", to_light, to_light))
        return to_light / np.maximum(dist, 1e-30)[:, None], dist

    @property
    def is_spot(self) -> bool:
        return self.cone.is_spot

    # GL's fields as glLight names them, read from GL's laws (AttributeError for a light of another law): what a
    # user's code reads of a GL light.  The testbench itself reads the laws (``cone``, ``falloff``).
    spot_exponent = property(lambda self: self._gl_field("spot_exponent"))
    spot_cutoff = property(lambda self: self._gl_field("spot_cutoff"))
    constant_attenuation = property(lambda self: self._gl_field("constant_attenuation"))
    linear_attenuation = property(lambda self: self._gl_field("linear_attenuation"))
    quadratic_attenuation = property(lambda self: self._gl_field("quadratic_attenuation"))

    def _gl_field(self, key: str) -> float:
        law = self.cone if key in SPOT_KEYS else self.falloff
        if not isinstance(law, GLSpot | GLAttenuation):
            raise AttributeError(f"{key}: the light's law is {law.NAME!r}, not GL's")
        return law.parameters()[key]

    def law_parameters(self) -> dict[str, float]:
        """The numbers of the light's laws by scene key relative to the light (GL's: ``spot_exponent`` ...)."""
        return {**self.cone.parameters(), **self.falloff.parameters()}


def _with_gl_fields(law, gl_law: type, keys: tuple[str, ...], gl_fields: dict[str, float]):
    """``law`` (default: GL's), with the GL fields among ``gl_fields`` given as keywords set on it."""
    given = {key: gl_fields[key] for key in keys if key in gl_fields}
    if law is None:
        law = gl_law()
    if not given:
        return law
    if not isinstance(law, gl_law):
        raise LawError(f"{next(iter(given))}: GL's field beside the law {law.NAME!r}; give one or the other")
    return gl_law.from_fields({**law.fields(), **given})


@dataclass(frozen=True)
class Material:
    """A GL material (glMaterial parameters); shininess in [0, 128]."""

    ambient: Color = (0.2, 0.2, 0.2, 1.0)
    diffuse: Color = (0.8, 0.8, 0.8, 1.0)
    specular: Color = (0.0, 0.0, 0.0, 1.0)
    emission: Color = (0.0, 0.0, 0.0, 1.0)
    shininess: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        for key in ("ambient", "diffuse", "specular", "emission"):
            object.__setattr__(self, key, _color(getattr(self, key), key))
        object.__setattr__(self, "shininess", _scalar(self.shininess, "shininess"))
        if not 0.0 <= self.shininess <= 128.0:
            raise SceneError(f"shininess: must be in [0, 128], got {self.shininess:g}")


@dataclass(frozen=True)
class LightModel:
    """glLightModel state plus the testbench's choice of specular and shading.

    ``specular`` is ``'blinn'`` (the GL 2.1 half-vector equation) or
    ``'phong'`` (the lecture's reflect(-l, n) . v); ``shading`` is
    ``'fragment'`` (per-pixel, as the lecture's shader) or ``'vertex'``
    (fixed-function Gouraud).  ``max_lights`` lifts GL_MAX_LIGHTS.
    """

    ambient: Color = (0.2, 0.2, 0.2, 1.0)
    local_viewer: bool = False
    two_side: bool = False
    separate_specular: bool = False
    clamp: bool = True
    specular: str = "blinn"
    shading: str = "fragment"
    max_lights: int = MAX_LIGHTS

    def __post_init__(self) -> None:
        object.__setattr__(self, "ambient", _color(self.ambient, "ambient"))
        for key in ("local_viewer", "two_side", "separate_specular", "clamp"):
            if not isinstance(getattr(self, key), bool):
                raise SceneError(f"{key}: expected true or false, got {shown(getattr(self, key))}")
        if self.specular not in ("blinn", "phong"):
            raise SceneError(f"specular: must be 'blinn' or 'phong', got {shown(self.specular)}")
        if self.shading not in ("fragment", "vertex"):
            raise SceneError(f"shading: must be 'fragment' or 'vertex', got {shown(self.shading)}")
        m = self.max_lights
        if isinstance(m, bool) or not isinstance(m, int) or not 1 <= m <= MAX_LIGHTS_LIMIT:
            raise SceneError(
                f"max_lights: must be an integer in [1, {MAX_LIGHTS_LIMIT}] (the kernel unrolls its light loop), "
                f"got {shown(m)}"
            )


@dataclass(frozen=True)
class Camera:
    """A gluLookAt + gluPerspective camera; ``fov`` is the vertical angle in degrees."""

    eye: tuple[float, float, float] = (0.0, 0.0, 5.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov: float = 45.0
    resolution: tuple[int, int] = (128, 128)  # width, height in pixels

    def __post_init__(self) -> None:
        for key in ("eye", "target", "up"):
            object.__setattr__(self, key, _vec(getattr(self, key), 3, key))
        _coordinates(self.eye, "eye")
        _coordinates(self.target, "target")
        _direction(self.up, "up")
        object.__setattr__(self, "fov", _scalar(self.fov, "fov"))
        if not FOV_MIN <= self.fov <= FOV_MAX:
            raise SceneError(f"fov: must be in [{FOV_MIN:g}, {FOV_MAX:g}] degrees, got {self.fov:g}")
        try:
            res = tuple(self.resolution)
        except TypeError:
            res = ()
        if len(res) != 2 or not all(isinstance(r, int) and not isinstance(r, bool) and 1 <= r <= MAX_RESOLUTION
                                    for r in res):  # fmt: skip
            raise SceneError(
                f"resolution: expected [width, height], integers in [1, {MAX_RESOLUTION}], got {shown(self.resolution)}"
            )
        if res[0] * res[1] > MAX_PIXELS:
            raise SceneError(
                f"resolution: {res[0]}x{res[1]} is more than {MAX_PIXELS} pixels (e.g. 4096x4096); render smaller"
            )
        object.__setattr__(self, "resolution", res)
        forward = [t - e for t, e in zip(self.target, self.eye)]
        separation = TARGET_SEPARATION * max(1.0, *(abs(c) for c in (*self.eye, *self.target)))
        if math.hypot(*forward) < separation:
            raise SceneError(
                f"target: must be at least {separation:.3g} away from eye (float32 tells them apart), "
                f"got {math.hypot(*forward):.3g}"
            )
        cross = (
            forward[1] * self.up[2] - forward[2] * self.up[1],
            forward[2] * self.up[0] - forward[0] * self.up[2],
            forward[0] * self.up[1] - forward[1] * self.up[0],
        )
        if math.hypot(*cross) < UP_SEPARATION * math.hypot(*forward) * math.hypot(*self.up):
            raise SceneError("up: must not be (nearly) parallel to the viewing direction target - eye")


@dataclass(frozen=True)
class Shape:
    """A shape, tessellated into triangles for both the GL and the Mitsuba side.

    Canonical geometry before ``translate``/``rotate``/``scale``:
    ``sphere`` of ``radius`` at the origin, tessellated like gluSphere with
    ``slices`` x ``stacks``; ``rectangle`` [-1, 1]^2 in the xy plane facing +z;
    ``cube`` [-1, 1]^3; ``teapot`` the Utah teapot (y up, Bezier patches
    tessellated ``subdivisions`` x ``subdivisions``); ``mesh`` an OBJ or PLY
    file (``filename``, relative to the scene file); with ``usemtl`` only the
    faces of that material (a part, ``bench.scene.formats``; OBJ's ``""``: the
    faces before any usemtl) of an OBJ, glTF or GLB file.  ``rotate`` is
    (axis x, axis y, axis z, angle in degrees).  ``normals`` picks the normals:
    'face', 'vertex' (normalised sum of adjacent unit face normals), 'area'
    (area-weighted), 'analytic' (sphere, teapot) or 'file' (mesh); empty means
    the shape's default.
    """

    type: str
    material: Material = field(default_factory=Material)
    back_material: Material | None = None
    name: str = ""
    radius: float = 1.0
    slices: int = 32
    stacks: int = 16
    subdivisions: int = 8
    filename: str = ""
    usemtl: str | None = None
    normals: str = ""
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotate: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        for key in ("name", "filename", "normals"):
            if not isinstance(getattr(self, key), str):
                raise SceneError(f"{key}: expected a string, got {shown(getattr(self, key))}")
        if self.type not in SHAPE_TYPES:
            raise SceneError(f"type: must be one of {', '.join(SHAPE_TYPES)}, got {shown(self.type)}")
        if self.normals and self.normals not in NORMAL_MODES:
            raise SceneError(f"normals: must be one of {', '.join(NORMAL_MODES)}, got {shown(self.normals)}")
        if self.normals == "analytic" and self.type not in ("sphere", "teapot"):
            raise SceneError(f"normals: 'analytic' exists for sphere and teapot only, not {self.type}")
        if self.normals == "file" and self.type != "mesh":
            raise SceneError("normals: 'file' exists for mesh shapes only")
        if self.type == "mesh" and not self.filename:
            raise SceneError("filename: a mesh shape needs an OBJ or PLY file")
        if self.usemtl is not None:
            if not isinstance(self.usemtl, str):
                raise SceneError(f"usemtl: expected a string, got {shown(self.usemtl)}")
            if self.type != "mesh" or not self.filename.lower().endswith((".obj", ".gltf", ".glb")):
                raise SceneError("usemtl: picks one material's faces of a model file: only for a .obj, .gltf or .glb")
        object.__setattr__(self, "radius", _scalar(self.radius, "radius"))
        if not SCALE_MIN <= self.radius <= SCALE_MAX:
            raise SceneError(f"radius: must be in [{SCALE_MIN:g}, {SCALE_MAX:g}], got {self.radius:g}")
        counts = (("slices", 3, MAX_SLICES), ("stacks", 2, MAX_STACKS), ("subdivisions", 1, MAX_SUBDIVISIONS))
        for key, lo, hi in counts:
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise SceneError(f"{key}: must be an integer in [{lo}, {hi}] (bounds the triangles), got {shown(v)}")
        object.__setattr__(self, "translate", _vec(self.translate, 3, "translate"))
        _coordinates(self.translate, "translate")
        rot = _vec(self.rotate, 4, "rotate")
        if rot[3] != 0.0:
            if math.hypot(*rot[:3]) == 0.0:
                raise SceneError("rotate: the rotation axis must not be the zero vector")
            _direction(rot[:3], "rotate")
        object.__setattr__(self, "rotate", rot)
        scale = self.scale
        if _is_number(scale):
            scale = (scale, scale, scale)
        scale = _vec(scale, 3, "scale")
        if not all(SCALE_MIN <= abs(s) <= SCALE_MAX for s in scale):
            raise SceneError(
                f"scale: components must be non-zero with magnitude in [{SCALE_MIN:g}, {SCALE_MAX:g}] "
                f"(invertible in float32), got {shown(list(scale))}"
            )
        object.__setattr__(self, "scale", scale)

    @property
    def normal_mode(self) -> str:
        """The normals actually used: the explicit choice or the shape's default."""
        if self.normals:
            return self.normals
        return {"sphere": "analytic", "teapot": "vertex", "mesh": "vertex"}.get(self.type, "face")


@dataclass(frozen=True)
class Scene:
    """A whole scene: camera, lights (world space), light model and shapes."""

    name: str
    camera: Camera = field(default_factory=Camera)
    lights: tuple[Light, ...] = ()
    light_model: LightModel = field(default_factory=LightModel)
    shapes: tuple[Shape, ...] = ()
    description: str = ""
    path: Path | None = None  # the file it came from; mesh filenames are relative to it
    metres_per_unit: float = 1.0  # a scene unit in metres: where the engines' laws put their clamps (bench.laws)

    def __post_init__(self) -> None:
        try:  # the scene's unit is every law's: a law in metres takes it from the scene
            laws = [in_scene_units(light.falloff, self.metres_per_unit) for light in self.lights]
            lights = tuple(light if law is light.falloff else dataclasses.replace(light, falloff=law)
                           for light, law in zip(self.lights, laws))  # fmt: skip
        except LawError as err:
            raise SceneError(str(err)) from None
        object.__setattr__(self, "metres_per_unit", float(self.metres_per_unit))
        object.__setattr__(self, "lights", lights)
        object.__setattr__(self, "shapes", tuple(self.shapes))
        if len(self.shapes) > MAX_SHAPES:
            raise SceneError(f"shapes: {len(self.shapes)} shapes, more than the limit {MAX_SHAPES}")
        if len(self.lights) > self.light_model.max_lights:
            raise SceneError(
                f"lights: {len(self.lights)} lights but the light model allows {self.light_model.max_lights} "
                "(GL_MAX_LIGHTS); raise light_model.max_lights to lift the limit"
            )


def to_plain(obj: Any) -> Any:
    """A scene (or any part of it) as plain JSON-ready data, without its file path.

    A light's laws are written as the scene file holds them (``fields()``):
    GL's at the light's own level, ``spot_cutoff`` ... ``quadratic_attenuation``.
    """
    if isinstance(obj, (DistanceLaw, ConeLaw)):
        return obj.fields()
    if dataclasses.is_dataclass(obj):
        out: dict[str, Any] = {}
        for f in dataclasses.fields(obj):
            if f.name == "path":
                continue
            value = to_plain(getattr(obj, f.name))
            if isinstance(obj, Light) and f.name in ("cone", "falloff"):
                out.update(value)
            else:
                out[f.name] = value
        return out
    if isinstance(obj, (tuple, list)):
        return [to_plain(v) for v in obj]
    return obj
