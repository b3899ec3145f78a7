"""Number and text formatting for the report: values with their uncertainty, parameters, safe inline JSON."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from typing import Any

import numpy as np
from markupsafe import Markup

from bench.base.jsonsafe import jsonsafe

NA = "n/a"


def number(x: Any) -> float | None:
    """A real number (NaN and infinities included), or None for anything else (bools too)."""
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        return None
    return float(x)


def fmt(x: Any, digits: int = 4) -> str:
    """A number with ``digits`` significant digits; "n/a" for a non-number or NaN, "∞" for infinity."""
    v = number(x)
    if v is None or math.isnan(v):
        return NA
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{digits}g}"


def share(x: Any, width: int = 0) -> str:
    """A fraction as a percentage with two decimals, the number right-aligned so that the whole takes ``width``;
    "n/a" for None (nothing compared), in the number's place."""
    v = number(x)
    digits = max(width - 2, 0)
    if v is None or math.isnan(v):
        return f"{NA:>{digits}}  " if width else NA
    return f"{100.0 * v:{digits}.2f} %"


def sci(x: Any) -> str:
    """A number in scientific notation with three significant digits; "n/a" for a non-number."""
    v = number(x)
    return NA if v is None else f"{v:.2e}"


def fmt_pm(value: Any, stderr: Any = None) -> str:
    """``value ± stderr``, the error rounded to one significant digit (two when it starts with 1 or 2)
    and the value to the same decimal place.

    Small or large magnitudes share one exponent: ``(1.23 ± 0.05)e-05``. Without a usable error
    the value alone is shown with four significant digits.
    """
    v, s = number(value), number(stderr)
    if v is None or math.isnan(v) or math.isinf(v):
        return fmt(v)
    if s is None or not math.isfinite(s) or s <= 0:
        return fmt(v)
    lead = math.floor(math.log10(s))
    place = lead - 1 if s / 10**lead < 3 else lead  # decimal exponent of the error's last shown digit
    top = max(abs(v), s)
    if 1e-3 <= top < 1e6:
        decimals = max(0, -place)
        return f"{v:.{decimals}f} ± {s:.{decimals}f}"
    exp = math.floor(math.log10(top))
    decimals = max(0, exp - place)
    return f"({v / 10**exp:.{decimals}f} ± {s / 10**exp:.{decimals}f})e{exp:+03d}"


def compact(x: Any) -> str:
    """A short text form of a parameter value: numbers with %g, flat lists in brackets, else JSON."""
    if x is None:
        return "none"
    if isinstance(x, bool):
        return "true" if x else "false"
    if number(x) is not None:
        return fmt(x, 6)
    if isinstance(x, str):
        return x
    if isinstance(x, Sequence) and all(number(e) is not None or isinstance(e, str | bool) for e in x):
        return "[" + ", ".join(compact(e) for e in x) + "]"
    return json.dumps(jsonsafe(x), ensure_ascii=False, separators=(", ", ": "), default=str)


def shown(x: Any) -> str:
    """``compact(x)``, or "n/a" where the value is missing (None or empty)."""
    return NA if x is None or x == "" or x == [] else compact(x)


def script_json(obj: Any) -> Markup:
    """JSON safe to place inside an inline ``<script>``: ``<``, ``>``, ``&``, U+2028/9 escaped as \\uXXXX."""
    text = json.dumps(jsonsafe(obj), ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    for ch in "<>&\u2028\u2029":
        text = text.replace(ch, f"\\u{ord(ch):04x}")
    return Markup(text)


def slug(stem: Any, taken: set[str]) -> str:
    """A folder name for a scene: its stem with anything but letters, digits, '.', '_', '-' replaced."""
    base = re.sub(r"[^A-Za-z0-9._-]+", "-", str(stem or "")).strip(".-") or "scene"
    slug, n = base, 2
    while slug.lower() in taken:
        slug, n = f"{base}-{n}", n + 1
    taken.add(slug.lower())
    return slug
