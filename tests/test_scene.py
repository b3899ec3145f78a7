"""The scene format: OpenGL defaults, the material table, and one-line errors naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.scene import Light, LightModel, Material, Scene, SceneError, Shape, gl_materials, load_scene

SCENES = sorted((Path(__file__).parent.parent / "scenes").glob("*.toml"))

MINIMAL = """
[[shapes]]
type = "sphere"
"""


def write(tmp_path: Path, text: str, name: str = "scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_gl_defaults():
    # GL_LIGHT0, the default material and the default light model (OpenGL 2.1 tables 6.10-6.13)
    light = Light()
    assert light.position == (0.0, 0.0, 1.0, 0.0)
    assert light.ambient == (0.0, 0.0, 0.0, 1.0)
    assert light.diffuse == light.specular == (1.0, 1.0, 1.0, 1.0)
    assert light.spot_direction == (0.0, 0.0, -1.0)
    assert (light.spot_exponent, light.spot_cutoff) == (0.0, 180.0)
    assert (light.constant_attenuation, light.linear_attenuation, light.quadratic_attenuation) == (1.0, 0.0, 0.0)
    m = Material()
    assert m.ambient == (0.2, 0.2, 0.2, 1.0) and m.diffuse == (0.8, 0.8, 0.8, 1.0)
    assert m.specular == m.emission == (0.0, 0.0, 0.0, 1.0) and m.shininess == 0.0
    lm = LightModel()
    assert lm.ambient == (0.2, 0.2, 0.2, 1.0)
    assert not lm.local_viewer and not lm.two_side and not lm.separate_specular and lm.clamp
    assert (lm.specular, lm.shading, lm.max_lights) == ("blinn", "fragment", 8)


def test_colours_take_three_or_four_components():
    assert Material(diffuse=(0.1, 0.2, 0.3)).diffuse == (0.1, 0.2, 0.3, 1.0)
    assert Material(diffuse=(0.1, 0.2, 0.3, 0.5)).diffuse == (0.1, 0.2, 0.3, 0.5)
    with pytest.raises(SceneError, match="diffuse"):
        Material(diffuse=(0.1, 0.2))


def test_material_table_has_the_classic_24():
    table = gl_materials()
    assert len(table) == 24
    assert {"emerald", "gold", "yellow rubber", "white plastic"} <= set(table)
    gold = table["gold"]
    # Values of the classic table: shininess = 0.4 * 128
    assert gold.diffuse[:3] == (0.75164, 0.60648, 0.22648)
    assert gold.shininess == pytest.approx(51.2)


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_starter_scenes_load(path):
    scene = load_scene(path)
    assert isinstance(scene, Scene) and scene.shapes
    assert scene.path == path


def test_starter_set_covers_each_light_type_and_the_lecture_examples():
    scenes = [load_scene(p) for p in SCENES]
    lights = [light for s in scenes for light in s.lights]
    assert any(light.is_directional for light in lights)
    assert any(not light.is_directional and not light.is_spot for light in lights)
    assert any(light.is_spot for light in lights)
    assert any(len(s.lights) >= 2 for s in scenes)
    types = {shape.type for s in scenes for shape in s.shapes}
    assert {"cube", "sphere", "rectangle", "teapot"} <= types
    teapots = [shape for s in scenes for shape in s.shapes if shape.type == "teapot"]
    assert any(t.material.name in gl_materials() for t in teapots)


def test_minimal_scene_gets_gl_defaults(tmp_path):
    scene = load_scene(write(tmp_path, MINIMAL))
    assert scene.name == "scene"
    assert scene.lights == ()
    assert scene.light_model == LightModel()
    assert scene.shapes[0].material == Material()


def test_named_inline_and_based_materials(tmp_path):
    text = """
[materials.red]
diffuse = [0.9, 0.1, 0.1]

[[shapes]]
type = "sphere"
material = "red"

[[shapes]]
type = "cube"
material = "jade"

