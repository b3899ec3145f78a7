"""The engines' light laws: each at fixed points against its closed form written from its source, in the float32
kernel, under Mesa through the testbench's GLSL, differentiated, and end to end against physical light.

The closed forms below are written from the engines' shader files (named in each law's ``SOURCE``), not from
``bench.laws``: a law that drifts from its engine fails here.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bench.laws import CONE_LAWS, DISTANCE_LAWS, ENGINES, GLAttenuation, GLSpot, LawError, read_cone, read_falloff
from bench.scene import Light, LightModel, Material, SceneError, scene_from_dict


def sat(x):
    return np.clip(x, 0.0, 1.0)


def w1(d, r):
    return sat(1.0 - (d / r) ** 4)


def w2(d, r):
    return w1(d, r) ** 2


# law name -> closed form A(d; r, decay, metres per unit), from each engine's shader source.
CLOSED_FORMS = {
    "inverse-square": lambda d, r, k, m: 1.0 / d**2,
    "gltf": lambda d, r, k, m: w1(d, r) / d**2,  # KHR_lights_punctual README, "Range Property"
    "sample-viewer": lambda d, r, k, m: w1(d, r) / d**2,  # punctual.glsl getRangeAttenuation
    "threejs": lambda d, r, k, m: w2(d, r) / np.maximum(d**k, 0.01 / m**k),  # getDistanceAttenuation (r155+)
    "threejs-legacy": lambda d, r, k, m: sat(1.0 - d / r) ** k,  # LEGACY_LIGHTS branch (r154)
    "filament": lambda d, r, k, m: w2(d, r) / np.maximum(d**2, (0.01 / m) ** 2),  # 1e-4 m^2
    "unreal": lambda d, r, k, m: w2(d, r) / (d**2 + (0.01 / m) ** 2),  # 1 cm^2
    "godot": lambda d, r, k, m: w2(d, r) * np.maximum(d, 1e-4 / m) ** -k,  # get_omni_attenuation
    "babylon-standard": lambda d, r, k, m: np.maximum(0.0, 1.0 - d / r),
    "babylon-physical": lambda d, r, k, m: 1.0 / np.maximum(d**2, 1e-7),
    "babylon-gltf": lambda d, r, k, m: w2(d, r) / np.maximum(d**2, 1e-7),
    "unity-urp": lambda d, r, k, m: w2(d, r) / np.maximum(d**2, 6.103515625e-05 / m**2),  # HALF_MIN
}
DISTANCES = np.array([1e-3, 0.02, 0.3, 1.0, 2.5, 4.0, 6.0, 7.9, 8.0, 12.0])


def _distance_law(name: str, r: float = 8.0, decay: float | None = None, m: float = 1.0):
    cls = DISTANCE_LAWS[name]
    return cls(range=r if cls.HAS_RANGE else None, decay=decay if cls.HAS_DECAY else None, metres_per_unit=m)


def test_every_law_named_by_the_issue_is_registered():
    names = ["gl", "inverse-square", "gltf", "sample-viewer", "threejs", "threejs-legacy", "filament", "unreal",
             "godot", "babylon-standard", "babylon-physical", "babylon-gltf", "unity-urp"]  # fmt: skip
    assert list(DISTANCE_LAWS) == names
    assert set(CONE_LAWS) == set(names) - {"inverse-square"}
    assert set(ENGINES) == set(CONE_LAWS)


@pytest.mark.parametrize("name", sorted(CLOSED_FORMS))
@pytest.mark.parametrize("m", [1.0, 0.01])
def test_distance_law_matches_its_closed_form(name, m):
    decay = 1.5 if DISTANCE_LAWS[name].HAS_DECAY else None
    law = _distance_law(name, 8.0, decay, m)
    k = law.decay if law.HAS_DECAY else 2.0
    expected = CLOSED_FORMS[name](DISTANCES, 8.0, k, m)
    got = np.asarray(law.attenuation(DISTANCES), dtype=np.float64)
    assert np.allclose(got, expected, rtol=1e-12, atol=0.0), (got, expected)
    assert got[DISTANCES >= 8.0].max() == 0.0 or not law.HAS_RANGE or name in ("threejs-legacy",)


@pytest.mark.parametrize("name, value", [("gltf", 0.9375), ("sample-viewer", 0.9375), ("threejs", 0.87890625),
                                         ("filament", 0.87890625), ("babylon-gltf", 0.87890625),
                                         ("unity-urp", 0.87890625)])  # fmt: skip
def test_value_at_half_the_range(name, value):
    """At d = r/2 over 1/d^2: 1 - 1/16 (W1), (1 - 1/16)^2 (W2); the clamps lie far nearer the light."""
    law = _distance_law(name, 8.0, 2.0)
    assert float(law.attenuation(4.0)) * 16.0 == pytest.approx(value, rel=1e-15)


def test_no_range_is_no_window():
    for name in ("gltf", "threejs", "filament", "unreal", "godot", "unity-urp", "babylon-gltf"):
        law = DISTANCE_LAWS[name](decay=2.0 if DISTANCE_LAWS[name].HAS_DECAY else None)
        assert float(law.attenuation(1e4)) * 1e8 == pytest.approx(1.0, rel=1e-9), name


def test_default_decays_are_the_engines():
    """three.js's PointLight decay is 2 (since r147); Godot's Light3D attenuation is 1, a 1/d light."""
    assert DISTANCE_LAWS["threejs"]().decay == 2.0
    assert DISTANCE_LAWS["threejs-legacy"]().decay == 2.0
    assert DISTANCE_LAWS["godot"]().decay == 1.0


def _t(c, cos_i, cos_o, floor):
    diff = cos_i - cos_o
    return sat((c - cos_o) / (max(diff, floor) if floor else diff))


def _smooth(c, cos_i, cos_o):
    t = sat((c - cos_o) / (cos_i - cos_o))
    return t * t * (3 - 2 * t)


CONE_FORMS = {  # name -> f(c, cos I, cos O, exponent)
    "gltf": lambda c, i, o, e: _t(c, i, o, 0.001) ** 2,
    "sample-viewer": lambda c, i, o, e: _smooth(c, i, o),
    "threejs": lambda c, i, o, e: _smooth(c, i, o),
    "threejs-legacy": lambda c, i, o, e: _smooth(c, i, o),
    "filament": lambda c, i, o, e: _t(c, i, o, 1.0 / 1024.0) ** 2,
    "unreal": lambda c, i, o, e: _t(c, i, o, None) ** 2,
    "godot": lambda c, i, o, e: 1.0 - np.maximum(1e-4, (1.0 - np.maximum(c, o)) / (1.0 - o)) ** (1.0 / e),
    "babylon-standard": lambda c, i, o, e: np.where(c >= o, np.maximum(c, 0.0) ** e, 0.0),
    "babylon-physical": lambda c, i, o, e: np.exp2(6.64385618977 / (1.0 - o) * (c - 1.0)),  # -log2(0.01), as written
    "babylon-gltf": lambda c, i, o, e: _t(c, i, o, 0.001) ** 2,
    "unity-urp": lambda c, i, o, e: _t(c, i, o, 0.001) ** 2,
}
ANGLES = np.array([0.0, 10.0, 19.9, 20.0, 25.0, 27.5, 30.0, 34.9, 35.0, 40.0, 80.0])


@pytest.mark.parametrize("name", sorted(CONE_FORMS))
def test_cone_law_matches_its_closed_form(name):
    cls = CONE_LAWS[name]
    cone = cls(20.0 if cls.HAS_INNER else 0.0, 35.0, 3.0 if cls.HAS_EXPONENT else None)
    c = np.cos(np.radians(ANGLES))
    expected = CONE_FORMS[name](c, math.cos(math.radians(20.0)), math.cos(math.radians(35.0)), 3.0)
    got = np.asarray(cone.factor(c), dtype=np.float64)
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-15), (got, expected)


def test_cones_disagree_halfway_in_cosine():
    """Halfway between cos O and cos I: t^2 = 0.25, smoothstep 0.5 (the issue's measurement)."""
    cos_i, cos_o = math.cos(math.radians(20.0)), math.cos(math.radians(35.0))
    half = 0.5 * (cos_i + cos_o)
    assert float(CONE_LAWS["gltf"](20.0, 35.0).factor(half)) == pytest.approx(0.25, rel=1e-12)
    assert float(CONE_LAWS["threejs"](20.0, 35.0).factor(half)) == pytest.approx(0.5, rel=1e-12)


def _light_table(**extra) -> dict:
    return {"position": [0.0, 2.0, 0.0, 1.0], "diffuse": [1.0, 1.0, 1.0], "spot_direction": [0.0, -1.0, 0.0], **extra}


def test_scene_files_read_the_laws_and_keep_gl_as_default():
    light = _light_table(falloff={"law": "gltf", "range": 8.0},
                         cone={"law": "gltf", "inner_angle": 20.0, "outer_angle": 35.0})  # fmt: skip
    assert read_falloff(light) == DISTANCE_LAWS["gltf"](range=8.0)
    assert read_cone(light) == CONE_LAWS["gltf"](20.0, 35.0)
    gl = _light_table(quadratic_attenuation=0.5, spot_cutoff=30.0)
    assert read_falloff(gl) == GLAttenuation(1.0, 0.0, 0.5) and read_cone(gl) == GLSpot(30.0)


@pytest.mark.parametrize(
    "falloff, cone, key",
    [
        ({"law": "nope"}, None, "falloff.law"),
        ({"law": "gltf", "range": 0.0}, None, "falloff.range"),
        ({"law": "gltf", "range": math.inf}, None, "falloff.range"),
        ({"law": "threejs", "decay": 4.01}, None, "falloff.decay"),
        ({"law": "gltf", "decay": 2.0}, None, "falloff.decay"),  # glTF's law has no decay
        (None, {"law": "gltf", "inner_angle": 35.0, "outer_angle": 35.0}, "cone.inner_angle"),
        (None, {"law": "gltf", "outer_angle": 90.5}, "cone.outer_angle"),
        (None, {"law": "godot", "outer_angle": 30.0, "exponent": 0.0}, "cone.exponent"),
    ],
)
def test_bad_laws_name_their_key(falloff, cone, key):
    light = _light_table(**({"falloff": falloff} if falloff else {}), **({"cone": cone} if cone else {}))
    with pytest.raises(LawError, match=rf"^{key.replace('.', '[.]')}: "):
        read_falloff(light) if falloff else read_cone(light)


def test_metres_per_unit_moves_the_clamp_and_reaches_every_light():
    data = {"metres_per_unit": 0.01, "shapes": [{"type": "sphere"}],
            "lights": [_light_table(falloff={"law": "threejs", "range": 800.0})]}  # fmt: skip
    scene = scene_from_dict(data)
    law = scene.lights[0].falloff
    assert law.metres_per_unit == 0.01 and law.near_clamp == pytest.approx(10.0)  # 0.1 m = 10 centimetre units
    moved = dataclasses.replace(scene, metres_per_unit=1.0)
    assert moved.lights[0].falloff.metres_per_unit == 1.0
    with pytest.raises(SceneError, match="metres_per_unit"):
        scene_from_dict({**data, "metres_per_unit": -1.0})


# ------------------------------------------------------------------ the float32 kernel


def _plane_points(n: int = 33) -> tuple[np.ndarray, np.ndarray]:
    """Eye-space points of a floor under a light at the origin's y = 2 (the modelview is the identity here)."""
    u = np.linspace(-3.0, 3.0, n)
    x, z = np.meshgrid(u, u)
    points = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    return points, np.tile([0.0, 1.0, 0.0], (len(points), 1))


LIT = Material(ambient=(0, 0, 0, 1), diffuse=(1, 1, 1, 1), specular=(0, 0, 0, 1))
DARK_MODEL = LightModel(ambient=(0.0, 0.0, 0.0, 1.0))


@pytest.mark.parametrize("engine", [e for e in ENGINES if e != "gl"])
def test_kernel_applies_each_engine_law_in_float32(engine):
    """The kernel's diffuse term against Ld cos(theta) A(d) spot(c) in float64, to float32 rounding (a few ulp)."""
    from bench.gl import light_vertices

    cone_cls = CONE_LAWS[engine]
    cone = cone_cls(20.0 if cone_cls.HAS_INNER else 0.0, 45.0)
    light = Light(position=(0.5, 2.0, 0.0, 1.0), spot_direction=(0.0, -1.0, 0.0), cone=cone,
                  falloff=_distance_law(engine, 3.5))  # fmt: skip
    points, normals = _plane_points()
    lit = light_vertices(points, normals, [light], LIT, DARK_MODEL)
    to_light = np.array([0.5, 2.0, 0.0]) - points
    d = np.linalg.norm(to_light, axis=1)
    cos_i = to_light[:, 1] / d
    k = light.falloff.decay if light.falloff.HAS_DECAY else 2.0
    c = to_light[:, 1] / d  # the axis points straight down
    inner = math.cos(math.radians(cone.inner_angle))
    spot = CONE_FORMS[engine](c, inner, math.cos(math.radians(45.0)), cone.exponent or 1.0)
    expected = cos_i * CLOSED_FORMS[engine](d, 3.5, k, 1.0) * spot
    assert np.allclose(lit["diffuse"][:, 1], expected, rtol=2e-5, atol=2e-6)
    assert (expected < 1e-3 * expected.max()).any() and (expected > 0.05).any()  # the window and the cone show


# Every engine's laws, each parameter of theirs once at least: a range where the law has one, else an angle.
GRADIENT_CASES = [
    *[(e, "falloff.range") for e in ENGINES if e not in ("gl", "babylon-physical")],
    ("babylon-physical", "cone.outer_angle"), ("threejs", "falloff.decay"), ("godot", "falloff.decay"),
    ("gltf", "cone.outer_angle"), ("threejs", "cone.inner_angle"), ("godot", "cone.exponent"),
    ("babylon-standard", "cone.exponent"), ("unity-urp", "cone.inner_angle"), ("filament", "cone.outer_angle"),
]  # fmt: skip


@pytest.mark.parametrize("engine, key", GRADIENT_CASES)
def test_kernel_derivative_in_each_parameter_matches_differences(engine, key):
    """d(sum of the diffuse term)/d(parameter) by the kernel's AD against a central difference of the kernel."""
    import drjit as dr
    import mitsuba as mi

    from bench.gl import light_terms

    cone_cls = CONE_LAWS[engine]
    light = Light(position=(0.5, 2.0, 0.0, 1.0), spot_direction=(0.0, -1.0, 0.0),
                  cone=cone_cls(20.0 if cone_cls.HAS_INNER else 0.0, 45.0),
                  falloff=_distance_law(engine, 3.5))  # fmt: skip
    points, normals = _plane_points(65)
    p, n = mi.Vector3f(*points.T.astype(np.float32)), mi.Vector3f(*normals.T.astype(np.float32))
    v0 = light.law_parameters()[key]

    def total(value: float, grad: bool = False):
        x = mi.Float(value)
        if grad:
            dr.enable_grad(x)
        lit = light_terms(p, n, [light], LIT, DARK_MODEL, values={f"lights[0].{key}": x})
        s = dr.sum(lit["diffuse"].y)
        if grad:
            dr.backward(s)
            return float(dr.grad(x)[0])
        return float(s[0])

    h = 1e-2 * max(abs(v0), 1.0)
    fd = (total(v0 + h) - total(v0 - h)) / (2.0 * h)
    ad = total(v0, grad=True)
    assert abs(fd) > 1e-3, f"{engine} {key}: no slope to compare"
    assert ad == pytest.approx(fd, rel=2e-2), f"{engine} {key}: AD {ad}, FD {fd}"


# ------------------------------------------------------------------ real OpenGL (Mesa) through the law shaders

SPOT_SPHERE = """
name = "law sphere"
[camera]
eye = [0.0, 3.0, 3.0]
target = [0.0, 0.0, 0.0]
resolution = [48, 48]
[light_model]
shading = "{shading}"
two_side = true
[[lights]]
position = [0.3, 2.2, 0.2, 1.0]
diffuse = [1.0, 0.9, 0.8]
specular = [0.5, 0.5, 0.5]
spot_direction = [0.0, -1.0, -0.3]
falloff = {falloff}
cone = {cone}
[[lights]]
position = [-1.0, 1.0, 1.0, 1.0]
diffuse = [0.3, 0.4, 0.5]
quadratic_attenuation = 0.5
[[shapes]]
type = "sphere"
slices = 64
stacks = 32
material = {{ ambient = [0.2, 0.2, 0.2], diffuse = [0.7, 0.7, 0.7], specular = [0.3, 0.3, 0.3], shininess = 16.0 }}
"""


def _toml_table(law) -> str:
    (table,) = law.fields().values()
    return (
        "{ " + ", ".join(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in table.items()) + " }"
    )


@pytest.mark.parametrize("shading", ["fragment", "vertex"])
@pytest.mark.parametrize("engine", [e for e in ENGINES if e != "gl"])
def test_mesa_renders_every_law_as_the_kernel_does(engine, shading, tmp_path):
    """The GLSL check of results.json's ``opengl``: compared and passed for every engine's laws, per fragment and
    per vertex, beside a GL light (the image tolerance of bench.opengl.pixel_check)."""
    from bench.gl import render_gbuffer, shade_image
    from bench.opengl.mesa import mesa_available
    from bench.opengl.opengl_check import check_against_mesa
    from bench.scene import load_scene
    from bench.scene.mitsuba import scene_meshes

    if not mesa_available():
        pytest.skip("OSMesa is not available")
    cone_cls = CONE_LAWS[engine]
    cone = cone_cls(15.0 if cone_cls.HAS_INNER else 0.0, 40.0)
    path = tmp_path / "sphere.toml"
    path.write_text(SPOT_SPHERE.format(shading=shading, falloff=_toml_table(_distance_law(engine, 3.0)),
                                      cone=_toml_table(cone)))  # fmt: skip
    scene = load_scene(path)
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    total = shade_image(scene, gb, meshes=meshes)["total"]
    summary, _ = check_against_mesa(scene, meshes, gb, total)
    assert summary["compared"] and summary["passed"], summary
    assert summary["interior_pixels"] > 400
    # The check can fail: another engine's laws in the kernel's image differ from Mesa's beyond the tolerance.
    other = "sample-viewer" if engine in ("gltf", "filament", "unreal", "babylon-gltf", "unity-urp") else "gltf"
    swapped = dataclasses.replace(scene, lights=(dataclasses.replace(scene.lights[0], cone=CONE_LAWS[other](15.0, 40.0),
                                                                     falloff=_distance_law(other, 3.0)),
                                                 scene.lights[1]))  # fmt: skip
    wrong = shade_image(swapped, gb, meshes=meshes)["total"]
    summary, _ = check_against_mesa(scene, meshes, gb, wrong)
    assert not summary["passed"], engine
