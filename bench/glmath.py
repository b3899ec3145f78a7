"""Pieces of GL's lighting equation (GL 2.1 section 2.14.1), written once for every side that evaluates them.

The GL kernel (Dr.Jit), the physical emitters and BSDFs (Dr.Jit), the mapping
(Python floats) and the NumPy analyses all call these, so a piece cannot
drift between them:

* ``gl_power``: x^e for x >= 0 with GL's 0^0 = 1;
* ``spot_cutoff_cosine``: cos(cutoff) in float32, as GL implementations store it;
* ``spot_cosine``: -VP . s for unit directions VP towards the light (NumPy);
* ``spot_factor``: (-VP . s)^e inside the cone (-VP . s >= cos(cutoff)), 0 outside;
* ``attenuation_denominator``: kc + kl d + kq d^2 and ``gl_attenuation``, its reciprocal.

The power, the spot factor and the attenuation take Python floats, NumPy
arrays or Dr.Jit arrays and compute with the library they are given.  Dr.Jit
is never imported here: a Dr.Jit array exists only once Dr.Jit is imported,
so NumPy-only code (``bench.compare``) can use this module without Dr.Jit or
Mitsuba.
"""

from __future__ import annotations

import math
import sys
from types import ModuleType
from typing import Any

import numpy as np

# A Python float, a NumPy array or a Dr.Jit array (mi.Float, mi.Color3f, ...).
Value = Any


def _drjit(*values: Value) -> ModuleType | None:
    """Dr.Jit, if one of ``values`` is a Dr.Jit array; else None."""
    dr = sys.modules.get("drjit")
    if dr is not None and any(dr.is_array_v(v) for v in values):
        return dr
    return None


def _select(condition: Value, a: Value, b: Value) -> Value:
    """``a`` where ``condition`` holds, else ``b``: ``dr.select``, ``np.where`` or a plain conditional."""
    dr = _drjit(condition, a, b)
    if dr is not None:
        return dr.select(condition, a, b)
    if np.ndim(condition) or np.ndim(a) or np.ndim(b):
        return np.where(condition, a, b)
    return a if condition else b


def _maximum(a: Value, b: float) -> Value:
    dr = _drjit(a)
    if dr is not None:
        return dr.maximum(a, b)
    return np.maximum(a, b) if np.ndim(a) else max(a, b)


def gl_power(x: Value, e: Value) -> Value:
    """x^e for x >= 0 with GL's convention 0^0 = 1 (e may be a Python number or, in Dr.Jit, an opaque variable)."""
    dr = _drjit(x, e)
    if dr is None:
        return x**e  # Python's and NumPy's pow already give 0^0 = 1
    if not dr.is_array_v(e) and e == 0:
        return dr.ones(type(x), dr.width(x))  # known on the host: no power in the kernel at all
    # exp2(e log2 x) alone is NaN at x = 0 for e = 0 (0 * -inf); the floor keeps log2 finite.
    powered = dr.select(x > 0, dr.exp2(e * dr.log2(dr.maximum(x, 1e-38))), 0.0)
    return dr.select(e == 0, 1.0, powered) if dr.is_array_v(e) else powered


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
    return _select(cos_spot >= cos_cutoff, gl_power(_maximum(cos_spot, 0.0), exponent), 0.0)


def attenuation_denominator(d: Value, kc: Value, kl: Value, kq: Value) -> Value:
    """kc + kl d + kq d^2, the polynomial GL's attenuation divides by; d in scene units.

    On Dr.Jit arrays (the float32 kernel) it is two fused multiply-adds; NumPy
    and Python floats keep the float64 sum as written.
    """
    dr = _drjit(d, kc, kl, kq)
    if dr is not None:
        return dr.fma(dr.fma(kq, d, kl), d, kc)
    return kc + kl * d + kq * d * d


def gl_attenuation(d: Value, kc: Value, kl: Value, kq: Value) -> Value:
    """GL's distance attenuation 1 / (kc + kl d + kq d^2) (``attenuation_denominator``)."""
    q = attenuation_denominator(d, kc, kl, kq)
    dr = _drjit(q)
    return dr.rcp(q) if dr is not None else 1.0 / q
