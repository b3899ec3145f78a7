"""The one pixel check (``bench.gl.pixel_check``) that run-bench shader, compare-image and the run's OpenGL section use.

Figures recomputed by hand on small images; "nothing compared" gives None for every figure over the compared
pixels in all three users.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bench.gl.pixel_check import ATOL, RTOL, WORST, PixelCheck, same_shape_neighbourhood, tolerance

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
    from bench.shader import main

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
    from bench.gl.mesa import mesa_available
    from bench.gl.opengl_check import check_against_mesa
    from bench.scene import load_scene, with_overrides
    from bench.scene.mitsuba import scene_meshes

    if not mesa_available():
        pytest.skip("no OSMesa")
    scene = with_overrides(load_scene(ROOT / "scenes/point-sphere.toml"), resolution=(2, 2))
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    summary, image = check_against_mesa(scene, meshes, gb, shade_image(scene, gb, meshes=meshes)["total"])
    assert summary["compared"] and image is not None
    assert summary["interior_pixels"] == 0
    assert summary["within_tolerance"] is None and summary["max_abs_difference"] is None and summary["passed"] is None
