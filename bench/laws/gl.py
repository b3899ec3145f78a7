"""GL's light laws (GL 2.1 section 2.14.1, equation 2.4): the polynomial attenuation and the cos^e spot.

The GL kernel (Dr.Jit), the physical emitters and BSDFs (Dr.Jit), the mapping
(Python floats) and the NumPy analyses all call these, so a piece cannot
drift between them:

* ``spot_cutoff_cosine``: cos(cutoff) in float32, as GL implementations store it;
* ``spot_cosine``: -VP . s for unit directions VP towards the light (NumPy);
* ``spot_factor``: (-VP . s)^e inside the cone (-VP . s >= cos(cutoff)), 0 outside;
* ``attenuation_denominator``: kc + kl d + kq d^2 and ``gl_attenuation``, its reciprocal;
* ``GLAttenuation`` and ``GLSpot``: the two as laws of the registry (``bench.laws``), the
  values ``Light.falloff`` and ``Light.cone`` hold for a GL light.

The spot factor and the attenuation take Python floats, NumPy arrays or
Dr.Jit arrays and compute with the library they are given (``bench.laws.arrays``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.base.limits import ATTENUATION_MAX, ATTENUATION_MIN
from bench.laws.arrays import Value, constant_like, drjit_of, gl_power, maximum, reciprocal, select
from bench.laws.base import ConeLaw, DistanceLaw, LawError, finite_number

GL_SPEC = "OpenGL 2.1 specification, section 2.14.1, equation 2.4"


def spot_cutoff_cosine(cutoff_deg: float) -> float:
    """cos(cutoff) computed in float32 and clamped to >= 0, as GL implementations (Mesa) store it.

    The clamp matters at exactly 90 degrees, where float32 gives -4.4e-8: the
    spot then lights the half space in front of it and nothing behind.
    """
    return max(float(np.cos(np.float32(math.radians(cutoff_deg)))), 0.0)


def spot_cosine(to_light: np.ndarray, spot_direction: Any) -> np.ndarray:
    """-VP . s for unit directions ``to_light`` ((N, 3) or (3,)) and the spot direction s (normalised here)."""
    axis = np.asarray(spot_direction, dtype=np.float64)
    return -np.asarray(to_light) @ (axis / np.linalg.norm(axis))


def spot_factor(cos_spot: Value, cos_cutoff: Value, exponent: Value) -> Value:
    """GL's spot factor for ``cos_spot`` = -VP . s: max(cos_spot, 0)^exponent inside the cone, 0 outside.

    Inside means cos_spot >= ``cos_cutoff`` (from ``spot_cutoff_cosine``), the
    unclamped cosine compared, as Mesa does.  A light with cutoff 180 has no
    spot (factor 1): callers leave it out rather than pass it here.
    """
    return select(cos_spot >= cos_cutoff, gl_power(maximum(cos_spot, 0.0), exponent), 0.0)


def attenuation_denominator(d: Value, kc: Value, kl: Value, kq: Value) -> Value:
    """kc + kl d + kq d^2, the polynomial GL's attenuation divides by; d in scene units.

    On Dr.Jit arrays (the float32 kernel) it is two fused multiply-adds; NumPy
    and Python floats keep the float64 sum as written.
    """
    dr = drjit_of(d, kc, kl, kq)
    if dr is not None:
        return dr.fma(dr.fma(kq, d, kl), d, kc)
    return kc + kl * d + kq * d * d


def gl_attenuation(d: Value, kc: Value, kl: Value, kq: Value) -> Value:
    """GL's distance attenuation 1 / (kc + kl d + kq d^2) (``attenuation_denominator``)."""
    return reciprocal(attenuation_denominator(d, kc, kl, kq))


# The scene keys of GL's laws: a GL light's fields in the scene file, at the light's own level.
ATTENUATION_KEYS = ("constant_attenuation", "linear_attenuation", "quadratic_attenuation")
SPOT_KEYS = ("spot_exponent", "spot_cutoff")


