"""OBJ + MTL models: the reader (bench.scene.formats.obj), the import (bench.scene.imported), ``run-bench import``."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from bench.gl import render_gbuffer, shade_image
from bench.physical import render_terms
from bench.run.scene import run_scene
from bench.scene import load_scene, scene_hash, with_overrides
from bench.scene.formats.obj import read_mtl, read_obj
from bench.scene.geometry import tessellate
from bench.scene.imported import import_model, import_notes, scene_text
from bench.scene.standins import STAND_IN_OFFSET

# A floor quad (v//vn, a comment at a line's end), a tilted triangle (v/vt/vn), a lamp quad given by negative
# indices under an o and a g, and one face before any usemtl.
OBJ = """\
# a test model
mtllib scene.mtl
v -1 0 -1
v 1 0 -1
v 1 0 1
v -1 0 1   # the fourth corner
vn 0 1 0
vt 0 0
vt 1 0
vt 0 1
f 1 2 3
g floor walls
usemtl floor
f 4//1 3//1 2//1 1//1
usemtl shiny
f 1/1/1 2/2/1 4/3/1
o lamp
v -0.25 2 -0.25
v 0.25 2 -0.25
v 0.25 2 0.25
v -0.25 2 0.25
usemtl lamp
f -4 -3 -2 -1
s off
l 1 2
"""
MTL = """\
# materials
newmtl floor
Ka 0.1 0.2 0.3
Kd 0.5 0.6 0.7
Ks 0.2 0.2 0.2
Ns 500
illum 2
d 0.5
map_Kd floor.png

newmtl shiny
Kd 0.4
Ks 0.3 0.3 0.3
Ns 32
illum 1
Ni 1.5

