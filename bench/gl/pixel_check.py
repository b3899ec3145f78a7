"""One pixel check: an image against the kernel's image of the same scene, per pixel and channel.

``run-bench shader`` (``bench.shader.check``), ``run-bench compare-image``
(``bench.compare_image.check``) and the run's real-OpenGL section
(``bench.gl.opengl_check``) each choose the pixels they compare and how far a
channel may lie from the kernel's value; this module holds what they share:

* ``same_shape_neighbourhood``: a pixel and its eight neighbours see the same
  shape (the 3 x 3 erosion every compared mask starts from);
* ``tolerance``: ATOL + RTOL |k| + shift (|dk/dx| + |dk/dy|), with k the
  kernel's value: two float32 evaluations of the same equation (the
  vertex-by-vertex bound of ``tests/test_mesa_conformance.py``) and the sample
  point moved by ``shift`` pixel, which each user derives for its renderer;
* ``PixelCheck``: per compared pixel and channel whether it lies within and how
  many tolerances away, the pixels outside, the worst ones, and the typed
  figures (``PixelFigures``, with their JSON form ``as_dict``).

Nothing compared: the figures over the compared pixels (max |difference|,
RMSE, mean signed difference, share within the tolerance) are None, as there
is no such statistic, and the counts are 0.  A value that is not a finite
number is outside any tolerance, and the figures it would enter are None.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

RTOL, ATOL = 2e-5, 1e-5  # the float32 equation, two implementations (tests/test_mesa_conformance.py)
WORST = 5  # pixels listed in a report


def finite(x: float) -> float | None:
    """``x`` as a float, or None when it is not a finite number (JSON has no NaN)."""
    return float(x) if math.isfinite(x) else None


def same_shape_neighbourhood(shape_index: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixel and its eight neighbours hit the same shape (pixels at the image's border: False).

    ``shape_index`` is -1 (or any negative value) where no shape is seen.
    """
    height, width = shape_index.shape
    padded = np.pad(shape_index, 1, constant_values=-2)
    same = shape_index >= 0
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            same &= padded[1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width] == shape_index
    return same


def gradient_bound(image: np.ndarray) -> np.ndarray:
    """|d/dx| + |d/dy| per pixel and channel of an (H, W, C) image, by central differences (per pixel)."""
    c = np.asarray(image, dtype=np.float64)
    padded = np.pad(c, ((1, 1), (1, 1), (0, 0)), mode="edge")
    gx = np.abs(padded[1:-1, 2:] - padded[1:-1, :-2]) / 2.0
    gy = np.abs(padded[2:, 1:-1] - padded[:-2, 1:-1]) / 2.0
    return gx + gy


def tolerance(reference: np.ndarray, compared: np.ndarray, shift: float) -> np.ndarray:
    """(H, W, 3): ATOL + RTOL |k| + ``shift`` x (|dk/dx| + |dk/dy|) of the kernel's ``reference`` k on the
    ``compared`` pixels, 0 elsewhere (module docstring)."""
    k = np.asarray(reference, dtype=np.float64)
    tol = ATOL + RTOL * np.abs(k) + shift * gradient_bound(k)
    return np.where(compared[..., None], tol, 0.0)


@dataclass(frozen=True)
class WorstPixel:
    """One of the pixels furthest beyond its tolerance, with the named RGB values shown for it."""

    x: int
    y: int  # from the top
    values: tuple[tuple[str, tuple[float | None, ...]], ...]  # (name, RGB) in the order the JSON lists them
    times_tolerance: float | None  # None: not a finite number

    def as_dict(self) -> dict[str, Any]:
        return {
            "x": self.x,
            "y": self.y,
            **{k: list(v) for k, v in self.values},
            "times_tolerance": self.times_tolerance,
        }


@dataclass(frozen=True)
class PixelFigures:
    """The figures of a pixel check (module docstring: None where nothing is compared or not finite)."""

    compared_pixels: int
    max_abs_difference: float | None
    rmse: float | None
    mean_signed_difference: float | None
    within_tolerance: float | None  # share of compared pixels with every channel within; None: nothing compared
    pixels_outside: int
    non_finite_pixels: int
    worst_pixels: tuple[WorstPixel, ...]
    passed: bool  # no compared pixel outside (also when nothing is compared: the caller says how it reports that)

    def as_dict(self) -> dict[str, Any]:
        """The JSON form, in this order of keys."""
        return {
            "compared_pixels": self.compared_pixels,
            "max_abs_difference": self.max_abs_difference,
            "rmse": self.rmse,
            "mean_signed_difference": self.mean_signed_difference,
            "within_tolerance": self.within_tolerance,
            "pixels_outside": self.pixels_outside,
            "non_finite_pixels": self.non_finite_pixels,
            "worst_pixels": [p.as_dict() for p in self.worst_pixels],
            "passed": self.passed,
        }


