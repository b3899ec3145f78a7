"""Image shading: the G-buffer from Mitsuba primary rays, per-fragment and per-vertex (Gouraud) shading, shadows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.gl import TERMS, eye_space_lights, light_vertices, render_gbuffer, shade_image
from bench.scene import Camera, Light, LightModel, Material, Scene, Shape
from bench.scene.camera import eye_from_world, transform_points
from bench.scene.mitsuba import scene_meshes

FLOOR = Shape(type="rectangle", rotate=(1, 0, 0, -90), scale=(3, 3, 3))


def scene(shapes, lights=(), camera=None, **model):
    return Scene(
        name="test",
        camera=camera or Camera(eye=(0, 0, 5), target=(0, 0, 0), fov=40, resolution=(64, 48)),
        lights=tuple(lights),
        light_model=LightModel(**model),
        shapes=tuple(shapes),
    )


def test_gbuffer_hits_lie_on_the_surface_along_the_pixel_rays():
    s = scene([Shape(type="sphere", radius=1.0, slices=64, stacks=32)])
    gb = render_gbuffer(s)
    hit = gb.hit
    assert hit.mean() == pytest.approx(0.185, abs=0.01)  # disc of angular radius asin(1/5) in a 40 degree view
    r = np.linalg.norm(gb.position[hit], axis=1)
    # Tessellated sphere: hits are inside the true sphere by at most the chord sagitta, 1 - cos(pi/32).
    assert np.all(r <= 1.0 + 1e-5) and np.all(r >= math.cos(math.pi / 32) - 1e-5)
    to_hit = gb.position[hit] - np.array(s.camera.eye)
    to_hit /= np.linalg.norm(to_hit, axis=1, keepdims=True)
    np.testing.assert_allclose(to_hit, gb.ray_direction[hit], atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(gb.normal[hit], axis=1), 1.0, atol=1e-6)
    assert np.all(gb.front_facing[hit])
    assert np.all(gb.shape_index[~hit] == -1) and np.all(np.isinf(gb.distance[~hit]))


def test_image_orientation_matches_gl():
    # A sphere at world +x, +y appears right of centre and above it (row 0 is the top, as in the PNG).
    s = scene([Shape(type="sphere", radius=0.3, translate=(1.0, 0.8, 0.0))])
    rows, cols = np.nonzero(render_gbuffer(s).hit)
    height, width = 48, 64
    assert cols.mean() > width / 2 + 5 and rows.mean() < height / 2 - 5


def test_pixel_centres_follow_the_gl_projection():
    # The hit point of each pixel projects back (gluPerspective + gluLookAt) to that pixel's centre.
    s = scene([Shape(type="rectangle", scale=(4, 4, 1))], camera=Camera(eye=(0.5, 0.3, 4), fov=50, resolution=(40, 30)))
    gb = render_gbuffer(s)
    eye_p = transform_points(eye_from_world(s.camera), gb.position)
    f = 1.0 / math.tan(math.radians(50) / 2)
    x_ndc = f / (40 / 30) * eye_p[..., 0] / -eye_p[..., 2]
    y_ndc = f * eye_p[..., 1] / -eye_p[..., 2]
    cols, rows = np.meshgrid(np.arange(40), np.arange(30))
    np.testing.assert_allclose(x_ndc[gb.hit], ((cols + 0.5) / 40 * 2 - 1)[gb.hit], atol=1e-5)
    np.testing.assert_allclose(y_ndc[gb.hit], (1 - (rows + 0.5) / 30 * 2)[gb.hit], atol=1e-5)


def test_fragment_shading_is_the_kernel_at_each_hit_point():
    light = Light(position=(1, 2, 3, 1), linear_attenuation=0.2)
    m = Material(specular=(1, 1, 1), shininess=30)
    s = scene([Shape(type="sphere", material=m)], [light], local_viewer=True)
    gb = render_gbuffer(s)
    images = shade_image(s, gb)
    view = eye_from_world(s.camera)
    hit = gb.hit
    want = light_vertices(
        transform_points(view, gb.position[hit]),
        gb.normal[hit] @ view[:3, :3].T,
        eye_space_lights(s.lights, view),
        m,
        s.light_model,
    )
    for term in TERMS:
        np.testing.assert_allclose(images[term][hit], want[term], rtol=1e-6, atol=1e-7)
        assert np.all(images[term][~hit] == 0)


def test_vertex_shading_interpolates_vertex_colours():
    light = Light(position=(0.5, 0.5, 1.5, 1), quadratic_attenuation=1.0)
    m = Material(specular=(1, 1, 1), shininess=20)
    s = scene([Shape(type="rectangle", material=m)], [light], shading="vertex")
    meshes = scene_meshes(s)
    gb = render_gbuffer(s, meshes)
    images = shade_image(s, gb, meshes=meshes)
    view = eye_from_world(s.camera)
    mesh = meshes[0]
    at_vertices = light_vertices(
        transform_points(view, mesh.positions), mesh.normals @ view[:3, :3].T, eye_space_lights(s.lights, view), m,
        s.light_model,
    )["total"]  # fmt: skip
    hit = gb.hit
    tri = mesh.faces[gb.prim_index[hit]]
    want = np.einsum("pk,pkc->pc", gb.barycentric[hit], at_vertices[tri])
    np.testing.assert_allclose(images["total"][hit], want, rtol=1e-5, atol=1e-6)


def test_gouraud_misses_the_highlight_inside_a_big_quad():
    # The classic per-vertex artefact: a highlight in the middle of a two-triangle floor vanishes.
    light = Light(position=(0, 1.0, 0, 1))
    m = Material(specular=(1, 1, 1), shininess=60, diffuse=(0.2, 0.2, 0.2))
    cam = Camera(eye=(0, 3, 0.01), target=(0, 0, 0), fov=60, resolution=(48, 48))
    frag = shade_image(scene([FLOOR.__class__(**{**FLOOR.__dict__, "material": m})], [light], cam))
    vert = shade_image(scene([FLOOR.__class__(**{**FLOOR.__dict__, "material": m})], [light], cam, shading="vertex"))
    assert frag["specular"].max() > 0.5
    assert vert["specular"].max() < 0.05


def test_flat_lit_quad_is_the_same_per_vertex_and_per_fragment():
    light = Light(position=(0.3, 0.2, 1.0, 0.0))
    s = scene([Shape(type="rectangle")], [light])
    frag = shade_image(s, shading="fragment")
    vert = shade_image(s, shading="vertex")
    for term in ("ambient", "diffuse", "total"):
        np.testing.assert_allclose(frag[term], vert[term], rtol=1e-5, atol=1e-6)
    lit = frag["diffuse"][render_gbuffer(s).hit]
    np.testing.assert_allclose(lit, 0.8 * 1.0 / math.sqrt(0.3**2 + 0.2**2 + 1), rtol=1e-5)


@pytest.mark.parametrize("shading", ["fragment", "vertex"])
def test_shadow_rays_darken_the_floor_under_a_sphere(shading):
    light = Light(position=(0, 4, 0, 1))
    sphere = Shape(type="sphere", radius=0.6, translate=(0, 1.0, 0))
    floor = Shape(type="rectangle", rotate=(1, 0, 0, -90), scale=(3, 3, 3), normals="face")
    cam = Camera(eye=(0, 3, 4), target=(0, 0.5, 0), fov=45, resolution=(64, 64))
    s = scene([sphere, floor], [light], cam, shading=shading)
    gb = render_gbuffer(s)
    plain = shade_image(s, gb)
    shadowed = shade_image(s, gb, shadows=True)
    on_floor = gb.shape_index == 1
    under = on_floor & (np.hypot(gb.position[..., 0], gb.position[..., 2]) < 0.3)
    if shading == "fragment":
        assert under.sum() > 10
        assert np.all(plain["diffuse"][under] > 0.1)
        assert np.all(shadowed["diffuse"][under] == 0)
        # No shadow acne: the sphere's lit top is untouched by its own shadow rays.
        top = (gb.shape_index == 0) & (gb.normal[..., 1] > 0.3)
        np.testing.assert_array_equal(shadowed["diffuse"][top], plain["diffuse"][top])
    else:
        # Per-vertex: the floor's 4 corner vertices all see the light, so no shadow appears (as in GL).
        np.testing.assert_array_equal(shadowed["diffuse"][on_floor], plain["diffuse"][on_floor])
    np.testing.assert_array_equal(shadowed["ambient"], plain["ambient"])


@pytest.mark.parametrize("shading", ["fragment", "vertex"])
def test_two_sided_lights_the_back_with_the_back_material(shading):
    # Camera and light behind a rectangle that faces +z: the visible side is its back.
    cam = Camera(eye=(0, 0, -4), target=(0, 0, 0), fov=40, resolution=(32, 32))
    light = Light(position=(0, 0, -1, 0))
    quad = Shape(type="rectangle", material=Material(diffuse=(1, 0, 0)), back_material=Material(diffuse=(0, 0, 1)))
    one = shade_image(scene([quad], [light], cam, ambient=(0, 0, 0), shading=shading))
    two = shade_image(scene([quad], [light], cam, ambient=(0, 0, 0), two_side=True, shading=shading))
    centre = (16, 16)
    np.testing.assert_allclose(one["diffuse"][centre], 0.0, atol=1e-7)
    np.testing.assert_allclose(two["diffuse"][centre], [0, 0, 1], atol=1e-6)
