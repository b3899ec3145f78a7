"""The array library a law computes with: Python floats, NumPy arrays or Dr.Jit arrays, whichever it is given.

Dr.Jit is never imported here: a Dr.Jit array exists only once Dr.Jit is
imported, so NumPy-only code (``bench.compare``) can evaluate the laws
without Dr.Jit or Mitsuba.  ``gl_power`` is GL's x^e with 0^0 = 1, which the
spot factor and the specular term share.
"""

from __future__ import annotations

import math
import sys
from types import ModuleType
from typing import Any

import numpy as np

# A Python float, a NumPy array or a Dr.Jit array (mi.Float, mi.Color3f, ...).
Value = Any


def drjit_of(*values: Value) -> ModuleType | None:
    """Dr.Jit, if one of ``values`` is a Dr.Jit array; else None."""
    dr = sys.modules.get("drjit")
    if dr is not None and any(dr.is_array_v(v) for v in values):
        return dr
    return None


def select(condition: Value, a: Value, b: Value) -> Value:
    """``a`` where ``condition`` holds, else ``b``: ``dr.select``, ``np.where`` or a plain conditional."""
    dr = drjit_of(condition, a, b)
    if dr is not None:
        return dr.select(condition, a, b)
    if np.ndim(condition) or np.ndim(a) or np.ndim(b):
        return np.where(condition, a, b)
    return a if condition else b


def maximum(a: Value, b: Value) -> Value:
    """max(a, b); ``b`` a number or, on Dr.Jit arrays, an opaque scalar."""
    dr = drjit_of(a)
    if dr is not None:
        return dr.maximum(a, b)
    return np.maximum(a, b) if np.ndim(a) else max(a, b)


def reciprocal(q: Value) -> Value:
    """1 / q: ``dr.rcp`` on Dr.Jit arrays (the float32 kernel), a division otherwise."""
    dr = drjit_of(q)
    return dr.rcp(q) if dr is not None else 1.0 / q


def constant_like(like: Value, v: Value) -> Value:
    """``v``, a law's own number, as an opaque scalar where ``like`` is a Dr.Jit array (one compiled kernel for
    any value, as for a value given in its place); unchanged otherwise."""
    dr = drjit_of(like)
    if dr is None or dr.is_array_v(v):
        return v
    return dr.opaque(dr.leaf_t(type(like)) if dr.depth_v(like) > 1 else type(like), float(v))


def gl_power(x: Value, e: Value) -> Value:
    """x^e for x >= 0 with GL's convention 0^0 = 1 (e may be a Python number or, in Dr.Jit, an opaque variable)."""
    dr = drjit_of(x, e)
    if dr is None:
        return x**e  # Python's and NumPy's pow already give 0^0 = 1
    if not dr.is_array_v(e) and e == 0:
        return dr.ones(type(x), dr.width(x))  # known on the host: no power in the kernel at all
    # exp2(e log2 x) alone is NaN at x = 0 for e = 0 (0 * -inf); the floor keeps log2 finite.
    powered = dr.select(x > 0, dr.exp2(e * dr.log2(dr.maximum(x, 1e-38))), 0.0)
    return dr.select(e == 0, 1.0, powered) if dr.is_array_v(e) else powered


def saturate(x: Value) -> Value:
    """x clamped to [0, 1] (HLSL's saturate, GLSL's clamp(x, 0, 1))."""
    dr = drjit_of(x)
    if dr is not None:
        return dr.clip(x, 0.0, 1.0)
    return np.clip(x, 0.0, 1.0) if np.ndim(x) else min(max(x, 0.0), 1.0)


def power(x: Value, e: Value) -> Value:
    """x^e for x > 0 (GLSL's pow); e = 1 or 2 known on the host is x or x * x, as exact as the engines' d * d."""
    dr = drjit_of(x, e)
    if dr is None:
        return np.power(x, e) if np.ndim(x) or np.ndim(e) else x**e
    if not dr.is_array_v(e) and e in (1, 2):
        return x if e == 1 else x * x
    return dr.exp2(e * dr.log2(x))


def exp2(x: Value) -> Value:
    dr = drjit_of(x)
    if dr is not None:
        return dr.exp2(x)
    return np.exp2(x)


def cosine_of_degrees(angle: Value) -> Value:
    """cos(angle) for an angle in degrees: the law's own number on the host, a Dr.Jit value in the kernel."""
    dr = drjit_of(angle)
    if dr is not None:
        return dr.cos(angle * (math.pi / 180.0))
    return np.cos(np.radians(angle)) if np.ndim(angle) else math.cos(math.radians(angle))


def smoothstep(edge0: Value, edge1: Value, x: Value) -> Value:
    """GLSL's smoothstep: t^2 (3 - 2 t), t = saturate((x - edge0) / (edge1 - edge0)); edge0 != edge1."""
    t = saturate((x - edge0) / (edge1 - edge0))
    return t * t * (3.0 - 2.0 * t)
