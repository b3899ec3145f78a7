"""The self-contained HTML report: an index page with a card per scene, and one page per scene.

``write_report(results, images, out_dir, perf)`` turns the comparison's results (the parsed
``results.json``, schema "bench-results/1") and its images into::

    out_dir/index.html           a card per scene, the software versions, the optional performance section
    out_dir/<stem>/index.html    per scene: the renders, error maps, metrics, falloff, ladder, parameters

The pages need no network. A scene page embeds its renders as float32 arrays (zlib-compressed,
base64) that the page's inline script (``templates/viewer.js``) draws to canvases, with an
exposure control, an sRGB toggle, an A/B flip, a wipe slider and the exact pixel values on hover;
images that need none of that are PNG data URIs in plain ``<img>`` elements (thumbnails, error
maps, colour bars). Charts are inline SVG drawn
here. All HTML comes from Jinja templates in ``bench/templates`` with autoescaping on; data for
the inline script is JSON with ``<``, ``>`` and ``&`` escaped, so no scene text can close a tag.

Every key of ``results`` may be missing, and so may any image: what is missing shows as "n/a".
The module is organised top-down in the order a page is built: small accessors and number
formatting, images (PNG, colour maps, float arrays), SVG charts, the per-page view models
handed to the templates, and writing the files.
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import struct
import tempfile
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any
from urllib.parse import quote

import jinja2
import numpy as np
from markupsafe import Markup, escape

# Terms in the order they are shown: the total first, then its parts, then physical-only ones.
TERMS = ("total", "emission", "ambient", "diffuse", "specular", "indirect")
TERM_LABELS = {
    "total": "Total",
    "emission": "Emission",
    "ambient": "Ambient",
    "diffuse": "Diffuse",
    "specular": "Specular",
    "indirect": "Indirect light (physical only)",
}
# Metric rows of the per-term table: key in results, label (with unit).
METRICS = (
    ("rmse", "RMSE"),
    ("relmse", "relMSE"),
    ("smape", "SMAPE"),
    ("bias_percent", "bias (%)"),
    ("psnr_db", "PSNR (dB)"),
    ("ciede2000_mean", "CIEDE2000 mean"),
    ("ciede2000_p95", "CIEDE2000 95th percentile"),
    ("flip_mean", "FLIP mean"),
)
NA = "n/a"
PANEL_PX = 256  # CSS width of an image panel
THUMB_PX = 160  # largest side of an index thumbnail, in image pixels
REC709 = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)  # luminance weights of linear RGB


# --------------------------------------------------------------------------------------------
# Accessors and number formatting
# --------------------------------------------------------------------------------------------


def _get(obj: Any, *path: str | int, default: Any = None) -> Any:
    """``obj[path[0]][path[1]]...``, or ``default`` where any step is missing or of the wrong type."""
    for key in path:
        if (
            isinstance(key, int)
            and isinstance(obj, Sequence)
            and not isinstance(obj, str)
            and -len(obj) <= key < len(obj)
        ):
            obj = obj[key]
        elif isinstance(key, str) and isinstance(obj, Mapping) and key in obj:
            obj = obj[key]
        else:
            return default
    return default if obj is None else obj


def _list(x: Any) -> list[Any]:
    """``x`` as a list if it is a list or tuple (a JSON array), else an empty list."""
    return list(x) if isinstance(x, list | tuple) else []


def _num(x: Any) -> float | None:
    """A real number (NaN and infinities included), or None for anything else (bools too)."""
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        return None
    return float(x)


def _value(entry: Any) -> tuple[float | None, float | None]:
    """(value, standard error) of a metric entry ``{"value": v, "stderr": s}`` or a bare number."""
    if isinstance(entry, Mapping):
        return _num(entry.get("value")), _num(entry.get("stderr"))
    return _num(entry), None


def fmt(x: Any, digits: int = 4) -> str:
    """A number with ``digits`` significant digits; "n/a" for a non-number or NaN, "∞" for infinity."""
    v = _num(x)
    if v is None or math.isnan(v):
        return NA
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{digits}g}"


def fmt_pm(value: Any, stderr: Any = None) -> str:
    """``value ± stderr``, the error rounded to one significant digit (two when it starts with 1 or 2)
    and the value to the same decimal place.

    Small or large magnitudes share one exponent: ``(1.23 ± 0.05)e-05``. Without a usable error
    the value alone is shown with four significant digits.
    """
    v, s = _num(value), _num(stderr)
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


def _fmt_entry(entry: Any) -> str:
    return fmt_pm(*_value(entry))


def _compact(x: Any) -> str:
    """A short text form of a parameter value: numbers with %g, flat lists in brackets, else JSON."""
    if x is None:
        return "none"
    if isinstance(x, bool):
        return "true" if x else "false"
    if _num(x) is not None:
        return fmt(x, 6)
    if isinstance(x, str):
        return x
    if isinstance(x, Sequence) and all(_num(e) is not None or isinstance(e, str | bool) for e in x):
        return "[" + ", ".join(_compact(e) for e in x) + "]"
    return json.dumps(_jsonable(x), ensure_ascii=False, separators=(", ", ": "))


def _shown(x: Any) -> str:
    """``_compact(x)``, or "n/a" where the value is missing (None or empty)."""
    return NA if x is None or x == "" or x == [] else _compact(x)


def _jsonable(x: Any) -> Any:
    """Plain JSON data: NaN and infinities become None, numpy scalars and arrays become Python ones."""
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [_jsonable(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, bool | str) or x is None:
        return x
    v = _num(x)
    if v is not None:
        return v if math.isfinite(v) else None
    return str(x)


def script_json(obj: Any) -> Markup:
    """JSON safe to place inside an inline ``<script>``: ``<``, ``>``, ``&``, U+2028/9 escaped as \\uXXXX."""
    text = json.dumps(_jsonable(obj), ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    for ch in "<>&\u2028\u2029":
        text = text.replace(ch, f"\\u{ord(ch):04x}")
    return Markup(text)


def _slug(stem: Any, taken: set[str]) -> str:
    """A folder name for a scene: its stem with anything but letters, digits, '.', '_', '-' replaced."""
    base = re.sub(r"[^A-Za-z0-9._-]+", "-", str(stem or "")).strip(".-") or "scene"
    slug, n = base, 2
    while slug.lower() in taken:
        slug, n = f"{base}-{n}", n + 1
    taken.add(slug.lower())
    return slug


# --------------------------------------------------------------------------------------------
# Images: PNG data URIs, colour maps, float arrays for the page's script
# --------------------------------------------------------------------------------------------


def png_bytes(rgb: np.ndarray) -> bytes:
    """An 8-bit RGB PNG of an (H, W, 3) uint8 array (no filtering, zlib level 9)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w = rgb.shape[:2]
    rows = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * 3)], axis=1)  # filter byte 0 per row

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)  # 8 bits, truecolour, no interlace
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 9))
        + chunk(b"IEND", b"")
    )


