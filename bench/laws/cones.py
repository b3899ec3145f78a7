"""The cone laws of today's engines: a spot's factor between an inner and an outer angle.

Notation, as ``docs/laws.md``: c = cos(theta), theta the angle between the
spot's axis and the direction from the light to the point lit; I and O the
inner and outer angles (degrees in the scene file, half-angles from the axis
as glTF's ``innerConeAngle`` and ``outerConeAngle``; an engine that takes the
full angle, as Babylon and Unity do, is given 2 O); t = saturate((c - cos O)
* scale), scale = 1 / (cos I - cos O) with each engine's floor on the
difference.  Each class's docstring gives its formula with its source.

Parameters, by scene key relative to the light: ``cone.inner_angle`` (for
laws that have one, in [0, outer)), ``cone.outer_angle`` ((0, 90]) and, for
Godot's and Babylon's standard cone, ``cone.exponent``.  A cone law's
physical equivalent is itself: the physical spot emitter carries the same
angular profile (``bench.physical.emitters``), so the comparison measures no
cone error, only the distance law's window and clamp.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from bench.laws.arrays import (
    Value,
    constant_like,
    cosine_of_degrees,
    drjit_of,
    exp2,
    gl_power,
    maximum,
    saturate,
    select,
    smoothstep,
)
from bench.laws.base import ConeLaw, LawError, finite_number
from bench.laws.windowed import glsl_float

EXPONENT_RANGE = (0.0, 128.0)
LOG2_HUNDRED = 6.64385618977  # -log2(0.01): Babylon's physical cone is at 1 % of its peak at the outer angle


@dataclass(frozen=True)
class AngleCone(ConeLaw):
    """What the angle-based cones share: ``inner_angle`` (where ``HAS_INNER``), ``outer_angle``, ``exponent`` (where
    ``HAS_EXPONENT``), in degrees; the defaults are glTF's (0 and 45 degrees)."""

    inner_angle: float = 0.0
    outer_angle: float = 45.0
    exponent: float | None = None

    HAS_INNER: ClassVar[bool] = True
    HAS_EXPONENT: ClassVar[bool] = False
    DEFAULT_EXPONENT: ClassVar[float] = 1.0

    def __post_init__(self) -> None:
        outer = finite_number(self.outer_angle, "cone.outer_angle")
        if not 0.0 < outer <= 90.0:
            raise LawError(f"cone.outer_angle: must be in (0, 90] degrees, got {outer:g}")
        inner = finite_number(self.inner_angle, "cone.inner_angle")
        if self.HAS_INNER and not 0.0 <= inner < outer:
            raise LawError(f"cone.inner_angle: must be in [0, outer_angle = {outer:g}) degrees, got {inner:g}")
        if self.HAS_EXPONENT:
            e = finite_number(self.DEFAULT_EXPONENT if self.exponent is None else self.exponent, "cone.exponent")
            if not EXPONENT_RANGE[0] <= e <= EXPONENT_RANGE[1] or (e == 0.0 and self.NAME == "godot"):
                lower = "(0" if self.NAME == "godot" else "[0"  # Godot divides by it
                raise LawError(f"cone.exponent: must be in {lower}, 128], got {e:g}")
            object.__setattr__(self, "exponent", e)
        elif self.exponent is not None:
            raise LawError(f"cone.exponent: the cone {self.NAME!r} has no exponent")
        object.__setattr__(self, "outer_angle", outer)
        object.__setattr__(self, "inner_angle", inner if self.HAS_INNER else 0.0)

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> AngleCone:
        allowed = {"law", "outer_angle", *(("inner_angle",) if cls.HAS_INNER else ()),
                   *(("exponent",) if cls.HAS_EXPONENT else ())}  # fmt: skip
        for key in table:
            if key not in allowed:
                raise LawError(f"cone.{key}: unknown key for the cone {cls.NAME!r} (allowed: "
                               f"{', '.join(sorted(allowed))})")  # fmt: skip
        return cls(table.get("inner_angle", 0.0), table.get("outer_angle", 45.0), table.get("exponent"))

    @classmethod
    def from_fields(cls, data: Mapping[str, Any]) -> AngleCone:
        return cls.from_table(data.get("cone", {"law": cls.NAME}))

    def fields(self) -> dict[str, Any]:
        table: dict[str, Any] = {"law": self.NAME}
        if self.HAS_INNER:
            table["inner_angle"] = self.inner_angle
        table["outer_angle"] = self.outer_angle
        if self.HAS_EXPONENT:
            table["exponent"] = self.exponent
        return {"cone": table}

    def parameters(self) -> dict[str, float]:
        out = {"cone.inner_angle": self.inner_angle} if self.HAS_INNER else {}
        out["cone.outer_angle"] = self.outer_angle
        if self.HAS_EXPONENT:
            out["cone.exponent"] = float(self.exponent)
        return out

    def fit_bounds(self) -> dict[str, tuple[float, float]]:
        bounds = {"cone.inner_angle": (0.0, 89.0), "cone.outer_angle": (0.5, 90.0), "cone.exponent": EXPONENT_RANGE}
        return {key: bounds[key] for key in self.parameters()}

    def physical_equivalent(self) -> AngleCone:
        """The cone itself: the physical emitter carries its profile."""
        return self

    @property
    def is_spot(self) -> bool:
        return True

    @property
    def cos_cutoff(self) -> float:
        """cos(outer angle), in float32 as the kernel holds it: where the cone's light ends."""
        return float(np.cos(np.float32(math.radians(self.outer_angle))))

    @property
    def power_exponent(self) -> float:
        return float(self.exponent) if self.HAS_EXPONENT else 0.0

    def factor(self, cos_spot: Value, p: Mapping[str, Value] | None = None) -> Value:
        p = p or {}
        cos_outer = self._cosine(cos_spot, p, "cone.outer_angle", self.outer_angle)
        cos_inner = self._cosine(cos_spot, p, "cone.inner_angle", self.inner_angle) if self.HAS_INNER else None
        exponent = p.get("cone.exponent", constant_like(cos_spot, self.exponent)) if self.HAS_EXPONENT else None
        return self.profile(cos_spot, cos_inner, cos_outer, exponent)

    def profile(self, c: Value, cos_inner: Value | None, cos_outer: Value, exponent: Value | None) -> Value:
        """The factor at c = cos(theta), given the cosines of the angles (and the exponent)."""
        raise NotImplementedError

    def glsl(self, c: str) -> str:
        """The cone as a GLSL 1.20 expression of the cosine ``c`` (``bench.gl.glsl``), its numbers as float32
        literals computed as the kernel computes them; ``spec_power`` is the shader's x^e with 0^0 = 1."""
        raise NotImplementedError

    def _cosines32(self) -> tuple[np.float32, np.float32]:
        """(cos I, cos O) in float32, as the kernel's opaque scalars hold them."""
        return np.float32(math.cos(math.radians(self.inner_angle))), np.float32(
            math.cos(math.radians(self.outer_angle))
        )

    def _glsl_squared_linear(self, c: str, floor: float | None) -> str:
        cos_inner, cos_outer = self._cosines32()
        difference = cos_inner - cos_outer
        scale = np.float32(1.0) / (difference if floor is None else max(difference, np.float32(floor)))
        return f"squared_linear({c}, {glsl_float(cos_outer)}, {glsl_float(scale)})"

    @staticmethod
    def _cosine(like: Value, p: Mapping[str, Value], key: str, own: float) -> Value:
        given = p.get(key)
        if drjit_of(given) is not None:
            return cosine_of_degrees(given)
        return constant_like(like, math.cos(math.radians(own if given is None else float(given))))