newmtl lamp
Kd 0 0 0
Ke 8 6 4
illum 0
"""


def write_model(folder: Path, obj: str = OBJ, mtl: str = MTL) -> Path:
    (folder / "scene.mtl").write_text(mtl)
    path = folder / "scene.obj"
    path.write_text(obj)
    return path


def test_groups_quads_negative_indices_and_normals(tmp_path):
    model = read_obj(write_model(tmp_path))
    groups = {g.material: g for g in model.groups}
    assert list(groups) == ["", "floor", "shiny", "lamp"]  # in order of first use
    floor = groups["floor"]
    assert floor.faces.shape == (2, 3) and floor.has_normals  # a quad is two triangles, fanned from corner 1
    np.testing.assert_array_equal(floor.positions[floor.faces[0]], [[-1, 0, 1], [1, 0, 1], [1, 0, -1]])
    np.testing.assert_array_equal(floor.positions[floor.faces[1]], [[-1, 0, 1], [1, 0, -1], [-1, 0, -1]])
    lamp = groups["lamp"]
    np.testing.assert_array_equal(np.sort(lamp.positions[:, 0]), [-0.25, -0.25, 0.25, 0.25])  # -4..-1: the last four
    assert not lamp.has_normals and np.isnan(lamp.normals).all()
    assert groups["shiny"].has_normals and groups["shiny"].faces.shape == (1, 3)
    assert any("texture coordinates" in n for n in model.notes) and any("lines (l)" in n for n in model.notes)
    assert any("before any usemtl" in n for n in model.notes)


def test_mtl_values_exactly(tmp_path):
    write_model(tmp_path)
    m = read_mtl(tmp_path / "scene.mtl")
    assert m["floor"].ka == (0.1, 0.2, 0.3) and m["floor"].kd == (0.5, 0.6, 0.7) and m["floor"].ns == 500.0
    assert m["floor"].unsupported == ("d", "map_Kd") and m["shiny"].kd == (0.4, 0.4, 0.4)
    assert m["lamp"].ke == (8.0, 6.0, 4.0) and m["lamp"].illum == 0


def test_import_maps_mtl_to_gl_with_notes(tmp_path):
    scene = import_model(write_model(tmp_path))
    shapes = {s.name: s for s in scene.shapes}
    floor, shiny, lamp = shapes["floor"].material, shapes["shiny"].material, shapes["lamp"].material
    assert floor.ambient[:3] == (0.1, 0.2, 0.3) and floor.diffuse[:3] == (0.5, 0.6, 0.7)
    assert floor.specular[:3] == (0.2, 0.2, 0.2) and floor.shininess == 128.0  # Ns 500 clamped
    assert shiny.specular[:3] == (0.0, 0.0, 0.0)  # illum 1: no specular
    assert lamp.emission[:3] == (8.0, 6.0, 4.0)
    assert shapes["default"].material.diffuse[:3] == (0.8, 0.8, 0.8)  # GL's default for faces without usemtl
    assert scene.light_model.ambient[:3] == (0.0, 0.0, 0.0)
    assert shapes["floor"].normals == "file" and shapes["lamp"].normals == "face"
    notes = "\n".join(import_notes(scene))
    for expected in ("material 'floor': Ns 500 clamped to 128", "material 'floor': d, map_Kd read, not reproduced",
                     "material 'shiny': illum 1 has no specular", "material 'shiny': Ni read, not reproduced",
                     "material 'lamp': illum 0", "no environment"):  # fmt: skip
        assert expected in notes
    # the camera: along -z at the bounding box's centre, its bounding sphere filling fov 40
    c = scene.camera
    radius = math.sqrt(2.0**2 + 2.0**2 + 2.0**2) / 2.0
    assert c.target == pytest.approx((0.0, 1.0, 0.0)) and c.fov == 40.0 and c.resolution == (256, 256)
    assert c.eye == pytest.approx((0.0, 1.0, radius / math.sin(math.radians(20.0))))


def test_stand_in_light_of_an_emitter(tmp_path):
    scene = import_model(write_model(tmp_path))
    (light,) = scene.lights
    area = 0.5 * 0.5
    size = math.sqrt(12.0)  # the model's bounding box is 2 x 2 x 2
    # the lamp's corners (-0.25,-0.25) (0.25,-0.25) (0.25,0.25) (-0.25,0.25) in x, z are clockwise seen from +y:
    # its front faces down
    assert light.stands_in_for == "lamp" and light.spot_direction == pytest.approx((0.0, -1.0, 0.0))
    assert light.position == pytest.approx((0.0, 2.0 - STAND_IN_OFFSET * size, 0.0, 1.0))
    assert light.diffuse[:3] == pytest.approx(tuple(k * area / math.pi for k in (8.0, 6.0, 4.0)))
    assert light.specular == light.diffuse
    assert (light.spot_cutoff, light.spot_exponent) == (90.0, 1.0)
    k = (light.constant_attenuation, light.linear_attenuation, light.quadratic_attenuation)
    assert k == (0.0, 0.0, 1.0)
    assert import_model(tmp_path / "scene.obj", "none").lights == ()


def test_scene_file_loads_back_and_tessellates(tmp_path):
    obj = write_model(tmp_path)
    (tmp_path / "scenes").mkdir()
    out = tmp_path / "scenes" / "model.toml"
    scene = import_model(obj, scene_path=out)
    out.write_text(scene_text(scene, obj.name))
    again = load_scene(out)
    assert scene_hash(again) == scene_hash(scene) and again.shapes[1].filename == "../scene.obj"
    lamp = tessellate(again.shapes[3], out.parent)
    assert len(lamp.faces) == 2 and lamp.normals == pytest.approx(np.tile([0.0, -1.0, 0.0], (4, 1)))


def run_bench(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True, text=True)


BAD = [
    ("index", OBJ.replace("f 1 2 3", "f 1 2 9"), MTL, "scene.obj: line 11: f: vertex index 9 is out of range"),
    ("negative", OBJ.replace("f -4 -3 -2 -1", "f -4 -3 -2 -9"), MTL, "line 23: f: vertex index -9 is out of range (8"),
    ("nan", OBJ.replace("v 1 0 -1", "v 1 nan -1"), MTL, "scene.obj: line 4: v: expected a finite number, got 'nan'"),
    ("big", OBJ.replace("v 1 0 -1", "v 1 1e999 -1"), MTL, "scene.obj: line 4: v: expected a finite number"),
    ("malformed", OBJ.replace("v 1 0 -1", "v 1 0,5 -1"), MTL, "scene.obj: line 4: v: expected a finite number"),
    ("mtl-number", OBJ, MTL.replace("Ns 32", "Ns 3x2"), "scene.mtl: line 14: Ns: expected a finite number"),
    ("binary", OBJ.replace("# a test model", "# a test \0 model"), MTL, "scene.obj: line 1: not a text file"),
    ("no-material", OBJ.replace("usemtl shiny", "usemtl gold"), MTL, "scene.obj: line 15: usemtl: material 'gold'"),
    ("no-mtl", OBJ.replace("mtllib scene.mtl", "mtllib other.mtl"), MTL, "scene.obj: line 2: mtllib: MTL file"),
]


@pytest.mark.parametrize("obj, mtl, expected", [case[1:] for case in BAD], ids=[case[0] for case in BAD])
def test_bad_model_is_one_line_exit_2_nothing_written(tmp_path, obj, mtl, expected):
    write_model(tmp_path, obj, mtl)
    before = sorted(p.name for p in tmp_path.iterdir())
    for args in (["import", "scene.obj"], ["scene.obj", "--out", "reports", "--spp", "2"]):
        result = run_bench(*args, cwd=tmp_path)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1 and expected in lines[0], result.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_import_command_writes_once_then_needs_force(tmp_path):
    write_model(tmp_path)
    first = run_bench("import", "scene.obj", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    data = tomllib.loads((tmp_path / "scene.toml").read_text())
    assert [s["usemtl"] for s in data["shapes"]] == ["", "floor", "shiny", "lamp"]
    assert data["lights"][0]["stands_in_for"] == "lamp" and data["shapes"][1]["filename"] == "scene.obj"
    again = run_bench("import", "scene.obj", "--gl-lights", "none", cwd=tmp_path)
    assert again.returncode == 2 and "exists" in again.stderr
    forced = run_bench("import", "scene.obj", "--gl-lights", "none", "--force", cwd=tmp_path)
    assert forced.returncode == 0 and "lights" not in tomllib.loads((tmp_path / "scene.toml").read_text())


def test_run_bench_model_directly(tmp_path):
    write_model(tmp_path)
    result = run_bench("scene.obj", "--out", "out", "--resolution", "24x24", "--spp", "4", "--quiet", "--json",
                       cwd=tmp_path)  # fmt: skip
    assert result.returncode == 0, result.stderr
    entry = json.loads(result.stdout)["scenes"][0]
    assert entry["stem"] == "scene" and entry["equivalence"]["passed"]
    assert [s["material"]["diffuse"][:3] for s in entry["parameters"]["shapes"]][1] == [0.5, 0.6, 0.7]
    assert any("Ns 500 clamped" in n for n in entry["mapping_notes"])


def test_stand_in_is_counted_once(tmp_path):
    """The physical side renders the emitter, not its stand-in: the same numbers as the scene without the light; the
    same light as an ordinary GL light would be added, and GL does light the floor with it."""
    scene = with_overrides(import_model(write_model(tmp_path)), resolution=(24, 24))
    (light,) = scene.lights
    with_stand_in = render_terms(scene, spp=4, seed=3)
    without = render_terms(dataclasses.replace(scene, lights=()), spp=4, seed=3)
    ordinary = render_terms(dataclasses.replace(scene, lights=(dataclasses.replace(light, stands_in_for=""),)), spp=4,
                            seed=3)  # fmt: skip
    for term in ("total", "diffuse", "indirect"):
        np.testing.assert_array_equal(with_stand_in[term].mean, without[term].mean)
    assert not with_stand_in["diffuse"].mean.any() and ordinary["diffuse"].mean.sum() > 1.0
    assert shade_image(scene)["diffuse"].max() > 0.0


def test_headline_over_lit_surfaces_and_emitter_pixels_apart(tmp_path):
    """metrics.total is over the pixels that see a lit surface; the emitter's own pixels have their entry. Both
    recomputed by hand from the run's images."""
    scene = with_overrides(import_model(write_model(tmp_path)), resolution=(48, 48))
    camera = dataclasses.replace(scene.camera, eye=(0.0, 1.0, 2.0), target=(0.0, 1.0, 0.0), fov=90.0)
    scene = dataclasses.replace(scene, camera=camera)  # sees the floor and the lamp's underside
    run = run_scene(scene, "model", spp=4, seed=1)
    gb = render_gbuffer(scene)
    lamp = [s.name for s in scene.shapes].index("lamp")
    emitters = gb.shape_index == lamp
    lit = gb.hit & ~emitters
    assert emitters.sum() >= 8 and lit.sum() > 100
    gl, phys = run.gl["total"].astype(np.float64), run.physical["total"].mean

    def bias(mask):
        return 100.0 * (gl[mask].mean() - phys[mask].mean()) / phys[mask].mean()

    result = run.result
    assert result.metrics["total"].bias_percent.value == pytest.approx(bias(lit), rel=1e-9)
    assert result.emitter_pixels.pixels == int(emitters.sum())
    assert result.emitter_pixels.metrics.bias_percent.value == pytest.approx(bias(emitters), rel=1e-9)
    assert bias(emitters) < -80.0  # GL's emission clamped to 1 against radiance 8, 6, 4
    steps = result.ladder.steps
    assert steps[0].value == pytest.approx(gl[lit].mean(), rel=1e-6)  # the same pixels (the ladder sums in float32)


