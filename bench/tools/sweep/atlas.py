"""The atlas: one self-contained page of a sweep's figures over its axes, every point linked to its scene page.

One dimension (one axis, or all axes zipped): a line plot per figure with ± one standard error.  Two or
more: a heat map per figure over the first two axes (rows, columns), one per combination of the others,
each cell coloured by its value and printing it.  Where the points have positional lights, a chart of
the distances each point's light reaches and where GL's attenuation is within 10 % of 1/d² (from the
falloff analysis).  Then a table of every point.  The charts are inline SVG (``bench.report.charts``'s
pieces), the page extends the report's base template: no network.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import product
from typing import Any
from urllib.parse import quote

from markupsafe import Markup

from bench.report import kit, svg
from bench.report.charts import WITHIN_FILL
from bench.report.format import fmt, fmt_pm
from bench.tools.sweep.figures import default_figures, figure, figure_label

POSITIVE, NEGATIVE, UNSIGNED, FAILED = (178, 24, 43), (33, 102, 172), (84, 39, 143), "#d9d9d9"
LINE_COLOUR, RANGE_FILL, CROSS_COLOUR = "#1f5fa8", "#c9ced4", "#444444"


@dataclass(frozen=True)
class _Cell:
    value: float | None
    stderr: float | None
    note: str
    href: str | None
    tip: str


def _cell(point: Mapping[str, Any], name: str) -> _Cell:
    labels = ", ".join(point["labels"])
    if point["status"] != "done":
        return _Cell(None, None, point["status"], None, f"{labels}: {point.get('error') or point['status']}")
    value, stderr, note = figure(point.get("figures"), name)
    shown = fmt_pm(value, stderr)
    return _Cell(value, stderr, note, quote(point["page"]), f"{labels}: {shown}{f' ({note})' if note else ''}")


def _scale(cells: Sequence[_Cell]) -> tuple[float, float]:
    """(largest |value|, the small value below which the colour is linear): colours on a log-like scale."""
    mags = sorted(abs(c.value) for c in cells if c.value is not None and c.value != 0)
    if not mags:
        return 1.0, 1.0
    return mags[-1], max(mags[0], mags[-1] * 1e-3)


def _colour(value: float | None, scale: tuple[float, float], signed: bool) -> tuple[str, float]:
    """A cell's fill and its strength in [0, 1] (white at 0; red / blue either side, or purple when unsigned)."""
    if value is None:
        return FAILED, 0.0
    top, knee = scale
    t = min(1.0, math.log1p(abs(value) / knee) / math.log1p(top / knee)) if top > 0 else 0.0
    end = (POSITIVE if value >= 0 else NEGATIVE) if signed else UNSIGNED
    rgb = [round(255 + (e - 255) * t) for e in end]
    return f"rgb({rgb[0]}, {rgb[1]}, {rgb[2]})", t


def _link(cell: _Cell, body: str) -> str:
    inner = svg.el("title", cell.tip) + body
    return f"<a {svg.attrs(href=cell.href)}>{inner}</a>" if cell.href else f"<g>{inner}</g>"