def _scale(cos_inner: Value, cos_outer: Value, floor: float | None) -> Value:
    difference = cos_inner - cos_outer
    return 1.0 / (difference if floor is None else maximum(difference, floor))


def _squared_linear(c: Value, cos_inner: Value, cos_outer: Value, floor: float | None) -> Value:
    t = saturate((c - cos_outer) * _scale(cos_inner, cos_outer, floor))
    return t * t


@dataclass(frozen=True)
class GLTFCone(AngleCone):
    """glTF 2.0 KHR_lights_punctual: t^2, scale 1 / max(0.001, cos I - cos O), offset -cos O scale."""

    NAME, DESCRIPTION = "gltf", "glTF spec t^2"
    SOURCE = "KhronosGroup/glTF, extensions/2.0/Khronos/KHR_lights_punctual/README.md (Inner and Outer Cone Angles)"

    FLOOR: ClassVar[float | None] = 0.001

    def glsl(self, c: str) -> str:
        return self._glsl_squared_linear(c, self.FLOOR)

    def profile(self, c: Value, cos_inner: Value | None, cos_outer: Value, exponent: Value | None) -> Value:
        return _squared_linear(c, cos_inner, cos_outer, self.FLOOR)


@dataclass(frozen=True)
class SampleViewerCone(AngleCone):
    """Khronos glTF-Sample-Viewer's getSpotAttenuation: smoothstep(cos O, cos I, c)."""

    NAME, DESCRIPTION = "sample-viewer", "Sample Viewer smoothstep"
    SOURCE = "KhronosGroup/glTF-Sample-Viewer, source/Renderer/shaders/punctual.glsl (getSpotAttenuation)"

    def glsl(self, c: str) -> str:
        cos_inner, cos_outer = self._cosines32()
        return f"smoothstep({glsl_float(cos_outer)}, {glsl_float(cos_inner)}, {c})"

    def profile(self, c: Value, cos_inner: Value | None, cos_outer: Value, exponent: Value | None) -> Value:
        return smoothstep(cos_outer, cos_inner, c)