[[shapes]]
type = "rectangle"
material = { base = "gold", shininess = 10 }
back_material = { diffuse = [0, 0, 1] }
"""
    scene = load_scene(write(tmp_path, text))
    red, jade, based = (s.material for s in scene.shapes)
    assert red.diffuse == (0.9, 0.1, 0.1, 1.0) and red.ambient == Material().ambient
    assert jade == gl_materials()["jade"]
    assert based.shininess == 10.0 and based.diffuse == gl_materials()["gold"].diffuse
    assert scene.shapes[2].back_material.diffuse == (0.0, 0.0, 1.0, 1.0)


BAD = [
    ("shapes[0].colour", '[[shapes]]\ntype = "sphere"\ncolour = 1\n'),
    ("bogus", 'bogus = 1\n[[shapes]]\ntype = "sphere"\n'),
    ("shapes[0].material.shininess", '[[shapes]]\ntype = "sphere"\nmaterial = { shininess = 129 }\n'),
    ("shapes[0].material.shininess", '[[shapes]]\ntype = "sphere"\nmaterial = { shininess = -1 }\n'),
    ("lights[0].spot_cutoff", "[[lights]]\nspot_cutoff = 95\n" + MINIMAL),
    ("lights[0].spot_cutoff", "[[lights]]\nspot_cutoff = -1\n" + MINIMAL),
    ("lights[0].linear_attenuation", "[[lights]]\nlinear_attenuation = -0.5\n" + MINIMAL),
    ("lights[0].constant_attenuation", "[[lights]]\nconstant_attenuation = 0\n" + MINIMAL),
    ("lights[0].position", "[[lights]]\nposition = [1, 2, 3, 0.5]\n" + MINIMAL),
    ("lights[0].position", "[[lights]]\nposition = [1, 2, 3]\n" + MINIMAL),
    ("lights[0].spot_direction", "[[lights]]\nspot_direction = [0, 0, 0]\n" + MINIMAL),
    ("lights[0].diffuse", '[[lights]]\ndiffuse = "white"\n' + MINIMAL),
    ("lights", "[[lights]]\n" * 9 + MINIMAL),
    ("light_model.local_viewer", '[light_model]\nlocal_viewer = "yes"\n' + MINIMAL),
    ("light_model.specular", '[light_model]\nspecular = "cook-torrance"\n' + MINIMAL),
    ("light_model.shading", '[light_model]\nshading = "flat"\n' + MINIMAL),
    ("camera.fov", "[camera]\nfov = 0\n" + MINIMAL),
    ("camera.resolution", "[camera]\nresolution = [0, 10]\n" + MINIMAL),
    ("shapes[0].type", '[[shapes]]\ntype = "torus"\n'),
    ("shapes[0].type", "[[shapes]]\nradius = 1\n"),
    ("shapes[0].material", '[[shapes]]\ntype = "sphere"\nmaterial = "unobtainium"\n'),
    ("shapes[0].radius", '[[shapes]]\ntype = "sphere"\nradius = "big"\n'),
    ("shapes[0].filename", '[[shapes]]\ntype = "mesh"\nfilename = "missing.obj"\n'),
    ("shapes", 'name = "no shapes"\n'),
]


@pytest.mark.parametrize(("key", "text"), BAD, ids=[f"{i}-{k}" for i, (k, _) in enumerate(BAD)])
def test_bad_input_names_file_and_key(tmp_path, key, text):
    path = write(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {key}"), message


def test_malformed_and_missing_files(tmp_path):
    with pytest.raises(SceneError, match="malformed TOML"):
        load_scene(write(tmp_path, "[camera\n"))
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "nope.toml")


def test_max_lights_option_lifts_the_limit(tmp_path):
    text = "[light_model]\nmax_lights = 12\n" + "[[lights]]\n" * 12 + MINIMAL
    assert len(load_scene(write(tmp_path, text)).lights) == 12


def test_w_other_than_0_or_1_is_refused_in_files_but_homogeneous_in_the_model(tmp_path):
    # A Light built in code may use any w != 0 (GL divides by w); scene files keep to 0 or 1.
    assert Light(position=(2.0, 4.0, 6.0, 2.0)).position[3] == 2.0
    with pytest.raises(SceneError, match="position"):
        load_scene(write(tmp_path, "[[lights]]\nposition = [2, 4, 6, 2]\n" + MINIMAL))


def test_shape_validation():
    with pytest.raises(SceneError, match="normals"):
        Shape(type="cube", normals="analytic")
    with pytest.raises(SceneError, match="scale"):
        Shape(type="cube", scale=0)
    assert Shape(type="cube", scale=2).scale == (2.0, 2.0, 2.0)
    assert Shape(type="sphere").normal_mode == "analytic"
    assert Shape(type="cube").normal_mode == "face"
