"""bench.compare.flip, the testbench's Dr.Jit HDR-FLIP, against flip-evaluator 1.7, its oracle.

Tolerance.  Both compute in float32 with the same operations in the same order: filters built tap by tap as
flip-evaluator builds them, separable passes summed from -r to r starting at 0 (so summation order adds no
error), no fused multiply-adds on either side (flip-evaluator's wheel has none; Dr.Jit's LLVM backend emits
none unless asked), divisions by constants kept as divisions.  What differs is the rounding of the
transcendentals: glibc's powf/expf are within 1 ulp of the exact value, and this implementation's powers
(the cube roots of Lab, ^0.7, ^(1 - d_f)) are float64 results rounded to float32, so an occasional value
differs by 1 ulp (6e-8 relative).  One ulp of a Lab coordinate (<= 100, so <= 7.6e-6 absolute) moves the
HyAB distance by as much, its 0.7th power by at most (7.6e-6)^0.7 = 2.6e-4 where two colours nearly agree,
and the mapped colour error by 0.95 / (0.4 c_max) = 0.058 times that, 1.5e-5; elsewhere the propagation is
linear and the effect of order 1e-7.  TOLERANCE = 2e-5 on maps in [0, 1] covers that bound.  Measured: at
most 1.5e-6 on the cases below (noisy 128 x 96; 0 for the constant and the 17 x 23 images, 3.6e-7 for the
render), 2.0e-6 on a noisy 512 x 512 pair; 95 to 100 % of the pixels equal bit for bit, the means to 1e-9.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bench  # noqa: F401  (selects the Dr.Jit variant)
from bench.compare.flip import exposures, filters, hdr_flip_maps
from bench.compare.metrics import FLIP_PARAMETERS, _reference_scale
from bench.compare.uncertainty import FLIP_RADIUS

TOLERANCE = 2e-5  # per pixel, absolute (module docstring)
ROOT = Path(__file__).parent.parent


def oracle(test: np.ndarray, reference: np.ndarray, **parameters) -> np.ndarray:
    import flip_evaluator

    params = {**FLIP_PARAMETERS, **parameters}
    error, _, _ = flip_evaluator.evaluate(
        np.ascontiguousarray(reference, dtype=np.float32),
        np.ascontiguousarray(test, dtype=np.float32),
        "HDR",
        applyMagma=False,
        computeMeanError=False,
        parameters=params,
    )
    return np.asarray(error, dtype=np.float32).reshape(test.shape[:2])


def ours(test: np.ndarray, reference: np.ndarray, **kw) -> np.ndarray:
    return hdr_flip_maps(test, [reference], **kw)[0]


def noisy(rng, shape, spread=3.0, noise=0.3):
    reference = (rng.random(shape) * spread) ** 2
    return np.clip(reference + rng.normal(0, noise, shape), 0, None), reference


def dynamic_range(rng, shape):
    """Lognormal radiance over eight decades, with black pixels and black channels."""
    reference = np.exp(rng.normal(-1.0, 3.0, shape))
    reference[rng.random(shape[:2]) < 0.1] = 0.0
    reference[rng.random(shape) < 0.05] = 0.0
    test = reference * np.exp(rng.normal(0.0, 0.2, shape))
    test[rng.random(shape[:2]) < 0.05] = 0.0
    return test, reference


def constant(rng, shape):
    return np.full(shape, 0.42), np.full(shape, 0.37)


def render(rng, shape):
    """teapot-gold at 64 x 48: the GL total against 4 spp of the path-traced one, normalised as compare_term."""
    from bench.gl import shade_image
    from bench.physical import render_terms
    from bench.scene import load_scene, with_overrides

    scene = with_overrides(load_scene(ROOT / "scenes" / "teapot-gold.toml"), resolution=(64, 48))
    gl = shade_image(scene)["total"]
    physical = np.clip(render_terms(scene, 4, 0)["total"].mean, 0, None).astype(np.float32)
    scale = _reference_scale(physical)
    return np.clip(gl, 0, None) / scale, physical / scale


CASES = {
    "noisy 128x96": (noisy, (96, 128, 3)),
    "dynamic range and zeros 64x64": (dynamic_range, (64, 64, 3)),
    "constant 32x32": (constant, (32, 32, 3)),
    "smaller than the filter 17x23": (noisy, (17, 23, 3)),
    "a single row 1x40": (noisy, (1, 40, 3)),
    "non-square 29x101": (dynamic_range, (29, 101, 3)),
    "teapot-gold render 64x48": (render, None),
}


@pytest.mark.parametrize("case", CASES)
def test_maps_equal_flip_evaluators(case):
    make, shape = CASES[case]
    test, reference = (np.asarray(a, dtype=np.float32) for a in make(np.random.default_rng(len(case)), shape))
    want, got = oracle(test, reference), ours(test, reference)
    assert got.shape == want.shape and got.dtype == np.float32
    assert float(want.max()) > 0.01  # the case has something to compare
    assert np.abs(got - want).max() <= TOLERANCE, (case, float(np.abs(got - want).max()))
    assert float(np.abs(got.mean() - want.mean())) <= 1e-6


def test_identical_images_give_zero():
    test, _ = noisy(np.random.default_rng(3), (20, 30, 3))
    test = test.astype(np.float32)
    assert not ours(test, test).any() and not oracle(test, test).any()


@pytest.mark.parametrize(
    "parameters",
    [
        {"ppd": 30.0},
        {"ppd": 120.0, "startExposure": -4.0, "stopExposure": 1.0, "numExposures": 3},
        {"startExposure": -1.5, "stopExposure": 3.2, "numExposures": 7},
    ],
    ids=["ppd 30", "ppd 120, 3 exposures in [-4, 1]", "7 exposures in [-1.5, 3.2]"],
)
def test_parameters_change_the_map_as_flip_evaluators_do(parameters):
    test, reference = (a.astype(np.float32) for a in noisy(np.random.default_rng(4), (48, 56, 3)))
    kw = {"start_exposure": "startExposure", "stop_exposure": "stopExposure", "num_exposures": "numExposures"}
    kw = {"ppd": parameters.get("ppd", 67.0)} | {k: parameters[v] for k, v in kw.items() if v in parameters}
    want, got = oracle(test, reference, **parameters), ours(test, reference, **kw)
    assert np.abs(got - want).max() <= TOLERANCE
    assert np.abs(got - ours(test, reference)).max() > 1e-3  # they do change the map


def test_several_references_in_one_call_equal_separate_calls():
    rng = np.random.default_rng(5)
    test, reference = noisy(rng, (40, 52, 3))
    references = [np.clip(reference + rng.normal(0, 0.1, reference.shape), 0, None) for _ in range(3)]
    test, *references = (a.astype(np.float32) for a in (test, *references))
    together = hdr_flip_maps(test, references)
    assert len(together) == 3
    for r, m in zip(references, together):
        assert np.array_equal(m, ours(test, r))
    assert hdr_flip_maps(test, []) == []


def test_several_tests_in_one_call_equal_separate_calls(monkeypatch):
    import bench.compare.flip as flip

    rng = np.random.default_rng(7)
    first, reference = noisy(rng, (40, 52, 3))
    second = np.clip(first * 1.2 + rng.normal(0, 0.05, first.shape), 0, None)
    references = [reference, np.clip(reference + rng.normal(0, 0.1, reference.shape), 0, None)]
    first, second, *references = (a.astype(np.float32) for a in (first, second, *references))
    together = flip.hdr_flip_maps_of([first, second], references)
    for test, maps in zip((first, second), together, strict=True):
        separate = hdr_flip_maps(test, references)
        assert all(np.array_equal(a, b) for a, b in zip(maps, separate, strict=True))  # bit for bit
    monkeypatch.setattr(flip, "_INDEX_LIMIT", 8 * 40 * 52 * 5 * 3)  # room for one test and two references
    assert all(np.array_equal(a, b) for x, y in zip(together, flip.hdr_flip_maps_of([first, second], references))
               for a, b in zip(x, y))  # fmt: skip


def test_references_too_many_for_one_evaluation_go_in_groups(monkeypatch):
    import bench.compare.flip as flip

    rng = np.random.default_rng(6)
    test, *references = (a.astype(np.float32) for a in (*noisy(rng, (12, 10, 3)), *noisy(rng, (12, 10, 3))))
    whole = hdr_flip_maps(test, references + references)
    monkeypatch.setattr(flip, "_INDEX_LIMIT", 8 * 12 * 10 * 5 * 2)  # room for the test and one reference
    grouped = hdr_flip_maps(test, references + references)
    assert len(grouped) == 6 and all(np.array_equal(a, b) for a, b in zip(whole, grouped))


def test_filters_reach_flip_radius_at_the_benchs_ppd():
    f = filters(FLIP_PARAMETERS["ppd"])
    assert max(f.spatial_radius, f.feature_radius) == FLIP_RADIUS
    assert all(np.sum(w, dtype=np.float64) == pytest.approx(1.0, abs=1e-6) for w in f.csf[:2] + f.feature[:1])
    cz = np.sum(f.csf[2], dtype=np.float64) ** 2 + np.sum(f.csf[3], dtype=np.float64) ** 2  # the 2D Cz filter's sum
    assert cz == pytest.approx(1.0, abs=1e-6)
    for derivative in f.feature[1:]:
        assert derivative[derivative > 0].sum() == pytest.approx(1.0, abs=1e-6)
        assert derivative[derivative < 0].sum() == pytest.approx(-1.0, abs=1e-6)
    assert exposures(-2.0, 2.0, 5) == [0.25, 0.5, 1.0, 2.0, 4.0]


def test_bad_inputs_are_refused():
    image = np.zeros((4, 5, 3), dtype=np.float32)
    with pytest.raises(ValueError, match="shape"):
        hdr_flip_maps(image, [image[:3]])
    with pytest.raises(ValueError, match="finite"):
        hdr_flip_maps(image, [np.full_like(image, np.inf)])
    with pytest.raises(ValueError, match="num_exposures"):
        hdr_flip_maps(image, [image], num_exposures=1)
