"""SVG primitives for the pages' inline charts: elements with escaped text and attributes, axes, legends.

Every string that reaches an element (a title, a label, an attribute) is HTML-escaped here, so a chart may
print scene and sweep names as they are; ``root`` returns the finished ``<svg>`` as ``Markup`` for a template.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from markupsafe import Markup, escape

from bench.report.format import number


def attrs(**values: Any) -> str:
    """SVG attributes. A trailing '_' is dropped (class_), other '_' become '-' (stroke_width);
    floats are written with one decimal; None leaves the attribute out."""
    parts = []
    for key, value in values.items():
        if value is not None:
            shown = f"{value:.1f}" if isinstance(value, float) else str(value)
            parts.append(f'{key.rstrip("_").replace("_", "-")}="{escape(shown)}"')
    return " ".join(parts)


def el(tag: str, content: str | None = None, **attributes: Any) -> str:
    """One SVG element, empty or holding ``content`` (escaped)."""
    head = f"{tag} {attrs(**attributes)}"
    return f"<{head}/>" if content is None else f"<{head}>{escape(content)}</{tag}>"


def root(width: int, height: int, title: str, body: str) -> Markup:
    """The outer ``<svg>`` element, sized in CSS pixels, with a title for screen readers and tooltips."""
    head = attrs(xmlns="http://www.w3.org/2000/svg", class_="chart", viewBox=f"0 0 {width} {height}",
                 width=width, height=height, role="img")  # fmt: skip
    return Markup(f"<svg {head}>{el('title', title)}{body}</svg>")


@dataclass(frozen=True)
class Axis:
    """Maps data values in [lo, hi] to pixel positions [start, end], linearly or logarithmically."""

    lo: float
    hi: float
    start: float
    end: float
    log: bool = False

    def __call__(self, v: float) -> float:
        if self.log:
            t = (math.log10(v) - math.log10(self.lo)) / (math.log10(self.hi) - math.log10(self.lo))
        else:
            t = (v - self.lo) / (self.hi - self.lo)
        return self.start + t * (self.end - self.start)

    def shows(self, v: float | None) -> bool:
        return v is not None and math.isfinite(v) and (v > 0 or not self.log) and self.lo <= v <= self.hi

    def ticks(self) -> list[float]:
        """Decades (with 2 and 5 between them over few decades) on wide log axes, else nice linear steps."""
        if self.log and self.hi / self.lo >= 10:
            mantissas = (1,) if math.log10(self.hi / self.lo) > 4 else (1, 2, 5)
            k0, k1 = math.floor(math.log10(self.lo)), math.ceil(math.log10(self.hi))
            found = [m * 10.0**k for k in range(k0, k1 + 1) for m in mantissas]
            return [t for t in found if self.lo <= t * (1 + 1e-9) and t <= self.hi * (1 + 1e-9)]
        step = _nice_step(self.lo, self.hi)
        first = math.ceil(self.lo / step - 1e-9)
        found = [round((first + i) * step, 12) for i in range(int((self.hi - self.lo) / step + 1e-9) + 2)]
        return [t for t in found if self.lo - 1e-12 <= t <= self.hi + 1e-12 and (t > 0 or not self.log)]


def _nice_step(lo: float, hi: float) -> float:
    """The step of 1, 2 or 5 times a power of ten that puts closest to six ticks in [lo, hi]."""
    span = hi - lo
    if not span > 0 or not math.isfinite(span):
        return 1.0
    base = 10.0 ** math.floor(math.log10(span))
    steps = [m * base * 10.0**j for j in (-2, -1, 0) for m in (1, 2, 5)]

    def count(step: float) -> int:
        return math.floor(hi / step + 1e-9) - math.ceil(lo / step - 1e-9) + 1

    return min(steps, key=lambda s: (abs(count(s) - 6), -s))


def extent(values: Iterable[Any], log: bool) -> tuple[float, float] | None:
    """Padded (lo, hi) of the finite values (positive ones on a log axis), or None if there are none."""
    vals = [v for v in (number(x) for x in values) if v is not None and math.isfinite(v) and (v > 0 or not log)]
    if not vals:
        return None
    lo, hi = min(vals), max(vals)
    if log:
        if hi / lo < 1.0001:
            lo, hi = lo / 1.5, hi * 1.5
        pad = (hi / lo) ** 0.04
        return lo / pad, hi * pad
    if hi - lo < 1e-12 * max(abs(lo), abs(hi), 1e-30):
        lo, hi = lo - max(abs(lo) * 0.1, 1e-9), hi + max(abs(hi) * 0.1, 1e-9)
    pad = (hi - lo) * 0.04
    return lo - pad, hi + pad


def text(x: float, y: float, s: str, anchor: str = "middle", cls: str | None = None) -> str:
    return el("text", s, x=float(x), y=float(y), text_anchor=anchor, class_=cls)


def legend(items: Sequence[tuple[str, str | None, str]], left: float, y: float, right: float) -> str:
    """A legend in rows from (``left``, baseline ``y``), wrapping before ``right``:
    (colour, dash pattern, "fill" or None, label) per entry."""
    parts, x = [], left
    for colour, dash, label in items:
        width = 30 + 6.2 * len(label)
        if x > left and x + width > right:
            x, y = left, y + 15
        if dash == "fill":
            parts.append(el("rect", x=float(x), y=y - 8.0, width=18, height=9, fill=colour))
        else:
            parts.append(el("line", x1=float(x), y1=y - 4.0, x2=x + 18.0, y2=y - 4.0, stroke=colour,
                             stroke_width=2, stroke_dasharray=dash))  # fmt: skip
        parts.append(text(x + 22, y, label, "start"))
        x += width + 8
    return "".join(parts)
