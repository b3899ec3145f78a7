"""The error ladder: from GL to physical light one change at a time, conventions apart from physics.

Each rung is an image of the whole scene (emission + ambient + direct light
[+ indirect]); the measured quantity is its mean over the pixels that see a
lit surface (not an emitter, as the headline figures; all channels), so the rungs' contributions (each rung's mean minus
the previous one's) add up exactly to physical total - GL total.  Each rung
is of one kind:

GL pipeline (what GL's own settings do)
 1. GL as configured: the kernel, clamped and shaded as the scene says;
    a. unclamped colours (physical radiance has no ceiling);
    b. per-fragment shading (the path tracer shades every pixel);
    c. local viewer (the camera is a real point);
conventions of the mapping (``bench.physical.conventions``), still GL's equation
    d. one colour per light: Ls = Ld (the physical total lights with pi Ld);
    e. no per-light ambient;
    f. energy rescale: Kd, Ks scaled so that kd + ks <= 1;
    g. ambient reflectance: a_cm = kd + ks, the albedo that reflects the
       environment;
    h. light units: each positional light's colours times u_i, the multiple
       of its GL image that best matches the same light with attenuation
       (0, 0, 1) (``light_scales``; u = 1 for directional lights and for an
       engine's law in physical units, ``in_physical_units``); this takes
       out the scale that "pi Ld at one unit" and kc, kl fix, and leaves the
       shape of the falloff to the next rung;
physics
 2. physical 1/d^2 falloff: attenuation (0, 0, 1) at the colour Ld; named for the engines' laws
    it replaces where a light has one (``falloff_step``: "glTF window -> 1/d^2");
 3. physical spot profile: Mitsuba renders GL's equation (``glexact``) with the
    physical side's spot (``glspot`` reproduces GL's profile, so this rung is
    0 unless ``PhysicalOptions.spot = 'mitsuba'``), unshadowed;
 4. cos(theta_i) and the normalised specular lobe: the physical BSDF lit by
    the lights (unshadowed) and by the unoccluded environment (whose lobe
    reflects less than ks away from normal incidence);
 5. shadows;
 5a. area light against its point stand-in (only in a scene with stand-ins,
    ``Light.stands_in_for``): the stand-ins' shadowed direct light replaced by
    the area emitters' path-traced direct light at the first vertex (their
    extent: near field, penumbrae; ``render_terms``' ``area_direct``);
 6. environment occlusion: the path-traced environment light instead of the
    unoccluded one;
 7. indirect light: the full path-traced image.

Rungs up to 3 and rung 5 are deterministic (standard error 0, judged
against float32 rounding); 4, 5a, 6 and 7 carry the Monte Carlo error of the
environment, area-light and total renders.  Each rung has its verdict: "significant" when
|contribution| > 2.576 standard errors (two-sided, alpha 0.01) plus the
rounding allowance, "within noise" otherwise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import numpy as np

from bench.compare.calibration import light_scales
from bench.compare.stats import image_mean_stderr
from bench.gl import light_images, shade_image
from bench.laws import GLAttenuation
from bench.physical import (
    SCENE_CONVENTIONS,
    Estimate,
    PhysicalOptions,
    inverse_square,
    release_cached_memory,
    render_direct_lights,
    with_light_scales,
)
from bench.results.model import Ladder, LadderStep, Measured
from bench.scene import Scene

STEPS = (
    "GL as configured",
    "unclamped colours",
    "per-fragment shading",
    "local viewer",
    "one colour per light",
    "no per-light ambient",
    "energy rescale",
    "ambient reflectance",
    "light units",
    "physical 1/d^2 falloff",
    "physical spot profile",
    "cos theta_i and the normalised specular lobe",
    "shadows",
    "environment occlusion",
    "indirect light",
)
AREA_LIGHT = "area light against its point stand-in"  # after "shadows", in a scene with stand-ins only
KINDS = (dict.fromkeys(STEPS[:4], "gl") | dict.fromkeys(STEPS[4:9], "convention")
         | dict.fromkeys((*STEPS[9:], AREA_LIGHT), "physics"))  # fmt: skip


FALLOFF = "physical 1/d^2 falloff"


def falloff_step(scene: Scene) -> str:
    """The falloff rung's name: ``FALLOFF`` for GL's laws, else the engines' laws it replaces ("glTF window ->
    1/d^2")."""
    laws = {light.falloff.LABEL: None for light in scene.lights
            if not light.is_directional and not isinstance(light.falloff, GLAttenuation)}  # fmt: skip
    return FALLOFF if not laws else f"{' + '.join(laws)} -> 1/d^2"


