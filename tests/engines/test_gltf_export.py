"""``run-bench export``'s files in two other programs: the Khronos glTF Validator and three.js r188's GLTFLoader.

* **The validator** (npm ``gltf-validator`` 2.0.0-dev.3.10, ``tests/engines/gltf-validator``, run by its
  ``validate.cjs`` in Node): every .gltf and .glb of the example scenes has no error and no warning (measured:
  no info or hint either, KHR_lights_punctual and KHR_materials_specular validated as known extensions); and
  the validator does catch what would be wrong (a POSITION accessor whose min is not its data's, a spot's inner
  cone angle beyond its outer one), so a clean report means something.
* **three.js** (``tests/engines/threejs/gltf_lights.mjs``: GLTFLoader.parse in Node, no DOM or WebGL): the
  lights three.js makes of the file are the exported ones, as GLTFLoader maps them: the count and the type
  (PointLight, SpotLight, DirectionalLight), the world position, the direction towards its target (the spot
  direction; a directional light's -position), colour x intensity = pi x the GL diffuse, distance = the range
  (0: none), decay 2, angle = the outer cone angle and penumbra = 1 - inner / outer; one mesh per shape with its
  triangles and normals; the camera's vertical fov.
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
from bench.gl import render_gbuffer
from bench.scene import load_scene
from bench.scene.mitsuba import scene_meshes
from bench.tools.export.port import port_lights

ROOT = Path(__file__).parent.parent.parent
ENGINES = Path(__file__).parent
VALIDATOR = ENGINES / "gltf-validator"
VALIDATOR_VERSION = "2.0.0-dev.3.10"
THREE = ENGINES / "threejs"
SCENES = ("scenes/spot-square.toml", "scenes/point-sphere.toml", "examples/laws/spot-square-gltf.toml",
          "scenes/eight-lights.toml")  # fmt: skip
SUFFIXES = (".gltf", ".glb")
TYPES = {"point": "PointLight", "spot": "SpotLight", "directional": "DirectionalLight"}


def _installed(folder: Path, package: str) -> str | None:
    try:
        return str(json.loads((folder / "node_modules" / package / "package.json").read_text())["version"])
    except (OSError, ValueError, KeyError):
        return None


def node(script: Path, files: list[Path]) -> list[dict]:
    proc = subprocess.run(["node", str(script), *map(str, files)], cwd=script.parent, capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return [json.loads(line) for line in proc.stdout.splitlines()]


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[tuple[str, str], Path]:
    """Every scene of ``SCENES`` exported as .gltf and .glb, by (scene, suffix)."""
    folder = tmp_path_factory.mktemp("export")
    out = {}
    for name in SCENES:
        for suffix in SUFFIXES:
            path = folder / (Path(name).stem + suffix)
            assert run_bench(["export", str(ROOT / name), "--out", str(path), "--quiet"]) == 0
            out[(name, suffix)] = path
    return out


@pytest.fixture(scope="module")
def validator() -> Path:
    if shutil.which("node") is None:
        pytest.skip("node is not installed: run `make setup`")
    if _installed(VALIDATOR, "gltf-validator") != VALIDATOR_VERSION:
        pytest.skip(f"gltf-validator {VALIDATOR_VERSION} is not installed: run `npm ci --prefix {VALIDATOR}`")
    return VALIDATOR / "validate.cjs"


@pytest.fixture(scope="module")
def three() -> Path:
    if shutil.which("node") is None:
        pytest.skip("node is not installed: run `make setup`")
    if _installed(THREE, "three") != "0.188.0":
        pytest.skip(f"three 0.188.0 is not installed: run `npm ci --prefix {THREE}`")
    return THREE / "gltf_lights.mjs"


def test_the_validator_finds_no_error_and_no_warning(validator, exported):
    reports = node(validator, list(exported.values()))
    assert len(reports) == len(exported)
    for entry in reports:
        report = entry["report"]
        assert report["validatorVersion"] == VALIDATOR_VERSION
        issues = report["issues"]
        listed = [(m["severity"], m["code"], m.get("pointer"), m["message"]) for m in issues["messages"]]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, (entry["file"], listed)
        used = report["info"].get("extensionsUsed", [])
        assert "KHR_lights_punctual" in used, entry["file"]


def test_the_validator_does_catch_a_wrong_file(validator, exported, tmp_path):
    document = json.loads(exported[("examples/laws/spot-square-gltf.toml", ".gltf")].read_text())
    document["accessors"][0]["min"] = [-9.0, -9.0, -9.0]  # not the POSITION data's minimum
    spot = document["extensions"]["KHR_lights_punctual"]["lights"][0]["spot"]
    spot["innerConeAngle"] = spot["outerConeAngle"] + 0.1
    wrong = tmp_path / "wrong.gltf"
    wrong.write_text(json.dumps(document))
    (entry,) = node(validator, [wrong])
    codes = {m["code"] for m in entry["report"]["issues"]["messages"] if m["severity"] == 0}
    assert codes == {"ACCESSOR_MIN_MISMATCH", "KHR_LIGHTS_PUNCTUAL_LIGHT_SPOT_ANGLES"}, codes


def _exported_lights(name: str):
    scene = load_scene(ROOT / name)
    meshes = scene_meshes(scene)
    return scene, [p.light for p in port_lights(scene, meshes, render_gbuffer(scene, meshes))]


@pytest.mark.parametrize("name", SCENES)
def test_threejs_reads_the_lights_as_exported(three, exported, name):
    scene, lights = _exported_lights(name)
    loaded = node(three, [exported[(name, suffix)] for suffix in SUFFIXES])
    assert len(loaded) == 2
    for entry in loaded:
        assert entry["revision"] == "188"
        assert len(entry["lights"]) == len(lights), entry["file"]
        for light, read in zip(lights, entry["lights"]):
            kind = "directional" if light.is_directional else "spot" if light.is_spot else "point"
            assert read["type"] == TYPES[kind]
            rgb = np.array(read["colour"]) * read["intensity"]
            assert np.allclose(rgb, math.pi * np.array(light.diffuse[:3]), rtol=1e-12, atol=0), read
            if light.is_directional:
                assert np.allclose(read["direction"], -np.array(light.position[:3]) / np.linalg.norm(
                    light.position[:3]), atol=1e-12)  # fmt: skip
                continue
            assert np.allclose(read["position"], light.position[:3], atol=1e-12)
            assert read["decay"] == 2
            assert read["distance"] == pytest.approx(light.falloff.range or 0.0, rel=1e-15)
            if light.is_spot:
                spot = np.asarray(light.spot_direction) / np.linalg.norm(light.spot_direction)
                assert np.allclose(read["direction"], spot, atol=1e-12)
                assert read["angle"] == pytest.approx(math.radians(light.cone.outer_angle), rel=1e-15)
                penumbra = 1.0 - light.cone.inner_angle / light.cone.outer_angle
                assert read["penumbra"] == pytest.approx(penumbra, rel=1e-12, abs=1e-15)
        meshes = scene_meshes(scene)
        assert [m["triangles"] for m in entry["meshes"]] == [len(m.faces) for m in meshes]
        assert all(m["normals"] for m in entry["meshes"])
        (camera,) = entry["cameras"]
        assert camera["fov"] == pytest.approx(scene.camera.fov, rel=1e-12)
        assert np.allclose(camera["position"], scene.camera.eye, atol=1e-12)


def test_threejs_reads_a_gltf_law_light_exactly(three, exported):
    """The glTF-law scene's light as its file says it: intensity pi, range 8, angle 35 degrees, penumbra 3/7."""
    (entry,) = node(three, [exported[("examples/laws/spot-square-gltf.toml", ".glb")]])
    (light,) = entry["lights"]
    assert light["intensity"] == pytest.approx(math.pi) and light["colour"] == pytest.approx([1.0, 1.0, 0.9])
    assert light["distance"] == 8.0 and light["decay"] == 2
    assert light["angle"] == pytest.approx(math.radians(35.0)) and light["penumbra"] == pytest.approx(1 - 20 / 35)