def heat_map(
    title: str,
    rows: tuple[str, Sequence[str]],
    cols: tuple[str, Sequence[str]],
    cells: Mapping[tuple[int, int], _Cell],
    signed: bool,
) -> Markup:
    """Rows x columns of cells, each coloured by its value and printing it (± its standard error), linked."""
    (row_name, row_labels), (col_name, col_labels) = rows, cols
    label_w = min(240, 16 + 6.6 * max(len(s) for s in [*row_labels, row_name]))
    cell_w = max(104, 12 + 6.6 * max(len(s) for s in col_labels))
    cell_h, top = 44, 62
    width = int(label_w + cell_w * len(col_labels) + 12)
    height = int(top + cell_h * len(row_labels) + 52)
    scale = _scale(list(cells.values()))
    parts = [
        svg.text(width / 2, 15, title, cls="chart-title"),
        svg.text(label_w + cell_w * len(col_labels) / 2, 33, col_name),
        svg.text(label_w - 8, top - 8, f"{row_name} ↓", "end", "small"),
    ]
    for c, label in enumerate(col_labels):
        parts.append(svg.text(label_w + cell_w * (c + 0.5), top - 8, label))
    for r, label in enumerate(row_labels):
        y = top + cell_h * r
        parts.append(svg.text(label_w - 8, y + cell_h / 2 + 4, label, "end"))
        for c in range(len(col_labels)):
            cell = cells.get((r, c))
            if cell is None:
                continue
            fill, strength = _colour(cell.value, scale, signed)
            x = label_w + cell_w * c
            ink = "#ffffff" if strength > 0.62 else "#1d2329"
            body = svg.el("rect", x=float(x), y=float(y), width=float(cell_w - 2), height=float(cell_h - 2), fill=fill)
            text = fmt_pm(cell.value, cell.stderr) if cell.value is not None else (cell.note or "n/a")
            body += svg.el("text", text, x=x + cell_w / 2, y=y + 18.0, text_anchor="middle", fill=ink)
            if cell.note and cell.value is not None:
                note = cell.note if len(cell.note) <= 22 else cell.note[:21] + "…"
                body += svg.el(
                    "text", note, x=x + cell_w / 2, y=y + 33.0, text_anchor="middle", fill=ink, class_="small"
                )
            parts.append(_link(cell, body))
    top_value = scale[0]
    key = (
        f"colour: {'−' if signed else '0 … '}{fmt(top_value, 3)}{' … 0 … +' + fmt(top_value, 3) if signed else ''}"
        " (log-like scale); grey: no value; click a cell for its scene page"
    )
    parts.append(svg.text(12, height - 14, key, "start", "small"))
    return svg.root(width, height, title, "".join(parts))


def line_plot(
    title: str, x_name: str, xs: Sequence[float] | None, labels: Sequence[str], cells: Sequence[_Cell]
) -> Markup:
    """A figure over one dimension: points with ± one standard error, on the axis's numbers or its labels."""
    width, height, left, right, top, bottom = 560, 330, 74, 16, 28, 70
    n = len(cells)
    if xs is not None:
        log = min(xs) > 0 and max(xs) / min(xs) >= 20
        xr = svg.extent(xs, log) or (0.0, 1.0)
        x = svg.Axis(*xr, left, width - right, log=log)
        positions = [x(v) for v in xs]
        ticks = [(x(t), fmt(t, 3)) for t in x.ticks()]
    else:
        step = (width - left - right) / max(n, 1)
        positions = [left + step * (i + 0.5) for i in range(n)]
        ticks = [(p, s if len(s) <= 16 else s[:15] + "…") for p, s in zip(positions, labels)]
    ends = [
        v for c in cells if c.value is not None for v in (c.value, c.value + (c.stderr or 0), c.value - (c.stderr or 0))
    ]
    yr = svg.extent(ends, log=False)
    if yr is None:
        return svg.root(
            width,
            80,
            title,
            svg.text(width / 2, 15, title, cls="chart-title") + svg.text(width / 2, 50, "no data (n/a)"),
        )
    y = svg.Axis(*yr, height - bottom, top)
    plot = {
        "x": float(left),
        "y": float(top),
        "width": float(width - left - right),
        "height": float(height - bottom - top),
    }
    parts = [svg.el("rect", **plot, class_="plot-bg")]
    for pos, label in ticks:
        parts.append(svg.el("line", x1=pos, y1=float(top), x2=pos, y2=float(height - bottom), class_="grid"))
        parts.append(svg.text(pos, height - bottom + 14, label))
    for t in y.ticks():
        parts.append(svg.el("line", x1=float(left), y1=y(t), x2=float(width - right), y2=y(t), class_="grid"))
        parts.append(svg.text(left - 5, y(t) + 4, fmt(t, 3), "end"))
    if y.lo < 0 < y.hi:
        parts.append(svg.el("line", x1=float(left), y1=y(0), x2=float(width - right), y2=y(0), class_="unity"))
    line = [f"{p:.1f},{y(c.value):.1f}" for p, c in zip(positions, cells) if c.value is not None]
    if len(line) > 1:
        parts.append(svg.el("polyline", points=" ".join(line), fill="none", stroke=LINE_COLOUR, stroke_width=1.5))
    for p, c in zip(positions, cells):
        if c.value is None:
            if c.note:
                parts.append(svg.text(p, height - bottom - 6, c.note, cls="small"))
            continue
        body = ""
        if c.stderr:
            y0, y1 = y(c.value - c.stderr), y(c.value + c.stderr)
            body += svg.el("line", x1=p, y1=y0, x2=p, y2=y1, class_="whisker")
            body += svg.el("line", x1=p - 4, y1=y0, x2=p + 4, y2=y0, class_="whisker")
            body += svg.el("line", x1=p - 4, y1=y1, x2=p + 4, y2=y1, class_="whisker")
        body += svg.el("circle", cx=p, cy=y(c.value), r=4.5, fill=LINE_COLOUR)
        parts.append(_link(c, body))
    parts += [
        svg.el("rect", **plot, class_="frame-line"),
        svg.text(width / 2, 15, title, cls="chart-title"),
        svg.text((left + width - right) / 2, height - bottom + 32, x_name),
        svg.text(12, height - 12, "± one standard error; click a point for its scene page", "start", "small"),
    ]
    return svg.root(width, height, title, "".join(parts))


