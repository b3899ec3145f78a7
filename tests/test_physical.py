"""The physical side: the GL-to-Mitsuba mapping proven exact, the custom emitter and BSDFs, term renders."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from bench.analysis.equivalence import check_equivalence
from bench.compare import stats
from bench.physical import (
    LADDER_ESTIMATES,
    TERMS,
    PhysicalOptions,
    light_emitter,
    mapping_notes,
    physical_albedos,
    render_terms,
)
from bench.physical.emitters import spot_power
from bench.scene import Camera, Light, LightModel, Material, Scene, Shape

PLASTIC = Material(ambient=(0.3, 0.3, 0.3), diffuse=(0.6, 0.3, 0.2), specular=(0.3, 0.3, 0.3), shininess=24)
FLOOR = Shape(type="rectangle", rotate=(1, 0, 0, -90), scale=(3, 3, 3), material=PLASTIC)
BALL = Shape(type="sphere", radius=0.7, translate=(0, 0.7, 0), material=PLASTIC)
CAMERA = Camera(eye=(0, 3, 5), target=(0, 0.5, 0), fov=40, resolution=(48, 40))

POINT = Light(position=(1.5, 2.5, 1.0, 1.0), diffuse=(1.0, 0.9, 0.8), specular=(1.0, 0.9, 0.8))
DIRECTIONAL = Light(position=(-0.5, 1.0, 0.7, 0.0), diffuse=(0.6, 0.6, 0.7), specular=(0.6, 0.6, 0.7))
SPOT = Light(position=(-1.0, 3.0, 1.0, 1.0), spot_direction=(0.3, -1.0, -0.2), spot_cutoff=30, spot_exponent=10,
             diffuse=(0.9, 0.9, 0.5), specular=(0.9, 0.9, 0.5))  # fmt: skip


def scene(lights, shapes=(FLOOR, BALL), **model):
    return Scene(name="t", camera=CAMERA, lights=tuple(lights), light_model=LightModel(**model), shapes=tuple(shapes))


@pytest.mark.parametrize(
    "lights",
    [[POINT], [DIRECTIONAL], [SPOT], [POINT, DIRECTIONAL, SPOT]],
    ids=["point", "directional", "spot", "three-at-once"],
)
@pytest.mark.parametrize("specular", ["blinn", "phong"])
def test_mitsuba_equals_the_gl_kernel(lights, specular):
    result = check_equivalence(scene(lights, specular=specular))
    assert result.passed, result.summary()
    for check in result.checks:
        assert check.compared > 800  # most of the 48x40 image is compared, not excluded
        assert check.excluded < 0.1 * check.compared
        assert check.max_rel_error < 1e-4


def test_equivalence_holds_where_shadow_rays_graze_an_occluder():
    """eight-lights.toml at 1200 x 1200: a low directional light grazes the faceted sphere from floor pixels near
    its foot, where GL's shadow ray (offset 1e-5 of the scene) is blocked and Mitsuba's (its own, smaller offset)
    is not.  Such pixels are left out as ambiguous (SHADOW_OFFSETS); without it the check failed there."""
    from pathlib import Path

    from bench.scene import load_scene

    scene = load_scene(Path(__file__).parents[1] / "scenes" / "eight-lights.toml")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, resolution=(1200, 1200)))
    result = check_equivalence(scene)
    assert result.passed, result.summary()
    for check in result.checks:
        assert check.excluded < 0.05 * check.compared  # the ambiguous pixels are few


def test_equivalence_check_catches_a_wrong_spot_profile():
    # Mitsuba's own spot (a linear ramp) is not GL's cos^exponent spot: the check must say so.
    result = check_equivalence(scene([SPOT]), options=PhysicalOptions(bsdf="glexact", spot="mitsuba"))
    assert not result.passed
    assert result.checks[0].max_rel_error > 0.01


def test_equivalence_check_catches_gl_attenuation():
    # Any attenuation other than (0, 0, 1) is not physical: comparing it as configured must fail.
    gl_atten = dataclasses.replace(POINT, constant_attenuation=1.0, quadratic_attenuation=0.0)
    result = check_equivalence(scene([gl_atten]), keep_attenuation=True)
    assert not result.passed


def test_ambient_equals_a_constant_environment_on_a_convex_object():
    cube = Shape(type="cube", normals="face", material=PLASTIC, rotate=(1, 1, 0, 30))
    result = check_equivalence(scene([POINT], shapes=(cube,), ambient=(0.4, 0.5, 0.6)), ambient_spp=128)
    ambient = [c for c in result.checks if c.term == "ambient"]
    assert ambient and ambient[0].passed, result.summary()


def test_spot_profile_against_the_formula():
    spot = mi.load_dict(light_emitter(SPOT, (1.0, 1.0, 1.0)))
    axis = np.asarray(SPOT.spot_direction) / np.linalg.norm(SPOT.spot_direction)
    origin = np.asarray(SPOT.position[:3])
    perp = np.cross(axis, [1.0, 0.0, 0.0])
    perp /= np.linalg.norm(perp)
    angles = np.radians([0.0, 5.0, 15.0, 25.0, 29.9, 30.1, 45.0])
    dist = 2.0
    points = origin + dist * (np.cos(angles)[:, None] * axis + np.sin(angles)[:, None] * perp)
    it = dr.zeros(mi.Interaction3f, len(angles))
    it.p = mi.Point3f(*(mi.Float(c) for c in points.T))
    ds, weight = spot.sample_direction(it, mi.Point2f(0.5, 0.5))
    expected = math.pi * np.where(np.degrees(angles) <= 30, np.cos(angles) ** 10, 0.0) / dist**2
    np.testing.assert_allclose(np.asarray(weight[0]), expected, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(np.asarray(ds.dist), dist, rtol=1e-6)


@pytest.mark.parametrize(("cutoff", "exponent"), [(30.0, 10.0), (60.0, 0.0), (90.0, 2.0)])
def test_spot_energy_matches_closed_form_power(cutoff, exponent):
    # QMC (Fibonacci sphere) integral of I(w) over all directions vs 2 pi I0 (1 - cos^(e+1) c) / (e + 1).
    light = Light(position=(0, 0, 0, 1), spot_direction=(0, 0, -1), spot_cutoff=cutoff, spot_exponent=exponent)
    spot = mi.load_dict(light_emitter(light, (1.0, 1.0, 1.0)))
    n = 200_000
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = math.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z * z)
    dirs = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    it = dr.zeros(mi.Interaction3f, n)
    it.p = mi.Point3f(*(mi.Float(c) for c in dirs.T))  # unit distance: weight = I(-d)
    _, weight = spot.sample_direction(it, mi.Point2f(0.5, 0.5))
    power = np.asarray(weight[0]).sum() * 4 * math.pi / n
    assert power == pytest.approx(spot_power(math.pi, cutoff, exponent), rel=2e-3)


@pytest.fixture(scope="module")
def terms():
    lights = [dataclasses.replace(POINT, quadratic_attenuation=0.2), DIRECTIONAL]
    emissive = dataclasses.replace(BALL, material=dataclasses.replace(PLASTIC, emission=(0.5, 0.3, 0.1)))
    return scene(lights, shapes=(FLOOR, emissive)), render_terms(scene(lights, shapes=(FLOOR, emissive)), 64, 7)


def test_render_terms_shapes_and_errors(terms):
    _, out = terms
    assert tuple(out) == TERMS + LADDER_ESTIMATES
    for term, est in out.items():
        assert est.mean.shape == est.stderr.shape == (40, 48, 3)
        assert np.all(np.isfinite(est.mean)) and np.all(est.stderr >= 0), term
    # Delta lights and directly seen emission are exact; environment and indirect light are Monte Carlo.
    for term in ("emission", "diffuse", "specular"):
        assert np.all(out[term].stderr == 0), term
    for term in ("ambient", "indirect", "total", "unoccluded", "occlusion"):
        assert out[term].stderr.max() > 0, term
    # The environment the ball blocks on the floor: unoccluded - ambient, from the same samples.
    diff = out["unoccluded"].mean - out["ambient"].mean
    assert np.allclose(out["occlusion"].mean, diff, rtol=1e-5, atol=1e-7)
    assert np.all(out["occlusion"].mean >= -1e-7) and out["occlusion"].mean.max() > 0
    assert out["emission"].mean.max() == pytest.approx(0.5, rel=1e-6)
    assert out["indirect"].mean.mean() > 3 * np.sqrt(np.sum(out["indirect"].stderr ** 2)) / out["indirect"].mean.size


def test_linear_terms_sum_to_the_total_within_their_errors(terms):
    # emission + ambient + diffuse + specular + indirect = total, pixel by pixel (Sidak) and for the image mean.
    _, out = terms
    parts = out["emission"].mean + out["ambient"].mean + out["diffuse"].mean + out["specular"].mean
    parts = parts + out["indirect"].mean
    se = np.sqrt(out["ambient"].stderr ** 2 + out["indirect"].stderr ** 2 + out["total"].stderr ** 2)
    assert stats.pixel_z_test(parts, out["total"].mean, se).passed
    assert stats.mean_z_test(parts, out["total"].mean, se).passed


def test_renders_are_reproducible_for_a_seed():
    s = scene([POINT], shapes=(FLOOR, BALL))
    a = render_terms(s, 8, 3)
    b = render_terms(s, 8, 3)
    c = render_terms(s, 8, 4)
    for term in TERMS:
        np.testing.assert_array_equal(a[term].mean, b[term].mean)
    assert not np.array_equal(a["ambient"].mean, c["ambient"].mean)


def test_mapping_notes_flag_what_physics_cannot_do():
    odd = Light(position=(0, 2, 0, 1), diffuse=(1, 1, 1), specular=(0.2, 0.2, 0.2), ambient=(0.1, 0.1, 0.1))
    shiny = Shape(type="sphere", material=Material(diffuse=(0.8, 0.8, 0.8), specular=(0.5, 0.5, 0.5)))
    notes = mapping_notes(scene([odd], shapes=(shiny,)))
    assert any("specular colour" in n for n in notes)
    assert any("per-light ambient" in n for n in notes)
    assert any("conserve energy" in n for n in notes)
    kd, ks, scaled = physical_albedos(shiny.material)
    assert scaled and kd[0] + ks[0] == pytest.approx(1.0)


def test_two_sided_back_material_on_the_physical_side():
    # A card seen (and lit) from behind shows its back material, as GL's two-sided lighting does.
    card = Shape(
        type="rectangle", material=Material(diffuse=(0.9, 0.1, 0.1)), back_material=Material(diffuse=(0.1, 0.1, 0.9))
    )
    behind = Camera(eye=(0, 0, -4), target=(0, 0, 0), fov=30, resolution=(16, 16))
    light = Light(position=(0, 0, -3, 1))
    for two_side, channel in ((True, 2), (False, 0)):
        s = Scene("t", behind, (light,), LightModel(two_side=two_side), (card,))
        diffuse = render_terms(s, 2, 0)["diffuse"].mean[8, 8]
        assert np.argmax(diffuse) == channel and diffuse.max() > 0.05


VARIANT_SWITCH = """
import bench
import mitsuba as mi

