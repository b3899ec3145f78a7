"""One scene's fit, start to end: render both sides, fit, and the figures the outputs show.

``fit_scene`` renders the G-buffer and the path-traced terms (as ``run-bench``
does), fits the chosen GL parameters to the chosen term (``bench.analysis.fitting.solve``),
and sets the fitted loss beside two others on the same loss: the scene as
configured and the calibrated scene (``bench.analysis.calibrated``: one scale per
light colour and on the global ambient, by linear least squares), so the
share of the error the fit removes can be read both ways.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bench.analysis.calibrated import calibrate
from bench.analysis.fitting.objective import Objective
from bench.analysis.fitting.parameters import Parameter, default_parameters
from bench.analysis.fitting.solve import FitResult, fit_parameters
from bench.base.jsonsafe import finite
from bench.compare.metrics import bias_percent
from bench.gl import shade_image
from bench.physical import PhysicalOptions, render_terms
from bench.run.scene import start_run
from bench.scene import Scene, scene_hash


@dataclass
class SceneFit:
    """A fitted scene and what its outputs show."""

    stem: str
    scene: Scene
    term: str
    fit: FitResult
    defaults: bool  # the parameters are ``default_parameters``'
    spp: int
    seed: int
    options: PhysicalOptions
    losses: dict[str, float]  # configured, calibrated, fitted (the fit's loss) and noise_floor
    bias_percent: dict[str, float]  # GL - physical mean over the pixels that see a surface, per image
    images: dict[str, np.ndarray]  # gl.configured, gl.calibrated, gl.fitted, physical, physical.stderr (H, W, 3)
    hit: np.ndarray  # (H, W) the pixels that see a surface

    def document(self) -> dict:
        """fit.json's content."""
        f = self.fit
        share = {k: _ratio(self.losses["fitted"], self.losses[k]) for k in ("configured", "calibrated")}
        return {
            "format": "run-bench-fit/1",
            "scene": self.stem,
            "name": self.scene.name,
            "scene_hash": scene_hash(self.scene),
            "fitted_scene_hash": scene_hash(f.scene),
            "term": self.term,
            "resolution": list(self.scene.camera.resolution),
            "spp": self.spp,
            "seed": self.seed,
            "physical_options": dataclasses.asdict(self.options),
            "parameters_chosen": "defaults (what makes sense for the scene's lights)" if self.defaults else "--params",
            "parameters": f.values(),
            "loss": {
                "definition": "mean over pixels seeing a surface and channels of (GL - physical)^2 / "
                "(physical^2 + stderr^2 + 0.01): relMSE with the path tracer's noise in the denominator",
                "initial": f.loss_initial,
                "final": f.loss_final,
                "calibrated": self.losses["calibrated"],
                "noise_floor": f.noise_floor,
                "share_of_configured": share["configured"],
                "share_of_calibrated": share["calibrated"],
                "history": f.history,
            },
            "bias_percent": self.bias_percent,
            "iterations": f.iterations,
            "evaluations": f.evaluations,
            "converged": f.converged,
            "message": f.message,
            "gradient_cosine": f.cosine,
            "seconds": f.seconds,
            "seconds_per_iteration": f.seconds / max(f.iterations, 1),
        }


def _ratio(a: float, b: float) -> float | None:
    return a / b if b > 0 and math.isfinite(b) else None


def fit_scene(
    scene: Scene,
    stem: str,
    *,
    term: str = "total",
    parameters: list[Parameter] | None = None,
    spp: int = 64,
    seed: int = 0,
    options: PhysicalOptions | None = None,
    progress: Callable[[str], None] | None = None,
) -> SceneFit:
    """Fit ``parameters`` (default ``default_parameters``) of ``scene``'s GL ``term`` to its path-traced render."""
    options, step, meshes, gb = start_run(scene, spp, seed, options, progress)
    defaults = parameters is None
    parameters = default_parameters(scene, options.spot) if parameters is None else parameters
    if not parameters:
        raise ValueError(f"{stem}: nothing to fit by default (no light or ambient that reaches a surface); "
                         "name parameters with --params")  # fmt: skip
    step("physical terms")
    physical = render_terms(scene, spp, seed, options=options, meshes=meshes)
    objective = Objective(scene, gb, meshes, physical[term], term, parameters)
    step("fit")
    fit = fit_parameters(objective, progress=lambda i, loss: step(f"fit: iteration {i}, loss {loss:.4g}"))
    step("calibration")
    calibrated = calibrate(scene, gb, meshes, physical)
    losses = {
        "configured": fit.loss_initial,
        "calibrated": float(np.mean(objective.scene_residuals(calibrated.scene) ** 2)),
        "fitted": fit.loss_final,
        "noise_floor": fit.noise_floor,
    }
    images = {
        "gl.configured": shade_image(scene, gb, meshes=meshes)[term],
        "gl.calibrated": calibrated.gl[term],
        "gl.fitted": shade_image(fit.scene, gb, meshes=meshes)[term],
        "physical": physical[term].mean,
        "physical.stderr": physical[term].stderr,
    }
    hit = gb.hit
    bias = {k.removeprefix("gl."): finite(bias_percent(images[k][hit], images["physical"][hit]))
            for k in ("gl.configured", "gl.calibrated", "gl.fitted")}  # fmt: skip
    return SceneFit(stem, scene, term, fit, defaults, spp, seed, options, losses, bias, images, hit)
