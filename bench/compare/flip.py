"""HDR-FLIP in Dr.Jit: one test image against several references, all exposures at once.

FLIP (Andersson et al., "FLIP: A Difference Evaluator for Alternating Images",
HPG 2020) compares two LDR images as a viewer flipping between them would see
them at ``ppd`` pixels per degree; HDR-FLIP (Andersson et al., "Visualizing
Errors in Rendered High Dynamic Range Images", Eurographics 2021) takes the
per-pixel maximum of LDR-FLIP over tone-mapped exposures.  This module computes
the same maps as flip-evaluator 1.7 (NVlabs/flip's single-header C++), with its
boundary handling, filter construction and float32 order of operations:

* exposures c_i = c_start + i (c_stop - c_start) / (n - 1); each image is
  scaled by 2^c_i, tone mapped by ACES (Narkowicz's fit on 0.6 x, as FLIP:
  (0.6^2 2.51 x^2 + 0.6 0.03 x) / (0.6^2 2.43 x^2 + 0.6 0.59 x + 0.14)),
  clamped to [0, 1] and taken to YCxCz (linear sRGB -> XYZ (D65) -> the
  opponent space of Lab without its cube roots);
* colour pipeline (HPG 2020, sec. 4.1): each channel filtered by its contrast
  sensitivity function, a Gaussian a sqrt(pi / b) exp(-pi^2 x^2 / b) with x in
  degrees (Y: a 1, b 0.0047; Cx: 1, 0.0053; Cz: the sum of 34.1, 0.04 and
  13.5, 0.025), separated as in FLIP's separatedConvolutions note (the Cz sum
  as two separable terms of weights sqrt(a sqrt(pi / b)), normalised together
  by 1 / sqrt(s_1^2 + s_2^2)), radius ceil(3 sqrt(0.04 / (2 pi^2)) ppd);
  back to linear RGB, clamped to [0, 1], to CIE Lab with the Hunt adjustment
  (a, b) -> 0.01 L (a, b); HyAB distance |dL| + ||(da, db)||, raised to 0.7
  and mapped to [0, 1] piecewise linearly: [0, 0.4 c_max] -> [0, 0.95],
  [0.4 c_max, c_max] -> [0.95, 1], c_max the Hunt-adjusted HyAB^0.7 of pure
  green against pure blue;
* feature pipeline (sec. 4.2): on Y' = (Y + 16) / 116 of the unfiltered
  image, a Gaussian of sigma = 0.5 x 0.082 ppd and its first and second
  derivatives (radius ceil(3 sigma); the Gaussian sums to 1, each sign of a
  derivative to +-1), edge and point strengths |grad| and |(d_xx, d_yy)|;
  feature difference d_f = sqrt(max(|de|, |dp|) / sqrt(2));
* LDR-FLIP e = d_c^(1 - d_f); HDR-FLIP the maximum of e over the exposures
  (and over 0).

Filters clamp coordinates at the image border, taps are summed from -r to r
starting at 0, constants and filter weights are formed in float32 as
flip-evaluator forms them, and powers x^y (the cube roots of Lab, ^0.7 and
^(1 - d_f)) are evaluated in float64 and rounded, as glibc's powf nearly always
rounds, so the maps agree to float32 rounding (see tests/test_flip.py).

Layout: the test and each reference at each exposure form one "layer"; four
kernels treat all layers at once (tone map, horizontal pass, vertical pass,
then the test's layers against each reference's, maxed over exposures), so the
test's colour pipeline is computed once however many references there are.
Image sizes, filter weights and exposure scales enter as opaque variables: the
kernels depend only on the filter radii and the number of exposures, and are
reused from call to call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import drjit as dr
import numpy as np

import bench

_F = np.float32
_PI = _F(3.14159265358979)
_PI_SQ = _PI * _PI
# Colour difference: exponent q_c, knee p_c and its target p_t; feature filter width w (degrees).
_QC, _PC, _PT, _GW = _F(0.7), _F(0.4), _F(0.95), _F(0.082)
# CSF Gaussians (a, b): Y, Cx, and the two terms of Cz.
_CSF = ((_F(1.0), _F(0.0047)), (_F(1.0), _F(0.0053)), (_F(34.1), _F(0.04)), (_F(13.5), _F(0.025)))
_WHITE = (_F(0.950428545), _F(1.0), _F(1.088900371))  # D65, as FLIP states it and its inverse
_INV_WHITE = (_F(1.052156925), _F(1.0), _F(0.918357670))
_RGB_TO_XYZ = tuple(
    tuple(_F(n) / _F(d) for n in row)
    for row, d in (((10135552, 8788810, 4435075), 24577794),
                   ((2613072, 8788810, 887015), 12288897),
                   ((1425312, 8788810, 70074185), 73733382))
)  # fmt: skip
_XYZ_TO_RGB = tuple(
    tuple(_F(v) for v in row)
    for row in ((3.241003275, -1.537398934, -0.498615861),
                (-0.969224334, 1.875930071, 0.041554224),
                (0.055639423, -0.204011202, 1.057148933))
)  # fmt: skip
_ACES = (_F(0.6) * _F(0.6) * _F(2.51), _F(0.6) * _F(0.03), _F(0.6) * _F(0.6) * _F(2.43), _F(0.6) * _F(0.59), _F(0.14))
_DELTA = _F(6.0) / _F(29.0)
_DELTA_CUBE = _DELTA * (_DELTA * _DELTA)
_LAB_SLOPE, _LAB_OFFSET = _F(1.0) / (_F(3.0) * (_DELTA * _DELTA)), _F(4.0) / _F(29.0)
_THIRD = float(_F(1.0) / _F(3.0))  # powf(x, 1/3f), not an exact cube root
_INDEX_LIMIT = 2**31 - 1  # element indices stay below it (exact float64 quotients, 32-bit gathers)


def _jit():
    """The Dr.Jit array module of the bench's variant (plain, non-AD types: nothing here is differentiated)."""
    return dr.cuda if bench.variant().startswith("cuda") else dr.llvm


