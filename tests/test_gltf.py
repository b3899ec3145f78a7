"""glTF 2.0 models: the reader (bench.scene.formats.gltf*), its import (bench.scene.imported), ``run-bench import``.

The models are built here with numpy (``gltf_models.GltfBuilder``), except the two public peers in
``gltf_peers/`` (README there: source and licence).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from gltf_models import GltfBuilder, cube, quad, room, rotation_x

from bench.analysis.equivalence import check_equivalence
from bench.gl import light_vertices
from bench.laws import GLSpot
from bench.scene import Camera, LightModel, load_scene, scene_hash, to_plain
from bench.scene.formats import model_files, read_model
from bench.scene.geometry import tessellate
from bench.scene.imported import framing_camera, import_model, import_notes, scene_text

ROOT = Path(__file__).resolve().parents[1]
PEERS = Path(__file__).parent / "gltf_peers"
HOW = ("bin", "embedded", "glb")


def run_bench(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True, text=True)


def written(tmp_path: Path, builder: GltfBuilder, how: str = "bin", stem: str = "model") -> Path:
    folder = tmp_path / how
    folder.mkdir(exist_ok=True)
    return builder.write(folder, stem, how)


def plain_without_files(scene) -> dict:
    data = to_plain(scene)
    for shape in data["shapes"]:
        shape.pop("filename")
    data.pop("description")
    return data


def test_the_same_model_imports_to_the_same_scene_however_it_is_stored(tmp_path):
    scenes = [import_model(written(tmp_path, room(), how)) for how in HOW]
    assert [s.shapes[0].filename for s in scenes] == ["model.gltf", "model.gltf", "model.glb"]
    assert plain_without_files(scenes[0]) == plain_without_files(scenes[1]) == plain_without_files(scenes[2])
    for shapes in zip(*(s.shapes for s in scenes)):
        meshes = [tessellate(shape, tmp_path / how) for shape, how in zip(shapes, HOW)]
        for mesh in meshes[1:]:
            for name in ("positions", "normals", "faces"):
                np.testing.assert_array_equal(getattr(mesh, name), getattr(meshes[0], name))
    assert [s.name for s in scenes[0].shapes] == ["floor", "wall", "box"]
    assert len(scenes[0].lights) == 2 and scenes[0].camera.fov == 45.0


def test_nodes_place_each_instance_in_world_space(tmp_path):
    """The box mesh is drawn twice (one part): turned 25 degrees about y, and scaled (-0.5, 0.5, 0.5), a mirror.
    Positions, normals and winding are checked against rotations written out here, not the reader's."""
    box = read_model(written(tmp_path, room())).part("box")
    local, local_normals, _ = cube(0.5)
    c, s = math.cos(math.radians(25)), math.sin(math.radians(25))
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    first, second = box.positions[:24], box.positions[24:]
    np.testing.assert_allclose(first, local @ turn.T + [-0.5, 0.5, -0.4], atol=1e-6)
    np.testing.assert_allclose(second, local * [-0.5, 0.5, 0.5] + [0.9, 0.25, 0.4], atol=1e-6)
    np.testing.assert_allclose(box.normals[:24], local_normals @ turn.T, atol=1e-6)
    np.testing.assert_allclose(box.normals[24:], local_normals * [-1, 1, 1], atol=1e-6)  # the inverse transpose
    for centre, faces in (((-0.5, 0.5, -0.4), box.faces[:12]), ((0.9, 0.25, 0.4), box.faces[12:])):
        corners = box.positions[faces]
        outward = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        assert np.all(np.einsum("ij,ij->i", outward, corners.mean(axis=1) - centre) > 0)  # the mirror's winding flipped