@dataclass(frozen=True)
class GLAttenuation(DistanceLaw):
    """GL's attenuation 1 / (kc + kl d + kq d^2), kc, kl, kq >= 0 and not all zero; GL's default is (1, 0, 0)."""

    constant: float = 1.0
    linear: float = 0.0
    quadratic: float = 0.0

    NAME = "gl"
    SOURCE = GL_SPEC
    DESCRIPTION = "GL's polynomial 1 / (kc + kl d + kq d^2)"
    LABEL = "GL's attenuation"

    def __post_init__(self) -> None:
        for key, value in zip(ATTENUATION_KEYS, (self.constant, self.linear, self.quadratic)):
            v = finite_number(value, key)
            if v < 0.0:
                raise LawError(f"{key}: must be >= 0, got {v:g}")
            object.__setattr__(self, key.split("_")[0], v)
        if self.constant == self.linear == self.quadratic == 0.0:
            raise LawError("constant_attenuation: constant, linear and quadratic attenuation are all zero (1/0)")

    @classmethod
    def from_fields(cls, data: Mapping[str, Any]) -> GLAttenuation:
        """The law of a light's scene-file fields (GL's defaults for those not given)."""
        return cls(*(data.get(key, default) for key, default in zip(ATTENUATION_KEYS, (1.0, 0.0, 0.0))))

    def parameters(self) -> dict[str, float]:
        return dict(zip(ATTENUATION_KEYS, (self.constant, self.linear, self.quadratic)))

    def attenuation(self, d: Value, p: Mapping[str, Value] | None = None) -> Value:
        own, p = self.parameters(), p or {}
        return gl_attenuation(d, *(p.get(key, constant_like(d, own[key])) for key in ATTENUATION_KEYS))

    @property
    def coefficients(self) -> tuple[float, float, float]:
        """(kc, kl, kq), as glLight's GL_CONSTANT/LINEAR/QUADRATIC_ATTENUATION take them."""
        return (self.constant, self.linear, self.quadratic)

    def denominator(self, d: Value) -> Value:
        """kc + kl d + kq d^2 (``attenuation_denominator``)."""
        return attenuation_denominator(d, self.constant, self.linear, self.quadratic)

    def physical_equivalent(self) -> GLAttenuation:
        """1/d^2: GL's law with (kc, kl, kq) = (0, 0, 1)."""
        return INVERSE_SQUARE

    def fit_bounds(self) -> dict[str, tuple[float, float]]:
        return dict.fromkeys(ATTENUATION_KEYS, (0.0, ATTENUATION_MAX))

    def fields(self) -> dict[str, Any]:
        return self.parameters()

    def local_exponent(self, d: float) -> float:
        """d ln q / d ln d = (kl d + 2 kq d^2) / q."""
        kc, kl, kq = self.coefficients
        return (kl * d + 2.0 * kq * d * d) / float(attenuation_denominator(d, kc, kl, kq))

    def units_note(self) -> str:
        kc, kl, kq = self.coefficients
        if kl == 0.0 and kq == 0.0:
            shape = "GL's light does not fall off"
        else:
            shape = "GL's light falls off as 1/(kc + kl d + kq d^2)"
        return (
            f"attenuation ({kc:g}, {kl:g}, {kq:g}) against a point light of intensity pi Ld with 1/d^2 falloff; "
            f"{shape}, and the two agree only where kc + kl d + kq d^2 = d^2 (the calibration finds the scale "
            "that best matches)"
        )

    def check_float32(self, key: str) -> None:
        for name, a in self.parameters().items():
            if a != 0.0 and not ATTENUATION_MIN <= a <= ATTENUATION_MAX:
                raise LawError(
                    f"{key}.{name}: must be 0 or in [{ATTENUATION_MIN:g}, {ATTENUATION_MAX:g}] (so that "
                    f"1/(kc + kl d + kq d^2) stays finite and non-zero in float32), got {a:g}"
                )


INVERSE_SQUARE = GLAttenuation(0.0, 0.0, 1.0)  # physical light's falloff, 1/d^2, as GL writes it