mi.set_variant("scalar_rgb")
import bench.physical  # registers the plugins for scalar_rgb only
from bench.physical import PhysicalOptions, build_scene, render_direct_lights
from bench.scene import Camera, Light, LightModel, Material, Scene, Shape
from bench.scene.mitsuba import scene_meshes

bench.use_variant("llvm_ad_rgb")  # as run-bench --variant does, after the import
spot = Light(position=(0, 2, 0, 1), spot_direction=(0, -1, 0), spot_cutoff=40, spot_exponent=4)
floor = Shape(type="rectangle", rotate=(1, 0, 0, -90), material=Material(diffuse=(0.5,) * 3, specular=(0.3,) * 3))
camera = Camera(eye=(0, 2, 3), target=(0, 0, 0), fov=40, resolution=(8, 8))
scene = Scene("switch", camera, (spot,), LightModel(), (floor,))
meshes = scene_meshes(scene)
for bsdf in ("modphong", "glexact"):
    built = build_scene(scene, meshes, lights=[(spot, spot.diffuse)], options=PhysicalOptions(bsdf=bsdf))
    assert [type(e).__name__ for e in built.emitters()] == ["GLSpot"], built.emitters()
    assert isinstance(built.emitters()[0], mi.Emitter) and isinstance(built.shapes()[0].bsdf(), mi.BSDF)
    print(bsdf, built.shapes()[0].bsdf())
    lit = render_direct_lights(scene, meshes, "full", "diffuse", PhysicalOptions(bsdf=bsdf)).mean
    assert lit.max() > 0.01, lit.max()