def falloff_ranges(points: Sequence[Mapping[str, Any]], light: int = 0) -> Markup | None:
    """Per point: the distances its light reaches (grey) and where GL is within 10 % of 1/d² (green); None if
    no point has a falloff analysis of ``light``."""
    rows = []
    for p in points:
        entry = next((f for f in (p.get("figures") or {}).get("falloff") or [] if f["light"] == light), None)
        if p["status"] == "done" and entry is not None:
            rows.append((p, entry))
    if not rows:
        return None
    ds = [d for _, e in rows for d in (*e["distance_range"], *(v for r in e["within_10_percent"] for v in r))]
    label_w = min(300, 16 + 6.4 * max(len(" · ".join(p["labels"])) for p, _ in rows))
    width, row_h, top = int(label_w + 520), 20, 34
    height = top + row_h * len(rows) + 64
    x = svg.Axis(*(svg.extent([d for d in ds if d and d > 0], log=True) or (0.1, 10.0)), label_w, width - 16, log=True)
    title = f"Where GL's attenuation is within 10 % of 1/d² (light {light})"
    parts = [svg.text(width / 2, 15, title, cls="chart-title")]
    bottom = top + row_h * len(rows)
    for t in x.ticks():
        parts.append(svg.el("line", x1=x(t), y1=float(top), x2=x(t), y2=float(bottom), class_="grid"))
        parts.append(svg.text(x(t), bottom + 14, fmt(t, 3)))
    for i, (p, e) in enumerate(rows):
        y = top + row_h * i
        if i and p["coords"][:1] != rows[i - 1][0]["coords"][:1]:
            parts.append(svg.el("line", x1=8.0, y1=float(y), x2=float(width - 16), y2=float(y), stroke="#8a949e"))
        lo, hi = e["distance_range"]
        body = svg.text(label_w - 8, y + 14, " · ".join(p["labels"]), "end")
        body += svg.el("rect", x=x(lo), y=y + 7.0, width=max(x(hi) - x(lo), 1.0), height=6.0, fill=RANGE_FILL)
        for a, b in e["within_10_percent"]:
            body += svg.el(
                "rect", x=x(a), y=y + 3.0, width=max(x(b) - x(a), 1.5), height=14.0, fill=WITHIN_FILL, stroke="#1b9e77"
            )
        for c in e["crossings"]:
            body += svg.el("line", x1=x(c), y1=y + 1.0, x2=x(c), y2=y + 19.0, stroke=CROSS_COLOUR, stroke_width=1.5)
        within = ", ".join(f"{fmt(a, 3)}–{fmt(b, 3)}" for a, b in e["within_10_percent"]) or "nowhere"
        tip = f"{', '.join(p['labels'])}: distances {fmt(lo, 3)}–{fmt(hi, 3)}; within 10 % at d = {within}"
        parts.append(_link(_Cell(None, None, "", quote(p["page"]), tip), body))
    parts.append(svg.text((label_w + width - 16) / 2, bottom + 30, f"distance d to light {light} (log scale)"))
    legend = [
        (RANGE_FILL, "fill", "distances the point's pixels see"),
        (WITHIN_FILL, "fill", "GL within 10 % of 1/d²"),
        (CROSS_COLOUR, None, "GL crosses 1/d²"),
    ]
    parts.append(svg.legend(legend, 12, bottom + 50, width - 8))
    return svg.root(width, height, title, "".join(parts))


