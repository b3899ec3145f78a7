"""The comparison on synthetic images with known answers; z-tests that must say 'significant' or 'within noise'."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.base.terms import Estimate
from bench.compare import (
    PIXEL_METRICS,
    bias_percent,
    ciede2000,
    compare_term,
    flip_map,
    image_error,
    psnr_db,
    relmse,
    rmse,
    smape,
    stats,
)

H, W = 32, 40
MASK = np.ones((H, W), dtype=bool)


def const(value, shape=(H, W, 3)):
    return np.full(shape, value, dtype=np.float64)


def test_metrics_recomputed_from_their_formulas():
    rng = np.random.default_rng(0)
    t = rng.uniform(0, 2, (500, 3))
    r = rng.uniform(0, 2, (500, 3))
    assert rmse(t, r) == pytest.approx(math.sqrt(np.mean((t - r) ** 2)))
    assert relmse(t, r) == pytest.approx(np.mean((t - r) ** 2 / (r**2 + 0.01)))
    assert smape(t, r) == pytest.approx(np.mean(np.abs(t - r) / (np.abs(t) + np.abs(r) + 0.01)))
    assert bias_percent(t, r) == pytest.approx(100 * (t.mean() - r.mean()) / r.mean())
    mse = np.mean((np.clip(t, 0, 1) - np.clip(r, 0, 1)) ** 2)
    assert psnr_db(t, r) == pytest.approx(10 * math.log10(1 / mse))


def test_known_answers_for_constant_images():
    t, r = np.full((10, 3), 0.6), np.full((10, 3), 0.5)
    assert rmse(t, r) == pytest.approx(0.1)
    assert bias_percent(t, r) == pytest.approx(20.0)
    assert psnr_db(t, r) == pytest.approx(20.0)  # MSE 0.01
    assert smape(t, r) == pytest.approx(0.1 / 1.11)
    assert psnr_db(r, r) == math.inf and rmse(r, r) == 0.0


def test_ciede2000_published_reference_pair():
    # Sharma, Wu & Dalal (2005), Table 1, pair 1: Lab (50, 2.6772, -79.7751) vs (50, 0, -82.7485): dE00 = 2.0425.
    import colour

    d = colour.delta_E(np.array([50.0, 2.6772, -79.7751]), np.array([50.0, 0.0, -82.7485]), method="CIE 2000")
    assert float(d) == pytest.approx(2.0425, abs=1e-4)
    grey = np.full((4, 3), 0.18)
    assert np.allclose(ciede2000(grey, grey), 0.0)
    assert np.all(ciede2000(grey * [1.0, 0.5, 0.5], grey) > 5)  # a red cast is clearly visible


def test_flip_is_zero_for_identical_images_and_grows_with_difference():
    rng = np.random.default_rng(1)
    ref = rng.uniform(0.1, 1.0, (H, W, 3)).astype(np.float32)
    assert float(flip_map(ref, ref).mean()) == pytest.approx(0.0, abs=1e-6)
    small = float(flip_map(ref * 1.05, ref).mean())
    large = float(flip_map(ref * 2.0, ref).mean())
    assert 0 < small < large <= 1.0
    with pytest.raises(ValueError, match="finite"):
        flip_map(np.full((4, 4, 3), np.nan, dtype=np.float32), ref[:4, :4])


def test_shape_invariance_and_the_registry():
    rng = np.random.default_rng(2)
    t, r = rng.uniform(0, 1, (H, W, 3)), rng.uniform(0, 1, (H, W, 3))
    for name, fn in PIXEL_METRICS.items():
        assert image_error(t, r, method=name) == pytest.approx(fn(t.reshape(-1, 3), r.reshape(-1, 3))), name
    with pytest.raises(ValueError, match="method"):
        image_error(t, r, method="psnr-hvs")
    with pytest.raises(ValueError, match="images"):
        image_error(t, r[:5])


def test_a_real_difference_is_significant():
    rng = np.random.default_rng(3)
    se = const(0.01)
    ref = Estimate(const(0.5) + se * rng.standard_normal((H, W, 3)), se)
    out = compare_term(const(0.6), ref, MASK)
    assert out.significance["verdict"] == "significant"
    assert out.metrics["bias_percent"]["value"] == pytest.approx(20.0, abs=0.5)
    assert out.metrics["rmse"]["stderr"] > 0
    np.testing.assert_allclose(out.signed, 0.6 - ref.mean, atol=1e-6)


def test_noise_alone_is_within_noise():
    rng = np.random.default_rng(4)
    se = const(0.02)
    truth = const(0.4)
    ref = Estimate(truth + se * rng.standard_normal((H, W, 3)), se)
    out = compare_term(truth, ref, MASK)
    assert out.significance["verdict"] == "within noise", out.significance
    assert out.metrics["rmse"]["value"] == pytest.approx(0.02, rel=0.1)  # the noise floor itself
    assert out.metrics["rmse_noise_floor"] == pytest.approx(0.02)


def test_small_global_bias_needs_the_image_mean_test():
    # 1 % bias under 10 % per-pixel noise: every pixel passes, the image mean does not.
    rng = np.random.default_rng(5)
    big = 256
    se = np.full((big, big, 3), 0.05)
    ref = Estimate(0.5 + se * rng.standard_normal((big, big, 3)), se)
    x, r, s = np.full((big, big, 3), 0.505), ref.mean, ref.stderr
    assert stats.pixel_z_test(x, r, s).passed
    assert not stats.mean_z_test(x, r, s).passed
    out = compare_term(x, ref, np.ones((big, big), dtype=bool))
    assert out.significance["verdict"] == "significant"
    assert out.significance["pixel_test"]["passed"] and not out.significance["mean_test"]["passed"]


def test_the_image_mean_stderr_takes_a_pixels_channels_as_fully_correlated():
    # closed form: the channel-averaged standard error's root-sum-square over the N pixels
    rng = np.random.default_rng(3)
    s = rng.uniform(0.01, 0.2, (7, 9, 3))
    want = math.sqrt(float(np.sum(s.mean(axis=-1) ** 2))) / (7 * 9)
    assert stats.image_mean_stderr(s) == pytest.approx(want, rel=1e-12)
    assert stats.image_mean_stderr(s.reshape(-1, 3)) == pytest.approx(want, rel=1e-12)  # masked pixels: (N, 3)
    # equal channels: independent treatment (3N values) would be sqrt(3) too small
    equal = np.repeat(s[..., :1], 3, axis=-1)
    correlated = stats.image_mean_stderr(equal)
    independent = math.sqrt(float(np.sum(equal**2))) / equal.size
    assert correlated == pytest.approx(math.sqrt(float(np.sum(s[..., 0] ** 2))) / (7 * 9), rel=1e-12)
    assert correlated / independent == pytest.approx(math.sqrt(3), rel=1e-12)
    # one value per pixel (no channels), and no pixels at all
    assert stats.image_mean_stderr(s[..., 0]) == pytest.approx(math.sqrt(float(np.sum(s[..., 0] ** 2))) / 63)
    assert stats.image_mean_stderr(np.zeros((0, 3))) == 0.0
    # the image-mean z-test divides by it
    x, r = const(0.5, (7, 9, 3)), const(0.4, (7, 9, 3))
    assert stats.mean_z_test(x, r, s).stderr == stats.image_mean_stderr(s)


def test_deterministic_terms_are_judged_at_float_precision():
    exact = Estimate(const(0.3), const(0.0))
    assert compare_term(const(0.3) * (1 + 2e-7), exact, MASK).significance["verdict"] == "equal"
    assert compare_term(const(0.3) * 1.001, exact, MASK).significance["verdict"] == "significant"


def test_nan_and_inf_inputs_do_not_pass():
    se = np.full(100, 0.1)
    x = np.full(100, 0.5)
    x[0] = np.nan
    assert stats.pixel_z_test(x, np.full(100, 0.5), se, min_fraction=1.0).passed is False
    x[0] = np.inf
    assert stats.pixel_z_test(x, np.full(100, 0.5), se, min_fraction=1.0).passed is False


def test_sidak_alpha():
    assert stats.sidak_alpha(0.01, 1) == pytest.approx(0.01)
    assert stats.sidak_alpha(0.01, 10_000) == pytest.approx(1 - 0.99 ** (1 / 10_000))


def test_the_noise_corrected_mse_is_unbiased_and_its_error_is_right():
    """E (t - r)^2 = (t - mu)^2 + s^2 for r ~ N(mu, s^2): the raw MSE is inflated by mean s^2, the corrected one
    is not; over 300 noisy references its mean is the true MSE within 4 standard errors of that mean, and its
    stated error bounds its spread (5 x the 4 % relative error of a 300-draw spread allowed)."""
    from bench.compare.uncertainty import noise_corrected_mse

    rng = np.random.default_rng(3)
    mu = rng.uniform(0.2, 0.8, (2000, 3))
    t = mu + 0.05
    s = np.full_like(mu, 0.1)  # noise twice the difference: the raw MSE is 5x the true one
    draws = [noise_corrected_mse(t, mu + s * rng.standard_normal(mu.shape), s) for _ in range(300)]
    values = np.array([d.value for d in draws])
    stated = np.mean([d.stderr for d in draws])
    true = 0.05**2
    assert abs(values.mean() - true) <= 4 * values.std(ddof=1) / np.sqrt(len(values))
    # The stated error is an upper bound: channels are independent here but taken as fully correlated (up to
    # sqrt(3) high), and the plug-in max((t - r)^2 - s^2, 0) for (t - mu)^2 is biased up where noise dominates
    # (here by 18 %).  It must not be low, nor more than those two factors high.
    assert values.std(ddof=1) <= stated * 1.2
    assert values.std(ddof=1) >= stated / np.sqrt(3) / 1.3
    raw = np.mean([rmse(t, mu + s * rng.standard_normal(mu.shape)) ** 2 for _ in range(20)])
    assert raw == pytest.approx(true + 0.1**2, rel=0.02)


def _flip_scene(n: int = 128):
    """A reference with edges and gradients, GL 20 % brighter, 5 % noise, a disc of a mask."""
    yy, xx = np.mgrid[0:n, 0:n] / n
    checks = 1 + 0.5 * (np.sin(40 * xx) * np.sin(30 * yy) > 0)
    ref = np.stack([0.3 + 0.4 * xx, 0.2 + 0.5 * yy, 0.4 + 0.1 * xx * yy], axis=-1) * checks[..., None]
    return ref * 1.2 + 0.03, ref, 0.05 * ref, (xx - 0.5) ** 2 + (yy - 0.5) ** 2 < 0.2


def test_flip_is_local_and_the_cropped_map_is_the_whole_images():
    """What flip_stderr and the cropping rest on: a FLIP value depends on the inputs within FLIP_RADIUS pixels
    (a one-pixel change moves no value farther away), so the map over the mask's box grown by FLIP_RADIUS is,
    on the mask, the whole image's map bit for bit."""
    from bench.compare.uncertainty import FLIP_RADIUS

    gl, ref, _, _ = _flip_scene(96)
    base = flip_map(gl, ref)
    bumped = ref.copy()
    bumped[48, 40] += 0.5
    rows, cols = np.nonzero(flip_map(gl, bumped, scale=None) != base)
    assert rows.size and max(np.abs(rows - 48).max(), np.abs(cols - 40).max()) == FLIP_RADIUS
    mask = np.zeros((96, 96), dtype=bool)
    mask[30:61, 20:51] = True
    cropped = flip_map(gl, ref, mask)
    assert np.array_equal(cropped[mask], base[mask])
    assert not cropped[:5].any()  # outside the grown box nothing is evaluated