def png_data_uri(rgb: np.ndarray) -> str:
    return "data:image/png;base64," + base64.b64encode(png_bytes(rgb)).decode("ascii")


def _as_rgb(arr: Any) -> np.ndarray | None:
    """An (H, W, 3) float32 array from (H, W), (H, W, 1) or (H, W, >=3) data; None if it is none of these."""
    try:
        a = np.asarray(arr, dtype=np.float32)
    except (TypeError, ValueError):
        return None
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[0] == 0 or a.shape[1] == 0 or a.shape[2] not in (1, 3, 4):
        return None
    return np.repeat(a, 3, axis=2) if a.shape[2] == 1 else a[..., :3]


def framebuffer_bytes(rgb: np.ndarray) -> np.ndarray:
    """Linear values shown as a GL framebuffer holds them: clamped to [0, 1], no sRGB curve."""
    return np.round(np.clip(np.nan_to_num(rgb, nan=0.0), 0.0, 1.0) * 255.0).astype(np.uint8)


def _shrink(rgb: np.ndarray, largest: int) -> np.ndarray:
    """Box-filter an image down by an integer factor so that its larger side is at most ``largest``."""
    k = math.ceil(max(rgb.shape[:2]) / largest)
    if k <= 1:
        return rgb
    h, w = (rgb.shape[0] // k) * k, (rgb.shape[1] // k) * k
    return rgb[:h, :w].reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3))


def _lut_from_stops(hex_stops: Sequence[str], n: int = 256) -> np.ndarray:
    """An (n, 3) uint8 colour table interpolated linearly between evenly spaced sRGB colours."""
    stops = np.array([[int(h[i : i + 2], 16) for i in (1, 3, 5)] for h in hex_stops], dtype=np.float64)
    t = np.linspace(0.0, len(stops) - 1, n)
    channels = [np.interp(t, np.arange(len(stops)), stops[:, c]) for c in range(3)]
    return np.round(np.stack(channels, axis=1)).astype(np.uint8)


