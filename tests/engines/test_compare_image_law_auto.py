"""``run-bench compare-image IMAGE --scene S --law auto``: three.js r188's own render is explained by three.js's laws.

The scene is ``engines.threejs_scene.FLOOR`` with the point light's decay at three.js's default (2), so that
every engine whose laws take a range and an inner angle is compared; three.js renders it at the scene's
resolution (``oracle_scene``) and the image is written as a float32 EXR.  ``--law auto`` tries each engine's
pair of laws and names three.js's, the only one whose check passes.  The image is held to ``--precision
highp``: SwiftShader snaps vertices to its sub-pixel grid, so the difference is a sample point moved by up to
1/104 pixel (``test_threejs_laws``), beyond float32's 1/128 pixel on a few pixels (at float32 three.js's laws
are still the closest, 99.9 % of the pixels within) and within highp's 1/32.

Without three.js: the kernel's own image of a GL scene is explained by GL's laws (every other engine is
skipped: GL's attenuation and spot have no counterpart in their laws), and bad ``--law`` values are bad
input, one line, nothing written.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.cli import main
from bench.gl import shade_image
from bench.laws import ENGINES
from bench.scene import load_scene
from bench.tools.compare_image.check import LawMismatch, engine_scene, law_variants
from engines.threejs_scene import oracle_scene, write_floor_scene

ROOT = Path(__file__).parent.parent.parent
# the engines whose laws cannot take the floor's lights: GL's (a range), no inner angle, no range
SKIPPED = {"gl": "GL's attenuation", "godot": "no inner angle", "babylon-standard": "no inner angle",
           "babylon-physical": "no range"}  # fmt: skip


def write_exr(path: Path, rgb: np.ndarray) -> Path:
    """An EXR as most renderers write it: channels R, G, B, float32."""
    import OpenEXR

    channels = {c: np.ascontiguousarray(rgb[..., i], dtype=np.float32) for i, c in enumerate("RGB")}
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, channels) as f:
        f.write(str(path))
    return path


def compare_image(*args: str | Path) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "bench.cli", "compare-image", *map(str, args)]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def three_image(threejs, tmp_path_factory) -> tuple[Path, Path]:
    """(the scene file, three.js's render of it as an EXR)."""
    folder = tmp_path_factory.mktemp("threejs")
    scene_path = write_floor_scene(folder)
    render = threejs(oracle_scene(load_scene(scene_path)))
    return scene_path, write_exr(folder / "three.exr", render.rgb)


def test_law_auto_names_threejs_for_three_js_s_own_render(three_image, tmp_path):
    scene_path, image = three_image
    out = tmp_path / "out"
    proc = compare_image(image, "--scene", scene_path, "--law", "auto", "--precision", "highp", "--spp", "0",
                         "--out", out)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "threejs-floor        threejs explains the image" in proc.stdout
    for engine in ENGINES:  # every engine's line: its share within, or why it was skipped
        assert f"  {engine:18s} " in proc.stdout
    results = json.loads((out / "results.json").read_text())
    assert results["law"] == "auto" and results["best_law"] == "threejs" and results["reported_law"] == "threejs"
    assert results["passed"] is True and results["precision"] == "highp"
    laws = results["laws"]
    assert list(laws) == list(ENGINES)
    assert laws["threejs"]["within_tolerance"] == 1.0 and laws["threejs"]["passed"] is True
    for engine, why in SKIPPED.items():
        assert why in laws[engine]["skipped"], (engine, laws[engine])
    compared = [e for e in ENGINES if e not in SKIPPED and e != "threejs"]
    assert len(compared) == 7
    for engine in compared:  # glTF's W1, the others' W2 / d^2 with the squared-linear cone, three.js's legacy law
        assert not laws[engine]["passed"] and laws[engine]["within_tolerance"] < 0.8, (engine, laws[engine])
        assert laws[engine]["worst_times_tolerance"] > 30  # measured: 62 (the cone alone: W2 / d^2 is three.js's)
    page = (out / "index.html").read_text()
    assert "threejs explains the image" in page and "skipped: lights[1].cone.inner_angle" in page


def test_at_float32_three_js_s_laws_are_the_closest(three_image, tmp_path):
    """float32's 1/128 pixel is tighter than SwiftShader's snapping: whether or not all pixels pass, three.js's
    laws hold the most of them (the report's figures are theirs)."""
    scene_path, image = three_image
    out = tmp_path / "out"
    proc = compare_image(image, "--scene", scene_path, "--law", "auto", "--spp", "0", "--out", out)
    assert proc.returncode in (0, 1), proc.stderr
    results = json.loads((out / "results.json").read_text())
    assert results["reported_law"] == "threejs" and results["best_law"] in ("threejs", None)
    assert results["laws"]["threejs"]["within_tolerance"] > 0.99
    assert results["passed"] is (proc.returncode == 0) is (results["best_law"] == "threejs")


def test_law_threejs_alone_matches_and_law_gltf_alone_differs(three_image, tmp_path):
    scene_path, image = three_image
    for law, status in (("threejs", 0), ("gltf", 1)):
        out = tmp_path / law
        proc = compare_image(image, "--scene", scene_path, "--law", law, "--precision", "highp", "--spp", "0",
                             "--out", out)  # fmt: skip
        assert proc.returncode == status, proc.stdout + proc.stderr
        results = json.loads((out / "results.json").read_text())
        assert results["law"] == law and list(results["laws"]) == [law]
        assert results["best_law"] == (law if status == 0 else None)


def run(*args: str | Path) -> int:
    try:
        return main(["compare-image", *map(str, args)])
    except SystemExit as exit:  # argparse's errors
        return int(exit.code)


def test_an_unknown_law_exits_2_with_one_line_listing_the_allowed(tmp_path, capsys):
    out = tmp_path / "out"
    assert run(tmp_path / "any.exr", "--scene", "point-sphere", "--law", "bogus", "--out", out) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("run-bench compare-image: --law: ")
    assert "'bogus'" in err and all(f"'{name}'" in err for name in ("auto", *ENGINES))
    assert not out.exists()


def test_a_law_that_cannot_take_the_lights_exits_2_naming_the_key(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    scene_path = write_floor_scene(tmp_path)
    image = write_exr(tmp_path / "black.exr", np.zeros((72, 96, 3)))
    out = tmp_path / "out"
    assert run(image, "--scene", scene_path, "--law", "godot", "--spp", "0", "--out", out) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "--law godot: lights[1].cone.inner_angle: godot's cone has no inner angle (the light's is 20 degrees)" in err
    assert not out.exists()


def test_law_auto_on_a_gl_scene_names_gl_for_the_kernels_own_image(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    image = write_exr(tmp_path / "kernel.exr", shade_image(load_scene(ROOT / "scenes" / "spot-square.toml"))["total"])
    out = tmp_path / "out"
    assert run(image, "--scene", "spot-square", "--law", "auto", "--spp", "0", "--out", out) == 0
    assert "spot-square          gl explains the image" in capsys.readouterr().out
    results = json.loads((out / "results.json").read_text())
    assert results["best_law"] == "gl" and results["laws"]["gl"]["within_tolerance"] == 1.0
    for engine in ENGINES[1:]:
        assert "GL's attenuation (constant, linear, quadratic) has no counterpart" in results["laws"][engine]["skipped"]


def test_engine_scene_keeps_range_angles_and_a_decay_it_sets(tmp_path):
    scene = load_scene(write_floor_scene(tmp_path, point_decay=1.5))
    godot = law_variants(scene, "godot")[0]
    assert godot[0] == "godot" and godot[1] is None and "no inner angle" in godot[2]
    three = engine_scene(scene, "threejs")
    assert three.lights == scene.lights  # its own laws: the same lights
    legacy = engine_scene(scene, "threejs-legacy")
    point, spot = legacy.lights
    assert (point.falloff.NAME, point.falloff.range, point.falloff.decay) == ("threejs-legacy", 3.0, 1.5)
    assert (spot.falloff.range, spot.falloff.decay) == (6.0, 2.0)  # left at three.js's default: the law's default
    assert (spot.cone.NAME, spot.cone.inner_angle, spot.cone.outer_angle) == ("threejs-legacy", 20.0, 35.0)
    assert point.cone == scene.lights[0].cone and point.position == scene.lights[0].position  # a point light: no cone
    with pytest.raises(LawMismatch, match=r"lights\[0\]\.falloff\.decay: gltf's distance law has no decay"):
        engine_scene(scene, "gltf")
    gltf = engine_scene(load_scene(write_floor_scene(tmp_path, stem="decay-2")), "gltf")  # decay 2: not set
    assert [light.falloff.NAME for light in gltf.lights] == ["gltf", "gltf"] and gltf.lights[1].cone.NAME == "gltf"
