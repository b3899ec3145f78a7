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
from bench.compare.falloff import analyse_light, measured_exponent
from bench.equivalence import check_equivalence
from bench.gl import GBuffer, render_gbuffer, shade_image
from bench.io.exr import exr_layers
from bench.io.references import rounding_allowance
from bench.ladder import error_ladder
from bench.physical import PhysicalOptions, mapping_notes, render_terms
from bench.scene import Scene, scene_hash, to_plain
from bench.scene.mitsuba import scene_meshes
from bench.terms import Estimate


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


def measured_falloff(light, gb: GBuffer, gl_diffuse: np.ndarray, phys_diffuse: np.ndarray) -> dict | None:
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
