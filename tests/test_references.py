"""Renders against the committed references in reference/ (GL: tight tolerance; path traced: z-tests).

The comparisons go through the project's pytest plugin (``bench.pytest_plugin``,
the ``image_regression`` fixture), with ``compare_with_reference``'s statistics
and the rounding allowance.  ``pytest tests/test_references.py --image-regen``
rewrites the references as ``run-bench --update-references`` does (512 spp,
seed 0) and fails those tests, so that a run with it never passes unnoticed.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import bench
from bench.cli import REFERENCE_SPP
from bench.gl import render_gbuffer, rounding_variants, shade_image
from bench.io.exr import exr_layers
from bench.io.references import (
    GL_ATOL,
    GL_RTOL,
    MANIFEST,
    ReferencesError,
    compare_with_reference,
    load_reference,
    read_manifest,
    rounding_allowance,
    update_references,
)
from bench.physical import render_terms
from bench.scene import load_scene, scene_hash
from bench.scene.mitsuba import scene_meshes

ROOT = Path(__file__).parent.parent
REFERENCE = ROOT / "reference"
pytest_plugins = ["pytester"]
# The scenes with references: a user's own scene in scenes/ has none, and is not one of these tests' cases.
SCENES = sorted(ROOT / "scenes" / f"{stem}.toml" for stem in read_manifest(REFERENCE)["references"])
TEST_SPP = 32


def render_layers(scene, with_allowance=False, spp=TEST_SPP, seed=12345):
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    gl = shade_image(scene, gb, meshes=meshes)
    physical = render_terms(scene, spp, seed, meshes=meshes)
    layers = exr_layers(gl, physical)
    return (layers, rounding_allowance(scene, meshes, gb, physical)) if with_allowance else layers


def test_every_default_scene_has_a_reference():
    import subprocess

    manifest = read_manifest(REFERENCE)
    shipped = subprocess.run(["git", "ls-files", "scenes/*.toml"], cwd=ROOT, capture_output=True, text=True).stdout
    assert sorted(manifest["references"]) == sorted(Path(p).stem for p in shipped.split())  # the project's scenes
    assert all(p.is_file() for p in SCENES)
    for stem, entry in manifest["references"].items():
        assert entry["resolution"] == list(load_scene(ROOT / "scenes" / f"{stem}.toml").camera.resolution)
        assert entry["spp"] >= 256


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_render_matches_reference(path, image_regression):
    # GL layers within rtol GL_RTOL + atol GL_ATOL; path-traced layers by z-tests against the reference's variance,
    # rendered here at 32 spp with another seed.  With --image-regen: rendered as run-bench --update-references does.
    scene = load_scene(path)
    spp, seed = (REFERENCE_SPP, 0) if image_regression.regenerating else (TEST_SPP, 12345)
    layers, allowance = render_layers(scene, with_allowance=True, spp=spp, seed=seed)
    check = image_regression.check(layers, name=path.stem, reference_dir=REFERENCE, spp=spp,
                                   scene_hash=scene_hash(scene), allowance=allowance,
                                   attributes={"seed": seed, "variant": bench.variant()})  # fmt: skip
    if not image_regression.regenerating:  # with --image-regen the reference is written after the test body
        assert check.passed and {c.layer for c in check.checks} == {n for n in layers if not n.endswith(".stderr")}
    assert GL_RTOL <= 1e-5 and GL_ATOL <= 1e-6


def test_rounding_allowance_covers_another_cpu_and_still_catches_a_1e3_change(tmp_path, image_regression):
    # Another CPU rounds the float32 hits differently within the intersection error bound: simulate it by moving
    # every hit to a random point inside the bound, shade again, and compare with a reference made from the exact
    # render. The allowance must cover that, and a 1e-3 change must still fail.
    scene = load_scene(ROOT / "scenes" / "teapot-gold.toml")
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    physical = render_terms(scene, 4, 7, meshes=meshes)
    layers = exr_layers(shade_image(scene, gb, meshes=meshes), physical)
    allowance = rounding_allowance(scene, meshes, gb, physical)
    update_references([("t", layers, {"scene_hash": "h", "spp": 4, "seed": 7, "variant": "x"})], tmp_path)

    variants, _ = rounding_variants(gb, meshes)
    rng = np.random.default_rng(3)
    pick = rng.integers(0, len(variants), gb.hit.shape)
    f = rng.uniform(0.0, 1.0, gb.hit.shape)[..., None]

    def moved(field):
        target = np.choose(pick[..., None], [getattr(v, field) for v in variants])
        return getattr(gb, field) + f * (target - getattr(gb, field))

    normal = moved("normal")
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-30)
    other = dataclasses.replace(gb, barycentric=moved("barycentric"), position=moved("position"), normal=normal)
    other_layers = exr_layers(shade_image(scene, other, meshes=meshes), physical)
    assert np.abs(other_layers["gl.diffuse"] - layers["gl.diffuse"]).max() > GL_ATOL  # the move shows
    compare = dict(name="t", reference_dir=tmp_path, scene_hash="h", spp=4, allowance=allowance)
    check = image_regression.compare(other_layers, **compare)  # compare: a reference of this test's own making
    assert check.passed, "\n".join(check.failures())
    changed = dict(other_layers, **{"gl.diffuse": other_layers["gl.diffuse"] * 1.001})
    failed = {c.layer for c in image_regression.compare(changed, **compare).checks if not c.passed}
    assert failed == {"gl.diffuse"}


def copy_references(tmp_path: Path, stem: str) -> Path:
    ref = tmp_path / "reference"
    ref.mkdir()
    entry = read_manifest(REFERENCE)["references"][stem]
    shutil.copy(REFERENCE / entry["file"], ref / entry["file"])
    (ref / MANIFEST).write_text(json.dumps({"schema": "bench-references/1", "references": {stem: entry}}))
    return ref


def test_a_changed_render_is_caught(image_regression):
    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    layers = render_layers(scene)
    layers["gl.diffuse"] = layers["gl.diffuse"] * 1.001
    layers["phys.total"] = layers["phys.total"] * 1.05
    check = image_regression.compare(layers, name="point-sphere", reference_dir=REFERENCE, spp=TEST_SPP,
                                     scene_hash=scene_hash(scene))  # fmt: skip
    failed = {c.layer for c in check.checks if not c.passed}
    assert {"gl.diffuse", "phys.total"} <= failed


def test_corrupt_or_mismatched_references_fail_clearly(tmp_path):
    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    ref = copy_references(tmp_path, "point-sphere")
    with pytest.raises(ReferencesError, match="different version of scene"):
        load_reference(ref, "point-sphere", "0123456789abcdef")
    with pytest.raises(ReferencesError, match="no reference for scene"):
        load_reference(ref, "teapot-gold")
    small = {name: img[:8, :8] for name, img in render_layers(scene).items()}
    with pytest.raises(ReferencesError, match="render at the reference's resolution"):
        compare_with_reference("point-sphere", small, ref, scene_hash(scene), TEST_SPP)
    exr = ref / "point-sphere.exr"
    exr.write_bytes(exr.read_bytes()[:1000])
    with pytest.raises(ReferencesError, match="checksum"):
        load_reference(ref, "point-sphere")
    (ref / MANIFEST).write_text("{not json")
    with pytest.raises(ReferencesError, match="malformed manifest"):
        read_manifest(ref)


def test_update_references_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    layers = {"gl.total": rng.random((6, 5, 3), dtype=np.float32), "phys.total": rng.random((6, 5, 3), np.float32),
              "phys.total.stderr": np.full((6, 5, 3), 0.01, np.float32)}  # fmt: skip
    update_references([("x", layers, {"scene_hash": "h", "spp": 4, "seed": 1, "variant": "llvm_ad_rgb"})], tmp_path)
    back, entry = load_reference(tmp_path, "x", "h")
    np.testing.assert_array_equal(back["gl.total"], layers["gl.total"])  # deterministic layers: float32
    np.testing.assert_allclose(back["phys.total"], layers["phys.total"], rtol=2**-11)  # Monte Carlo: half floats
    assert entry["resolution"] == [5, 6] and entry["spp"] == 4


REGEN = """
import bench
from pathlib import Path
from bench.scene import load_scene, scene_hash
from test_references import render_layers