def steps_of(scene: Scene) -> tuple[str, ...]:
    """The rungs of ``scene``'s ladder: ``STEPS`` (the falloff rung named by ``falloff_step``), with ``AREA_LIGHT``
    after shadows where a light stands in."""
    steps = tuple(falloff_step(scene) if step == FALLOFF else step for step in STEPS)
    if not any(light.stands_in_for for light in scene.lights):
        return steps
    at = steps.index("shadows") + 1
    return (*steps[:at], AREA_LIGHT, *steps[at:])


Z_CRITICAL = 2.576  # two-sided, alpha = 0.01
ROUNDING = (1e-5, 1e-7)  # float32 allowance on a deterministic rung: relative, absolute


def unit_scales(scene: Scene, gbuffer, meshes) -> np.ndarray:
    """Per light u_i: the multiple of its GL image that best matches it with attenuation (0, 0, 1) (1: directional)."""
    as_set = light_images(scene, gbuffer, meshes=meshes)
    physical = light_images(inverse_square(scene), gbuffer, meshes=meshes)
    hit = gbuffer.hit
    scales = [
        1.0 if light.is_directional or light.falloff.in_physical_units else float(light_scales([q], p, hit).scale[0])
        for light, q, p in zip(scene.lights, as_set, physical)
    ]
    return np.asarray(scales)


def _rung_scenes(scene: Scene, gbuffer, meshes) -> tuple[list[Scene], Scene, np.ndarray]:
    """The GL scenes of the rungs up to light units, the 1/d^2 falloff scene, and the light units u_i."""

    def model(s: Scene, **changes) -> Scene:
        return dataclasses.replace(s, light_model=dataclasses.replace(s.light_model, **changes))

    scenes = [scene, model(scene, clamp=False)]
    scenes.append(model(scenes[-1], shading="fragment"))
    scenes.append(model(scenes[-1], local_viewer=True))
    for change in SCENE_CONVENTIONS.values():
        scenes.append(change(scenes[-1]))
    conventional = scenes[-1]
    units = unit_scales(conventional, gbuffer, meshes)
    scenes.append(with_light_scales(conventional, units))
    return scenes, inverse_square(conventional), units


def _rung_images(
    scene: Scene, gbuffer, meshes, physical: dict[str, Estimate], options: PhysicalOptions
) -> tuple[Iterator[np.ndarray], np.ndarray]:
    """Each rung's image, in ``STEPS`` order, one at a time (a rung's image is measured and let go: 16 of them
    would hold 0.3 kB a pixel), and the light units u_i of the light-units rung."""
    scenes, falloff_scene, units = _rung_scenes(scene, gbuffer, meshes)

    def parts(images: dict[str, np.ndarray]) -> np.ndarray:
        return images["emission"] + images["ambient"] + images["diffuse"] + images["specular"]

    def direct(s: Scene, bsdf: str, shadows: bool) -> np.ndarray:
        opts = dataclasses.replace(options, bsdf=bsdf)
        image = render_direct_lights(s, meshes, "full", "diffuse", opts, shadows=shadows).mean
        release_cached_memory()  # the render's Dr.Jit blocks, before the next rung's NumPy arrays
        return image

    def images() -> Iterator[np.ndarray]:
        previous: tuple[Scene | None, dict[str, np.ndarray]] = (None, {})  # a change that changes nothing
        for i, s in enumerate([*scenes, falloff_scene]):  # (Ls = Ld already) is a rung of 0, shaded once
            shaded = previous[1] if s == previous[0] else shade_image(s, gbuffer, meshes=meshes)
            previous = (s, shaded)
            yield shaded["total"] if i == 0 else parts(shaded)
        gl_falloff = previous[1]
        flat = gl_falloff["emission"]  # GL's emission: the physical side's emitters seen directly
        # The conventions change GL's materials only as the mapping does (the energy rescale): the physical BSDFs
        # of the conventional scene are the scene's own, so render_terms' unoccluded environment is this rung's.
        unoccluded = physical["unoccluded"]
        yield flat + gl_falloff["ambient"] + direct(falloff_scene, "glexact", False)  # spot profile
        yield flat + unoccluded.mean + direct(falloff_scene, "modphong", False)  # the lobe
        shadowed = flat + unoccluded.mean + direct(falloff_scene, "modphong", True)
        yield shadowed  # shadows
        if any(light.stands_in_for for light in scene.lights):  # the stand-ins' light becomes the emitters'
            stand_ins = dataclasses.replace(falloff_scene, lights=[x for x in falloff_scene.lights if x.stands_in_for])
            shadowed = shadowed - direct(stand_ins, "modphong", True) + physical["area_direct"].mean
            yield shadowed
        yield shadowed - unoccluded.mean + physical["ambient"].mean  # environment occlusion
        yield physical["total"].mean  # indirect light

    return images(), units