def _lab_to_srgb8(lab: np.ndarray) -> np.ndarray:
    """CIELAB (D65) to 8-bit sRGB, clipped to the gamut."""
    L, a, b = lab[..., 0], lab[..., 1], lab[..., 2]
    fy = (L + 16.0) / 116.0
    f = np.stack([fy + a / 500.0, fy, fy - b / 200.0], axis=-1)
    xyz = np.where(f > 6 / 29, f**3, 3 * (6 / 29) ** 2 * (f - 4 / 29)) * np.array([0.95047, 1.0, 1.08883])
    m = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
    lin = np.clip(xyz @ m.T, 0.0, 1.0)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    return np.round(srgb * 255.0).astype(np.uint8)


def _diverging_lut(n: int = 256) -> np.ndarray:
    """Blue-white-red: CIELAB lightness falls linearly from 97 at the centre to 42 at both ends,
    chroma rises linearly, hue fixed per side, so equal steps in value look like equal steps."""
    t = np.linspace(-1.0, 1.0, n)
    r = np.abs(t)
    hue = np.where(t < 0, np.radians(285.0), np.radians(35.0))
    lightness, chroma = 97.0 - 55.0 * r, 62.0 * r
    return _lab_to_srgb8(np.stack([lightness, chroma * np.cos(hue), chroma * np.sin(hue)], axis=-1))


# matplotlib's viridis and magma sampled at ten even steps (perceptually uniform sequential maps).
VIRIDIS = _lut_from_stops(
    ["#440154", "#482878", "#3e4989", "#31688e", "#26828e", "#1f9e89", "#35b779", "#6ece58", "#b5de2b", "#fde725"]
)
MAGMA = _lut_from_stops(
    ["#000004", "#180f3d", "#440f76", "#721f81", "#9e2f7f", "#cd4071", "#f1605d", "#fd9668", "#feca8d", "#fcfdbf"]
)
DIVERGING = _diverging_lut()


def apply_lut(values: np.ndarray, lo: float, hi: float, lut: np.ndarray) -> np.ndarray:
    """False colour: ``values`` mapped linearly from [lo, hi] onto the table (NaN shows as the low end)."""
    t = np.clip(np.nan_to_num((values - lo) / (hi - lo) if hi > lo else values * 0.0, nan=0.0), 0.0, 1.0)
    return lut[np.round(t * (len(lut) - 1)).astype(np.intp)]


@dataclass(frozen=True)
class ColourBar:
    """A colour bar under a false-colour map: the gradient strip and tick labels at the ends and middle."""

    strip: str  # PNG data URI
    ticks: tuple[str, str, str]
    label: str


def colour_bar(lut: np.ndarray, lo: float, hi: float, label: str, clipped: bool = False) -> ColourBar:
    """The bar for values in [lo, hi]; ``clipped`` marks the ends as "≤" / "≥" (values lie beyond them)."""
    strip = np.repeat(lut[None, :, :], 12, axis=0)
    top = ("≥ " if clipped else "") + fmt(hi, 3)
    bottom = ("≤ " if clipped and lo < 0 else "") + fmt(lo, 3)
    return ColourBar(png_data_uri(strip), (bottom, fmt((lo + hi) / 2, 3), top), label)


def _robust_max(values: np.ndarray) -> tuple[float, bool]:
    """The 99th percentile of the non-zero finite magnitudes (so a few fireflies do not wash out
    the map) and whether any value lies above it; 1.0 for an all-zero map."""
    mags = np.abs(values[np.isfinite(values)])
    mags = mags[mags > 0]
    if mags.size == 0:
        return 1.0, False
    top = float(np.percentile(mags, 99))
    if top <= 0:
        top = float(mags.max())
    return top, bool(mags.max() > top * (1 + 1e-6))


@dataclass(frozen=True)
class ErrorMap:
    """A false-colour error image with its colour bar."""

    title: str
    uri: str
    bar: ColourBar


def error_maps(signed: np.ndarray) -> tuple[ErrorMap, ErrorMap]:
    """The signed map (Rec. 709 luminance of GL − physical, diverging, symmetric range) and the
    absolute map (the luminance-weighted sum of the channels' magnitudes, viridis), on one scale."""
    dy = signed @ REC709
    da = np.abs(signed) @ REC709
    top, clipped = _robust_max(da)
    signed_map = ErrorMap(
        "Signed error",
        png_data_uri(apply_lut(dy, -top, top, DIVERGING)),
        colour_bar(DIVERGING, -top, top, "ΔY = Y(GL − physical); red: GL brighter, blue: GL darker", clipped),
    )
    abs_map = ErrorMap(
        "Absolute error",
        png_data_uri(apply_lut(da, 0.0, top, VIRIDIS)),
        colour_bar(VIRIDIS, 0.0, top, "Rec. 709-weighted |GL − physical|", clipped),
    )
    return signed_map, abs_map


