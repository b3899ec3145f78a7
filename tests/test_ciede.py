"""bench.compare.ciede, the testbench's Dr.Jit CIEDE2000 and Lab conversion, against colour-science, its oracle.

Tolerance.  Both sides compute in float64 with the same conventions and the same order of operations; what differs
is the rounding of the square roots of sums of squares (colour-science's hypot), the transcendentals (Dr.Jit's
atan2 within 5 ulps of glibc's, sin, cos and exp within 2, measured) and x^7 (repeated products against pow).  Those
errors are relative to the chroma and hue angles, and they enter dE00 through differences such as dC' = C'_2 - C'_1
and dh': so they are a few ulps of the chroma (at most a few hundred, an ulp 6e-14) whatever the size of dE00.  The
bound is ``TOLERANCE`` x max(dE00, 1): 1e-12 relative above 1, 1e-12 absolute below.  Measured on the cases below:
at most 3.4e-13 absolute (7.7e-15 relative) on random pairs over L in [0, 100], |a|, |b| < 200, 1.5e-13 absolute
on close pairs (dE00 down to 1e-6), 8e-15 on Sharma et al.'s table; half the values equal bit for bit.  The Lab
conversion agrees to 2.3e-13 on L up to 150 (an ulp of 100 is 1.4e-14: a few ulps through the matrix product and
the cube roots).
"""

from __future__ import annotations

import itertools
import math
import warnings

import drjit as dr
import numpy as np
import pytest

import bench  # noqa: F401  (selects the Dr.Jit variant)
from bench.base.terms import Estimate
from bench.compare.ciede import delta_e_2000, lab
from bench.compare.comparison import compare_term, reference
from bench.compare.metrics import PIXEL_METRICS, REPLICAS, ciede2000, replica_means

TOLERANCE = 1e-12  # x max(dE00, 1) (module docstring)

# Sharma, Wu and Dalal (2005), Table 1: the 34 published test pairs, L1 a1 b1 L2 a2 b2 and dE00 to 4 decimals.
SHARMA_2005 = np.array([
    [50.0000, 2.6772, -79.7751, 50.0000, 0.0000, -82.7485, 2.0425],
    [50.0000, 3.1571, -77.2803, 50.0000, 0.0000, -82.7485, 2.8615],
    [50.0000, 2.8361, -74.0200, 50.0000, 0.0000, -82.7485, 3.4412],
    [50.0000, -1.3802, -84.2814, 50.0000, 0.0000, -82.7485, 1.0000],
    [50.0000, -1.1848, -84.8006, 50.0000, 0.0000, -82.7485, 1.0000],
    [50.0000, -0.9009, -85.5211, 50.0000, 0.0000, -82.7485, 1.0000],
    [50.0000, 0.0000, 0.0000, 50.0000, -1.0000, 2.0000, 2.3669],
    [50.0000, -1.0000, 2.0000, 50.0000, 0.0000, 0.0000, 2.3669],
    [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0009, 7.1792],
    [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0010, 7.1792],
    [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0011, 7.2195],
    [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0012, 7.2195],
    [50.0000, -0.0010, 2.4900, 50.0000, 0.0009, -2.4900, 4.8045],
    [50.0000, -0.0010, 2.4900, 50.0000, 0.0010, -2.4900, 4.8045],
    [50.0000, -0.0010, 2.4900, 50.0000, 0.0011, -2.4900, 4.7461],
    [50.0000, 2.5000, 0.0000, 50.0000, 0.0000, -2.5000, 4.3065],
    [50.0000, 2.5000, 0.0000, 73.0000, 25.0000, -18.0000, 27.1492],
    [50.0000, 2.5000, 0.0000, 61.0000, -5.0000, 29.0000, 22.8977],
    [50.0000, 2.5000, 0.0000, 56.0000, -27.0000, -3.0000, 31.9030],
    [50.0000, 2.5000, 0.0000, 58.0000, 24.0000, 15.0000, 19.4535],
    [50.0000, 2.5000, 0.0000, 50.0000, 3.1736, 0.5854, 1.0000],
    [50.0000, 2.5000, 0.0000, 50.0000, 3.2972, 0.0000, 1.0000],
    [50.0000, 2.5000, 0.0000, 50.0000, 1.8634, 0.5757, 1.0000],
    [50.0000, 2.5000, 0.0000, 50.0000, 3.2592, 0.3350, 1.0000],
    [60.2574, -34.0099, 36.2677, 60.4626, -34.1751, 39.4387, 1.2644],
    [63.0109, -31.0961, -5.8663, 62.8187, -29.7946, -4.0864, 1.2630],
    [61.2901, 3.7196, -5.3901, 61.4292, 2.2480, -4.9620, 1.8731],
    [35.0831, -44.1164, 3.7933, 35.0232, -40.0716, 1.5901, 1.8645],
    [22.7233, 20.0904, -46.6940, 23.0331, 14.9730, -42.5619, 2.0373],
    [36.4612, 47.8580, 18.3852, 36.2715, 50.5065, 21.2231, 1.4146],
    [90.8027, -2.0831, 1.4410, 91.1528, -1.6435, 0.0447, 1.4441],
    [90.9257, -0.5406, -0.9208, 88.6381, -0.8985, -0.7239, 1.5381],
    [6.7747, -0.2908, -2.4247, 5.8714, -0.0985, -2.2286, 0.6377],
    [2.0776, 0.0795, -1.1350, 0.9033, -0.0636, -0.5514, 0.9082],
])  # fmt: skip


