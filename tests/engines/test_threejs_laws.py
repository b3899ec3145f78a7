"""A scene with three.js laws gives the same GL image as three.js r188's own render of its lights on a Lambert surface.

The scene (``engines.threejs_scene.FLOOR``, a TOML file read by ``load_scene``): a floor (the
``rectangle``, 5 x 5 at y = 0) of diffuse colour (0.8, 0.7, 0.6), no ambient or specular anywhere, lit by a
point light with three.js's distance law (range 3, decay 1.5) and a spot light with three.js's distance and
cone laws (range 6, decay 2; inner 20, outer 35 degrees), seen by a camera of 96 x 72 pixels whose eye,
target, up, vertical field of view and resolution three.js is given as they are
(``engines.threejs_scene.oracle_scene``: GLTFLoader's mapping, distance = range, angle = outer, penumbra =
1 - inner / outer, a light of intensity pi Ld for GL's Ld).

**At three.js's own positions.**  The testbench's GL kernel (``light_vertices``, float32, the scene's ``Light``
objects moved to eye space with the scene's camera, ``eye_from_world``) is evaluated at the world positions
three.js rasterized (SwiftShader snaps vertices to its sub-pixel grid, so pixel centres would not do) with
the floor's normal, and compared per covered pixel and channel with three.js's colour.  The tolerance, L
the GL equation's value in float64 (``gl_reference``, the same laws on NumPy), adds the kernel's float32 to
the oracle's own bound (``test_threejs_oracle``):

    (R_THREE + R_KERNEL) L + (DELTA_THREE + DELTA_KERNEL) scale sum_i |dL/dx_i|

* ``R_THREE = 2^-18`` and ``DELTA_THREE = 2^-20``: three.js's float32 shader (32 ulps relative) and the two
  passes of the oracle interpolating different varyings (8 ulps of ``scale``, the largest distance of a
  shaded point from the eye, 7.2 here), as ``test_threejs_oracle`` derives and measures them;
* ``R_KERNEL = 2^-20`` and ``DELTA_KERNEL = 2^-23``: the kernel's float32 evaluation (8 ulps of the
  arithmetic: rsqrt, the law, the products) of an eye-space position rounded to float32 (half an ulp of
  each coordinate, at most 2^-24 scale; one ulp allowed); measured against ``gl_reference``: at most 0.45 of
  this part alone;
* the slope ``dL/dx_i`` is the larger one-sided secant of ``gl_reference`` over ``H`` = 1e-4 world units, so
  a kink (the window's end, the spot's edges) takes its steeper side.

Measured: |kernel - three.js| at most 6.6e-7 (values up to 0.62), at most 0.11 of the tolerance.  The same
comparison with glTF's laws in their place (W1 / d^2, the squared-linear cone, no decay) is off by up to
0.056, over 10^4 tolerances, and so is each other plausible wrong law below.

**The camera.**  three.js covers exactly the pixels whose G-buffer rays hit the floor, and its positions lie
within 0.022 of a pixel's footprint of the rays' hits (less than the 0.044 pixel a 1/16-pixel grid moves).

**The kernel's image.**  ``shade_image`` at the pixel centres against three.js's image, on the pixels
``compare-image`` compares at highp (``compared_pixels`` 0.044 pixel clear of the floor's edges, all of them
covered by three.js), with ``pixel_check.tolerance`` at ``highp``: 1e-5 + 2.04e-5 |k| + 1/32 (|dk/dx| +
|dk/dy|), the last term GL ES 3.0's least sub-pixel precision (a vertex snapped by up to 1/32 pixel per
axis).  Measured: max |difference| 2.5e-4, at most 0.30 of it; as a sample displacement, |difference| /
(|dk/dx| + |dk/dy|) reaches 1/104 pixel, so float32's 1/128 pixel holds 99.8 % of the pixels only (the
reason ``compare-image --law auto`` is run at ``--precision highp`` on three.js's images).  glTF's laws
exceed it by a factor of over 300.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench.gl import eye_space_lights, light_vertices, render_gbuffer, shade_image
from bench.laws import CONE_LAWS, DISTANCE_LAWS
from bench.opengl.pixel_check import gradient_bound, power_exponent, tolerance
from bench.scene import Scene, load_scene
from bench.scene.camera import eye_from_world, transform_points, transform_vectors
from bench.scene.mitsuba import scene_meshes
from bench.tools.compare_image.pixels import SNAPPED_EDGE, SUBPIXEL, compared_pixels
from engines.threejs_oracle import ThreeRender
from engines.threejs_scene import gl_reference, oracle_scene, write_floor_scene

R_THREE, DELTA_THREE = 2.0**-18, 2.0**-20
R_KERNEL, DELTA_KERNEL = 2.0**-20, 2.0**-23
H = 1e-4  # secant step for the slope, world units
NORMAL = np.array([0.0, 1.0, 0.0])  # the floor's


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Scene:
    return load_scene(write_floor_scene(tmp_path_factory.mktemp("scene"), point_decay=1.5))


@pytest.fixture(scope="module")
def render(threejs, scene) -> ThreeRender:
    return threejs(oracle_scene(scene))


def with_laws(scene: Scene, name: str, **changes) -> Scene:
    """``scene`` with every light's laws replaced by the engine ``name``'s (same range, angles; ``changes``: the
    distance law's other fields, e.g. decay)."""
    lights = []
    for light in scene.lights:
        falloff = DISTANCE_LAWS[name](range=light.falloff.range, **changes)
        cone = CONE_LAWS[name](light.cone.inner_angle, light.cone.outer_angle) if light.is_spot else light.cone
        lights.append(dataclasses.replace(light, falloff=falloff, cone=cone))
    return dataclasses.replace(scene, lights=tuple(lights))


def kernel_at(scene: Scene, world: np.ndarray) -> np.ndarray:
    """The kernel's total (float32, as float64) at world positions (N, 3) on the floor."""
    view = eye_from_world(scene.camera)
    eye = transform_points(view, world)
    normals = np.broadcast_to(transform_vectors(view, NORMAL), eye.shape)
    lights = eye_space_lights(scene.lights, view)
    lit = light_vertices(eye, normals, lights, scene.shapes[0].material, scene.light_model)
    return lit["total"].astype(np.float64)


def slope(scene: Scene, world: np.ndarray) -> np.ndarray:
    """sum_i |dL/dx_i|, each the larger one-sided secant of ``gl_reference`` over ``H``."""
    value = gl_reference(scene, scene.lights, world, NORMAL)
    out = np.zeros_like(value)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = H
        ahead = gl_reference(scene, scene.lights, world + step, NORMAL)
        behind = gl_reference(scene, scene.lights, world - step, NORMAL)
        out += np.maximum(np.abs(ahead - value), np.abs(value - behind)) / H
    return out


def ratio(error: np.ndarray, allowed: np.ndarray) -> float:
    """The largest error / allowed (0 / 0 counts 0: a dark, flat channel both render exactly 0)."""
    r = np.where(allowed > 0, error / np.where(allowed > 0, allowed, 1.0), np.where(error > 0, np.inf, 0.0))
    return float(r.max())


def worst_at_positions(scene: Scene, render: ThreeRender, laws: Scene | None = None) -> float:
    """The largest |kernel - three.js| / tolerance (module docstring) over the covered pixels and channels, the
    kernel lighting ``laws``' lights (default: the scene's), the tolerance the scene's own."""
    world = render.world_position[render.covered].astype(np.float64)
    value = gl_reference(scene, scene.lights, world, NORMAL)
    scale = float(np.linalg.norm(world - np.asarray(scene.camera.eye), axis=-1).max())
    allowed = (R_THREE + R_KERNEL) * np.abs(value) + (DELTA_THREE + DELTA_KERNEL) * scale * slope(scene, world)
    error = np.abs(kernel_at(laws or scene, world) - render.rgb[render.covered].astype(np.float64))
    return ratio(error, allowed)


def test_the_scene_is_lit_in_every_regime_of_the_laws(scene, render):
    """The floor shows each light inside and beyond its range, and the spot's core, penumbra and outside."""
    assert render.revision == "188"
    world = render.world_position[render.covered].astype(np.float64)
    assert render.covered.sum() > 4000
    point, spot = scene.lights
    d = np.linalg.norm(world - np.asarray(point.position[:3]), axis=-1)
    assert (d < point.falloff.range).sum() > 1000 and (d > point.falloff.range).sum() > 500
    to_point = world - np.asarray(spot.position[:3])
    axis = np.asarray(spot.spot_direction) / np.linalg.norm(spot.spot_direction)
    angle = np.degrees(np.arccos((to_point @ axis) / np.linalg.norm(to_point, axis=-1)))
    inner, outer = spot.cone.inner_angle, spot.cone.outer_angle
    assert (angle < inner).sum() > 300 and ((angle > inner) & (angle < outer)).sum() > 300 and (angle > outer).sum()
    assert 0.3 < float(render.rgb[render.covered].max()) < 1.0


def test_three_js_sees_the_floor_through_the_scenes_camera(scene, render):
    """The same pixels covered and, at each, the point the kernel's G-buffer ray hits, to within the sample point
    a vertex snapped to a 1/16-pixel grid moves (SNAPPED_EDGE, 0.044 pixel; measured 0.022) in units of the
    floor's pixel footprint: eye, target, up, the vertical field of view and the resolution are the scene's."""
    gb = render_gbuffer(scene, scene_meshes(scene))
    assert (gb.hit == render.covered).all()
    step_x = np.linalg.norm(np.diff(gb.position, axis=1), axis=-1)[:-1, :]
    step_y = np.linalg.norm(np.diff(gb.position, axis=0), axis=-1)[:, :-1]
    inner = gb.hit[:-1, :-1] & gb.hit[1:, :-1] & gb.hit[:-1, 1:]  # a pixel and its right and lower neighbours
    shift = np.linalg.norm(gb.position - render.world_position, axis=-1)[:-1, :-1]
    assert inner.sum() > 4000
    assert float((shift[inner] / np.minimum(step_x, step_y)[inner]).max()) < SNAPPED_EDGE


def test_the_kernel_at_three_js_positions_matches_three_js(scene, render):
    assert worst_at_positions(scene, render) <= 1.0


def test_the_kernel_alone_is_within_its_own_part_of_the_tolerance(scene, render):
    """The float32 kernel against the float64 equation: R_KERNEL L + DELTA_KERNEL scale slope."""
    world = render.world_position[render.covered].astype(np.float64)
    value = gl_reference(scene, scene.lights, world, NORMAL)
    scale = float(np.linalg.norm(world - np.asarray(scene.camera.eye), axis=-1).max())
    allowed = R_KERNEL * np.abs(value) + DELTA_KERNEL * scale * slope(scene, world)
    assert ratio(np.abs(kernel_at(scene, world) - value), allowed) <= 1.0


@pytest.mark.parametrize(
    ("name", "changes", "factor"),
    [
        ("gltf", {}, 1e3),  # W1 / d^2 (no decay: the point light's 1.5 becomes 2) and the squared-linear cone
        ("sample-viewer", {}, 1e3),  # W1 / d^2, three.js's smoothstep cone: the window alone (and the decay)
        ("threejs", {"decay": 2.0}, 1e3),  # three.js's laws with the decay left at its default
        ("threejs-legacy", {"decay": 1.5}, 1e3),  # three.js before r155: saturate(1 - d / r)^decay, no 1/d^2
    ],
)
def test_other_laws_exceed_the_tolerance_by_far(scene, render, name, changes, factor):
    assert worst_at_positions(scene, render, with_laws(scene, name, **changes)) > factor


def image_ratio(scene: Scene, render: ThreeRender, laws: Scene | None = None) -> tuple[float, np.ndarray]:
    """The largest |image - three.js| / highp tolerance over the pixels compare-image compares at highp, the
    kernel's image of ``laws`` (default: the scene), and those pixels."""
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    image = shade_image(laws or scene, gb, meshes=meshes)["total"].astype(np.float64)
    compared = compared_pixels(scene, meshes, gb, SNAPPED_EDGE)
    allowed = tolerance(image, compared, SUBPIXEL, "highp", power_exponent(scene))
    error = np.abs(image - render.rgb)
    return ratio(np.where(compared[..., None], error, 0.0), allowed), image


def test_the_kernels_image_matches_three_js_within_vertex_snapping(scene, render):
    worst, image = image_ratio(scene, render)
    assert worst <= 1.0
    meshes = scene_meshes(scene)
    compared = compared_pixels(scene, meshes, render_gbuffer(scene, meshes), SNAPPED_EDGE)
    assert compared.sum() > 4000 and (render.covered | ~compared).all()  # three.js covers every compared pixel
    # SwiftShader's snapping shows: the difference is a sample point moved by more than float32's 1/128 pixel
    gradient = gradient_bound(image)
    moved = np.abs(image - render.rgb) / np.where(gradient > 0, gradient, np.inf)
    assert 1 / 128 < float(moved[compared[..., None] & (gradient > 1e-3)].max()) <= 1 / 32


def test_the_kernels_image_with_gltf_laws_differs_from_three_js(scene, render):
    worst, _ = image_ratio(scene, render, with_laws(scene, "gltf"))
    assert worst > 100