@dataclass(frozen=True)
class ThreeJSCone(SampleViewerCone):
    """three.js's getSpotAttenuation: smoothstep(coneCos, penumbraCos, c), coneCos = cos(angle) = cos O and
    penumbraCos = cos(angle (1 - penumbra)) = cos I (GLTFLoader: angle = O, penumbra = 1 - I / O)."""

    NAME, DESCRIPTION = "threejs", "three.js smoothstep"
    SOURCE = "mrdoob/three.js r188, src/renderers/shaders/ShaderChunk/lights_pars_begin.glsl.js"


@dataclass(frozen=True)
class ThreeJSLegacyCone(ThreeJSCone):
    """three.js before r155: the same smoothstep cone."""

    NAME, DESCRIPTION = "threejs-legacy", "three.js legacy smoothstep"
    SOURCE = "mrdoob/three.js r154, src/renderers/shaders/ShaderChunk/lights_pars_begin.glsl.js"


@dataclass(frozen=True)
class FilamentCone(GLTFCone):
    """Filament's getAngleAttenuation: t^2, scale 1 / max(1/1024, cos I - cos O) (LightManager setSpotLightCone)."""

    NAME, DESCRIPTION = "filament", "Filament t^2"
    FLOOR = 1.0 / 1024.0
    SOURCE = "google/filament, filament/src/components/LightManager.cpp and shaders/src/light_punctual.fs"


@dataclass(frozen=True)
class UnrealCone(GLTFCone):
    """Unreal Engine 4's SpotAttenuation: saturate((c - cos O) / (cos I - cos O))^2."""

    NAME, DESCRIPTION = "unreal", "Unreal t^2"
    FLOOR = None
    SOURCE = "EpicGames UE4, Engine/Shaders/Private/DynamicLightingCommon.ush (SpotAttenuation)"