"""


def test_plugins_follow_a_variant_chosen_after_import():
    # bench.physical imported under one variant, then another chosen: building a scene registers glspot, modphong
    # and glexact for the variant now active.  In a fresh interpreter, so this process keeps its variant.
    assert "scalar_rgb" in mi.variants()  # every Mitsuba wheel ships it
    proc = subprocess.run([sys.executable, "-c", VARIANT_SWITCH], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "ModifiedPhong" in proc.stdout and "GLExact" in proc.stdout


def test_a_plane_at_shininess_0_reflects_a_constant_environment_by_its_albedo():
    """GL's default shininess 0 with ks > 0: the lone plane under a constant environment A (nothing occludes
    it) shows A (kd + ks (1 + cos theta) / 2), the lobe's albedo at s = 0 (``bench.physical.bsdfs``), both in
    the occluded ambient and the unoccluded environment, whose difference (occlusion) is exactly 0 here; the old
    sampler was 19 % too dark here."""
    from bench.gl import render_gbuffer
    from bench.scene.mitsuba import scene_meshes

    material = Material(ambient=(0.2, 0.2, 0.2), diffuse=(0.3, 0.3, 0.3), specular=(0.6, 0.6, 0.6), shininess=0)
    plane = Shape(type="rectangle", rotate=(1, 0, 0, -90), scale=(4, 4, 4), material=material)
    camera = Camera(eye=(0, 1.2, 2.5), target=(0, 0, 0), fov=50, resolution=(32, 24))
    flat = Scene("plane", camera, (), LightModel(ambient=(0.5, 0.5, 0.5), specular="phong"), (plane,))
    meshes = scene_meshes(flat)
    gb = render_gbuffer(flat, meshes)
    cos = -np.einsum("hwk,hwk->hw", gb.normal, gb.ray_direction)[gb.hit]
    expected = 0.5 * (0.3 + 0.6 * (1 + cos) / 2)
    terms = render_terms(flat, 64, 3, meshes=meshes)
    assert np.all(terms["occlusion"].mean == 0) and np.all(terms["occlusion"].stderr == 0)  # same samples, no occluder
    for est in (terms["ambient"], terms["unoccluded"]):
        mean, se = est.mean[gb.hit].mean(axis=-1), est.stderr[gb.hit].mean(axis=-1)
        assert stats.pixel_z_test(mean, expected, se).passed
        assert stats.mean_z_test(mean, expected, se).passed
    assert not stats.mean_z_test(mean, 0.81 * expected, se).passed  # the old sampler's darkening is seen


@pytest.mark.parametrize("bsdf", ["modphong", "glexact", "diffuse"])
def test_lobes_chosen_by_the_bsdf_context_add_up_to_the_full_bsdf(terms, bsdf):
    """``eval`` honours the context's type mask: the diffuse and the specular lobe's direct light, from one trace,
    add up to the full BSDF's to float32 rounding (1e-6 relative: one addition and its rounding per pixel);
    Mitsuba's own ``diffuse`` has no specular lobe.  The directly seen emission from that trace is the path
    integrator's at depth 1, exactly."""
    from bench.physical import build_scene, light_lobe_images, path_integrator, render_light_images, render_pass
    from bench.scene.mitsuba import scene_meshes

    scene_, _ = terms
    meshes = scene_meshes(scene_)
    options = PhysicalOptions(bsdf=bsdf)
    lobes = light_lobe_images(scene_, meshes, ("diffuse", "specular"), "diffuse", options, emission=True)
    full = render_light_images(scene_, meshes, "full", "diffuse", options)
    assert len(full) == len(scene_.lights) and max(f.max() for f in full) > 0.05
    for d, s, f in zip(lobes["diffuse"], lobes["specular"], full):
        np.testing.assert_allclose(d + s, f, rtol=1e-6, atol=1e-9)
        assert (s.max() == 0) == (bsdf == "diffuse") and d.max() > 0
    emitters = build_scene(scene_, meshes, emission=True, options=options)
    seen = render_pass(scene_, emitters, path_integrator(1, False), 1, 0).mean
    assert seen.max() == pytest.approx(0.5) and np.array_equal(lobes["emission"][0], seen)
