"""Bad input of every kind through the real command line: exit 2, one printable bounded line naming the file and
the key (or the option), nothing written; and a camera that sees nothing completes with a warning.

The cases are the corpus in ``tests/bad_inputs/`` (``cases.toml`` says how to read it).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from bench.analysis.equivalence import check_equivalence
from bench.base.limits import MAX_TRIANGLES, SEED_BOUND
from bench.base.messages import LINE_LIMIT, key, one_line, shown, shown_path
from bench.base.terms import Estimate
from bench.cli import SUBCOMMANDS, main
from bench.compare.comparison import compare_term
from bench.gl.kernel import light_vertices
from bench.io.references import ReferencesError, check_reference, read_manifest
from bench.physical import render_terms
from bench.run import resources
from bench.run.scene import NO_SURFACE, run_scene
from bench.scene import Light, LightModel, Material, SceneError, load_scene, scene_hash

ROOT = Path(__file__).parent.parent
CORPUS = Path(__file__).parent / "bad_inputs"
CASES = tomllib.loads((CORPUS / "cases.toml").read_text(encoding="utf-8"))["case"]
REFERENCE = ROOT / "reference"


def filled(text: str) -> str:
    return text.format(corpus=CORPUS, root=ROOT)


def install_reference(work: Path, case: dict) -> None:
    """reference/ in the working folder: the case's manifest beside the project's point-sphere.exr."""
    ref = work / "reference"
    ref.mkdir()
    exr = ref / "point-sphere.exr"
    shutil.copy(REFERENCE / "point-sphere.exr", exr)
    if case.get("exr") == "truncated":
        exr.write_bytes(exr.read_bytes()[:1000])
    real = read_manifest(REFERENCE)["references"]["point-sphere"]
    text = (CORPUS / "manifests" / case["manifest"]).read_text(encoding="utf-8")
    text = text.replace("@sha256@", real["sha256"]).replace("@scene_hash@", real["scene_hash"])
    text = text.replace("@file_sha256@", hashlib.sha256(exr.read_bytes()).hexdigest())
    (ref / "manifest.json").write_text(text, encoding="utf-8")


def run_cli(args: list[str]) -> int:
    try:
        return main(args)
    except SystemExit as stop:  # argparse's errors exit through SystemExit
        return stop.code


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_bad_input_is_one_line_naming_file_and_key(case, tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    if "manifest" in case:
        install_reference(work, case)
    if "memory" in case:
        monkeypatch.setattr(resources, "available_bytes", lambda: case["memory"])
    before = sorted(p.relative_to(work) for p in work.rglob("*"))
    out = tmp_path / "out"

    code = run_cli([*(filled(a) for a in case["args"]), "--out", str(out), "--quiet"])

    captured = capsys.readouterr()
    assert code == 2, captured.err
    assert captured.out == ""
    lines = captured.err.split("\n")
    assert len(lines) == 2 and lines[1] == "", f"not one line: {captured.err!r}"
    line = lines[0]
    assert line.isprintable(), repr(line)
    assert len(line) <= LINE_LIMIT, len(line)
    subcommand = case["args"][0] if case["args"][0] in SUBCOMMANDS else ""
    assert line.startswith(f"run-bench {subcommand}".rstrip() + ": ")
    for wanted in case["expect"]:
        assert filled(wanted) in line, f"{filled(wanted)!r} not in {line!r}"
    for unwanted in case.get("forbid", []):
        assert unwanted not in line, line
    assert not out.exists()  # nothing written, not even the folder
    assert sorted(p.relative_to(work) for p in work.rglob("*")) == before


def test_the_corpus_has_a_file_for_every_scene_case():
    used = {Path(filled(a)) for c in CASES for a in c["args"] if a.startswith("{corpus}/scenes/")}
    good = {CORPUS / "scenes" / n for n in ("bom.toml", "empty-view-away.toml", "empty-view-far.toml")}
    assert used | good == set((CORPUS / "scenes").glob("*.toml"))  # no file without its case
    assert all(p.stat().st_size < 64 << 10 for p in CORPUS.rglob("*") if p.is_file())  # each file small


def test_a_utf8_byte_order_mark_is_accepted():
    path = CORPUS / "scenes" / "bom.toml"
    assert path.read_bytes().startswith(b"\xef\xbb\xbf")
    assert load_scene(path).shapes[0].type == "sphere"


def test_the_empty_view_completes_with_a_warning(tmp_path):
    # Subprocesses: before the fix a camera that sees nothing aborted the interpreter (SIGABRT in Dr.Jit).
    scenes = [str(CORPUS / "scenes" / f"empty-view-{k}.toml") for k in ("away", "far")]
    out = tmp_path / "out"
    args = [sys.executable, "-m", "bench.cli", *scenes, "--out", str(out), "--resolution", "8x8", "--spp", "2"]
    proc = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("run-bench: warning:")]
    assert len(warnings) == 2 and all("camera: the camera sees no surface" in w for w in warnings), proc.stderr
    results = json.loads((out / "results.json").read_text())
    for entry in results["scenes"]:
        assert entry["withheld"] == NO_SURFACE
        assert entry["metrics"] is None and entry["ladder"] is None and entry["equivalence"]["passed"]
    quiet = subprocess.run([*args[:3], scenes[0], "--check-equivalence", "--resolution", "8x8", "--quiet"],
                           capture_output=True, text=True, cwd=tmp_path, timeout=300)  # fmt: skip
    assert (quiet.returncode, quiet.stderr) == (0, "")


def test_light_vertices_of_no_vertices():
    empty = np.zeros((0, 3))
    lit = light_vertices(empty, empty, [Light(position=(1.0, 2.0, 3.0, 1.0))], Material(), LightModel(two_side=True),
                         back_facing=np.zeros(0, bool), visibility=np.zeros((0, 1)))  # fmt: skip
    assert set(lit) == {"emission", "ambient", "diffuse", "specular", "total"}
    assert all(v.shape == (0, 3) and v.dtype == np.float32 for v in lit.values())


@pytest.mark.parametrize("seed", [-1, SEED_BOUND, 2**64, 1.5, True])
def test_library_functions_that_take_a_seed_refuse_one_out_of_range(seed):
    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    image = np.zeros((2, 2, 3))
    for call in (
        lambda: run_scene(scene, "point-sphere", spp=2, seed=seed),
        lambda: render_terms(scene, 2, seed),
        lambda: check_equivalence(scene, seed=seed),
        lambda: compare_term(image, Estimate(image, image), np.ones((2, 2), bool), seed=seed),
    ):
        with pytest.raises(ValueError, match=r"^seed: must be an integer with 0 <= seed < 2\^31"):
            call()


def test_run_scene_refuses_one_sample_per_pixel():
    with pytest.raises(ValueError, match=r"^spp: .*2 samples"):
        run_scene(load_scene(ROOT / "scenes" / "point-sphere.toml"), "point-sphere", spp=1)


def test_every_committed_reference_passes_the_up_front_check():
    for path in sorted((ROOT / "scenes").glob("*.toml")):
        scene = load_scene(path)
        entry = check_reference(REFERENCE, path.stem, scene_hash(scene), scene.camera.resolution)
        assert entry["resolution"] == list(scene.camera.resolution)
    with pytest.raises(ReferencesError, match="the reference is 256x256, the render would be 40x30"):
        check_reference(REFERENCE, "point-sphere", "any", (40, 30))


def test_memory_estimate_grows_with_pixels_lanes_and_triangles():
    small = resources.estimate_bytes((64, 64), 64, 1000)
    assert resources.estimate_bytes((128, 128), 64, 1000) > small
    assert resources.estimate_bytes((64, 64), 512, 1000) > small  # more lanes per wavefront
    assert resources.estimate_bytes((64, 64), 64, MAX_TRIANGLES) > small
    assert resources.check_memory("x.toml", (64, 64), 64, 1000, available=1 << 40) == small
    with pytest.raises(SceneError, match=r"^x\.toml: camera\.resolution: .*--resolution \d+x\d+"):
        resources.check_memory("x.toml", (4096, 4096), 64, 1000, available=4 << 30)
    assert (resources.available_bytes() or 1) > 0


def test_messages_stay_bounded_and_printable():
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    for value in (deep, list(range(1_000_000)), "x\n\x1b[2J" * 1000, 10**5000, {"a\nb": [1e300] * 100}, b"\x00"):
        text = shown(value)
        assert text.isprintable() and len(text) <= 80, text
    assert shown([1, 2.5, True, "a"]) == "[1, 2.5, true, 'a']"
    assert key("shapes") == "shapes" and key("a b") == '"a b"' and key("a\nb") == '"a\\nb"'
    assert shown_path("/x/" + "d" * 1000 + "/scene.toml").endswith("/scene.toml")
    assert one_line("a\nb\x1b" + "c" * 1000).startswith("a\\nb\\x1bccc") and len(one_line("c" * 1000)) == LINE_LIMIT


def test_a_scene_built_in_code_is_held_to_the_same_ranges():
    """run_scene checks what the loader checks: a light at 1e30 gave NaN images and a full report."""
    import dataclasses

    from bench.run.scene import run_scene
    from bench.scene import SceneError, load_scene, with_overrides

    scene = with_overrides(load_scene(ROOT / "scenes" / "point-sphere.toml"), resolution=(8, 8))
    far = dataclasses.replace(scene.lights[0], position=(1e30, 0.0, 0.0, 1.0))
    with pytest.raises(SceneError, match=r"lights\[0\]\.position"):
        run_scene(dataclasses.replace(scene, lights=(far,)), "point-sphere", spp=2)
