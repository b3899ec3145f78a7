"""Calibration and the mapping's conventions: the NNLS scales, their errors, the notes and the sentence."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from bench.analysis.dominant import what_dominates
from bench.analysis.ladder import KINDS
from bench.compare.calibration import light_scales
from bench.physical import mapping_notes
from bench.results.model import Ladder, LadderStep, Measured
from bench.scene import load_scene

ROOT = Path(__file__).parent.parent
RNG = np.random.default_rng(7)
MASK = np.ones((16, 12), dtype=bool)
IMAGES = [RNG.uniform(0.0, 1.0, (16, 12, 3)) for _ in range(3)]


def test_known_scales_are_recovered_exactly():
    truth = np.array([0.25, 3.0, 1e-3])
    target = sum(g * img for g, img in zip(truth, IMAGES))
    fit = light_scales(IMAGES, target, MASK)
    np.testing.assert_allclose(fit.scale, truth, rtol=1e-10)  # exact algebra: float64 rounding only
    assert fit.residual_rms < 1e-12 and fit.used.all()


def test_scales_stay_non_negative_and_a_black_light_keeps_one():
    target = 2.0 * IMAGES[0] - 0.5 * IMAGES[1]  # the second light would need a negative colour
    fit = light_scales([IMAGES[0], IMAGES[1], np.zeros_like(IMAGES[0])], target, MASK)
    assert fit.scale[1] == 0.0 and fit.scale[0] > 0
    assert fit.scale[2] == 1.0 and not fit.used[2]


def test_the_propagated_error_matches_the_spread_over_noisy_targets():
    """The first-order covariance of the least-squares scales against 400 independently noisy targets."""
    truth = np.array([0.5, 1.5, 0.8])
    clean = sum(g * img for g, img in zip(truth, IMAGES))
    sigma = np.full(clean.shape, 0.05)
    rng = np.random.default_rng(1)
    fits = [light_scales(IMAGES, clean + sigma * rng.standard_normal(clean.shape), MASK, sigma) for _ in range(400)]
    spread = np.std([f.scale for f in fits], axis=0, ddof=1)
    predicted = np.mean([f.stderr for f in fits], axis=0)
    # The spread of 400 draws has a relative standard error of 1 / sqrt(2 x 399) = 3.5 %: allow 5 of those.
    np.testing.assert_allclose(spread, predicted, rtol=0.18)
    np.testing.assert_allclose(np.mean([f.scale for f in fits], axis=0), truth, atol=4 * predicted.max() / 20)


def test_light_scales_refuse_non_finite_input():
    bad = IMAGES[0].copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        light_scales([bad], IMAGES[1], MASK)


def test_mapping_notes_name_every_convention_of_the_default_scenes():
    eight = mapping_notes(load_scene(ROOT / "scenes" / "eight-lights.toml"))
    # light 6 has Ls = 0 and Ld > 0: the physical lobe is lit, GL's highlight is not
    assert any(n.startswith("lights[6]: one colour per light") and "not at all" in n for n in eight)
    assert any(n.startswith("lights[6]: no per-light ambient") for n in eight)
    spot = mapping_notes(load_scene(ROOT / "scenes" / "spot-square.toml"))
    assert any(n.startswith("lights[0]: light units") for n in spot)
    assert any(n.startswith("shapes[0]: ambient reflectance") for n in spot)
    cube = mapping_notes(load_scene(ROOT / "scenes" / "directional-cube.toml"))
    assert any("energy rescale" in n for n in cube)
    assert not any("light units" in n for n in cube)  # a directional light has no falloff to convene on
    colours = mapping_notes(load_scene(ROOT / "scenes" / "colour-products.toml"))
    assert not any("one colour per light" in n for n in colours)  # Ls = 0 matters only where a material has Ks


def _ladder(contributions: dict[str, float], physical_mean: float = 1.0) -> Ladder:
    """A ladder of the given contributions (rung means 0: what_dominates' sentence leaves out the RMS error)."""

    def step(name: str, c: float) -> LadderStep:
        return LadderStep(name=name, kind=KINDS[name], value=0.0, contribution=c, stderr=0.0, z=None,
                          verdict="significant" if c else "within noise", percent_of_physical=100 * c / physical_mean,
                          rmse_to_physical=None)  # fmt: skip

    steps = [step("GL as configured", 0.0)] + [step(name, c) for name, c in contributions.items()]
    return Ladder(metric="", steps=steps, total_difference=Measured(value=0.0, stderr=0.0), light_units=[])


def test_the_sentence_names_the_largest_causes_with_their_signs():
    scene = load_scene(ROOT / "scenes" / "colour-products.toml")
    ladder = _ladder({"light units": -10.37, "physical 1/d^2 falloff": -0.023, "shadows": 0.0})
    text = what_dominates(scene, 1039.0, 2.1, ladder, [0.089, 0.0905])
    assert text.startswith("GL is 11.4x as bright as the path tracer (total bias +1039 %)")
    assert "light units" in text and "does not fall off" in text and "(+1037 % of the physical mean)" in text
    assert "Calibrated (GL's light colours x 0.089 to 0.0905), the total bias is +2.1 %" in text
    assert "shadows" not in text  # within noise: not a cause
    darker = what_dominates(dataclasses.replace(scene, lights=()), -50.0, 0.0, _ladder({"ambient reflectance": 0.5}))
    assert darker.startswith("GL is 2x darker") and "(-50 % of the physical mean)" in darker


def test_the_reduced_problem_has_nnls_own_solution():
    # light_scales solves NNLS on the QR-reduced (m, m) system; the full problem's solution, to rounding, also with
    # scales held at 0 by the constraint.
    from scipy.optimize import nnls

    rng = np.random.default_rng(3)
    images = [rng.random((30, 20, 3)) * w for w in (1.0, 1e-3, 50.0, 2.0)]
    target = 0.7 * images[0] - 0.4 * images[2] / 50 + 3e2 * images[1] + 0.01 * rng.standard_normal((30, 20, 3))
    mask = rng.random((30, 20)) < 0.8
    got = light_scales(images, target, mask)
    a = np.stack([img[mask].reshape(-1) for img in images], axis=1)
    norm = np.linalg.norm(a, axis=0)
    want = nnls(a / norm, target[mask].reshape(-1))[0] / norm
    assert (want == 0).sum() >= 1 and np.array_equal(got.scale == 0, want == 0)  # a constraint is active
    np.testing.assert_allclose(got.scale, want, rtol=1e-9, atol=1e-12)
