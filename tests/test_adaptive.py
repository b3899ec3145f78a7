"""Rendering to a target error: pooled batches equal one render's statistics, the target is reached, bad options."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bench.base.terms import Estimate
from bench.cli import main
from bench.gl import render_gbuffer
from bench.physical.adaptive import PREDICTION_MARGIN, median_relative_stderr, pool, render_terms_to_target
from bench.scene import load_scene, with_overrides
from bench.scene.mitsuba import scene_meshes

ROOT = Path(__file__).parent.parent


def test_pooling_is_exact_for_sample_means_and_variances():
    """Two batches' means and standard errors pooled equal those of all samples at once (float64 rounding)."""
    rng = np.random.default_rng(2)
    samples = rng.gamma(2.0, 0.1, size=(40, 5, 3))  # 40 samples of a 5-pixel image

    def estimate(x):
        return Estimate(x.mean(axis=0), x.std(axis=0, ddof=1) / np.sqrt(len(x)))

    pooled = pool(estimate(samples[:16]), 16, estimate(samples[16:]), 24)
    whole = estimate(samples)
    np.testing.assert_allclose(pooled.mean, whole.mean, rtol=1e-12)
    np.testing.assert_allclose(pooled.stderr, whole.stderr, rtol=1e-12)


@pytest.fixture(scope="module")
def sphere():
    scene = with_overrides(load_scene(ROOT / "scenes" / "point-sphere.toml"), resolution=(24, 24))
    meshes = scene_meshes(scene)
    return scene, meshes, render_gbuffer(scene, meshes).hit


def test_samples_are_added_until_the_target_is_reached(sphere):
    scene, meshes, hit = sphere
    start, _ = render_terms_to_target(scene, hit, spp=4, seed=1, meshes=meshes)  # no target: one batch
    first = median_relative_stderr(start["total"], hit)
    target = first / 3  # needs 9x the samples: 4 spp (3^2 x 1.1, rounded up to a multiple of 4) -> 40 spp
    steps = []
    terms, spp = render_terms_to_target(scene, hit, spp=4, seed=1, target_error=target, meshes=meshes,
                                        progress=steps.append)  # fmt: skip
    assert median_relative_stderr(terms["total"], hit) <= target
    predicted = math.ceil(4 * 9 * PREDICTION_MARGIN / 4) * 4
    assert steps[-1 if spp == predicted else -2].endswith(f"{predicted - 4} more")  # the first prediction
    assert spp % 4 == 0 and predicted <= spp <= 2 * predicted and len([s for s in steps if "more" in s]) <= 2
    again, spp_again = render_terms_to_target(scene, hit, spp=4, seed=1, target_error=target, meshes=meshes)
    assert spp_again == spp and np.array_equal(again["total"].mean, terms["total"].mean)  # reproducible
    _, tight = render_terms_to_target(scene, hit, spp=4, seed=1, target_error=1e-6, time_budget=1e-3, meshes=meshes)
    assert tight == 4  # the budget stops it before the first extra batch


@pytest.mark.parametrize(
    "option, value, key",
    [("--target-error", "0", "--target-error"), ("--target-error", "2", "--target-error"),
     ("--target-error", "x", "--target-error"), ("--time-budget", "-1", "--time-budget")],
)  # fmt: skip
def test_bad_target_options_are_one_line(option, value, key, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main([str(ROOT / "scenes" / "point-sphere.toml"), option, value, "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]
    assert not (tmp_path / "out").exists()


def test_references_refuse_a_target_error(tmp_path, capsys):
    code = main([str(ROOT / "scenes" / "point-sphere.toml"), "--compare-references", "--target-error", "0.05",
                 "--out", str(tmp_path / "out")])  # fmt: skip
    assert code == 2
    assert "--target-error" in capsys.readouterr().err


def test_the_median_relative_error_by_hand():
    """The report's per-scene figure: over the compared pixels whose total is positive, each pixel's stderr / mean
    with channels averaged first (stderr mean over mean mean), then the median."""
    mean = np.array([[[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]], [[0.5, 0.5, 0.5], [0.0, 0.0, 0.0]]])
    stderr = np.array([[[0.01, 0.02, 0.03], [0.1, 0.1, 0.1]], [[0.0, 0.0, 0.03], [0.4, 0.4, 0.4]]])
    mask = np.array([[True, True], [True, True]])
    # pixel (0, 0): 0.02 / 1; (0, 1): 0.1 / 2 = 0.05; (1, 0): 0.01 / 0.5 = 0.02; (1, 1): mean 0, left out
    assert median_relative_stderr(Estimate(mean, stderr), mask) == pytest.approx(0.02, rel=1e-12)
    mask[0, 0] = False  # (0.05, 0.02): the median of two is their mean
    assert median_relative_stderr(Estimate(mean, stderr), mask) == pytest.approx(0.035, rel=1e-12)
    assert median_relative_stderr(Estimate(mean, stderr), np.array([[False, False], [False, True]])) is None
