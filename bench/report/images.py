"""Images in the report: PNG data URIs, perceptual colour maps and bars, error maps, float data for the page."""

from __future__ import annotations

import base64
import math
import os
import struct
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.compare import LUMINANCE
from bench.report.format import fmt

REC709 = LUMINANCE.astype(np.float32)  # the maps' luminance, in the images' own precision


def png_bytes(rgb: np.ndarray) -> bytes:
    """An 8-bit RGB PNG of an (H, W, 3) uint8 array (no filtering, zlib level 6: 9 costs twice as long for ~1 %)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w = rgb.shape[:2]
    rows = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * 3)], axis=1)  # filter byte 0 per row

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)  # 8 bits, truecolour, no interlace
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )


def png_data_uri(rgb: np.ndarray) -> str:
    return "data:image/png;base64," + base64.b64encode(png_bytes(rgb)).decode("ascii")


def as_rgb(arr: Any) -> np.ndarray | None:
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


def shrink(rgb: np.ndarray, largest: int) -> np.ndarray:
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


def flip_error_map(flip: np.ndarray) -> ErrorMap:
    return ErrorMap(
        "FLIP",
        png_data_uri(apply_lut(flip, 0.0, 1.0, MAGMA)),
        colour_bar(MAGMA, 0.0, 1.0, "FLIP error (0: indistinguishable)"),
    )


def in_parallel(calls: Sequence[Callable[[], Any]]) -> list[Any]:
    """Each call's result, in order, the calls run on every core at once: zlib and NumPy let go of the GIL, so
    the PNG and float compression of a page overlap.  The same values as calling them one after another."""
    if len(calls) < 2:
        return [call() for call in calls]
    with ThreadPoolExecutor(max_workers=min(len(calls), os.cpu_count() or 1)) as pool:
        return [f.result() for f in [pool.submit(call) for call in calls]]


def pack_floats(arr: np.ndarray) -> dict[str, Any]:
    """A float image for the page's script: shape and base64 of zlib-compressed little-endian float32."""
    a = np.ascontiguousarray(arr, dtype="<f4")
    shape = list(a.shape) + [1] * (3 - a.ndim)
    # level 1: path-traced float noise barely compresses (level 6 saves ~1.5 % for 25 % more time)
    return {"shape": shape, "data": base64.b64encode(zlib.compress(a.tobytes(), 1)).decode("ascii")}
