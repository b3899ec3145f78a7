"""The falloff analysis on analytic data, and measured on renders of a lit plane."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.compare.falloff import (
    analyse_light,
    crossings,
    fit_intensity,
    fit_keep_constant,
    gl_attenuation,
    measured_exponent,
    ratio_gl_to_physical,
    within_ranges,
)
from bench.gl import render_gbuffer, shade_image
from bench.physical import render_terms
from bench.scene import Light, load_scene

ROOT = Path(__file__).parent.parent


def test_curves_and_ratio():
    d = np.array([0.5, 1.0, 2.0, 4.0])
    np.testing.assert_allclose(gl_attenuation(d, 1, 0.5, 0.25), 1 / (1 + 0.5 * d + 0.25 * d * d))
    np.testing.assert_allclose(ratio_gl_to_physical(d, 0, 0, 1), 1.0)  # (0, 0, 1) is exactly physical
    far = ratio_gl_to_physical(np.array([1e6]), 1, 0.3, 0.5)
    assert far[0] == pytest.approx(1 / 0.5, rel=1e-5)  # -> 1/kq far away


def test_crossings_solve_the_quadratic():
    # (kq - 1) d^2 + kl d + kc = 0 with kc = 1, kl = 0, kq = 0: d = 1.
    assert crossings(1, 0, 0) == pytest.approx([1.0])
    for kc, kl, kq in [(1.0, 0.05, 0.02), (0.2, 0.1, 0.5), (0.5, 0.0, 2.0)]:
        for d in crossings(kc, kl, kq):
            assert ratio_gl_to_physical(np.array([d]), kc, kl, kq)[0] == pytest.approx(1.0)
    assert crossings(0, 0, 1) == []  # identical everywhere: no isolated crossing
    assert crossings(1, 0, 2) == []  # GL always below: 2 d^2 + 1 > d^2


def test_within_ranges():
    d = np.linspace(0.5, 3.0, 2501)
    ranges = within_ranges(d, ratio_gl_to_physical(d, 1, 0, 0))  # ratio d^2: within 10 % for d in [0.949, 1.049]
    assert len(ranges) == 1
    assert ranges[0][0] == pytest.approx(math.sqrt(0.9), abs=2e-3)
    assert ranges[0][1] == pytest.approx(math.sqrt(1.1), abs=2e-3)


def test_fit_keep_constant_on_analytic_data():
    d = np.linspace(1.0, 10.0, 200)
    w = np.ones_like(d)
    exact = fit_keep_constant(d, w, 0.0)  # kc = 0 allows the exact answer (0, 0, 1)
    assert exact.kq == pytest.approx(1.0, abs=1e-6) and exact.kl == pytest.approx(0.0, abs=1e-6)
    assert exact.rms_rel_error < 1e-6
    held = fit_keep_constant(d, w, 1.0)
    assert held.kl >= 0 and held.kq >= 0
    # It beats the naive choice (1, 0, 1) and GL's default (1, 0, 0) in weighted relative error.
    for kl, kq in [(0.0, 1.0), (0.0, 0.0), (0.1, 0.9)]:
        rel = ratio_gl_to_physical(d, 1.0, kl, kq) - 1
        assert held.rms_rel_error <= math.sqrt(np.mean(rel**2)) + 1e-9


def test_fit_intensity_on_analytic_data():
    d = np.linspace(2.0, 4.0, 50)
    w = np.ones_like(d)
    # GL att = 1/(4 d^2): a physical light of a quarter of the intensity matches it exactly.
    out = fit_intensity(d, w, 0, 0, 4)
    assert out.scale == pytest.approx(0.25) and out.rms_rel_error < 1e-12


def test_analyse_light_over_a_scene():
    scene = load_scene(ROOT / "scenes" / "falloff-plane.toml")
    gb = render_gbuffer(scene)
    a = analyse_light(scene.lights[0], 0, gb.position[gb.hit], gb.normal[gb.hit])
    lo, hi = a.distance_range
    assert 0.99 < lo < 1.1 and 5 < hi < 10  # light 1 above the floor, floor seen out to several units
    assert sum(a.curve.weight) == pytest.approx(1.0)
    assert a.crossings == pytest.approx(crossings(1.0, 0.05, 0.02))
    assert analyse_light(Light(position=(0, 1, 0, 0)), 0, gb.position[gb.hit], gb.normal[gb.hit]) is None


def test_measured_exponent_is_two_for_the_path_tracer_and_the_formula_for_gl():
    scene = load_scene(ROOT / "scenes" / "falloff-plane.toml")
    gb = render_gbuffer(scene)
    hit = gb.hit
    light = np.asarray(scene.lights[0].position[:3])
    to_light = light - gb.position[hit]
    d = np.linalg.norm(to_light, axis=1)
    cos = np.einsum("nk,nk->n", gb.normal[hit], to_light / d[:, None])
    physical = render_terms(scene, 8, 0)["total"].mean[hit].mean(axis=1)
    p, se, _ = measured_exponent(physical, d, cos)
    assert abs(p - 2.0) <= 3 * se + 1e-6, (p, se)
    gl = shade_image(scene, gb)["diffuse"][hit].mean(axis=1)
    kd_ld = 0.8  # material diffuse x light diffuse
    np.testing.assert_allclose(gl / (kd_ld * cos), gl_attenuation(d, 1.0, 0.05, 0.02), rtol=2e-5)
    p_gl, _, _ = measured_exponent(gl, d, cos)
    assert p_gl < 1.0  # GL's (1, 0.05, 0.02) falls off far slower than 1/d^2 over these distances


def test_the_shared_formulas_need_neither_drjit_nor_mitsuba():
    # bench.compare takes GL's attenuation and spot factor from bench.laws; loaded without the package's own
    # __init__ (whose import selects a Mitsuba variant), the laws must import neither renderer.
    script = (
        "import sys, types\n"
        "package = types.ModuleType('bench')\n"
        f"package.__path__ = [{str(ROOT / 'bench')!r}]\n"
        "sys.modules['bench'] = package\n"
        "import bench.laws\n"
        "print(sorted({'drjit', 'mitsuba'} & set(sys.modules)))\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


@pytest.mark.parametrize("stem", sorted(p.stem for p in (ROOT / "scenes").glob("*.toml")))
def test_every_positional_light_of_the_default_scenes_falls_off_as_1_over_d2(stem):
    """On each light's own diffuse images, with cos theta_i, the spot factor and each material's constant
    divided out: the path tracer's exponent is 2 within its uncertainty (regression error and the float32 bound),
    and GL's equals the same regression of ln q(d) over the same pixels (GL's image is Kd Ld cos spot / q in
    float32: the tolerance is a few float32 rounding bounds over the log range)."""
    from bench.physical import PhysicalOptions
    from bench.run.scene import falloff_analyses
    from bench.scene import with_overrides
    from bench.scene.mitsuba import scene_meshes

    scene = with_overrides(load_scene(ROOT / "scenes" / f"{stem}.toml"), resolution=(64, 64))
    meshes = scene_meshes(scene)
    analyses = falloff_analyses(scene, render_gbuffer(scene, meshes), meshes, PhysicalOptions())
    assert all(not scene.lights[a.light].is_directional for a in analyses)
    for a in analyses:
        m = a.measured
        if m is None:  # excluded, with the reason written down
            assert a.measured_note, a
            continue
        assert abs(m.physical_exponent - 2.0) <= 3.0 * m.physical_stderr, (stem, a.light, m)
        assert abs(m.gl_exponent - m.gl_predicted_exponent) <= 3.0 * m.gl_stderr, (stem, a.light, m)
        lo, hi = m.gl_local_exponent
        assert min(lo, hi) - 1e-9 <= m.gl_predicted_exponent <= max(lo, hi) + 1e-9  # a slope between its ends
    if stem in ("spot-square", "glowing-panel", "falloff-plane"):
        assert analyses and all(a.measured is not None for a in analyses)


def test_the_spot_factor_is_divided_out():
    """Without dividing out GL's cos^e spot profile, spot-square's exponent came out 5.17: prove the fit sees it."""
    from bench.compare.falloff import measured_exponent as fit

    d = np.linspace(2.0, 3.0, 200)
    spot = np.linspace(1.0, 0.3, 200)  # a spot factor falling with distance, as on a floor under a spot
    p_with, _, _ = fit(spot / d**2, d, spot)
    p_without, _, _ = fit(spot / d**2, d, np.ones_like(d))
    assert p_with == pytest.approx(2.0, abs=1e-9)
    assert p_without > 3.0