SCENE_FILE = Path(SCENE_PATH)


def test_render_matches_reference(image_regression):
    scene = load_scene(SCENE_FILE)
    layers, allowance = render_layers(scene, with_allowance=True, spp=8, seed=0)  # as --update-references --spp 8
    image_regression.check(layers, name=SCENE_FILE.stem, reference_dir=Path(REF_DIR), spp=8,
                           scene_hash=scene_hash(scene), allowance=allowance,
                           attributes={"seed": 0, "variant": bench.variant()})
"""


def test_image_regen_writes_what_update_references_writes(tmp_path, pytester):
    """The same scene, spp and seed through ``run-bench --update-references`` and through this module's test with
    ``--image-regen``: the same EXR, byte for byte (so the same checksum), and the same manifest entry."""
    import subprocess
    import sys

    (tmp_path / "scenes").mkdir()
    shutil.copy(ROOT / "scenes" / "point-sphere.toml", tmp_path / "scenes")
    argv = [sys.executable, "-m", "bench.cli", "point-sphere", "--update-references", "--spp", "8", "--out", "out"]
    proc = subprocess.run([*argv, "--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    regen = tmp_path / "regen"
    pytester.syspathinsert(Path(__file__).parent)
    pytester.makepyfile(test_regen=REGEN.replace("SCENE_PATH", repr(str(tmp_path / "scenes" / "point-sphere.toml")))
                        .replace("REF_DIR", repr(str(regen))))  # fmt: skip
    pytester.runpytest("-q", "--image-regen").assert_outcomes(failed=1)
    ours, theirs = (read_manifest(d)["references"]["point-sphere"] for d in (regen, tmp_path / "reference"))
    assert ours == theirs  # file, sha256, layers, resolution, scene hash, spp, seed, variant
    assert (regen / "point-sphere.exr").read_bytes() == (tmp_path / "reference" / "point-sphere.exr").read_bytes()
