"""The page kit: the one Jinja environment every HTML page is rendered with, and the tools' figures and tables.

Every page's template is in ``templates/``; every ``{{ value }}`` in them is HTML-escaped (autoescape), so
file names, shader source, scene and sweep names go in as they are.  A tool's page (``run-bench shader``,
``compare-image``, ``fit``, the pytest plugin's failure page) extends ``tool.html.j2``: one self-contained
document (the tools' style inline, images as PNG data URIs, no scripts).  Its pieces are made here and drawn by
``kit.html.j2``'s macros: ``Figure`` (an image, its caption, optionally a colour bar, at a width that
``display_width`` chooses), the signed map (the Rec. 709 luminance of a difference on a diverging scale,
symmetric about 0, red where the first image is brighter, pixels not compared grey), the beyond map (pixels
beyond the tolerance in magenta over the reference's luminance in grey, pixels not compared dark) and the
table of the pixels furthest beyond the tolerance.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jinja2
import numpy as np

from bench.report.format import fmt
from bench.report.images import DIVERGING, REC709, ColourBar, apply_lut, colour_bar, png_data_uri

NOT_COMPARED = np.array([32, 36, 44], np.uint8)  # the beyond map's pixels left out (edges, background)
OUTSIDE = np.array([255, 0, 200], np.uint8)  # the beyond map's pixels beyond the tolerance
BEYOND = "beyond the tolerance (magenta)"


@functools.cache  # the templates are compiled once per process (a sweep writes many pages)
def environment() -> jinja2.Environment:
    """Templates from ``bench/report/templates``, every ``{{ value }}`` HTML-escaped."""
    return jinja2.Environment(
        loader=jinja2.PackageLoader("bench.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def render(template: str, **context: Any) -> str:
    """The page ``template`` (a file in ``templates/``) filled with ``context``."""
    return environment().get_template(template).render(**context)


def display_width(image: np.ndarray) -> int:
    """The width, in CSS pixels, a figure shows an (H, W, ...) image at: two per pixel, within [160, 320]."""
    return max(160, min(320, 2 * image.shape[1]))


@dataclass(frozen=True)
class Figure:
    """An image (a PNG data URI) with its caption, shown ``width`` CSS pixels wide, with a colour bar or none."""

    src: str
    caption: str
    width: int
    bar: ColourBar | None = None


def figure(rgb: np.ndarray, caption: str, width: int) -> Figure:
    """An (H, W, 3) uint8 image as a figure."""
    return Figure(png_data_uri(rgb), caption, width)


def signed_map(difference: np.ndarray, compared: np.ndarray, top: float | None = None) -> tuple[np.ndarray, float]:
    """The luminance of an (H, W, 3) difference on the ``compared`` pixels as (H, W, 3) uint8 (diverging, others
    grey), and the magnitude at the ends of its scale: ``top``, or by default the largest on the compared pixels."""
    dy = np.nan_to_num(np.asarray(difference, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0) @ REC709
    if top is None:
        top = float(np.abs(dy[compared]).max()) if compared.any() else 0.0
    top = top if top > 0 else 1e-6  # an exact match still gets a scale
    rgb = apply_lut(dy, -top, top, DIVERGING)
    rgb[~compared] = 128
    return rgb, top


def signed_figure(
    difference: np.ndarray,
    compared: np.ndarray,
    label: str,
    width: int,
    caption: str | None = None,
    top: float | None = None,
) -> Figure:
    """``signed_map`` as a figure (captioned ``caption``, by default the bar's ``label``) with its colour bar;
    a given ``top`` may leave values beyond the scale, and the bar's ends say so."""
    rgb, end = signed_map(difference, compared, top)
    bar = colour_bar(DIVERGING, -end, end, label, clipped=top is not None)
    return Figure(png_data_uri(rgb), label if caption is None else caption, width, bar)


def beyond_map(base: np.ndarray, compared: np.ndarray, outside: np.ndarray) -> np.ndarray:
    """``outside`` pixels in magenta, the other compared ones as ``base``'s luminance in grey, the rest dark."""
    grey = np.clip(np.nan_to_num(np.asarray(base, dtype=np.float64), nan=0.0) @ REC709, 0.0, 1.0)
    rgb = np.repeat(np.round(64 + 128 * grey)[..., None], 3, axis=-1).astype(np.uint8)
    rgb[~compared] = NOT_COMPARED
    rgb[outside] = OUTSIDE
    return rgb


@dataclass(frozen=True)
class Table:
    """A table's header cells and its rows of cells, as text."""

    head: tuple[str, ...]
    rows: list[tuple[str, ...]]


def rgb_text(values: Sequence[float | None]) -> str:
    return "(" + ", ".join(fmt(v, 6) for v in values) + ")"


def worst_table(pixels: Sequence[Mapping[str, Any]], who: str, interval: bool = False) -> Table:
    """The pixels furthest beyond the tolerance (a check's ``worst_pixels``): where, ``who``'s value and the
    kernel's, with ``interval`` the range the kernel is allowed in, and how many tolerances away."""
    head = ("pixel", f"{who} RGB", "kernel RGB", *(("kernel allowed in",) if interval else ()), "× tolerance")
    rows = [
        (
            f"({p['x']}, {p['y']})",
            rgb_text(p[who]),
            rgb_text(p["kernel"]),
            *((f"{rgb_text(p['low'])} to {rgb_text(p['high'])}",) if interval else ()),
            fmt(p["times_tolerance"], 3),
        )
        for p in pixels
    ]
    return Table(head, rows)
