"""Whole images from real OpenGL (Mesa, OSMesa float framebuffer) against the kernel's images of the same scenes.

Every default scene is rendered by Mesa (``bench.opengl.mesa_render``) through the
scene camera, with the meshes both other renderers use, in each shading mode:

* vertex: GL's fixed-function pipeline (smooth shading, lights set with glLight
  under the camera's modelview), against ``shade_image(..., shading="vertex")``,
  Blinn-Phong only (fixed function has no reflect-Phong);
* fragment: the testbench's GLSL 1.20 per-fragment GL 2.1 equation
  (``bench.gl.glsl.FRAGMENT_SHADER``), against ``shade_image(..., shading="fragment")``,
  for Blinn-Phong and the lecture's reflect-Phong (the ``phong_specular`` uniform).

Pixels compared: the interior (``interior_pixels``: GL and the rays see the same
triangle there and at all eight neighbours; rasterisation edge rules and the
rays' exact pixel centres differ beside edges).

Tolerance, per pixel and channel (``bench.opengl.pixel_check.image_tolerance``):
1e-5 + 2e-5 |c| for the float32 evaluation of the same equation by two
implementations (the conformance test's bound), plus 1e-4 pixel times the
colour's gradient for the interpolation: llvmpipe's plane equations against
Mitsuba's hit barycrentrics agree like a sample point moved by at most 4.3e-5
pixel (``test_gl_interpolates_like_the_rays`` holds that).  Measured at 96
pixels: max |difference| 1.3e-5 (teapot, gold, shininess 51.2), 2e-6 or less
elsewhere.

The Mesa 22.3.6 shininess-0 bug (``bench.opengl.mesa``) reaches whole images too
(``test_mesa_shininess_zero_bug_reaches_whole_images``); no default scene meets
it, since their shininess-0 materials have no specular colour
(``test_no_default_scene_meets_the_shininess_zero_bug``), so nothing is excluded.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest

import bench  # noqa: F401  (selects the Dr.Jit variant)
from bench.gl import render_gbuffer, shade_image
from bench.gl.glsl import FRAGMENT_SHADER
from bench.opengl.contract import ShaderError
from bench.opengl.mesa_render import interior_pixels, perspective_matrix, pixel_centre_directions, render_scene
from bench.opengl.pixel_check import INTERPOLATION_SHIFT, gradient_bound, image_tolerance
from bench.scene import load_scene, scene_from_dict, with_overrides
from bench.scene.camera import eye_from_world, transform_points, transform_vectors
from bench.scene.mitsuba import pixel_rays, scene_meshes

SCENES = sorted(Path(__file__).parent.parent.joinpath("scenes").glob("*.toml"))
STEMS = [p.stem for p in SCENES]
LARGEST = 96  # pixels along the longer side: small renders keep the whole file to seconds


@functools.cache
def small(stem: str):
    """The scene at LARGEST pixels along its longer side (aspect kept), its meshes and G-buffer."""
    scene = load_scene(SCENES[STEMS.index(stem)])
    width, height = scene.camera.resolution
    k = LARGEST / max(width, height)
    scene = with_overrides(scene, resolution=(max(round(width * k), 1), max(round(height * k), 1)))
    meshes = scene_meshes(scene)
    return scene, meshes, render_gbuffer(scene, meshes)


def compare(scene, meshes, gb, fragment_source, shading):
    image = render_scene(scene, fragment_source, meshes=meshes)
    want = shade_image(scene, gb, meshes=meshes, shading=shading)["total"]
    interior = interior_pixels(image, gb)
    return image, want, interior


@pytest.mark.parametrize("stem", STEMS)
def test_pixel_centres_are_the_rays(stem):
    scene, _, _ = small(stem)
    ray = pixel_rays(scene)
    width, height = scene.camera.resolution
    d = np.stack([np.asarray(c, dtype=np.float64) for c in ray.d], axis=-1).reshape(height, width, 3)
    eye_d = transform_vectors(eye_from_world(scene.camera), d)
    # Mitsuba's rays are float32 (a few roundings of unit vectors: ~2e-7 measured)
    np.testing.assert_allclose(pixel_centre_directions(scene.camera), eye_d, rtol=0, atol=1e-6)
    # ... and gluPerspective with the viewport puts those directions on the pixel centres (float64: exact)
    near, far = 0.5, 50.0
    p = (
        perspective_matrix(scene.camera, near, far)
        @ np.concatenate([eye_d * 3.0, np.ones((height, width, 1))], -1)[..., None]
    )
    ndc = p[..., :2, 0] / p[..., 3:, 0]
    window_x = (ndc[..., 0] + 1.0) * width / 2.0
    window_y = (ndc[..., 1] + 1.0) * height / 2.0
    cols, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    # float32 directions moved by 1e-6 shift the window point by < 1e-6 * focal length in pixels
    shift = 1e-6 * height / (2.0 * np.tan(np.radians(scene.camera.fov) / 2.0)) * 4.0
    np.testing.assert_allclose(window_x, cols, atol=shift)
    np.testing.assert_allclose(window_y, height - rows, atol=shift)


@pytest.mark.parametrize("stem", STEMS)
def test_fixed_function_gouraud_matches_the_kernel(stem):
    scene, meshes, gb = small(stem)
    scene = with_overrides(scene, specular="blinn")  # fixed function knows only the half vector
    image, want, interior = compare(scene, meshes, gb, None, "vertex")
    check(image.rgb, want, interior, gb)


@pytest.mark.parametrize("specular", ["blinn", "phong"])
@pytest.mark.parametrize("stem", STEMS)
def test_glsl_per_fragment_matches_the_kernel(stem, specular):
    scene, meshes, gb = small(stem)
    scene = with_overrides(scene, specular=specular)
    image, want, interior = compare(scene, meshes, gb, FRAGMENT_SHADER, "fragment")
    check(image.rgb, want, interior, gb)


def check(got: np.ndarray, want: np.ndarray, interior: np.ndarray, gb) -> None:
    # the comparison means something: most of what the camera sees is interior, and not black (Gouraud on the
    # two-triangle floors of spot-square and falloff-plane leaves only what the corners get: 0.04 and 0.032)
    assert interior.sum() >= 0.6 * gb.hit.sum()
    assert want[interior].max() > 0.03
    tol = image_tolerance(want, interior)
    diff = np.abs(got - want)
    bad = interior[..., None] & ~(diff <= tol)
    worst = np.unravel_index(np.argmax(np.where(interior[..., None], diff, 0.0)), diff.shape)
    assert not bad.any(), f"{bad.any(-1).sum()} pixels off; worst {worst}: {got[worst]} vs {want[worst]}"


@pytest.mark.parametrize("shading", ["vertex", "fragment"])
def test_unclamped_colours_reach_the_float_framebuffer(shading):
    # glClampColor(GL_CLAMP_VERTEX_COLOR / FRAGMENT / READ, GL_FALSE) with a GL_FLOAT OSMesa buffer: values above 1
    scene, meshes, gb = small("point-sphere")
    bright = dataclasses.replace(scene.lights[0], diffuse=(3.0, 2.5, 2.0, 1.0))
    scene = dataclasses.replace(
        scene, lights=(bright,), light_model=dataclasses.replace(scene.light_model, clamp=False)
    )
    image, want, interior = compare(scene, meshes, gb, None if shading == "vertex" else FRAGMENT_SHADER, shading)
    assert image.rgb[interior].max() > 2.0
    check(image.rgb, want, interior, gb)


def test_a_different_equation_is_caught():
    # Blinn-Phong rendered, reflect-Phong expected: the highlight's shape differs far beyond the tolerance.
    scene, meshes, gb = small("point-sphere")
    image = render_scene(with_overrides(scene, specular="blinn"), FRAGMENT_SHADER, meshes=meshes)
    want = shade_image(with_overrides(scene, specular="phong"), gb, meshes=meshes, shading="fragment")["total"]
    interior = interior_pixels(image, gb)
    assert (np.abs(image.rgb - want) > image_tolerance(want, interior))[interior].any(-1).mean() > 0.05


def test_gl_interpolates_like_the_rays():
    # What INTERPOLATION_SHIFT stands for: position_eye and normal_eye as GL interpolates them differ from the
    # G-buffer's hit point and normal by at most the change of the attribute over 1e-4 pixel, plus float32 rounding
    # of the value itself (16 roundings of 2^-24 relative).
    show = {
        "position": "gl_FragColor = vec4(position_eye, 1.0);",
        "normal": "gl_FragColor = vec4(normalize(normal_eye), 1.0);",
    }
    for stem in STEMS:
        scene, meshes, gb = small(stem)
        view = eye_from_world(scene.camera)
        expected = {"position": transform_points(view, gb.position), "normal": transform_vectors(view, gb.normal)}
        for name, line in show.items():
            source = f"#version 120\nvarying vec3 position_eye;\nvarying vec3 normal_eye;\nvoid main() {{ {line} }}\n"
            image = render_scene(scene, source, meshes=meshes)
            interior = interior_pixels(image, gb)
            want = expected[name]
            rounding = 16 * 2.0**-24 * np.abs(want).max(axis=-1, keepdims=True)
            allowed = INTERPOLATION_SHIFT * gradient_bound(want) + rounding
            bad = interior[..., None] & (np.abs(image.rgb - want) > allowed)
            assert not bad.any(), f"{stem} {name}: {bad.any(-1).sum()} pixels beyond {INTERPOLATION_SHIFT} pixel"


def hits_shininess_zero_bug(scene) -> list[str]:
    """Shape/light pairs where Mesa's shininess-0 bug shows: specular, shininess 0, a spot or attenuated light."""
    hits = []
    for i, shape in enumerate(scene.shapes):
        for material in filter(None, (shape.material, shape.back_material)):
            for j, light in enumerate(scene.lights):
                attenuated = not light.is_directional and (
                    light.constant_attenuation,
                    light.linear_attenuation,
                    light.quadratic_attenuation,
                ) != (1.0, 0.0, 0.0)
                specular = any(m * s for m, s in zip(material.specular[:3], light.specular[:3]))
                if material.shininess == 0.0 and specular and (light.is_spot or attenuated):
                    hits.append(f"shapes[{i}] with lights[{j}]")
    return hits


