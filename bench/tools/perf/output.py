"""The files of a run: perf.json (the report) and perf.svg (throughput against N and against lights).

Both are written atomically, so the HTML report never reads half of one;
``write_outputs`` puts them in an output folder as ``run-bench`` does its own
files (``bench.io.outdir``): replacing only what run-bench wrote, under the folder's lock.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from bench.base.files import write_text
from bench.io import outdir

FILES = ("perf.svg", "perf.json")  # perf.json last: it is what the report looks for


def report_json(report: dict[str, Any]) -> str:
    """The report as perf.json holds it (and ``--json`` prints it)."""
    return json.dumps(report, indent=1, default=float)


def write_json(path: Path, report: dict[str, Any]) -> None:
    """Write ``report`` to ``path`` as JSON, atomically."""
    write_text(path, report_json(report))


_COLOURS = ("#1b6ca8", "#e07b00", "#2a9d3a", "#c0392b", "#7b4fa0", "#555555")


def _svg_panel(
    x0: float, title: str, xlabel: str, series: list[tuple[str, str, str, list[tuple[float, float]]]]
) -> str:
    """One log-log panel (260 x 200 plot area at x0): series of (label, colour, dash, points)."""
    pts = [p for *_, s in series for p in s]
    if not pts:
        return ""
    lx = [math.log10(p[0]) for p in pts]
    ly = [math.log10(p[1]) for p in pts]
    xlo, xhi = math.floor(min(lx)), math.ceil(max(lx))
    ylo, yhi = math.floor(min(ly)), math.ceil(max(ly))
    xhi, yhi = max(xhi, xlo + 1), max(yhi, ylo + 1)
    w, h, top = 260.0, 200.0, 40.0

    def sx(v: float) -> float:
        return x0 + (math.log10(v) - xlo) / (xhi - xlo) * w

    def sy(v: float) -> float:
        return top + h - (math.log10(v) - ylo) / (yhi - ylo) * h

    out = [
        f'<text x="{x0 + w / 2}" y="20" text-anchor="middle" font-weight="bold">{title}</text>',
        f'<rect x="{x0}" y="{top}" width="{w}" height="{h}" fill="none" stroke="#999"/>',
    ]
    for e in range(xlo, xhi + 1):
        x = sx(10.0**e)
        out.append(f'<line x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{top + h}" stroke="#eee"/>')
        out.append(f'<text x="{x:.1f}" y="{top + h + 14}" text-anchor="middle">1e{e}</text>')
    for e in range(ylo, yhi + 1):
        y = sy(10.0**e)
        out.append(f'<line x1="{x0}" y1="{y:.1f}" x2="{x0 + w}" y2="{y:.1f}" stroke="#eee"/>')
        out.append(f'<text x="{x0 - 4}" y="{y + 4:.1f}" text-anchor="end">{10.0**e:g}</text>')
    out.append(f'<text x="{x0 + w / 2}" y="{top + h + 30}" text-anchor="middle">{xlabel}</text>')
    for i, (label, colour, dash, s) in enumerate(series):
        coords = " ".join(f"{sx(a):.1f},{sy(b):.1f}" for a, b in sorted(s))
        out.append(
            f'<polyline points="{coords}" fill="none" stroke="{colour}" stroke-width="1.8" stroke-dasharray="{dash}"/>'
        )
        y = top + 12 + 14 * i
        out.append(
            f'<line x1="{x0 + w + 6}" y1="{y - 4}" x2="{x0 + w + 24}" y2="{y - 4}" stroke="{colour}" '
            f'stroke-width="1.8" stroke-dasharray="{dash}"/>'
        )
        out.append(f'<text x="{x0 + w + 28}" y="{y}" fill="{colour}">{label}</text>')
    return "\n".join(out)


def write_svg(path: Path, report: dict[str, Any]) -> None:
    """Throughput vs N (per light count) and vs lights (at the headline N), log-log, as a hand-written SVG."""
    rec = report["lighting"]
    cfg = report["settings"]
    dash = {"drjit": "", "numpy": "6 3", "mesa": "2 2"}
    by_n = []
    for i, n_lights in enumerate(cfg["light_counts"]):
        for impl in ("drjit", "numpy", "mesa"):
            s = [(r["n"], r["mvl_per_s"]) for r in rec if r["impl"] == impl and r["lights"] == n_lights]
            if len(s) > 1 and (impl == "drjit" or n_lights == cfg["headline_lights"]):
                by_n.append((f"{impl}, {n_lights} light{'s' * (n_lights > 1)}", _COLOURS[i % 6], dash[impl], s))
    by_l = []
    for i, impl in enumerate(("drjit", "numpy", "mesa")):
        s = [(r["lights"], r["mvl_per_s"]) for r in rec if r["impl"] == impl and r["n"] == cfg["headline_size"]]
        if s:
            by_l.append((impl, _COLOURS[i], dash[impl], s))
    body = "\n".join(
        [
            _svg_panel(60, "Throughput vs vertices", "vertices N", by_n),
            _svg_panel(480, f"Throughput vs lights (N = {cfg['headline_size']:.0e})", "lights", by_l),
        ]
    )
    svg = (
        '<svg xmlns="http://www.w3.org/2000/svg" width="900" height="290" font-family="sans-serif" font-size="11">\n'
        '<text x="14" y="140" transform="rotate(-90 14 140)" text-anchor="middle">M vertex-lights / s</text>\n'
        f"{body}\n</svg>\n"
    )
    write_text(path, svg)


def write_outputs(out: Path, report: dict[str, Any]) -> None:
    """perf.json and perf.svg in ``out``, each in one step, after checking they replace only run-bench's files."""
    with outdir.lock_outputs(out):
        outdir.check_replaceable(out, FILES)
        with outdir.staging(out) as stage:
            write_json(stage.path / "perf.json", report)
            write_svg(stage.path / "perf.svg", report)
            stage.commit(FILES)
