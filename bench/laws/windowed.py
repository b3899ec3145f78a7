"""The distance laws of today's engines: inverse-square light with a window that ends it at a range, and a clamp.

Notation, as ``docs/laws.md``: d the distance to the light and r the range
(both in scene units), x = d / r, W1 = saturate(1 - x^4) (the glTF spec's
window), W2 = W1^2 (Karis 2013, the window most engines use).  Each class's
docstring gives its formula line for line with its source file; the
constants the engines write in metres (or centimetres) are converted with the
scene's ``metres_per_unit``: a clamp at 0.01 m sits at d = 0.01 /
metres_per_unit scene units.  The scale an engine's units put on the whole
law (1/m^2 against 1/unit^2) is a convention of its intensity, not part of
its shape, and is left out: every law here is 1/d^2 at d << r, clamp aside.

A law without a range (``range`` absent) has no window: the spec's
"infinite range".  The engines whose lights always have a range (Filament,
Unreal, Godot, Unity) are then given its limit r -> inf.

Parameters, by scene key relative to the light: ``falloff.range`` (scene
units, > 0, finite) and, for the laws that have one, ``falloff.decay`` (the
exponent of d, in [0, 4]).  Each law is 1/d^2 apart from the window and the
clamp, so its physical equivalent is ``InverseSquare``: physical light
(``bench.physical.mapping``) has neither.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from bench.laws.arrays import Value, constant_like, maximum, power, reciprocal, saturate, select
from bench.laws.base import DistanceLaw, LawError, finite_number

DECAY_RANGE = (0.0, 4.0)
RANGE_BOUNDS = (1e-6, 1e6)  # scene units: x^4 = (d / r)^4 stays finite and resolvable in float32
HALF_MIN = 6.103515625e-05  # the smallest normal half float (2^-14), Unity's floor on d^2


def glsl_float(v: float) -> str:
    """A float32 literal of GLSL 1.20 for ``v`` (rounded to float32 first, as the kernel holds its numbers)."""
    text = f"{float(np.float32(v)):.9g}"
    return text if any(ch in text for ch in ".en") else text + ".0"


def window_w1(d: Value, r: Value) -> Value:
    """The glTF spec's window saturate(1 - (d/r)^4): 1 at the light, 0 from the range on."""
    x2 = (d / r) * (d / r)
    return saturate(1.0 - x2 * x2)


def window_w2(d: Value, r: Value) -> Value:
    """W1^2, the window of Karis 2013 ("Real Shading in Unreal Engine 4") that most engines use."""
    w = window_w1(d, r)
    return w * w


