"""A scene computed: G-buffer -> GL terms | physical terms -> comparison -> the scene's numbers and images.

``run_scene`` is what ``run-bench`` does per scene: it returns the numbers
(the scene's typed entry of ``results.json``), the images for the report and
the EXR layers; ``start_run`` is how every run of a scene begins.
``bench.run.outputs`` writes a run's files and its stored references.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from bench.analysis.calibrated import calibrate
from bench.analysis.dominant import what_dominates
from bench.analysis.equivalence import check_equivalence
from bench.analysis.ladder import error_ladder
from bench.base.limits import MAX_SPP, check_seed, check_spp
from bench.base.terms import Estimate
from bench.compare import TERM_PAIRS, compare_term, compare_terms, flip_metrics, reference_terms
from bench.compare.falloff import analyse_light, measured_falloff
from bench.gl import GBuffer, emitter_pixels, light_images, render_gbuffer, shade_image
from bench.io.exr import exr_layers
from bench.io.references import rounding_allowance
from bench.opengl.opengl_check import check_against_mesa
from bench.physical import PhysicalOptions, mapping_notes, release_cached_memory, render_light_images
from bench.physical.adaptive import median_relative_stderr, render_terms_to_target
from bench.results.model import Calibration as CalibrationResult
from bench.results.model import (
    EmitterPixels,
    FalloffAnalysis,
    Ladder,
    PhysicalOptionsResult,
    SceneParameters,
    SceneResult,
    TermMetrics,
)
from bench.scene import Scene, scene_hash, to_plain
from bench.scene.mitsuba import scene_meshes
from bench.scene.ranges import check_ranges


@dataclass(frozen=True)
class SceneRun:
    """Everything one scene produced."""

    stem: str
    scene: Scene
    result: SceneResult  # this scene's entry of results.json
    images: dict[str, np.ndarray]  # report images: gl.<term>, phys.<term>[.stderr], signed.<term>, flip.total
    gl: dict[str, np.ndarray]
    physical: dict[str, Estimate]
    allowance: dict[str, np.ndarray] | None = None  # rounding_allowance, when asked for


NO_SURFACE = "the camera sees no surface: no pixel centre's ray hits a shape, so there is nothing to compare"
ONLY_EMITTERS = "the camera sees only emitters: no pixel sees a lit surface, so there is no lighting to compare"


class RunStart(NamedTuple):
    """What every run of a scene begins with (``start_run``)."""

    options: PhysicalOptions
    step: Callable[[str], None]
    meshes: list
    gbuffer: GBuffer


def start_run(
    scene: Scene, spp: int, seed: int, options: PhysicalOptions | None = None,
    progress: Callable[[str], None] | None = None,
) -> RunStart:  # fmt: skip
    """The start of every run of a scene (``run_scene``, ``run-bench fit``): spp and seed checked, the scene's
    float32 ranges (what a file is held to, a scene built in code is too), the options, the meshes and the G-buffer."""
    check_seed(seed)
    check_spp(spp)
    check_ranges(scene)
    options = options or PhysicalOptions()
    step = progress or (lambda _what: None)
    meshes = scene_meshes(scene)
    step("G-buffer")
    return RunStart(options, step, meshes, render_gbuffer(scene, meshes))


def run_scene(
    scene: Scene,
    stem: str,
    *,
    spp: int = 64,
    seed: int = 0,
    options: PhysicalOptions | None = None,
    progress: Callable[[str], None] | None = None,
    allowance: bool = False,
    target_error: float | None = None,
    time_budget: float | None = None,
    max_spp: int = MAX_SPP,
) -> SceneRun:
    """Render both sides of ``scene``, check the mapping, compare term by term, analyse falloff and the ladder.

    With ``target_error`` or ``time_budget`` (seconds) the physical side adds
    samples to ``spp`` until the total's median relative standard error
    reaches the target or the budget is spent, up to ``max_spp``
    (``render_terms_to_target``); ``result.spp`` is the spp reached.

    When the equivalence self-check fails the comparison is meaningless: the
    metrics, falloff and ladder are withheld (``result.withheld`` says why).
    So they are when the camera sees no surface (``NO_SURFACE``): the renders
    are black, the self-check has nothing to check and passes vacuously.
    ``allowance`` also computes ``rounding_allowance`` (for reference comparisons).
    """
    started = time.perf_counter()
    options, step, meshes, gb = start_run(scene, spp, seed, options, progress)
    step("GL terms")
    gl = shade_image(scene, gb, meshes=meshes)
    step("real OpenGL")
    opengl, mesa_image = check_against_mesa(scene, meshes, gb, gl["total"])
    step("physical terms")
    physical, spp = render_terms_to_target(scene, gb.hit, spp=spp, seed=seed, target_error=target_error,
                                           time_budget=time_budget, max_spp=max_spp, options=options, meshes=meshes,
                                           progress=lambda t: step(f"physical {t}"))  # fmt: skip
    release_cached_memory()  # the path wavefront's blocks, before the self-check's renders
    step("equivalence check")
    equivalence = check_equivalence(scene, seed=seed, meshes=meshes, gbuffer=gb)  # vacuous if nothing is seen
    sees_surface = bool(gb.hit.any())
    release_cached_memory()  # before the comparison's arrays

    images: dict[str, np.ndarray] = {}  # the comparison's; the layers come first, made last (0.3 kB a pixel)
    rounding = rounding_allowance(scene, meshes, gb, physical, gl) if allowance else None
    metrics, calibration, falloff, ladder, summary, withheld = None, None, [], None, None, None
    emitters = emitter_pixels(scene, gb)
    lit = gb.hit & ~emitters
    emitter_entry = None
    if not sees_surface:
        withheld = NO_SURFACE
    elif not lit.any():
        withheld = ONLY_EMITTERS
    elif equivalence.passed:
        metrics, calibration, falloff, ladder, summary = compare_scene(scene, gb, meshes, gl, physical, seed, options,
                                                                       images, step, lit)  # fmt: skip
        emitter_entry = compare_emitters(gl, physical, emitters, seed)
    else:
        withheld = "the equivalence self-check failed: " + equivalence.summary()
    layers = exr_layers(gl, physical)
    if mesa_image is not None:
        layers["opengl.mesa"] = mesa_image  # the report's real-OpenGL section
    images = layers | images

    result = SceneResult(
        stem=stem,
        name=scene.name,
        description=scene.description,
        file=str(scene.path) if scene.path else None,
        scene_hash=scene_hash(scene),
        resolution=scene.camera.resolution,
        spp=spp,
        seed=seed,
        physical_total_relative_stderr=median_relative_stderr(physical["total"], gb.hit),
        physical_options=PhysicalOptionsResult(spot=options.spot, bsdf=options.bsdf, max_depth=options.max_depth),
        parameters=SceneParameters(camera=scene.camera, light_model=scene.light_model,
                                   lights=[to_plain(light) for light in scene.lights], shapes=list(scene.shapes)),
        mapping_notes=mapping_notes(scene, options),
        opengl=opengl,
        equivalence=equivalence,
        metrics=metrics,
        emitter_pixels=emitter_entry,
        falloff=falloff,
        ladder=ladder,
        calibration=calibration,
        summary=summary,
        withheld=withheld,
        seconds=time.perf_counter() - started,
    )  # fmt: skip
    return SceneRun(stem, scene, result, images, gl, physical, rounding)


def compare_scene(
    scene: Scene,
    gb,
    meshes,
    gl: dict[str, np.ndarray],
    physical: dict[str, Estimate],
    seed: int,
    options: PhysicalOptions,
    images: dict[str, np.ndarray],
    step: Callable[[str], None],
    lit: np.ndarray,
) -> tuple[dict[str, TermMetrics], CalibrationResult, list[FalloffAnalysis], Ladder, str]:
    """The comparison of a scene that passed the self-check: the per-term metrics, the calibrated figures, the
    falloff, the ladder and what dominates; the report's signed, FLIP and calibrated images go into ``images``.

    Every figure is over ``lit``, the pixels that see a lit surface (not an emitter: ``compare_emitters``).
    """
    step("calibration")
    calibrated = calibrate(scene, gb, meshes, physical, lit)
    step("comparison")
    comparison, calibrated_comparison = {}, {}
    for term in TERM_PAIRS:  # a term's replicas at a time, shared by both comparisons (16 x 24 bytes a pixel)
        references = reference_terms(physical, lit, seed, terms=(term,))
        # the total's FLIP of both GL images in one evaluation: the reference's layers computed once
        flips = flip_metrics([gl[term], calibrated.gl[term]], references[term]) if term == "total" else [None] * 2
        comparison |= compare_terms(gl, physical, lit, seed, references=references, flipped=flips[0])
        calibrated_comparison |= compare_terms(calibrated.gl, physical, lit, seed, references=references,
                                               flipped=flips[1])  # fmt: skip
        del references
        release_cached_memory()  # CIEDE2000's and FLIP's Dr.Jit arrays, before the next term's
    for t, c in comparison.items():
        images[f"signed.{t}"] = c.signed
    images["flip.total"] = comparison["total"].flip
    images["gl.calibrated"] = calibrated.gl["total"]  # the report's "calibrated" panel: against the physical total
    images["phys.calibrated"] = physical["total"].mean
    images["signed.calibrated"] = calibrated_comparison["total"].signed
    metrics = {t: c.result for t, c in comparison.items()}
    calibration = calibrated.result({t: c.result for t, c in calibrated_comparison.items()})
    step("falloff")
    falloff = falloff_analyses(scene, gb, meshes, options)
    release_cached_memory()
    step("error ladder")
    ladder = error_ladder(scene, gb, meshes, physical, options, lit)
    summary = what_dominates(
        scene,
        metrics["total"].bias_percent.value,
        calibration.metrics["total"].bias_percent.value,
        ladder,
        [float(g) for g, used in zip(calibrated.scales, calibrated.used) if used],
        calibrated.ambient_scale if max(scene.light_model.ambient[:3]) > 0 else None,
        calibration.metrics["total"].rmse.value,
    )
    return metrics, calibration, falloff, ladder, summary


def compare_emitters(
    gl: dict[str, np.ndarray], physical: dict[str, Estimate], emitters: np.ndarray, seed: int
) -> EmitterPixels | None:
    """GL's total against the physical total over the pixels that see an emitter (None where none is seen)."""
    if not emitters.any():
        return None
    metrics = compare_term(gl["total"], physical["total"], emitters, seed, flip=False).result
    return EmitterPixels(pixels=int(emitters.sum()), metrics=metrics)


