"""One scene through the whole testbench: G-buffer -> GL terms | physical terms -> comparison.

``run_scene`` is what ``run-bench`` does per scene; it returns the numbers
(a JSON-ready dict for ``results.json``), the images for the report, and
the EXR layers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bench.compare import compare_terms
from bench.falloff import analyse_light, measured_exponent
from bench.gbuffer import GBuffer, render_gbuffer, rounding_variants, scene_meshes
from bench.gl import TERMS as GL_TERMS
from bench.gl import shade_image
from bench.ladder import error_ladder
from bench.physical import TERMS as PHYSICAL_TERMS
from bench.physical import Estimate, PhysicalOptions, check_equivalence, mapping_notes, render_terms
from bench.render import scene_hash
from bench.scene import Scene, to_plain


@dataclass(frozen=True)
class SceneRun:
    """Everything one scene produced."""

    stem: str
    scene: Scene
    result: dict  # this scene's entry of results.json
    images: dict[str, np.ndarray]  # report images: gl.<term>, phys.<term>[.stderr], signed.<term>, flip.total
    gl: dict[str, np.ndarray]
    physical: dict[str, Estimate]
    allowance: dict[str, np.ndarray] | None = None  # rounding_allowance, when asked for


def scene_parameters(scene: Scene) -> dict:
    """The scene as plain JSON (what the report shows as its parameters)."""
    return {key: to_plain(getattr(scene, key)) for key in ("camera", "light_model", "lights", "shapes")}


def exr_layers(gl: dict[str, np.ndarray], physical: dict[str, Estimate]) -> dict[str, np.ndarray]:
    """The layers of a scene's EXR: GL terms, physical terms and their standard errors."""
    layers = {f"gl.{t}": gl[t] for t in GL_TERMS}
    for t in PHYSICAL_TERMS:
        layers[f"phys.{t}"] = physical[t].mean.astype(np.float32)
        layers[f"phys.{t}.stderr"] = physical[t].stderr.astype(np.float32)
    return layers


def rounding_allowance(scene: Scene, meshes: list, gb: GBuffer, physical: dict[str, Estimate]) -> dict[str, np.ndarray]:
    """Per deterministic EXR layer, how far another CPU's render may differ through float32 hit points alone.

    The GL terms are shaded again on ``rounding_variants`` of the G-buffer (hits
    moved by the float32 intersection error bound); a pixel's allowance is the
    largest change.  The physical emission, diffuse and specular passes are
    Mitsuba's own renders of the same hits: they take the relative change of
    GL's shadowed terms (shadow edges move with the hit) times their value.
    Pixels whose hit may move onto another shape or the background get an
    infinite allowance: their value is not comparable between CPUs.
    """
    variants, off = rounding_variants(gb, meshes)
    base = shade_image(scene, gb, meshes=meshes)
    base_shadowed = shade_image(scene, gb, meshes=meshes, shadows=True)
    change = {t: np.zeros(base[t].shape) for t in GL_TERMS}
    change_shadowed = {t: np.zeros(base[t].shape) for t in GL_TERMS}
    for v in variants:
        moved, moved_shadowed = shade_image(scene, v, meshes=meshes), shade_image(scene, v, meshes=meshes, shadows=True)
        for t in GL_TERMS:
            change[t] = np.maximum(change[t], np.abs(moved[t].astype(np.float64) - base[t]))
            change_shadowed[t] = np.maximum(change_shadowed[t], np.abs(moved_shadowed[t] - base_shadowed[t]))
    allowance = {f"gl.{t}": change[t] for t in GL_TERMS}
    for t in ("emission", "diffuse", "specular"):
        relative = change_shadowed[t] / np.maximum(np.abs(base_shadowed[t]), 1e-6)
        allowance[f"phys.{t}"] = relative * np.abs(physical[t].mean)
    for a in allowance.values():
        a[off] = np.inf
    return allowance


def measured_falloff(light, gb, gl_diffuse: np.ndarray, phys_diffuse: np.ndarray) -> dict | None:
    """Falloff exponents fitted to the rendered diffuse images (log-log, cosine from the G-buffer divided out)."""
    hit = gb.hit
    l_dir, d = light.towards(gb.position[hit])
    cos = np.einsum("nk,nk->n", gb.normal[hit], l_dir)
    try:
        p_phys, se_phys = measured_exponent(phys_diffuse[hit].mean(axis=1), d, cos)
        p_gl, se_gl = measured_exponent(gl_diffuse[hit].mean(axis=1), d, cos)
    except ValueError:
        return None
    return {"physical_exponent": p_phys, "physical_stderr": se_phys, "gl_exponent": p_gl, "gl_stderr": se_gl}


def run_scene(
    scene: Scene,
    stem: str,
    *,
    spp: int = 64,
    seed: int = 0,
    options: PhysicalOptions | None = None,
    progress: Callable[[str], None] | None = None,
    allowance: bool = False,
) -> SceneRun:
    """Render both sides of ``scene``, check the mapping, compare term by term, analyse falloff and the ladder.

    When the equivalence self-check fails the comparison is meaningless: the
    metrics, falloff and ladder are withheld (``result['withheld']`` says why).
    ``allowance`` also computes ``rounding_allowance`` (for reference comparisons).
    """
    options = options or PhysicalOptions()
    step = progress or (lambda _what: None)
    meshes = scene_meshes(scene)
    step("G-buffer")
    gb = render_gbuffer(scene, meshes)
    step("GL terms")
    gl = shade_image(scene, gb, meshes=meshes)
    step("physical terms")
    physical = render_terms(scene, spp, seed, options=options, meshes=meshes, progress=lambda t: step(f"physical {t}"))
    step("equivalence check")
    equivalence = check_equivalence(scene, seed=seed, meshes=meshes, gbuffer=gb)

    result = {
        "stem": stem,
        "name": scene.name,
        "description": scene.description,
        "file": str(scene.path) if scene.path else None,
        "scene_hash": scene_hash(scene),
        "resolution": list(scene.camera.resolution),
        "spp": spp,
        "seed": seed,
        "physical_options": dataclasses.asdict(options),
        "parameters": scene_parameters(scene),
        "mapping_notes": mapping_notes(scene),
        "equivalence": {"passed": equivalence.passed, "checks": [dataclasses.asdict(c) for c in equivalence.checks]},
        "metrics": None,
        "falloff": [],
        "ladder": None,
        "withheld": None,
    }
    images = exr_layers(gl, physical)
    rounding = rounding_allowance(scene, meshes, gb, physical) if allowance else None
    if not equivalence.passed:
        result["withheld"] = "the equivalence self-check failed: " + equivalence.summary()
        return SceneRun(stem, scene, result, images, gl, physical, rounding)

    step("comparison")
    comparison = compare_terms(gl, physical, gb.hit, seed)
    result["metrics"] = {t: {**c.metrics, "significance": c.significance} for t, c in comparison.items()}
    for t, c in comparison.items():
        images[f"signed.{t}"] = c.signed
    images["flip.total"] = comparison["total"].flip
    step("falloff")
    hit = gb.hit
    for i, light in enumerate(scene.lights):
        analysis = analyse_light(light, i, gb.position[hit], gb.normal[hit])
        if analysis is not None:
            if len(scene.lights) == 1:  # the diffuse images are this light's alone: measure the falloff too
                analysis["measured"] = measured_falloff(light, gb, gl["diffuse"], physical["diffuse"].mean)
            result["falloff"].append(analysis)
    step("error ladder")
    result["ladder"] = error_ladder(scene, gb, meshes, physical, options)
    return SceneRun(stem, scene, result, images, gl, physical, rounding)
