"""``run-bench compare-image --precision highp`` with a real second implementation: Chromium's WebGL 2.

Headless Chromium (SwiftShader: fast exp2, log2 and inversesqrt, its own
rasteriser and interpolation) renders point-sphere through a GLSL ES 3.00
highp per-fragment shader of GL 2.1's equation into an RGBA32F framebuffer
(``tests/webgl.py``); the floats are saved as an EXR and given to
``run-bench compare-image --spp 0``.  The correct shader fails at float32 (its
difference beyond the float32 bound, which is for two exact
implementations) with the suggestion to use highp, and passes at highp; the
same shader without the global ambient term fails at highp and at mediump,
by the bias test.  The figures the bound's docstring quotes
(``bench.opengl.pixel_check.tolerance``) are measured again here: the displacement
the differences amount to stays within the 1/32 pixel of GL ES 3.0's
sub-pixel grid.
"""

from __future__ import annotations

import json
from pathlib import Path

import browser
import numpy as np
import pytest
import webgl

from bench.cli import main
from bench.gl import render_gbuffer, shade_image
from bench.io.exr import write_exr
from bench.opengl.pixel_check import SNAP_SHIFT, gradient_bound
from bench.scene import load_scene
from bench.scene.mitsuba import scene_meshes
from bench.tools.compare_image.pixels import SNAPPED_EDGE, compared_pixels

ROOT = Path(__file__).parent.parent
SCENE = ROOT / "scenes" / "point-sphere.toml"
NO_GLOBAL_AMBIENT = webgl.FRAGMENT_SHADER.replace("vec3 primary = scene_colour;", "vec3 primary = vec3(0.0);")


@pytest.fixture(scope="module")
def renders(tmp_path_factory) -> dict[str, Path]:
    """point-sphere through the correct shader and through the one without global ambient, as EXRs."""
    missing = browser.missing()
    if missing:
        pytest.fail(f"{', '.join(missing)} not found: run `make setup` (it installs chromium and chromium-driver)")
    assert NO_GLOBAL_AMBIENT != webgl.FRAGMENT_SHADER
    folder = tmp_path_factory.mktemp("webgl")
    scene = load_scene(SCENE)
    out = {}
    with webgl.chromium() as driver:
        for name, source in (("correct", webgl.FRAGMENT_SHADER), ("no-global-ambient", NO_GLOBAL_AMBIENT)):
            rgb, renderer = webgl.render(driver, scene, source)
            assert renderer  # WebGL 2 ran
            out[name] = write_exr(folder / f"{name}.exr", {"gl.total": rgb})
    return out


def compare(image: Path, out: Path, precision: str, capsys) -> tuple[int, dict, str]:
    capsys.readouterr()
    try:
        rc = main(["compare-image", str(image), "--scene", str(SCENE), "--spp", "0", "--precision", precision,
                   "--out", str(out)])  # fmt: skip
    except SystemExit as exit:
        rc = int(exit.code)
    return rc, json.loads((out / "results.json").read_text()), capsys.readouterr().out


def test_the_correct_shader_fails_at_float32_with_the_suggestion_and_passes_at_highp(renders, tmp_path, capsys):
    rc, r, said = compare(renders["correct"], tmp_path / "f32", "float32", capsys)
    assert rc == 1 and 0.5 < r["within_tolerance"] < 1.0  # beyond two exact implementations' bound
    assert r["bias"]["passed"] and r["suggested_precision"] == "highp"
    assert "looks like arithmetic" in said and "--precision highp" in said
    rc, r, said = compare(renders["correct"], tmp_path / "highp", "highp", capsys)
    assert rc == 0 and r["passed"] and r["within_tolerance"] == 1.0 and r["compared_pixels"] > 10000, said
    assert r["worst_pixels"][0]["times_tolerance"] < 1.0
    assert "matches the kernel on scene point-sphere at highp" in said


def test_the_shader_without_global_ambient_fails_at_highp_and_mediump(renders, tmp_path, capsys):
    for precision in ("float32", "highp", "mediump"):
        rc, r, said = compare(renders["no-global-ambient"], tmp_path / precision, precision, capsys)
        assert rc == 1 and not r["bias"]["passed"] and r["suggested_precision"] is None, precision
        assert r["bias"]["mean_signed_difference"] < 0  # a term left out: darker everywhere
    assert "a term left out or a wrong sign" in said


def test_the_differences_are_a_displacement_within_the_sub_pixel_grid(renders):
    """The evidence of the bound's docstring, measured again: relative differences, their correlation with the
    gradient, and as a displacement |difference| / (|dk/dx| + |dk/dy|) at most SNAP_SHIFT."""
    from bench.io.exr import read_exr

    scene = load_scene(SCENE)
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    terms = shade_image(scene, gb, meshes=meshes)
    k = terms["total"].astype(np.float64)
    compared = compared_pixels(scene, meshes, gb, SNAPPED_EDGE)
    image = read_exr(renders["correct"])[0]["gl.total"].astype(np.float64)
    d, kk, g = ((a[compared]).reshape(-1) for a in (image - k, k, gradient_bound(k)))
    relative = np.abs(d) / np.maximum(np.abs(kk), 1e-6)
    median, p99 = np.percentile(relative, [50, 99])
    assert 3e-5 < median < 5e-4 and 5e-4 < p99 < 1e-2  # 1.5e-4 and 2.3e-3 when measured
    assert np.corrcoef(np.abs(d), g)[0, 1] > 0.5  # 0.71: the rasteriser's interpolation dominates
    moving = g > 1e-3
    displacement = np.abs(d[moving]) / g[moving]
    assert np.median(displacement) < SNAP_SHIFT / 4  # 1/283 pixel
    assert displacement.max() <= SNAP_SHIFT  # 1/34 pixel
    diffuse_only = (terms["specular"][compared] < 1e-6).all(axis=-1).repeat(3)
    assert np.median(relative[diffuse_only]) > 10 * 21 * 2.0**-23  # far beyond the rules' arithmetic there
