"""One scene through a user's fragment shader under Mesa, against the kernel's per-fragment image of the scene.

The kernel's image is GL's equation per fragment (``shade_image(..., shading=
"fragment")``) with the scene's light model and specular choice; the shader's is
what Mesa's framebuffer holds after ``bench.opengl.mesa_render.render_scene``.  They
are compared on the interior pixels (``interior_pixels``) with the tolerance of
``bench.opengl.pixel_check.image_tolerance``, the one the testbench's own GLSL meets
on every default scene (``tests/test_mesa_images.py``), by the pixel check of
``bench.opengl.pixel_check``.  Optionally the path-traced total
(``bench.physical.render_terms``) is set beside them, its mean over the
interior with the standard error of ``bench.compare.stats.image_mean_stderr``.
With ``precision`` "highp" or "mediump" the tolerance is that precision's and
the verdict adds the bias test (``bench.compare.precision``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from bench.base.messages import BadInput, shown_path
from bench.base.terms import Estimate
from bench.compare.precision import Verdict, judge
from bench.compare.stats import image_mean_stderr
from bench.gl import render_gbuffer, shade_image
from bench.opengl.mesa import mesa_info
from bench.opengl.mesa_render import interior_pixels, render_scene
from bench.opengl.pixel_check import (
    ATOL,
    INTERPOLATION_SHIFT,
    RTOL,
    PixelCheck,
    Verdicted,
    finite,
    image_tolerance,
    power_exponent,
)
from bench.opengl.program import Program
from bench.opengl.program_render import render_program
from bench.scene import Scene
from bench.scene.mitsuba import scene_meshes

TOLERANCE = (
    f"per pixel and channel: {ATOL:g} + {RTOL:g} |kernel| + {INTERPOLATION_SHIFT:g} x (|d/dx| + |d/dy|) of the "
    "kernel's image (float32 evaluation of the same equation, and GL's interpolation against the rays' "
    "barycentrics as a shift of the sample point), on interior pixels"
)


def tolerance_text(checks: Sequence[ShaderCheck]) -> str:
    """The tolerance as the report states it: ``TOLERANCE``, or at highp / mediump that precision's bound."""
    precision = next((c.verdict.precision for c in checks if c.verdict is not None), "float32")
    if precision == "float32":
        return TOLERANCE
    return (
        f"{precision}: per pixel and channel, bench.opengl.pixel_check.tolerance's bound for that arithmetic (GLSL ES "
        "3.00's operation precisions through GL's equation with the scene's largest power exponent, and vertices "
        "snapped to a 1/16-pixel grid: 1/32 x (|d/dx| + |d/dy|)), on interior pixels, and no bias in the mean "
        "signed difference"
    )


@dataclass(frozen=True)
class ShaderCheck(Verdicted):
    """A scene's images and the numbers of the comparison (``numbers``; with no interior pixel its figures are
    None, ``bench.opengl.pixel_check``)."""

    stem: str
    scene: Scene
    shader: np.ndarray  # (H, W, 3) float32: what the fragment shader wrote (0 where nothing is drawn)
    kernel: np.ndarray  # (H, W, 3) float32: the kernel's per-fragment image
    interior: np.ndarray  # (H, W) bool: the pixels compared
    tolerance: np.ndarray  # (H, W, 3): per pixel and channel, 0 outside the interior
    visible: int  # pixels whose ray hits a surface
    physical: Estimate | None = None  # the path-traced total, when asked for
    physical_spp: int = 0
    bindings: dict[str, Any] | None = None  # a program's uniforms as set (uniform -> value), or None
    verdict: Verdict | None = None  # at the check's precision; None: float32 without the bias test

    @cached_property
    def pixels(self) -> PixelCheck:
        """The pixel check of the shader's image against the kernel's on the interior."""
        return PixelCheck.against_tolerance(self.shader, self.kernel, self.interior, self.tolerance)

    def numbers(self) -> dict[str, Any]:
        """The comparison's figures, JSON-ready (None for a figure that is not a finite number)."""
        f = self.pixels.figures({"shader": self.shader, "kernel": self.kernel, "tolerance": self.tolerance}).as_dict()
        result: dict[str, Any] = {
            "scene": self.scene.name,
            "resolution": list(self.scene.camera.resolution),
            "specular": self.scene.light_model.specular,
            "visible_pixels": self.visible,
            "interior_pixels": f.pop("compared_pixels"),
            **{k: f[k] for k in ("max_abs_difference", "rmse", "within_tolerance", "pixels_outside")},
            **{k: f[k] for k in ("non_finite_pixels", "mean_signed_difference", "worst_pixels")},
            "passed": self.passed,
            **(self.verdict.as_dict() if self.verdict is not None else {}),
        }
        if self.bindings is not None:
            result["bindings"] = self.bindings
        if self.physical is not None:
            result["physical"] = physical_numbers(self)
        return result