def flip_map(flip: np.ndarray) -> ErrorMap:
    return ErrorMap(
        "FLIP",
        png_data_uri(apply_lut(flip, 0.0, 1.0, MAGMA)),
        colour_bar(MAGMA, 0.0, 1.0, "FLIP error (0: indistinguishable)"),
    )


def pack_floats(arr: np.ndarray) -> dict[str, Any]:
    """A float image for the page's script: shape and base64 of zlib-compressed little-endian float32."""
    a = np.ascontiguousarray(arr, dtype="<f4")
    shape = list(a.shape) + [1] * (3 - a.ndim)
    return {"shape": shape, "data": base64.b64encode(zlib.compress(a.tobytes(), 6)).decode("ascii")}


# --------------------------------------------------------------------------------------------
# Inline SVG charts
# --------------------------------------------------------------------------------------------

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
    vals = [v for v in (_num(x) for x in values) if v is not None and math.isfinite(v) and (v > 0 or not log)]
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
    for a, b in zip(map(_num, xs), map(_num, ys)):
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


def falloff_charts(entry: Mapping[str, Any], width: int = 460, height: int = 320) -> tuple[Markup, Markup]:
    """Two charts for one positional light over the distances the scene's pixels see.

    Left: GL's attenuation 1/(kc + kl d + kq d²) and physical 1/d² on log-log axes, the fit that
    keeps kc dotted, and the share of pixels at each distance shaded underneath. Right: their ratio
    on log axes with the ±10 % band, where the curves cross, and where they agree within 10 %.
    """
    curve = _get(entry, "curve", default={})
    d, gl, phys, ratio, weight = (_list(_get(curve, k)) for k in ("d", "gl", "physical", "ratio", "weight"))
    fit = [_num(_get(entry, "fit_keep_kc", k)) for k in ("kc", "kl", "kq")]
    fit_curve = []
    if None not in fit:
        kc, kl, kq = fit
        fit_curve = [1.0 / den if (dd := _num(dv)) is not None and (den := kc + kl * dd + kq * dd * dd) else None
                     for dv in d]  # fmt: skip

    xr = _extent(d + _list(_get(entry, "distance_range")), log=True)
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

    if xr is None or rr is None or not any(_num(r) is not None for r in ratio):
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
        (a, w) for a, w in zip(map(_num, d), map(_num, weight)) if a and a > 0 and w is not None and math.isfinite(w)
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


def _ratio_decorations(entry: Mapping[str, Any], x: Axis, y: Axis) -> str:
    """The ±10 % band, the distances within 10 % shaded, the crossings as dashed lines, a line at 1."""
    parts = []
    lo, hi = max(0.9, y.lo), min(1.1, y.hi)
    if lo < hi:
        parts.append(_el("rect", x=float(x.start), y=y(hi), width=float(x.end - x.start), height=y(lo) - y(hi),
                         class_="band"))  # fmt: skip
    for interval in _list(_get(entry, "within_10_percent")):
        a, b = _num(_get(interval, 0)), _num(_get(interval, 1))
        if a is not None and b is not None and a > 0 and b > 0 and max(a, x.lo) < min(b, x.hi):
            a, b = max(a, x.lo), min(b, x.hi)
            parts.append(_el("rect", x=x(a), y=float(y.end), width=x(b) - x(a), height=float(y.start - y.end),
                             class_="within"))  # fmt: skip
    if y.lo < 1 < y.hi:
        parts.append(_el("line", x1=float(x.start), y1=y(1), x2=float(x.end), y2=y(1), class_="unity"))
    for c in map(_num, _list(_get(entry, "crossings"))):
        if c is not None and x.lo < c < x.hi:
            parts.append(_el("line", x1=x(c), y1=float(y.end), x2=x(c), y2=float(y.start), class_="crossing"))
            parts.append(_text(x(c) + 3, y.end + 12, f"d = {fmt(c, 3)}", "start", "small"))
    return "".join(parts)


def _ratio_label(gl: Sequence[Any], phys: Sequence[Any], ratio: Sequence[Any]) -> str:
    """Which way round the ratio is, read off the curves: "GL / physical", "physical / GL" or "GL vs physical"."""
    triples = [(g, p, r) for g, p, r in zip(map(_num, gl), map(_num, phys), map(_num, ratio))]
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