@dataclass(frozen=True)
class GLSpot(ConeLaw):
    """GL's spot: max(-VP . s, 0)^exponent inside the cutoff, 0 outside; cutoff in degrees, [0, 90] or 180 (none)."""

    cutoff: float = 180.0
    exponent: float = 0.0

    NAME = "gl"
    SOURCE = GL_SPEC
    DESCRIPTION = "GL's cos^e inside a hard cutoff"

    def __post_init__(self) -> None:
        exponent, cutoff = (finite_number(v, key) for v, key in zip((self.exponent, self.cutoff), SPOT_KEYS))
        if not 0.0 <= exponent <= 128.0:
            raise LawError(f"spot_exponent: must be in [0, 128], got {exponent:g}")
        if not (0.0 <= cutoff <= 90.0 or cutoff == 180.0):
            raise LawError(f"spot_cutoff: must be in [0, 90] or exactly 180, got {cutoff:g}")
        object.__setattr__(self, "exponent", exponent)
        object.__setattr__(self, "cutoff", cutoff)

    @classmethod
    def from_fields(cls, data: Mapping[str, Any]) -> GLSpot:
        return cls(cutoff=data.get("spot_cutoff", 180.0), exponent=data.get("spot_exponent", 0.0))

    @property
    def is_spot(self) -> bool:
        return self.cutoff != 180.0

    @property
    def power_exponent(self) -> float:
        return self.exponent

    @property
    def cos_cutoff(self) -> float:
        """cos(cutoff) as GL stores it (``spot_cutoff_cosine``)."""
        return spot_cutoff_cosine(self.cutoff)

    def parameters(self) -> dict[str, float]:
        return dict(zip(SPOT_KEYS, (self.exponent, self.cutoff)))

    def factor(self, cos_spot: Value, p: Mapping[str, Value] | None = None) -> Value:
        """The spot factor (``spot_factor``); a cutoff given in ``p`` (degrees) has its cosine taken with it, the
        law's own as GL stores it (``cos_cutoff``)."""
        cos_cutoff, exponent = self._cos_cutoff_and_exponent(cos_spot, p or {})
        return spot_factor(cos_spot, cos_cutoff, exponent)

    def edge_derivative(self, cos_spot: Value, p: Mapping[str, Value] | None, width: float) -> Value:
        """Zero, whose derivative in the cutoff is that of the cone's edge spread over ``width`` (straight through).

        On Dr.Jit arrays only.  The spot's edge is a step: at a pixel centre its
        derivative in the cutoff is zero almost everywhere, while the image
        integrated over its pixels moves with the edge.  A logistic step of
        ``width`` in cos (-VP . s), of the height the spot factor has at the edge
        (cos_cutoff^e), has that derivative, summed over the pixels the edge
        crosses; adding it minus itself leaves the value exactly as GL's.
        """
        dr = drjit_of(cos_spot)
        cos_cutoff, exponent = self._cos_cutoff_and_exponent(cos_spot, p or {})
        height = dr.detach(gl_power(cos_cutoff, exponent))
        soft = height * dr.rcp(1.0 + dr.exp((cos_cutoff - cos_spot) / width))
        return soft - dr.detach(soft)

    def _cos_cutoff_and_exponent(self, like: Value, p: Mapping[str, Value]) -> tuple[Value, Value]:
        cutoff = p.get("spot_cutoff")
        dr = drjit_of(cutoff)
        if dr is not None:
            cos_cutoff = dr.maximum(dr.cos(cutoff * (math.pi / 180.0)), 0.0)
        else:
            cos_cutoff = constant_like(like, self.cos_cutoff if cutoff is None else spot_cutoff_cosine(cutoff))
        return cos_cutoff, p.get("spot_exponent", constant_like(like, self.exponent))

    def physical_equivalent(self) -> GLSpot:
        """The spot itself: the physical emitter carries GL's cos^e profile (``bench.physical.emitters``)."""
        return self

    def fit_bounds(self) -> dict[str, tuple[float, float]]:
        return {"spot_exponent": (0.0, 128.0), "spot_cutoff": (0.0, 90.0)}

    def fields(self) -> dict[str, Any]:
        return self.parameters()
