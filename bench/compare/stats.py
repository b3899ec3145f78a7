"""Statistical tests for Monte Carlo images: per-pixel z-tests with Sidak correction, image-mean z-test.

Following Mitsuba 3's render tests: each pixel's z = |x - r| / stderr is
tested at the Sidak-corrected level alpha_N = 1 - (1 - alpha)^(1/N), and the
image passes when at least ``min_fraction`` of the pixels pass.  Because the
per-pixel test cannot see a small global bias, the image mean is tested too:
z = (mean x - mean r) / (sqrt(sum stderr^2) / N) over the N pixels, the
channels of each pixel averaged first (``image_mean_stderr``).

For deterministic images that differ by arithmetic, ``mean_bias_test`` asks
whether the mean signed difference is more than rounding and interpolation
that go either way would leave: a left-out term or a wrong sign shifts it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Two float32 evaluations of the same equation (the kernel's GL and an exact physical side, or two renders of one
# deterministic layer) agree within ROUNDING_RTOL |r| + ROUNDING_ATOL per pixel and channel: the conformance bound.
ROUNDING_RTOL, ROUNDING_ATOL = 1e-5, 1e-6


def within_rounding(x: np.ndarray, r: np.ndarray) -> bool:
    """True when every value of ``x`` is within float32 rounding of ``r``: |x - r| <= 1e-5 |r| + 1e-6."""
    x, r = np.asarray(x, dtype=np.float64), np.asarray(r, dtype=np.float64)
    return bool(np.all(np.abs(x - r) <= ROUNDING_RTOL * np.abs(r) + ROUNDING_ATOL))


def _norm_isf(p: float) -> float:
    """Upper-tail quantile of the standard normal (inverse survival function)."""
    from statistics import NormalDist

    return NormalDist().inv_cdf(1.0 - p)


def sidak_alpha(alpha: float, n: int) -> float:
    """Per-test significance for n tests at family-wise level alpha: 1 - (1 - alpha)^(1/n)."""
    return -math.expm1(math.log1p(-alpha) / max(n, 1))


@dataclass(frozen=True)
class PixelTest:
    passed: bool
    fraction_passed: float
    threshold: float  # |z| bound at the Sidak-corrected level


@dataclass(frozen=True)
class MeanTest:
    passed: bool
    z: float
    difference: float  # mean(x) - mean(r)
    stderr: float  # standard error of that difference


def pixel_z_test(
    x: np.ndarray, r: np.ndarray, stderr: np.ndarray, alpha: float = 0.01, min_fraction: float = 0.9975,
    floor: float = 1e-7,
) -> PixelTest:  # fmt: skip
    """Per-pixel two-sided z-test of estimate x (standard error ``stderr``) against r."""
    x, r, stderr = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (x, r, stderr))
    n = x.size
    threshold = _norm_isf(sidak_alpha(alpha, n) / 2.0)
    z = np.abs(x - r) / np.maximum(stderr, floor)
    ok = np.isfinite(z) & (z <= threshold)
    fraction = float(ok.mean()) if n else 1.0
    return PixelTest(passed=fraction >= min_fraction, fraction_passed=fraction, threshold=threshold)


def image_mean_stderr(stderr: np.ndarray) -> float:
    """The standard error of an image's mean from its pixels' standard errors: sqrt(sum s^2) / N over N pixels.

    Pixels are independent samples, but the colour channels of one pixel come
    from the same light paths: for (..., 3) inputs the channels' errors are
    averaged first, taken as fully correlated (an upper bound).  Treating
    them as independent underestimates the error of the mean by up to
    sqrt(3).  0 for no pixels.
    """
    s = np.asarray(stderr, dtype=np.float64)
    if s.ndim >= 2 and s.shape[-1] == 3:
        s = s.mean(axis=-1)
    s = s.reshape(-1)
    return float(np.sqrt(np.sum(s**2)) / max(s.size, 1))


def mean_z_test(x: np.ndarray, r: np.ndarray, stderr: np.ndarray, alpha: float = 0.01) -> MeanTest:
    """Two-sided z-test of the image means, the error of the mean from ``image_mean_stderr`` (for (..., 3)
    inputs the channels of a pixel averaged and their errors taken as fully correlated)."""
    x, r = (np.asarray(a, dtype=np.float64) for a in (x, r))
    if x.ndim >= 2 and x.shape[-1] == 3:
        x, r = x.mean(axis=-1), r.mean(axis=-1)
    x, r = x.reshape(-1), r.reshape(-1)
    diff = float(x.mean() - r.mean())
    se = image_mean_stderr(stderr)
    z = diff / se if se > 0 else (0.0 if diff == 0 else math.copysign(math.inf, diff))
    return MeanTest(passed=abs(z) <= _norm_isf(alpha / 2.0), z=z, difference=diff, stderr=se)


BIAS_TILE = 16  # pixels: the side of the tiles whose means the bias test takes as independent


@dataclass(frozen=True)
class BiasTest:
    passed: bool  # no bias: not significant, or within ``floor``
    mean: float  # the mean signed difference over the compared pixels and channels
    stderr: float  # its standard error, tiles as clusters
    z: float
    floor: float  # the smallest |mean| called a bias


def mean_bias_test(
    difference: np.ndarray, compared: np.ndarray, floor: float, alpha: float = 0.01, tile: int = BIAS_TILE
) -> BiasTest:
    """Whether the mean of an (H, W, C) ``difference`` over the (H, W) ``compared`` pixels is biased.

    Biased: significant at level ``alpha`` (two-sided z-test) and larger in
    magnitude than ``floor`` (the caller's bound on a bias its exact
    arithmetic may have).  A renderer's errors are correlated across
    neighbouring pixels (a snapped vertex moves every pixel of its
    triangles), so the standard error is the cluster-robust one with
    ``tile`` x ``tile`` pixel tiles as clusters: with n_t compared pixels and
    mean m_t in tile t, T tiles, N pixels and mean m (channels averaged per
    pixel first), se^2 = T / (T - 1) sum_t (n_t (m_t - m))^2 / N^2.  With
    fewer than two tiles there is no such estimate and only the floor
    decides.  A non-finite difference is biased (mean NaN).
    """
    d = np.asarray(difference, dtype=np.float64)
    d = d.mean(axis=-1) if d.ndim == 3 else d
    m = np.asarray(compared, dtype=bool)
    n = int(m.sum())
    if n == 0:
        return BiasTest(True, 0.0, 0.0, 0.0, floor)
    values = d[m]
    mean = float(values.mean())
    if not math.isfinite(mean):
        return BiasTest(False, math.nan, math.nan, math.nan, floor)
    ys, xs = np.nonzero(m)
    labels = (ys // tile) * (m.shape[1] // tile + 1) + xs // tile
    _, cluster = np.unique(labels, return_inverse=True)
    sums = np.bincount(cluster, weights=values - mean)  # n_t (m_t - m)
    count = len(sums)
    se = float(math.sqrt(count / (count - 1) * np.sum(sums**2)) / n) if count > 1 else 0.0
    if se > 0:
        z = mean / se
    else:
        z = 0.0 if mean == 0 else math.copysign(math.inf, mean)
    significant = abs(z) > _norm_isf(alpha / 2.0) if count > 1 else True
    return BiasTest(not (significant and abs(mean) > floor), mean, se, z, floor)
