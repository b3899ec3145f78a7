"""A scene's card and a run's index as HTML fragments, for notebooks (``bench.run``'s ``Run``, ``bench.open_results``).

A card is one self-contained ``<div>``: its style inline (scoped to ``.bench-card``), the GL and physical
totals and the signed error map as small PNG data URIs (at most ``CARD_PX`` on a side), the headline
figures with their standard errors (``bench.report.format.fmt_pm``, as the report and the summary print
them), the verdict, what dominates the error, and the report's SVG of the error ladder.  Nothing is
fetched: it reads the same in a notebook, a saved notebook and a page.  The index is the same per scene of
a finished run, with thumbnails from each scene's ``render.exr`` where its folder holds one.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from markupsafe import Markup

from bench.report import kit
from bench.report.charts import ladder_chart
from bench.report.format import NA, fmt_pm, shown
from bench.report.images import as_rgb, error_maps, framebuffer_bytes, png_data_uri, shrink
from bench.report.views import headline
from bench.results.document import Results, SceneResult
from bench.results.model import Measured

CARD_PX = 256  # the largest side of a card's images, in image pixels
INDEX_PX = 96  # the largest side of an index's thumbnails


@functools.cache
def style() -> Markup:
    """The cards' stylesheet: ``card.css`` and the report's chart rules, scoped to ``.bench-card``."""
    env = kit.environment()
    card = env.loader.get_source(env, "card.css")[0]
    report = env.loader.get_source(env, "report.css")[0]
    charts = [f".bench-card {line.strip()}" for line in report.splitlines() if line.startswith("svg.chart")]
    return Markup(" ".join(card.split()) + " " + " ".join(charts))


def _render(page: dict[str, Any]) -> str:
    html = kit.render("card.html.j2", page=page, style=style())
    return "\n".join(line for line in html.splitlines() if line.strip())  # one HTML block: no blank line


def _shown(image: np.ndarray) -> int:
    """The CSS width a card shows an image at: its own, at least 160 (a small render is enlarged, pixelated)."""
    return max(160, min(CARD_PX, 2 * image.shape[1]))


def _pm(m: Measured | None) -> str:
    return NA if m is None else fmt_pm(m.value, m.stderr)


def _numbers(scene: SceneResult) -> list[tuple[str, str]]:
    h = headline(scene)
    total = (scene.metrics or {}).get("total")
    biases = (("bias, calibrated", h["calibrated_bias"]), ("bias, as configured", h["bias"]))
    percent = [(label, f"{value} %" if value != NA else NA) for label, value in biases]
    return [*percent, ("RMSE", _pm(total and total.rmse)), ("ΔE00 mean", h["ciede2000"]), ("FLIP mean", h["flip"])]


def _facts(scene: SceneResult) -> str:
    width, height = scene.resolution
    error = scene.physical_total_relative_stderr
    relative = f"{100 * error:.2g} %" if error is not None else NA
    return (f"{width} × {height} pixels, {scene.spp} spp, seed {shown(scene.seed)}; the physical total's median "
            f"relative standard error {relative}; figures of the total term over the lit pixels, ± one standard "
            "error")  # fmt: skip


def run_card_html(scene: SceneResult, images: Mapping[str, np.ndarray]) -> str:
    """A scene's card (module docstring) from its results entry and its run's images (``SceneRun.images``)."""
    figures = []
    for name, caption in (("gl.total", "OpenGL (the kernel), total"), ("phys.total", "path traced, total")):
        rgb = as_rgb(images.get(name))
        if rgb is not None:
            small = shrink(rgb, CARD_PX)
            figures.append({"src": png_data_uri(framebuffer_bytes(small)), "caption": caption, "width": _shown(small),
                            "bar": None})  # fmt: skip
    signed = as_rgb(images.get("signed.total"))
    if signed is not None:
        small = shrink(signed, CARD_PX)
        signed_map, _ = error_maps(small)
        figures.append({"src": signed_map.uri, "caption": "signed error, GL − physical", "width": _shown(small),
                        "bar": signed_map.bar})  # fmt: skip
    h = headline(scene)
    card = {
        "stem": scene.stem,
        "name": scene.name or scene.stem,
        "description": scene.description,
        "facts": _facts(scene),
        "figures": figures,
        "numbers": _numbers(scene),
        "verdict": h["verdict"],
        "equivalence": h["equivalence"],
        "withheld": scene.withheld,
        "summary": scene.summary,
        "ladder": ladder_chart(scene.ladder)[0] if scene.ladder is not None else None,
    }
    return _render({"kind": "card", "card": card})


def _thumbnails(folder: Path, stem: str) -> tuple[str | None, str | None]:
    """The GL and physical totals of ``folder/<stem>/render.exr`` as small PNG data URIs (None where absent)."""
    from bench.io.exr import read_exr

    try:
        layers, _ = read_exr(folder / stem / "render.exr")
    except Exception:  # no such file, or not one of ours: the index shows the figures without the pictures
        return None, None
    thumbs = []
    for name in ("gl.total", "phys.total"):
        rgb = as_rgb(layers.get(name))
        thumbs.append(png_data_uri(framebuffer_bytes(shrink(rgb, INDEX_PX))) if rgb is not None else None)
    return thumbs[0], thumbs[1]


def results_index_html(results: Results, folder: Path) -> str:
    """A finished run's index: per scene its thumbnails (from ``folder``), headline figures and verdict."""
    rows = []
    for scene in results.scenes:
        h = headline(scene)
        thumb_gl, thumb_phys = _thumbnails(folder, scene.stem)
        rows.append({"stem": scene.stem, "name": scene.name or scene.stem, "summary": scene.summary or scene.withheld,
                     "thumb_gl": thumb_gl, "thumb_phys": thumb_phys, "cells": [v for _, v in _numbers(scene)],
                     "verdict": h["verdict"], "equivalence": h["equivalence"]})  # fmt: skip
    s = results.settings
    page = {
        "kind": "index",
        "title": f"{folder / 'results.json'}: {len(rows)} scene{'' if len(rows) == 1 else 's'}",
        "note": f"Created {results.created}; {s.spp} spp from the start, seed {s.seed}, variant {s.variant}. "
        f"The report: {folder / 'index.html'}.",
        "labels": [label for label, _ in _numbers(results.scenes[0])] if results.scenes else [],
        "rows": rows,
    }
    return _render(page)
