"""The verdict at a ``--precision``: the per-pixel bound, and for highp and mediump a bias test as well.

``bench.opengl.pixel_check.tolerance`` gives the per-pixel bound of each
precision.  At float32 the verdict is today's: every compared pixel within.
At highp and mediump the bound is wide enough (the 1/32 pixel of vertex
snapping, the fast powers) that a small left-out term could hide in it, but
arithmetic and interpolation err either way while a missing term or a wrong
sign moves every pixel one way: the image must also pass
``bench.compare.stats.mean_bias_test`` on its mean signed difference, with
the float32 bound's mean as the floor (a bias exact arithmetic may leave;
an image within the float32 bound never exceeds it).

When an image fails but its difference looks like arithmetic (unbiased, and
within the bound of a wider precision), the verdict names that precision
(``suggestion``): the tools print it as a hint to rerun with it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.base.limits import PRECISIONS
from bench.compare.stats import BiasTest, mean_bias_test
from bench.opengl.pixel_check import PixelCheck, finite

WHAT = {
    "float32": "float32 with exact functions",
    "highp": "32-bit floats with fast transcendental functions and its own rasteriser (GLSL ES highp: a GPU, WebGL)",
    "mediump": "16-bit floats (GLSL ES mediump)",
}


@dataclass(frozen=True)
class Verdict:
    """Whether an image matches at ``precision``, the bias test, and a wider precision its difference meets."""

    precision: str
    pixels_passed: bool  # every compared pixel within the bound of ``precision``
    bias: BiasTest
    suggestion: str | None  # the failing image is unbiased and within this wider precision's bound

    @property
    def passed(self) -> bool:
        return self.pixels_passed and (self.precision == "float32" or self.bias.passed)

    def as_dict(self) -> dict[str, Any]:
        b = self.bias
        return {
            "precision": self.precision,
            "bias": {
                "passed": b.passed,
                "mean_signed_difference": finite(b.mean),
                "stderr": finite(b.stderr),
                "z": finite(b.z),
                "floor": b.floor,
            },
            "suggested_precision": self.suggestion,
        }

    def hint(self) -> str | None:
        """One line for the console: why a highp/mediump image failed, or the precision to try; None if passed."""
        b = self.bias
        if self.passed:
            return None
        if self.suggestion is not None:
            return (
                f"the difference looks like arithmetic, not the equation: unbiased (mean signed difference "
                f"{b.mean:.2g}, z = {b.z:.1f}) and within the {self.suggestion} bound; if the renderer evaluates in "
                f"{WHAT[self.suggestion]}, check with --precision {self.suggestion}"
            )
        if self.precision != "float32" and not b.passed:
            return (
                f"the mean signed difference {b.mean:.2g} (z = {b.z:.1f}) is a bias beyond arithmetic's: a term "
                "left out or a wrong sign"
            )
        return None


def judge(
    check_at: Callable[[str], PixelCheck], precision: str, difference: np.ndarray, compared: np.ndarray, floor: float
) -> Verdict:
    """The verdict at ``precision``; ``check_at(p)`` is the pixel check at precision p, ``difference`` the image
    minus the kernel's, ``compared`` the pixels of ``check_at(precision)``, ``floor`` the float32 bound's mean
    over them."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision: expected one of {', '.join(PRECISIONS)}, got {precision!r}")
    pixels_passed = check_at(precision).passed
    bias = mean_bias_test(np.nan_to_num(difference, nan=np.inf), compared, floor)
    verdict = Verdict(precision, pixels_passed, bias, None)
    if verdict.passed or not bias.passed:
        return verdict
    for wider in PRECISIONS[PRECISIONS.index(precision) + 1 :]:
        if check_at(wider).passed:
            return Verdict(precision, pixels_passed, bias, wider)
    return verdict
