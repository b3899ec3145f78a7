"""A term's comparison: GL's image (test) against the physical estimate (reference), every metric of
``bench.compare.metrics`` with its uncertainty, and whether the difference is significant.

Uncertainty: the reference is a Monte Carlo estimate with per-pixel standard error s.  Each pixel metric's standard
error is the spread of the metric over ``REPLICAS`` reference images redrawn as r + s * N(0, 1) (a parametric
bootstrap, the replicas stacked and each metric evaluated once on all of them, ``replica_means``; FLIP and
CIEDE2000 below); deterministic references (s = 0) give 0.  FLIP, which costs five LDR-FLIP evaluations per call,
is evaluated only over the mask's bounding box grown by ``FLIP_RADIUS`` (10 pixels, the farthest a FLIP value looks
at 67 ppd: on the mask the values are the whole image's, bit for bit), and its standard error comes from one pair
of replicas (``FLIP_REPLICAS`` = 2, the first two): as FLIP is local and the noise independent between pixels, the
pixel-wise differences of the two maps give an unbiased estimate of the variance of the mean from every
neighbourhood of the image (``flip_stderr``).  Its relative error falls as the mask grows: 16 % for teapot-gold's
total at 512^2 (against 24 full replicas), 30 % on a 128^2 test image; the spread of four whole replicas would be
uncertain by 41 % at any size.  A term that is zero on both sides has FLIP and CIEDE2000 0 without an evaluation.
CIEDE2000's and FLIP's replicas keep the reference's normalisation scale (its own noise, 0.02 % for teapot-gold, is
left out).  CIEDE2000 too takes one pair (``CIEDE_REPLICAS`` = 2, ``ciede_stderrs``): a pixel's colour difference
depends on its own noise only, so the pixel-wise differences of the pair give the variance of the mean without bias
(itself uncertain by about 1 % at 128^2); the 95th percentile's is Bahadur's delta method (the variance of the
fraction of pixels below it, the same way, over the squared density of the differences there), found within 10 % of
the spread of 192 full replicas for teapot-gold at 512^2 (within that spread's own 5 %).  Squared-error metrics are
biased upward by the noise itself (E (t - r)^2 = (t - mu)^2 + s^2): ``rmse`` carries its noise floor sqrt(mean s^2)
alongside, and ``mse_noise_corrected`` = mean ((t - r)^2 - s^2) and ``relmse_noise_corrected`` = mean
((t - r)^2 - s^2) / (r^2 + 0.01) remove it (unbiased for the first, to first order for the second, whose
denominator is noisy too).  Their standard errors are the delta-method ones:
Var((t - r)^2) = 4 (t - mu)^2 s^2 + 2 s^4 for Gaussian r, summed over a pixel's channels as fully correlated (they
share their light paths, as in ``stats``), pixels independent.

Significance: a per-pixel two-sided z-test of t against r with Sidak correction (at least 99.75 % of the pixels
must pass at family-wise alpha = 0.01, as in Mitsuba's render tests) plus an image-mean z-test, which sees a small
global bias the per-pixel test misses.  Either failing makes the difference "significant"; otherwise it is "within
noise".  A float32 rounding allowance (1e-5 relative, 1e-7 absolute) is added to s, so exact (deterministic) terms
are judged against float precision, not zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.base.jsonsafe import finite
from bench.base.limits import check_seed
from bench.base.terms import Estimate
from bench.compare import stats
from bench.compare.metrics import (
    FLIP_REPLICAS,
    PIXEL_METRICS,
    RELMSE_EPSILON,
    REPLICAS,
    _delta_e_lab,
    _lab,
    _reference_scale,
    bias_percent,
    flip_maps_of,
    replica_means,
    rmse,
)
from bench.compare.uncertainty import ciede_stderrs, flip_stderr, measured, noise_corrected_mse
from bench.results.model import MeanTestResult, Measured, PerChannel, PixelTestResult, Significance, TermMetrics

TERM_PAIRS = {
    "emission": ("emission",),
    "ambient": ("ambient", "indirect"),  # GL's flat ambient stands in for environment + interreflected light
    "diffuse": ("diffuse",),
    "specular": ("specular",),
    "total": ("total",),
}

# ---------------------------------------------------------------------------
# A term's comparison


@dataclass(frozen=True)
class TermComparison:
    result: TermMetrics  # the term's entry of results.json
    signed: np.ndarray  # (H, W, 3) GL - physical
    flip: np.ndarray  # (H, W)

    @property
    def metrics(self) -> dict[str, Any]:
        """``result`` but its significance, as plain data: for the tools that write their own JSON."""
        return self.result.model_dump(exclude={"significance"})

    @property
    def significance(self) -> dict[str, Any]:
        """``result.significance`` as plain data."""
        return self.result.significance.model_dump()


CIEDE_METRICS = ("ciede2000_mean", "ciede2000_p95")
CIEDE_REPLICAS = 2  # one pair of replicas: pixels are independent (module docstring)


@dataclass(frozen=True)
class Reference:
    """The physical side of one term's comparison, prepared once for every GL image compared with it.

    ``r``, ``s``: the estimate's mean and standard error on the mask's pixels (P, 3); ``replicas``: the parametric
    bootstrap's REPLICAS redrawn references r + s N(0, 1), stacked (REPLICAS, P, 3) (none, (0, P, 3), for a
    deterministic estimate); ``scale``: the colour metrics' normalisation (the reference's 99th-percentile
    luminance); ``lab``: CIE Lab of the normalised reference and of the first ``CIEDE_REPLICAS`` replicas.
    """

    estimate: Estimate
    mask: np.ndarray
    r: np.ndarray
    s: np.ndarray
    replicas: np.ndarray
    scale: float
    lab: list[np.ndarray]


def reference(phys: Estimate, mask: np.ndarray, seed: int = 0) -> Reference:
    """``Reference`` of ``phys`` over ``mask``; the replicas are drawn from ``seed``."""
    r, s = phys.mean[mask], phys.stderr[mask]
    rng = np.random.default_rng(check_seed(seed))
    # the same draws as REPLICAS calls of r.shape, one after the other; r + s z formed in place (the same values)
    replicas = rng.standard_normal((REPLICAS if np.any(s > 0) else 0, *r.shape))
    replicas *= s
    replicas += r
    scale = _reference_scale(r)
    lab = [_lab(np.clip(x, 0, None) / scale) for x in [r, *replicas[:CIEDE_REPLICAS]]] if len(r) else []
    return Reference(phys, mask, r, s, replicas, scale, lab)


def _ciede_metrics(t: np.ndarray, ref: Reference) -> dict[str, Measured]:
    """CIEDE2000 mean and 95th percentile and their standard errors from the first ``CIEDE_REPLICAS`` replicas.

    Replicas are normalised with the reference's own scale (``_normalised``
    of r), so their spread is the noise's effect on the colours, not on the
    normalisation.
    """
    if len(t) == 0:
        return {name: measured(math.nan, math.nan) for name in CIEDE_METRICS}
    lab_t = _lab(np.clip(t, 0, None) / ref.scale)  # once for the value and the replicas
    de, *replica_de = (_delta_e_lab(lab_t, lab) for lab in ref.lab)
    values = float(np.mean(de)), float(np.percentile(de, 95))
    spreads = ciede_stderrs(de, *replica_de) if replica_de else (0.0, 0.0)
    return {name: measured(v, float(e)) for name, v, e in zip(CIEDE_METRICS, values, spreads)}


def _bootstrap_metrics(t: np.ndarray, ref: Reference) -> dict[str, Measured]:
    """The pixel metrics but CIEDE2000's, each with the spread of its values over the replicas."""
    out = {}
    for name, fn in PIXEL_METRICS.items():
        if name in CIEDE_METRICS:
            continue
        value = fn(t, ref.r) if len(t) else math.nan
        spread = float(np.std(fn(t, ref.replicas, mean=replica_means), ddof=1)) if len(ref.replicas) else 0.0
        out[name] = measured(value, spread)
    return out


