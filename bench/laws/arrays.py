"""The array library a law computes with: Python floats, NumPy arrays or Dr.Jit arrays, whichever it is given.

Dr.Jit is never imported here: a Dr.Jit array exists only once Dr.Jit is
imported, so NumPy-only code (``bench.compare``) can evaluate the laws
without Dr.Jit or Mitsuba.  ``gl_power`` is GL's x^e with 0^0 = 1, which the
spot factor and the specular term share.
"""

from __future__ import annotations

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


def maximum(a: Value, b: float) -> Value:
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
