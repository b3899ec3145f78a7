"""One pixel check: an image against the kernel's image of the same scene, per pixel and channel.

``run-bench shader`` (``bench.tools.shader.check``), ``run-bench compare-image``
(``bench.tools.compare_image.check``) and the run's real-OpenGL section
(``bench.opengl.opengl_check``) each choose the pixels they compare and how far a
channel may lie from the kernel's value; this module holds what they share:

* ``same_shape_neighbourhood``: a pixel and its eight neighbours see the same
  shape (the 3 x 3 erosion every compared mask starts from);
* ``tolerance``: ATOL + RTOL |k| + shift (|dk/dx| + |dk/dy|), with k the
  kernel's value: two float32 evaluations of the same equation (the
  vertex-by-vertex bound of ``tests/test_mesa_conformance.py``) and the sample
  point moved by ``shift`` pixel, which each user derives for its renderer;
  with a ``precision`` of ``highp`` or ``mediump``, the bound of an
  implementation with its own fast arithmetic and rasteriser (below);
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

from bench.base.limits import PRECISIONS
from bench.scene.model import Scene

RTOL, ATOL = 2e-5, 1e-5  # the float32 equation, two implementations (tests/test_mesa_conformance.py)
WORST = 5  # pixels listed in a report

# --precision highp | mediump: another implementation's arithmetic and rasteriser (``tolerance``).
ULP = {"highp": 2.0**-23, "mediump": 2.0**-10}  # the spacing of floats at 1: float32's; mediump's 2^-10
COSINE_ULPS = 12.0  # absolute error of a cosine of unit vectors (n . VP, n . h, the spot's), in ULP
LINEAR_ULPS = 21.0  # relative error of the terms besides their powers (attenuation 15, products and sums 6)
POWER_ULPS_PER_EXPONENT = 2.0 * COSINE_ULPS + 5.0 * math.log(2.0) + 2.0  # pow(x, e), x in [0.5, 1]: per unit e
POWER_ULPS = 3.0  # ... and exp2's own 3 ULP
SNAP_SHIFT = 1.0 / 32.0  # pixels: vertices snapped to a 1/16-pixel grid (GL ES 3.0's least SUBPIXEL_BITS, 4)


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


def tolerance(
    reference: np.ndarray, compared: np.ndarray, shift: float, precision: str = "float32", exponent: float = 0.0
) -> np.ndarray:
    """(H, W, 3): how far an image may lie from the kernel's ``reference`` k on the ``compared`` pixels, 0 elsewhere.

    ``precision`` "float32" (the default): ATOL + RTOL |k| + ``shift`` x
    (|dk/dx| + |dk/dy|), the same equation evaluated in float32 by two
    implementations and the sample point moved by ``shift`` pixel (module
    docstring).  ``exponent`` is then unused.

    "highp" and "mediump": an implementation evaluating in 32-bit or 16-bit
    floats with its own fast transcendental functions, interpolation and
    rasteriser (a GPU, WebGL).  With u = ``ULP[precision]`` (2^-23, the spacing of
    float32 at 1; 2^-10, the relative precision GLSL ES 3.00 requires of
    mediump, section 4.5.2) and e = ``exponent`` (the scene's largest
    shininess plus its largest spot exponent, ``power_exponent``):

        max(ATOL, 12 u) + (max(RTOL, 21 u) + (29.5 e + 3) u) |k| + max(shift, 1/32) (|dk/dx| + |dk/dy|)

    Derived from GLSL ES 3.00's operation precisions (section 4.5.1: +, -, *
    correctly rounded; a / b 2.5 ULP; inversesqrt 2 ULP; sqrt from
    1 / inversesqrt; exp2(x) (3 + 2 |x|) ULP; log2 absolute 2^-21 on [0.5, 2];
    pow(x, e) = exp2(e log2 x)) through GL's equation (``bench.gl.kernel``);
    mediump has no operation table, so highp's is applied in units of its
    precision:

    * a cosine of unit vectors (n . VP, n . h, reflect(-VP, n) . VP_e, the
      spot's -VP . s): normalize(v) = v inversesqrt(v . v) is within 4 ULP a
      component, the dot product of two such within 1.5 ULP more, the vectors'
      sum or reflection 2.5: ``COSINE_ULPS`` = 12 ULP absolute (cosines lie in
      [-1, 1]), at most 12 u per unit colour product, within ATOL for highp;
    * attenuation 1 / (k0 + k1 d + k2 d^2), d = length: 15 ULP relative, the
      colour products and the sums over lights 6 more: ``LINEAR_ULPS`` = 21
      ULP, within RTOL for highp;
    * pow(x, e) = exp2(e log2 x) for x = x0 + dx in [0.5, 1] (|dx| <= 12 u,
      |e log2 x| <= e): relative e |dx| / x + ln 2 e 2^-21 + ln 2 e u / 2 (the
      product's rounding) + (3 + 2 e) u <= ((2 x 12 + 5 ln 2 + 2) e + 3) u =
      (29.5 e + 3) u (``POWER_ULPS_PER_EXPONENT``, ``POWER_ULPS``).  Below
      x = 1/2, x^e <= 2^-e and its error (e >= 1) is at most 12 u, within the
      first term.  Applied to all of |k|, an upper bound as the specular and
      spot factors scale parts of k (the terms are non-negative).  Shininess
      or a spot exponent in (0, 1) is not covered where its cosine nears 0
      (the power's slope is unbounded there).
    * the rasteriser: GL ES 3.0 requires at least 4 sub-pixel bits
      (SUBPIXEL_BITS), so a vertex may snap by up to 1/32 pixel per axis;
      screen-affine attributes then take at a pixel the value of a point moved
      by the same blend of the vertices' moves, at most 1/32 per axis:
      ``SNAP_SHIFT`` x (|dk/dx| + |dk/dy|), to first order.

    The evidence (``tests/test_webgl_precision.py`` measures it anew):
    headless Chromium's WebGL 2 (SwiftShader: fast exp2, log2 and
    inversesqrt, its own interpolation), a GLSL ES 3.00 highp per-fragment
    shader of GL 2.1's equation into an RGBA32F framebuffer, on point-sphere
    (shininess 32) at 256 x 256.  On the 15516 compared pixels the relative
    difference per channel has median 1.5e-4, 99th percentile 2.3e-3 and
    maximum 1.3e-2, the mean signed difference is -1.5e-6 (RMSE 1.1e-4);
    |difference| correlates with the gradient (0.71); as a sample
    displacement, |difference| / (|dk/dx| + |dk/dy|) where the gradient
    exceeds 1e-3 a pixel, the median is 1/198 pixel, the 99th percentile
    1/49 and the largest 1/34, inside the 1/32 of snapping: the rasteriser,
    not the arithmetic, dominates (the float32 bound's 1/128 pixel holds 78 %
    of the pixels).  On diffuse-only pixels the median is 1.4e-4, far beyond
    the rules' arithmetic there (21 ULP, 2.5e-6): interpolation, not
    inversesqrt.  Within this bound lie all of them, at 0.84 of it at most.
    """
    k = np.asarray(reference, dtype=np.float64)
    atol, rtol, moved = coefficients(shift, precision, exponent)
    tol = atol + rtol * np.abs(k) + moved * gradient_bound(k)
    return np.where(compared[..., None], tol, 0.0)


def coefficients(shift: float, precision: str = "float32", exponent: float = 0.0) -> tuple[float, float, float]:
    """(absolute, relative, shift in pixels): ``tolerance``'s bound is absolute + relative |k| + shift x
    (|dk/dx| + |dk/dy|)."""
    moved = sample_shift(shift, precision)
    if precision == "float32":
        return ATOL, RTOL, moved
    u = ULP[precision]
    rtol = max(RTOL, LINEAR_ULPS * u) + (POWER_ULPS_PER_EXPONENT * exponent + POWER_ULPS) * u
    return max(ATOL, COSINE_ULPS * u), rtol, moved


def power_exponent(scene: Scene) -> float:
    """The scene's largest shininess (front or back) plus its largest spot exponent (0 without spots): the
    ``exponent`` of ``tolerance``."""
    materials = [m for shape in scene.shapes for m in (shape.material, shape.back_material) if m is not None]
    shininess = max((m.shininess for m in materials), default=0.0)
    spot = max((light.cone.power_exponent for light in scene.lights if light.is_spot), default=0.0)
    return float(shininess + spot)


def sample_shift(shift: float, precision: str = "float32") -> float:
    """Pixels: how far a sample point (and an edge) may move under ``precision``, for a renderer whose own bound
    is ``shift``: that, or the 1/32 pixel of vertex snapping for highp and mediump (``tolerance``)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision: expected one of {', '.join(PRECISIONS)}, got {precision!r}")
    return shift if precision == "float32" else max(shift, SNAP_SHIFT)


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


# Mesa against the kernel, pixel by pixel (tests/test_mesa_images.py, bench.tools.shader): the tolerance, its sources.
INTERPOLATION_SHIFT = 1e-4  # pixels: llvmpipe's interpolation against the rays' barycentrics, as a displacement


class Verdicted:
    """What the shader check and compare-image share: a pixel check (``pixels``) and, where one was made, the
    verdict at the check's precision (``verdict``, with the bias test), which then decides ``passed``."""

    pixels: PixelCheck
    verdict: Any

    @property
    def outside(self) -> np.ndarray:
        """(H, W) bool: compared pixels where a channel is beyond the tolerance (or not a finite number)."""
        return self.pixels.outside

    @property
    def passed(self) -> bool:
        return self.pixels.passed if self.verdict is None else self.verdict.passed


def image_tolerance(
    reference: np.ndarray, interior: np.ndarray, precision: str = "float32", exponent: float = 0.0
) -> np.ndarray:
    """(H, W, 3) per-pixel tolerance of a Mesa image against the kernel's ``reference`` on ``interior`` pixels.

    ``tolerance`` with this shift.  ATOL + RTOL |c| is the
    float32 evaluation of the same equation by Mesa and the kernel (measured
    vertex by vertex in the conformance test).  On top,
    GL interpolates the attributes (position and normal per fragment, colour
    per vertex) perspective-correctly from its plane equations in float32,
    the G-buffer from Mitsuba's float32 hit barycentrics: the two agree like a
    sample point moved by up to 4.3e-5 pixel on the default scenes (measured
    on position_eye and normal_eye; llvmpipe interpolates from the unsnapped
    vertex positions, not its 1/256-pixel raster grid), so the colour may
    differ by INTERPOLATION_SHIFT times its gradient, taken per channel as
    |dc/dx| + |dc/dy| (central differences; an interior pixel's neighbours lie
    on the same shape) which bounds the change along any displacement of
    that length.  Outside ``interior`` the tolerance is 0.

    ``precision`` "highp" or "mediump" (``run-bench shader --precision``):
    ``tolerance``'s bound for that arithmetic, ``exponent`` the scene's
    largest power (``power_exponent``).
    """
    return tolerance(reference, interior, INTERPOLATION_SHIFT, precision, exponent)