def flip_metrics(gls: list[np.ndarray], ref: Reference) -> list[tuple[Measured, np.ndarray]]:
    """The mean HDR-FLIP of each GL image against the reference ``ref`` over its mask, with its standard error
    from the first ``FLIP_REPLICAS`` replicas, and the map: ``compare_term``'s FLIP, for several GL images of one
    term at once (each image's FLIP layers computed once).  A GL image that is zero where the reference is too
    has FLIP 0 (``compare_term``'s "black")."""
    mean, mask = ref.estimate.mean, ref.mask
    zero = not (np.any(ref.r) or np.any(ref.s))
    lit = [i for i, gl in enumerate(gls) if not (zero and not np.any(np.asarray(gl)[mask]))]
    out = [(measured(0.0 if mask.any() else math.nan, 0.0), np.zeros(mask.shape)) for _ in gls]
    if lit:
        references = [np.clip(mean, 0, None).astype(np.float32)]
        for rr in ref.replicas[:FLIP_REPLICAS]:  # FLIP is the costly metric (module docstring)
            full = mean.copy()
            full[mask] = rr
            references.append(np.clip(full, 0, None).astype(np.float32))
        # the value and the replicas in one evaluation; the replicas keep the reference's scale
        tests = [np.asarray(gls[i], dtype=np.float32) for i in lit]
        for i, (fmap, *maps) in zip(lit, flip_maps_of(tests, references, mask, _reference_scale(references[0]))):
            spread = flip_stderr([(maps[0], maps[1])], mask) if maps else 0.0
            out[i] = (measured(float(fmap[mask].mean()) if mask.any() else math.nan, spread), fmap)
    return out


