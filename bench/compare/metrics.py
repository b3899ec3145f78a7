"""Per-term image errors between the GL side (test) and the physical side (reference), with their uncertainty.

Conventions (all written into ``results.json`` by ``CONVENTIONS``):

* t is the GL image, r the path-traced one; metrics average over the pixels where the camera sees a surface (the
  G-buffer's hit mask) and over the three channels.  Signed errors are GL - physical: positive where GL is
  brighter.
* ``rmse`` = sqrt(mean (t - r)^2); ``relmse`` = mean (t - r)^2 / (r^2 + 0.01); ``smape`` = mean
  |t - r| / (|t| + |r| + 0.01); ``bias_percent`` = 100 (mean t - mean r) / mean r.
* ``psnr_db`` = 10 log10(1 / MSE) after exposure 0 and clamping to [0, 1], the GL framebuffer's own tone map.
* ``ciede2000_*``: both images are divided by the reference's 99th-percentile luminance (so its highlights sit near
  Y = 1), clipped to >= 0, converted from linear sRGB to CIE Lab (D65) with colour-science's sRGB matrix and white
  point, and compared with CIEDE2000; mean and 95th percentile over the pixels.  Both steps are the testbench's
  Dr.Jit implementation (``bench.compare.ciede``), tested equal to colour-science's ``XYZ_to_Lab`` and ``delta_E``
  'CIE 2000' to 1e-12 (tests/test_ciede.py).
* ``flip_mean``: HDR-FLIP on the same normalised images, exposures pinned to [-2, 2] in 5 steps (FLIP's automatic
  range fails on dark images), ACES tone mapper, 67 pixels per degree: the testbench's Dr.Jit implementation
  (``bench.compare.flip``), tested equal to flip-evaluator 1.7 to float32 rounding (tests/test_flip.py); a term's
  value and its replicas are one call, the GL image's tone-mapped layers shared between them.

The per-term comparison of these, with their uncertainty and significance, is ``bench.compare.comparison``;
FLIP maps of the compared pixels are computed a band of rows at a time (``flip_maps_of``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

# CIE Lab (D65) of linear sRGB and CIEDE2000 of two Lab arrays, (N, 3) each, in Dr.Jit as colour-science's
from bench.compare.ciede import delta_e_2000 as _delta_e_lab
from bench.compare.ciede import lab as _lab
from bench.compare.flip import hdr_flip_maps_of
from bench.compare.uncertainty import FLIP_RADIUS

FLIP_PARAMETERS = {"startExposure": -2.0, "stopExposure": 2.0, "numExposures": 5, "tonemapper": "ACES", "ppd": 67.0}
REPLICAS = 16
FLIP_REPLICAS = 2  # one pair of replicas: FLIP's standard error from their local differences (flip_stderr)
CONVENTIONS = {
    "test": "GL (bench.gl); reference: path traced (bench.physical)",
    "pixels": "pixels where the camera sees a lit surface (not an emitter: those are apart, emitter_pixels); "
    "metrics average over pixels and RGB channels",
    "signed_error": "GL - physical (positive: GL brighter)",
    "relmse": "mean (t - r)^2 / (r^2 + 0.01)",
    "smape": "mean |t - r| / (|t| + |r| + 0.01)",
    "bias_percent": "100 (mean t - mean r) / mean r",
    "psnr": "10 log10(1 / MSE) after exposure 0 and clamping to [0, 1]",
    "colour_normalisation": "both images / the reference's 99th-percentile luminance (Rec. 709 Y), clipped >= 0",
    "ciede2000": "linear sRGB -> XYZ -> CIE Lab (D65) (colour-science), CIEDE2000 by the testbench's Dr.Jit "
    "implementation (bench.compare.ciede), tested equal to colour.delta_E method 'CIE 2000'; mean and 95th percentile",
    "flip": "HDR-FLIP on the normalised images (over the mask's bounding box grown by 10 pixels, the same values on "
    "the mask), the testbench's Dr.Jit implementation (bench.compare.flip), tested equal to flip-evaluator 1.7 to "
    "float32 rounding; " + repr(FLIP_PARAMETERS),
    "mse_noise_corrected": "mean ((t - r)^2 - s^2), s the reference's per-pixel standard error",
    "relmse_noise_corrected": "mean ((t - r)^2 - s^2) / (r^2 + 0.01)",
    "uncertainty": f"parametric bootstrap: {REPLICAS} references redrawn as r + s N(0, 1); CIEDE2000 and FLIP "
    "replicas keep the reference's scale; FLIP: one pair of replicas, the variance of the mean from their "
    "pixel-wise differences within 2 x 10 pixels (FLIP's reach), unbiased (16 % relative error at 512^2); "
    "CIEDE2000: one pair of replicas, the mean's variance from their pixel-wise differences (pixels are "
    "independent), the 95th percentile's by Bahadur's delta method; "
    "noise-corrected MSEs: delta method",
    "significance": "per-pixel z-test, Sidak-corrected at alpha 0.01 (>= 99.75 % must pass) and image-mean z-test",
    "rounding_allowance": "1e-5 relative + 1e-7 absolute added to the standard error",
}
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 (sRGB) luminance Y of linear RGB


# ---------------------------------------------------------------------------
# FLIP maps of the compared pixels: the mask's bounding box grown by FLIP's reach, in bands of rows.  FLIP is
# local (a value depends on the inputs within FLIP_RADIUS pixels), so the box and each band of it, grown by that
# radius, give the whole image's values on the mask bit for bit; at 2048 x 2048 its Dr.Jit layers (about 1 kB a
# pixel) would not fit at once.


def _flip_normalised(tests: list[np.ndarray], references: list[np.ndarray], scale: float) -> list[list[np.ndarray]]:
    """HDR-FLIP error maps (H, W) of each (H, W, 3) test against each of ``references``, all divided by
    ``scale``, in one evaluation (``bench.compare.flip``: each image's layers are computed once)."""
    ts = [np.clip(t, 0, None) / scale for t in tests]
    rs = [np.clip(r, 0, None) / scale for r in references]
    p = FLIP_PARAMETERS  # hdr_flip_maps_of takes float32 copies and refuses shapes that differ or non-finite values
    return hdr_flip_maps_of(ts, rs, start_exposure=p["startExposure"], stop_exposure=p["stopExposure"],
                            num_exposures=p["numExposures"], ppd=p["ppd"])  # fmt: skip


def _crop(mask: np.ndarray) -> tuple[slice, slice]:
    """The bounding box of ``mask`` grown by ``FLIP_RADIUS``: FLIP inside it sees every pixel it depends on."""
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    h, w = mask.shape
    return (slice(max(rows[0] - FLIP_RADIUS, 0), min(rows[-1] + FLIP_RADIUS + 1, h)),
            slice(max(cols[0] - FLIP_RADIUS, 0), min(cols[-1] + FLIP_RADIUS + 1, w)))  # fmt: skip


def flip_maps_of(
    tests: list[np.ndarray], references: list[np.ndarray], mask: np.ndarray | None, scale: float
) -> list[list[np.ndarray]]:
    """HDR-FLIP maps (H, W) of each (H, W, 3) test against each of ``references``, all divided by ``scale``,
    in one evaluation per band: each image's FLIP layers computed once.  With ``mask`` only the mask's
    bounding box grown by ``FLIP_RADIUS`` is evaluated (the values on the mask are those of the whole image's
    map, bit for bit; the maps are 0 outside the box)."""
    if not references or not tests:
        return [[] for _ in tests]
    h, w = tests[0].shape[:2]
    box = (slice(0, h), slice(0, w)) if mask is None or mask.all() else _crop(mask)
    out = [[np.zeros((h, w), dtype=np.float32) for _ in references] for _ in tests]
    if mask is None or mask.any():
        for band, core in _bands(box, len(tests) + len(references) - 1):
            maps = _flip_normalised([t[band] for t in tests], [r[band] for r in references], scale)
            for o, m in ((o, m) for outs, ms in zip(out, maps) for o, m in zip(outs, ms)):
                o[core] = m[core[0].start - band[0].start : core[0].stop - band[0].start]
    return out


FLIP_BAND_PIXELS = 1 << 18  # pixels of test and references a FLIP band holds: about 1 kB each in Dr.Jit's layers


def _bands(box: tuple[slice, slice], references: int) -> list[tuple[tuple[slice, slice], tuple[slice, slice]]]:
    """``box`` cut into bands of rows (band evaluated, core kept): each band is its core grown by ``FLIP_RADIUS``
    rows within the box, so that the core's FLIP values are the whole box's, bit for bit, as ``_crop``'s are the
    whole image's; a band holds about ``FLIP_BAND_PIXELS`` pixels of all images together (Dr.Jit's layers take
    about 1 kB a pixel)."""
    rows, cols = box
    width = cols.stop - cols.start
    step = max(FLIP_BAND_PIXELS // max(width * (references + 1), 1) - 2 * FLIP_RADIUS, FLIP_RADIUS)
    out = []
    for top in range(rows.start, rows.stop, step):
        core = slice(top, min(top + step, rows.stop))
        band = slice(max(core.start - FLIP_RADIUS, rows.start), min(core.stop + FLIP_RADIUS, rows.stop))
        out.append(((band, cols), (core, cols)))
    return out


# ---------------------------------------------------------------------------
# Metrics: one function per method of (t, r), the compared pixels ((P, 3), or any shape), each a function of
# ``mean``s of per-element terms of (t, r); with ``replica_means`` r stacks replicas (R, P, 3), the result (R,).

Term = Callable[[np.ndarray, np.ndarray], np.ndarray]
Mean = Callable[[Term, np.ndarray, np.ndarray], "float | np.ndarray"]
_BLOCK_ELEMENTS = 3 * 2**14  # per block of replica_means: 384 KiB of float64 a term, which stays in L2


def _mean(term: Term, t: np.ndarray, r: np.ndarray) -> float:
    """Mean of ``term(t, r)`` over every element: one image's metric."""
    return float(np.mean(term(t, r)))


def replica_means(term: Term, t: np.ndarray, rs: np.ndarray) -> np.ndarray:
    """Means of ``term(t, r)`` over pixels and channels for each replica r of ``rs`` (R, P, 3), t (P, 3): ``_mean``
    replica by replica but for the order of summation, block by block of pixels for all replicas together, so that
    the terms stay in cache (faster than one replica at a time, or all at once)."""
    rows = max(1, _BLOCK_ELEMENTS // (rs.shape[0] * rs.shape[-1]))
    total = sum(np.sum(term(t[i : i + rows], rs[:, i : i + rows]), axis=(-2, -1)) for i in range(0, len(t), rows))
    return total / t.size


def _scalar(x) -> float | np.ndarray:
    return float(x) if np.ndim(x) == 0 else x


def rmse(t: np.ndarray, r: np.ndarray, mean: Mean = _mean) -> float | np.ndarray:
    return _scalar(np.sqrt(mean(lambda t, r: (t - r) ** 2, t, r)))


RELMSE_EPSILON = 0.01  # relMSE's floor in the denominator, as in Mitsuba's and Rousselle et al.'s relMSE


def relmse(t: np.ndarray, r: np.ndarray, mean: Mean = _mean) -> float | np.ndarray:
    return _scalar(mean(lambda t, r: (t - r) ** 2 / (r * r + RELMSE_EPSILON), t, r))


def smape(t: np.ndarray, r: np.ndarray, mean: Mean = _mean) -> float | np.ndarray:
    return _scalar(mean(lambda t, r: np.abs(t - r) / (np.abs(t) + np.abs(r) + 0.01), t, r))


def bias_percent(t: np.ndarray, r: np.ndarray, mean: Mean = _mean) -> float | np.ndarray:
    mean_t, mean_r = mean(lambda t, r: t, t, r), np.asarray(mean(lambda t, r: r, t, r))
    with np.errstate(divide="ignore", invalid="ignore"):
        return _scalar(np.where(mean_r != 0, 100.0 * (mean_t - mean_r) / mean_r, math.nan))


def psnr_db(t: np.ndarray, r: np.ndarray, mean: Mean = _mean) -> float | np.ndarray:
    mse = np.asarray(mean(lambda t, r: (np.clip(t, 0, 1) - np.clip(r, 0, 1)) ** 2, t, r))
    with np.errstate(divide="ignore"):
        return _scalar(np.where(mse > 0, 10.0 * np.log10(1.0 / mse), math.inf))


def _normalised(t: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    scale = _reference_scale(r)
    return np.clip(t, 0, None) / scale, np.clip(r, 0, None) / scale


def ciede2000(t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Per-pixel CIEDE2000 between normalised linear sRGB colours."""
    tn, rn = _normalised(t, r)
    return _delta_e_lab(_lab(tn), _lab(rn))


def ciede2000_mean(t: np.ndarray, r: np.ndarray) -> float:
    return float(np.mean(ciede2000(t, r))) if len(t) else math.nan


def ciede2000_p95(t: np.ndarray, r: np.ndarray) -> float:
    return float(np.percentile(ciede2000(t, r), 95)) if len(t) else math.nan


def _reference_scale(reference: np.ndarray) -> float:
    """``_normalised``'s divisor: the reference's 99th-percentile luminance (1 where that is 0)."""
    y = np.clip(reference.reshape(-1, 3), 0, None) @ LUMINANCE
    scale = float(np.percentile(y, 99)) if y.size else 0.0
    return scale if scale > 0 else 1.0


def flip_maps(
    test: np.ndarray, references: list[np.ndarray], mask: np.ndarray | None = None, scale: float | None = None
) -> list[np.ndarray]:
    """HDR-FLIP error maps (H, W) of one (H, W, 3) test image against each of ``references``, in one call.

    All are divided by ``scale`` (default: the first reference's normalisation, as ``ciede2000``'s).  With
    ``mask`` only the mask's bounding box grown by ``FLIP_RADIUS`` is evaluated (the values on the mask are
    those of the whole image's map, bit for bit; the maps are 0 outside the box).
    """
    return flip_maps_of([test], references, mask, _reference_scale(references[0]) if scale is None else scale)[0]


def flip_map(
    test: np.ndarray, reference: np.ndarray, mask: np.ndarray | None = None, scale: float | None = None
) -> np.ndarray:
    """HDR-FLIP error map (H, W) of two (H, W, 3) images, normalised like ``ciede2000``.

    With ``mask`` only the mask's bounding box grown by ``FLIP_RADIUS`` is
    evaluated (the values on the mask are those of the whole image's map,
    bit for bit; the map is 0 outside the box).  ``scale`` replaces the
    reference's own normalisation (the replicas keep the reference's).
    """
    return flip_maps(test, [reference], mask, scale)[0]


PIXEL_METRICS: dict[str, Callable[[np.ndarray, np.ndarray], float]] = {
    "rmse": rmse,
    "relmse": relmse,
    "smape": smape,
    "bias_percent": bias_percent,
    "psnr_db": psnr_db,
    "ciede2000_mean": ciede2000_mean,
    "ciede2000_p95": ciede2000_p95,
}


def image_error(test: np.ndarray, reference: np.ndarray, mask: np.ndarray | None = None, method: str = "rmse") -> float:
    """One metric of ``PIXEL_METRICS`` (or 'flip_mean') between two (H, W, 3) images."""
    if test.shape != reference.shape or test.ndim != 3 or test.shape[-1] != 3:
        raise ValueError(f"image_error: expected two (H, W, 3) images of one size, got {test.shape}, {reference.shape}")
    mask = np.ones(test.shape[:2], dtype=bool) if mask is None else mask
    if method == "flip_mean":
        return float(flip_map(test, reference)[mask].mean())
    if method not in PIXEL_METRICS:
        raise ValueError(f"method: must be one of {', '.join([*PIXEL_METRICS, 'flip_mean'])}, got {method!r}")
    return PIXEL_METRICS[method](test[mask].astype(np.float64), reference[mask].astype(np.float64))
