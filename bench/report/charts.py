"""Inline SVG charts of the scene pages: the falloff curves and their ratio, the error ladder as a waterfall.

The SVG elements, axes and legends they are drawn with are ``bench.report.svg``'s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import numpy as np
from markupsafe import Markup

from bench.compare.falloff import gl_attenuation
from bench.laws import DEFAULT_LAW, DISTANCE_LAWS
from bench.report import svg
from bench.report.format import NA, fmt, fmt_pm, number
from bench.report.svg import Axis
from bench.results.model import FalloffAnalysis, Ladder

GL_COLOUR, PHYS_COLOUR, FIT_COLOUR, RATIO_COLOUR = "#1f5fa8", "#d0590c", "#6a51a3", "#333333"
POS_COLOUR, NEG_COLOUR, START_COLOUR, TOTAL_COLOUR = "#2c7bb6", "#d7691c", "#1f5fa8", "#444444"
WITHIN_FILL, BAND_FILL, HIST_FILL = "rgba(27, 158, 119, 0.35)", "rgba(27, 158, 119, 0.15)", "#d9d9d9"


def _polyline(xs: Sequence[Any], ys: Sequence[Any], x: Axis, y: Axis, colour: str, dash: str | None = None) -> str:
    """Lines through the points both axes can show, broken wherever a point cannot be shown."""
    runs: list[list[str]] = [[]]
    for a, b in zip(map(number, xs), map(number, ys)):
        if x.shows(a) and y.shows(b):
            runs[-1].append(f"{x(a):.1f},{y(b):.1f}")  # type: ignore[arg-type]
        elif runs[-1]:
            runs.append([])
    return "".join(
        svg.el("polyline", points=" ".join(r), fill="none", stroke=colour, stroke_width=2, stroke_dasharray=dash)
        for r in runs
        if r
    )


def _chart(size: tuple[int, int], x: Axis, y: Axis, body: str, labels: tuple[str, str, str], legend: str) -> Markup:
    """A chart of ``size`` (width, height): grid and tick labels on both axes, the body, the frame,
    ``labels`` (title, x label, y label) and the legend row under the x label."""
    width, height = size
    title, xlabel, ylabel = labels
    left, right, top, bottom = x.start, x.end, y.end, y.start
    plot = {"x": float(left), "y": float(top), "width": float(right - left), "height": float(bottom - top)}
    parts = [svg.el("rect", **plot, class_="plot-bg")]
    for t in x.ticks():
        parts.append(svg.el("line", x1=x(t), y1=float(top), x2=x(t), y2=float(bottom), class_="grid"))
        parts.append(svg.text(x(t), bottom + 14, fmt(t, 3)))
    for t in y.ticks():
        parts.append(svg.el("line", x1=float(left), y1=y(t), x2=float(right), y2=y(t), class_="grid"))
        parts.append(svg.text(left - 5, y(t) + 4, fmt(t, 3), "end"))
    parts += [body, svg.el("rect", **plot, class_="frame-line")]
    parts.append(svg.text((left + right) / 2, 15, title, cls="chart-title"))
    parts.append(svg.text((left + right) / 2, bottom + 30, xlabel))
    parts.append(
        svg.el("text", ylabel, transform=f"translate(13 {(top + bottom) / 2:.1f}) rotate(-90)", text_anchor="middle")
    )
    parts.append(legend)
    return svg.root(width, height, title, "".join(parts))


def _no_data_chart(width: int, height: int, title: str) -> Markup:
    body = svg.el("rect", x=1, y=1, width=width - 2, height=height - 2, class_="plot-bg")
    return svg.root(
        width,
        height,
        title,
        body + svg.text(width / 2, 15, title, cls="chart-title") + svg.text(width / 2, height / 2, "no data (n/a)"),
    )


def falloff_charts(entry: FalloffAnalysis, width: int = 460, height: int = 320) -> tuple[Markup, Markup]:
    """Two charts for one positional light over the distances the scene's pixels see.

    Left: the light's law (GL's attenuation 1/(kc + kl d + kq d²), or an engine's) and physical 1/d²
    on log-log axes, for GL's law the fit that keeps kc dotted, and the share of pixels at each distance
    shaded underneath. Right: their ratio
    on log axes with the ±10 % band, where the curves cross, and where they agree within 10 %.
    """
    curve = entry.curve
    d, gl, phys, ratio, weight = curve.d, curve.gl, curve.physical, curve.ratio, curve.weight
    fit = entry.fit_keep_kc
    fit_curve = gl_attenuation(np.asarray(d), fit.kc, fit.kl, fit.kq).tolist() if d and fit is not None else []
    law = "GL 1/(kc + kl·d + kq·d²)" if entry.law == DEFAULT_LAW else DISTANCE_LAWS[entry.law].DESCRIPTION

    xr = svg.extent(d + list(entry.distance_range), log=True)
    yr = svg.extent(gl + phys + fit_curve, log=True)
    rr = svg.extent(ratio + [0.85, 1.15], log=True)
    left, right, top, bottom = 62, 12, 26, 82  # margins: the legend goes under the x label
    if xr is None or yr is None:
        attenuation = _no_data_chart(width, height, "Attenuation")
    else:
        x = Axis(*xr, left, width - right, log=True)
        y = Axis(*yr, height - bottom, top, log=True)
        body = _weight_bars(d, weight, x, y) + _polyline(d, gl, x, y, GL_COLOUR)
        body += _polyline(d, phys, x, y, PHYS_COLOUR, "6 4") + _polyline(d, fit_curve, x, y, FIT_COLOUR, "2 3")
        legend = [(GL_COLOUR, None, law), (PHYS_COLOUR, "6 4", "physical 1/d²")]
        legend += [(FIT_COLOUR, "2 3", "fit keeping kc")] if fit_curve else []
        legend += [(HIST_FILL, "fill", "share of pixels at d")] if weight else []
        labels = ("Attenuation", "distance d to the light", "attenuation")
        attenuation = _chart((width, height), x, y, body, labels, svg.legend(legend, 30, y.start + 50, width - 8))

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
        ratio_chart = _chart((width, height), x, y, body, labels, svg.legend(legend, 30, y.start + 50, width - 8))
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
            bars.append(svg.el("rect", x=x0, y=y.start - h, width=max(x1 - x0, 0.5), height=h, class_="hist"))
    return "".join(bars)


def _ratio_decorations(entry: FalloffAnalysis, x: Axis, y: Axis) -> str:
    """The ±10 % band, the distances within 10 % shaded, the crossings as dashed lines, a line at 1."""
    parts = []
    lo, hi = max(0.9, y.lo), min(1.1, y.hi)
    if lo < hi:
        parts.append(svg.el("rect", x=float(x.start), y=y(hi), width=float(x.end - x.start), height=y(lo) - y(hi),
                         class_="band"))  # fmt: skip
    for a, b in entry.within_10_percent:
        if a > 0 and b > 0 and max(a, x.lo) < min(b, x.hi):
            a, b = max(a, x.lo), min(b, x.hi)
            parts.append(svg.el("rect", x=x(a), y=float(y.end), width=x(b) - x(a), height=float(y.start - y.end),
                             class_="within"))  # fmt: skip
    if y.lo < 1 < y.hi:
        parts.append(svg.el("line", x1=float(x.start), y1=y(1), x2=float(x.end), y2=y(1), class_="unity"))
    for c in entry.crossings:
        if x.lo < c < x.hi:
            parts.append(svg.el("line", x1=x(c), y1=float(y.end), x2=x(c), y2=float(y.start), class_="crossing"))
            parts.append(svg.text(x(c) + 3, y.end + 12, f"d = {fmt(c, 3)}", "start", "small"))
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
    x = Axis(*(svg.extent(ends, log=False) or (-1.0, 1.0)), label_w, width - value_w)
    parts = []
    for t in x.ticks():
        parts.append(svg.el("line", x1=x(t), y1=top - 4, x2=x(t), y2=height - 30, class_="grid"))
        parts.append(svg.text(x(t), height - 16, fmt(t, 3)))
    if x.lo < 0 < x.hi:
        parts.append(svg.el("line", x1=x(0), y1=top - 4, x2=x(0), y2=height - 30, class_="unity"))
    for i, bar in enumerate(bars):
        yy, length = top + i * row_h, bar.end - bar.start
        x0, x1 = sorted((x(bar.start), x(bar.end)))
        value = ("+" if length > 0 and i > 0 and bar.colour != TOTAL_COLOUR else "") + fmt_pm(length, bar.stderr)
        parts.append(f"<g>{svg.el('title', f'{bar.label}: {value}')}")
        parts.append(svg.text(label_w - 8, yy + 13, bar.label if len(bar.label) <= 38 else bar.label[:37] + "…", "end"))
        parts.append(svg.el("rect", x=x0, y=yy + 2, width=max(x1 - x0, 1.5), height=row_h - 8, fill=bar.colour))
        if bar.stderr and math.isfinite(bar.stderr):
            w0, w1 = x(max(bar.end - bar.stderr, x.lo)), x(min(bar.end + bar.stderr, x.hi))
            parts.append(
                svg.el("line", x1=w0, y1=yy + row_h / 2 - 2.0, x2=w1, y2=yy + row_h / 2 - 2.0, class_="whisker")
            )
        if i + 1 < len(bars) and bars[i + 1].colour != TOTAL_COLOUR:
            parts.append(
                svg.el("line", x1=x(bar.end), y1=yy + row_h - 6, x2=x(bar.end), y2=yy + row_h + 2, class_="connector")
            )
        parts.append(svg.text(width - value_w + 8, yy + 13, value, "start") + "</g>")
    metric = ladder.metric or "difference"
    parts.append(svg.text((x.start + x.end) / 2, 16, metric, cls="chart-title"))
    return svg.root(width, height, f"Error ladder: {metric}", "".join(parts)), rows
