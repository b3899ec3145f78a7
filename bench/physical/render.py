"""Rendering the physical terms with rays through exact pixel centres, each with its standard error.

``render_terms`` renders, with rays through exact pixel centres (the
G-buffer's rays), each term as a mean image and its per-pixel standard error
(GL lights that stand in for an emissive shape, ``Light.stands_in_for``, are
left out: the shape's area emitter is their light here, and its direct light
is part of ``indirect``):

* ``emission``: emitters seen directly (deterministic, one sample);
* ``diffuse`` / ``specular``: direct light from the GL lights through the
  diffuse / specular lobe alone, shadowed.  Delta lights make this
  deterministic: one image per light, one sample per pixel, standard error 0.
  The specular lobe is rendered once per light in white and weighed on the
  host, by the GL light's specular colour for the term and by its diffuse
  colour (the physical light's one colour) for the total;
* ``ambient`` and ``indirect``: one path per sample (``bench.physical.paths``)
  whose light is split as it is traced: the environment reaching the first
  vertex (occluded), and everything else (area emitters at the first vertex,
  all light after the first bounce);
* ``total``: emission + the GL lights' exact direct light (both lobes lit by
  pi Ld) + ambient + indirect, whose error is that of ambient + indirect.

From the same paths, for the error ladder (not terms: no GL counterpart):

* ``unoccluded``: the global ambient's environment as each visible surface
  would reflect it with nothing in the way, A times the first BSDF sample's
  weight (an estimate of the directional albedo at the viewing direction);
* ``occlusion``: unoccluded - ambient, sample by sample: the environment
  light the scene blocks at the first vertex, with its exact error;
* ``area_direct``: the part of ``indirect`` that is the area emitters' direct
  light at the first vertex (shadowed), and ``beyond_first_vertex`` the rest
  (indirect - area_direct, sample by sample, with its exact error).

Standard errors come from the per-pixel sample variance of independent
samples (sum and sum of squares, not the ``moment`` integrator), so sums
and differences of samples have exact errors.
"""

from __future__ import annotations

from collections.abc import Callable

import drjit as dr
import mitsuba as mi
import numpy as np

from bench.base.limits import check_seed, check_spp
from bench.base.terms import PHYSICAL_TERMS, Estimate
from bench.physical.mapping import PhysicalOptions, build_scene
from bench.physical.paths import trace_terms
from bench.scene.geometry import TriangleMesh
from bench.scene.mitsuba import pixel_rays, scene_meshes
from bench.scene.model import Scene
from bench.scene.standins import without_stand_ins