@dataclass(frozen=True)
class PixelCheck:
    """An image against the kernel's on the compared pixels: per channel whether it lies within, and how far."""

    test: np.ndarray  # (H, W, 3): the image checked
    reference: np.ndarray  # (H, W, 3): the kernel's image
    compared: np.ndarray  # (H, W) bool
    within: np.ndarray  # (H, W, 3) bool: the channel lies within its tolerance (never when not a finite number)
    times_tolerance: np.ndarray  # (H, W, 3): how far, in tolerances (beyond 1: outside; huge when not finite)

    @classmethod
    def against_tolerance(
        cls, test: np.ndarray, reference: np.ndarray, compared: np.ndarray, tol: np.ndarray
    ) -> PixelCheck:
        """|test − reference| <= ``tol`` per pixel and channel (``tolerance``)."""
        diff = np.asarray(test, dtype=np.float64) - reference
        within = np.abs(diff) <= tol
        times = np.abs(np.nan_to_num(diff, nan=np.inf)) / np.where(tol > 0, tol, 1.0)
        return cls(test, reference, compared, within, times)

    @classmethod
    def within_interval(
        cls, test: np.ndarray, reference: np.ndarray, compared: np.ndarray, low: np.ndarray, high: np.ndarray
    ) -> PixelCheck:
        """low <= reference <= high per pixel and channel: the interval ``test``'s stored value stands for, widened
        by the tolerance; how far is the distance from its middle in half widths."""
        finite_test = np.isfinite(test)
        within = (reference >= low) & (reference <= high) & finite_test
        with np.errstate(invalid="ignore"):  # an infinite test value's interval: its pixel is outside anyway
            half = np.maximum((high - low) / 2.0, 1e-300)
            times = np.abs(reference - (low + high) / 2.0) / half
        times = np.nan_to_num(np.where(finite_test, times, np.inf), nan=np.inf)
        return cls(test, reference, compared, within, times)

    @property
    def outside(self) -> np.ndarray:
        """(H, W) bool: compared pixels where a channel is outside its tolerance (or not a finite number)."""
        return self.compared & ~self.within.all(axis=-1)

    @property
    def passed(self) -> bool:
        return not self.outside.any()

    def worst(self, count: int = WORST) -> list[tuple[int, int]]:
        """(y, x) of the ``count`` compared pixels furthest beyond their tolerance, furthest first."""
        ratio = np.where(self.compared, self.times_tolerance.max(axis=-1), -1.0)
        order = np.argsort(-ratio, axis=None, kind="stable")[: min(count, int(self.compared.sum()))]
        return [divmod(int(flat), self.compared.shape[1]) for flat in order]

    def figures(self, shown: Mapping[str, np.ndarray]) -> PixelFigures:
        """The figures; each worst pixel lists the RGB values of the ``shown`` (H, W, 3) images, by name."""
        m = self.compared
        n = int(m.sum())
        d = (np.asarray(self.test, dtype=np.float64) - self.reference)[m]
        finite_pixels = np.isfinite(d).all(axis=-1)
        ok = bool(n) and bool(finite_pixels.all())
        outside = int(self.outside.sum())
        worst = tuple(
            WorstPixel(
                x,
                y,
                tuple((name, tuple(finite(float(v)) for v in image[y, x])) for name, image in shown.items()),
                finite(float(self.times_tolerance[y, x].max())),
            )
            for y, x in self.worst()
        )
        return PixelFigures(
            compared_pixels=n,
            max_abs_difference=finite(float(np.abs(d).max())) if ok else None,
            rmse=finite(float(np.sqrt(np.mean(d**2)))) if ok else None,
            mean_signed_difference=finite(float(d.mean())) if ok else None,
            within_tolerance=1.0 - outside / n if n else None,
            pixels_outside=outside,
            non_finite_pixels=int((~finite_pixels).sum()),
            worst_pixels=worst,
            passed=outside == 0,
        )
