"""Inline SVG charts: axes, the falloff curves and their ratio, the error ladder as a waterfall."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import numpy as np
from markupsafe import Markup, escape

from bench.compare.falloff import gl_attenuation
from bench.report.format import NA, fmt, fmt_pm, number
from bench.results_model import FalloffAnalysis, Ladder

GL_COLOUR, PHYS_COLOUR, FIT_COLOUR, RATIO_COLOUR = "#1f5fa8", "#d0590c", "#6a51a3", "#333333"
POS_COLOUR, NEG_COLOUR, START_COLOUR, TOTAL_COLOUR = "#2c7bb6", "#d7691c", "#1f5fa8", "#444444"
WITHIN_FILL, BAND_FILL, HIST_FILL = "rgba(27, 158, 119, 0.35)", "rgba(27, 158, 119, 0.15)", "#d9d9d9"


def _attrs(**attrs: Any) -> str:
    """SVG attributes. A trailing '_' is dropped (class_), other '_' become '-' (stroke_width);
    floats are written with one decimal; None leaves the attribute out."""
    parts = []
    for key, value in attrs.items():
        if value is not None:
            shown = f"{value:.1f}" if isinstance(value, float) else str(value)
            parts.append(f'{key.rstrip("_").replace("_", "-")}="{escape(shown)}"')
    return " ".join(parts)


def _el(tag: str, text: str | None = None, **attrs: Any) -> str:
    """One SVG element, empty or holding ``text`` (escaped)."""
    return f"<{tag} {_attrs(**attrs)}/>" if text is None else f"<{tag} {_attrs(**attrs)}>{escape(text)}</{tag}>"


def _svg(width: int, height: int, title: str, body: str) -> Markup:
    """The outer ``<svg>`` element, sized in CSS pixels, with a title for screen readers and tooltips."""
    head = _attrs(xmlns="http://www.w3.org/2000/svg", class_="chart", viewBox=f"0 0 {width} {height}",
                  width=width, height=height, role="img")  # fmt: skip
    return Markup(f"<svg {head}>{_el('title', title)}{body}</svg>")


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


def _extent(values: Iterable[Any], log: bool) -> tuple[float, float] | None:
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


def _polyline(xs: Sequence[Any], ys: Sequence[Any], x: Axis, y: Axis, colour: str, dash: str | None = None) -> str:
    """Lines through the points both axes can show, broken wherever a point cannot be shown."""
    runs: list[list[str]] = [[]]
    for a, b in zip(map(number, xs), map(number, ys)):
        if x.shows(a) and y.shows(b):
            runs[-1].append(f"{x(a):.1f},{y(b):.1f}")  # type: ignore[arg-type]
        elif runs[-1]:
            runs.append([])
    return "".join(
        _el("polyline", points=" ".join(r), fill="none", stroke=colour, stroke_width=2, stroke_dasharray=dash)
        for r in runs
        if r
    )


def _text(x: float, y: float, s: str, anchor: str = "middle", cls: str | None = None) -> str:
    return _el("text", s, x=float(x), y=float(y), text_anchor=anchor, class_=cls)


def _legend(items: Sequence[tuple[str, str | None, str]], left: float, y: float, right: float) -> str:
    """A legend in rows from (``left``, baseline ``y``), wrapping before ``right``:
    (colour, dash pattern, "fill" or None, label) per entry."""
    parts, x = [], left
    for colour, dash, label in items:
        width = 30 + 6.2 * len(label)
        if x > left and x + width > right:
            x, y = left, y + 15
        if dash == "fill":
            parts.append(_el("rect", x=float(x), y=y - 8.0, width=18, height=9, fill=colour))
        else:
            parts.append(_el("line", x1=float(x), y1=y - 4.0, x2=x + 18.0, y2=y - 4.0, stroke=colour,
                             stroke_width=2, stroke_dasharray=dash))  # fmt: skip
        parts.append(_text(x + 22, y, label, "start"))
        x += width + 8
    return "".join(parts)


def _chart(size: tuple[int, int], x: Axis, y: Axis, body: str, labels: tuple[str, str, str], legend: str) -> Markup:
    """A chart of ``size`` (width, height): grid and tick labels on both axes, the body, the frame,
    ``labels`` (title, x label, y label) and the legend row under the x label."""
    width, height = size
    title, xlabel, ylabel = labels
    left, right, top, bottom = x.start, x.end, y.end, y.start
    plot = {"x": float(left), "y": float(top), "width": float(right - left), "height": float(bottom - top)}
    parts = [_el("rect", **plot, class_="plot-bg")]
    for t in x.ticks():
        parts.append(_el("line", x1=x(t), y1=float(top), x2=x(t), y2=float(bottom), class_="grid"))
        parts.append(_text(x(t), bottom + 14, fmt(t, 3)))
    for t in y.ticks():
        parts.append(_el("line", x1=float(left), y1=y(t), x2=float(right), y2=y(t), class_="grid"))
        parts.append(_text(left - 5, y(t) + 4, fmt(t, 3), "end"))
    parts += [body, _el("rect", **plot, class_="frame-line")]
    parts.append(_text((left + right) / 2, 15, title, cls="chart-title"))
    parts.append(_text((left + right) / 2, bottom + 30, xlabel))
    parts.append(
        _el("text", ylabel, transform=f"translate(13 {(top + bottom) / 2:.1f}) rotate(-90)", text_anchor="middle")
    )
    parts.append(legend)
    return _svg(width, height, title, "".join(parts))


def _no_data_chart(width: int, height: int, title: str) -> Markup:
    body = _el("rect", x=1, y=1, width=width - 2, height=height - 2, class_="plot-bg")
    return _svg(
        width,
        height,
        title,
        body + _text(width / 2, 15, title, cls="chart-title") + _text(width / 2, height / 2, "no data (n/a)"),
    )


def falloff_charts(entry: FalloffAnalysis, width: int = 460, height: int = 320) -> tuple[Markup, Markup]:
    """Two charts for one positional light over the distances the scene's pixels see.

    Left: GL's attenuation 1/(kc + kl d + kq d²) and physical 1/d² on log-log axes, the fit that
    keeps kc dotted, and the share of pixels at each distance shaded underneath. Right: their ratio
    on log axes with the ±10 % band, where the curves cross, and where they agree within 10 %.
    """
    curve = entry.curve
    d, gl, phys, ratio, weight = curve.d, curve.gl, curve.physical, curve.ratio, curve.weight
    fit = entry.fit_keep_kc
    fit_curve = gl_attenuation(np.asarray(d), fit.kc, fit.kl, fit.kq).tolist() if d else []

    xr = _extent(d + list(entry.distance_range), log=True)
    yr = _extent(gl + phys + fit_curve, log=True)
    rr = _extent(ratio + [0.85, 1.15], log=True)
    left, right, top, bottom = 62, 12, 26, 82  # margins: the legend goes under the x label
    if xr is None or yr is None:
        attenuation = _no_data_chart(width, height, "Attenuation")
    else:
        x = Axis(*xr, left, width - right, log=True)
        y = Axis(*yr, height - bottom, top, log=True)
        body = _weight_bars(d, weight, x, y) + _polyline(d, gl, x, y, GL_COLOUR)
        body += _polyline(d, phys, x, y, PHYS_COLOUR, "6 4") + _polyline(d, fit_curve, x, y, FIT_COLOUR, "2 3")
        legend = [(GL_COLOUR, None, "GL 1/(kc + kl·d + kq·d²)"), (PHYS_COLOUR, "6 4", "physical 1/d²")]
        legend += [(FIT_COLOUR, "2 3", "fit keeping kc")] if fit_curve else []
        legend += [(HIST_FILL, "fill", "share of pixels at d")] if weight else []
        labels = ("Attenuation", "distance d to the light", "attenuation")
        attenuation = _chart((width, height), x, y, body, labels, _legend(legend, 30, y.start + 50, width - 8))

    if xr is None or rr is None or not any(number(r) is not None for r in ratio):
        ratio_chart = _no_data_chart(width, height, "Ratio")
    else:
        x = Axis(*xr, left, width - right, log=True)
        y = Axis(*rr, height - bottom, top, log=True)
        body = _ratio_decorations(entry, x, y) + _polyline(d, ratio, x, y, RATIO_COLOUR)
        which = _ratio_label(gl, phys, ratio)
        legend = [(WITHIN_FILL, "fill", "d where within 10 %"), (BAND_FILL, "fill", "±10 % band"),
                  ("#888888", "3 3", "curves cross")]  # fmt: skip
        labels = (f"Ratio {which}", "distance d to the light", which)
        ratio_chart = _chart((width, height), x, y, body, labels, _legend(legend, 30, y.start + 50, width - 8))
    return attenuation, ratio_chart


def _weight_bars(d: Sequence[Any], weight: Sequence[Any], x: Axis, y: Axis) -> str:
    """The distance histogram as grey bars in the lower third of the plot, bin edges halfway (in log d)."""
    pairs = [
        (a, w)
        for a, w in zip(map(number, d), map(number, weight))
        if a and a > 0 and w is not None and math.isfinite(w)
    ]
    top = max((w for _, w in pairs), default=0.0)
    if len(pairs) < 2 or top <= 0:
        return ""
    ds = [a for a, _ in pairs]
    edges = [ds[0] ** 1.5 / ds[1] ** 0.5, *(math.sqrt(a * b) for a, b in pairwise(ds)), ds[-1] ** 1.5 / ds[-2] ** 0.5]
    bars, span = [], (y.start - y.end) / 3
    for (_, w), (e0, e1) in zip(pairs, pairwise(edges)):
        if w > 0:
            x0, x1, h = x(max(e0, x.lo)), x(min(e1, x.hi)), span * w / top
            bars.append(_el("rect", x=x0, y=y.start - h, width=max(x1 - x0, 0.5), height=h, class_="hist"))
    return "".join(bars)


def _ratio_decorations(entry: FalloffAnalysis, x: Axis, y: Axis) -> str:
    """The ±10 % band, the distances within 10 % shaded, the crossings as dashed lines, a line at 1."""
    parts = []
    lo, hi = max(0.9, y.lo), min(1.1, y.hi)
    if lo < hi:
        parts.append(_el("rect", x=float(x.start), y=y(hi), width=float(x.end - x.start), height=y(lo) - y(hi),
                         class_="band"))  # fmt: skip
    for a, b in entry.within_10_percent:
        if a > 0 and b > 0 and max(a, x.lo) < min(b, x.hi):
            a, b = max(a, x.lo), min(b, x.hi)
            parts.append(_el("rect", x=x(a), y=float(y.end), width=x(b) - x(a), height=float(y.start - y.end),
                             class_="within"))  # fmt: skip
    if y.lo < 1 < y.hi:
        parts.append(_el("line", x1=float(x.start), y1=y(1), x2=float(x.end), y2=y(1), class_="unity"))
    for c in entry.crossings:
        if x.lo < c < x.hi:
            parts.append(_el("line", x1=x(c), y1=float(y.end), x2=x(c), y2=float(y.start), class_="crossing"))
            parts.append(_text(x(c) + 3, y.end + 12, f"d = {fmt(c, 3)}", "start", "small"))
    return "".join(parts)


def _ratio_label(gl: Sequence[Any], phys: Sequence[Any], ratio: Sequence[Any]) -> str:
    """Which way round the ratio is, read off the curves: "GL / physical", "physical / GL" or "GL vs physical"."""
    triples = [(g, p, r) for g, p, r in zip(map(number, gl), map(number, phys), map(number, ratio))]
    triples = [(g, p, r) for g, p, r in triples if g and p and r and all(map(math.isfinite, (g, p, r)))]
    if triples and all(math.isclose(r, g / p, rel_tol=1e-3) for g, p, r in triples):
        return "GL / physical"
    if triples and all(math.isclose(r, p / g, rel_tol=1e-3) for g, p, r in triples):
        return "physical / GL"
    return "GL vs physical"


@dataclass(frozen=True)
class _Bar:
    """One bar of the waterfall: from ``start`` to ``end``, with the standard error of its length."""

    label: str
    start: float
    end: float
    stderr: float | None
    colour: str


def ladder_chart(ladder: Ladder, width: int = 820) -> tuple[Markup, list[dict[str, str]]]:
    """The error ladder as a horizontal waterfall, and its rows for the table under it.

    The first step is the starting value (GL as configured); each later step's bar runs from the
    running sum to the running sum plus its contribution, with its standard error as a whisker;
    the last bar is the total difference, measured on its own, from zero.
    """
    bars: list[_Bar] = []
    rows: list[dict[str, str]] = []
    running = 0.0
    for i, step in enumerate(ladder.steps):
        amount, se = (step.value if i == 0 else step.contribution), step.stderr
        if not math.isfinite(amount):
            rows.append({"name": step.name, "step": NA, "running": fmt(running)})
            continue
        start = 0.0 if i == 0 else running
        colour = START_COLOUR if i == 0 else POS_COLOUR if amount >= 0 else NEG_COLOUR
        running = start + amount
        bars.append(_Bar(step.name, start, running, se, colour))
        rows.append({"name": step.name, "step": fmt_pm(amount, se), "running": fmt(running)})
    total, tse = ladder.total_difference.value, ladder.total_difference.stderr
    if total is not None and math.isfinite(total):
        bars.append(_Bar("total difference", 0.0, total, tse, TOTAL_COLOUR))
        rows.append({"name": "total difference (measured)", "step": fmt_pm(total, tse), "running": ""})
    if not bars:
        return _no_data_chart(width, 80, "Error ladder"), rows

    label_w, value_w, row_h, top = 250, 150, 26, 30
    height = top + row_h * len(bars) + 34
    ends = [0.0] + [v for b in bars for v in (b.start, b.end, b.end + (b.stderr or 0), b.end - (b.stderr or 0))]
    x = Axis(*(_extent(ends, log=False) or (-1.0, 1.0)), label_w, width - value_w)
    parts = []
    for t in x.ticks():
        parts.append(_el("line", x1=x(t), y1=top - 4, x2=x(t), y2=height - 30, class_="grid"))
        parts.append(_text(x(t), height - 16, fmt(t, 3)))
    if x.lo < 0 < x.hi:
        parts.append(_el("line", x1=x(0), y1=top - 4, x2=x(0), y2=height - 30, class_="unity"))
    for i, bar in enumerate(bars):
        yy, length = top + i * row_h, bar.end - bar.start
        x0, x1 = sorted((x(bar.start), x(bar.end)))
        value = ("+" if length > 0 and i > 0 and bar.colour != TOTAL_COLOUR else "") + fmt_pm(length, bar.stderr)
        parts.append(f"<g>{_el('title', f'{bar.label}: {value}')}")
        parts.append(_text(label_w - 8, yy + 13, bar.label if len(bar.label) <= 38 else bar.label[:37] + "…", "end"))
        parts.append(_el("rect", x=x0, y=yy + 2, width=max(x1 - x0, 1.5), height=row_h - 8, fill=bar.colour))
        if bar.stderr and math.isfinite(bar.stderr):
            w0, w1 = x(max(bar.end - bar.stderr, x.lo)), x(min(bar.end + bar.stderr, x.hi))
            parts.append(_el("line", x1=w0, y1=yy + row_h / 2 - 2.0, x2=w1, y2=yy + row_h / 2 - 2.0, class_="whisker"))
        if i + 1 < len(bars) and bars[i + 1].colour != TOTAL_COLOUR:
            parts.append(
                _el("line", x1=x(bar.end), y1=yy + row_h - 6, x2=x(bar.end), y2=yy + row_h + 2, class_="connector")
            )
        parts.append(_text(width - value_w + 8, yy + 13, value, "start") + "</g>")
    metric = ladder.metric or "difference"
    parts.append(_text((x.start + x.end) / 2, 16, metric, cls="chart-title"))
    return _svg(width, height, f"Error ladder: {metric}", "".join(parts)), rows