def _mean_stderr(est: Estimate, hit: np.ndarray) -> float:
    """The standard error of an estimate's mean over ``hit`` (all channels; ``image_mean_stderr``)."""
    return image_mean_stderr(est.stderr[hit])


def _rung_errors(physical: dict[str, Estimate], hit: np.ndarray, area_light: bool) -> dict[str, float]:
    """Each rung's standard error: 0 for the deterministic ones, the traced part's for the Monte Carlo ones."""
    errors = dict.fromkeys((*STEPS, AREA_LIGHT), 0.0)
    errors["cos theta_i and the normalised specular lobe"] = _mean_stderr(physical["unoccluded"], hit)
    # ambient - unoccluded is the blocked environment light, sample by sample: its error is exact
    errors["environment occlusion"] = _mean_stderr(physical["occlusion"], hit)
    # total - (emission + ambient + exact direct light) is the traced indirect light, sample by sample; with the
    # area-light rung, its area emitters' direct light is that rung's and the rest is this one's
    errors["indirect light"] = _mean_stderr(physical["beyond_first_vertex" if area_light else "indirect"], hit)
    errors[AREA_LIGHT] = _mean_stderr(physical["area_direct"], hit)
    return errors


def _step(name: str, value: float, previous: float, se: float, physical_mean: float, rmse: float | None) -> LadderStep:
    """One rung: its contribution value - previous, judged against ``se`` and float32 rounding."""
    contribution = value - previous
    allowance = ROUNDING[0] * max(abs(value), abs(previous)) + ROUNDING[1]
    return LadderStep(
        name=name,
        kind=KINDS.get(name, "physics"),  # a law's falloff rung (falloff_step) is physics
        value=value,
        contribution=contribution,
        stderr=se,
        z=contribution / se if se > 0 else None,
        verdict="significant" if abs(contribution) > Z_CRITICAL * se + allowance else "within noise",
        percent_of_physical=100.0 * contribution / physical_mean if physical_mean else None,
        rmse_to_physical=rmse,
    )


def error_ladder(
    scene: Scene,
    gbuffer,
    meshes,
    physical: dict[str, Estimate],
    options: PhysicalOptions | None = None,
    mask: np.ndarray | None = None,
) -> Ladder:
    """The ladder's rungs for ``scene``: names, kinds, image means, contributions, errors and verdicts.

    ``physical`` is ``render_terms``' output: its terms and, from the same
    paths, the unoccluded environment (rung 4) and its occlusion (rung 6).
    The means are over ``mask`` (default: the pixels that see a surface; the
    pipeline passes those that see a lit surface, as its headline figures).
    """
    hit = gbuffer.hit if mask is None else mask
    rungs, units = _rung_images(scene, gbuffer, meshes, physical, options or PhysicalOptions())
    total = physical["total"].mean  # the last rung
    n = max(int(hit.sum()) * 3, 1)

    def mean(img: np.ndarray) -> float:
        return float(img[hit].sum() / n)

    names = steps_of(scene)
    errors = _rung_errors(physical, hit, AREA_LIGHT in names)
    physical_mean = mean(total)
    steps: list[LadderStep] = []
    values: list[float] = []
    for name, img in zip(names, rungs, strict=True):
        values.append(mean(img))
        rmse = float(np.sqrt(np.mean((img[hit] - total[hit]) ** 2))) if hit.any() else None
        steps.append(
            _step(name, values[-1], values[-2] if steps else values[-1], errors.get(name, 0.0), physical_mean, rmse)
        )
    return Ladder(
        metric="mean radiance over the pixels that see a lit surface (not an emitter; all channels); contributions: "
        "rung - previous",
        steps=steps,
        total_difference=Measured(value=physical_mean - values[0], stderr=_mean_stderr(physical["total"], hit)),
        light_units=[float(u) for u in units],
    )