TERMS = PHYSICAL_TERMS
# render_terms' estimates beyond the terms (module docstring)
LADDER_ESTIMATES = ("unoccluded", "occlusion", "area_direct", "beyond_first_vertex")
# Samples per wavefront.  Each launch and copy costs ~20 ms, but each new size of wavefront first touches its
# memory (~60 B a sample): 16M-sample wavefronts render 512^2 at 256 spp 20 % faster, 4M ones the default suite
# (256^2, 64 to 320 spp, scene after scene) 15 % faster.
MAX_LANES = 1 << 22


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
    passes: dict[str, Callable[[mi.RayDifferential3f, int, int], mi.Color3f | dict[str, mi.Color3f]]],
    spp: int,
    seed: int,
) -> dict[str, Estimate]:
    """Per-pixel means and standard errors of sample-valued ``passes`` over ``spp`` samples per pixel.

    Each pass maps (rays, seed, lanes) to one colour per lane, or to several
    named colours computed from the same samples (one trace, several
    estimates: the names are then the result's keys); lanes are pixel-major,
    ``k`` consecutive lanes per pixel.
    """
    check_seed(seed)
    width, height = scene.camera.resolution
    n_pix = width * height
    k = max(1, min(spp, MAX_LANES // n_pix))
    sums: dict[str, np.ndarray] = {}
    squares: dict[str, np.ndarray] = {}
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
            values = value if isinstance(value, dict) else {name: value}
            dr.eval(*values.values())  # one kernel for every output and channel: a block sum each would re-trace
            del value  # ``values`` alone holds the outputs now: each is freed after its sums (below)
            for key in list(values):  # output by output: one output's squares on the device at a time
                v = values.pop(key)
                if k_now == 1:  # one sample per pixel (the exact passes): the values are the sums
                    s1, s2 = v, (v * v if spp > 1 else None)
                else:
                    s1, s2 = dr.block_sum(v, k_now), dr.block_sum(v * v, k_now)
                dr.eval(s1, s2) if s2 is not None else dr.eval(s1)
                del v
                _accumulate(sums, key, _host(s1, n_pix))
                if s2 is not None:
                    _accumulate(squares, key, _host(s2, n_pix))
                del s1, s2
        done += k_now
        chunk += 1
    out = {}
    for name in list(sums):
        mean = sums.pop(name)
        if spp > 1:
            mean /= spp
            var = squares.pop(name)  # var = max(squares / spp - mean^2, 0) spp / (spp - 1), in place
            var /= spp
            var -= mean * mean
            np.maximum(var, 0.0, out=var)
            var *= spp
            var /= spp - 1
            var /= spp
            stderr = np.sqrt(var, out=var)
        else:
            stderr = np.zeros(mean.shape)  # zero pages, untouched until read
        out[name] = Estimate(mean.reshape(height, width, 3), stderr.reshape(height, width, 3))
    return out


def _accumulate(totals: dict[str, np.ndarray], key: str, value: np.ndarray) -> None:
    """``totals[key] += value``, in place after the first (``value + 0.0``: a new array, as a sum from 0 would be)."""
    if key in totals:
        totals[key] += value
    else:
        totals[key] = value + 0.0


def release_cached_memory() -> None:
    """Hand the blocks Dr.Jit keeps of freed arrays (its allocation cache) back to the system.

    A render's wavefronts, and the comparison's CIEDE2000 and FLIP, leave
    about 1 kB a pixel of them at 1024 x 1024 (measured peak resident
    memory); NumPy cannot reuse them, so the next stage's arrays would add
    to them.  Costs the next Dr.Jit allocations their first touch of fresh pages.
    """
    dr.sync_thread()
    dr.flush_malloc_cache()


def _host(colour: mi.Color3f, n: int) -> np.ndarray:
    """(n, 3) float64 of a Dr.Jit colour array (of n entries, or one: a constant), in one transfer."""
    return np.broadcast_to(np.asarray(colour.numpy(), dtype=np.float64).T, (n, 3))


def render_pass(scene: Scene, mi_scene: mi.Scene, integrator: mi.SamplingIntegrator, spp: int, seed: int) -> Estimate:
    """One Mitsuba scene and integrator rendered through the pixel centres: ``render_samples`` of a single pass."""
    passes = {"v": lambda ray, s, n: sample_radiance(mi_scene, integrator, ray, s, n)}
    return render_samples(scene, passes, spp, seed)["v"]


LOBES = {"full": mi.BSDFFlags.All, "diffuse": mi.BSDFFlags.DiffuseReflection, "specular": mi.BSDFFlags.GlossyReflection}


def light_lobe_images(
    scene: Scene,
    meshes: list[TriangleMesh],
    parts: tuple[str, ...],
    colour: str | None,
    options: PhysicalOptions = PhysicalOptions(),
    shadows: bool = True,
    emission: bool = False,
) -> dict[str, list[np.ndarray]]:
    """Direct light from each GL light alone through each BSDF part of ``parts``, in one trace: part -> images.

    ``render_light_images`` of every part at once (same values); with
    ``emission`` the result's 'emission' is [the emitters seen directly].
    """
    white = (1.0, 1.0, 1.0, 1.0)
    lights = [(light, white if colour is None else getattr(light, colour)) for light in scene.lights]
    mi_scene = build_scene(scene, meshes, lights=lights, emission=emission, options=options)
    emitters = {e.id(): e for e in mi_scene.emitters()}
    keys = [f"light_{i:02d}" for i in range(len(scene.lights))]  # build_scene's ids; a black light has none
    contexts = {part: mi.BSDFContext(mi.TransportMode.Radiance, LOBES[part]) for part in parts}

    def each_light(ray: mi.RayDifferential3f, _seed: int, _lanes: int) -> dict[str, mi.Color3f]:
        si = mi_scene.ray_intersect(mi.Ray3f(ray))
        bsdf = si.bsdf(ray)
        out = {"emission": mi.Color3f(si.emitter(mi_scene).eval(si, si.is_valid()))} if emission else {}
        for key in keys:
            emitter = emitters.get(key)
            if emitter is None:
                out.update({f"{part}.{key}": mi.Color3f(0.0) for part in parts})
                continue
            ds, weight = emitter.sample_direction(si, mi.Point2f(0.5, 0.5), si.is_valid())
            lit = si.is_valid() & (ds.pdf != 0)
            if shadows:
                lit &= ~mi_scene.ray_test(si.spawn_ray_to(ds.p), lit)
            for part, ctx in contexts.items():
                value = bsdf.eval(ctx, si, si.to_local(ds.d), lit) * weight
                out[f"{part}.{key}"] = mi.Color3f(dr.select(lit, value, 0.0))
        return out

    if not keys and not emission:
        return {part: [] for part in parts}
    images = render_samples(scene, {"lights": each_light}, 1, 0)
    out = {part: [images[f"{part}.{key}"].mean for key in keys] for part in parts}
    return {**out, "emission": [images["emission"].mean]} if emission else out


def render_light_images(
    scene: Scene,
    meshes: list[TriangleMesh],
    part: str,
    colour: str | None,
    options: PhysicalOptions = PhysicalOptions(),
    shadows: bool = True,
) -> list[np.ndarray]:
    """Direct light from each GL light alone (emitting pi x its ``colour``) through one BSDF part: one image each.

    ``part``: 'full', 'diffuse' or 'specular', the lobes ``eval`` is asked for
    (``LOBES``).  ``colour`` names the light's colour ('diffuse',
    'specular'); None is white, (1, 1, 1): the image is linear in the light's
    colour, so a white image times any colour is that colour's image.

    Exact: GL's lights are delta lights, so each light's next-event sample at
    the pixel centre's hit is its whole direct light (what Mitsuba's ``path``
    at depth 2 computes for a scene of that light alone), with the shadow ray
    or without it (GL has no shadows).  All lights share one scene and one
    trace, one image per light.
    """
    return light_lobe_images(scene, meshes, (part,), colour, options, shadows)[part]


def render_direct_lights(
    scene: Scene,
    meshes: list[TriangleMesh],
    part: str,
    colour: str,
    options: PhysicalOptions = PhysicalOptions(),
    shadows: bool = True,
) -> Estimate:
    """Direct light from all GL lights through one BSDF part: the sum of ``render_light_images`` (exact)."""
    width, height = scene.camera.resolution
    mean = np.zeros((height, width, 3))
    for image in render_light_images(scene, meshes, part, colour, options, shadows):
        mean += image
    return Estimate(mean, np.zeros(mean.shape))  # zero pages: resident only once written


def render_terms(
    scene: Scene,
    spp: int = 64,
    seed: int = 0,
    *,
    options: PhysicalOptions = PhysicalOptions(),
    meshes: list[TriangleMesh] | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Estimate]:
    """Every term of ``TERMS`` and the ``LADDER_ESTIMATES`` (module docstring) at ``spp`` samples per pixel."""
    check_spp(spp)
    check_seed(seed)
    meshes = scene_meshes(scene) if meshes is None else meshes
    scene = without_stand_ins(scene)  # a GL stand-in's emitter is the light here: counted once
    step = progress or (lambda _name: None)
    ambient_rgb = scene.light_model.ambient[:3]
    out: dict[str, Estimate] = {}

    step("direct light")
    # emission and each light's two lobes in white, in one trace: the terms weigh them by Ld and Ls, the total by Ld
    exact = light_lobe_images(scene, meshes, ("diffuse", "specular"), None, options, emission=True)
    width, height = scene.camera.resolution
    diffuse, specular_ls, specular_ld = (np.zeros((height, width, 3)) for _ in range(3))
    for light, lobe_d, lobe_s in zip(scene.lights, exact["diffuse"], exact["specular"]):
        diffuse += lobe_d * np.asarray(light.diffuse[:3])
        specular_ls += lobe_s * np.asarray(light.specular[:3])
        specular_ld += lobe_s * np.asarray(light.diffuse[:3])
    for name, image in (("emission", exact["emission"][0]), ("diffuse", diffuse), ("specular", specular_ls)):
        out[name] = Estimate(image, np.zeros(image.shape))  # exact; zero pages, resident only once written
    del exact
    release_cached_memory()  # the direct pass's wavefront, before the paths'

    step("paths")
    gl_lights = [(light, light.diffuse) for light in scene.lights]
    full_scene = build_scene(scene, meshes, lights=gl_lights, environment=ambient_rgb, emission=True, options=options)

    def paths(ray, s, n):
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(s, n)
        ambient, indirect, albedo, area_direct = trace_terms(full_scene, sampler, ray, options.max_depth)
        unoccluded = albedo * mi.Color3f(ambient_rgb)
        return {
            "ambient": mi.Color3f(ambient),
            "indirect": mi.Color3f(indirect),
            "rest": mi.Color3f(ambient + indirect),
            "unoccluded": mi.Color3f(unoccluded),
            "occlusion": mi.Color3f(unoccluded - ambient),
            "area_direct": mi.Color3f(area_direct),
            "beyond_first_vertex": mi.Color3f(indirect - area_direct),
        }

    traced = render_samples(scene, {"paths": paths}, spp, seed)
    out["ambient"], out["indirect"] = traced["ambient"], traced["indirect"]
    direct = out["diffuse"].mean + specular_ld  # both lobes lit by pi Ld, as the physical light has one colour
    # The GL lights' direct light is exact, so the total's error is that of ambient + indirect, sample by sample.
    out["total"] = Estimate(out["emission"].mean + direct + traced["rest"].mean, traced["rest"].stderr)
    return {**{term: out[term] for term in TERMS}, **{name: traced[name] for name in LADDER_ESTIMATES}}
