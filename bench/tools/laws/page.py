"""The page of ``run-bench laws``: one self-contained HTML document (inline SVG, no scripts, no network).

Two charts and two tables, from the page kit (``bench.report.kit``'s environment and tool page,
``bench.report.svg``'s elements): every distance law relative to 1/d^2, q = A(d) d^2, over d / R in
(0, 1.1] on one plot, the +-1 % and +-10 % bands shaded (curves that climb above the plot, the laws
without an inverse square, are named under it with their peak); every cone law's factor against the angle
from the axis for inner 20 and outer 35 degrees; the distance laws' table (formula, source, q at 0.25,
0.5, 0.75 and 0.9 R, the stretches within 1 % and 10 %, the near clamp) and the cones' (formula, source,
the factor at a few angles).  The numbers are laws.json's (``bench.tools.laws.atlas``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from markupsafe import Markup

from bench.laws import ConeLaw, DistanceLaw
from bench.report import kit, svg
from bench.report.format import fmt
from bench.tools.laws.atlas import (
    ANGLES,
    BANDS,
    FRACTIONS,
    INNER,
    OUTER,
    atlas_cones,
    atlas_laws,
    cone_factor,
    relative,
)

# One colour per law (13 distance laws, 12 cones), and a dash cycle so that laws with the same curve stay visible.
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf", "#393b79", "#ad494a", "#637939")  # fmt: skip
DASHES = (None, "7 4", "2 3", "10 3 2 3")
X_END = 1.1  # d / R at the distance chart's right edge
Y_TOP = 1.25  # q at the distance chart's top
COINCIDE_FROM = 0.05  # d / R from which curves are compared for the sentence on those drawn over each other
BAND_FILLS = {"1": "rgba(27, 158, 119, 0.30)", "10": "rgba(27, 158, 119, 0.12)"}
PLOT_BG, GRID, FRAME, MARK = "#fbfbfb", "#e3e3e3", "#999999", "#555555"

TEMPLATE = """{% extends "tool.html.j2" %}
{% import "kit.html.j2" as kit %}
{% block title %}run-bench laws: range {{ range }}{% endblock %}
{% block body %}
<h1>The light laws side by side (range R = {{ range }} scene units)</h1>
<p>Every distance law of the registry relative to physical 1/d&sup2;, q(d) = A(d) d&sup2; (1 where the law is
1/d&sup2;), at range R = {{ range }} scene units, a scene unit being a metre (metres_per_unit = 1, so the
engines' clamps sit where their code puts them), decay 2 where a law has one, GL's polynomial as
(kc, kl, kq) = (0, 0, 1). The numbers are those of <a href="laws.json">laws.json</a>; <code>docs/laws.md</code>
says where each formula comes from and where the engines disagree.</p>
{{ distance_chart }}
<p>{{ off_chart }}</p>
<h2>Distance laws</h2>
<p>q at d = x R; "within" is the first stretch of distances beyond the near clamp where |q &minus; 1| stays
within the band (from &ndash; up to, scene units; "&ndash;" where q never comes that close).</p>
{{ kit.table(distance_table) }}
<h2>Cone laws (inner {{ inner }}&deg;, outer {{ outer }}&deg;)</h2>
{{ cone_chart }}
<p>{{ cone_note }} GL's spot with cutoff {{ outer }}&deg; and exponent 8; Godot's and Babylon's standard
cone have no inner angle and take their default exponent (1); Babylon's physical cone is at 1 % of its
peak at the outer angle and has no cut.</p>
{{ kit.table(cone_table) }}
{% endblock %}
"""


def _frame(size: tuple[int, int], x: svg.Axis, y: svg.Axis, labels: tuple[str, str, str], body: str,
           legend: str, x_ticks: list[float] | None = None) -> Markup:  # fmt: skip
    """A chart: background, grid and tick labels, ``body``, frame, title and axis labels, ``legend``."""
    width, height = size
    title, xlabel, ylabel = labels
    left, right, top, bottom = x.start, x.end, y.end, y.start
    plot = {"x": float(left), "y": float(top), "width": float(right - left), "height": float(bottom - top)}
    parts = [svg.el("rect", **plot, fill=PLOT_BG)]
    for t in x_ticks or x.ticks():
        parts.append(svg.el("line", x1=x(t), y1=float(top), x2=x(t), y2=float(bottom), stroke=GRID))
        parts.append(svg.text(x(t), bottom + 14, fmt(t, 3)))
    for t in y.ticks():
        parts.append(svg.el("line", x1=float(left), y1=y(t), x2=float(right), y2=y(t), stroke=GRID))
        parts.append(svg.text(left - 5, y(t) + 4, fmt(t, 3), "end"))
    parts += [body, svg.el("rect", **plot, fill="none", stroke=FRAME)]
    parts.append(svg.el("text", title, x=(left + right) / 2, y=15.0, text_anchor="middle", font_weight="bold"))
    parts.append(svg.text((left + right) / 2, bottom + 30, xlabel))
    parts.append(
        svg.el("text", ylabel, transform=f"translate(13 {(top + bottom) / 2:.1f}) rotate(-90)", text_anchor="middle")
    )
    parts.append(legend)
    return svg.root(width, height, title, "".join(parts))


def _polyline(xs: np.ndarray, ys: np.ndarray, x: svg.Axis, y: svg.Axis, colour: str, dash: str | None) -> str:
    """Lines through the points inside the plot, broken where a curve leaves it."""
    runs: list[list[str]] = [[]]
    for a, b in zip(xs.tolist(), ys.tolist()):
        if x.shows(a) and y.shows(b):
            runs[-1].append(f"{x(a):.1f},{y(b):.1f}")
        elif runs[-1]:
            runs.append([])
    return "".join(
        svg.el("polyline", points=" ".join(r), fill="none", stroke=colour, stroke_width=1.6, stroke_dasharray=dash)
        for r in runs
        if len(r) > 1
    )


def _style(i: int) -> tuple[str, str | None]:
    return COLOURS[i % len(COLOURS)], DASHES[i % len(DASHES)]


def distance_positions() -> np.ndarray:
    """d / R where the distance chart samples each law: dense near 0 (the clamps), then evenly to X_END."""
    return np.unique(np.concatenate([np.geomspace(1e-4, 0.02, 60), np.linspace(0.02, X_END, 271)]))


def distance_chart(laws: dict[str, DistanceLaw], r: float, width: int = 900, height: int = 430) -> tuple[Markup, str]:
    """The chart of q = A(d) d^2 against d / R for every law, and the sentences naming the curves that leave it and
    those drawn over each other."""
    left, right, top, bottom = 56, 14, 26, 84
    x = svg.Axis(0.0, X_END, left, width - right)
    y = svg.Axis(0.0, Y_TOP, height - bottom, top)
    xs = distance_positions()
    body = []
    for percent in sorted(BANDS, key=lambda p: -BANDS[p]):
        lo, hi = 1.0 - BANDS[percent], min(1.0 + BANDS[percent], Y_TOP)
        body.append(svg.el("rect", x=float(x.start), y=y(hi), width=float(x.end - x.start), height=y(lo) - y(hi),
                           fill=BAND_FILLS[percent]))  # fmt: skip
    body.append(svg.el("line", x1=x(1.0), y1=float(y.end), x2=x(1.0), y2=float(y.start), stroke=MARK,
                       stroke_dasharray="4 3"))  # fmt: skip
    body.append(svg.text(x(1.0) - 4, y.end + 12, "d = R", "end"))
    legend, above, curves = [], [], {}
    for i, (name, law) in enumerate(laws.items()):
        colour, dash = _style(i)
        q = relative(law, xs * r)
        curves[name] = np.minimum(q[xs >= COINCIDE_FROM], Y_TOP)
        body.append(_polyline(xs, q, x, y, colour, dash))
        legend.append((colour, dash, name))
        if np.nanmax(q) > Y_TOP:
            above.append(f"{name} (peak {fmt(float(np.nanmax(q)), 3)} at d = {fmt(float(xs[np.nanargmax(q)]), 2)} R)")
    legend += [(BAND_FILLS["1"], "fill", "within 1 %"), (BAND_FILLS["10"], "fill", "within 10 %")]
    labels = (f"Distance laws relative to 1/d² (R = {fmt(r, 6)})", "d / R", "A(d) d²")
    ticks = [round(0.1 * k, 1) for k in range(12)]
    chart = _frame((width, height), x, y, labels, "".join(body), svg.legend(legend, 30, y.start + 52, width - 8), ticks)
    off = ("Above the plot: " + "; ".join(above) + ". These laws have no inverse square: q grows as d² towards the "
           "range.") if above else "Every curve stays within the plot."  # fmt: skip
    return chart, off + _coinciding_sentence(coinciding(curves), f"Beyond {COINCIDE_FROM:g} R (the clamps aside),")


def cone_chart(cones: dict[str, ConeLaw], width: int = 900, height: int = 400) -> tuple[Markup, str]:
    """Every cone's factor against the angle from the axis, 0 to 50 degrees, the inner and outer angles marked, and
    the sentence naming the cones drawn over each other."""
    left, right, top, bottom = 56, 14, 26, 84
    x = svg.Axis(0.0, 50.0, left, width - right)
    y = svg.Axis(0.0, 1.05, height - bottom, top)
    angles = np.linspace(0.0, 50.0, 501)
    body = []
    for angle, what in ((INNER, "inner"), (OUTER, "outer")):
        body.append(svg.el("line", x1=x(angle), y1=float(y.end), x2=x(angle), y2=float(y.start), stroke=MARK,
                           stroke_dasharray="4 3"))  # fmt: skip
        body.append(svg.text(x(angle) + 4, y.end + 12, f"{what} {fmt(angle, 3)}°", "start"))
    legend, curves = [], {}
    for i, (name, cone) in enumerate(cones.items()):
        colour, dash = _style(i)
        curves[name] = cone_factor(cone, angles)
        body.append(_polyline(angles, curves[name], x, y, colour, dash))
        legend.append((colour, dash, name))
    labels = (f"Cone laws, inner {fmt(INNER, 3)}°, outer {fmt(OUTER, 3)}°", "angle from the axis (degrees)", "factor")
    chart = _frame((width, height), x, y, labels, "".join(body), svg.legend(legend, 30, y.start + 52, width - 8))
    return chart, _coinciding_sentence(coinciding(curves), "On this plot").strip()


def _stretch(entry: dict[str, Any], percent: str) -> str:
    start, end = entry[f"within_{percent}_percent_from"], entry[f"within_{percent}_percent_up_to"]
    return "–" if start is None else f"{fmt(start, 4)} – {fmt(end, 6)}"


def distance_table(doc: dict[str, Any]) -> kit.Table:
    """The distance laws' table: formula, q at the fractions of R, the stretches within the bands, the clamp, source."""
    head = ("law", "formula", *(f"q({x:g} R)" for x in FRACTIONS), *(f"within {p} %" for p in BANDS),
            "near clamp", "source")  # fmt: skip
    rows = [
        (name, e["description"], *(fmt(v, 6) for v in e["relative"].values()), *(_stretch(e, p) for p in BANDS),
         "none" if e["near_clamp"] is None else fmt(e["near_clamp"], 4), e["source"])
        for name, e in doc["laws"].items()
    ]  # fmt: skip
    return kit.Table(head, rows)


def cone_table(doc: dict[str, Any]) -> kit.Table:
    """The cone laws' table: formula, the factor at ``ANGLES``, source."""
    head = ("cone", "formula", *(f"{a:g}°" for a in ANGLES), "source")
    rows = [(name, e["description"], *(fmt(v, 4) for v in e["factor"].values()), e["source"])
            for name, e in doc["cones"]["laws"].items()]  # fmt: skip
    return kit.Table(head, rows)


def coinciding(curves: dict[str, np.ndarray], tolerance: float = 1e-3) -> list[list[str]]:
    """Groups of two or more names whose curves agree within ``tolerance`` everywhere (each drawn over the others)."""
    groups: list[list[str]] = []
    for name, values in curves.items():
        for group in groups:
            if np.nanmax(np.abs(curves[group[0]] - values)) <= tolerance:
                group.append(name)
                break
        else:
            groups.append([name])
    return [g for g in groups if len(g) > 1]


def _coinciding_sentence(groups: list[list[str]], where: str) -> str:
    if not groups:
        return ""
    return f" {where} these curves lie on each other (within 0.001): " + "; ".join(", ".join(g) for g in groups) + "."


def page_html(doc: dict[str, Any]) -> str:
    """The page for laws.json's document ``doc`` (``bench.tools.laws.atlas.atlas_document``)."""
    r = doc["range"]
    chart, off = distance_chart(atlas_laws(r), r)
    cones, cone_note = cone_chart(atlas_cones())
    return (
        kit.environment()
        .from_string(TEMPLATE)
        .render(
            range=fmt(r, 6),
            inner=fmt(INNER, 3),
            outer=fmt(OUTER, 3),
            distance_chart=chart,
            off_chart=off,
            distance_table=distance_table(doc),
            cone_chart=cones,
            cone_note=cone_note,
            cone_table=cone_table(doc),
        )
    )
