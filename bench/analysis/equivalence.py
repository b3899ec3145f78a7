"""The proof that both sides see the same lights: Mitsuba with GL's equation as a BSDF equals the GL kernel.

With attenuation (0, 0, 1), a local viewer and the exact-GL BSDF
(``glexact``, ``bench.physical.bsdfs``), the mapping of ``bench.physical.mapping``
makes Mitsuba's direct light equal GL's diffuse and specular terms pixel by
pixel; a constant environment on a convex shape reproduces the global ambient
term.  A scene that fails this check gets no comparison numbers.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from bench.base.limits import check_seed
from bench.compare import stats
from bench.gl import light_visibility, render_gbuffer, shade_image
from bench.gl.gbuffer import GBuffer
from bench.laws import spot_cosine
from bench.physical import PhysicalOptions, build_scene, equivalent_gl_scene, path_integrator, render_direct_lights
from bench.physical.render import render_pass
from bench.results.model import EquivalenceResult, TermCheckResult
from bench.scene.geometry import TriangleMesh
from bench.scene.mitsuba import geometry_scene, scene_meshes
from bench.scene.model import Scene

TermCheck = TermCheckResult  # one term of the check


def _result(checks: list[TermCheck]) -> EquivalenceResult:
    """The check's result: passed when every term's check passed (vacuously, when there are none)."""
    return EquivalenceResult(passed=all(c.passed for c in checks), checks=checks)


REL_TOL = 1e-4
SHADOW_OFFSETS = (1e-7, 1e-5, 1e-3)  # shadow-ray offsets relative to the scene's size, over which visibility is kept
# The ambient check's samples in all (256 spp at 128 x 128): its image-mean z-test, the powerful one, then has the
# same power at any resolution, and a 256 x 256 check costs what a 128 x 128 one did.
AMBIENT_SAMPLES = 256 * 128 * 128


def _unambiguous(scene: Scene, gb: GBuffer, mi_geometry) -> np.ndarray:
    """Pixels whose lighting both sides must agree on to float precision.

    Left out: pixels near a light's terminator (geometric and shading normal
    disagree about facing the light, or either is within 1e-3 of grazing),
    near a shadow edge (visibility changes with the shadow-ray offset, over
    ``SHADOW_OFFSETS``), and
    near a spot cone's edge (each side rounds -VP . s in float32 its own way,
    eye space against world space).
    """
    hit = gb.hit
    p, ns, ng = gb.position[hit], gb.normal[hit], gb.geometric_normal[hit]
    ok = np.ones(len(p), dtype=bool)
    for light in scene.lights:
        l_dir, _ = light.towards(p)
        cs, cg = np.einsum("nk,nk->n", ns, l_dir), np.einsum("nk,nk->n", ng, l_dir)
        ok &= (np.sign(cs) == np.sign(cg)) & (np.abs(cs) > 1e-3) & (np.abs(cg) > 1e-3)
        if light.is_spot:
            ok &= np.abs(spot_cosine(l_dir, light.spot_direction) - light.cone.cos_cutoff) > 1e-5
    if scene.lights:
        # From about Mitsuba's own offset (spawn_ray: 2^-21 (1 + |p|)) to 1e-3 of the scene: a ray that grazes an
        # occluder flips within it (measured: 3 of 1.3 million pixels of eight-lights.toml at 1448 x 1448, light
        # from under the sphere's facets, blocked at 1e-5 and 1e-3 and not at Mitsuba's offset).
        offsets = [light_visibility(mi_geometry, p, ns, list(scene.lights), epsilon=e) for e in SHADOW_OFFSETS]
        ok &= np.all([np.all(v == offsets[0], axis=1) for v in offsets[1:]], axis=0)
    mask = np.zeros(hit.shape, dtype=bool)
    mask[hit] = ok
    return mask


def check_equivalence(
    scene: Scene,
    *,
    ambient_spp: int | None = None,
    seed: int = 0,
    options: PhysicalOptions = PhysicalOptions(bsdf="glexact"),
    keep_attenuation: bool = False,
    meshes: list[TriangleMesh] | None = None,
    gbuffer: GBuffer | None = None,
) -> EquivalenceResult:
    """Prove the mapping: Mitsuba with the exact-GL BSDF equals the GL kernel (see the module docstring).

    Diffuse and specular: GL with attenuation (0, 0, 1) and shadow rays vs
    Mitsuba's path tracer with direct light only, one light at a time at pixel
    centres, within ``REL_TOL`` relative on every unambiguous pixel.  Ambient
    (only for a single convex, flat-faced shape, where the environment is
    unoccluded): a constant environment of the global ambient radiance on
    albedo = material ambient vs GL's global ambient term, per-pixel (Sidak)
    and image-mean z-tests at ``ambient_spp`` (default: ``AMBIENT_SAMPLES``
    over the pixels, 16 to 256 spp).  ``options`` and ``keep_attenuation`` exist to
    show that the check fails when the mapping is wrong.  ``meshes`` and
    ``gbuffer`` (of ``scene``: the check changes lights, not geometry or camera)
    save tessellating and tracing again.  Where the camera sees no surface
    there is nothing to check: no checks, and ``passed`` is (vacuously) true.
    """
    check_seed(seed)
    gl_scene = equivalent_gl_scene(scene, keep_attenuation=keep_attenuation)
    meshes = scene_meshes(gl_scene) if meshes is None else meshes
    gb = render_gbuffer(gl_scene, meshes) if gbuffer is None else gbuffer
    if not gb.hit.any():
        return _result([])  # the camera sees no surface: nothing to check, vacuously the same lights
    gl = shade_image(gl_scene, gb, meshes=meshes, shadows=True)
    mask = _unambiguous(gl_scene, gb, geometry_scene(meshes)[0])
    checks = []
    for term in ("diffuse", "specular"):
        gl_value = gl[term].astype(np.float64)
        physical_value = render_direct_lights(gl_scene, meshes, term, term, options).mean
        scale = np.maximum(np.abs(gl_value), np.abs(physical_value))
        err = np.abs(gl_value - physical_value)
        rel = np.where(scale > 0, err / np.maximum(scale, 1e-30), 0.0)
        good = err <= REL_TOL * scale + 1e-7
        selected = np.broadcast_to(mask[..., None], gl_value.shape)
        lit = (scale.max(axis=-1) > 0) & gb.hit
        above_floor = selected & (scale > 1e-3)
        checks.append(
            TermCheck(
                term=term,
                passed=bool(np.all(good[selected])) and int(mask.sum()) > 0,
                # over pixels above the absolute floor, where "relative" means something
                max_rel_error=float(rel[above_floor].max()) if above_floor.any() else 0.0,
                compared=int(mask.sum()),
                excluded=int((lit & ~mask).sum()),
                detail="",
            )
        )
    convex = len(scene.shapes) == 1 and scene.shapes[0].type in ("cube", "rectangle", "sphere")
    if convex and scene.shapes[0].normal_mode == "face" and max(scene.light_model.ambient[:3]) > 0:
        width, height = scene.camera.resolution
        spp = ambient_spp or min(max(math.ceil(AMBIENT_SAMPLES / (width * height)), 16), 256)
        checks.append(_check_ambient(gl_scene, meshes, gb, spp, seed))
    return _result(checks)


def _check_ambient(scene: Scene, meshes: list[TriangleMesh], gb: GBuffer, spp: int, seed: int) -> TermCheck:
    shape = scene.shapes[0]
    albedo_scene = dataclasses.replace(
        scene,
        shapes=(dataclasses.replace(shape, material=dataclasses.replace(shape.material, diffuse=shape.material.ambient,
                                                                        specular=(0, 0, 0))),),
    )  # fmt: skip
    env = build_scene(albedo_scene, meshes, environment=scene.light_model.ambient[:3])
    direct = path_integrator(2, True)
    est = render_pass(scene, env, direct, spp, seed)
    expected = np.zeros_like(est.mean)
    expected[gb.hit] = np.asarray(shape.material.ambient[:3]) * np.asarray(scene.light_model.ambient[:3])
    hit = gb.hit
    pixel = stats.pixel_z_test(est.mean[hit], expected[hit], est.stderr[hit])
    mean = stats.mean_z_test(est.mean[hit], expected[hit], est.stderr[hit])
    return TermCheck(
        term="ambient",
        passed=pixel.passed and mean.passed,
        max_rel_error=float(np.max(np.abs(est.mean[hit] - expected[hit]) / np.maximum(expected[hit], 1e-30))),
        compared=int(hit.sum()),
        excluded=0,
        detail=f"image-mean z {mean.z:+.2f}, {100 * pixel.fraction_passed:.2f}% of pixels pass, {spp} spp",
    )
