"""``bench.falloff``, kept importable: the falloff analysis lives in ``bench.compare.falloff``."""

from bench.compare.falloff import (
    TOLERANCE,
    analyse_light,
    crossings,
    fit_intensity,
    fit_keep_constant,
    gl_attenuation,
    lit_distances,
    measured_exponent,
    measured_falloff,
    physical_falloff,
    ratio_gl_to_physical,
    within_ranges,
)

__all__ = [
    "TOLERANCE",
    "analyse_light",
    "crossings",
    "fit_intensity",
    "fit_keep_constant",
    "gl_attenuation",
    "lit_distances",
    "measured_exponent",
    "measured_falloff",
    "physical_falloff",
    "ratio_gl_to_physical",
    "within_ranges",
]
