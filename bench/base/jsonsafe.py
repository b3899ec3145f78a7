"""Numbers and data as strict JSON can hold them: NaN and infinities become null.

JSON has no NaN or infinity, and ``json.dumps(..., allow_nan=False)`` refuses
them, so every document the testbench writes (``results.json``, sweep.json,
the tools' results, the report's inline data) goes through ``jsonsafe``; a
single number that may not exist (a PSNR of identical images, a bias
relative to a black reference) goes through ``finite``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def finite(x: Any) -> float | None:
    """``x`` as a float where it is a finite real number, else None (NaN, infinities, bools, anything else)."""
    if isinstance(x, bool | np.bool_) or not isinstance(x, int | float | np.integer | np.floating):
        return None
    value = float(x)
    return value if math.isfinite(value) else None


def jsonsafe(x: Any) -> Any:
    """Plain JSON data: NaN and infinities as None, numpy scalars and arrays as Python ones, tuples as lists,
    keys as strings; integers stay integers, and anything JSON cannot hold is left for ``json.dumps`` to refuse."""
    if isinstance(x, Mapping):
        return {str(k): jsonsafe(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, list | tuple):
        return [jsonsafe(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