def falloff_analyses(scene: Scene, gb, meshes, options: PhysicalOptions) -> list[FalloffAnalysis]:
    """``analyse_light`` for each positional light that lights something, with its exponent measured on renders.

    The exponent is fitted to the light's own diffuse images (GL's per
    fragment and unclamped; the path tracer's, shadowed) over the pixels it
    lights, one constant per material and side (``measured_falloff``).
    """
    hit = gb.hit
    front = gb.front_facing[hit]
    normal = np.where(front[:, None], gb.normal[hit], -gb.normal[hit])  # the side the camera sees
    group = gb.shape_index[hit] * 2 + (~front)
    analyses = [(i, analyse_light(light, i, gb.position[hit], normal)) for i, light in enumerate(scene.lights)]
    analyses = [(i, a) for i, a in analyses if a is not None]
    if not analyses:
        return []
    model = dataclasses.replace(scene.light_model, clamp=False, shading="fragment")
    gl_scene = dataclasses.replace(scene, light_model=model)
    gl_images = light_images(gl_scene, gb, meshes=meshes, terms=("diffuse",))
    physical_images = render_light_images(scene, meshes, "diffuse", "diffuse", options)
    out = []
    for i, analysis in analyses:
        light = scene.lights[i]
        measured = measured_falloff(light, gb.position[hit], normal, group, gl_images[i][hit], physical_images[i][hit])
        note = None
        if measured is None:
            black = not np.any(physical_images[i][hit] > 0)
            note = (
                "its diffuse image is black (no colour in common with the material)"
                if black
                else ("fewer lit pixels at different distances than the fit needs")
            )
        out.append(analysis.model_copy(update={"measured": measured, "measured_note": note}))
    return out
