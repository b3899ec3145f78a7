"""CIEDE2000 colour differences in Dr.Jit (float64), pixel by pixel, and the CIE Lab colours they compare.

``lab``: linear sRGB to CIE Lab (D65) as colour-science's ``XYZ_to_Lab(RGB_to_XYZ(rgb, "sRGB"))``:
XYZ = M rgb with its sRGB matrix M; f(x) = x^(1/3) for x > (24/116)^3, else (841/108) x + 16/116 (CIE 1976),
of X / X_n, Y / Y_n and Z / Z_n for its D65 white point; L = 116 f_Y - 16, a = 500 (f_X - f_Y),
b = 200 (f_Y - f_Z).  Linear sRGB in [0, 1] gives L in [0, 100]; brighter colours give L > 100, taken as they are.

``delta_e_2000``: CIEDE2000 as Sharma, Wu and Dalal state it ("The CIEDE2000 color-difference formula:
implementation notes, supplementary test data, and mathematical observations", Color Res. Appl. 30(1), 2005,
eqs. 1 to 17), with k_L = k_C = k_H = 1 and angles in degrees, for two colours (L_i, a_i, b_i), i = 1, 2:

* C_i = sqrt(a_i^2 + b_i^2), C = (C_1 + C_2) / 2;
* G = 0.5 (1 - sqrt(C^7 / (C^7 + 25^7)));
* a'_i = (1 + G) a_i, C'_i = sqrt(a'_i^2 + b_i^2);
* h'_i = atan2(b_i, a'_i) in [0, 360), and 0 where a'_i = b_i = 0;
* dL' = L_2 - L_1, dC' = C'_2 - C'_1;
* dh' = h'_2 - h'_1, less 360 where that is above 180, plus 360 where below -180; 0 where C'_1 C'_2 = 0;
* dH' = 2 sqrt(C'_1 C'_2) sin(dh' / 2);
* L' = (L_1 + L_2) / 2, C' = (C'_1 + C'_2) / 2;
* h' = (h'_1 + h'_2) / 2 where |h'_1 - h'_2| <= 180, else (h'_1 + h'_2 + 360) / 2 where h'_1 + h'_2 < 360
  and (h'_1 + h'_2 - 360) / 2 where not; h'_1 + h'_2 where C'_1 C'_2 = 0;
* T = 1 - 0.17 cos(h' - 30) + 0.24 cos(2 h') + 0.32 cos(3 h' + 6) - 0.20 cos(4 h' - 63);
* d_theta = 30 exp(-((h' - 275) / 25)^2), R_C = 2 sqrt(C'^7 / (C'^7 + 25^7));
* S_L = 1 + 0.015 (L' - 50)^2 / sqrt(20 + (L' - 50)^2), S_C = 1 + 0.045 C', S_H = 1 + 0.015 C' T;
* R_T = -sin(2 d_theta) R_C;
* dE00 = sqrt((dL' / S_L)^2 + (dC' / S_C)^2 + (dH' / S_H)^2 + R_T (dC' / S_C) (dH' / S_H)).

Units and ranges: Lab on the reference scale (colour-science's "domain 100": L in [0, 100] for surface colours,
a and b of either sign, of order 100); dE00 >= 0 on the same scale (about 1 is just noticeable).  Valid for
finite Lab with |a|, |b| < 1e40 (C^7 stays finite) whose nonzero a and b exceed 1e-150 in magnitude (their
squares stay normal; colour-science's hypot has no such floor).  The conventions are colour-science 0.4's
``delta_E_CIE2000``: its hue angle and mean hue rules, its zero-chroma cases and its order of operations, so
the two agree to the rounding of the square roots and transcendentals, a few ulps (tests/test_ciede.py).
dE00 jumps where |h'_1 - h'_2| = 180: exactly opposite colours, (a_2, b_2) = -(a_1, b_1), take the side of
exact arithmetic, |dh'| = 180 (colour-science's rounding takes the other for some 8 % of them); other pairs
within a few ulps of the jump may fall on either side in either implementation.  A pixel with a NaN or an
infinity on either side gets NaN, as colour-science gives.  ``lab`` agrees with colour-science to a few ulps.

Each function is one kernel for any number of pixels (the size is no literal), with constant divisors left
opaque: Dr.Jit turns a literal divisor into a reciprocal multiply, which rounds differently.
"""