def _colour():
    with warnings.catch_warnings():  # colour-science warns about optional plotting packages
        warnings.simplefilter("ignore")
        import colour
    return colour


def oracle(lab_1: np.ndarray, lab_2: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):  # NaN for non-finite inputs, with warnings
        return np.asarray(_colour().delta_E(lab_1, lab_2, method="CIE 2000"), dtype=np.float64).reshape(-1)


def assert_agrees(lab_1: np.ndarray, lab_2: np.ndarray) -> np.ndarray:
    ours, theirs = delta_e_2000(lab_1, lab_2), oracle(lab_1, lab_2)
    bound = TOLERANCE * np.maximum(theirs, 1.0)
    assert np.all(np.abs(ours - theirs) <= bound), float(np.max(np.abs(ours - theirs) / bound))
    return ours


def random_lab(rng: np.random.Generator, n: int, spread: float = 100.0) -> np.ndarray:
    return np.column_stack([rng.uniform(0, 100, n), rng.uniform(-spread, spread, n), rng.uniform(-spread, spread, n)])


def test_sharma_wu_dalal_table_1():
    lab_1, lab_2, expected = SHARMA_2005[:, :3], SHARMA_2005[:, 3:6], SHARMA_2005[:, 6]
    assert len(expected) == 34
    np.testing.assert_allclose(delta_e_2000(lab_1, lab_2), expected, rtol=0, atol=1e-4)
    np.testing.assert_allclose(delta_e_2000(lab_2, lab_1), expected, rtol=0, atol=1e-4)  # dE00 is symmetric
    assert_agrees(lab_1, lab_2)


def test_agrees_with_colour_science_on_random_pairs():
    rng = np.random.default_rng(0)
    n = 50_000
    wide = random_lab(rng, n, 200.0)  # negative a and b, every hue, chroma up to 280
    assert_agrees(wide, random_lab(rng, n, 200.0))
    close = wide + rng.normal(0, 1, (n, 3)) * 10.0 ** rng.uniform(-6, 1, (n, 1))  # dE00 from 1e-6 to 10
    assert_agrees(wide, close)
    identical = assert_agrees(wide, wide)
    assert np.all(identical == 0)


