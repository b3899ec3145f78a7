"""Renders against the committed references in reference/ (GL: tight tolerance; path traced: z-tests)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from bench.gbuffer import render_gbuffer, scene_meshes
from bench.gl import shade_image
from bench.physical import render_terms
from bench.pipeline import exr_layers
from bench.references import (
    GL_ATOL,
    GL_RTOL,
    MANIFEST,
    ReferenceError,
    compare_with_reference,
    load_reference,
    read_manifest,
    update_references,
)
from bench.render import scene_hash
from bench.scene import load_scene

ROOT = Path(__file__).parent.parent
REFERENCE = ROOT / "reference"
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
TEST_SPP = 32


def render_layers(scene):
    meshes = scene_meshes(scene)
    gl = shade_image(scene, render_gbuffer(scene, meshes), meshes=meshes)
    return exr_layers(gl, render_terms(scene, TEST_SPP, 12345, meshes=meshes))


def test_every_default_scene_has_a_reference():
    manifest = read_manifest(REFERENCE)
    assert sorted(manifest["references"]) == sorted(p.stem for p in SCENES)
    for stem, entry in manifest["references"].items():
        assert entry["resolution"] == list(load_scene(ROOT / "scenes" / f"{stem}.toml").camera.resolution)
        assert entry["spp"] >= 256


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_render_matches_reference(path):
    # GL layers within rtol GL_RTOL + atol GL_ATOL; path-traced layers by z-tests against the reference's variance,
    # rendered here at 32 spp with another seed.
    scene = load_scene(path)
    check = compare_with_reference(path.stem, render_layers(scene), REFERENCE, scene_hash(scene), TEST_SPP)
    assert check.passed, "\n".join(check.failures())
    assert GL_RTOL <= 1e-5 and GL_ATOL <= 1e-6


def copy_references(tmp_path: Path, stem: str) -> Path:
    ref = tmp_path / "reference"
    ref.mkdir()
    entry = read_manifest(REFERENCE)["references"][stem]
    shutil.copy(REFERENCE / entry["file"], ref / entry["file"])
    (ref / MANIFEST).write_text(json.dumps({"schema": "bench-references/1", "references": {stem: entry}}))
    return ref


def test_a_changed_render_is_caught(tmp_path):
    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    layers = render_layers(scene)
    layers["gl.diffuse"] = layers["gl.diffuse"] * 1.001
    layers["phys.total"] = layers["phys.total"] * 1.05
    check = compare_with_reference("point-sphere", layers, REFERENCE, scene_hash(scene), TEST_SPP)
    failed = {c.layer for c in check.checks if not c.passed}
    assert {"gl.diffuse", "phys.total"} <= failed


def test_corrupt_or_mismatched_references_fail_clearly(tmp_path):
    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    ref = copy_references(tmp_path, "point-sphere")
    with pytest.raises(ReferenceError, match="different version of scene"):
        load_reference(ref, "point-sphere", "0123456789abcdef")
    with pytest.raises(ReferenceError, match="no reference for scene"):
        load_reference(ref, "teapot-gold")
    small = {name: img[:8, :8] for name, img in render_layers(scene).items()}
    with pytest.raises(ReferenceError, match="render at the reference's resolution"):
        compare_with_reference("point-sphere", small, ref, scene_hash(scene), TEST_SPP)
    exr = ref / "point-sphere.exr"
    exr.write_bytes(exr.read_bytes()[:1000])
    with pytest.raises(ReferenceError, match="checksum"):
        load_reference(ref, "point-sphere")
    (ref / MANIFEST).write_text("{not json")
    with pytest.raises(ReferenceError, match="malformed manifest"):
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