from __future__ import annotations

import math

import drjit as dr
import numpy as np

import bench

_DEGREES, _RADIANS = 180.0 / math.pi, math.pi / 180.0  # NumPy's degrees() and deg2rad() factors
_POW25_7 = 25.0**7
_MAX_PIXELS = (2**32 - 1) // 3  # gathers index the flat (N x 3) buffers with 32 bits


def _jit():
    """The Dr.Jit array module of the bench's variant (plain, non-AD types: nothing here is differentiated)."""
    return dr.cuda if bench.variant().startswith("cuda") else dr.llvm


# IEC 61966-2-1:1999's linear sRGB to XYZ matrix, as colour-science's sRGB colourspace holds it, and its D65
# white from the chromaticity (0.3127, 0.3290): Y = 1, X = x / y, Z = (1 - x - y) / y.  Constants, so that a run
# does not import colour-science (0.4 s); tests/test_ciede.py holds them equal to colour-science's.
SRGB_TO_XYZ = ((0.4124, 0.3576, 0.1805), (0.2126, 0.7152, 0.0722), (0.0193, 0.1192, 0.9505))
D65_XY = (0.3127, 0.3290)
D65_XYZ = (D65_XY[0] / D65_XY[1], 1.0, (1.0 - D65_XY[0] - D65_XY[1]) / D65_XY[1])


def _srgb() -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
    """The sRGB to XYZ matrix and the D65 white point XYZ, as Python floats."""
    return SRGB_TO_XYZ, D65_XYZ


def _f(x):
    """CIE 1976's f of a tristimulus value over its white's."""
    return dr.select(x > (24 / 116) ** 3, dr.cbrt(x), (841 / 108) * x + 16 / 116)


def lab(rgb: np.ndarray) -> np.ndarray:
    """CIE Lab (D65) (N, 3) float64 of linear sRGB colours (N, 3) (module docstring).

    ValueError if not (N, 3), or for more than ``_MAX_PIXELS`` colours.
    """
    rgb = np.ascontiguousarray(rgb, dtype=np.float64)
    if rgb.ndim != 2 or rgb.shape[-1] != 3:
        raise ValueError(f"lab: expected an (N, 3) array of linear sRGB colours, got shape {rgb.shape}")
    if len(rgb) > _MAX_PIXELS:
        raise ValueError(f"lab: at most {_MAX_PIXELS} colours, got {len(rgb)}")
    if len(rgb) == 0:
        return np.zeros((0, 3))
    t = _jit()
    c = dr.gather(t.Array3f64, t.Float64(rgb.ravel()), dr.arange(t.UInt32, len(rgb)))
    matrix, white = _srgb()
    # divisions by the white point left opaque: a literal divisor becomes a reciprocal multiply
    f_x, f_y, f_z = (
        _f(((m[0] * c[0] + m[1] * c[1]) + m[2] * c[2]) / dr.opaque(t.Float64, w)) for m, w in zip(matrix, white)
    )
    out = t.Array3f64(116.0 * f_y - 16.0, 500.0 * (f_x - f_y), 200.0 * (f_y - f_z))
    return dr.ravel(out).numpy().reshape(-1, 3).copy()


def _pow7(x):
    x2 = x * x
    return x2 * x2 * x2 * x


def _hue(a, b):
    """h' in degrees, [0, 360) as NumPy's ``% 360`` maps atan2's (-180, 180]; 0 for a = b = 0."""
    h = dr.atan2(b, a) * _DEGREES
    return dr.select((a == 0) & (b == 0), 0.0, dr.select(h < 0, h + 360.0, h))


