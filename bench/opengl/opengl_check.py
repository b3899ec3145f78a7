"""The kernel's image of a scene against real OpenGL's (Mesa), as the scene is configured.

``check_against_mesa`` renders the scene with Mesa the way its light model
says: per vertex with GL's fixed-function pipeline (Gouraud), per fragment
with the testbench's GLSL 1.20 implementation of GL 2.1's equation
(``bench.gl.glsl``); a scene whose lights have laws other than GL's, which
fixed function cannot hold, through the testbench's shaders with the laws
(``law_shaders``), per vertex or per fragment.  It compares it with the kernel's total on the interior
pixels (``bench.opengl.mesa_render.interior_pixels``) with the tolerance of
``image_tolerance`` (float32 evaluation and interpolation, derived there), by
the pixel check of ``bench.opengl.pixel_check``; with no interior pixel its
figures are None (nothing compared), and so is ``passed``.  Per-vertex
reflect-Phong has no OpenGL counterpart (fixed function knows only the half
vector) and is reported as not compared, as is a machine without OSMesa and a
scene with more lights than Mesa's GL_MAX_LIGHTS (8; the kernel takes up to
64).
"""

from __future__ import annotations

import numpy as np

from bench.gl.gbuffer import GBuffer
from bench.gl.glsl import FRAGMENT_SHADER, has_own_laws, law_shaders
from bench.opengl.mesa import mesa_available, mesa_info
from bench.opengl.mesa_render import interior_pixels, render_scene
from bench.opengl.pixel_check import PixelCheck, image_tolerance
from bench.scene.geometry import TriangleMesh
from bench.scene.model import Scene


def check_against_mesa(
    scene: Scene, meshes: list[TriangleMesh], gbuffer: GBuffer, kernel_total: np.ndarray
) -> tuple[dict, np.ndarray | None]:
    """(summary, Mesa's (H, W, 3) image or None): how the kernel's total compares with OpenGL's render."""
    model = scene.light_model
    own_laws = has_own_laws(scene.lights)
    if own_laws:
        how = f"GLSL 1.20 GL 2.1 shader with the lights' laws, per {model.shading}"
    elif model.shading == "vertex":
        how = "fixed-function pipeline, per vertex"
    else:
        how = "GLSL 1.20 GL 2.1 shader, per fragment"
    summary = {"renderer": how, "compared": False, "reason": None, "interior_pixels": 0, "within_tolerance": None,
               "max_abs_difference": None, "passed": None}  # fmt: skip
    if model.shading == "vertex" and model.specular != "blinn" and not own_laws:
        summary["reason"] = "OpenGL's fixed-function pipeline has no per-vertex reflect-Phong"
        return summary, None
    if not mesa_available():
        summary["reason"] = "Mesa (OSMesa) is not available on this machine"
        return summary, None
    if len(scene.lights) > (most := mesa_info()["GL_MAX_LIGHTS"]):  # the kernel has up to MAX_LIGHTS_LIMIT
        summary["reason"] = f"{len(scene.lights)} lights, Mesa's GL has {most}"
        return summary, None
    if own_laws:  # fixed function holds GL's laws alone: the testbench's shaders carry the others
        vertex, fragment = law_shaders(scene.lights, model.shading)
        image = render_scene(scene, fragment, meshes=meshes, vertex_source=vertex)
    else:
        image = render_scene(scene, FRAGMENT_SHADER if model.shading == "fragment" else None, meshes=meshes)
    interior = interior_pixels(image, gbuffer)
    want = np.asarray(kernel_total, dtype=np.float64)
    figures = PixelCheck.against_tolerance(image.rgb, want, interior, image_tolerance(want, interior)).figures({})
    summary.update(
        compared=True,
        interior_pixels=figures.compared_pixels,
        within_tolerance=figures.within_tolerance,
        max_abs_difference=figures.max_abs_difference,
        passed=figures.passed if figures.compared_pixels else None,
    )
    return summary, image.rgb.astype(np.float32)