@dataclass(frozen=True)
class WindowedLaw(DistanceLaw):
    """What the windowed laws share: ``range`` (None: no window), ``decay`` (for laws with ``HAS_DECAY``), and
    the scene's ``metres_per_unit`` (not a field of the law's table: the scene's, set by the loader)."""

    range: float | None = None
    decay: float | None = None
    metres_per_unit: float = 1.0

    HAS_RANGE: ClassVar[bool] = True
    HAS_DECAY: ClassVar[bool] = False
    DEFAULT_DECAY: ClassVar[float] = 2.0

    def __post_init__(self) -> None:
        if self.range is not None:
            if not self.HAS_RANGE:
                raise LawError(f"falloff.range: the law {self.NAME!r} has no range")
            r = finite_number(self.range, "falloff.range")
            if r <= 0.0:
                raise LawError(f"falloff.range: must be > 0 (absent: no window), got {r:g}")
            object.__setattr__(self, "range", r)
        if self.HAS_DECAY:
            decay = finite_number(self.DEFAULT_DECAY if self.decay is None else self.decay, "falloff.decay")
            if not DECAY_RANGE[0] <= decay <= DECAY_RANGE[1]:
                raise LawError(f"falloff.decay: must be in [{DECAY_RANGE[0]:g}, {DECAY_RANGE[1]:g}], got {decay:g}")
            object.__setattr__(self, "decay", decay)
        elif self.decay is not None:
            raise LawError(f"falloff.decay: the law {self.NAME!r} has no decay")
        mpu = finite_number(self.metres_per_unit, "metres_per_unit")
        if mpu <= 0.0:
            raise LawError(f"metres_per_unit: must be > 0, got {mpu:g}")
        object.__setattr__(self, "metres_per_unit", mpu)

    @classmethod
    def from_table(cls, table: Mapping[str, Any], metres_per_unit: float = 1.0) -> WindowedLaw:
        allowed = {"law", *(("range",) if cls.HAS_RANGE else ()), *(("decay",) if cls.HAS_DECAY else ())}
        for key in table:
            if key not in allowed:
                raise LawError(f"falloff.{key}: unknown key for the law {cls.NAME!r} (allowed: "
                               f"{', '.join(sorted(allowed))})")  # fmt: skip
        return cls(range=table.get("range"), decay=table.get("decay"), metres_per_unit=metres_per_unit)

    @classmethod
    def from_fields(cls, data: Mapping[str, Any]) -> WindowedLaw:
        return cls.from_table(data.get("falloff", {"law": cls.NAME}), data.get("metres_per_unit", 1.0))

    def fields(self) -> dict[str, Any]:
        table: dict[str, Any] = {"law": self.NAME}
        if self.range is not None:
            table["range"] = self.range
        if self.HAS_DECAY and self.decay != self.DEFAULT_DECAY:
            table["decay"] = self.decay
        return {"falloff": table}

    def parameters(self) -> dict[str, float]:
        out = {} if self.range is None else {"falloff.range": self.range}
        if self.HAS_DECAY:
            out["falloff.decay"] = float(self.decay)
        return out

    def fit_bounds(self) -> dict[str, tuple[float, float]]:
        return {key: RANGE_BOUNDS if key == "falloff.range" else DECAY_RANGE for key in self.parameters()}

    def physical_equivalent(self) -> DistanceLaw:
        """Physical light: 1/d^2, no window and no clamp."""
        return InverseSquare(metres_per_unit=self.metres_per_unit)

    def attenuation(self, d: Value, p: Mapping[str, Value] | None = None) -> Value:
        p = p or {}
        r = p.get("falloff.range", None if self.range is None else constant_like(d, self.range))
        decay = p.get("falloff.decay", self.decay)
        return self.law(d, r, decay)

    def law(self, d: Value, r: Value | None, decay: Value | None) -> Value:
        """The law at distance ``d`` for range ``r`` (None: no window) and ``decay`` (None: the law has none)."""
        raise NotImplementedError

    def glsl(self, d: str) -> str:
        """The law as a GLSL 1.20 expression of the distance ``d`` (``bench.gl.glsl``), its numbers as literals;
        ``window_w1`` and ``window_w2`` are the shader's functions of the same names."""
        raise NotImplementedError

    def _glsl_windowed(self, value: str, d: str, window: str = "window_w2") -> str:
        return value if self.range is None else f"{window}({d}, {glsl_float(self.range)}) * {value}"

    @property
    def in_physical_units(self) -> bool:
        """Whether the law is 1/d^2 but for its window and clamp, so its light needs no unit scale (decay 2)."""
        return not self.HAS_DECAY or self.decay == 2.0

    def metres(self, length_m: float) -> float:
        """A length the engine writes in metres, in scene units."""
        return length_m / self.metres_per_unit

    @property
    def near_clamp(self) -> float | None:
        """The distance (scene units) below which the law's clamp holds it, or None where it has none."""
        return None

    def local_exponent(self, d: float) -> float:
        """-d ln A / d ln d, by a central difference in ln d (float64): 2 where the law is 1/d^2."""
        h = 1e-5
        lo, hi = float(self.attenuation(d * math.exp(-h))), float(self.attenuation(d * math.exp(h)))
        if lo <= 0.0 or hi <= 0.0:
            return math.inf
        return (math.log(lo) - math.log(hi)) / (2.0 * h)

    def units_note(self) -> str:
        where = "no range: no window" if self.range is None else f"range {self.range:g}"
        return (
            f"{self.DESCRIPTION} ({where}) against a point light of intensity pi Ld with 1/d^2 falloff: the two "
            "differ by the window and the clamp alone"
        )

    def check_float32(self, key: str) -> None:
        if self.range is not None and not RANGE_BOUNDS[0] <= self.range <= RANGE_BOUNDS[1]:
            raise LawError(f"{key}.falloff.range: must be in [{RANGE_BOUNDS[0]:g}, {RANGE_BOUNDS[1]:g}] scene units "
                           f"(so that (d / r)^4 stays resolvable in float32), got {self.range:g}")  # fmt: skip