@dataclass(frozen=True)
class GodotCone(AngleCone):
    """Godot 4's spot: 1 - max(1e-4, (1 - max(c, cos O)) / (1 - cos O))^(1/a), a the light's spot_attenuation
    (``exponent`` here, > 0, 1 by default; light_storage.cpp passes the shader 1 / a): no inner angle, no flat
    core."""

    NAME, DESCRIPTION = "godot", "Godot 1 - rim^p"
    HAS_INNER, HAS_EXPONENT, DEFAULT_EXPONENT = False, True, 1.0
    SOURCE = "godotengine/godot 4.x, servers/rendering/renderer_rd/shaders/scene_forward_lights_inc.glsl"

    def glsl(self, c: str) -> str:
        _, cos_outer = self._cosines32()
        o, e = glsl_float(cos_outer), glsl_float(np.float32(1.0) / np.float32(self.exponent))
        return f"(1.0 - spec_power(max((1.0 - max({c}, {o})) / (1.0 - {o}), 0.0001), {e}))"

    def profile(self, c: Value, cos_inner: Value | None, cos_outer: Value, exponent: Value | None) -> Value:
        rim = maximum((1.0 - select(c > cos_outer, c, cos_outer)) / (1.0 - cos_outer), 1e-4)
        return 1.0 - gl_power(rim, 1.0 / exponent)


@dataclass(frozen=True)
class BabylonStandardCone(AngleCone):
    """Babylon.js's standard spot: max(c, 0)^exponent for c >= cos O, else 0 (Babylon's ``angle`` is the full
    angle, 2 O: its shader compares with cos(angle / 2))."""

    NAME, DESCRIPTION = "babylon-standard", "Babylon standard cos^e, hard cut"
    HAS_INNER, HAS_EXPONENT = False, True
    SOURCE = "BabylonJS/Babylon.js, packages/dev/core/src/Shaders/ShadersInclude/lightsFragmentFunctions.fx"
    DEFAULT_EXPONENT = 1.0  # SpotLight requires it; Babylon's glTF loader passes 1

    def glsl(self, c: str) -> str:
        _, cos_outer = self._cosines32()
        return f"({c} >= {glsl_float(cos_outer)} ? spec_power(max({c}, 0.0), {glsl_float(self.exponent)}) : 0.0)"

    def profile(self, c: Value, cos_inner: Value | None, cos_outer: Value, exponent: Value | None) -> Value:
        return select(c >= cos_outer, gl_power(maximum(c, 0.0), exponent), 0.0)


@dataclass(frozen=True)
class BabylonPhysicalCone(AngleCone):
    """Babylon.js's physical spot: exp2(k (c - 1)), k = -log2(0.01) / (1 - cos O): 1 % of the peak at O, no cut."""

    NAME, DESCRIPTION = "babylon-physical", "Babylon physical exp2(k (c - 1))"
    HAS_INNER = False
    SOURCE = "BabylonJS/Babylon.js, packages/dev/core/src/Shaders/ShadersInclude/pbrDirectLightingFalloffFunctions.fx"

    def glsl(self, c: str) -> str:
        _, cos_outer = self._cosines32()
        k = np.float32(LOG2_HUNDRED) / (np.float32(1.0) - cos_outer)
        return f"exp2(({c} - 1.0) * {glsl_float(k)})"

    def profile(self, c: Value, cos_inner: Value | None, cos_outer: Value, exponent: Value | None) -> Value:
        return exp2((c - 1.0) * (LOG2_HUNDRED / (1.0 - cos_outer)))


@dataclass(frozen=True)
class BabylonGLTFCone(GLTFCone):
    """Babylon.js's glTF spot: t^2, scale 1 / max(0.001, cos I - cos O)."""

    NAME, DESCRIPTION = "babylon-gltf", "Babylon glTF t^2"
    SOURCE = BabylonPhysicalCone.SOURCE


@dataclass(frozen=True)
class UnityURPCone(GLTFCone):
    """Unity URP's AngleAttenuation: t^2 on the half-angles, scale 1 / max(0.001, cos I - cos O)."""

    NAME, DESCRIPTION = "unity-urp", "Unity URP t^2"
    SOURCE = "Unity-Technologies/Graphics, com.unity.render-pipelines.universal/ShaderLibrary/RealtimeLights.hlsl"


ANGLE_CONES: tuple[type[AngleCone], ...] = (
    GLTFCone, SampleViewerCone, ThreeJSCone, ThreeJSLegacyCone, FilamentCone, UnrealCone, GodotCone,
    BabylonStandardCone, BabylonPhysicalCone, BabylonGLTFCone, UnityURPCone,
)  # fmt: skip