def test_lights_become_gl_lights_with_the_gltf_laws(tmp_path):
    model = read_model(written(tmp_path, room()))
    point, spot = (m.light for m in model.lights)
    assert [(m.name, m.kind, m.node) for m in model.lights] == [("warm point", "point", "nodes[4] 'point'"),
                                                                ("cool spot", "spot", "nodes[5] 'spot'")]  # fmt: skip
    assert point.position == (-1.2, 2.0, 1.0, 1.0) and point.cone == GLSpot()  # a point light: no spot
    assert point.diffuse[:3] == pytest.approx(tuple(6.0 * k / math.pi for k in (1.0, 0.85, 0.7)))
    assert point.specular == point.diffuse and point.ambient[:3] == (0.0, 0.0, 0.0)
    assert (point.falloff.NAME, point.falloff.range) == ("gltf", 6.0)
    assert (spot.falloff.NAME, spot.falloff.range) == ("gltf", None)  # no range: none
    assert spot.cone.NAME == "gltf" and (spot.cone.inner_angle, spot.cone.outer_angle) == pytest.approx((15, 30))
    # the spot's node is a child of "spot arm" (translation, yaw 30) and pitches -60: world -Z, written out here
    yaw, pitch = math.radians(30), math.radians(-60)
    r_y = np.array([[math.cos(yaw), 0, math.sin(yaw)], [0, 1, 0], [-math.sin(yaw), 0, math.cos(yaw)]])
    r_x = np.array([[1, 0, 0], [0, math.cos(pitch), -math.sin(pitch)], [0, math.sin(pitch), math.cos(pitch)]])
    assert spot.spot_direction == pytest.approx(tuple(r_y @ r_x @ [0, 0, -1]))
    assert spot.position == pytest.approx((1.6, 2.6, 1.2, 1.0))


def lit_floor(tmp_path: Path, light: dict, node: dict, scale=(1.0, 1.0, 1.0)) -> Path:
    """A white Lambertian floor (specularFactor 0: no specular) and one light."""
    g = GltfBuilder()
    p, i = quad(8.0, 8.0)
    m = g.material("white", base=(1.0, 1.0, 1.0), roughness=1.0, specular=0.0)
    g.mesh([{"positions": p, "normals": np.tile([0, 1, 0], (4, 1)), "indices": i.astype(np.uint16), "material": m}])
    g.scene([g.node(mesh=0), g.node(light=g.light(**light), scale=list(scale), **node)])
    return written(tmp_path, g)


def test_a_white_surface_shows_intensity_over_pi_d_squared(tmp_path):
    """kd I / (pi d^2) for a Lambertian surface facing the light at distance d, whatever the node's scale."""
    path = lit_floor(tmp_path, {"kind": "point", "intensity": 5.0, "color": (1.0, 0.5, 0.25), "range": 100.0},
                     {"translation": [0.0, 2.0, 0.0]}, scale=(3.0, 3.0, 3.0))  # fmt: skip
    scene = import_model(path)
    (light,) = scene.lights
    assert light.falloff.range == 100.0  # the node's scale 3 changes neither range nor intensity
    material = scene.shapes[0].material
    assert material.diffuse[:3] == (1.0, 1.0, 1.0) and material.specular[:3] == (0.0, 0.0, 0.0)
    lit = light_vertices(
        np.zeros((1, 3)), np.array([[0.0, 1.0, 0.0]]), [light], material, LightModel(ambient=(0, 0, 0))
    )
    assert lit["diffuse"][0] == pytest.approx([5.0 * k / (math.pi * 4.0) for k in (1.0, 0.5, 0.25)], rel=1e-6)


def test_a_spot_without_angles_has_gltfs_defaults(tmp_path):
    (light,) = import_model(lit_floor(tmp_path, {"kind": "spot"}, {"rotation": rotation_x(-90)})).lights
    assert (light.cone.NAME, light.cone.inner_angle, light.cone.outer_angle) == ("gltf", 0.0, 45.0)
    assert light.spot_direction == pytest.approx((0.0, -1.0, 0.0)) and light.falloff.range is None


def test_a_directional_light_points_towards_the_light(tmp_path):
    path = lit_floor(tmp_path, {"kind": "directional", "intensity": 3.0}, {"rotation": rotation_x(-90)})
    (light,) = import_model(path).lights
    assert light.position == pytest.approx((0.0, 1.0, 0.0, 0.0))  # shines down (-Z turned to -y), so from +y
    assert light.diffuse[:3] == pytest.approx((3.0 / math.pi,) * 3)