def test_flip_in_bands_of_rows_is_the_whole_boxs_map(monkeypatch):
    """flip_maps evaluates the box in bands of rows, each grown by FLIP_RADIUS (bounded memory at 2048^2): with
    bands of a few rows (the cores 10 rows, the last shorter) the maps are the single band's, bit for bit,
    on and off the mask, with and without one."""
    from bench.compare import metrics

    gl, ref, _, mask = _flip_scene(96)
    noisy = ref * (1 + 0.05 * np.sin(np.arange(96 * 96 * 3).reshape(96, 96, 3)))
    whole = [metrics.flip_maps(gl, [ref, noisy], m) for m in (None, mask)]
    monkeypatch.setattr(metrics, "FLIP_BAND_PIXELS", 96 * 3 * (10 + 2 * metrics.FLIP_RADIUS))
    assert len(metrics._bands((slice(0, 96), slice(0, 96)), 2)) == 10
    for m, maps in zip((None, mask), whole):
        assert all(np.array_equal(a, b) for a, b in zip(metrics.flip_maps(gl, [ref, noisy], m), maps, strict=True))


def test_the_local_variance_estimate_is_unbiased_for_any_local_map():
    """flip_stderr on a cheap local map of radius FLIP_RADIUS (a box filter of the squared noise): over 400 pairs
    its variance estimate averages to the spread of the mean measured over 4000 draws, within 3 standard errors
    of both (about 3 % and 2 %)."""
    from bench.compare.uncertainty import FLIP_RADIUS, flip_stderr

    rng = np.random.default_rng(5)
    n, k = 96, 2 * FLIP_RADIUS + 1
    mask = np.zeros((n, n), dtype=bool)
    mask[10:80, 5:90] = True
    amplitude = np.linspace(0.2, 2.0, n)[None, :] * np.ones((n, 1))  # inhomogeneous noise

    def local_map(z):
        from scipy.ndimage import uniform_filter

        return uniform_filter((amplitude * z) ** 2, size=k, mode="constant")

    means = np.array([local_map(rng.standard_normal((n, n)))[mask].mean() for _ in range(4000)])
    truth = means.var(ddof=1)
    estimates = np.array([flip_stderr([(local_map(rng.standard_normal((n, n))),
                                        local_map(rng.standard_normal((n, n))))], mask) ** 2
                          for _ in range(400)])  # fmt: skip
    sigma = math.hypot(estimates.std(ddof=1) / math.sqrt(len(estimates)) / truth, math.sqrt(2 / (len(means) - 1)))
    assert estimates.mean() / truth == pytest.approx(1.0, abs=3 * sigma), (estimates.mean(), truth, sigma)


