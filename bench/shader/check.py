"""One scene through a user's fragment shader under Mesa, against the kernel's per-fragment image of the scene.

The kernel's image is GL's equation per fragment (``shade_image(..., shading=
"fragment")``) with the scene's light model and specular choice; the shader's is
what Mesa's framebuffer holds after ``bench.gl.mesa_render.render_scene``.  They
are compared on the interior pixels (``interior_pixels``) with the tolerance of
``bench.gl.mesa_render.image_tolerance``, the one the testbench's own GLSL meets
on every default scene (``tests/test_mesa_images.py``).  Optionally the
path-traced total (``bench.physical.render_terms``) is set beside them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.gl import render_gbuffer, shade_image
from bench.gl.mesa_render import ATOL, INTERPOLATION_SHIFT, RTOL, interior_pixels, render_scene
from bench.gl.mesa_render import image_tolerance as _image_tolerance
from bench.scene import Scene
from bench.scene.mitsuba import scene_meshes
from bench.terms import Estimate

TOLERANCE = (
    f"per pixel and channel: {ATOL:g} + {RTOL:g} |kernel| + {INTERPOLATION_SHIFT:g} x (|d/dx| + |d/dy|) of the "
    "kernel's image (float32 evaluation of the same equation, and GL's interpolation against the rays' "
    "barycentrics as a shift of the sample point), on interior pixels"
)
WORST = 5  # pixels listed in the report


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class ShaderCheck:
    """A scene's images and the numbers of the comparison (``numbers``)."""

    stem: str
    scene: Scene
    shader: np.ndarray  # (H, W, 3) float32: what the fragment shader wrote (0 where nothing is drawn)
    kernel: np.ndarray  # (H, W, 3) float32: the kernel's per-fragment image
    interior: np.ndarray  # (H, W) bool: the pixels compared
    tolerance: np.ndarray  # (H, W, 3): per pixel and channel, 0 outside the interior
    visible: int  # pixels whose ray hits a surface
    physical: Estimate | None = None  # the path-traced total, when asked for
    physical_spp: int = 0

    @property
    def outside(self) -> np.ndarray:
        """(H, W) bool: interior pixels where a channel is beyond the tolerance (or not a finite number)."""
        within = np.abs(self.shader.astype(np.float64) - self.kernel) <= self.tolerance
        return self.interior & ~within.all(axis=-1)

    @property
    def passed(self) -> bool:
        return not self.outside.any()

    def numbers(self) -> dict[str, Any]:
        """The comparison's figures, JSON-ready (None for a figure that is not a finite number)."""
        n = int(self.interior.sum())
        diff = self.shader.astype(np.float64) - self.kernel
        d = diff[self.interior]
        finite = np.isfinite(d).all(axis=-1)
        out = self.outside
        # the pixels furthest beyond their tolerance (|difference| / tolerance; not a number counts as infinitely far)
        ratio = np.abs(np.nan_to_num(diff, nan=np.inf)) / np.where(self.tolerance > 0, self.tolerance, 1.0)
        ratio = np.where(self.interior, ratio.max(axis=-1), -1.0)
        worst = []
        for flat in np.argsort(-ratio, axis=None, kind="stable")[: min(WORST, n)]:
            y, x = divmod(int(flat), self.kernel.shape[1])
            worst.append(
                {
                    "x": x,
                    "y": y,
                    "shader": [_finite(v) for v in self.shader[y, x]],
                    "kernel": [float(v) for v in self.kernel[y, x]],
                    "tolerance": [float(v) for v in self.tolerance[y, x]],
                    "times_tolerance": _finite(float(ratio[y, x])),
                }
            )
        result: dict[str, Any] = {
            "scene": self.scene.name,
            "resolution": list(self.scene.camera.resolution),
            "specular": self.scene.light_model.specular,
            "visible_pixels": self.visible,
            "interior_pixels": n,
            "max_abs_difference": _finite(float(np.abs(d).max())) if n and finite.all() else (None if n else 0.0),
            "rmse": _finite(float(np.sqrt(np.mean(d**2)))) if n and finite.all() else (None if n else 0.0),
            "within_tolerance": float(1.0 - out.sum() / n) if n else 1.0,
            "pixels_outside": int(out.sum()),
            "non_finite_pixels": int((~finite).sum()),
            "mean_signed_difference": _finite(float(d.mean())) if n and finite.all() else None,
            "worst_pixels": worst,
            "passed": self.passed,
        }
        if self.physical is not None:
            result["physical"] = physical_numbers(self)
        return result


def physical_numbers(check: ShaderCheck) -> dict[str, Any]:
    """Shader and kernel against the path-traced total on the same interior pixels: bias and RMSE."""
    assert check.physical is not None
    mean, stderr = check.physical.mean.astype(np.float64), check.physical.stderr.astype(np.float64)
    m = check.interior
    out: dict[str, Any] = {"spp": check.physical_spp}
    reference = float(mean[m].mean()) if m.any() else 0.0
    se_mean = float(np.sqrt(np.sum(stderr[m] ** 2)) / max(stderr[m].size, 1)) if m.any() else 0.0
    for name, image in (("shader", check.shader), ("kernel", check.kernel)):
        d = image.astype(np.float64)[m] - mean[m]
        out[name] = {
            "rmse": _finite(float(np.sqrt(np.mean(d**2)))) if m.any() else None,
            "bias_percent": _finite(100.0 * float(d.mean()) / reference) if m.any() and reference > 0 else None,
        }
    out["physical_mean"] = reference
    out["physical_mean_stderr"] = se_mean  # the image mean's standard error (pixels independent)
    return out


def check_scene(scene: Scene, stem: str, fragment_source: str, *, physical_spp: int = 0, seed: int = 0) -> ShaderCheck:
    """Render ``scene`` through ``fragment_source`` (Mesa) and the kernel, and compare; ShaderError if it fails to
    compile or link.  ``physical_spp`` > 0 also path-traces the scene's total at that many samples per pixel."""
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    kernel = shade_image(scene, gb, meshes=meshes, shading="fragment")["total"]
    image = render_scene(scene, fragment_source, meshes=meshes)
    interior = interior_pixels(image, gb)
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
        tolerance=_image_tolerance(kernel, interior),
        visible=int(gb.hit.sum()),
        physical=physical,
        physical_spp=physical_spp,
    )