def ladder_chart(ladder: Mapping[str, Any], width: int = 820) -> tuple[Markup, list[dict[str, str]]]:
    """The error ladder as a horizontal waterfall, and its rows for the table under it.

    The first step is the starting value (GL as configured); each later step's bar runs from the
    running sum to the running sum plus its contribution, with its standard error as a whisker;
    the last bar is the total difference, measured on its own, from zero.
    """
    bars: list[_Bar] = []
    rows: list[dict[str, str]] = []
    running = 0.0
    for i, step in enumerate(s for s in _list(_get(ladder, "steps")) if isinstance(s, Mapping)):
        name = str(step.get("name", f"step {i}"))
        key = "value" if i == 0 and _value(step.get("value"))[0] is not None else "contribution"
        amount, se = _value(step.get(key))
        se = se if se is not None else _num(step.get("stderr"))
        if amount is None or not math.isfinite(amount):
            rows.append({"name": name, "step": NA, "running": fmt(running)})
            continue
        start = 0.0 if key == "value" else running
        colour = START_COLOUR if key == "value" else POS_COLOUR if amount >= 0 else NEG_COLOUR
        running = start + amount
        bars.append(_Bar(name, start, running, se, colour))
        rows.append({"name": name, "step": fmt_pm(amount, se), "running": fmt(running)})
    total, tse = _value(_get(ladder, "total_difference"))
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
    metric = str(_get(ladder, "metric", default="difference"))
    parts.append(_text((x.start + x.end) / 2, 16, metric, cls="chart-title"))
    return _svg(width, height, f"Error ladder: {metric}", "".join(parts)), rows


# --------------------------------------------------------------------------------------------
# View models: what the templates show, already formatted
# --------------------------------------------------------------------------------------------


def _badge(passed: Any, yes: str = "pass", no: str = "fail") -> dict[str, str]:
    if passed is True:
        return {"text": yes, "cls": "ok"}
    if passed is False:
        return {"text": no, "cls": "bad"}
    return {"text": NA, "cls": "na"}


def _verdict(term_metrics: Any) -> dict[str, str]:
    verdict = _get(term_metrics, "significance", "verdict")
    if verdict == "within noise":
        return {"text": "within noise", "cls": "ok"}
    if verdict == "significant":
        return {"text": "significant", "cls": "warn"}
    return {"text": str(verdict) if verdict else NA, "cls": "na"}


def _kv_rows(d: Any) -> list[tuple[str, str]]:
    return [(str(k), _compact(v)) for k, v in d.items()] if isinstance(d, Mapping) else []


