"""A glTF written elsewhere, in its own style: three.js r188's GLTFExporter, read by the testbench's glTF reader.

``threejs/export_scene.mjs`` builds a scene as a three.js user does (a rotated plane, a sphere and a box in a
rotated and scaled group, MeshStandardMaterial, a PointLight with a distance, a SpotLight whose target is its
child, a PerspectiveCamera that looks at the props) and writes it with GLTFExporter as .gltf (buffers embedded
as data: URIs) and .glb, printing what three.js itself says of its objects.  The exporter's own style differs
from the testbench's writer: every node has a ``matrix`` (no TRS), the spot's target is a child node of its
own, the camera carries ``aspectRatio`` and ``znear``/``zfar``, the buffers are embedded.  The reader must give
back, from both files:

* the lights at three.js's world positions (1e-12: the matrices are JSON doubles), the spot's direction
  towards its target, GL diffuse = colour x intensity / pi (``docs/gltf.md``'s mapping), range = distance,
  the cone's outer angle and inner = outer (1 - penumbra), in degrees;
* every mesh's triangles, with three.js's world bounds (1e-6 of the scene's size: positions are float32);
* the camera's position, direction and vertical fov, its aspect as the resolution's;

and the model runs end to end: ``run-bench`` on the .glb passes its equivalence check and Mesa's image check.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bench.cli import main as run_bench
from bench.scene.imported import load_scene_or_model
from bench.scene.mitsuba import scene_meshes

THREE = Path(__file__).parent / "threejs"
SUFFIXES = (".gltf", ".glb")


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[dict, dict[str, Path]]:
    """(what three.js built, {suffix: file}) from GLTFExporter."""
    if shutil.which("node") is None:
        pytest.skip("node is not installed: run `make setup`")
    package = THREE / "node_modules" / "three" / "package.json"
    if not package.is_file() or json.loads(package.read_text())["version"] != "0.188.0":
        pytest.skip(f"three 0.188.0 is not installed: run `npm ci --prefix {THREE}`")
    folder = tmp_path_factory.mktemp("threejs-export")
    proc = subprocess.run(["node", "export_scene.mjs", str(folder)], cwd=THREE, capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    built = json.loads(proc.stdout.splitlines()[-1])
    assert built["revision"] == "188" and built["warnings"] == []  # the exporter kept every light's direction
    return built, {suffix: folder / f"threejs-room{suffix}" for suffix in SUFFIXES}


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_the_lights_are_three_js_lights(exported, suffix):
    built, files = exported
    scene = load_scene_or_model(files[suffix])
    assert len(scene.lights) == len(built["lights"]) == 2
    for light, want in zip(scene.lights, built["lights"]):
        assert light.position[3] == 1.0
        np.testing.assert_allclose(light.position[:3], want["position"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(light.diffuse[:3], np.array(want["rgb"]) / math.pi, rtol=1e-12, atol=0)
        assert light.falloff.NAME == "gltf" and light.falloff.range == want["distance"]
        assert want["decay"] == 2  # the glTF law's own: three.js's default since r147
        if want["type"] == "SpotLight":
            assert light.cone.NAME == "gltf"
            np.testing.assert_allclose(light.spot_direction, want["direction"], rtol=0, atol=1e-12)
            assert light.cone.outer_angle == pytest.approx(math.degrees(want["outer"]), rel=1e-12)
            assert light.cone.inner_angle == pytest.approx(math.degrees(want["inner"]), rel=1e-12)
        else:
            assert not light.is_spot


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_the_meshes_and_the_camera_are_three_js_ones(exported, suffix):
    built, files = exported
    scene = load_scene_or_model(files[suffix])
    meshes = scene_meshes(scene)
    assert sorted(len(m.faces) for m in meshes) == sorted(m["triangles"] for m in built["meshes"])
    size = 8.0  # the floor's width: the scene's extent
    for mesh in meshes:
        low, high = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
        want = next(m for m in built["meshes"] if m["triangles"] == len(mesh.faces))
        np.testing.assert_allclose(low, want["bounds"][0], rtol=0, atol=1e-6 * size)
        np.testing.assert_allclose(high, want["bounds"][1], rtol=0, atol=1e-6 * size)
    camera, want = scene.camera, built["camera"]
    np.testing.assert_allclose(camera.eye, want["position"], rtol=0, atol=1e-12)
    direction = np.subtract(camera.target, camera.eye)
    np.testing.assert_allclose(direction / np.linalg.norm(direction), want["direction"], rtol=0, atol=1e-12)
    assert camera.fov == pytest.approx(want["fov"], rel=1e-12)
    width, height = camera.resolution
    assert abs(width / height - want["aspect"]) <= 0.5 / height  # the aspect, to a whole pixel


def test_the_model_runs_end_to_end(exported, tmp_path):
    _, files = exported
    out = tmp_path / "out"
    assert run_bench([str(files[".glb"]), "--resolution", "64x48", "--spp", "4", "--out", str(out), "--quiet"]) == 0
    (entry,) = json.loads((out / "results.json").read_text())["scenes"]
    assert entry["equivalence"]["passed"] and entry["opengl"]["passed"]
    assert entry["opengl"]["interior_pixels"] > 1000
