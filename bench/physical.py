"""The physical side: Mitsuba 3 path-traced equivalents of a scene's GL lights and materials.

The mapping, written once here
------------------------------
Mitsuba's punctual emitters are radiometric: a ``point`` light of radiant
intensity I [W/sr] gives irradiance E = I cos(theta) / d^2 at distance d, a
``directional`` light irradiance E cos(theta).  A Lambertian BRDF of albedo
rho is rho / pi, so the reflected radiance is rho I cos(theta) / (pi d^2).

* GL's diffuse term is Kd Ld cos(theta) att.  With rho = Kd and I = pi Ld the
  two agree exactly when att = 1/d^2, i.e. attenuation (0, 0, 1): the pi in
  the intensity cancels the 1/pi of the BRDF.  Hence positional light ->
  intensity pi Ld with true 1/d^2 falloff, directional light -> irradiance
  pi Ld.  The ratio GL/physical for the same light is d^2 / (kc + kl d + kq d^2).
* A GL spot multiplies the intensity by cos(a)^exponent inside the cutoff:
  the ``glspot`` emitter (``bench.lights``) does exactly that.  Mitsuba's own
  ``spot`` (a linear ramp in angle) is available as ``spot='mitsuba'`` to show
  how its profile differs.
* Global ambient A lit an unoccluded Lambertian surface of albedo rho as
  rho A when A is the radiance of a ``constant`` environment:
  integral of (rho / pi) A cos over the hemisphere = rho A.  So GL's
  a_cm a_cs maps to an environment of radiance a_cs; the physical surface
  uses its physical albedo Kd (not a_cm), so the a_cm vs Kd difference, the
  occlusion of the environment and its specular reflection join the ambient
  error.  Per-light ambient (a_cm a_cli) has no physical counterpart: it
  stays in GL's ambient term and shows up as ambient error.
* Two-sided lighting with a back material -> Mitsuba's ``twosided`` BSDF with
  the back material's lobes on the back side (one-sided GL scenes keep one
  material: a physical surface is lit on whichever side the light reaches).
* Emission e_cm -> an ``area`` emitter of radiance e_cm on the shape (seen from
  its front side; it also lights other shapes, which the physical side counts
  as indirect light).
* Specular: GL's Ks Ls (n.h)^s has no cos(theta_i) and no normalisation.  The
  physical lobe is the energy-normalised modified Phong (``bench.materials``)
  with albedo ks = Ks and exponent s for the lecture's reflect-Phong, s / 4
  for Blinn-Phong (the half-angle lobe of the same width).  Where Kd + Ks > 1
  in a channel both are scaled down so the material conserves energy (flagged).

One light, one colour
---------------------
GL gives each light separate ambient, diffuse and specular colours; a
physical light emits one.  The convention here: the ``diffuse`` pass lights
with pi Ld, the ``specular`` pass with pi Ls (so each compares with its own GL
term), and the physical ``total`` uses pi Ld for everything.  Scenes whose
Ls differs from Ld are flagged (``mapping_notes``): no physical light
reproduces them, and their total differs from the sum of the passes by design.

Terms and their estimates
-------------------------
``render_terms`` renders, with rays through exact pixel centres (the
G-buffer's rays), each term as a mean image and its per-pixel standard error:

* ``emission``: emitters seen directly (deterministic, one sample);
* ``diffuse`` / ``specular``: direct light from the GL lights through the
  diffuse / specular lobe alone, shadowed.  Delta lights make this
  deterministic: one light at a time, one sample per pixel, standard error 0;
* ``ambient``: direct light from the environment (occluded), Monte Carlo;
* ``indirect``: everything else: total minus the direct light from the GL
  lights and the environment, computed sample by sample from two renders
  with the same seed (the direct render is an exact prefix of the full one,
  which keeps the variance of the difference low);
* ``total``: the full path-traced image (plus ``emission``).

Standard errors come from the per-pixel sample variance of independent
samples (sum and sum of squares, not the ``moment`` integrator), so sums
and differences of samples have exact errors.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from bench import integrators as _integrators
from bench import lights as _lights
from bench import materials as _materials
from bench.gbuffer import mitsuba_mesh, pixel_rays, scene_meshes
from bench.geometry import TriangleMesh
from bench.scene import Light, LightModel, Material, Scene

TERMS = ("emission", "ambient", "diffuse", "specular", "indirect", "total")
MAX_LANES = 1 << 21  # samples per wavefront

_lights.register()
_materials.register()
_integrators.register()


@dataclass(frozen=True)
class Estimate:
    """A Monte Carlo image: per-pixel mean and its standard error, both (H, W, 3) float64."""

    mean: np.ndarray
    stderr: np.ndarray

    def __add__(self, other: Estimate) -> Estimate:
        return Estimate(self.mean + other.mean, np.hypot(self.stderr, other.stderr))


@dataclass(frozen=True)
class PhysicalOptions:
    """How the physical side is built.

    spot: 'gl' (the exact cos^exponent profile, ``glspot``) or 'mitsuba'
    (Mitsuba's linear ramp, cutoff_angle = GL cutoff, beam_width = cutoff).
    bsdf: 'modphong' (the physical lobe) or 'glexact' (GL's equation as a
    BRDF, for the equivalence proof).  max_depth: path length of the total.
    """

    spot: str = "gl"
    bsdf: str = "modphong"
    max_depth: int = 16

    def __post_init__(self) -> None:
        if self.spot not in ("gl", "mitsuba"):
            raise ValueError(f"spot: must be 'gl' or 'mitsuba', got {self.spot!r}")
        if self.bsdf not in ("modphong", "glexact"):
            raise ValueError(f"bsdf: must be 'modphong' or 'glexact', got {self.bsdf!r}")
        if self.max_depth < 2:
            raise ValueError(f"max_depth: must be >= 2, got {self.max_depth}")


# ---------------------------------------------------------------------------
# The mapping


def _rgb(c: Sequence[float], scale: float = 1.0) -> list[float]:
    return [float(c[0]) * scale, float(c[1]) * scale, float(c[2]) * scale]


def light_emitter(light: Light, colour: Sequence[float], spot: str = "gl") -> dict | None:
    """Mitsuba emitter for one GL light (world space), emitting pi * ``colour``; None if it emits nothing."""
    value = _rgb(colour, math.pi)
    if max(value) <= 0.0:
        return None
    x, y, z, w = light.position
    axis = np.asarray(light.spot_direction, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    if w == 0.0:
        towards = np.array([x, y, z]) / np.linalg.norm([x, y, z])
        if light.is_spot:
            # GL applies the spot to directional lights too: a constant factor, as VP is the same everywhere.
            c = max(float(np.dot(-towards, axis)), 0.0)
            factor = c**light.spot_exponent if c >= math.cos(math.radians(light.spot_cutoff)) else 0.0
            value = [v * factor for v in value]
            if factor == 0.0:
                return None
        return {"type": "directional", "direction": (-towards).tolist(), "irradiance": {"type": "rgb", "value": value}}
    origin = np.array([x, y, z]) / w
    if not light.is_spot:
        return {"type": "point", "position": origin.tolist(), "intensity": {"type": "rgb", "value": value}}
    up = [0.0, 1.0, 0.0] if abs(axis[1]) < 0.9 else [1.0, 0.0, 0.0]
    to_world = mi.ScalarTransform4f().look_at(origin=origin.tolist(), target=(origin + axis).tolist(), up=up)
    if spot == "gl":
        return {
            "type": "glspot",
            "to_world": to_world,
            "intensity": value,
            "cutoff_angle": float(max(light.spot_cutoff, 1e-4)),
            "exponent": float(light.spot_exponent),
        }
    return {
        "type": "spot",
        "to_world": to_world,
        "intensity": {"type": "rgb", "value": value},
        "cutoff_angle": float(max(light.spot_cutoff, 1e-4)),
        "beam_width": float(max(light.spot_cutoff, 1e-4)),
    }


def physical_albedos(material: Material) -> tuple[list[float], list[float], bool]:
    """(kd, ks, scaled): Kd and Ks, scaled per channel so that kd + ks <= 1 (energy conservation)."""
    kd, ks = _rgb(material.diffuse), _rgb(material.specular)
    scaled = False
    for k in range(3):
        total = kd[k] + ks[k]
        if total > 1.0:
            kd[k], ks[k], scaled = kd[k] / total, ks[k] / total, True
    return kd, ks, scaled


def material_bsdf(material: Material, model: LightModel, part: str = "full", kind: str = "modphong") -> dict:
    """Mitsuba BSDF for a GL material: ``part`` 'full', 'diffuse' or 'specular'."""
    if kind == "glexact":
        kd, ks = _rgb(material.diffuse), _rgb(material.specular)
        shininess = material.shininess
    else:
        kd, ks, _ = physical_albedos(material)
        shininess = (
            material.shininess if model.specular == "phong" else _materials.blinn_to_phong_exponent(material.shininess)
        )
    if part == "diffuse":
        ks = [0.0, 0.0, 0.0]
    elif part == "specular":
        kd = [0.0, 0.0, 0.0]
    bsdf = {"type": kind, "diffuse": kd, "specular": ks, "shininess": float(shininess)}
    if kind == "glexact":
        bsdf["specular_model"] = model.specular
    return bsdf


def mapping_notes(scene: Scene) -> list[str]:
    """What the physical side cannot reproduce for this scene, one line each."""
    notes = []
    for i, light in enumerate(scene.lights):
        if tuple(light.specular[:3]) != tuple(light.diffuse[:3]) and max(light.specular[:3]) > 0:
            notes.append(
                f"lights[{i}]: specular colour {light.specular[:3]} differs from diffuse {light.diffuse[:3]}; "
                "a physical light has one colour (the total uses the diffuse colour)"
            )
        if max(light.ambient[:3]) > 0:
            notes.append(f"lights[{i}]: per-light ambient {light.ambient[:3]} has no physical counterpart")
    for i, shape in enumerate(scene.shapes):
        if physical_albedos(shape.material)[2]:
            notes.append(f"shapes[{i}]: diffuse + specular > 1; scaled to conserve energy on the physical side")
    return notes


def build_scene(
    scene: Scene,
    meshes: list[TriangleMesh],
    *,
    lights: Sequence[tuple[Light, Sequence[float]]] = (),
    environment: Sequence[float] | None = None,
    emission: bool = False,
    part: str = "full",
    options: PhysicalOptions = PhysicalOptions(),
) -> mi.Scene:
    """A Mitsuba scene of ``scene``'s meshes with the given emitters and BSDF part."""
    d: dict = {"type": "scene"}
    for i, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        bsdf = material_bsdf(shape.material, scene.light_model, part, options.bsdf)
        if shape.back_material is not None and scene.light_model.two_side and options.bsdf == "modphong":
            # A sheet with a different material on each side: Mitsuba's twosided picks by the side hit.
            back = material_bsdf(shape.back_material, scene.light_model, part, options.bsdf)
            bsdf = {"type": "twosided", "front": bsdf, "back": back}
        bsdf = mi.load_dict(bsdf)
        emitter = None
        e = _rgb(shape.material.emission)
        if emission and max(e) > 0:
            emitter = mi.load_dict({"type": "area", "radiance": {"type": "rgb", "value": e}})
        d[f"shape_{i:04d}"] = mitsuba_mesh(mesh, f"shape_{i:04d}", bsdf, emitter)
    for i, (light, colour) in enumerate(lights):
        em = light_emitter(light, colour, options.spot)
        if em is not None:
            d[f"light_{i:02d}"] = em
    if environment is not None and max(_rgb(environment)) > 0:
        d["environment"] = {"type": "constant", "radiance": {"type": "rgb", "value": _rgb(environment)}}
    return mi.load_dict(d)


# ---------------------------------------------------------------------------
# Rendering with pixel-centre rays


def path_integrator(max_depth: int, hide_emitters: bool) -> mi.SamplingIntegrator:
    return mi.load_dict({"type": "path", "max_depth": max_depth, "hide_emitters": hide_emitters})


def sample_radiance(
    mi_scene: mi.Scene, integrator: mi.SamplingIntegrator, ray: mi.RayDifferential3f, seed: int, lanes: int
) -> mi.Color3f:
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, lanes)
    value, _, _ = integrator.sample(mi_scene, sampler, ray, None, True)
    return mi.Color3f(value)


