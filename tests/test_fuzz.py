"""Property-based tests: scenes generated from the schema, valid and mutated, load as a clean ``Scene`` or a clean
one-line ``SceneError``, never another exception; a few valid ones render at 8x8 without an abort or a NaN.

Mutations: wrong types, numbers at and beyond float32's range (huge, tiny, inf, nan), missing and unknown keys,
deep nesting, control characters in keys and strings; and for ``load_scene`` byte-level edits of a scene file.
Deterministic (``derandomize``, no example database) so that CI sees the same examples every time.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from bench.base.messages import LINE_LIMIT
from bench.run.scene import NO_SURFACE, run_scene
from bench.scene import NORMAL_MODES, SHAPE_TYPES, Scene, SceneError, load_scene, scene_from_dict, scene_hash
from bench.scene.mitsuba import scene_meshes

CORPUS = Path(__file__).parent / "bad_inputs"
SCENE_PATH = CORPUS / "scenes" / "fuzz.toml"  # never written: mesh file names are relative to its folder
MESHES = ["../meshes/triangle.obj", "../meshes/garbage.ply", "../meshes/degenerate.obj", "../meshes/missing.obj",
          "../meshes/coordinates-1e9.obj", "../meshes/triangle.stl"]  # fmt: skip
COMMON = dict(derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))

EDGES = [0.0, -0.0, 5e-324, 1e-300, -1e-300, 1e-30, 1e-18, 1e-6, 1e6, -1e6, 1e7, 1e18, 1e19, 1e30, 1e200, 1e308,
         -1e308, math.inf, -math.inf, math.nan, 2**63 - 1, -(2**63), 2**70, 10**400]  # fmt: skip


def nested(depth: int) -> list:
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


number = st.one_of(st.integers(-5, 5), st.floats(-10, 10), st.sampled_from(EDGES), st.floats())
text = st.text(alphabet=st.characters(codec="utf-8"), max_size=6)
junk = st.recursive(
    st.one_of(st.none(), st.booleans(), number, text, st.dates(), st.builds(nested, st.integers(0, 3000))),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(text, inner, max_size=3),
    max_leaves=6,
)


def vec(n: int, low: float = -10.0, high: float = 10.0) -> st.SearchStrategy:
    return st.lists(st.floats(low, high), min_size=n, max_size=n)


def table(fields: dict[str, st.SearchStrategy]) -> st.SearchStrategy[dict]:
    """A valid TOML table: each field present or not."""
    return st.fixed_dictionaries({}, optional=fields)


colour = st.lists(st.floats(0, 1), min_size=3, max_size=4)
name = st.text(alphabet=st.characters(codec="utf-8", categories=["L", "N", "Zs"]), min_size=1, max_size=8)
camera = table({"eye": st.sampled_from([[0, 0, 5], [3, 2, 4], [0, 5, 0.1]]), "target": vec(3, -1, 1),
                "up": st.sampled_from([[0, 1, 0], [1, 0, 0]]), "fov": st.floats(1, 170),
                "resolution": st.lists(st.integers(1, 64), min_size=2, max_size=2)})  # fmt: skip
light_model = table({"ambient": colour, "local_viewer": st.booleans(), "two_side": st.booleans(),
                     "separate_specular": st.booleans(), "clamp": st.booleans(),
                     "specular": st.sampled_from(["blinn", "phong"]),
                     "shading": st.sampled_from(["fragment", "vertex"]), "max_lights": st.integers(3, 10)})  # fmt: skip
light = table({"position": st.builds(lambda p, w: [*p, w], vec(3, 1, 10), st.sampled_from([0.0, 1.0])),
               "ambient": colour, "diffuse": colour, "specular": colour, "spot_direction": vec(3, 1, 2),
               "spot_exponent": st.floats(0, 128), "spot_cutoff": st.one_of(st.floats(0, 90), st.just(180.0)),
               "constant_attenuation": st.floats(0.5, 2), "linear_attenuation": st.floats(0, 2),
               "quadratic_attenuation": st.floats(0, 2)})  # fmt: skip
inline_material = table({"ambient": colour, "diffuse": colour, "specular": colour, "emission": colour,
                         "shininess": st.floats(0, 128), "base": st.sampled_from(["gold", "jade"])})  # fmt: skip
material = st.one_of(st.sampled_from(["gold", "emerald", "red"]), inline_material)
shape = st.builds(
    lambda kind, rest: {"type": kind, **rest},
    st.sampled_from(SHAPE_TYPES),
    table({"radius": st.floats(0.1, 3), "slices": st.integers(3, 12), "stacks": st.integers(2, 8),
           "subdivisions": st.integers(1, 2), "filename": st.sampled_from(MESHES), "translate": vec(3),
           "normals": st.sampled_from(["", *NORMAL_MODES]), "rotate": vec(4, 0.1, 90),
           "scale": st.one_of(st.floats(0.1, 3), vec(3, 0.1, 3)), "material": material, "back_material": material,
           "name": name}),
)  # fmt: skip
valid_scene = st.builds(
    lambda shapes, rest: {"shapes": shapes, **rest},
    st.lists(shape, min_size=1, max_size=3),
    table({"name": name, "description": st.text(max_size=20), "camera": camera, "light_model": light_model,
           "lights": st.lists(light, max_size=3), "materials": st.fixed_dictionaries({"red": inline_material})}),
)  # fmt: skip

wrong = st.one_of(junk, number, st.lists(number, max_size=5), st.builds(lambda n: list(range(n)), st.integers(0, 5000)))
odd_key = st.one_of(text, st.sampled_from(["type", "\n", "\x1b[2J", "k" * 500]))


def places(data: object, path: tuple = ()) -> list[tuple]:
    """Every path into nested tables and arrays (the value at each can be mutated)."""
    found = [path]
    if len(path) > 6:  # not into a nest of thousands of arrays
        return found
    if isinstance(data, dict):
        for k, v in data.items():
            found += places(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            found += places(v, (*path, i))
    return found


@st.composite
def mutated_scene(draw: st.DrawFn) -> dict:
    """A valid scene with up to three mutations: a value replaced, a key removed, an unknown key added."""
    data = copy.deepcopy(draw(valid_scene))  # drawn values may share lists with the strategies
    for _ in range(draw(st.integers(0, 3))):
        path = draw(st.sampled_from(places(data)))
        if not path:
            continue
        parent = data
        for step in path[:-1]:
            parent = parent[step]
        how = draw(st.sampled_from(["replace", "replace", "remove", "add key", "nest"]))
        if how == "replace":
            parent[path[-1]] = draw(wrong)
        elif how == "remove":
            del parent[path[-1]]
        elif how == "nest":
            parent[path[-1]] = draw(st.builds(nested, st.integers(1, 3000)))
        elif isinstance(parent, dict):
            parent[draw(odd_key)] = draw(wrong)
    return data


def assert_clean(err: SceneError) -> None:
    message = str(err)
    assert message.isprintable() and len(message) <= LINE_LIMIT, repr(message)


@settings(max_examples=1000, **COMMON)
@given(mutated_scene())
def test_generated_scenes_load_cleanly_or_fail_in_one_line(data):
    try:
        scene = scene_from_dict(data, SCENE_PATH)
    except SceneError as err:
        assert_clean(err)
        assert str(err).startswith(f"{SCENE_PATH}: ")
        event("refused: " + str(err)[len(str(SCENE_PATH)) + 2 :].split(":")[0].split("[")[0])
        return
    assert isinstance(scene, Scene)
    assert len(scene_hash(scene)) == 16
    try:
        meshes = scene_meshes(scene)
    except SceneError as err:
        assert_clean(err)
        assert str(err).startswith(f"{SCENE_PATH}: shapes")
        event("tessellation refused")
        return
    event("loaded and tessellated")
    for mesh in meshes:
        assert np.abs(mesh.positions).max() <= 1e6 and np.isfinite(mesh.normals).all()


VALID = (CORPUS.parent.parent / "scenes" / "spot-square.toml").read_bytes()


@settings(max_examples=300, **COMMON)
@given(st.lists(st.tuples(st.integers(0, len(VALID)), st.integers(0, 3), st.binary(min_size=1, max_size=3)),
                min_size=1, max_size=4))  # fmt: skip
def test_edited_scene_files_load_cleanly_or_fail_in_one_line(tmp_path_factory, edits):
    data = bytearray(VALID)
    for at, cut, insert in edits:
        data[at : at + cut] = insert
    path = tmp_path_factory.mktemp("fuzz") / "edited.toml"
    path.write_bytes(bytes(data))
    try:
        assert isinstance(load_scene(path), Scene)
    except SceneError as err:
        assert_clean(err)
        assert str(err).startswith(f"{path}: ")


# Valid scenes, with values up to the documented limits, for the renders.
big = st.sampled_from([1e-6, 1e-3, 1.0, 1e3, 1e6])
render_light = st.fixed_dictionaries({
    "position": st.one_of(st.builds(lambda p: [*p, 1.0], vec(3, -1e6, 1e6)), st.builds(lambda p: [*p, 0.0], vec(3))),
    "diffuse": st.lists(st.sampled_from([0.0, 0.5, 1.0, 1e6]), min_size=3, max_size=3),
    "specular": colour, "spot_cutoff": st.one_of(st.just(180.0), st.floats(0, 90)),
    "spot_exponent": st.floats(0, 128), "constant_attenuation": big,
    "quadratic_attenuation": st.sampled_from([0.0, 1e-6, 1e6]),
})  # fmt: skip
render_shape = st.fixed_dictionaries({
    "type": st.sampled_from(["sphere", "cube", "rectangle", "teapot"]), "slices": st.integers(3, 8),
    "stacks": st.integers(2, 5), "subdivisions": st.just(1), "scale": st.sampled_from([1e-3, 1.0, 2.0]),
    "translate": vec(3, -2, 2), "material": inline_material,
})  # fmt: skip
render_scene = st.fixed_dictionaries({
    "camera": st.fixed_dictionaries({"eye": st.sampled_from([[0, 0, 6], [4, 3, 5], [-2, 5, 3], [0, 0, -1e6]]),
                                     "target": st.sampled_from([[0, 0, 0], [0, 0.5, 0], [0, 0, 0], [0, 0, 10]]),
                                     "resolution": st.just([8, 8])}),
    "light_model": st.fixed_dictionaries({"two_side": st.booleans(), "local_viewer": st.booleans(),
                                          "shading": st.sampled_from(["fragment", "vertex"])}),
    "lights": st.lists(render_light, min_size=1, max_size=2), "shapes": st.lists(render_shape, min_size=1, max_size=2),
})  # fmt: skip


@settings(max_examples=8, **COMMON)
@given(render_scene)
def test_valid_scenes_render_at_8x8_without_abort_or_nan(data):
    try:
        scene = scene_from_dict(data, SCENE_PATH)
    except SceneError as err:  # e.g. a spot cutoff of 0 is fine, but a random material may be out of range
        assert_clean(err)
        event("refused: " + str(err).split(": ", 1)[1][:60])
        return
    event("rendered")
    run = run_scene(scene, "fuzz", spp=2)
    for image in [*run.gl.values(), *(e.mean for e in run.physical.values())]:
        assert image.shape == (8, 8, 3) and np.isfinite(image).all()
    if run.result.withheld == NO_SURFACE:
        event("the camera sees nothing")
        assert run.result.metrics is None and not run.gl["total"].any()