def test_zero_chroma_on_one_or_both_sides():
    rng = np.random.default_rng(1)
    coloured = random_lab(rng, 4000)
    grey = coloured * [1.0, 0.0, 0.0]
    negative_zero = coloured * [1.0, -0.0, -0.0]
    for lab_1, lab_2 in ((grey, coloured), (coloured, grey), (grey, grey[::-1]), (negative_zero, coloured),
                         (negative_zero, grey[::-1])):  # fmt: skip
        assert_agrees(lab_1, lab_2)
    one_axis = coloured.copy()  # a' = 0 or b = 0 alone: a hue of 90, 180, 270 or 0 degrees
    one_axis[:2000, 1] = 0.0
    one_axis[2000:, 2] = 0.0
    assert_agrees(one_axis, coloured)
    assert_agrees(one_axis, one_axis[::-1])


def test_hue_differences_near_180_degrees():
    """Either side of the discontinuity at |dh'| = 180 (and of the mean hue's rule there), 1e-9 degrees off it."""
    rng = np.random.default_rng(2)
    n = 10_000
    lab_1 = random_lab(rng, n)
    chroma, hue = np.hypot(lab_1[:, 1], lab_1[:, 2]), np.arctan2(lab_1[:, 2], lab_1[:, 1])
    for offset in (-1e-6, -1e-9, 1e-9, 1e-6):
        turned = hue + np.deg2rad(180.0 + offset)
        lab_2 = np.column_stack([lab_1[:, 0] + rng.normal(0, 2, n), chroma * np.cos(turned), chroma * np.sin(turned)])
        assert_agrees(lab_1, lab_2)


def test_exactly_opposite_colours_take_exact_arithmetics_side_of_the_jump():
    """(a_2, b_2) = -(a_1, b_1): |dh'| = 180 exactly, inside the formula's "<= 180", which colour-science's rounding
    of the hue angles gives for most of them: the value is the limit from inside (1e-10 degrees less turn)."""
    rng = np.random.default_rng(3)
    n = 2000
    lab_1 = random_lab(rng, n)
    lab_1[:10, 2] = 0.0  # hues of 0 and 180 degrees
    lab_2 = np.column_stack([lab_1[:, 0] + rng.normal(0, 2, n), -lab_1[:, 1], -lab_1[:, 2]])
    ours, theirs = delta_e_2000(lab_1, lab_2), oracle(lab_1, lab_2)
    upper = (lab_1[:, 2] > 0) | ((lab_1[:, 2] == 0) & (lab_1[:, 1] > 0))  # h'_1 < 180: dh' = +180
    chroma, hue = np.hypot(lab_2[:, 1], lab_2[:, 2]), np.arctan2(lab_2[:, 2], lab_2[:, 1])
    turned = hue + np.deg2rad(np.where(upper, -1e-10, 1e-10))
    inside = oracle(lab_1, np.column_stack([lab_2[:, 0], chroma * np.cos(turned), chroma * np.sin(turned)]))
    np.testing.assert_allclose(ours, inside, rtol=1e-9)  # 1e-10 degrees moves dE00 by less
    agree = np.abs(ours - theirs) <= TOLERANCE * np.maximum(theirs, 1.0)
    assert 0.8 < agree.mean() < 1.0  # colour-science's rounding takes the outside for some: a real jump
    np.testing.assert_array_equal(ours, delta_e_2000(lab_2, lab_1))  # symmetric there too


def test_non_finite_values_give_nan_as_colour_science_does():
    base = np.array([50.0, 10.0, -20.0, 60.0, -5.0, 30.0])
    rows = []
    for positions in [*itertools.combinations(range(6), 1), *itertools.combinations(range(6), 2)]:
        for values in itertools.product([math.nan, math.inf, -math.inf], repeat=len(positions)):
            row = base.copy()
            row[list(positions)] = values
            rows.append(row)
    rows = np.array([base, *rows, base])  # finite pixels around them stay finite
    ours, theirs = delta_e_2000(rows[:, :3], rows[:, 3:]), oracle(rows[:, :3], rows[:, 3:])
    assert np.all(np.isnan(theirs[1:-1])) and np.all(np.isnan(ours[1:-1]))
    np.testing.assert_allclose(ours[[0, -1]], theirs[[0, -1]], rtol=TOLERANCE)