def in_scene_units(law: DistanceLaw, metres_per_unit: float) -> DistanceLaw:
    """``law`` in a scene of ``metres_per_unit`` (itself where that changes nothing; ``LawError`` unless > 0)."""
    if finite_number(metres_per_unit, "metres_per_unit") <= 0.0:
        raise LawError(f"metres_per_unit: must be > 0, got {metres_per_unit:g}")
    if getattr(law, "metres_per_unit", metres_per_unit) == metres_per_unit:
        return law
    return dataclasses.replace(law, metres_per_unit=float(metres_per_unit))


def _windowed(value: Value, d: Value, r: Value | None, window=window_w2) -> Value:
    return value if r is None else value * window(d, r)


@dataclass(frozen=True)
class ClampedInverseSquare(WindowedLaw):
    """1/d^2 with the engine's window (``WINDOW``: W1, W2 or none) and its clamp: d^2 floored at ``FLOOR``, or
    ``OFFSET`` added to it (Unreal's 1 cm^2); in metres^2 where ``IN_METRES`` (converted with metres_per_unit)."""

    WINDOW: ClassVar[str | None] = "window_w2"
    FLOOR: ClassVar[float | None] = None
    OFFSET: ClassVar[float | None] = None
    IN_METRES: ClassVar[bool] = True

    def _square(self, area: float | None) -> float | None:
        """``area`` (a floor or an offset on d^2) in scene units^2."""
        return None if area is None else area / self.metres_per_unit**2 if self.IN_METRES else area

    def law(self, d: Value, r: Value | None, decay: Value | None) -> Value:
        floor, offset = self._square(self.FLOOR), self._square(self.OFFSET)
        d2 = d * d
        if floor is not None:
            d2 = maximum(d2, constant_like(d, floor))
        if offset is not None:
            d2 = d2 + constant_like(d, offset)
        window = {"window_w1": window_w1, "window_w2": window_w2}.get(self.WINDOW)
        return reciprocal(d2) if window is None or r is None else window(d, r) * reciprocal(d2)

    def glsl(self, d: str) -> str:
        floor, offset = self._square(self.FLOOR), self._square(self.OFFSET)
        d2 = f"{d} * {d}"
        if floor is not None:
            d2 = f"max({d2}, {glsl_float(floor)})"
        if offset is not None:
            d2 = f"{d2} + {glsl_float(offset)}"
        value = f"(1.0 / ({d2}))"
        return value if self.WINDOW is None else self._glsl_windowed(value, d, self.WINDOW)

    @property
    def near_clamp(self) -> float | None:
        area = self._square(self.FLOOR if self.FLOOR is not None else self.OFFSET)
        return None if area is None else math.sqrt(area)  # for an offset: where it halves the light


@dataclass(frozen=True)
class InverseSquare(ClampedInverseSquare):
    """Physical light's 1/d^2, with no window and no clamp (infinite at the light)."""

    NAME, LABEL, DESCRIPTION = "inverse-square", "1/d^2", "physical 1/d^2"
    SOURCE = "the inverse-square law of a point source (radiometry)"
    HAS_RANGE, WINDOW = False, None

    def physical_equivalent(self) -> DistanceLaw:
        return self


@dataclass(frozen=True)
class GLTFSpec(ClampedInverseSquare):
    """glTF 2.0 KHR_lights_punctual: W1 / d^2, "recommended"; zero beyond the range; no range: 1/d^2; no clamp."""

    NAME, LABEL, DESCRIPTION, WINDOW = "gltf", "glTF window", "glTF spec W1 / d^2", "window_w1"
    SOURCE = "KhronosGroup/glTF, extensions/2.0/Khronos/KHR_lights_punctual/README.md (Range Property)"