def test_flips_standard_error_agrees_with_the_full_bootstrap():
    """FLIP's standard error from one pair of replicas (flip_stderr) against the spread of the mean FLIP over 48
    full replicas (the parametric bootstrap it stands for, relative error 1/sqrt(2 x 47) = 10 %).  On this 128^2
    image one pair's estimate is uncertain by 30 %, as the module states: the 24 disjoint pairs of those replicas
    must show that spread (within 3 x the 15 % error of a 24-draw spread) and average to the truth within 3
    standard errors; compare_term's own estimate must lie within 3 x 30 % of it."""
    from bench.compare.metrics import FLIP_REPLICAS, _reference_scale
    from bench.compare.uncertainty import flip_stderr

    assert FLIP_REPLICAS == 2
    gl, ref, se, mask = _flip_scene()
    rng = np.random.default_rng(11)
    scale = _reference_scale(ref.astype(np.float32))
    maps = []
    for _ in range(48):
        full = ref.copy()
        full[mask] = (ref + se * rng.standard_normal(ref.shape))[mask]
        maps.append(flip_map(gl.astype(np.float32), np.clip(full, 0, None).astype(np.float32), mask, scale))
    truth = float(np.std([m[mask].mean() for m in maps], ddof=1))
    estimates = np.array([flip_stderr([(maps[2 * i], maps[2 * i + 1])], mask) for i in range(24)])
    stated = 0.30
    spread = estimates.std(ddof=1) / estimates.mean()
    assert abs(spread - stated) <= 3 * stated / math.sqrt(2 * 23), (spread, stated)
    sigma = math.hypot(stated / math.sqrt(len(estimates)), 1 / math.sqrt(2 * 47))
    assert estimates.mean() / truth == pytest.approx(1.0, abs=3 * sigma), (estimates.mean(), truth)
    own = compare_term(gl, Estimate(ref, se), mask, seed=3).metrics["flip_mean"]["stderr"]
    assert own / truth == pytest.approx(1.0, abs=3 * stated), (own, truth)


