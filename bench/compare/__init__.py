"""The comparison: GL's images against the physical ones, term by term, with their Monte Carlo uncertainty.

``metrics`` the metric methods and their conventions, ``comparison`` a term's comparison, ``uncertainty`` the
standard errors of FLIP, CIEDE2000 and the noise-corrected MSEs, ``stats`` the z-tests,
``falloff`` GL's attenuation against 1/d^2, ``flip`` HDR-FLIP in Dr.Jit,
``ciede`` CIE Lab and CIEDE2000 in Dr.Jit.  NumPy, SciPy, colour-science and
Dr.Jit as FLIP's and CIEDE2000's array library only: nothing here renders.
"""

from bench.compare.comparison import (
    TERM_PAIRS,
    Reference,
    TermComparison,
    compare_term,
    compare_terms,
    flip_metrics,
    physical_counterpart,
    reference,
    reference_terms,
)
from bench.compare.metrics import (
    CONVENTIONS,
    FLIP_PARAMETERS,
    LUMINANCE,
    PIXEL_METRICS,
    REPLICAS,
    bias_percent,
    ciede2000,
    ciede2000_mean,
    ciede2000_p95,
    flip_map,
    image_error,
    psnr_db,
    relmse,
    rmse,
    smape,
)

__all__ = [
    "CONVENTIONS",
    "FLIP_PARAMETERS",
    "LUMINANCE",
    "PIXEL_METRICS",
    "REPLICAS",
    "TERM_PAIRS",
    "Reference",
    "TermComparison",
    "bias_percent",
    "ciede2000",
    "ciede2000_mean",
    "ciede2000_p95",
    "compare_term",
    "compare_terms",
    "flip_map",
    "flip_metrics",
    "image_error",
    "physical_counterpart",
    "psnr_db",
    "reference",
    "reference_terms",
    "relmse",
    "rmse",
    "smape",
]