def test_no_default_scene_meets_the_shininess_zero_bug():
    # If one does, its pixels lit by those lights need excluding as test_mesa_conformance excludes shininess 0.
    assert {stem: hits_shininess_zero_bug(small(stem)[0]) for stem in STEMS} == {stem: [] for stem in STEMS}


def test_mesa_shininess_zero_bug_reaches_whole_images():
    # A white specular square under a spot light, shininess 0: the factor must be 1; Mesa gives (n.VP)^(n.VP) per
    # vertex.  At the corners n . VP = 2 / sqrt(6), so 0.847.  If this fails, Mesa was fixed.
    scene = scene_from_dict(
        {
            "name": "shininess 0 under a spot",
            "camera": {"eye": [0, 0, 3], "fov": 40, "resolution": [32, 32]},
            "light_model": {"ambient": [0, 0, 0]},
            "lights": [{"position": [0, 0, 2, 1], "spot_cutoff": 90.0, "diffuse": [0, 0, 0]}],
            "shapes": [{"type": "rectangle", "material": {"ambient": [0, 0, 0], "diffuse": [0, 0, 0],
                                                          "specular": [1, 1, 1], "shininess": 0.0}}],
        }
    )  # fmt: skip
    assert hits_shininess_zero_bug(scene) == ["shapes[0] with lights[0]"]
    gb = render_gbuffer(scene)
    image = render_scene(scene)
    interior = interior_pixels(image, gb)
    want = shade_image(scene, gb, shading="vertex")["total"]
    c = 2.0 / np.sqrt(6.0)
    assert want[interior].min() == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(image.rgb[interior], c**c, atol=1e-5)
    # The testbench's shader has no such bug: 0^0 and x^0 are 1 there (spec_power)
    fragment = render_scene(scene, FRAGMENT_SHADER)
    np.testing.assert_allclose(fragment.rgb[interior], 1.0, atol=1e-5)