def test_example_room_is_its_import():
    """examples/models/room.toml is what run-bench import writes for room.obj, and it loads."""
    folder = Path(__file__).resolve().parents[1] / "examples" / "models"
    scene = import_model(folder / "room.obj", scene_path=folder / "room.toml")
    written = tomllib.loads(scene_text(scene, "room.obj"))
    committed = tomllib.loads((folder / "room.toml").read_text())
    assert _approx_equal(committed, written)  # floats to 1e-12: any CPU's rounding
    loaded = load_scene(folder / "room.toml")
    assert [s.name for s in loaded.shapes] == ["white", "red", "green", "box", "lamp"]
    assert [light.stands_in_for for light in loaded.lights] == ["lamp"]


def _approx_equal(a, b) -> bool:
    """Equal TOML data, floats to 1e-12 relative (a centroid's last bits may differ between CPUs)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_approx_equal(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_approx_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, float):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-15)
    return a == b


def test_the_rooms_physical_total_is_mitsubas_own_render_of_the_model(tmp_path):
    """The imported room, Lambertian (the box's Ks set to 0 in a copy of its MTL), path traced by the testbench
    and by Mitsuba alone: its built-in ``diffuse`` BSDF (reflectance Kd), ``area`` emitter (radiance Ke) and
    ``path`` integrator on the same triangles and camera.  The means over the lit surfaces agree within 1.5 %
    and within the two renders' noise (z < 4: independent samples, so the tolerance is statistics)."""
    import mitsuba as mi

    from bench.compare.stats import image_mean_stderr
    from bench.gl import emitter_pixels
    from bench.opengl.pixel_check import same_shape_neighbourhood
    from bench.physical import PhysicalOptions
    from bench.scene.camera import sensor_dict
    from bench.scene.mitsuba import scene_meshes

    folder = Path(__file__).resolve().parents[1] / "examples" / "models"
    (tmp_path / "room.obj").write_text((folder / "room.obj").read_text())
    (tmp_path / "room.mtl").write_text((folder / "room.mtl").read_text().replace("Ks 0.25 0.25 0.25", "Ks 0 0 0"))
    scene = with_overrides(import_model(tmp_path / "room.obj"), resolution=(64, 64))
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    # Mitsuba's own sensor averages each pixel's area, the testbench's rays its centre: the two agree away from
    # edges, where a pixel and its eight neighbours see one surface (beside the lamp, its radiance would bleed in)
    lit = same_shape_neighbourhood(np.where(gb.hit, gb.shape_index, -1)) & ~emitter_pixels(scene, gb)
    spp = 256
    ours = render_terms(scene, spp, 3, meshes=meshes)["total"]

    shapes = {}
    for i, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        m = mi.Mesh(f"s{i}", len(mesh.positions), len(mesh.faces), has_vertex_normals=False)
        params = mi.traverse(m)
        params["vertex_positions"] = np.ravel(np.asarray(mesh.positions, dtype=np.float32))
        params["faces"] = np.ravel(np.asarray(mesh.faces, dtype=np.uint32))
        params.update()
        m.write_ply(str(tmp_path / f"s{i}.ply"))  # the same triangles, in a file Mitsuba's own loader reads
        diffuse = {"type": "diffuse", "reflectance": {"type": "rgb", "value": shape.material.diffuse[:3]}}
        shapes[f"s{i}"] = {"type": "ply", "filename": str(tmp_path / f"s{i}.ply"), "face_normals": True,
                           "bsdf": diffuse}  # fmt: skip
        if max(shape.material.emission[:3]) > 0:
            emission = {"type": "rgb", "value": shape.material.emission[:3]}
            shapes[f"s{i}"]["emitter"] = {"type": "area", "radiance": emission}
    depth = PhysicalOptions().max_depth
    sensor = sensor_dict(scene.camera, {"type": "independent", "sample_count": spp})
    builtin = mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": depth}, "sensor": sensor,
                            **shapes})  # fmt: skip
    theirs = np.asarray(mi.render(builtin, seed=11, spp=spp), dtype=np.float64)[..., :3]

    a, b = ours.mean[lit].mean(), theirs[lit].mean()
    se = image_mean_stderr(ours.stderr[lit]) * np.sqrt(2.0)  # the built-in render's error taken as ours: same spp
    assert abs(a / b - 1) < 0.015 and abs(a - b) < 4 * se, (a / b, (a - b) / se)
