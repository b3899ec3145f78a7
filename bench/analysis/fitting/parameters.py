"""What a fit may change: GL parameters by their scene keys, each with the reparametrisation that keeps it valid.

A parameter is named as the scene file names it, and fitted as one of three kinds:

* ``scale``: one factor g on a colour (``lights[0].diffuse``): the colour
  g x (as configured);
* ``rgb``: the colour's three channels apart (``lights[0].diffuse.rgb``);
* ``bounded``: a number (the attenuation kc, kl, kq; shininess and spot
  exponent; the spot cutoff in degrees).

Every one is v = hi sigmoid(u) with u unconstrained, hi the largest value a
scene file may hold (``bench.base.limits``: 1e6 for colours and attenuation, 128
for shininess and spot exponent, 90 degrees for a cutoff), so the optimiser
never leaves the valid range; far below hi, v ~ hi e^u moves in proportion
to itself, as a scale should.  The kernel sees v (a scale times the
configured colour, formed in the kernel), and the chain rule dv/du is applied
on the host in float64.  The sigmoid reaches its bounds only in the limit, so
a start exactly on a bound moves inside by ``EDGE`` (kc = 0 starts at 1e-3);
the initial loss is the scene's own.  A fitted attenuation below the scene
format's smallest non-zero value (1e-6) is written as 0.

``default_parameters`` picks what makes sense for a scene's lights, with the
reason for each; ``parse_parameters`` reads ``--params``, with ``[*]`` for
every light or shape.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from bench.base.limits import ATTENUATION_MIN, COLOUR_LIMIT
from bench.laws import CONE_LAWS, SPOT_KEYS, GLAttenuation, GLSpot
from bench.laws.windowed import ThreeJS
from bench.scene.model import Scene, SceneError

# An engine's law with every parameter a law of its kind has (range, decay; inner, outer angle, exponent).
ENGINE_LAWS = (ThreeJS(range=1.0), CONE_LAWS["threejs"](), CONE_LAWS["godot"]())
EDGE = 1e-3  # how far inside its bounds a start on a bound is moved: absolute at 0, relative at the top
LIGHT_COLOURS = {"diffuse": "colour", "specular": "colour", "ambient": "colour"}
# A light's fields that can be fitted: its colours and its laws' parameters (GL's: kc, kl, kq, the spot's e and
# cutoff), each law's upper bound.
LIGHT_FIELDS = {**LIGHT_COLOURS, **{key: high for law in (GLAttenuation(), GLSpot(), *ENGINE_LAWS)
                                    for key, (_, high) in law.fit_bounds().items()}}  # fmt: skip
MATERIAL_FIELDS = {"specular": "colour", "diffuse": "colour", "ambient": "colour", "shininess": 128.0}
MODEL_FIELDS = {"ambient": "colour"}
_KEY = re.compile(
    r"^(?:(?P<list>lights|shapes)\[(?P<index>\d+|\*)\]\.(?:(?P<side>material|back_material)\.)?|"
    r"(?P<model>light_model)\.)(?P<field>(?:falloff\.|cone\.)?[a-z_]+)(?P<rgb>\.rgb)?$"
)


class KeyParts(NamedTuple):
    """A parameter key taken apart: ``lights[2].diffuse`` is ("lights", 2, None, "diffuse")."""

    group: str  # "lights", "shapes" or "light_model"
    index: int | None
    side: str | None  # "material" or "back_material" for a shape
    field: str


def key_parts(key: str) -> KeyParts:
    """``key`` (without ``.rgb``) taken apart, or SceneError."""
    m = _KEY.match(key)
    if not m or m["rgb"] or m["index"] == "*":
        raise SceneError(f"{key}: not a parameter key (e.g. lights[0].quadratic_attenuation)")
    if m["model"]:
        return KeyParts("light_model", None, None, m["field"])
    return KeyParts(m["list"], int(m["index"]), m["side"], m["field"])


def sigmoid(u: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(u, dtype=np.float64)))


@dataclass(frozen=True)
class Parameter:
    """One fitted GL parameter: its scene key, kind, configured value and why it is fitted."""

    key: str  # the scene key without ".rgb": lights[0].diffuse, shapes[1].material.shininess, light_model.ambient
    kind: str  # "scale", "rgb" or "bounded"
    configured: tuple[float, ...]  # the scene's value: an RGB colour or one number
    upper: float = 1.0  # hi: v = hi sigmoid(u)
    reason: str = ""

    @property
    def size(self) -> int:
        """How many numbers the optimiser moves."""
        return 3 if self.kind == "rgb" else 1

    @property
    def is_colour(self) -> bool:
        return self.kind in ("scale", "rgb")

    @property
    def name(self) -> str:
        """The key as ``--params`` writes it."""
        return self.key + ".rgb" if self.kind == "rgb" else self.key

    def kernel_values(self, u: np.ndarray) -> np.ndarray:
        """v(u) = hi sigmoid(u): what the kernel is given (a scale, three channels or the number), float64."""
        return self.upper * sigmoid(u)

    def derivative(self, u: np.ndarray) -> np.ndarray:
        """dv/du, elementwise."""
        s = sigmoid(u)
        return self.upper * s * (1.0 - s)

    def start(self, value: tuple[float, ...] | None = None) -> np.ndarray:
        """u for a start at ``value`` (in the scene's terms; default the configured value), moved off the bounds."""
        value = self.configured if value is None else tuple(value)
        if self.kind == "scale":
            ratio = [v / c for v, c in zip(value, self.configured) if c > 0]
            v = np.array([ratio[0] if ratio else 1.0])
        else:
            v = np.asarray(value, dtype=np.float64)
        v = np.clip(v, min(EDGE, 0.5 * self.upper), (1.0 - EDGE) * self.upper)
        return np.log(v) - np.log(self.upper - v)

    def scene_value(self, u: np.ndarray) -> list[float] | float:
        """The value as the scene file writes it: an RGB list for a colour, a number otherwise."""
        v = self.kernel_values(u)
        if self.kind == "scale":
            return [float(v[0] * c) for c in self.configured]
        if self.kind == "rgb":
            return [float(c) for c in v]
        if self.key.endswith("_attenuation") and v[0] < ATTENUATION_MIN:
            return 0.0  # the scene format's attenuation is 0 or at least ATTENUATION_MIN
        return float(v[0])


def configured_value(scene: Scene, key: str) -> tuple[float, ...]:
    """The scene's value at ``key`` (RGB for a colour), or SceneError naming what does not exist."""
    group, i, side, field = key_parts(key)
    if group == "light_model":
        obj = scene.light_model
    elif group == "lights":
        if i >= len(scene.lights):
            raise SceneError(f"{key}: the scene has {len(scene.lights)} light(s), lights[0] to "
                             f"lights[{len(scene.lights) - 1}]")  # fmt: skip
        obj = scene.lights[i]
    else:
        if i >= len(scene.shapes):
            raise SceneError(f"{key}: the scene has {len(scene.shapes)} shape(s)")
        shape = scene.shapes[i]
        obj = shape.back_material if side == "back_material" else shape.material
        if obj is None:
            raise SceneError(f"{key}: shapes[{i}] has no back material (fit shapes[{i}].material instead)")
    laws = obj.law_parameters() if group == "lights" else {}
    value = laws[field] if field in laws else getattr(obj, field)
    return tuple(float(c) for c in value[:3]) if isinstance(value, tuple) else (float(value),)


def make_parameter(scene: Scene, name: str, reason: str = "given with --params") -> Parameter:
    """The parameter ``name`` (a scene key, ``.rgb`` for a colour's channels apart) of ``scene``."""
    m = _KEY.match(name)
    if not m or m["index"] == "*":
        raise SceneError(
            f"--params: {name!r} is not a parameter key; expected e.g. lights[0].quadratic_attenuation, "
            "lights[1].diffuse, lights[1].diffuse.rgb, shapes[0].material.shininess or light_model.ambient"
        )
    fields = MODEL_FIELDS if m["model"] else LIGHT_FIELDS if m["list"] == "lights" else MATERIAL_FIELDS
    if (m["list"] == "shapes") != bool(m["side"]) or m["field"] not in fields:
        where = "light_model" if m["model"] else "lights[i]" if m["list"] == "lights" else "shapes[i].material"
        raise SceneError(f"--params: {name!r}: {where} fields that can be fitted: {', '.join(sorted(fields))}")
    key = name.removesuffix(".rgb")
    kind = fields[m["field"]]
    if m["rgb"] and kind != "colour":
        raise SceneError(f"--params: {name!r}: .rgb is for colours only")
    try:
        configured = configured_value(scene, key)
    except SceneError as err:
        raise SceneError(f"--params: {err}") from None
    light = scene.lights[int(m["index"])] if m["list"] == "lights" else None
    if light is not None and "." in m["field"] and m["field"] not in light.law_parameters():
        has = ", ".join(k for k in light.law_parameters() if "." in k) or "none"
        raise SceneError(f"--params: {name!r}: lights[{m['index']}]'s laws have no such parameter (they have: {has})")
    if light is not None and m["field"] in light.falloff.parameters() and light.is_directional:
        raise SceneError(f"--params: {name!r}: GL ignores the attenuation of a directional light (w = 0)")
    if light is not None and m["field"] in light.cone.parameters() and not light.is_spot:
        raise SceneError(f"--params: {name!r}: lights[{m['index']}] is not a spot (its cutoff is 180)")
    if kind == "colour":
        if m["rgb"]:
            return Parameter(key, "rgb", configured, upper=COLOUR_LIMIT, reason=reason)
        if not any(configured):
            raise SceneError(f"--params: {name!r} is black, so a scale on it does nothing: fit {key}.rgb instead")
        return Parameter(key, "scale", configured, upper=COLOUR_LIMIT / max(abs(c) for c in configured), reason=reason)
    return Parameter(key, "bounded", configured, upper=float(kind), reason=reason)


def parse_parameters(scene: Scene, text: str) -> list[Parameter]:
    """``--params`` as parameters: comma-separated keys, ``lights[*]`` / ``shapes[*]`` for every light or shape."""
    return parse_parameters_and_skips(scene, text)[0]


def parse_parameters_and_skips(scene: Scene, text: str) -> tuple[list[Parameter], list[str]]:
    """``parse_parameters``, and a line per key a ``[*]`` pattern skipped, saying why (a directional light's
    attenuation, a light that is not a spot, a black colour's scale)."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise SceneError("--params: expected one or more comma-separated keys, e.g. lights[0].quadratic_attenuation")
    out: list[Parameter] = []
    skipped: list[str] = []
    for name in names:
        if "[*]" in name:
            count = len(scene.lights) if name.startswith("lights") else len(scene.shapes)
            expanded = [name.replace("[*]", f"[{i}]", 1) for i in range(count)]
            for each in expanded:  # [*] takes the lights or shapes it applies to
                try:
                    out.append(make_parameter(scene, each))
                except SceneError as err:
                    why = str(err).removeprefix("--params: ").removeprefix(f"{each!r}: ")
                    skipped.append(f"{each}: skipped ({name}): {why}")
            if not expanded or not any(p.name in expanded for p in out):
                raise SceneError(f"--params: {name!r} applies to no light or shape of the scene")
        else:
            out.append(make_parameter(scene, name))
    keys = [p.key for p in out]
    for key in keys:
        if keys.count(key) > 1:
            raise SceneError(f"--params: {key} is given twice")
    return out, skipped


def default_parameters(scene: Scene, physical_spot: str = "gl") -> list[Parameter]:
    """What makes sense to fit for ``scene``'s lights and materials, each with its reason.

    * a positional light: its attenuation kc, kl, kq (its colour held: the
      overall scale of kc + kl d + kq d^2 stands for the light's units);
    * a directional light: a scale on its diffuse colour (no attenuation);
    * a light with a specular colour, where a material has one: a scale on it;
    * a spot, when the path tracer uses Mitsuba's profile (``--spot
      mitsuba``): its exponent (with GL's profile it is exact already);
    * a material with a specular colour lit by a specular light: its shininess;
    * the global ambient, where a material reflects it: its three channels.
    """
    materials = [m for s in scene.shapes for m in (s.material, s.back_material) if m is not None]
    specular_material = any(max(m.specular[:3]) > 0 for m in materials)
    specular_light = any(max(light.specular[:3]) > 0 for light in scene.lights)
    out = []
    for i, light in enumerate(scene.lights):
        if light.is_directional:
            if max(light.diffuse[:3]) > 0:
                out.append(make_parameter(scene, f"lights[{i}].diffuse", "directional: its colour scale is its units"))
        else:
            for key in light.falloff.parameters():
                out.append(make_parameter(scene, f"lights[{i}].{key}",
                                          "positional: GL's kc + kl d + kq d^2 against 1/d^2 (its overall scale "
                                          "stands for the light's units; the colour is held)"))  # fmt: skip
        if specular_material and max(light.specular[:3]) > 0:
            out.append(make_parameter(scene, f"lights[{i}].specular", "GL's lobe against the normalised lobe"))
        if light.is_spot and physical_spot == "mitsuba":
            out.append(make_parameter(scene, f"lights[{i}].{SPOT_KEYS[0]}", "GL's cos^e against Mitsuba's ramp"))
    for s, shape in enumerate(scene.shapes):
        for side, material in (("material", shape.material), ("back_material", shape.back_material)):
            if material is not None and specular_light and max(material.specular[:3]) > 0:
                out.append(make_parameter(scene, f"shapes[{s}].{side}.shininess",
                                          "GL's (n.h)^s against the normalised lobe"))  # fmt: skip
    ambient_seen = any(max(m.ambient[:3]) > 0 for m in materials)
    if ambient_seen and max(scene.light_model.ambient[:3]) > 0:
        out.append(
            make_parameter(
                scene,
                "light_model.ambient.rgb",
                "GL's a_cm a_cs against the environment reflected "
                "by the albedo kd + ks: three channels, as a_cm's colour is not the albedo's",
            )
        )
    return out


def with_values(scene: Scene, values: dict[str, list[float] | float]) -> Scene:
    """``scene`` with the values at their keys replaced (a colour keeps its alpha); the model's checks apply.

    Each light, material and the light model is replaced once with all its
    new values, so that no check sees half of them (kc, kl, kq all 0 midway).
    """
    groups: dict[tuple, dict] = {}
    for key, value in values.items():
        group, index, side, field = key_parts(key)
        groups.setdefault((group, index, side), {})[field] = value

    def replaced(obj, fields: dict):
        new = {}
        for field, value in fields.items():
            old = getattr(obj, field)
            new[field] = (*value[:3], old[3]) if isinstance(old, tuple) else float(value)
        return dataclasses.replace(obj, **new)

    def replaced_light(light, fields: dict):
        laws: dict[str, dict[str, float]] = {}
        for field in [f for f in fields if "." in f]:  # an engine's law: falloff.range, cone.outer_angle, ...
            part, name = field.split(".")
            laws.setdefault(part, {})[name] = float(fields.pop(field))
        light = replaced(light, fields) if fields else light
        return dataclasses.replace(light, **{part: dataclasses.replace(getattr(light, part), **new)
                                             for part, new in laws.items()})  # fmt: skip

    lights, shapes, model = list(scene.lights), list(scene.shapes), scene.light_model
    for where, fields in groups.items():
        if where[0] == "light_model":
            model = replaced(model, fields)
        elif where[0] == "lights":
            lights[where[1]] = replaced_light(lights[where[1]], dict(fields))
        else:
            shape = shapes[where[1]]
            shapes[where[1]] = dataclasses.replace(shape, **{where[2]: replaced(getattr(shape, where[2]), fields)})
    return dataclasses.replace(scene, lights=tuple(lights), shapes=tuple(shapes), light_model=model)