def test_ciede2000s_standard_errors_agree_with_the_full_bootstrap():
    """CIEDE2000's mean and 95th percentile standard errors from one pair of replicas (ciede_stderrs: pixels are
    independent; Bahadur's delta method for the percentile) against their spread over 200 full replicas (relative
    error 1/sqrt(2 x 199) = 5 %), the estimates averaged over 4 seeds (one pair uncertain by about 1 % for the
    mean, 4 % for the percentile, on this 128^2 image): within 3 combined standard errors."""
    from bench.compare.comparison import CIEDE_REPLICAS
    from bench.compare.metrics import LUMINANCE, _delta_e_lab, _lab

    assert CIEDE_REPLICAS == 2
    n = 128
    yy, xx = np.mgrid[0:n, 0:n] / n
    ref = np.stack([0.1 + 0.8 * xx, 0.05 + 0.6 * yy, 0.3 + 0.2 * np.sin(9 * xx * yy)], axis=-1)
    gl = ref * [1.3, 1.0, 0.8] + 0.02
    se = 0.05 * ref + 0.005
    mask = np.ones((n, n), dtype=bool)
    out = [compare_term(gl, Estimate(ref, se), mask, seed, flip=False).metrics for seed in range(4)]
    scale = float(np.percentile(ref.reshape(-1, 3) @ LUMINANCE, 99))
    lab_t = _lab(gl.reshape(-1, 3) / scale)
    rng = np.random.default_rng(8)
    draws = [_delta_e_lab(lab_t, _lab(np.clip(ref + se * rng.standard_normal(ref.shape), 0, None).reshape(-1, 3)
                                      / scale)) for _ in range(200)]  # fmt: skip
    truth = {"ciede2000_mean": np.std([d.mean() for d in draws], ddof=1),
             "ciede2000_p95": np.std([np.percentile(d, 95) for d in draws], ddof=1)}  # fmt: skip
    for name, own_error in (("ciede2000_mean", 0.01), ("ciede2000_p95", 0.04)):
        estimate = np.mean([m[name]["stderr"] for m in out])
        sigma = math.hypot(1 / math.sqrt(2 * 199), own_error / 2)
        assert estimate / truth[name] == pytest.approx(1.0, abs=3 * sigma), (name, estimate, truth[name])