@dataclass(frozen=True)
class SampleViewer(GLTFSpec):
    """Khronos glTF-Sample-Viewer's getRangeAttenuation: W1 / d^2 (range <= 0: 1 / d^2), as the spec."""

    NAME, LABEL, DESCRIPTION = "sample-viewer", "Sample Viewer window", "Sample Viewer W1 / d^2"
    SOURCE = "KhronosGroup/glTF-Sample-Viewer, source/Renderer/shaders/punctual.glsl (getRangeAttenuation)"


@dataclass(frozen=True)
class Filament(ClampedInverseSquare):
    """Filament's getDistanceAttenuation: W2 / max(d^2, 1e-4), d in metres (the clamp at 1 cm)."""

    NAME, LABEL, DESCRIPTION, FLOOR = "filament", "Filament window", "Filament W2 / max(d^2, 1e-4 m^2)", 1e-4
    SOURCE = "google/filament, shaders/src/light_punctual.fs (getDistanceAttenuation)"


@dataclass(frozen=True)
class Unreal(ClampedInverseSquare):
    """Unreal Engine 4's inverse-squared falloff (Karis 2013): W2 / (d^2 + 1), d in centimetres."""

    NAME, LABEL, DESCRIPTION, OFFSET = "unreal", "Unreal window", "Unreal W2 / (d^2 + 1 cm^2)", 1e-4
    SOURCE = "EpicGames UE4, Engine/Shaders/Private/DynamicLightingCommon.ush (inverse squared falloff)"


@dataclass(frozen=True)
class BabylonPhysical(ClampedInverseSquare):
    """Babylon.js's physical falloff: 1 / max(d^2, 1e-7), no window (the range is ignored); Babylon has no unit."""

    NAME, LABEL, DESCRIPTION = "babylon-physical", "Babylon physical clamp", "Babylon physical 1 / max(d^2, 1e-7)"
    SOURCE = "BabylonJS/Babylon.js, packages/dev/core/src/Shaders/ShadersInclude/pbrDirectLightingFalloffFunctions.fx"
    HAS_RANGE, WINDOW, FLOOR, IN_METRES = False, None, 1e-7, False


@dataclass(frozen=True)
class BabylonGLTF(BabylonPhysical):
    """Babylon.js's glTF falloff: W2 / max(d^2, 1e-7)."""

    NAME, LABEL, DESCRIPTION = "babylon-gltf", "Babylon glTF window", "Babylon glTF W2 / max(d^2, 1e-7)"
    HAS_RANGE, WINDOW = True, "window_w2"


@dataclass(frozen=True)
class UnityURP(ClampedInverseSquare):
    """Unity URP's DistanceAttenuation: W2 / max(d^2, HALF_MIN), d in metres (URP computes the window in half
    precision; here in float32)."""

    NAME, LABEL, DESCRIPTION, FLOOR = "unity-urp", "Unity URP window", "Unity URP W2 / max(d^2, HALF_MIN)", HALF_MIN
    SOURCE = "Unity-Technologies/Graphics, com.unity.render-pipelines.universal/ShaderLibrary/RealtimeLights.hlsl"


@dataclass(frozen=True)
class ThreeJS(WindowedLaw):
    """three.js r155+ getDistanceAttenuation: W2 / max(d^decay, 0.01), the window only for distance > 0."""

    NAME, DESCRIPTION, LABEL = "threejs", "three.js W2 / max(d^decay, 0.01)", "three.js window"
    HAS_DECAY = True
    SOURCE = "mrdoob/three.js r188, src/renderers/shaders/ShaderChunk/lights_pars_begin.glsl.js"

    def glsl(self, d: str) -> str:
        powered = f"{d} * {d}" if self.decay == 2 else f"pow({d}, {glsl_float(self.decay)})"
        floor = glsl_float(0.01 * self.metres_per_unit ** -float(self.decay))
        return self._glsl_windowed(f"(1.0 / max({powered}, {floor}))", d)

    def law(self, d: Value, r: Value | None, decay: Value | None) -> Value:
        floor = constant_like(d, 0.01 * self.metres_per_unit ** -float(self.decay))
        return _windowed(reciprocal(maximum(power(d, decay), floor)), d, r)

    @property
    def near_clamp(self) -> float | None:
        return self.metres(0.01 ** (1.0 / self.decay)) if self.decay > 0 else None