def physical_numbers(check: ShaderCheck) -> dict[str, Any]:
    """Shader and kernel against the path-traced total on the same interior pixels: bias and RMSE; the total's
    mean there with its standard error (``image_mean_stderr``: a pixel's channels share their light paths)."""
    assert check.physical is not None
    mean, stderr = check.physical.mean.astype(np.float64), check.physical.stderr
    m = check.interior
    out: dict[str, Any] = {"spp": check.physical_spp}
    reference = float(mean[m].mean()) if m.any() else 0.0
    for name, image in (("shader", check.shader), ("kernel", check.kernel)):
        d = image.astype(np.float64)[m] - mean[m]
        out[name] = {
            "rmse": finite(float(np.sqrt(np.mean(d**2)))) if m.any() else None,
            "bias_percent": finite(100.0 * float(d.mean()) / reference) if m.any() and reference > 0 else None,
        }
    out["physical_mean"] = reference
    out["physical_mean_stderr"] = image_mean_stderr(stderr[m])
    return out


def check_scene(
    scene: Scene, stem: str, shader: str | Program, *, physical_spp: int = 0, seed: int = 0, precision: str = "float32"
) -> ShaderCheck:
    """Render ``scene`` through ``shader`` under Mesa, a fragment shader's source (with the testbench's vertex
    shader) or a program with its bindings (``bench.opengl.program``), and the kernel, and compare; ShaderError or
    ProgramError if it fails to compile or link.  ``physical_spp`` > 0 also path-traces the scene's total at
    that many samples per pixel; ``precision``: the module docstring."""
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    kernel = shade_image(scene, gb, meshes=meshes, shading="fragment")["total"]
    resolved = None
    if isinstance(shader, Program):
        image, resolved = render_program(scene, shader, meshes=meshes)
    else:
        image = render_scene(scene, shader, meshes=meshes)
    interior = interior_pixels(image, gb)
    exponent = power_exponent(scene)

    def check_at(p: str) -> PixelCheck:
        return PixelCheck.against_tolerance(image.rgb, kernel, interior, image_tolerance(kernel, interior, p, exponent))

    floor = float(np.mean(image_tolerance(kernel, interior)[interior])) if interior.any() else 0.0
    verdict = judge(check_at, precision, image.rgb - kernel.astype(np.float64), interior, floor)
    physical = None
    if physical_spp:
        from bench.physical import render_terms

        physical = render_terms(scene, physical_spp, seed, meshes=meshes)["total"]
    return ShaderCheck(
        stem=stem,
        scene=scene,
        shader=np.ascontiguousarray(image.rgb),
        kernel=kernel,
        interior=interior,
        tolerance=image_tolerance(kernel, interior, precision, exponent),
        visible=int(gb.hit.sum()),
        physical=physical,
        physical_spp=physical_spp,
        bindings=resolved,
        verdict=verdict,
    )


def check_light_counts(paths: list[Path], scenes: list[Scene]) -> None:
    """BadInput naming the first scene with more lights than Mesa's GL_MAX_LIGHTS: the shader runs under Mesa."""
    most = mesa_info()["GL_MAX_LIGHTS"]
    for path, scene in zip(paths, scenes):
        if len(scene.lights) > most:
            raise BadInput(
                f"{shown_path(path)}: lights: {len(scene.lights)} lights, but Mesa's GL has {most} (GL_MAX_LIGHTS), "
                f"and the shader runs under Mesa: check it on scenes of at most {most} lights"
            )


def program_listing(program: Program) -> str:
    """A program's two sources, each under its file name, for the report."""
    return f"// {program.vertex_path}\n{program.vertex}\n// {program.fragment_path}\n{program.fragment}"
