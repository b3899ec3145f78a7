"""The one pixel check (``bench.opengl.pixel_check``) of run-bench shader, compare-image and the run's OpenGL section.

Figures recomputed by hand on small images; "nothing compared" gives None for every figure over the compared
pixels in all three users.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bench.opengl.pixel_check import ATOL, RTOL, WORST, PixelCheck, same_shape_neighbourhood, tolerance

ROOT = Path(__file__).parent.parent


def test_the_tolerance_is_atol_rtol_and_the_shifted_sample_point():
    k = np.zeros((3, 4, 3))
    k[:, :, 0] = np.arange(4.0)[None, :]  # d/dx = 1 inside, 1/2 at the edge columns (edge padding)
    k[:, :, 1] = -2.0
    compared = np.ones((3, 4), dtype=bool)
    compared[0, 0] = False
    tol = tolerance(k, compared, 0.25)
    assert tol[1, 1, 0] == pytest.approx(ATOL + RTOL * 1.0 + 0.25 * 1.0)
    assert tol[1, 0, 0] == pytest.approx(ATOL + 0.25 * 0.5)
    assert tol[1, 1, 1] == pytest.approx(ATOL + RTOL * 2.0)
    assert (tol[0, 0] == 0).all()


def test_same_shape_neighbourhood_is_the_3x3_erosion():
    shape = np.full((6, 7), -1)
    shape[1:5, 1:6] = 0
    shape[2, 4] = 1
    got = same_shape_neighbourhood(shape)
    want = np.zeros((6, 7), dtype=bool)
    want[2:4, 2:5] = True
    want[1:4, 3:6] = False  # the pixel of shape 1 and every neighbour of it
    assert (got == want).all()


def test_figures_by_hand():
    ref = np.full((4, 5, 3), 0.5)
    test = ref.copy()
    test[1, 1] += [0.1, 0.0, 0.0]  # outside
    test[2, 3] += [0.0, -0.05, 0.0]  # outside, half as far
    test[2, 2, 2] = np.nan  # not a number: outside, furthest
    compared = np.zeros((4, 5), dtype=bool)
    compared[1:3, 1:4] = True
    check = PixelCheck.against_tolerance(test, ref, compared, np.full(ref.shape, 0.01))
    f = check.figures({"test": test})
    assert f.compared_pixels == 6 and f.pixels_outside == 3 and f.non_finite_pixels == 1 and not f.passed
    assert f.within_tolerance == pytest.approx(0.5)
    assert f.max_abs_difference is None and f.rmse is None and f.mean_signed_difference is None  # a NaN among them
    assert [(p.x, p.y) for p in f.worst_pixels] == [(2, 2), (1, 1), (3, 2), (2, 1), (3, 1)][:WORST]
    assert f.worst_pixels[0].times_tolerance is None  # infinitely far
    assert f.worst_pixels[1].times_tolerance == pytest.approx(10.0)
    assert f.as_dict()["worst_pixels"][0]["test"] == [0.5, 0.5, None]
    finite = test.copy()
    finite[2, 2, 2] = 0.5
    g = PixelCheck.against_tolerance(finite, ref, compared, np.full(ref.shape, 0.01)).figures({})
    d = (finite - ref)[compared]
    assert g.max_abs_difference == pytest.approx(0.1)
    assert g.rmse == pytest.approx(np.sqrt(np.mean(d**2)))
    assert g.mean_signed_difference == pytest.approx(d.mean())


def test_nothing_compared_gives_none_not_a_share():
    ref = np.ones((3, 3, 3))
    f = PixelCheck.against_tolerance(ref, ref, np.zeros((3, 3), dtype=bool), np.zeros(ref.shape)).figures({})
    assert f.compared_pixels == 0 and f.pixels_outside == 0 and f.worst_pixels == ()
    assert f.within_tolerance is None and f.max_abs_difference is None and f.rmse is None


def test_the_interval_check_puts_the_kernel_within_low_and_high():
    ref = np.full((1, 3, 3), 0.5)
    low, high = ref - 0.1, ref + 0.1
    low[0, 1, 0] = 0.55  # the kernel lies below the interval
    test = np.full(ref.shape, 0.5)
    test[0, 2, 1] = np.inf
    check = PixelCheck.within_interval(test, ref, np.ones((1, 3), dtype=bool), low, high)
    assert check.outside.tolist() == [[False, True, True]]
    assert check.times_tolerance[0, 0, 0] == pytest.approx(0.0)
    assert check.times_tolerance[0, 1, 0] == pytest.approx(3.0)  # 0.075 from the middle of [0.55, 0.6]


@pytest.fixture
def in_project(monkeypatch):
    monkeypatch.chdir(ROOT)


def test_the_shader_check_with_nothing_compared_says_so(in_project, tmp_path, capsys):
    from bench.tools.shader import main

    out = tmp_path / "out"
    argv = [str(ROOT / "examples/shaders/gl21-blinn.frag"), "point-sphere", "--resolution", "2x2"]
    assert main([*argv, "--physical", "0", "--out", str(out)]) == 0
    numbers = json.loads((out / "results.json").read_text())["scenes"]["point-sphere"]
    assert numbers["interior_pixels"] == 0 and numbers["pixels_outside"] == 0
    assert numbers["within_tolerance"] is None and numbers["max_abs_difference"] is None and numbers["rmse"] is None
    assert "within tolerance</th><td>n/a (0 outside)" in (out / "index.html").read_text()
    assert "within    n/a" in capsys.readouterr().out


def test_the_opengl_section_with_nothing_compared_says_so():
    from bench.gl import render_gbuffer, shade_image
    from bench.opengl.mesa import mesa_available
    from bench.opengl.opengl_check import check_against_mesa
    from bench.scene import load_scene, with_overrides
    from bench.scene.mitsuba import scene_meshes

    assert mesa_available(), "OSMesa is missing: run make setup (it installs libosmesa6)"
    scene = with_overrides(load_scene(ROOT / "scenes/point-sphere.toml"), resolution=(2, 2))
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    summary, image = check_against_mesa(scene, meshes, gb, shade_image(scene, gb, meshes=meshes)["total"])
    assert summary["compared"] and image is not None
    assert summary["interior_pixels"] == 0
    assert summary["within_tolerance"] is None and summary["max_abs_difference"] is None and summary["passed"] is None


# --------------------------------------------------------------------------------------------
# --precision highp | mediump: the bound, its derivation, the bias test and the verdict
# --------------------------------------------------------------------------------------------


def test_the_highp_and_mediump_bounds_are_the_docstrings_formula():
    from bench.opengl.pixel_check import SNAP_SHIFT, ULP

    assert SNAP_SHIFT == 1 / 32 and ULP == {"highp": 2.0**-23, "mediump": 2.0**-10}
    k = np.zeros((3, 4, 3))
    k[:, :, 0] = np.arange(4.0)[None, :]  # |dk/dx| + |dk/dy| = 1 inside
    compared = np.ones((3, 4), dtype=bool)
    for precision, u in (("highp", 2.0**-23), ("mediump", 2.0**-10)):
        for e in (0.0, 32.0, 136.0):
            tol = tolerance(k, compared, 1e-4, precision, e)  # a renderer's own shift below 1/32: 1/32
            rtol = max(2e-5, 21 * u) + ((24 + 5 * np.log(2) + 2) * e + 3) * u
            assert tol[1, 1, 0] == pytest.approx(max(1e-5, 12 * u) + rtol * 1.0 + 1 / 32)
            assert tol[1, 1, 1] == pytest.approx(max(1e-5, 12 * u))
    assert tolerance(k, compared, 0.25, "highp")[1, 1, 1] == pytest.approx(ATOL)  # a wider own shift is kept
    assert tolerance(k, compared, 0.25, "highp")[1, 1, 0] > ATOL + 0.25
    # float32 is today's bound: the exponent does not enter
    assert (tolerance(k, compared, 0.25, "float32", 128.0) == tolerance(k, compared, 0.25)).all()


def test_each_precision_bounds_at_least_what_the_narrower_one_does():
    rng = np.random.default_rng(1)
    k = rng.uniform(0.0, 2.0, (16, 16, 3))
    compared = np.ones((16, 16), dtype=bool)
    t32, th, tm = (tolerance(k, compared, 1 / 128, p, 32.0) for p in ("float32", "highp", "mediump"))
    assert (th >= t32).all() and (tm >= th).all() and (tm > th).any()


def test_an_unknown_precision_is_refused():
    with pytest.raises(ValueError, match="precision: expected one of float32, highp, mediump"):
        tolerance(np.zeros((2, 2, 3)), np.ones((2, 2), bool), 0.0, "lowp")


def test_the_cosine_budget_holds_for_normalize_and_dot_at_the_rules_worst():
    """n . VP and n . h with each inversesqrt 2 ULP off (either way) and float32 rounding: within 12 ULP."""
    from bench.opengl.pixel_check import COSINE_ULPS

    u = 2.0**-23
    rng = np.random.default_rng(7)
    n_raw = rng.normal(size=(20000, 3)).astype(np.float32) * np.float32(0.9)  # an interpolated, unnormalised normal
    to_light = rng.normal(size=(20000, 3)).astype(np.float32) * np.float32(3.0)
    exact_n = n_raw / np.linalg.norm(n_raw.astype(np.float64), axis=1, keepdims=True)
    exact_l = to_light / np.linalg.norm(to_light.astype(np.float64), axis=1, keepdims=True)
    exact_h = exact_l + [0.0, 0.0, 1.0]
    exact_h /= np.linalg.norm(exact_h, axis=1, keepdims=True)
    for sign in (-1.0, 1.0):

        def normalize(v, sign=sign):
            inv = (1.0 / np.sqrt(np.sum(v.astype(np.float64) ** 2, axis=1, keepdims=True))) * (1 + sign * 2 * u)
            return (v * inv.astype(np.float32)).astype(np.float32)

        n, light = normalize(n_raw), normalize(to_light)
        h = normalize((light + np.float32([0, 0, 1])).astype(np.float32))
        for got, want in ((np.sum(n * light, axis=1), np.sum(exact_n * exact_l, axis=1)),
                          (np.sum(n * h, axis=1), np.sum(exact_n * exact_h, axis=1))):  # fmt: skip
            keep = np.abs(np.sum(exact_l * [0, 0, 1], axis=1)) < 0.9  # h well defined: VP not opposite the eye
            assert np.abs(got.astype(np.float64) - want)[keep].max() <= COSINE_ULPS * u


def test_the_power_bound_holds_at_the_rules_worst():
    """pow(x, e) = exp2(e log2 x), x within 12 ULP, log2 within 2^-21, the product rounded, exp2 within
    (3 + 2 |y|) ULP, every error at its extreme either way: within (29.5 e + 3) ULP of x^e on [0.5, 1]."""
    from bench.opengl.pixel_check import POWER_ULPS, POWER_ULPS_PER_EXPONENT

    u = 2.0**-23
    x = np.linspace(0.5, 1.0, 2001)
    for e in (1.0, 8.0, 32.0, 128.0):
        worst = 0.0
        for sx in (-1, 1):
            for sl in (-1, 1):
                for sp in (-1, 1):
                    for se in (-1, 1):
                        xs = np.minimum(x + sx * 12 * u, 1.0)  # a cosine is at most 1
                        y = e * (np.log2(xs) + sl * 2.0**-21)
                        y = y * (1 + sp * u / 2)
                        got = np.exp2(y) * (1 + se * (3 + 2 * np.abs(y)) * u)
                        worst = max(worst, float(np.max(np.abs(got / x**e - 1))))
        bound = (POWER_ULPS_PER_EXPONENT * e + POWER_ULPS) * u
        assert worst <= bound and worst > 0.5 * bound, (e, worst, bound)  # holds, and is not loose by much


def test_the_bias_test_by_hand_and_on_correlated_noise():
    from bench.compare.stats import BIAS_TILE, mean_bias_test

    # two tiles: pixel means 1 and 3 (one pixel each), overall mean 2: se^2 = 2/1 (1 + 1) / 4 = 1
    d = np.zeros((1, 2 * BIAS_TILE, 3))
    d[0, 0], d[0, BIAS_TILE] = 1.0, 3.0
    m = np.zeros((1, 2 * BIAS_TILE), bool)
    m[0, 0] = m[0, BIAS_TILE] = True
    b = mean_bias_test(d, m, floor=0.0)
    assert (b.mean, b.stderr, b.z) == pytest.approx((2.0, 1.0, 2.0)) and b.passed  # z = 2 < 2.576
    rng = np.random.default_rng(3)
    blocks = rng.normal(0.0, 1e-3, (8, 8, 1))  # errors shared by 8 x 8 pixel blocks (a snapped vertex's triangles)
    noise = np.kron(blocks, np.ones((8, 8, 3))) + rng.normal(0.0, 1e-4, (64, 64, 3))
    everywhere = np.ones((64, 64), bool)
    assert mean_bias_test(noise, everywhere, floor=0.0).passed
    shifted = mean_bias_test(noise + 1e-3, everywhere, floor=1e-4)
    assert not shifted.passed and shifted.z > 3
    assert mean_bias_test(noise + 1e-3, everywhere, floor=2e-3).passed  # within what exact arithmetic may leave
    assert not mean_bias_test(np.full((4, 4, 3), np.nan), np.ones((4, 4), bool), floor=1.0).passed


def test_the_verdict_suggests_highp_only_for_an_unbiased_difference():
    from bench.compare.precision import judge

    rng = np.random.default_rng(5)
    ref = np.full((64, 64, 3), 0.5)
    compared = np.ones((64, 64), bool)
    noisy = ref + rng.normal(0.0, 2e-5, ref.shape)  # beyond float32's 2e-5 at places, unbiased, within highp's

    def check_at(image):
        return lambda p: PixelCheck.against_tolerance(image, ref, compared, tolerance(ref, compared, 0.0, p, 32.0))

    floor = float(tolerance(ref, compared, 0.0).mean())
    v = judge(check_at(noisy), "float32", noisy - ref, compared, floor)
    assert not v.passed and v.suggestion == "highp" and "--precision highp" in v.hint()
    assert judge(check_at(noisy), "highp", noisy - ref, compared, floor).passed
    biased = ref + 4e-5 + rng.normal(0.0, 5e-6, ref.shape)  # within the highp bound per pixel, one way everywhere
    v = judge(check_at(biased), "highp", biased - ref, compared, floor)
    assert v.pixels_passed and not v.passed and v.suggestion is None and "a term left out" in v.hint()
    assert not judge(check_at(biased), "float32", biased - ref, compared, floor).suggestion
