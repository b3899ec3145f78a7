"""``run-bench shader``: a user's fragment shader under Mesa against the kernel, on every default scene.

The shipped examples: ``gl21-blinn.frag`` (GL 2.1's equation) matches every
default scene (exit 0); ``mistake-no-attenuation.frag`` differs (exit 1) on
exactly the scenes whose positional lights attenuate, and its report marks the
pixels; ``lecture.frag`` differs, and on colour-products only through its spot
test (with GL's direction it matches).  A shader that does not compile or link
exits 2 with one line.  All scenes render at their own resolution (128 x 128,
colour-products 192 x 96): each takes well under a second.  The tolerance is
``bench.opengl.pixel_check.image_tolerance`` (see ``tests/test_mesa_images.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bench.gl.glsl import SWITCHES
from bench.tools.shader import main

ROOT = Path(__file__).parent.parent
EXAMPLES = ROOT / "examples" / "shaders"
STEMS = sorted(p.stem for p in (ROOT / "scenes").glob("*.toml"))
ATTENUATED = {"eight-lights", "falloff-plane", "glowing-panel", "spot-square", "teapot-gold"}  # kc, kl, kq != 1, 0, 0


@pytest.fixture(autouse=True)
def in_project(monkeypatch):
    monkeypatch.chdir(ROOT)  # scene names resolve against ./scenes, as for run-bench


def run(tmp_path: Path, shader: Path | str, *args: str) -> tuple[int, dict | None]:
    out = tmp_path / "out"
    status = main([str(shader), *args, "--out", str(out), "--physical", "0", "--quiet"])
    results = out / "results.json"
    return status, json.loads(results.read_text()) if results.is_file() else None


def read_png(path: Path) -> np.ndarray:
    import mitsuba as mi

    import bench  # noqa: F401  (a Mitsuba variant, for Bitmap)

    return np.array(mi.Bitmap(str(path)))


def test_the_gl21_example_matches_every_default_scene(tmp_path):
    status, results = run(tmp_path, EXAMPLES / "gl21-blinn.frag")
    assert status == 0
    assert sorted(results["scenes"]) == STEMS and results["passed"]
    for stem, numbers in results["scenes"].items():
        assert numbers["within_tolerance"] == 1.0 and numbers["interior_pixels"] > 1000, stem
        assert numbers["max_abs_difference"] < 1e-4, stem
    for name in ("index.html", "results.json"):
        assert (tmp_path / "out" / name).is_file()
    for name in ("shader.png", "kernel.png", "difference.png", "outside.png"):
        assert (tmp_path / "out" / "teapot-gold" / name).is_file()


def test_the_mistake_exits_1_and_the_report_shows_where(tmp_path):
    status, results = run(tmp_path, EXAMPLES / "mistake-no-attenuation.frag")
    assert status == 1 and not results["passed"]
    failed = {stem for stem, n in results["scenes"].items() if not n["passed"]}
    assert failed == ATTENUATED  # without attenuation it is still right where GL's default (1, 0, 0) applies
    falloff = results["scenes"]["falloff-plane"]
    assert falloff["pixels_outside"] == falloff["interior_pixels"]  # the whole floor is too bright
    assert falloff["mean_signed_difference"] > 0.05
    # outside.png marks exactly the pixels counted, in magenta
    outside = read_png(tmp_path / "out" / "falloff-plane" / "outside.png")
    magenta = (outside == np.array([255, 0, 200])).all(axis=-1)
    assert magenta.sum() == falloff["pixels_outside"]
    page = (tmp_path / "out" / "index.html").read_text()
    assert "mistake-no-attenuation.frag against GL's equation: differs</h1>" in page
    assert page.count('class="differs"') == len(ATTENUATED)
    assert "data:image/png;base64," in page and "<script" not in page  # self-contained, static


def test_the_lecture_shader_differs_and_its_spot_test_lights_nothing(tmp_path):
    source = (EXAMPLES / "lecture.frag").read_text()
    status, results = run(tmp_path, EXAMPLES / "lecture.frag", "colour-products", "spot-square")
    assert status == 1
    # colour-products is lit by four spots and nothing else: the lecture's dot(lightDirection, spotDirection)
    # compares the cone with the direction towards the light, and every sphere falls outside it.
    shader = read_png(tmp_path / "out" / "colour-products" / "shader.png")
    kernel = read_png(tmp_path / "out" / "colour-products" / "kernel.png")
    assert shader.max() == 0 and kernel.max() > 250
    # With GL's direction (from the light) that one line is the lecture's only difference there.
    line = "dot(lightDirection, normalize(light0.spotDirection))"
    assert source.count(line) == 1
    fixed = tmp_path / "lecture-spot-fixed.frag"
    fixed.write_text(source.replace(line, "dot(-lightDirection, normalize(light0.spotDirection))"))
    status, results = run(tmp_path / "fixed", fixed, "colour-products")
    assert status == 0, results["scenes"]["colour-products"]


def test_a_shader_that_does_not_compile_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.frag"
    bad.write_text("#version 120\nvoid main() {\n    gl_FragColor = vec3(1.0);\n}\n")
    status, results = run(tmp_path, bad)
    err = capsys.readouterr().err
    assert status == 2 and results is None and not (tmp_path / "out").exists()
    assert err.count("\n") == 1
    assert err.startswith(f"run-bench shader: {bad}: fragment shader: 0:3(")


def test_a_shader_that_does_not_link_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "unlinked.frag"
    bad.write_text("#version 120\nvarying vec3 colour;\nvoid main() { gl_FragColor = vec4(colour, 1.0); }\n")
    status, _ = run(tmp_path, bad)
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert err.startswith(f"run-bench shader: {bad}: link: ")


def test_a_contract_uniform_of_another_type_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "float-switch.frag"
    bad.write_text("#version 120\nuniform float two_side;\nvoid main() { gl_FragColor = vec4(two_side); }\n")
    status, _ = run(tmp_path, bad, "point-sphere")
    err = capsys.readouterr().err
    assert status == 2 and not (tmp_path / "out").exists()  # refused before anything renders
    assert err == f"run-bench shader: {bad}: uniforms: two_side must be declared 'uniform bool two_side;'\n"


def test_a_scene_with_more_lights_than_mesa_has_exits_2_naming_it(tmp_path, capsys):
    from test_cli import many_lights

    scene = tmp_path / "nine.toml"
    scene.write_text(many_lights(9))
    status, _ = run(tmp_path, EXAMPLES / "gl21-blinn.frag", "point-sphere", str(scene))
    err = capsys.readouterr().err
    assert status == 2 and not (tmp_path / "out").exists()  # refused before anything renders
    assert err == (f"run-bench shader: {scene}: lights: 9 lights, but Mesa's GL has 8 (GL_MAX_LIGHTS), and the "
                   "shader runs under Mesa: check it on scenes of at most 8 lights\n")  # fmt: skip


def test_missing_files_exit_2_naming_them(tmp_path, capsys):
    assert run(tmp_path, tmp_path / "nowhere.frag")[0] == 2
    assert capsys.readouterr().err == f"run-bench shader: {tmp_path / 'nowhere.frag'}: no such fragment shader file\n"
    assert run(tmp_path, EXAMPLES / "gl21-blinn.frag", "no-such-scene")[0] == 2
    assert capsys.readouterr().err.startswith("run-bench shader: no-such-scene: no such scene file")


def test_the_physical_render_is_set_beside_it(tmp_path):
    out = tmp_path / "out"
    status = main([str(EXAMPLES / "gl21-blinn.frag"), "point-sphere", "--resolution", "48x48", "--physical", "4",
                   "--out", str(out), "--quiet"])  # fmt: skip
    assert status == 0
    physical = json.loads((out / "results.json").read_text())["scenes"]["point-sphere"]["physical"]
    assert physical["spp"] == 4 and physical["physical_mean"] > 0
    # GL's default attenuation (1, 0, 0) against 1/d^2 at d ~ 4: GL is brighter; the shader is GL
    assert physical["shader"]["bias_percent"] > 10
    assert physical["shader"]["bias_percent"] == pytest.approx(physical["kernel"]["bias_percent"], abs=1e-3)
    assert (out / "point-sphere" / "physical.png").is_file()


def test_the_physical_means_standard_error_takes_the_channels_as_correlated():
    from bench.scene import load_scene, with_overrides
    from bench.tools.shader.check import check_scene

    scene = with_overrides(load_scene(ROOT / "scenes" / "point-sphere.toml"), resolution=(48, 48))
    check = check_scene(scene, "point-sphere", (EXAMPLES / "gl21-blinn.frag").read_text(), physical_spp=4)
    physical = check.numbers()["physical"]
    s = check.physical.stderr[check.interior]  # (N, 3): the interior pixels' per-channel standard errors
    by_hand = np.sqrt(np.sum(s.mean(axis=-1) ** 2)) / len(s)  # a pixel's channels share their light paths
    assert physical["physical_mean_stderr"] == pytest.approx(by_hand, rel=1e-12)
    assert physical["physical_mean_stderr"] > 1.2 * np.sqrt(np.sum(s**2)) / s.size  # independent: too small


def test_the_manual_states_the_contract():
    page = (ROOT / "docs" / "shader.md").read_text()  # the page of run-bench shader
    section = page.split("## The contract", 1)[1].split("\n## ", 1)[0]
    for name in ("varying vec3 position_eye;", "varying vec3 normal_eye;", "uniform int light_count;",
                 "gl_LightSource[i]", "gl_FrontMaterial", "gl_BackMaterial", "gl_LightModel",
                 "gl_FrontLightModelProduct", "gl_FragColor", *SWITCHES):  # fmt: skip
        assert name in section, name
    for example in EXAMPLES.glob("*.frag"):
        assert example.name in page.split("## The examples", 1)[1]


def test_run_bench_dispatches_the_subcommand(tmp_path):
    from bench.cli import main as run_bench

    out = tmp_path / "out"
    argv = ["shader", str(EXAMPLES / "gl21-blinn.frag"), "point-sphere", "--physical", "0", "--out", str(out)]
    assert run_bench([*argv, "--quiet"]) == 0
    assert json.loads((out / "results.json").read_text())["passed"]


BAD_OPTIONS = [
    ["shader", "x.frag", "--physical", "many"],
    ["compare-image", "x.exr", "--scene", "point-sphere", "--seed", "1.5"],
]


@pytest.mark.parametrize("command", BAD_OPTIONS)
def test_every_subcommand_reports_a_bad_option_in_one_line(command, capsys):
    from bench.cli import main as run_bench

    with pytest.raises(SystemExit) as info:
        run_bench(command)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ("--physical" in err[0] or "--seed" in err[0]), err


def test_at_highp_and_mediump_gl21_still_matches_and_the_mistake_still_differs(tmp_path):
    """--precision, for symmetry with compare-image: wider bounds for another arithmetic, never for a wrong term."""
    for precision in ("highp", "mediump"):
        status, results = run(tmp_path, EXAMPLES / "gl21-blinn.frag", "point-sphere", "falloff-plane",
                              "--precision", precision)  # fmt: skip
        assert status == 0 and results["passed"], precision
        assert all(n["precision"] == precision and n["bias"]["passed"] for n in results["scenes"].values())
        assert precision in results["tolerance"]
        status, results = run(tmp_path, EXAMPLES / "mistake-no-attenuation.frag", "falloff-plane",
                              "--precision", precision)  # fmt: skip
        falloff = results["scenes"]["falloff-plane"]
        assert status == 1 and not falloff["bias"]["passed"] and falloff["suggested_precision"] is None, precision