def headline(scene: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers on a scene's card and page head: the total term's mean CIEDE2000, mean FLIP, bias."""
    total = _get(scene, "metrics", "total", default={})
    return {
        "ciede2000": _fmt_entry(_get(total, "ciede2000_mean")),
        "flip": _fmt_entry(_get(total, "flip_mean")),
        "bias": _fmt_entry(_get(total, "bias_percent")),
        "verdict": _verdict(total),
        "equivalence": _badge(_get(scene, "equivalence", "passed")),
    }


def _term_order(keys: Iterable[str]) -> list[str]:
    keys = list(dict.fromkeys(keys))
    return [t for t in TERMS if t in keys] + sorted(k for k in keys if k not in TERMS)


def _image_terms(imgs: Mapping[str, Any]) -> list[str]:
    return _term_order(k.split(".")[1] for k in imgs if k.count(".") >= 1 and k.split(".")[0] in ("gl", "phys"))


def metrics_table(metrics: Any) -> dict[str, Any]:
    """The per-term metric table: one column per term, one row per metric, value ± standard error."""
    if not isinstance(metrics, Mapping) or not metrics:
        return {"terms": [], "rows": []}
    terms = _term_order(metrics)
    cols = [metrics[t] if isinstance(metrics[t], Mapping) else {} for t in terms]
    known = {k for k, _ in METRICS} | {"per_channel", "significance"}
    extra = sorted({k for c in cols for k in c if k not in known})
    rows: list[dict[str, Any]] = []
    for key, label in [*METRICS, *((k, k) for k in extra)]:
        rows.append({"label": label, "cells": [_fmt_entry(c.get(key)) for c in cols]})
    for key, label in (("rmse", "RMSE per channel (R, G, B)"), ("bias_percent", "bias % per channel (R, G, B)")):
        cells = []
        for c in cols:
            chans = _get(c, "per_channel", key)
            cells.append(", ".join(fmt(v, 3) for v in chans) if isinstance(chans, Sequence) and chans else NA)
        rows.append({"label": label, "cells": cells})
    rows.append({"label": "verdict", "badges": [_verdict(c) for c in cols]})
    pixel, mean = [], []
    for c in cols:
        pt, mt = _get(c, "significance", "pixel_test", default={}), _get(c, "significance", "mean_test", default={})
        frac = _num(_get(pt, "fraction_passed"))
        pixel.append(
            {
                "text": (f"{100 * frac:.2f} % of pixels pass" if frac is not None else NA)
                + (f" (|z| ≤ {fmt(pt.get('threshold'), 3)})" if _num(_get(pt, "threshold")) is not None else ""),
                "badge": _badge(_get(pt, "passed"), "passed", "failed"),
            }
        )
        z = fmt(_get(mt, "z"), 3)
        mean.append({"text": f"z = {z}" if z != NA else NA, "badge": _badge(_get(mt, "passed"), "passed", "failed")})
    rows.append({"label": "per-pixel z-test", "tests": pixel})
    rows.append({"label": "image-mean z-test", "tests": mean})
    return {"terms": [TERM_LABELS.get(t, t) for t in terms], "rows": rows}


def equivalence_view(eq: Any) -> dict[str, Any] | None:
    if not isinstance(eq, Mapping):
        return None
    checks = []
    for c in _list(_get(eq, "checks")):
        if isinstance(c, Mapping):
            checks.append(
                {
                    "term": str(c.get("term", NA)),
                    "badge": _badge(c.get("passed")),
                    "max_rel_error": fmt(c.get("max_rel_error"), 3),
                    "compared": _shown(c.get("compared")),
                    "excluded": _shown(c.get("excluded")),
                    "detail": str(c.get("detail") or ""),
                }
            )
    return {"badge": _badge(eq.get("passed")), "checks": checks}


def falloff_views(falloff: Any) -> list[dict[str, Any]]:
    """Per positional light: its two charts and a table of the configured and fitted coefficients."""

    def coefficients(d: Any, keys: Sequence[str] = ("kc", "kl", "kq")) -> str:
        return ", ".join(f"{k} = {fmt(_get(d, k), 4)}" for k in keys)

    def interval(w: Any) -> str:
        return f"[{fmt(_get(w, 0), 4)}, {fmt(_get(w, 1), 4)}]"

    def places(entry: Mapping[str, Any], key: str, show: Any) -> str:
        found = entry.get(key)
        if not isinstance(found, list | tuple):
            return NA
        return ", ".join(show(v) for v in found) or "nowhere in range"

    views = []
    for i, entry in enumerate(e for e in _list(falloff) if isinstance(e, Mapping)):
        attenuation, ratio = falloff_charts(entry)
        fit, scale = _get(entry, "fit_keep_kc"), _get(entry, "fit_intensity")
        rng = _get(entry, "distance_range")
        rms = [f"rms relative error {fmt(_get(d, 'rms_rel_error'), 3)}" for d in (fit, scale)]
        rows = [
            ("configured attenuation", coefficients(entry)),
            ("distance range", f"{fmt(_get(rng, 0), 4)} – {fmt(_get(rng, 1), 4)}"),
            ("curves cross at d =", places(entry, "crossings", lambda c: fmt(c, 4))),
            ("within 10 % for d in", places(entry, "within_10_percent", interval)),
            ("best fit keeping kc", f"{coefficients(fit)}; {rms[0]}"),
            ("best intensity scale alone", f"{coefficients(scale, ('scale',))}; {rms[1]}"),
        ]
        measured = _get(entry, "measured")
        if isinstance(measured, Mapping):
            for side, label in (("physical", "path traced"), ("gl", "GL")):
                p, se = _get(measured, f"{side}_exponent"), _get(measured, f"{side}_stderr")
                rows.append((f"measured exponent p in L ~ cos / d^p, {label}", f"{fmt(p, 4)} ± {fmt(se, 2)}"))
        title = f"Light {_compact(_get(entry, 'light', default=i))}"
        views.append({"title": title, "attenuation": attenuation, "ratio": ratio, "rows": rows})
    return views


def parameter_tables(params: Any) -> list[dict[str, Any]]:
    """The scene's parameters as tables: a field/value table per object, a column per item for lists."""
    if not isinstance(params, Mapping):
        return []
    tables, loose = [], []
    for key, value in params.items():
        if isinstance(value, Mapping):
            tables.append({"title": str(key), "columns": ["value"], "rows": [(k, [v]) for k, v in _kv_rows(value)]})
        elif (
            isinstance(value, Sequence)
            and not isinstance(value, str)
            and value
            and all(isinstance(v, Mapping) for v in value)
        ):
            fields = list(dict.fromkeys(str(k) for item in value for k in item))
            rows = [(f, [_compact(item[f]) if f in item else "" for item in value]) for f in fields]
            tables.append({"title": str(key), "columns": [f"[{i}]" for i in range(len(value))], "rows": rows})
        else:
            loose.append((str(key), [_compact(value)]))
    if loose:
        tables.insert(0, {"title": "scene", "columns": ["value"], "rows": loose})
    return tables


def image_views(imgs: Mapping[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per term: which panels to show and their error maps; and the float data for the page's script."""
    flip = _as_rgb(_get(imgs, "flip.total"))  # (H, W) data comes back as three equal channels
    flip_arr = None if flip is None else flip[..., 0]
    views, data = [], {"terms": {}, "flip": pack_floats(flip_arr) if flip_arr is not None else None}
    for term in _image_terms(imgs):
        gl, phys = _as_rgb(imgs.get(f"gl.{term}")), _as_rgb(imgs.get(f"phys.{term}"))
        stderr = _as_rgb(imgs.get(f"phys.{term}.stderr"))
        same = gl is not None and phys is not None and gl.shape == phys.shape
        signed = _as_rgb(imgs.get(f"signed.{term}"))
        if signed is None and same:
            signed = gl - phys
        maps = list(error_maps(signed)) if signed is not None else []
        if term == "total" and flip_arr is not None:
            maps.append(flip_map(flip_arr))
        ref = phys if phys is not None else gl
        has_flip = term == "total" and flip_arr is not None and ref is not None and flip_arr.shape == ref.shape[:2]
        if stderr is not None and (ref is None or stderr.shape != ref.shape):
            stderr = None
        data["terms"][term] = {
            "gl": pack_floats(gl) if gl is not None else None,
            "phys": pack_floats(phys) if phys is not None else None,
            "stderr": pack_floats(stderr) if stderr is not None else None,
            "flip": has_flip,
        }
        h, w = ref.shape[:2] if ref is not None else (1, 1)
        views.append(
            {
                "term": term,
                "label": TERM_LABELS.get(term, term),
                "width": w,
                "height": h,
                "css_height": round(PANEL_PX * h / w),
                "has_gl": gl is not None,
                "has_phys": phys is not None,
                "compare": same,
                "has_flip": has_flip,
                "maps": maps,
                "physical_only": gl is None and term == "indirect",
            }
        )
    return views, data


def card(scene: Mapping[str, Any], slug: str, imgs: Mapping[str, Any]) -> dict[str, Any]:
    """One scene's card on the index page."""
    thumbs = {}
    for side in ("gl", "phys"):
        rgb = _as_rgb(imgs.get(f"{side}.total"))
        thumbs[side] = png_data_uri(framebuffer_bytes(_shrink(rgb, THUMB_PX))) if rgb is not None else None
    return {
        "href": quote(slug) + "/index.html",
        "stem": str(scene.get("stem", slug)),
        "name": str(scene.get("name") or scene.get("stem") or slug),
        "description": str(scene.get("description") or ""),
        "thumb_gl": thumbs["gl"],
        "thumb_phys": thumbs["phys"],
        **headline(scene),
    }


def scene_page(scene: Mapping[str, Any], results: Mapping[str, Any], imgs: Mapping[str, Any]) -> dict[str, Any]:
    """Everything on one scene's page."""
    views, data = image_views(imgs)
    ladder = _get(scene, "ladder")
    ladder_svg, ladder_rows = ladder_chart(ladder) if isinstance(ladder, Mapping) else (None, [])
    res = _get(scene, "resolution")
    facts = [
        ("scene file", _shown(scene.get("file"))),
        ("scene hash", _shown(scene.get("scene_hash"))),
        ("resolution", f"{res[0]} × {res[1]}" if isinstance(res, Sequence) and len(res) == 2 else NA),
        ("samples per pixel", _shown(scene.get("spp"))),
        ("seed", _shown(scene.get("seed"))),
    ]
    notes = _list(_get(scene, "mapping_notes"))
    return {
        "name": str(scene.get("name") or scene.get("stem") or "scene"),
        "description": str(scene.get("description") or ""),
        "facts": facts,
        "headline": headline(scene),
        "terms": views,
        "data": script_json(data),
        "metrics": metrics_table(_get(scene, "metrics")),
        "equivalence": equivalence_view(_get(scene, "equivalence")),
        "falloff": falloff_views(_get(scene, "falloff")),
        "ladder": {"svg": ladder_svg, "rows": ladder_rows, "metric": str(_get(ladder, "metric", default=""))},
        "parameters": parameter_tables(_get(scene, "parameters")),
        "mapping_notes": [str(n) for n in notes],
        "panel_px": PANEL_PX,
        **software_view(results),
    }


def software_view(results: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "software": _kv_rows(_get(results, "software")),
        "settings": _kv_rows(_get(results, "settings")),
        "conventions": _kv_rows(_get(results, "conventions")),
        "created": str(_get(results, "created", default=NA)),
        "schema": str(_get(results, "schema", default=NA)),
    }


def perf_view(perf: Any, out_dir: Path) -> dict[str, Any]:
    """The performance section: ``out_dir/perf.svg`` if it exists (as an image) and the numeric entries."""
    svg = out_dir / "perf.svg"
    uri = None
    if svg.is_file():
        uri = "data:image/svg+xml;base64," + base64.b64encode(svg.read_bytes()).decode("ascii")
    targets = perf.get("targets") if isinstance(perf, Mapping) else None
    if isinstance(targets, list) and all(isinstance(t, Mapping) for t in targets):
        # The benchmark's own verdicts against its targets read better than every number it stored.
        rows = [
            (str(t.get("target", NA)), f"{fmt(t.get('value'), 4)} (goal {t.get('goal', NA)}: "
                                       f"{'met' if t.get('met') else 'not met'})")
            for t in targets
        ]  # fmt: skip
        rows += _flat_numbers(perf.get("machine", {}), "machine")
        return {"svg": uri, "rows": rows}
    return {"svg": uri, "rows": _flat_numbers(perf)}


def _flat_numbers(obj: Any, prefix: str = "", depth: int = 0, limit: int = 200) -> list[tuple[str, str]]:
    """(dotted key, value) for every number in nested dicts and lists, at most ``limit`` of them."""
    rows: list[tuple[str, str]] = []
    if depth > 4:
        return rows
    if isinstance(obj, Mapping):
        items = [(f"{prefix}.{k}" if prefix else str(k), v) for k, v in obj.items()]
    elif isinstance(obj, Sequence) and not isinstance(obj, str | bytes):
        items = [(f"{prefix}[{i}]", v) for i, v in enumerate(obj)]
    else:
        return rows
    for key, value in items:
        if len(rows) >= limit:
            break
        if _num(value) is not None:
            rows.append((key, fmt(value, 6)))
        elif isinstance(value, Mapping | list | tuple):
            rows.extend(_flat_numbers(value, key, depth + 1, limit - len(rows)))
    return rows


# --------------------------------------------------------------------------------------------
# Writing the pages
# --------------------------------------------------------------------------------------------


def _environment() -> jinja2.Environment:
    """Templates from ``bench/templates``, every ``{{ value }}`` HTML-escaped."""
    return jinja2.Environment(
        loader=jinja2.PackageLoader("bench", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path`` and rename it into place (os.replace)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_report(
    results: dict[str, Any], images: dict[str, dict[str, np.ndarray]], out_dir: Path, perf: dict[str, Any] | None = None
) -> Path:
    """Write ``out_dir/index.html`` and ``out_dir/<stem>/index.html`` per scene; return the index path.

    ``results`` is the parsed results.json (schema "bench-results/1"), ``images[stem]`` maps names
    such as "gl.total", "phys.total", "phys.total.stderr", "signed.total" and "flip.total" to
    float arrays, and ``perf`` is the optional parsed perf.json. Scene pages are written first and
    the index last, each through a temporary file, so no page is ever half-written.
    """
    out_dir = Path(out_dir)
    env = _environment()
    scenes = [s for s in _list(_get(results, "scenes")) if isinstance(s, Mapping)]
    taken = {"index.html"}  # no scene folder may take the index's name
    cards = []
    for scene in scenes:
        slug = _slug(scene.get("stem"), taken)
        imgs = images.get(str(scene.get("stem")), {}) if isinstance(images, Mapping) else {}
        imgs = imgs if isinstance(imgs, Mapping) else {}
        page = scene_page(scene, results, imgs)
        write_atomic(out_dir / slug / "index.html", env.get_template("scene.html.j2").render(page=page))
        cards.append(card(scene, slug, imgs))
    index = {
        "cards": cards,
        "perf": perf_view(perf, out_dir) if perf is not None else None,
        **software_view(results),
    }
    path = out_dir / "index.html"
    write_atomic(path, env.get_template("index.html.j2").render(page=index))
    return path