def test_the_camera_is_the_first_nodes_in_the_scenes_order(tmp_path):
    camera = import_model(written(tmp_path, room())).camera
    pitch = math.radians(-14)
    forward = np.array([0.0, math.sin(pitch), -math.cos(pitch)])
    assert camera.eye == (0.0, 1.6, 4.2) and camera.fov == pytest.approx(45.0)
    direction = np.subtract(camera.target, camera.eye)
    assert direction / np.linalg.norm(direction) == pytest.approx(forward)
    assert camera.up == pytest.approx((0.0, math.cos(pitch), math.sin(pitch)))
    assert camera.resolution == (341, 256)  # aspectRatio 4/3, 256 high
    floor = lit_floor(tmp_path, {"kind": "point"}, {})
    assert import_model(floor).camera == framing_camera(read_model(floor).positions)  # none: the automatic one


def material_model(tmp_path: Path, materials: list[dict], how: str = "bin") -> Path:
    g = GltfBuilder()
    g.doc["materials"] = materials
    p, i = quad(1.0, 1.0)
    nodes = []
    for k in range(len(materials)):
        mesh = g.mesh([{"positions": p, "indices": i.astype(np.uint16), "material": k}])
        nodes.append(g.node(mesh=mesh, translation=[2.0 * k, 0.0, 0.0]))
    g.scene(nodes)
    return written(tmp_path, g, how)


def test_materials_as_blinn_phong(tmp_path):
    mixed = {"name": "mixed", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.4, 0.3, 1.0], "metallicFactor": 0.25,
                                                       "roughnessFactor": 0.5},
             "extensions": {"KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1, 0.5, 0.5]},
                            "KHR_materials_ior": {"ior": 1.5}}}  # fmt: skip
    mirror = {"name": "mirror", "pbrMetallicRoughness": {"metallicFactor": 1.0, "roughnessFactor": 0.0,
                                                         "baseColorTexture": {"index": 0}},
              "alphaMode": "BLEND", "extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 1}}}  # fmt: skip
    glow = {"name": "glow", "emissiveFactor": [1.0, 0.5, 0.0],
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}}}  # fmt: skip
    model = read_model(material_model(tmp_path, [mixed, mirror, {}, glow]))
    parts = {p.key.split(" @ ")[0]: p for p in model.parts}
    m = parts["mixed"].material
    assert m.diffuse[:3] == pytest.approx((0.375, 0.3, 0.225)) and m.ambient == m.diffuse  # base (1 - metallic)
    dielectric = np.array([0.04, 0.02, 0.02]) * 0.5  # ((1.5 - 1) / (1.5 + 1))^2 colour x factor
    assert m.specular[:3] == pytest.approx(tuple(0.75 * dielectric + 0.25 * np.array([0.5, 0.4, 0.3])))
    assert m.shininess == pytest.approx(30.0)  # alpha = 0.25: 2 / 0.0625 - 2
    mirror_m = parts["mirror"].material
    assert mirror_m.diffuse[:3] == (0.0, 0.0, 0.0) and mirror_m.specular[:3] == (1.0, 1.0, 1.0)
    assert mirror_m.shininess == 128.0
    notes = "\n".join(parts["mirror"].notes)
    for expected in ("baseColorTexture read, not reproduced", "alphaMode BLEND", "'KHR_materials_clearcoat' read",
                     "roughness 0: shininess 2/alpha^2 - 2 clamped to 128"):  # fmt: skip
        assert expected in notes, notes
    default = parts["material 2"].material  # {}: glTF's defaults, base 1, metallic 1, roughness 1
    assert default.diffuse[:3] == (0.0, 0.0, 0.0) and default.specular[:3] == (1.0, 1.0, 1.0)
    assert default.shininess == 0.0
    assert parts["glow"].material.emission[:3] == (4.0, 2.0, 0.0)
    assert parts["glow"].key == "glow @ node 3"  # an emitter: a part per node, each its own stand-in
    scene = import_model(model.path)
    assert [light.stands_in_for for light in scene.lights] == ["glow @ node 3"]