def atlas_charts(doc: Mapping[str, Any], figures: Sequence[str] | None) -> list[dict[str, Any]]:
    """Per figure, its charts (``{"name", "label", "svgs"}``)."""
    points, axes = doc["points"], doc["axes"]
    names = list(figures) if figures else default_figures(points)
    zipped = doc["combine"] == "zip" or len(axes) == 1
    out = []
    for name in names:
        label, signed = figure_label(name)
        if zipped:
            axis = axes[0]
            numeric = len(axis["keys"]) == 1 and all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in axis["values"]
            )
            xs = [float(v) for v in axis["values"]] if numeric else None
            cells = [_cell(p, name) for p in points]
            x_name = " / ".join(a["name"] for a in axes)
            labels = [" · ".join(p["labels"]) for p in points]
            svgs = [line_plot(label, x_name, xs, labels, cells)]
        else:
            svgs = []
            rest = [range(len(a["labels"])) for a in axes[2:]]
            for facet in product(*rest):
                chosen = [p for p in points if tuple(p["coords"][2:]) == facet]
                cells = {(p["coords"][0], p["coords"][1]): _cell(p, name) for p in chosen}
                where = ", ".join(f"{a['name']} = {a['labels'][j]}" for a, j in zip(axes[2:], facet))
                title = f"{label}{f' ({where})' if where else ''}"
                svgs.append(
                    heat_map(
                        title, (axes[0]["name"], axes[0]["labels"]), (axes[1]["name"], axes[1]["labels"]), cells, signed
                    )
                )
        out.append({"name": name, "label": label, "svgs": svgs})
    return out


def _row(point: Mapping[str, Any]) -> dict[str, Any]:
    figs = point.get("figures")
    rung_value, rung_err, rung_name = figure(figs, "largest_rung")
    crossing = figure(figs, "falloff_crossover")
    within = [r for f in (figs or {}).get("falloff") or [] if f["light"] == 0 for r in f["within_10_percent"]]
    return {
        "labels": point["labels"],
        "href": quote(point["page"]) if point["status"] == "done" else None,
        "status": point["status"] + (" (cached)" if point.get("cached") else ""),
        "error": point.get("error"),
        "calibrated": fmt_pm(*figure(figs, "calibrated_total_bias_percent")[:2]),
        "bias": fmt_pm(*figure(figs, "total_bias_percent")[:2]),
        "rung": f"{rung_name}: {fmt_pm(rung_value, rung_err)}" if rung_name else "n/a",
        "crossing": fmt(crossing[0], 4) if crossing[0] is not None else (crossing[2] or "n/a"),
        "within": ", ".join(f"{fmt(a, 3)}–{fmt(b, 3)}" for a, b in within)
        or ("nowhere" if figs and figs.get("falloff") else "n/a"),
        "hash": point.get("scene_hash") or "",
    }


def render_atlas(doc: Mapping[str, Any], figures: Sequence[str] | None = None) -> str:
    """The atlas page's HTML for sweep document ``doc`` (sweep.json's data)."""
    points = doc["points"]
    page = {
        "doc": doc,
        "charts": atlas_charts(doc, figures),
        "falloff": falloff_ranges(points),
        "rows": [_row(p) for p in points],
        "axes": [(a["name"], ", ".join(a["keys"]), ", ".join(a["labels"])) for a in doc["axes"]],
        "settings": [(k, fmt(v, 6) if isinstance(v, float) else str(v)) for k, v in doc["settings"].items()],
        "execution": doc["execution"],
        "counts": {s: sum(p["status"] == s for p in points) for s in ("done", "failed", "pending")},
        "cached": sum(bool(p.get("cached")) for p in points),
    }
    return kit.render("atlas.html.j2", page=page)