def _significance(t: np.ndarray, r: np.ndarray, s: np.ndarray) -> Significance:
    """The per-pixel and image-mean z-tests, with the float32 rounding allowance added to ``s``; against an
    exact reference (every standard error 0) a difference within float32 rounding of it at every pixel is
    "equal" (the z-tests would call a 1e-8 difference significant there: there is no noise to hide it)."""
    allowance = np.sqrt(s**2 + (1e-5 * np.abs(r)) ** 2 + 1e-7**2)
    pixel = stats.pixel_z_test(t, r, allowance)
    mean = stats.mean_z_test(t, r, allowance)
    if len(t) and not np.any(s) and stats.within_rounding(t, r):
        verdict, decided_by = "equal", "every pixel within float32 rounding of an exact reference"
    elif pixel.passed and mean.passed:
        verdict, decided_by = "within noise", "both z-tests pass"
    else:
        failed = [name for name, test in (("per-pixel", pixel), ("image-mean", mean)) if not test.passed]
        verdict, decided_by = "significant", f"the {' and the '.join(failed)} z-test"
    return Significance(
        verdict=verdict,
        decided_by=decided_by,
        pixel_test=PixelTestResult(fraction_passed=pixel.fraction_passed, threshold=pixel.threshold,
                                   passed=pixel.passed),
        mean_test=MeanTestResult(z=finite(mean.z), difference=mean.difference, stderr=mean.stderr,
                                 passed=mean.passed),
    )  # fmt: skip


