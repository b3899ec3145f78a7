"""Calibrated figures: GL's light colours scaled to the light the path tracer shows, so only physics remains.

"Physical intensity = pi Ld matches GL at one scene unit" is a convention:
scale a scene by 2 and an unattenuated light's as-configured bias
quadruples.  The calibrated figures remove it, and with it the brightness of
the global ambient.  GL's unclamped colour is linear in each light's colours
and in the global ambient colour: emission + g_A L_A + sum_i g_i L_i, with
L_A = a_cm a_cs (the global ambient term) and L_i light i's own image
(``bench.gl.light_images``).  So the colours that best reproduce the
path-traced image are exact algebra
(``bench.compare.calibration.light_scales``):

    target T = physical total - emission (all light the lights and the
               environment cause, direct and interreflected),
    g        = argmin_{g >= 0} sum (g_A L_A + sum_i g_i L_i - T)^2  over the pixels that see a surface.

The calibrated GL scene is the scene with light i's ambient, diffuse and
specular colours times g_i and the global ambient times g_A, rendered by the
kernel as configured (clamping included); compared with the physical side
as configured, what remains is the error that no choice of GL's light
colours removes.  Equivalently (for the direct light, which is linear in
the physical intensity too) each physical light's intensity becomes
pi Ld / g_i, and the environment's radiance a_cs / g_A: the physical light
that GL's light as configured matches.  Nothing is approximated; the only
choice is the least-squares norm (absolute, all channels).  A light whose
GL image is black everywhere keeps g = 1 (``used`` false).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from bench.base.terms import Estimate
from bench.compare.calibration import light_scales
from bench.gl import light_images, shade_image
from bench.physical import with_light_scales
from bench.results.model import CalibratedAmbient, CalibratedLight, TermMetrics
from bench.results.model import Calibration as CalibrationResult
from bench.scene import Scene

METHOD = (
    "GL light colours x g_i >= 0 and global ambient x g_A >= 0: non-negative least squares over the pixels that "
    "see a surface (all channels) of the GL images of each light and of the global ambient (unclamped) against "
    "physical total - emission"
)


@dataclass(frozen=True)
class Calibration:
    scales: np.ndarray  # (K,) g_i, one per light
    stderr: np.ndarray  # (K,) their standard errors from the physical render's noise
    used: np.ndarray  # (K,) bool: the light's GL image is not black
    ambient_scale: float  # g_A (1 when the scene has no global ambient)
    ambient_stderr: float
    residual_rms: float  # of the fit, in radiance
    scene: Scene  # the calibrated GL scene
    gl: dict[str, np.ndarray]  # its GL images, as configured

    def lights(self) -> list[CalibratedLight]:
        """Per light: the scale, its error, the equivalent GL colours and physical intensity."""
        out = []
        for i, (light, g, se, used) in enumerate(zip(self.scene.lights, self.scales, self.stderr, self.used)):
            configured = [c / g if g > 0 else 0.0 for c in light.diffuse[:3]]
            out.append(
                CalibratedLight(
                    light=i,
                    scale=float(g),
                    stderr=float(se),
                    lights_anything=bool(used),
                    gl_diffuse=tuple(float(c) for c in light.diffuse[:3]),
                    gl_specular=tuple(float(c) for c in light.specular[:3]),
                    physical_intensity=tuple(math.pi * c / g if g > 0 else None for c in configured),
                )
            )
        return out

    def ambient(self) -> CalibratedAmbient:
        """The global ambient's scale, its error, the calibrated GL colour and the equivalent environment radiance."""
        g = self.ambient_scale
        gl = tuple(float(c) for c in self.scene.light_model.ambient[:3])
        return CalibratedAmbient(
            scale=g,
            stderr=self.ambient_stderr,
            gl_ambient=gl,
            environment_radiance=tuple(c / (g * g) if g > 0 else None for c in gl),
        )

    def result(self, metrics: dict[str, TermMetrics]) -> CalibrationResult:
        """The calibration's entry of results.json, with ``metrics``: the calibrated GL against physical."""
        return CalibrationResult(method=METHOD, lights=self.lights(), ambient=self.ambient(),
                                 residual_rms=self.residual_rms, metrics=metrics)  # fmt: skip


def calibrate(scene: Scene, gbuffer, meshes, physical: dict[str, Estimate], mask=None) -> Calibration:
    """The calibrated GL scene of ``scene`` and its images (see the module docstring), fitted over ``mask``
    (default: the pixels that see a surface; the pipeline passes those that see a lit one)."""
    target = physical["total"].mean - physical["emission"].mean
    images = light_images(scene, gbuffer, meshes=meshes)
    dark = dataclasses.replace(scene, lights=())
    images.append(shade_image(dark, gbuffer, meshes=meshes)["ambient"])  # the global ambient term alone
    fit = light_scales(images, target, gbuffer.hit if mask is None else mask, physical["total"].stderr)
    g_a = float(fit.scale[-1])
    calibrated = with_light_scales(scene, fit.scale[:-1])
    model = calibrated.light_model
    ambient = (model.ambient[0] * g_a, model.ambient[1] * g_a, model.ambient[2] * g_a, model.ambient[3])
    calibrated = dataclasses.replace(calibrated, light_model=dataclasses.replace(model, ambient=ambient))
    return Calibration(
        fit.scale[:-1], fit.stderr[:-1], fit.used[:-1], g_a, float(fit.stderr[-1]), fit.residual_rms, calibrated,
        shade_image(calibrated, gbuffer, meshes=meshes),
    )  # fmt: skip