def _delta_e(lab_1, lab_2, twenty_five):
    (l_1, a_1, b_1), (l_2, a_2, b_2) = lab_1, lab_2
    c = (dr.sqrt(a_1 * a_1 + b_1 * b_1) + dr.sqrt(a_2 * a_2 + b_2 * b_2)) / 2.0
    c7 = _pow7(c)
    g = 0.5 * (1.0 - dr.sqrt(c7 / (c7 + _POW25_7)))
    ap_1, ap_2 = (1.0 + g) * a_1, (1.0 + g) * a_2
    cp_1, cp_2 = dr.sqrt(ap_1 * ap_1 + b_1 * b_1), dr.sqrt(ap_2 * ap_2 + b_2 * b_2)
    h_1, h_2 = _hue(ap_1, b_1), _hue(ap_2, b_2)

    dl, dc = l_2 - l_1, cp_2 - cp_1
    cc = cp_1 * cp_2
    achromatic = cc == 0  # either colour has no hue
    # Opposite hues, |dh'| = 180, lie on the formula's jump, where the atan2s' rounding would pick the side:
    # exactly opposite colours take exact arithmetic's, the "<= 180" one (Sharma et al.'s pairs 10 and 14).
    opposite = (a_2 == -a_1) & (b_2 == -b_1)
    dh = h_2 - h_1
    wrapped = dr.select(dr.abs(dh) <= 180.0, dh, dr.select(dh > 180.0, dh - 360.0, dh + 360.0))
    wrapped = dr.select(opposite, dr.select(h_1 < 180.0, 180.0, -180.0), wrapped)
    dh = dr.select(achromatic, 0.0, wrapped)
    d_big_h = 2.0 * dr.sqrt(cc) * dr.sin(dh / 2.0 * _RADIANS)

    l_mean, c_mean = (l_1 + l_2) / 2.0, (cp_1 + cp_2) / 2.0
    h_sum = h_1 + h_2
    around = dr.select(h_sum < 360.0, h_sum + 360.0, h_sum - 360.0)  # the mean hue across 0
    inside = (dr.abs(h_1 - h_2) <= 180.0) | opposite
    h_mean = dr.select(achromatic, h_sum, dr.select(inside, h_sum, around) / 2.0)
    t = (
        1.0
        - 0.17 * dr.cos((h_mean - 30.0) * _RADIANS)
        + 0.24 * dr.cos((2.0 * h_mean) * _RADIANS)
        + 0.32 * dr.cos((3.0 * h_mean + 6.0) * _RADIANS)
        - 0.20 * dr.cos((4.0 * h_mean - 63.0) * _RADIANS)
    )
    x = (h_mean - 275.0) / twenty_five
    d_theta = 30.0 * dr.exp(-(x * x))
    c7 = _pow7(c_mean)
    r_c = 2.0 * dr.sqrt(c7 / (c7 + _POW25_7))
    l50 = (l_mean - 50.0) * (l_mean - 50.0)
    s_l = 1.0 + (0.015 * l50) / dr.sqrt(20.0 + l50)
    s_c = 1.0 + 0.045 * c_mean
    s_h = 1.0 + 0.015 * c_mean * t
    r_t = -dr.sin((2.0 * d_theta) * _RADIANS) * r_c

    el, ec, eh = dl / s_l, dc / s_c, d_big_h / s_h
    de = dr.sqrt(el * el + ec * ec + eh * eh + r_t * ec * eh)
    finite = dr.isfinite(l_1) & dr.isfinite(a_1) & dr.isfinite(b_1) & dr.isfinite(l_2) & dr.isfinite(a_2)
    return dr.select(finite & dr.isfinite(b_2), de, math.nan)


def delta_e_2000(lab_1: np.ndarray, lab_2: np.ndarray) -> np.ndarray:
    """CIEDE2000 dE00 (N,) float64 of two (N, 3) arrays of CIE Lab colours (module docstring), pixel by pixel.

    ValueError for arrays that are not (N, 3) or differ in shape, or for more than ``_MAX_PIXELS`` pairs.
    """
    lab_1, lab_2 = (np.ascontiguousarray(x, dtype=np.float64) for x in (lab_1, lab_2))
    if lab_1.ndim != 2 or lab_1.shape[-1] != 3 or lab_1.shape != lab_2.shape:
        raise ValueError(f"delta_e_2000: expected two (N, 3) Lab arrays of one shape, got {lab_1.shape}, {lab_2.shape}")
    if len(lab_1) > _MAX_PIXELS:
        raise ValueError(f"delta_e_2000: at most {_MAX_PIXELS} pairs of colours, got {len(lab_1)}")
    if len(lab_1) == 0:
        return np.zeros(0)
    t = _jit()
    i = dr.arange(t.UInt32, len(lab_1))
    sides = [dr.gather(t.Array3f64, t.Float64(x.ravel()), i) for x in (lab_1, lab_2)]
    de = _delta_e(*sides, dr.opaque(t.Float64, 25.0))
    return np.array(de.numpy(), dtype=np.float64)