def test_an_emissive_mesh_drawn_twice_is_two_parts_with_two_stand_ins(tmp_path):
    g = GltfBuilder()
    lamp = g.material("lamp", base=(0.0, 0.0, 0.0), emissive=(1.0, 1.0, 1.0))
    p, i = quad(0.5, 0.5)
    mesh = g.mesh([{"positions": p, "indices": i[[0, 2, 1, 3, 5, 4]].astype(np.uint16), "material": lamp}])
    g.scene([g.node(mesh=mesh, translation=[-1.0, 2.0, 0.0]), g.node(mesh=mesh, translation=[1.0, 2.0, 0.0])])
    scene = import_model(written(tmp_path, g))
    assert [s.usemtl for s in scene.shapes] == ["lamp @ node 0", "lamp @ node 1"]
    assert [light.position[0] for light in scene.lights] == pytest.approx([-1.0, 1.0])
    assert all(light.spot_direction == pytest.approx((0.0, -1.0, 0.0)) for light in scene.lights)


def test_strips_fans_and_skipped_points_and_lines(tmp_path):
    g = GltfBuilder()
    square = np.array([[0, 0, 0], [1, 0, 0], [0, 0, -1], [1, 0, -1]], np.float32)  # a strip's zig-zag order
    fan = square[[0, 1, 3, 2]]
    g.mesh([{"positions": square, "mode": 5, "indices": np.array([0, 1, 2, 3], np.uint32)},
            {"positions": fan + [2, 0, 0], "mode": 6},
            {"positions": square, "mode": 0}, {"positions": square, "mode": 1}])  # fmt: skip
    g.scene([g.node(mesh=0)])
    model = read_model(written(tmp_path, g))
    (part,) = model.parts
    assert part.key == "" and part.normals is None
    np.testing.assert_array_equal(part.faces, [[0, 1, 2], [1, 3, 2], [5, 6, 4], [6, 7, 4]])  # section 3.7.2.1
    corners = part.positions[part.faces]
    up = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert np.all(up[:, 1] > 0)  # every triangle faces +y
    assert "points (1 primitive(s)) skipped: only triangles are drawn" in model.notes
    assert "lines (1 primitive(s)) skipped: only triangles are drawn" in model.notes
    shape = import_model(model.path).shapes[0]
    assert shape.normals == "face" and tessellate(shape, model.path.parent).normals == pytest.approx(
        np.tile([0.0, 1.0, 0.0], (8, 1)))  # fmt: skip