def test_a_term_black_on_both_sides_costs_no_flip():
    black = np.zeros((8, 8, 3))
    out = compare_term(black, Estimate(black, black), np.ones((8, 8), dtype=bool))
    assert out.metrics["flip_mean"] == {"value": 0.0, "stderr": 0.0}


def test_one_prepared_physical_side_serves_every_comparison_with_it():
    # The comparison and the calibrated comparison share reference_terms (replicas, Lab): the same numbers as
    # each preparing its own, bit for bit.
    from bench.compare import compare_terms, reference_terms

    test, ref, se, mask = _flip_scene(48)
    zero = np.zeros_like(ref)
    phys = {"emission": Estimate(zero, zero), "ambient": Estimate(0.2 * ref, 0.2 * se),
            "indirect": Estimate(0.1 * ref, 0.1 * se), "diffuse": Estimate(0.7 * ref, zero),
            "specular": Estimate(zero, zero), "total": Estimate(ref, se)}  # fmt: skip
    references = reference_terms(phys, mask, seed=5)
    for gl_scale in (1.0, 0.8):  # two GL images against one physical side
        gl = {t: gl_scale * test * w for t, w in
              (("emission", 0), ("ambient", 0.3), ("diffuse", 0.7), ("specular", 0), ("total", 1))}  # fmt: skip
        for flip in (True, False):
            shared = compare_terms(gl, phys, mask, 5, flip=flip, references=references)
            own = compare_terms(gl, phys, mask, 5, flip=flip)
            for term in own:
                assert shared[term].metrics == own[term].metrics, term
                assert np.array_equal(shared[term].flip, own[term].flip)
    assert own["total"].metrics["ciede2000_mean"]["stderr"] > 0 and own["diffuse"].metrics["rmse"]["stderr"] == 0


def test_a_difference_at_float32_rounding_of_an_exact_reference_is_equal():
    from bench.compare.comparison import compare_term

    rng = np.random.default_rng(5)
    mask = np.ones((16, 16), dtype=bool)
    r = rng.uniform(0.1, 1.0, (16, 16, 3))
    exact = Estimate(r, np.zeros_like(r))
    for scale, verdict in ((1 + 5e-6, "equal"), (1 + 5e-5, "significant")):  # the bound: 1e-5 |r| + 1e-6
        significance = compare_term(r * scale, exact, mask, flip=False).result.significance
        assert significance.verdict == verdict, (scale, significance)
    noisy = Estimate(r, np.full_like(r, 1e-3))  # not exact: the z-tests decide, and pass
    significance = compare_term(r * (1 + 5e-6), noisy, mask, flip=False).result.significance
    assert (significance.verdict, significance.decided_by) == ("within noise", "both z-tests pass")