@dataclass(frozen=True)
class Filters:
    """1D filter weights (float32) for ``ppd``: CSF taps of radius ``spatial_radius`` for Y, Cx and the two Cz
    terms, Gaussian and derivative taps of radius ``feature_radius``."""

    spatial_radius: int
    feature_radius: int
    csf: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    feature: tuple[np.ndarray, np.ndarray, np.ndarray]


def _r(x: float) -> np.float32:
    """A float64 result rounded to float32: expf/sqrtf/powf correctly rounded (but for rare double roundings)."""
    return _F(x)


@lru_cache(maxsize=8)
def filters(ppd: float) -> Filters:
    """The separated filters of HPG 2020 sec. 4 as flip-evaluator builds them (float32, in its order)."""
    ppd = _F(ppd)
    b_max = max(b for _, b in _CSF)
    rs = math.ceil(_F(3.0) * _r(math.sqrt(b_max / (_F(2.0) * _PI_SQ))) * ppd)
    dx = _F(1.0) / ppd
    taps = [[], [], [], []]
    for k in range(-rs, rs + 1):
        x2 = (_F(k) * dx) * (_F(k) * dx)
        for c, (a, b) in enumerate(_CSF):
            weight = a * _r(math.sqrt(_PI / b))
            weight = weight if c < 2 else _r(math.sqrt(weight))  # Cz: each term's square root, separated
            taps[c].append(weight * _r(math.exp((-_PI_SQ * x2) / b)))
    sums = [_F(0.0)] * 4
    for c in range(4):
        for w in taps[c]:
            sums[c] = sums[c] + w
    cz_norm = _F(1.0) / _r(math.sqrt(sums[2] * sums[2] + sums[3] * sums[3]))  # the 2D Cz filter sums to 1
    norms = (_F(1.0) / sums[0], _F(1.0) / sums[1], cz_norm, cz_norm)
    csf = tuple(np.array([w * n for w in t], dtype=np.float32) for t, n in zip(taps, norms))

    sigma = _F(0.5) * _GW * ppd
    rf = math.ceil(_F(3.0) * sigma)
    g, dg, ddg = [], [], []
    for k in range(-rf, rf + 1):
        x = _F(k)
        gk = _r(math.exp(-(x * x) / (_F(2.0) * sigma * sigma)))
        g.append(gk)
        dg.append(-x * gk)
        ddg.append((x * x / (sigma * sigma) - _F(1.0)) * gk)
    g_sum = _F(0.0)
    for v in g:
        g_sum = g_sum + v

    def signed_sums(values):
        pos = neg = _F(0.0)
        for v in values:
            if v > 0:
                pos = pos + v
            else:
                neg = neg - v
        return pos, neg

    (dp, dn), (ddp, ddn) = signed_sums(dg), signed_sums(ddg)
    feature = (np.array([v / g_sum for v in g], dtype=np.float32),
               np.array([v / (dp if v > 0 else dn) for v in dg], dtype=np.float32),
               np.array([v / (ddp if v > 0 else ddn) for v in ddg], dtype=np.float32))  # fmt: skip
    return Filters(rs, rf, csf, feature)