def test_shapes():
    assert delta_e_2000(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)
    assert lab(np.zeros((0, 3))).shape == (0, 3)
    one = delta_e_2000([[50.0, 2.6772, -79.7751]], [[50.0, 0.0, -82.7485]])
    assert one.shape == (1,) and one[0] == pytest.approx(2.0425, abs=1e-4)
    assert lab([[0.2, 0.3, 0.4]]).shape == (1, 3)
    for a, b in ((np.zeros(3), np.zeros(3)), (np.zeros((4, 4)), np.zeros((4, 4))), (np.zeros((4, 3)), np.zeros((5, 3))),
                 (np.zeros((2, 4, 3)), np.zeros((2, 4, 3)))):  # fmt: skip
        with pytest.raises(ValueError, match="delta_e_2000"):
            delta_e_2000(a, b)
    with pytest.raises(ValueError, match="lab"):
        lab(np.zeros((4, 4)))


def test_one_kernel_for_every_size():
    """The size is no literal: pixel counts that change between calls reuse the compiled kernels."""
    rng = np.random.default_rng(4)
    before = dr.flag(dr.JitFlag.KernelHistory)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        hashes = []
        for n in (2, 97, 4321):
            dr.kernel_history()  # clears it
            lab_1 = random_lab(rng, n)
            delta_e_2000(lab_1, random_lab(rng, n))
            lab(rng.random((n, 3)))
            hashes.append([k["hash"] for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT])
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, before)
    assert len(hashes[0]) == 2 and hashes[0] == hashes[1] == hashes[2]


def test_lab_agrees_with_colour_science():
    colour = _colour()
    rng = np.random.default_rng(5)
    rgb = rng.random((20_000, 3)) ** 3 * rng.choice([1e-4, 1.0, 3.0], (20_000, 1))  # dark, in range and HDR
    rgb[:100] = 0.0
    rgb[100:200] = rgb[100:200, :1]  # greys
    expected = colour.XYZ_to_Lab(colour.RGB_to_XYZ(rgb, "sRGB"), colour.RGB_COLOURSPACES["sRGB"].whitepoint)
    np.testing.assert_allclose(lab(rgb), expected, rtol=0, atol=1e-12)
    assert np.all(lab(rgb[:100]) == 0.0)  # black is L = a = b = 0 exactly, as colour-science's
    nan = lab(np.array([[math.nan, 0.5, 0.5], [math.inf, 0.5, 0.5]]))
    assert np.all(np.isnan(nan[:, 1]))  # a is NaN for both, as colour-science's


def test_ciede2000_metric_agrees_with_colour_science_end_to_end():
    colour = _colour()
    rng = np.random.default_rng(6)
    r = rng.random((30_000, 3)) ** 2 * 2.0
    t = np.clip(r * rng.normal(1.0, 0.2, r.shape), 0, None)
    y = r @ [0.2126, 0.7152, 0.0722]
    scale = float(np.percentile(y, 99))
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    labs = [colour.XYZ_to_Lab(colour.RGB_to_XYZ(x / scale, "sRGB"), srgb.whitepoint) for x in (t, r)]
    expected = oracle(*labs)
    ours = ciede2000(t, r)
    assert np.all(np.abs(ours - expected) <= 10 * TOLERANCE * np.maximum(expected, 1.0))  # Lab's few ulps too


# ---------------------------------------------------------------------------
# The parametric bootstrap: every replica at once (replica_means) against one replica at a time

BOOTSTRAPPED = [name for name in PIXEL_METRICS if not name.startswith("ciede2000")]


