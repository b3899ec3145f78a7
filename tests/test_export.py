"""``run-bench export``: the glTF it writes (read back here by a decoder of its own), the port's fit, bad input.

The files are decoded by ``decode`` below, written from the glTF 2.0 specification (GLB header and chunks, a
.gltf's base64 data: URI, accessors by bufferView, byteOffset and componentType), not by the testbench's writer
or reader, so that a writer bug is not read back by the same mistake.  The round trip through the testbench's
own glTF reader (``bench.scene.imported``) is the last test.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

import bench  # noqa: F401  (selects the variant)
from bench.cli import main as run_bench
from bench.gl import light_images, render_gbuffer
from bench.laws import GLAttenuation, GLSpot
from bench.laws.cones import GLTFCone
from bench.laws.windowed import GLTFSpec
from bench.scene import Light, load_scene
from bench.scene.gltf_export import roughness
from bench.scene.loader import scene_from_dict
from bench.scene.mitsuba import scene_meshes
from bench.tools.export.port import TERMS, port_lights, residual_percent

ROOT = Path(__file__).parent.parent
SPOT_GLTF = ROOT / "examples" / "laws" / "spot-square-gltf.toml"
SPOT_GL = ROOT / "scenes" / "spot-square.toml"
COMPONENTS = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}
WIDTHS = {"SCALAR": 1, "VEC3": 3}


def decode(path: Path) -> tuple[dict, bytes]:
    """A glTF file's JSON document and its one buffer's bytes (specification 4.4 GLB, 3.6.1 data: URIs)."""
    data = path.read_bytes()
    if data[:4] == b"glTF":
        _, version, length = struct.unpack_from("<III", data, 0)
        assert version == 2 and length == len(data)
        json_length, json_type = struct.unpack_from("<II", data, 12)
        assert json_type == 0x4E4F534A and json_length % 4 == 0
        document = json.loads(data[20 : 20 + json_length])
        rest = 20 + json_length
        binary = b""
        if rest < len(data):
            bin_length, bin_type = struct.unpack_from("<II", data, rest)
            assert bin_type == 0x004E4942 and bin_length % 4 == 0
            binary = data[rest + 8 : rest + 8 + bin_length]
        return document, binary
    document = json.loads(data)
    binary = b""
    if document.get("buffers"):
        prefix = "data:application/octet-stream;base64,"
        uri = document["buffers"][0]["uri"]
        assert uri.startswith(prefix)
        binary = base64.b64decode(uri[len(prefix) :])
    return document, binary


def accessor(document: dict, binary: bytes, index: int) -> np.ndarray:
    a = document["accessors"][index]
    view = document["bufferViews"][a["bufferView"]]
    dtype = np.dtype(COMPONENTS[a["componentType"]]).newbyteorder("<")
    width = WIDTHS[a["type"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    assert start % dtype.itemsize == 0
    values = np.frombuffer(binary, dtype=dtype, count=a["count"] * width, offset=start)
    return values.reshape(a["count"], width) if width > 1 else values


def rotate(q: list[float], v) -> np.ndarray:
    """The unit quaternion [x, y, z, w] applied to v (v' = q v q*)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=np.float64)
    return 2 * np.dot(u, v) * u + (w * w - np.dot(u, u)) * v + 2 * w * np.cross(u, v)


def export(tmp_path: Path, scene: str | Path, name: str, *extra: str) -> tuple[int, Path]:
    out = tmp_path / name
    status = run_bench(["export", str(scene), "--out", str(out), "--quiet", *extra])
    return status, out


def lights_of(document: dict) -> list[dict]:
    return document["extensions"]["KHR_lights_punctual"]["lights"]


def light_nodes(document: dict) -> dict[int, dict]:
    return {n["extensions"]["KHR_lights_punctual"]["light"]: n for n in document["nodes"] if "extensions" in n}


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_a_gltf_law_scene_goes_out_exactly_with_its_geometry_and_camera(tmp_path, suffix):
    status, out = export(tmp_path, SPOT_GLTF, "spot" + suffix)
    assert status == 0
    document, binary = decode(out)
    assert document["asset"] == {"version": "2.0", "generator": "run-bench export"}
    assert "KHR_lights_punctual" in document["extensionsUsed"]
    scene = load_scene(SPOT_GLTF)
    (light,) = lights_of(document)
    source = scene.lights[0]
    assert light["type"] == "spot"
    assert light["intensity"] == pytest.approx(math.pi * 1.0, rel=1e-15)
    assert np.allclose(np.array(light["color"]) * light["intensity"] / math.pi, source.diffuse[:3], rtol=1e-14)
    assert light["range"] == 8.0
    assert light["spot"]["innerConeAngle"] == pytest.approx(math.radians(20.0), rel=1e-15)
    assert light["spot"]["outerConeAngle"] == pytest.approx(math.radians(35.0), rel=1e-15)
    assert light["extras"]["run-bench"]["how"] == "exact"
    assert light["extras"]["run-bench"]["residual_percent"] == pytest.approx(0.0, abs=1e-5)
    node = light_nodes(document)[0]
    assert node["translation"] == pytest.approx([0.0, 2.5, 0.5])
    spot = np.asarray(source.spot_direction) / np.linalg.norm(source.spot_direction)
    assert np.allclose(rotate(node["rotation"], [0, 0, -1]), spot, atol=1e-12)
    # the mesh: exactly the world-space triangles both sides render, as float32
    (mesh,) = scene_meshes(scene)
    (primitive,) = document["meshes"][0]["primitives"]
    positions = accessor(document, binary, primitive["attributes"]["POSITION"])
    normals = accessor(document, binary, primitive["attributes"]["NORMAL"])
    faces = accessor(document, binary, primitive["indices"]).reshape(-1, 3)
    assert np.array_equal(positions, mesh.positions.astype(np.float32))
    assert np.array_equal(normals, mesh.normals.astype(np.float32))
    assert np.array_equal(faces, mesh.faces)
    position_accessor = document["accessors"][primitive["attributes"]["POSITION"]]
    assert position_accessor["min"] == pytest.approx(positions.min(axis=0).tolist())
    assert position_accessor["max"] == pytest.approx(positions.max(axis=0).tolist())
    # the camera: -Z towards the target, +Y in the plane of up, yfov and the aspect ratio
    (camera,) = document["cameras"]
    assert camera["perspective"]["yfov"] == pytest.approx(math.radians(45.0))
    assert camera["perspective"]["aspectRatio"] == 1.0
    camera_node = next(n for n in document["nodes"] if "camera" in n)
    eye, target = np.array(scene.camera.eye), np.array(scene.camera.target)
    forward = (target - eye) / np.linalg.norm(target - eye)
    assert camera_node["translation"] == pytest.approx(eye.tolist())
    assert np.allclose(rotate(camera_node["rotation"], [0, 0, -1]), forward, atol=1e-12)
    side = np.cross(forward, scene.camera.up)  # gluLookAt's eye-space x and y in world space
    side /= np.linalg.norm(side)
    assert np.allclose(rotate(camera_node["rotation"], [1, 0, 0]), side, atol=1e-12)
    assert np.allclose(rotate(camera_node["rotation"], [0, 1, 0]), np.cross(side, forward), atol=1e-12)


def test_the_material_is_the_inverse_of_the_import_mapping(tmp_path):
    status, out = export(tmp_path, SPOT_GLTF, "spot.gltf")
    assert status == 0
    document, _ = decode(out)
    (material,) = document["materials"]
    pbr = material["pbrMetallicRoughness"]
    assert pbr["baseColorFactor"] == pytest.approx([0.7, 0.7, 0.7, 1.0])
    assert pbr["metallicFactor"] == 0.0
    alpha = pbr["roughnessFactor"] ** 2  # the import: shininess = 2 / alpha^2 - 2, alpha = roughness^2
    assert 2 / alpha**2 - 2 == pytest.approx(16.0, rel=1e-12)
    specular = material["extensions"]["KHR_materials_specular"]
    f0 = 0.04 * np.array(specular["specularColorFactor"]) * specular.get("specularFactor", 1.0)
    assert f0 == pytest.approx([0.3, 0.3, 0.3], rel=1e-12)  # F0 = 0.04 specularFactor specularColorFactor = Ks
    assert roughness(0.0) == 1.0 and roughness(128.0) == pytest.approx((2 / 130) ** 0.25)


def test_emission_above_one_goes_to_the_emissive_strength(tmp_path):
    scene = tmp_path / "glow.toml"
    scene.write_text('[[shapes]]\ntype = "rectangle"\nmaterial = { emission = [4, 2, 0], specular = [0, 0, 0] }\n')
    status, out = export(tmp_path, scene, "glow.glb")
    assert status == 0
    (material,) = decode(out)[0]["materials"]
    strength = material["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"]
    assert strength == 4.0 and material["emissiveFactor"] == [1.0, 0.5, 0.0]
    assert material["extensions"]["KHR_materials_specular"] == {"specularFactor": 0.0}
    assert "extensionsUsed" in decode(out)[0] and "KHR_lights_punctual" not in decode(out)[0]["extensionsUsed"]


def test_a_scene_unit_in_metres_scales_positions_intensity_and_range(tmp_path):
    text = SPOT_GLTF.read_text().replace('name = "', 'metres_per_unit = 0.5\nname = "', 1)
    scene = tmp_path / "half.toml"
    scene.write_text(text)
    status, out = export(tmp_path, scene, "half.glb")
    assert status == 0
    document, binary = decode(out)
    (light,) = lights_of(document)
    assert light["intensity"] == pytest.approx(math.pi * 0.25) and light["range"] == 4.0  # I in cd at metres: x s^2
    assert light_nodes(document)[0]["translation"] == pytest.approx([0.0, 1.25, 0.25])
    positions = accessor(document, binary, document["meshes"][0]["primitives"][0]["attributes"]["POSITION"])
    assert np.abs(positions).max() == pytest.approx(1.25)


def test_a_gl_light_is_ported_and_its_residual_recorded(tmp_path, capsys):
    out = tmp_path / "spot.glb"
    assert run_bench(["export", str(SPOT_GL), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    document, _ = decode(out)
    (light,) = lights_of(document)
    record = light["extras"]["run-bench"]
    assert record["how"] == "ported" and record["laws"] == "gl/gl" and record["fit"]["converged"]
    assert f"residual {record['residual_percent']:.3g} %" in printed
    assert document["extras"]["run-bench"]["port"][0]["residual_percent"] == record["residual_percent"]
    assert light["spot"]["outerConeAngle"] == pytest.approx(math.radians(35.0))  # the outer angle is GL's cutoff
    assert 0.0 < light["spot"]["innerConeAngle"] < light["spot"]["outerConeAngle"]
    assert 5.0 < record["residual_percent"] < 60.0  # GL's (0.2, 0.1, 0.25) is far from 1/d^2, but not that far


def _images(scene, lights):
    meshes = scene_meshes(scene)
    gbuffer = render_gbuffer(scene, meshes)
    return light_images(dataclasses.replace(scene, lights=tuple(lights)), gbuffer, meshes=meshes, terms=TERMS)


def test_the_port_finds_an_inverse_square_light_exactly():
    """GL's (0, 0, 0.5) is glTF's 1/d^2 at twice the colour, with no range: the fit finds it to float32."""
    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    light = Light(position=(2.0, 2.0, 3.0, 1.0), diffuse=(1.0, 0.5, 0.25), specular=(1.0, 0.5, 0.25),
                  quadratic_attenuation=0.5, constant_attenuation=0.0)  # fmt: skip
    scene = dataclasses.replace(scene, lights=(light,))
    meshes = scene_meshes(scene)
    (ported,) = port_lights(scene, meshes, render_gbuffer(scene, meshes))
    assert ported.how == "ported"
    assert ported.light.falloff == GLTFSpec() and isinstance(ported.light.cone, GLSpot)
    assert ported.light.diffuse[:3] == pytest.approx((2.0, 1.0, 0.5), rel=1e-5)
    assert ported.light.specular == ported.light.diffuse
    assert ported.residual_percent < 1e-3


def test_the_port_is_no_worse_than_a_grid_of_ranges_and_inner_angles():
    """The fit against brute force: every (range, inner) of a grid with its least-squares scale does no better."""
    scene = load_scene(SPOT_GL)
    meshes = scene_meshes(scene)
    gbuffer = render_gbuffer(scene, meshes)
    (ported,) = port_lights(scene, meshes, gbuffer)
    (target,) = light_images(scene, gbuffer, meshes=meshes, terms=TERMS)
    source = scene.lights[0]
    best = math.inf
    for light_range in (None, 2.5, 3.5, 5.0, 8.0):
        for inner in np.linspace(0.0, 34.0, 18):
            light = Light(position=source.position, diffuse=source.diffuse, specular=source.diffuse,
                          spot_direction=source.spot_direction, falloff=GLTFSpec(range=light_range),
                          cone=GLTFCone(float(inner), 35.0))  # fmt: skip
            (model,) = _images(scene, [light])
            if not np.any(model):  # a range short of the floor lights nothing
                continue
            scale = float(np.sum(model * target) / np.sum(model * model))
            best = min(best, residual_percent(target, scale * model)[0])
    assert ported.residual_percent <= best * (1 + 1e-3)
    # and an honest residual: the exported light's own image, recomputed here
    (model,) = _images(scene, [ported.light])
    assert residual_percent(target, model)[0] == pytest.approx(ported.residual_percent, rel=1e-6)


def test_an_engine_window_is_ported_to_a_gltf_range():
    """three.js's W2 / d^2 (range 10) falls faster than 1/d^2 near its range: glTF's W1 with a shorter range
    stands in for it, within 0.1 % (measured 0.046 %); the range the fit finds is inside (5, 10)."""
    scene = load_scene(ROOT / "examples" / "laws" / "falloff-plane-threejs.toml")
    meshes = scene_meshes(scene)
    (ported,) = port_lights(scene, meshes, render_gbuffer(scene, meshes))
    assert ported.how == "ported" and ported.fit["range"] == "fitted" and ported.fit["converged"]
    assert 5.0 < ported.light.falloff.range < 10.0
    assert ported.residual_percent < 0.1
    assert ported.light.diffuse[:3] == pytest.approx((1.0, 1.0, 1.0), rel=0.01)


def test_a_directional_spot_is_folded_exactly():
    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    source = Light(position=(1.0, 1.0, 1.0, 0.0), diffuse=(0.5, 0.5, 0.5), specular=(0.5, 0.5, 0.5),
                   spot_direction=(-1.0, -1.0, -1.2), spot_cutoff=60.0, spot_exponent=3.0)  # fmt: skip
    scene = dataclasses.replace(scene, lights=(source,))
    meshes = scene_meshes(scene)
    (ported,) = port_lights(scene, meshes, render_gbuffer(scene, meshes))
    assert ported.how == "folded" and not ported.light.is_spot
    assert ported.residual_percent < 1e-4


def refused(capsys, argv) -> str:
    status = run_bench(argv)
    captured = capsys.readouterr()
    assert status == 2, captured
    assert captured.out == "" and captured.err.count("\n") == 1, captured
    return captured.err


def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys):
    err = refused(capsys, ["export", str(SPOT_GLTF), "--out", str(tmp_path / "spot.obj")])
    assert "--out" in err and ".gltf" in err and ".glb" in err
    err = refused(capsys, ["export", str(SPOT_GLTF), "--out", str(tmp_path / "missing" / "spot.glb")])
    assert "--out" in err and "no such folder" in err
    err = refused(capsys, ["export", str(tmp_path / "nowhere.toml"), "--out", str(tmp_path / "x.glb")])
    assert "nowhere.toml" in err
    (tmp_path / "folder.glb").mkdir()
    assert "is not a file" in refused(capsys, ["export", str(SPOT_GLTF), "--out", str(tmp_path / "folder.glb")])
    negative = tmp_path / "negative.toml"
    negative.write_text('[[lights]]\nposition = [0, 1, 1, 0]\ndiffuse = [1, -0.5, 1]\n\n[[shapes]]\ntype = "cube"\n')
    err = refused(capsys, ["export", str(negative), "--out", str(tmp_path / "negative.glb")])
    assert "negative.toml: lights[0].diffuse" in err and "negative" in err
    cutoff = tmp_path / "cutoff.toml"
    cutoff.write_text('[[lights]]\nposition = [0, 1, 1, 1]\nspot_cutoff = 0.0\n\n[[shapes]]\ntype = "cube"\n')
    assert "cutoff.toml: lights[0].spot_cutoff" in refused(
        capsys, ["export", str(cutoff), "--out", str(tmp_path / "c.glb")]
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cutoff.toml", "folder.glb", "negative.toml"]


def test_an_existing_file_is_replaced_only_if_run_bench_wrote_it_or_with_force(tmp_path, capsys):
    foreign = tmp_path / "model.glb"
    foreign.write_bytes(b"glTF not ours")
    err = refused(capsys, ["export", str(SPOT_GLTF), "--out", str(foreign)])
    assert "was not written by run-bench export" in err and "--force" in err
    assert foreign.read_bytes() == b"glTF not ours"
    other = tmp_path / "other.gltf"
    other.write_text(json.dumps({"asset": {"version": "2.0", "generator": "Blender"}}))
    refused(capsys, ["export", str(SPOT_GLTF), "--out", str(other)])
    assert json.loads(other.read_text())["asset"]["generator"] == "Blender"
    link = tmp_path / "link.glb"
    link.symlink_to(foreign)
    assert "symbolic link" in refused(capsys, ["export", str(SPOT_GLTF), "--out", str(link), "--force"])
    assert foreign.read_bytes() == b"glTF not ours"
    assert export(tmp_path, SPOT_GLTF, "model.glb", "--force")[0] == 0  # asked for: replaced
    assert decode(foreign)[0]["asset"]["generator"] == "run-bench export"
    assert export(tmp_path, SPOT_GL, "model.glb")[0] == 0  # its own file: replaced without --force
    assert lights_of(decode(foreign)[0])[0]["extras"]["run-bench"]["how"] == "ported"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


def _triangles(meshes) -> np.ndarray:
    """Every triangle as its 9 float32 coordinates, rows sorted: the geometry, whatever the grouping."""
    rows = np.concatenate([m.positions.astype(np.float32)[m.faces].reshape(-1, 9) for m in meshes])
    return rows[np.lexsort(rows.T[::-1])]


@pytest.mark.parametrize("name", ["examples/laws/spot-square-gltf.toml", "scenes/point-sphere.toml",
                                  "scenes/eight-lights.toml"])  # fmt: skip
@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_the_round_trip_gives_back_the_lights_and_the_geometry(tmp_path, name, suffix):
    from bench.scene.imported import load_scene_or_model

    status, out = export(tmp_path, ROOT / name, "scene" + suffix)
    assert status == 0
    scene = load_scene(ROOT / name)
    meshes = scene_meshes(scene)
    exported = [p.light for p in port_lights(scene, meshes, render_gbuffer(scene, meshes))]
    back = load_scene_or_model(out)
    assert len(back.lights) == len(exported)
    for mine, theirs in zip(exported, back.lights):
        assert mine.is_directional == theirs.is_directional and mine.is_spot == theirs.is_spot
        if mine.is_directional:
            direction = np.array(mine.position[:3]) / np.linalg.norm(mine.position[:3])
            assert np.allclose(theirs.position[:3], direction, atol=1e-12)
        else:
            assert np.allclose(theirs.position, mine.position, atol=1e-12)
            assert type(theirs.falloff) is GLTFSpec and theirs.falloff.range == pytest.approx(mine.falloff.range)
        assert np.allclose(theirs.diffuse, mine.diffuse, rtol=1e-12) and theirs.specular == theirs.diffuse
        if mine.is_spot:
            assert type(theirs.cone) is GLTFCone
            assert theirs.cone.inner_angle == pytest.approx(mine.cone.inner_angle, rel=1e-12, abs=1e-12)
            assert theirs.cone.outer_angle == pytest.approx(mine.cone.outer_angle, rel=1e-12)
            spot = np.asarray(mine.spot_direction) / np.linalg.norm(mine.spot_direction)
            assert np.allclose(theirs.spot_direction, spot, atol=1e-12)
    assert np.array_equal(_triangles(scene_meshes(back)), _triangles(meshes))


def test_glattenuation_on_a_directional_light_is_no_law_to_port():
    """GL ignores a directional light's attenuation: it is exact whatever its coefficients."""
    scene = scene_from_dict({"lights": [{"position": [0, 1, 1, 0], "quadratic_attenuation": 2.0}],
                             "shapes": [{"type": "cube"}]})  # fmt: skip
    assert isinstance(scene.lights[0].falloff, GLAttenuation)
    meshes = scene_meshes(scene)
    (ported,) = port_lights(scene, meshes, render_gbuffer(scene, meshes))
    assert ported.how == "exact" and ported.residual_percent == pytest.approx(0.0, abs=1e-5)
