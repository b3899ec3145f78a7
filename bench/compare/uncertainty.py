"""The standard errors of the metrics that no replica-by-replica spread gives cheaply (``bench.compare.metrics``).

FLIP's and CIEDE2000's come from one pair of replicas: FLIP is local and
CIEDE2000 per pixel, and the reference's noise is independent from pixel to
pixel, so the pixel-wise differences of two replicas' maps estimate the
variance of a mean without bias.  The noise-corrected MSEs' are the delta
method's.  ``bench.compare.metrics``' docstring states the conventions.
"""

from __future__ import annotations

import math

import numpy as np

from bench.base.jsonsafe import finite
from bench.results.model import Measured

FLIP_RADIUS = 10  # pixels: at FLIP_PARAMETERS' 67 ppd a FLIP value depends on the inputs within 10 pixels (tested)


def measured(value: float, stderr: float) -> Measured:
    """A metric and its standard error, null where either is not a finite number."""
    return Measured(value=finite(value), stderr=finite(stderr))


def noise_corrected_mse(t: np.ndarray, r: np.ndarray, s: np.ndarray, weight: np.ndarray | None = None) -> Measured:
    """mean w ((t - r)^2 - s^2) over (P, 3) pixels and its delta-method standard error (``bench.compare.metrics``)."""
    if len(t) == 0:
        return measured(math.nan, math.nan)
    w = np.ones_like(r) if weight is None else weight
    e2 = (t - r) ** 2
    value = float(np.mean(w * (e2 - s * s)))
    # per pixel and channel; (t - mu)^2 estimated without bias by (t - r)^2 - s^2 (>= 0)
    sd = w * np.sqrt(4.0 * np.maximum(e2 - s * s, 0.0) * s * s + 2.0 * s**4)
    stderr = float(np.sqrt(np.sum(sd.sum(axis=-1) ** 2)) / r.size)
    return measured(value, stderr)


def flip_stderr(pairs: list[tuple[np.ndarray, np.ndarray]], mask: np.ndarray) -> float:
    """Standard error of the mean FLIP over ``mask`` from pairs of FLIP maps of independent replicas.

    A FLIP value depends on the inputs within ``FLIP_RADIUS`` = R pixels, and
    the reference's noise is independent from pixel to pixel, so values more
    than 2R apart (in x or y) are independent.  For two replicas' maps the
    differences d = f1 - f2 have E d_i d_j = 2 Cov(f_i, f_j); so
    V = sum_i d_i sum_{|j - i| <= 2R} d_j / (2 N^2), over the N pixels of the
    mask, is an unbiased estimate of the variance of the mean, and one that
    averages over the whole image instead of over a few replicas.  Pairs
    are averaged; the result is sqrt(max(V, 0)).
    """
    n = int(mask.sum())
    if n == 0 or not pairs:
        return math.nan
    w = 2 * FLIP_RADIUS
    total = 0.0
    for a, b in pairs:
        d = np.where(mask, a.astype(np.float64) - b.astype(np.float64), 0.0)
        c = np.pad(d, ((w + 1, w), (w + 1, w))).cumsum(axis=0).cumsum(axis=1)  # box sums of side 2w + 1
        box = c[2 * w + 1:, 2 * w + 1:] - c[:-2 * w - 1, 2 * w + 1:] - c[2 * w + 1:, :-2 * w - 1] \
            + c[:-2 * w - 1, :-2 * w - 1]  # fmt: skip
        total += float(np.sum(d * box))
    return math.sqrt(max(total / len(pairs) / (2.0 * n * n), 0.0))


def ciede_stderrs(de: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Standard errors of the mean and the 95th percentile of per-pixel colour differences ``de`` from two
    independent replicas' colour differences ``a`` and ``b`` (``bench.compare.metrics``).

    Mean: sum (a - b)^2 / (2 N^2), unbiased as a pixel's difference depends
    on its own noise only.  95th percentile q: Bahadur's delta method,
    Var q = Var F(q) / f(q)^2, F(q) the fraction of pixels at or below q
    (its variance from the pixels on different sides of q in a and b, the
    same way) and f(q) the density of the replicas' differences there, from
    their 95 -+ 1 % percentiles (at least 25 pixels each side).
    """
    n = len(de)
    if n == 0:
        return math.nan, math.nan
    mean_se = math.sqrt(float(np.sum((a - b) ** 2)) / (2.0 * n * n))
    pooled = np.concatenate([a, b])
    h = min(max(0.01, 25.0 / n), 0.04)
    lo, q, hi = np.percentile(pooled, [100 * (0.95 - h), 95.0, 100 * (0.95 + h)])
    crossings = int(np.count_nonzero((a <= q) != (b <= q)))
    p95_se = math.sqrt(crossings / (2.0 * n * n)) * float(hi - lo) / (2.0 * h)
    return mean_se, p95_se