@dataclass(frozen=True)
class ThreeJSLegacy(WindowedLaw):
    """three.js "legacy lights" (before r155, removed in r165): saturate(1 - d/r)^decay for distance > 0 and
    decay > 0, else 1: no inverse square at all."""

    NAME, DESCRIPTION, LABEL = "threejs-legacy", "three.js legacy saturate(1 - d/r)^decay", "three.js legacy falloff"
    HAS_DECAY = True
    SOURCE = "mrdoob/three.js r154, src/renderers/shaders/ShaderChunk/lights_pars_begin.glsl.js (LEGACY_LIGHTS)"

    @property
    def in_physical_units(self) -> bool:
        return False  # no inverse square: its units are as arbitrary as GL's

    def glsl(self, d: str) -> str:
        if self.range is None or self.decay == 0:
            return "1.0"
        t = f"clamp(1.0 - {d} / {glsl_float(self.range)}, 0.0, 1.0)"
        return f"({t} > 0.0 ? pow({t}, {glsl_float(self.decay)}) : 0.0)"

    def law(self, d: Value, r: Value | None, decay: Value | None) -> Value:
        if r is None or (isinstance(decay, float | int) and decay == 0):
            return constant_like(d, 1.0) + 0.0 * d
        t = saturate(1.0 - d / r)
        return select(t > 0.0, power(maximum(t, 1e-30), decay), 0.0)


@dataclass(frozen=True)
class Godot(WindowedLaw):
    """Godot 4's get_omni_attenuation: W2 max(d, 1e-4)^-decay, d in metres; the light's attenuation is the decay,
    1 by default."""

    NAME, DESCRIPTION, LABEL = "godot", "Godot W2 max(d, 1e-4)^-decay", "Godot window"
    HAS_DECAY = True
    SOURCE = "godotengine/godot 4.x, servers/rendering/renderer_rd/shaders/scene_forward_lights_inc.glsl"
    DEFAULT_DECAY = 1.0  # Light3D's PARAM_ATTENUATION default (scene/3d/light_3d.cpp)

    def glsl(self, d: str) -> str:
        floored = f"max({d}, {glsl_float(self.metres(1e-4))})"
        powered = {2.0: f"{floored} * {floored}", 1.0: floored}.get(
            self.decay, f"pow({floored}, {glsl_float(self.decay)})"
        )
        return self._glsl_windowed(f"(1.0 / ({powered}))", d)

    def law(self, d: Value, r: Value | None, decay: Value | None) -> Value:
        return _windowed(reciprocal(power(maximum(d, constant_like(d, self.metres(1e-4))), decay)), d, r)

    @property
    def near_clamp(self) -> float | None:
        return self.metres(1e-4)


@dataclass(frozen=True)
class BabylonStandard(WindowedLaw):
    """Babylon.js's standard falloff: max(0, 1 - d / r), no inverse square; no range: 1."""

    NAME, DESCRIPTION, LABEL = "babylon-standard", "Babylon standard max(0, 1 - d/r)", "Babylon standard falloff"
    SOURCE = "BabylonJS/Babylon.js, packages/dev/core/src/Shaders/ShadersInclude/pbrDirectLightingFalloffFunctions.fx"

    @property
    def in_physical_units(self) -> bool:
        return False  # no inverse square

    def glsl(self, d: str) -> str:
        return "1.0" if self.range is None else f"max(1.0 - {d} / {glsl_float(self.range)}, 0.0)"

    def law(self, d: Value, r: Value | None, decay: Value | None) -> Value:
        return constant_like(d, 1.0) + 0.0 * d if r is None else maximum(1.0 - d / r, 0.0)


WINDOWED_LAWS: tuple[type[WindowedLaw], ...] = (
    InverseSquare, GLTFSpec, SampleViewer, ThreeJS, ThreeJSLegacy, Filament, Unreal, Godot,
    BabylonStandard, BabylonPhysical, BabylonGLTF, UnityURP,
)  # fmt: skip