def exposures(start: float, stop: float, count: int) -> list[float]:
    """flip-evaluator's exposure scales 2^c_i (float32 steps, powf(2, c_i))."""
    start32, stop32 = _F(start), _F(stop)
    step = (stop32 - start32) / _F(count - 1)
    return [float(_r(2.0 ** float(start32 + _F(i) * step))) for i in range(count)]


# ---------------------------------------------------------------------------
# Colour transforms on Dr.Jit arrays (float32, in FLIP's order of operations; constants as Python floats holding
# float32 values, so that NumPy scalars never meet Dr.Jit arrays)


def _opaque(value: float, kind: str = "Float"):
    return dr.opaque(getattr(_jit(), kind), value)


def _div(a, b: float):
    """a / b for a constant b, left opaque: Dr.Jit turns a literal divisor into a reciprocal multiply."""
    return a / _opaque(float(b))


def _quotient(i, d: int):
    """i // d for indices i < 2^31 and a size d that changes between calls: floor((i + 1/2) (1/d)) in float64.

    Exact, as (i + 1/2) / d lies at least 1/(2d) from an integer and float64's error is below 2^-50 i / d; an
    integer division by a non-literal runs lane by lane on the CPU, several times slower."""
    t = _jit()
    return t.UInt32(dr.floor((t.Float64(i) + 0.5) * _opaque(1.0 / d, "Float64")))


def _powf(x, y):
    """x^y for x >= 0 in float64, rounded to float32 (powf's result nearly always); x^0 = 1."""
    t = _jit()
    p = t.Float(dr.exp2(t.Float64(y) * dr.log2(t.Float64(x))))
    return p if isinstance(y, float) else dr.select(y == 0, 1.0, p)


def _mat(m, c):
    return [(float(m[i][0]) * c[0] + float(m[i][1]) * c[1]) + float(m[i][2]) * c[2] for i in range(3)]


def _ycxcz(rgb):
    """Linear sRGB -> YCxCz: XYZ / white, then (116 Y - 16, 500 (X - Y), 200 (Y - Z))."""
    x, y, z = (v * float(w) for v, w in zip(_mat(_RGB_TO_XYZ, rgb), _INV_WHITE))
    return [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]


def _hunt_lab(rgb):
    """Linear sRGB -> CIE Lab (D65) with the Hunt adjustment (L, 0.01 L a, 0.01 L b)."""
    f = []
    for v, w in zip(_mat(_RGB_TO_XYZ, rgb), _INV_WHITE):
        v = v * float(w)
        f.append(dr.select(v > float(_DELTA_CUBE), _powf(v, _THIRD), float(_LAB_SLOPE) * v + float(_LAB_OFFSET)))
    lightness = 116.0 * f[1] - 16.0
    hunt = float(_F(0.01)) * lightness
    return [lightness, hunt * (500.0 * (f[0] - f[1])), hunt * (200.0 * (f[1] - f[2]))]