def compare_term(
    gl: np.ndarray,
    phys: Estimate,
    mask: np.ndarray,
    seed: int = 0,
    flip: bool = True,
    prepared: Reference | None = None,
    flipped: tuple[Measured, np.ndarray] | None = None,
) -> TermComparison:
    """Compare one GL term image with its physical estimate (see the module docstring).

    ``flip`` False skips HDR-FLIP, the costly metric (its value is then null).
    ``prepared``: ``reference(phys, mask, seed)`` if already at hand (it is
    the same for every GL image compared with ``phys``).  ``flipped``: this
    image's ``flip_metrics`` if already at hand.
    """
    gl = np.asarray(gl, dtype=np.float64)
    ref = prepared if prepared is not None else reference(phys, mask, seed)
    t, r, s = gl[mask], ref.r, ref.s
    black = not (np.any(t) or np.any(r) or np.any(s))  # zero on both sides: CIEDE2000 and FLIP are 0
    if black and len(t):
        ciede = {name: Measured(value=0.0, stderr=0.0) for name in CIEDE_METRICS}
    else:
        ciede = _ciede_metrics(t, ref)
    if not flip:
        flip_mean, fmap = measured(math.nan, math.nan), np.zeros(mask.shape)
    else:
        flip_mean, fmap = flipped if flipped is not None else flip_metrics([gl], ref)[0]
    result = TermMetrics(
        **_bootstrap_metrics(t, ref),
        **ciede,
        flip_mean=flip_mean,
        mse_noise_corrected=noise_corrected_mse(t, r, s),
        relmse_noise_corrected=noise_corrected_mse(t, r, s, 1.0 / (r * r + RELMSE_EPSILON)),
        rmse_noise_floor=finite(float(np.sqrt(np.mean(s**2))) if len(s) else math.nan),
        per_channel=PerChannel(
            rmse=[finite(rmse(t[:, c], r[:, c])) if len(t) else None for c in range(3)],
            bias_percent=[finite(bias_percent(t[:, c], r[:, c])) if len(t) else None for c in range(3)],
        ),
        significance=_significance(t, r, s),
    )
    signed = np.where(mask[..., None], gl - phys.mean, 0.0).astype(np.float32)
    return TermComparison(result, signed, np.where(mask, fmap, 0.0).astype(np.float32))


def physical_counterpart(phys: dict[str, Estimate], term: str) -> Estimate:
    """The physical estimate a GL term is compared with (``TERM_PAIRS``)."""
    parts = [phys[name] for name in TERM_PAIRS[term]]
    out = parts[0]
    for p in parts[1:]:
        out = out + p
    return out


def reference_terms(
    phys: dict[str, Estimate], mask: np.ndarray, seed: int = 0, terms: tuple[str, ...] = tuple(TERM_PAIRS)
) -> dict[str, Reference]:
    """``reference`` of the physical counterpart of each GL term of ``terms`` (default: every one): the physical
    side of ``compare_terms``, once.  A term's bootstrap replicas take 16 x 24 bytes a pixel: a caller comparing
    term by term holds one term's at a time."""
    return {term: reference(physical_counterpart(phys, term), mask, seed) for term in terms}


def compare_terms(
    gl: dict[str, np.ndarray],
    phys: dict[str, Estimate],
    mask: np.ndarray,
    seed: int = 0,
    flip: bool = True,
    references: dict[str, Reference] | None = None,
    flipped: tuple[Measured, np.ndarray] | None = None,
) -> dict:
    """``compare_term`` for every GL term and its physical counterpart.

    HDR-FLIP, a perceptual metric of a displayed image, is computed for the
    total alone (with ``flip``): a term on its own (the ambient light alone,
    the specular alone) is not an image anyone sees, so its FLIP is null.
    ``references``: ``reference_terms(phys, mask, seed)``, to share between
    several GL images compared with the same physical terms (the calibrated
    comparison); the results are the same.  Only the terms of ``references``
    are compared (default: every one).  ``flipped``: the total's
    ``flip_metrics``, if already at hand.
    """
    references = references if references is not None else reference_terms(phys, mask, seed)
    return {term: compare_term(gl[term], ref.estimate, mask, seed, flip and term == "total", ref,
                               flipped if term == "total" else None)
            for term, ref in references.items()}  # fmt: skip