def render_samples(
    scene: Scene,
    passes: dict[str, Callable[[mi.RayDifferential3f, int, int], mi.Color3f]],
    spp: int,
    seed: int,
) -> dict[str, Estimate]:
    """Per-pixel means and standard errors of sample-valued ``passes`` over ``spp`` samples per pixel.

    Each pass maps (rays, seed, lanes) to one colour per lane; lanes are
    pixel-major, ``k`` consecutive lanes per pixel.
    """
    width, height = scene.camera.resolution
    n_pix = width * height
    k = max(1, min(spp, MAX_LANES // n_pix))
    sums = {name: np.zeros((n_pix, 3)) for name in passes}
    squares = {name: np.zeros((n_pix, 3)) for name in passes}
    done, chunk = 0, 0
    base = pixel_rays(scene)
    while done < spp:
        k_now = min(k, spp - done)
        lanes = n_pix * k_now
        idx = dr.arange(mi.UInt32, lanes) // k_now
        ray = mi.RayDifferential3f(mi.Ray3f(dr.gather(mi.Point3f, base.o, idx), dr.gather(mi.Vector3f, base.d, idx)))
        chunk_seed = (seed * 1_000_003 + chunk) & 0xFFFFFFFF
        for name, fn in passes.items():
            value = fn(ray, chunk_seed, lanes)
            s1 = dr.block_sum(value, k_now)
            s2 = dr.block_sum(value * value, k_now)
            dr.eval(s1, s2)
            sums[name] += np.stack([np.asarray(s1[c], dtype=np.float64) for c in range(3)], axis=1)
            squares[name] += np.stack([np.asarray(s2[c], dtype=np.float64) for c in range(3)], axis=1)
        done += k_now
        chunk += 1
    out = {}
    for name in passes:
        mean = sums[name] / spp
        if spp > 1:
            var = np.maximum(squares[name] / spp - mean * mean, 0.0) * spp / (spp - 1)
            stderr = np.sqrt(var / spp)
        else:
            stderr = np.zeros_like(mean)
        out[name] = Estimate(mean.reshape(height, width, 3), stderr.reshape(height, width, 3))
    return out


def render_pass(scene: Scene, mi_scene: mi.Scene, integrator: mi.SamplingIntegrator, spp: int, seed: int) -> Estimate:
    """One Mitsuba scene and integrator rendered through the pixel centres: ``render_samples`` of a single pass."""
    passes = {"v": lambda ray, s, n: sample_radiance(mi_scene, integrator, ray, s, n)}
    return render_samples(scene, passes, spp, seed)["v"]


def _exact(scene: Scene, mi_scene: mi.Scene, max_depth: int, hide_emitters: bool) -> Estimate:
    """A deterministic pass (delta lights or directly seen emitters): one sample at each pixel centre."""
    mean = render_pass(scene, mi_scene, path_integrator(max_depth, hide_emitters), 1, 0).mean
    return Estimate(mean, np.zeros_like(mean))


def render_direct_lights(
    scene: Scene,
    meshes: list[TriangleMesh],
    part: str,
    colour: str,
    options: PhysicalOptions = PhysicalOptions(),
    shadows: bool = True,
) -> Estimate:
    """Direct light from each GL light (emitting pi x its ``colour``) through one BSDF part, summed.

    Exact: one light at a time, one sample per pixel centre.  With shadows it is
    Mitsuba's ``path`` tracer at depth 2; without, ``gldirect`` (GL has no shadows).
    """
    integrator = path_integrator(2, True) if shadows else mi.load_dict({"type": "gldirect", "shadows": False})
    width, height = scene.camera.resolution
    mean = np.zeros((height, width, 3))
    for light in scene.lights:
        mi_scene = build_scene(scene, meshes, lights=[(light, getattr(light, colour))], part=part, options=options)
        mean += render_pass(scene, mi_scene, integrator, 1, 0).mean
    return Estimate(mean, np.zeros_like(mean))


def render_terms(
    scene: Scene,
    spp: int = 64,
    seed: int = 0,
    *,
    options: PhysicalOptions = PhysicalOptions(),
    meshes: list[TriangleMesh] | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Estimate]:
    """Render every term of ``TERMS`` (see the module docstring) at ``spp`` samples per pixel."""
    if spp < 2:
        raise ValueError(f"spp: need at least 2 samples per pixel for standard errors, got {spp}")
    meshes = scene_meshes(scene) if meshes is None else meshes
    step = progress or (lambda _name: None)
    ambient_rgb = scene.light_model.ambient[:3]
    out: dict[str, Estimate] = {}

    step("emission")
    out["emission"] = _exact(scene, build_scene(scene, meshes, emission=True, options=options), 1, False)
    step("diffuse")
    out["diffuse"] = render_direct_lights(scene, meshes, "diffuse", "diffuse", options)
    step("specular")
    out["specular"] = render_direct_lights(scene, meshes, "specular", "specular", options)

    step("ambient")
    env_scene = build_scene(scene, meshes, environment=ambient_rgb, options=options)
    direct = path_integrator(2, True)
    out["ambient"] = render_samples(
        scene, {"v": lambda ray, s, n: sample_radiance(env_scene, direct, ray, s ^ 0x5EED, n)}, spp, seed
    )["v"]

    step("indirect")
    gl_lights = [(light, light.diffuse) for light in scene.lights]
    direct_scene = build_scene(scene, meshes, lights=gl_lights, environment=ambient_rgb, options=options)
    has_area = any(max(s.material.emission[:3]) > 0 for s in scene.shapes)
    full_scene = (
        build_scene(scene, meshes, lights=gl_lights, environment=ambient_rgb, emission=True, options=options)
        if has_area
        else direct_scene
    )
    full = path_integrator(options.max_depth, True)

    def full_pass(ray, s, n):
        return sample_radiance(full_scene, full, ray, s, n)

    def indirect_pass(ray, s, n):
        return sample_radiance(full_scene, full, ray, s, n) - sample_radiance(direct_scene, direct, ray, s, n)

    both = render_samples(scene, {"total": full_pass, "indirect": indirect_pass}, spp, seed)
    out["indirect"] = both["indirect"]
    out["total"] = Estimate(both["total"].mean + out["emission"].mean, both["total"].stderr)
    return {term: out[term] for term in TERMS}


def equivalent_gl_scene(scene: Scene, keep_attenuation: bool = False) -> Scene:
    """The GL scene that the physical mapping reproduces exactly.

    Attenuation (0, 0, 1) for positional lights, a local viewer (the camera is
    a real point), no clamping, one-sided lighting, per-fragment shading.
    """
    lights = tuple(
        light
        if light.is_directional or keep_attenuation
        else dataclasses.replace(light, constant_attenuation=0.0, linear_attenuation=0.0, quadratic_attenuation=1.0)
        for light in scene.lights
    )
    model = dataclasses.replace(scene.light_model, local_viewer=True, clamp=False, two_side=False, shading="fragment")
    return dataclasses.replace(scene, lights=lights, light_model=model)


# ---------------------------------------------------------------------------
# The proof that both sides see the same lights


@dataclass(frozen=True)
class TermCheck:
    """One term of the equivalence check."""

    term: str
    passed: bool
    max_rel_error: float  # over the compared pixels
    compared: int  # pixels compared
    excluded: int  # lit pixels left out as ambiguous (terminator, shadow or cutoff edges)
    detail: str = ""


@dataclass(frozen=True)
class EquivalenceResult:
    checks: tuple[TermCheck, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def summary(self) -> str:
        return "; ".join(
            f"{c.term}: {'ok' if c.passed else 'FAILED'} ({c.detail or f'max rel {c.max_rel_error:.2e}'}, "
            f"{c.compared} px, {c.excluded} excluded)"
            for c in self.checks
        )


REL_TOL = 1e-4


def _unambiguous(scene: Scene, gb, mi_geometry) -> np.ndarray:
    """Pixels whose lighting both sides must agree on to float precision.

    Left out: pixels near a light's terminator (geometric and shading normal
    disagree about facing the light, or either is within 1e-3 of grazing),
    near a shadow edge (visibility changes with the shadow-ray offset), and
    near a spot cone's edge (float32 vs float64 cutoff test).
    """
    from bench.gbuffer import light_visibility

    hit = gb.hit
    p, ns, ng = gb.position[hit], gb.normal[hit], gb.geometric_normal[hit]
    ok = np.ones(len(p), dtype=bool)
    for light in scene.lights:
        l_dir, _ = light.towards(p)
        cs, cg = np.einsum("nk,nk->n", ns, l_dir), np.einsum("nk,nk->n", ng, l_dir)
        ok &= (np.sign(cs) == np.sign(cg)) & (np.abs(cs) > 1e-3) & (np.abs(cg) > 1e-3)
        if light.is_spot:
            axis = np.asarray(light.spot_direction) / np.linalg.norm(light.spot_direction)
            c = -l_dir @ axis
            ok &= np.abs(c - math.cos(math.radians(light.spot_cutoff))) > 1e-5
    if scene.lights:
        near = light_visibility(mi_geometry, p, ns, list(scene.lights), epsilon=1e-5)
        far = light_visibility(mi_geometry, p, ns, list(scene.lights), epsilon=1e-3)
        ok &= np.all(near == far, axis=1)
    mask = np.zeros(hit.shape, dtype=bool)
    mask[hit] = ok
    return mask


def check_equivalence(
    scene: Scene,
    *,
    ambient_spp: int = 256,
    seed: int = 0,
    options: PhysicalOptions = PhysicalOptions(bsdf="glexact"),
    keep_attenuation: bool = False,
    meshes: list[TriangleMesh] | None = None,
    gbuffer=None,
) -> EquivalenceResult:
    """Prove the mapping: Mitsuba with the exact-GL BSDF equals the GL kernel (see the module docstring).

    Diffuse and specular: GL with attenuation (0, 0, 1) and shadow rays vs
    Mitsuba's path tracer with direct light only, one light at a time at pixel
    centres, within ``REL_TOL`` relative on every unambiguous pixel.  Ambient
    (only for a single convex, flat-faced shape, where the environment is
    unoccluded): a constant environment of the global ambient radiance on
    albedo = material ambient vs GL's global ambient term, per-pixel (Sidak)
    and image-mean z-tests.  ``options`` and ``keep_attenuation`` exist to
    show that the check fails when the mapping is wrong.  ``meshes`` and
    ``gbuffer`` (of ``scene``: the check changes lights, not geometry or camera)
    save tessellating and tracing again.
    """
    from bench import stats
    from bench.gbuffer import geometry_scene, render_gbuffer
    from bench.gl import shade_image

    gl_scene = equivalent_gl_scene(scene, keep_attenuation=keep_attenuation)
    meshes = scene_meshes(gl_scene) if meshes is None else meshes
    gb = render_gbuffer(gl_scene, meshes) if gbuffer is None else gbuffer
    gl = shade_image(gl_scene, gb, meshes=meshes, shadows=True)
    mask = _unambiguous(gl_scene, gb, geometry_scene(meshes)[0])
    checks = []
    for term in ("diffuse", "specular"):
        phys = render_direct_lights(gl_scene, meshes, term, term, options)
        a, b = gl[term].astype(np.float64), phys.mean
        scale = np.maximum(np.abs(a), np.abs(b))
        err = np.abs(a - b)
        rel = np.where(scale > 0, err / np.maximum(scale, 1e-30), 0.0)
        good = err <= REL_TOL * scale + 1e-7
        sel = np.broadcast_to(mask[..., None], a.shape)
        lit = (scale.max(axis=-1) > 0) & gb.hit
        checks.append(
            TermCheck(
                term=term,
                passed=bool(np.all(good[sel])) and int(mask.sum()) > 0,
                # over pixels above the absolute floor, where "relative" means something
                max_rel_error=float(rel[sel & (scale > 1e-3)].max()) if (sel & (scale > 1e-3)).any() else 0.0,
                compared=int(mask.sum()),
                excluded=int((lit & ~mask).sum()),
            )
        )
    convex = len(scene.shapes) == 1 and scene.shapes[0].type in ("cube", "rectangle", "sphere")
    if convex and scene.shapes[0].normal_mode == "face" and max(scene.light_model.ambient[:3]) > 0:
        checks.append(_check_ambient(gl_scene, meshes, gb, ambient_spp, seed, stats))
    return EquivalenceResult(tuple(checks))


def _check_ambient(scene: Scene, meshes, gb, spp: int, seed: int, stats) -> TermCheck:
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