def test_a_shader_that_does_not_compile_raises_with_the_compilers_first_line():
    scene, meshes, _ = small("point-sphere")
    with pytest.raises(ShaderError) as err:
        render_scene(scene, "#version 120\nvoid main() { gl_FragColor = vec3(1.0); }\n", meshes=meshes)
    assert str(err.value).startswith("fragment shader: 0:2(")
    assert "\n" not in str(err.value)
    with pytest.raises(ShaderError) as err:  # compiles, but reads a varying the vertex shader does not write
        render_scene(scene, "#version 120\nvarying vec3 colour;\nvoid main() { gl_FragColor = vec4(colour, 1.0); }\n")
    assert str(err.value).startswith("link: ")


def test_every_run_compares_the_kernel_with_real_opengl():
    """The pipeline's own check (bench.opengl.opengl_check), as configured: per fragment through the GLSL shader."""
    from bench.run.scene import run_scene

    scene, _, gb = small("point-sphere")
    result = run_scene(scene, "point-sphere", spp=2).result
    assert result.opengl.compared and result.opengl.passed
    assert result.opengl.interior_pixels >= 0.6 * gb.hit.sum()
    assert result.opengl.max_abs_difference < 1e-4
    vertex_phong = with_overrides(scene, shading="vertex", specular="phong")
    other = run_scene(vertex_phong, "point-sphere", spp=2).result.opengl
    assert not other.compared and "reflect-Phong" in other.reason


def test_separate_specular_per_vertex_interpolates_both_colours():
    """GL_SEPARATE_SPECULAR_COLOR: the vertex stage clamps the primary and the secondary colour apart, the
    rasteriser interpolates each, the fragment sums them (and clamps).  Clamping the sum per vertex, then
    interpolating, differs where a highlight saturates (up to 0.23 on point-sphere)."""
    scene, meshes, gb = small("point-sphere")
    model = dataclasses.replace(scene.light_model, separate_specular=True, specular="blinn")
    bright = dataclasses.replace(scene.lights[0], diffuse=(1.5, 1.5, 1.5, 1.0))
    scene = dataclasses.replace(scene, light_model=model, lights=(bright,))
    image, want, interior = compare(scene, meshes, gb, None, "vertex")
    # Mesa's float framebuffer keeps the colour sum above 1 (measured: 1.43 at the highlight); a GL 2.1
    # fixed-point framebuffer, what the kernel's clamped total stands for, clamps it on writing.
    assert image.rgb[interior].max() > 1.2
    check(np.minimum(image.rgb, 1.0), want, interior, gb)
