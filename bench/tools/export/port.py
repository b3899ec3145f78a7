"""The port: each light of a law glTF cannot hold, as the glTF light whose GL image comes closest to its own.

glTF's punctual light has one law (``bench.laws``: the distance law ``gltf``, W1 / d^2 with W1 =
saturate(1 - (d / range)^4), and the cone ``gltf``, t^2 between an inner and an outer angle).  A light with GL's
polynomial attenuation, GL's cos^e spot or an engine's law is ported: with the scene's own materials and camera,

    target  T = the light's GL image alone under its own laws (its diffuse + specular terms, unclamped:
                ``bench.gl.light_images``), over the pixels that see a surface;
    model   M = the same light with the ``gltf`` laws and one colour (specular = diffuse, as glTF's I c / pi),

and g (a scale on its colour), the range and the inner angle are fitted by least squares, mean (M - T)^2 /
mean(T)^2, with the fit's own machinery (``bench.analysis.fitting``: Levenberg-Marquardt on the kernel's forward-
mode AD Jacobian, each number kept in its range by a sigmoid). The outer angle is the light's own (GL's cutoff, an
engine's outer angle) and the inner one stays below it; a light without a cone gets none. The start: two fits, one
with no range (glTF's infinite one) and one from a range 4 x the farthest lit point's distance, each from the inner
angle half the outer and g the linear least-squares scale for them (closed form); the one with a range is written
where its loss is lower by more than 1e-4 of the other's (a window cannot help a law that falls off more slowly than
1/d^2: there the fit with a range only creeps towards an infinite one). A fitted range at which W1 >= 1 - 1e-6 at
every lit point (range >= 31.6 x the farthest distance) is written as no range (glTF's infinite one), which float32
cannot tell apart.

The residual of every exported light, ported or not, is measured on the light as written:

    residual % = 100 x RMS(M - T) / mean(T),  over the lit pixels (T or M > 0 in a channel) and their channels.

A light glTF holds exactly (``bench.scene.gltf_export.exact_problem``) is written as it is (its residual measures
only what glTF drops of it: a specular colour other than its diffuse one); a directional light with a cone is
GL's constant cone factor folded into its colour (exact: the factor is the same at every point).  A light that
lights no pixel is written with its own colour, no range and, for a spot, inner angle 0: there is nothing to fit.
The light's ambient colour is not part of T: glTF's lights have none (``docs/gltf.md``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bench.analysis.fitting.objective import Objective
from bench.analysis.fitting.parameters import make_parameter
from bench.analysis.fitting.solve import fit_parameters
from bench.base.terms import Estimate
from bench.gl import GBuffer, light_images
from bench.laws import GLSpot
from bench.laws.cones import GLTFCone
from bench.laws.windowed import GLTFSpec
from bench.scene.geometry import TriangleMesh
from bench.scene.gltf_export import ExportError, exact_problem
from bench.scene.model import Light, Scene

TERMS = ("diffuse", "specular")  # what a glTF light stands for in GL (its ambient colour it has not)
BLACK = (0.0, 0.0, 0.0, 1.0)
RANGE_START = 4.0  # the range's start, in farthest lit distances
INNER_START = 0.5  # the inner angle's start, as a share of the outer
INNER_GAP = 0.01  # degrees: the inner angle stays this far below the outer
WINDOW_GAIN = 1e-4  # the fit with a range is written only where its loss is lower by more than this share
NO_WINDOW = 1e-6  # (d / range)^4 below this at every lit point: the range is written as none
EXACT, FOLDED, PORTED, DARK = "exact", "folded", "ported", "dark"


@dataclass(frozen=True)
class PortedLight:
    """One light as exported: ``source`` the scene's, ``light`` the one written (``gltf`` laws, one colour),
    ``how`` exact | folded | ported | dark, ``residual_percent`` (None where no pixel is lit), ``lit_pixels``,
    and for a ported light ``fit`` (the solver's iterations, convergence, message and loss)."""

    index: int
    source: Light
    light: Light
    how: str
    residual_percent: float | None
    lit_pixels: int
    fit: dict | None = None

    def record(self) -> dict:
        """What the export's ``extras`` and the command's table say of the light."""
        out = {"source": f"lights[{self.index}]", "laws": f"{self.source.falloff.NAME}/{self.source.cone.NAME}",
               "how": self.how, "residual_percent": self.residual_percent, "lit_pixels": self.lit_pixels}  # fmt: skip
        if self.fit is not None:
            out["fit"] = self.fit
        return out


def outer_angle(light: Light, key: str) -> float:
    """The outer angle (degrees) a spot keeps in glTF: GL's cutoff, or the law's own outer angle."""
    cone = light.cone
    angle = cone.cutoff if isinstance(cone, GLSpot) else cone.outer_angle
    if not angle > 0:
        raise ExportError(f"{key}.spot_cutoff: a cutoff of 0 lights nothing; glTF's outer cone angle is > 0")
    return float(angle)


def residual_percent(target: np.ndarray, model: np.ndarray) -> tuple[float | None, int]:
    """100 RMS(M - T) / mean(T) over the lit pixels (T or M > 0 in a channel), and how many there are."""
    lit = np.any((target > 0) | (model > 0), axis=-1)
    count = int(np.count_nonzero(lit))
    if count == 0 or not np.any(target[lit] > 0):
        return None, count
    t, m = target[lit].astype(np.float64), model[lit].astype(np.float64)
    return float(100.0 * math.sqrt(np.mean((m - t) ** 2)) / np.mean(t)), count


class PortObjective(Objective):
    """The fit's ``Objective`` on one light's image: uniform weights 1 / mean(T) (plain least squares, the residual
    the command reports), and the colour's scale put on the specular colour too (glTF's one colour)."""

    def __init__(self, scene: Scene, gbuffer: GBuffer, meshes: list[TriangleMesh], target: np.ndarray, parameters):
        super().__init__(scene, gbuffer, meshes, Estimate(target, np.zeros_like(target)), "total", parameters)
        lit = self.target != 0
        self.weight = np.full_like(self.target, 1.0 / float(np.mean(self.target[lit])))
        self.noise_floor = 0.0

    def kernel_values(self, v) -> dict[str, object]:
        values = super().kernel_values(v)
        if "lights[0].diffuse" in values:
            values["lights[0].specular"] = values["lights[0].diffuse"]
        return values


def _alone(scene: Scene, light: Light) -> Scene:
    """``scene`` lit by ``light`` alone: no global ambient, no emission, no clamp (its terms as they add up)."""
    shapes = tuple(dataclasses.replace(shape, material=dataclasses.replace(shape.material, emission=BLACK),
                                       back_material=None if shape.back_material is None else dataclasses.replace(
                                           shape.back_material, emission=BLACK))
                   for shape in scene.shapes)  # fmt: skip
    model = dataclasses.replace(scene.light_model, ambient=BLACK, clamp=False)
    return dataclasses.replace(scene, lights=(light,), light_model=model, shapes=shapes)


def _glTF_light(light: Light, colour, falloff, cone) -> Light:
    return dataclasses.replace(light, ambient=BLACK, diffuse=colour, specular=colour, falloff=falloff, cone=cone)


def _one_colour(light: Light) -> tuple:
    """The colour a glTF light keeps: the diffuse one, or the specular one where the diffuse is black."""
    return light.diffuse if max(light.diffuse[:3]) > 0 or max(light.specular[:3]) <= 0 else light.specular


def _folded(light: Light) -> Light:
    """A directional light with its constant cone factor in its colour, and no cone."""
    x, y, z, _ = light.position
    to_light = np.array([x, y, z]) / math.hypot(x, y, z)
    s = np.asarray(light.spot_direction, dtype=np.float64)
    factor = float(light.cone.factor(float(-to_light @ (s / np.linalg.norm(s)))))
    colour = tuple(c * factor for c in _one_colour(light)[:3]) + (light.diffuse[3],)
    return _glTF_light(light, colour, light.falloff, GLSpot())


def _farthest(light: Light, gbuffer: GBuffer, lit: np.ndarray) -> float:
    _, distance = light.towards(gbuffer.position[lit].reshape(-1, 3))
    return float(np.max(distance))


def _fit(scene, light, target, gbuffer, meshes, cone, falloff, scale_of) -> tuple[Light, dict]:
    """One fit from the start ``cone`` and ``falloff`` (with a range: the range is fitted too), its scale from
    ``scale_of`` (the closed form for the start); the fitted light and the fit's record."""
    start = _glTF_light(light, _one_colour(light), falloff, cone)
    alone = _alone(scene, start)
    parameters = [make_parameter(alone, "lights[0].diffuse", "the light's intensity")]
    if falloff.range is not None:
        parameters.append(make_parameter(alone, "lights[0].falloff.range", "glTF's range"))
    if light.is_spot:
        inner = make_parameter(alone, "lights[0].cone.inner_angle", "glTF's inner cone angle")
        parameters.append(dataclasses.replace(inner, upper=cone.outer_angle - INNER_GAP))
    scale = scale_of(alone)
    starts = [p.start(tuple(scale * c for c in p.configured)) if p.kind == "scale" else p.start() for p in parameters]
    result = fit_parameters(PortObjective(alone, gbuffer, meshes, target, parameters), starts)
    fitted = result.scene.lights[0]
    record = {"parameters": [p.name.removeprefix("lights[0].") for p in parameters], "iterations": result.iterations,
              "converged": result.converged, "message": result.message, "loss_initial": result.loss_initial,
              "loss_final": result.loss_final, "seconds": round(result.seconds, 3)}  # fmt: skip
    return _glTF_light(light, fitted.diffuse, fitted.falloff, fitted.cone), record


def _ported(scene, i, light, target, gbuffer, meshes) -> tuple[Light, dict | None]:
    """The fitted glTF light for ``light`` (module docstring) and the fit's record: the better of a fit with a
    range and one without (where the best window is none, the first can only creep towards an infinite range)."""
    key = f"lights[{i}]"
    lit = np.any(target > 0, axis=-1)
    colour = _one_colour(light)
    cone = GLTFCone(INNER_START * outer_angle(light, key), outer_angle(light, key)) if light.is_spot else GLSpot()
    if not np.any(lit):
        return _glTF_light(light, colour, GLTFSpec(), dataclasses.replace(cone, inner_angle=0.0)
                           if light.is_spot else cone), None  # fmt: skip
    farthest = _farthest(light, gbuffer, lit)

    def scale_of(alone: Scene) -> float:
        (first,) = light_images(alone, gbuffer, meshes=meshes, terms=TERMS)
        return float(np.sum(first * target) / max(float(np.sum(first * first)), 1e-300))

    fits = [_fit(scene, light, target, gbuffer, meshes, cone, falloff, scale_of)
            for falloff in (GLTFSpec(), GLTFSpec(range=RANGE_START * farthest))]  # fmt: skip
    (none, none_record), (windowed, windowed_record) = fits
    better = windowed_record["loss_final"] < (1.0 - WINDOW_GAIN) * none_record["loss_final"]
    best, record = (windowed, windowed_record) if better else (none, none_record)
    if best.falloff.range is not None and (farthest / best.falloff.range) ** 4 < NO_WINDOW:
        best = dataclasses.replace(best, falloff=GLTFSpec())
    record = {
        **record,
        "range": "fitted" if best.falloff.range is not None else "none",
        "alternative_loss_final": (none_record if better else windowed_record)["loss_final"],
    }
    return best, record


def port_lights(scene: Scene, meshes: list[TriangleMesh], gbuffer: GBuffer | None,
                progress: Callable[[str], None] | None = None) -> list[PortedLight]:  # fmt: skip
    """Every light of ``scene`` as glTF writes it (module docstring), with its residual; ``meshes`` and
    ``gbuffer`` the scene's (``scene_meshes``, ``render_gbuffer``; None where there is nothing to see: no pixel
    is lit).  ``ExportError`` naming the light for one no glTF light can stand for (a spot of cutoff 0)."""
    if gbuffer is None:  # nothing to see: no pixel lit, nothing to fit
        height, width = scene.camera.resolution[::-1]
        targets = [np.zeros((height, width, 3), dtype=np.float32) for _ in scene.lights]
    else:
        targets = light_images(scene, gbuffer, meshes=meshes, terms=TERMS) if scene.lights else []
    exported = []
    for i, (light, target) in enumerate(zip(scene.lights, targets)):
        problem = exact_problem(light)
        if problem is None:
            exported.append((_glTF_light(light, _one_colour(light), light.falloff, light.cone), EXACT, None))
        elif light.is_directional:
            exported.append((_folded(light), FOLDED, None))
        else:
            if progress:
                progress(f"lights[{i}]: porting {problem} to glTF's")
            ported, record = _ported(scene, i, light, target, gbuffer, meshes)
            exported.append((ported, PORTED if record else DARK, record))
    exported_scene = dataclasses.replace(scene, lights=tuple(e[0] for e in exported))
    seen = exported and gbuffer is not None
    models = light_images(exported_scene, gbuffer, meshes=meshes, terms=TERMS) if seen else targets
    out = []
    for i, ((light, how, record), target, model) in enumerate(zip(exported, targets, models)):
        residual, count = residual_percent(target, model)
        out.append(PortedLight(i, scene.lights[i], light, how, residual, count, record))
    return out


__all__ = ["PortObjective", "PortedLight", "outer_angle", "port_lights", "residual_percent"]