def _filtered_rgb(ycc):
    """Filtered YCxCz -> XYZ -> linear sRGB, clamped to [0, 1]."""
    y = _div(ycc[0] + 16.0, 116.0)
    x, z = y + _div(ycc[1], 500.0), y - _div(ycc[2], 200.0)
    xyz = [x * float(_WHITE[0]), y * float(_WHITE[1]), z * float(_WHITE[2])]
    return [dr.clip(v, 0.0, 1.0) for v in _mat(_XYZ_TO_RGB, xyz)]


def _hyab(p, q):
    return dr.abs(p[0] - q[0]) + dr.sqrt((p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]))


@lru_cache(maxsize=2)
def _cmax(variant: str) -> float:
    """c_max = HyAB^0.7 between the Hunt-adjusted Lab of pure green and of pure blue."""
    t = _jit()
    green, blue = (_hunt_lab([t.Float(c) for c in rgb]) for rgb in ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    return float(_powf(_hyab(green, blue), float(_QC))[0])


# ---------------------------------------------------------------------------
# The four kernels over L layers of H x W pixels (layer = image * E + exposure; image 0 is the test)


def _tone_map(src, scales: list[float], images: int, hw: int):
    """Layers (Y, Cx, Cz, Y') interleaved: each image at each exposure, ACES-mapped, clamped, in YCxCz."""
    t = _jit()
    count = len(scales)
    i = dr.arange(t.UInt32, images * count * hw)
    n = _opaque(hw, "UInt32")
    layer = _quotient(i, hw)
    image = layer // count
    scale = dr.gather(t.Float, t.Float(scales), layer - image * count)
    rgb = dr.gather(t.Array3f, src, image * n + (i - layer * n))
    a0, a1, a3, a4, a5 = (float(c) for c in _ACES)
    ldr = []
    for v in rgb:
        v = v * scale
        ldr.append(dr.clip((v * v * a0 + v * a1) / ((v * v * a3 + v * a4) + a5), 0.0, 1.0))
    y, cx, cz = _ycxcz(ldr)
    y_feature = y * float(_F(1.0) / _F(116.0)) + float(_F(16.0) / _F(116.0))  # Y' in [0, 1] for the features
    return dr.ravel(t.Array4f(y, cx, cz, y_feature))


def _taps(weights: np.ndarray) -> dict[int, object]:
    r = len(weights) // 2
    return {k - r: _opaque(float(w)) for k, w in enumerate(weights)}


def _accumulate(sums: list, k: int, terms) -> None:
    """Sum taps in FLIP's order (from -r, starting at 0: the first term is the sum)."""
    for s, value in terms:
        sums[s] = value if sums[s] is None else sums[s] + value


def _horizontal(ycc, f: Filters, width: int, n: int):
    """Per layer row: (CSF_Y Y, CSF_Cx Cx, CSF_Cz1 Cz, CSF_Cz2 Cz, g' Y', g'' Y', g Y') along x, clamped at the
    border; interleaved 8-wide (the last one 0)."""
    t = _jit()
    i = dr.arange(t.UInt32, n)
    w = _opaque(width, "UInt32")
    x = t.Int32(i - _quotient(i, width) * w)
    last = _opaque(width - 1, "Int32")
    csf = [_taps(c) for c in f.csf]
    g, dg, ddg = (_taps(c) for c in f.feature)
    sums: list = [None] * 7
    reach = max(f.spatial_radius, f.feature_radius)
    for k in range(-reach, reach + 1):
        index = i if k == 0 else t.UInt32(t.Int32(i) + (dr.clip(x + k, 0, last) - x))
        y, cx, cz, yf = dr.gather(t.Array4f, ycc, index)
        if abs(k) <= f.spatial_radius:
            _accumulate(sums, k, [(0, csf[0][k] * y), (1, csf[1][k] * cx), (2, csf[2][k] * cz), (3, csf[3][k] * cz)])
        if abs(k) <= f.feature_radius:
            _accumulate(sums, k, [(4, dg[k] * yf), (5, ddg[k] * yf), (6, g[k] * yf)])
    return dr.ravel(t.ArrayXf([*sums, dr.zeros(t.Float, n)]))


def _vertical(rows, f: Filters, width: int, height: int, n: int):
    """Per layer column: the second pass of both pipelines, then Hunt-adjusted Lab of the filtered colour and
    the edge and point strengths, interleaved (L, a, b, edge, point)."""
    t = _jit()
    i = dr.arange(t.UInt32, n)
    h = _opaque(height, "UInt32")
    row = _quotient(i, width)
    y = t.Int32(row - _quotient(row, height) * h)
    last = _opaque(height - 1, "Int32")
    stride = _opaque(width, "Int32")
    csf = [_taps(c) for c in f.csf]
    g, dg, ddg = (_taps(c) for c in f.feature)
    sums: list = [None] * 8
    reach = max(f.spatial_radius, f.feature_radius)
    for k in range(-reach, reach + 1):
        index = i if k == 0 else t.UInt32(t.Int32(i) + (dr.clip(y + k, 0, last) - y) * stride)
        v = dr.gather(t.ArrayXf, rows, index, shape=(8, n))
        if abs(k) <= f.spatial_radius:
            _accumulate(sums, k, [(c, csf[c][k] * v[c]) for c in range(4)])
        if abs(k) <= f.feature_radius:
            _accumulate(sums, k, [(4, g[k] * v[4]), (5, g[k] * v[5]), (6, dg[k] * v[6]), (7, ddg[k] * v[6])])
    lab = _hunt_lab(_filtered_rgb([sums[0], sums[1], sums[2] + sums[3]]))
    dx, ddx, dy, ddy = sums[4:]
    edge, point = dr.sqrt(dx * dx + dy * dy), dr.sqrt(ddx * ddx + ddy * ddy)
    return dr.ravel(t.ArrayXf([*lab, edge, point]))


def _difference(cols, count: int, tests: int, references: int, hw: int, cmax: float):
    """HDR-FLIP of each test's layers against each reference's (test-major): max over exposures of
    d_c^(1 - d_f).  ``cols`` holds the tests' layers, then the references'."""
    t = _jit()
    n = tests * references * hw
    i = dr.arange(t.UInt32, n)
    pixels = _opaque(hw, "UInt32")
    q = _quotient(i, hw)  # the (test, reference) pair
    p = i - q * pixels
    k = _quotient(q, references)
    j = q - k * _opaque(references, "UInt32") + _opaque(tests, "UInt32")  # the reference's image
    cmax32 = _F(cmax)
    knee = _PC * cmax32
    below, above, top = float(_PT / knee), float(cmax32 - knee), float(_F(1.0) - _PT)
    inv_sqrt2 = float(_F(1.0) / _r(math.sqrt(2.0)))
    best = dr.zeros(t.Float, n)
    for e in range(count):
        a = dr.gather(t.ArrayXf, cols, (k * count + e) * pixels + p, shape=(5, n))
        b = dr.gather(t.ArrayXf, cols, (j * count + e) * pixels + p, shape=(5, n))
        colour = _powf(_hyab([a[0], a[1], a[2]], [b[0], b[1], b[2]]), float(_QC))
        colour = dr.select(colour < float(knee), colour * below, float(_PT) + _div(colour - float(knee), above) * top)
        feature = dr.sqrt(inv_sqrt2 * dr.maximum(dr.abs(a[3] - b[3]), dr.abs(a[4] - b[4])))
        best = dr.maximum(best, _powf(colour, 1.0 - feature))  # from 0, as flip-evaluator's maximum
    return best


def hdr_flip_maps(
    test: np.ndarray,
    references: list[np.ndarray],
    *,
    start_exposure: float = -2.0,
    stop_exposure: float = 2.0,
    num_exposures: int = 5,
    ppd: float = 67.0,
) -> list[np.ndarray]:
    """HDR-FLIP maps (H, W) float32 of ``test`` against each of ``references``, all (H, W, 3) linear sRGB.

    The same maps as ``flip_evaluator.evaluate(reference, test, "HDR", applyMagma=False,
    computeMeanError=False, parameters={...})`` with these exposures, the ACES tone mapper and ``ppd``
    (FLIP is symmetric in its two images once the exposures are given).  The test's layers are computed once
    for all references (in groups of references if they would not fit 32-bit indices).  ValueError for
    mismatched shapes, non-finite values, fewer than 2 exposures (flip-evaluator's step would be 0/0),
    start > stop or ppd <= 0.
    """
    kw = dict(start_exposure=start_exposure, stop_exposure=stop_exposure, num_exposures=num_exposures, ppd=ppd)
    return hdr_flip_maps_of([test], references, **kw)[0]


def hdr_flip_maps_of(
    tests: list[np.ndarray],
    references: list[np.ndarray],
    *,
    start_exposure: float = -2.0,
    stop_exposure: float = 2.0,
    num_exposures: int = 5,
    ppd: float = 67.0,
) -> list[list[np.ndarray]]:
    """``hdr_flip_maps`` of each of ``tests`` against the same ``references``, each image's layers computed once:
    the same maps as one call per test, for the layers of len(tests) + len(references) images instead of
    len(tests) (1 + len(references))."""
    tests = [np.asarray(x) for x in tests]
    if not tests:
        return []
    test = tests[0]
    if any(x.ndim != 3 or x.shape[-1] != 3 for x in tests):
        raise ValueError(f"hdr_flip_maps: expected an (H, W, 3) test image, got shape {test.shape}")
    if any(np.shape(r) != test.shape for r in [*tests, *references]):
        raise ValueError(f"hdr_flip_maps: references must have the test's shape {test.shape}")
    if num_exposures < 2 or not start_exposure <= stop_exposure or not ppd > 0:
        raise ValueError("hdr_flip_maps: needs num_exposures >= 2, start_exposure <= stop_exposure and ppd > 0")
    stack = np.ascontiguousarray(np.stack([*tests, *references]), dtype=np.float32)
    if not np.all(np.isfinite(stack)):
        raise ValueError("hdr_flip_maps: images must be finite")
    height, width = test.shape[:2]
    hw = height * width
    if not references or hw == 0:
        return [[np.zeros((height, width), dtype=np.float32) for _ in references] for _ in tests]
    images = _INDEX_LIMIT // (8 * hw * num_exposures)  # the widest buffer (8 floats a layer pixel) stays indexable
    if images < 2:
        raise ValueError(f"hdr_flip_maps: {height} x {width} pixels at {num_exposures} exposures are too many")
    kw = dict(start_exposure=start_exposure, stop_exposure=stop_exposure, num_exposures=num_exposures, ppd=ppd)
    if len(stack) > images and len(tests) > 1:  # one test at a time
        return [hdr_flip_maps_of([x], references, **kw)[0] for x in tests]
    if len(stack) > images:  # in groups of references, each with the test's layers
        group = images - 1
        return [[m for s in range(0, len(references), group)
                 for m in hdr_flip_maps_of(tests, references[s : s + group], **kw)[0]]]  # fmt: skip
    t, f = _jit(), filters(ppd)
    n = len(stack) * num_exposures * hw
    layers = _tone_map(t.Float(stack.ravel()), exposures(start_exposure, stop_exposure, num_exposures), len(stack), hw)
    dr.eval(layers)
    rows = _horizontal(layers, f, width, n)
    del layers
    dr.eval(rows)
    cols = _vertical(rows, f, width, height, n)
    del rows
    dr.eval(cols)
    maps = _difference(cols, num_exposures, len(tests), len(references), hw, _cmax(bench.variant()))
    out = maps.numpy().reshape(len(tests), len(references), height, width)
    return [list(per_test) for per_test in out]