def test_the_stacked_replicas_are_the_old_draws():
    """``reference`` draws (REPLICAS, P, 3) at once: the same numbers as REPLICAS draws of (P, 3) in turn."""
    rng = np.random.default_rng(7)
    mean, se = rng.random((20, 30, 3)), 0.1 * rng.random((20, 30, 3))
    mask = rng.random((20, 30)) < 0.7
    ref = reference(Estimate(mean, se), mask, seed=11)
    draws = np.random.default_rng(11)
    r, s = mean[mask], se[mask]
    assert np.array_equal(ref.replicas, np.stack([r + s * draws.standard_normal(r.shape) for _ in range(REPLICAS)]))
    assert reference(Estimate(mean, 0 * se), mask).replicas.shape == (0, *r.shape)


@pytest.mark.parametrize("pixels", [1, 1000, 5000])  # one block, and several with a partial last one
def test_replica_means_give_each_replicas_metric(pixels):
    """Each replica's value is a mean summed in another order (blocks of pixels): the same to 1e-13 relative
    (each order is good to about 1e-15 on these sums of a few thousand terms; bias_percent's difference of two
    means loses the ratio mean / difference, about 10 here)."""
    rng = np.random.default_rng(8)
    r = rng.uniform(0.0, 1.5, (pixels, 3))
    t = r * 1.1 + 0.01
    replicas = r + 0.05 * rng.standard_normal((REPLICAS, pixels, 3))
    for name in BOOTSTRAPPED:
        fn = PIXEL_METRICS[name]
        one_by_one = np.array([fn(t, rr) for rr in replicas])
        np.testing.assert_allclose(fn(t, replicas, mean=replica_means), one_by_one, rtol=1e-13, err_msg=name)


def test_replica_means_keep_the_special_values():
    t = np.full((10, 3), 0.5)
    replicas = np.stack([np.full((10, 3), 0.5), np.zeros((10, 3)), np.full((10, 3), 2.0)])  # equal, black, bright
    for name in BOOTSTRAPPED:
        fn = PIXEL_METRICS[name]
        np.testing.assert_array_equal(fn(t, replicas, mean=replica_means), [fn(t, rr) for rr in replicas], name)


def test_compare_terms_stderrs_are_the_spread_of_each_replicas_metric():
    """compare_term's standard errors against np.std of the metrics replica by replica: the replicas' values agree
    to about 1e-15 relative, their spread is about 1e-2 of them, so the spreads agree to 1e-12 relative."""
    rng = np.random.default_rng(9)
    h, w = 48, 40
    mean = rng.uniform(0.05, 1.2, (h, w, 3))
    se = 0.02 * mean + 0.005
    gl = mean * [1.2, 1.0, 0.9] + 0.01
    mask = rng.random((h, w)) < 0.8
    phys = Estimate(mean, se)
    out = compare_term(gl, phys, mask, seed=3, flip=False)
    ref = reference(phys, mask, seed=3)
    for name in BOOTSTRAPPED:
        spread = np.std([PIXEL_METRICS[name](gl[mask], rr) for rr in ref.replicas], ddof=1)
        assert out.metrics[name]["stderr"] == pytest.approx(spread, rel=1e-12), name
        assert out.metrics[name]["value"] == PIXEL_METRICS[name](gl[mask], ref.r), name  # the value, bit for bit


def test_the_srgb_constants_are_colour_sciences():
    """The matrix and white point ``lab`` uses, bit for bit colour-science's sRGB colourspace (its oracle)."""
    import warnings

    from bench.compare.ciede import D65_XYZ, SRGB_TO_XYZ

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    assert np.array_equal(np.asarray(SRGB_TO_XYZ), srgb.matrix_RGB_to_XYZ)
    assert np.array_equal(np.asarray(D65_XYZ), colour.xyY_to_XYZ(colour.xy_to_xyY(srgb.whitepoint)))