def test_quantized_interleaved_and_sparse_accessors_read_as_floats(tmp_path):
    """The same triangle: float positions; positions as normalized int16 in a strided view and normals as
    normalized int8 (KHR_mesh_quantization); and a sparse accessor that moves one vertex of zeros into place."""
    plain = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    g = GltfBuilder()
    g.use("KHR_mesh_quantization")
    g.doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    position = g.accessor(np.array(plain * 32767, np.int16), normalized=True, stride=8)
    normal = g.accessor(np.array([[0, 0, 127]] * 3, np.int8), normalized=True, stride=4)
    base = g.accessor(np.array(plain * [1, 1, 1] * [1, 0, 1], np.float32))  # the third vertex at the origin
    fix = g.accessor(np.array([2], np.uint8)), g.accessor(np.array([[0.0, 1.0, 0.0]], np.float32))
    sparse_acc = dict(g.doc["accessors"][base])
    sparse_acc["sparse"] = {"count": 1, "indices": {"bufferView": g.doc["accessors"][fix[0]]["bufferView"],
                                                    "componentType": 5121},
                            "values": {"bufferView": g.doc["accessors"][fix[1]]["bufferView"]}}  # fmt: skip
    sparse = len(g.doc["accessors"])
    g.doc["accessors"].append(sparse_acc)
    g.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": position, "NORMAL": normal}}]},
                       {"primitives": [{"attributes": {"POSITION": sparse}}]}]  # fmt: skip
    g.scene([g.node(mesh=0), g.node(mesh=1, translation=[0, 0, -1])])
    model = read_model(written(tmp_path, g, "glb"))
    (part,) = model.parts
    np.testing.assert_allclose(part.positions[:3], plain, atol=1e-12)
    np.testing.assert_allclose(part.positions[3:], plain + [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(part.normals[:3], np.tile([0, 0, 1.0], (3, 1)))
    np.testing.assert_allclose(part.normals[3:], np.tile([0, 0, 1.0], (3, 1)))  # flat, for the one without


def test_the_default_scene_is_drawn(tmp_path):
    g = GltfBuilder()
    p, i = quad(1.0, 1.0)
    g.mesh([{"positions": p, "indices": i.astype(np.uint8)}])
    g.node(mesh=0, translation=[5, 0, 0])
    g.node(mesh=0, translation=[-5, 0, 0])
    g.doc["scenes"] = [{"nodes": [0]}, {"nodes": [1], "name": "second"}]
    g.doc["scene"] = 1
    model = read_model(written(tmp_path, g))
    assert model.positions[:, 0].max() == pytest.approx(-4.5)
    assert "2 scenes: the default scene 1 ('second') is drawn" in model.notes
    del g.doc["scene"]
    assert read_model(written(tmp_path, g, "glb")).positions[:, 0].min() == pytest.approx(4.5)  # scenes[0]


def test_the_scene_file_refers_by_relative_path_and_its_hash_covers_the_buffer(tmp_path):
    path = written(tmp_path, room())
    (tmp_path / "scenes").mkdir()
    out = tmp_path / "scenes" / "room.toml"
    scene = import_model(path, scene_path=out)
    out.write_text(scene_text(scene, path.name))
    again = load_scene(out)
    assert again.shapes[0].filename == "../bin/model.gltf" and scene_hash(again) == scene_hash(scene)
    assert model_files(path) == (path.with_suffix(".bin").resolve(),)
    before = scene_hash(again)
    blob = bytearray(path.with_suffix(".bin").read_bytes())
    blob[4] ^= 0x40  # a bit of the floor's first vertex
    path.with_suffix(".bin").write_bytes(bytes(blob))
    assert scene_hash(load_scene(out)) != before  # the .gltf is unchanged: the hash reads the buffer


def test_import_command_and_running_a_model_directly(tmp_path):
    for how in ("bin", "glb"):
        path = written(tmp_path, room(), how)
        made = run_bench("import", path.name, cwd=path.parent)
        assert made.returncode == 0, made.stderr
        data = tomllib.loads(path.with_suffix(".toml").read_text())
        assert [s["usemtl"] for s in data["shapes"]] == ["floor", "wall", "box"]
        assert data["shapes"][0]["filename"] == path.name and len(data["lights"]) == 2
        result = run_bench(path.name, "--out", "out", "--resolution", "32x24", "--spp", "4", "--quiet", "--json",
                           cwd=path.parent)  # fmt: skip
        assert result.returncode == 0, result.stderr
        entry = json.loads(result.stdout)["scenes"][0]
        assert entry["equivalence"]["passed"]
        assert any("glTF spec W1 / d^2 (range 6)" in note for note in entry["mapping_notes"])


def test_example_gltf_room_is_regenerable_and_its_import():
    folder = ROOT / "examples" / "models"
    builder = room()
    assert (folder / "gltf-room.bin").read_bytes() == bytes(builder.blob)
    doc = json.loads((folder / "gltf-room.gltf").read_text())
    assert doc == {**json.loads(json.dumps(builder.doc)), "buffers": [{"byteLength": len(builder.blob),
                                                                       "uri": "gltf-room.bin"}]}  # fmt: skip
    scene = import_model(folder / "gltf-room.gltf", scene_path=folder / "gltf-room.toml")
    assert tomllib.loads(scene_text(scene, "gltf-room.gltf")) == tomllib.loads((folder / "gltf-room.toml").read_text())
    assert scene_hash(load_scene(folder / "gltf-room.toml")) == scene_hash(scene)


def test_the_public_peers_import_as_their_files_say():
    """Atteneder's LightsPoint and LightsSpot (CC-BY 4.0): three lights each, the plane lit; the .bin is the
    published object (its SHA-256 the LFS pointer's)."""
    for name in ("LightsPoint", "LightsSpot"):
        assert hashlib.sha256((PEERS / name / f"{name}.bin").read_bytes()).hexdigest() == (
            "3e56584aaa453e1c72226646de4af1f777d69f01d497d7a26cf806c8005ea322")  # fmt: skip
    point = import_model(PEERS / "LightsPoint" / "LightsPoint.gltf")
    assert point.lights[0].position[:3] == (2.0, 1.0, 0.0)
    assert [light.falloff.range for light in point.lights] == [10.0, 10.0, 10.0]
    assert point.lights[0].diffuse[:3] == pytest.approx((450 * 0.8 / math.pi, 0.0, 0.0))
    assert point.shapes[0].material.diffuse[:3] == pytest.approx((0.8, 0.8, 0.8))
    spot = import_model(PEERS / "LightsSpot" / "LightsSpot.gltf")
    red = spot.lights[0]
    # each node's quaternion turns local -Z straight down (for green, x = -0.354, y = z = 0.612, w = 0.354:
    # -(2 (xz + yw), 2 (yz - xw), 1 - 2 (x^2 + y^2)) = (0, -1, 0)), the three spots yawed about y
    for light in spot.lights:
        assert light.spot_direction == pytest.approx((0.0, -1.0, 0.0), abs=1e-6)
    np.testing.assert_allclose(
        [light.position[:3] for light in spot.lights], [(2, 5, 0), (-1, 5, -(3**0.5)), (-1, 5, 3**0.5)], atol=1e-6
    )
    assert (red.cone.inner_angle, red.cone.outer_angle) == pytest.approx((18.0, 30.0))
    assert [light.falloff.range for light in spot.lights] == [None, None, 40.0]
    np.testing.assert_allclose([light.diffuse[:3] for light in spot.lights], np.eye(3) * 450 * 0.8 / math.pi)
    notes = "\n".join(import_notes(spot))
    assert "doubleSided" in notes and "no environment" in notes
    # no camera in the file: the automatic front view sees the plane edge on; from above, GL and Mitsuba agree
    above = dataclasses.replace(spot, camera=Camera(eye=(0, 12, 6), target=(0, 0, 0), fov=60, resolution=(24, 24)))
    result = check_equivalence(above)
    assert result.passed and all(check.compared > 200 for check in result.checks), result.summary()
    plane = spot.shapes[0].material  # base 0.8 (as float32 wrote it), metallic 0, roughness 1 (the default)
    assert plane.diffuse[:3] == plane.ambient[:3] == pytest.approx((0.8, 0.8, 0.8)) and plane.shininess == 0.0
    assert plane.specular[:3] == pytest.approx((0.04, 0.04, 0.04))


def test_part_keys_stay_unique_whatever_the_names(tmp_path):
    """Repeated names, a name that reads like an emitter's key, a name like a repeated one's key: one part each."""
    g = GltfBuilder()
    g.doc["materials"] = [{"name": "a @ node 1"}, {"name": "a", "emissiveFactor": [1, 1, 1]}, {"name": "x"},
                          {"name": "x"}, {"name": "x (3)"}, {}]  # fmt: skip
    p, i = quad(1.0, 1.0)
    for k in range(6):
        g.mesh([{"positions": p, "indices": i.astype(np.uint16), "material": k}])
    g.scene([g.node(mesh=k, translation=[2.0 * k, 0.0, 0.0]) for k in range(6)])
    model = read_model(written(tmp_path, g))
    assert [p.key for p in model.parts] == ["a @ node 1", "a @ node 1 (material 1)", "x (2)", "x (3)", "x (3) (4)",
                                            "material 5"]  # fmt: skip
    assert [p.material.emission[0] for p in model.parts] == [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    scene = import_model(model.path)
    assert [s.usemtl for s in scene.shapes] == [p.key for p in model.parts]
    assert all(len(tessellate(s, model.path.parent).faces) == 2 for s in scene.shapes)
