"""An image from another renderer against the GL kernel's image of the same scene, and against the path tracer.

The kernel's image is the scene's total (``shade_image``: its light model,
its shading unless overridden).  Compared are the pixels of
``bench.tools.compare_image.pixels.compared_pixels``.  The tolerance, per pixel and
channel, with k the kernel's value:

* float (EXR): |image - k| <= 1e-5 + 2e-5 |k| + (1/128) (|dk/dx| + |dk/dy|)
  (``bench.opengl.pixel_check.tolerance``).
  The first two terms are two float32 evaluations of the same equation
  (``bench.opengl.pixel_check.ATOL``, ``RTOL``: the vertex-by-vertex conformance
  bound); the last is the sample point moved by ``SUBPIXEL`` = 1/128 pixel, a
  rasteriser's vertex snapping (and the other triangle across a continuous
  edge), times the kernel's gradient by central differences.  A half-float
  value stands for those within 2^-11 |value| + 2^-25 of it (its rounding):
  k must lie in that interval widened by the same tolerance.
* quantised (PNG, N bits, transfer f): the stored code e = v / (2^N - 1)
  stands for the linear values [f(e - q), f(e + q)], q = 0.5 / (2^N - 1) (half
  a code, carried through the transfer function), and k, clamped to [0, 1]
  as a framebuffer holds it, must lie in that interval widened on both sides
  by the float tolerance above (of the clamped k).

With ``precision`` "highp" or "mediump" (``--precision``) the float
tolerance is ``tolerance``'s bound for that precision (another
implementation's fast arithmetic and 1/32-pixel vertex snapping, derived and
measured there), the compared pixels keep ``SNAPPED_EDGE`` clear of
discontinuities, and the image must also pass the bias test of
``bench.compare.precision`` (a term left out or a wrong sign).  At any
precision, a failing image whose difference is unbiased and within a wider
precision's bound carries that precision as a suggestion.

``--law`` (``law_variants``, ``search_laws``): the kernel's image of the
scene under an engine's pair of laws (``engine_scene``: each positional
light's range, and its decay where its law sets one other than its default,
into the engine's distance law; each spot's inner and outer angles, and its
exponent where set, into the engine's cone; GL's own laws only into GL's),
one check per engine on one G-buffer (``scene_geometry``).  An engine whose
law has no place for a parameter a light has (a range, a decay, an inner angle
or an exponent, or GL's attenuation and spot) is skipped, with the reason
(``LawMismatch``).  The engine that explains the image (``LawSearch.best``) is,
of those whose check passes, the one whose worst pixel lies furthest inside
its tolerance (then the smallest RMSE).

A value that is not a finite number is outside any tolerance.  The figures
are those of ``bench.opengl.pixel_check`` (None where nothing is compared).  The
path tracer's total (``render_terms`` at ``spp`` samples per pixel, with its
standard error) is compared with both the image and the kernel by
``bench.compare.metrics.compare_term`` (the metrics and z-tests of a normal
run), on the same pixels, and its mean there given with the standard error of
``bench.compare.stats.image_mean_stderr``; that comparison is information and
no verdict.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from bench.base.messages import shown_path
from bench.base.terms import Estimate
from bench.compare.comparison import compare_term
from bench.compare.precision import Verdict, judge
from bench.compare.stats import image_mean_stderr
from bench.gl import GBuffer, render_gbuffer, shade_image
from bench.laws import CONE_LAWS, DEFAULT_LAW, DISTANCE_LAWS, ENGINES, AngleCone, LawError, WindowedLaw
from bench.opengl.pixel_check import (
    ATOL,
    RTOL,
    PixelCheck,
    Verdicted,
    coefficients,
    finite,
    power_exponent,
    tolerance,
)
from bench.scene import Light, Scene
from bench.scene.mitsuba import scene_meshes
from bench.tools.compare_image.load import InputImage
from bench.tools.compare_image.pixels import SNAPPED_EDGE, SUBPIXEL, compared_pixels

TOLERANCE = (
    f"per compared pixel and channel, k the kernel's value: EXR |image − k| <= {ATOL:g} + {RTOL:g} |k| + 1/128 "
    "(|dk/dx| + |dk/dy|) (float32 evaluation of the same equation by two implementations, and a sample point moved "
    "by 1/128 pixel, a rasteriser's 1/256-pixel vertex snapping with a margin), half floats widened by their rounding "
    "2^-11 |value| + 2^-25; PNG (N bits): k clamped to [0, 1] within the linear values that round to the stored "
    "code, f(e ± 0.5 / (2^N − 1)) through the transfer function f, widened by that float tolerance"
)
PRECISION_TOLERANCE = (
    "{precision}: the float tolerance is {atol:.3g} + {rtol:.3g} |k| + 1/32 (|dk/dx| + |dk/dy|) (GLSL ES 3.00's "
    "operation precisions through GL's equation with the scene's largest power exponent {exponent:g}, and vertices "
    "snapped to a 1/16-pixel grid), pixels kept 0.044 pixel clear of discontinuities, and the mean signed "
    "difference must show no bias"
)


@dataclass(frozen=True)
class ImageCheck(Verdicted):
    """The images, the bounds the kernel must lie in, and the numbers of the comparison (``numbers``)."""

    stem: str
    scene: Scene
    image: InputImage
    kernel: np.ndarray  # (H, W, 3) float64: the kernel's total, clamped to [0, 1] for a PNG
    compared: np.ndarray  # (H, W) bool
    low: np.ndarray  # (H, W, 3): the kernel's value must be >= low ...
    high: np.ndarray  # ... and <= high (compared pixels; finite)
    visible: int  # pixels whose ray hits a surface
    physical: Estimate | None = None
    physical_spp: int = 0
    seed: int = 0
    physical_numbers: dict[str, Any] = field(default_factory=dict)
    verdict: Verdict | None = None  # None: float32 without the bias test (a check built by hand)

    @cached_property
    def pixels(self) -> PixelCheck:
        """The pixel check: the kernel's value within [low, high] on the compared pixels."""
        return PixelCheck.within_interval(self.image.rgb, self.kernel, self.compared, self.low, self.high)

    @property
    def difference(self) -> np.ndarray:
        """(H, W, 3) image − kernel (NaN where the image is not a number)."""
        return self.image.rgb - self.kernel

    def numbers(self) -> dict[str, Any]:
        """The comparison's figures, JSON-ready (None for a figure that is not a finite number)."""
        shown = {"image": self.image.rgb, "kernel": self.kernel, "low": self.low, "high": self.high}
        f = self.pixels.figures(shown).as_dict()
        result: dict[str, Any] = {
            "scene": self.scene.name,
            "resolution": list(self.scene.camera.resolution),
            "shading": self.scene.light_model.shading,
            "specular": self.scene.light_model.specular,
            "input": {
                "file": str(self.image.path),
                "format": self.image.format,
                "layer": self.image.layer,
                "transfer": self.image.transfer,
                "bits": self.image.bits,
            },
            "visible_pixels": self.visible,
            **f,
            "passed": self.passed,
            **(self.verdict.as_dict() if self.verdict is not None else {}),
        }
        if self.physical is not None:
            result["physical"] = {"spp": self.physical_spp, "seed": self.seed, **self.physical_numbers}
        return result


def bounds(
    image: InputImage, kernel: np.ndarray, compared: np.ndarray, precision: str = "float32", exponent: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(low, high): the interval the kernel's value must lie in per pixel and channel (module docstring)."""
    tol = tolerance(kernel, compared, SUBPIXEL, precision, exponent)
    with np.errstate(invalid="ignore"):
        return image.low - tol, image.high + tol


def physical_comparison(
    image: np.ndarray, kernel: np.ndarray, physical: Estimate, compared: np.ndarray, seed: int
) -> dict[str, Any]:
    """``compare_term`` of the image and of the kernel against the path-traced total, on the compared pixels."""
    out: dict[str, Any] = {}
    if not compared.any():
        return {"note": "no pixel compared"}
    for name, test in (("image", image), ("kernel", kernel)):
        finite = bool(np.isfinite(test[compared]).all())
        c = compare_term(np.nan_to_num(test, nan=0.0, posinf=0.0, neginf=0.0), physical, compared, seed, flip=finite)
        out[name] = {"metrics": c.metrics, "significance": c.significance}
        if not finite:
            out[name]["note"] = "values that are not finite numbers counted as 0; FLIP not computed"
    out["physical_mean"] = float(physical.mean[compared].mean())
    out["physical_mean_stderr"] = image_mean_stderr(physical.stderr[compared])
    return out


def check_size(image: InputImage, scene: Scene, stem: str) -> None:
    """ValueError naming the file and both sizes unless ``image`` has the scene's resolution."""
    if image.size != tuple(scene.camera.resolution):
        w, h = scene.camera.resolution
        where = f"scene {stem} ({shown_path(scene.path)})" if scene.path is not None else f"scene {stem}"
        raise ValueError(
            f"{shown_path(image.path)}: the image is {image.size[0]}x{image.size[1]}, {where} renders "
            f"{w}x{h} (camera.resolution); render it with the scene's camera"
        )


MARGINS = {"float32": SUBPIXEL, "highp": SNAPPED_EDGE, "mediump": SNAPPED_EDGE}  # pixels clear of edges


@dataclass(frozen=True)
class Geometry:
    """What the kernel's images of a scene share whatever its lights' laws: the meshes, the G-buffer and the
    compared pixels at each margin of ``MARGINS``."""

    meshes: list[Any]
    gbuffer: GBuffer
    compared_at: dict[float, np.ndarray]


def scene_geometry(scene: Scene) -> Geometry:
    """The meshes, G-buffer and compared pixels of ``scene``."""
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    return Geometry(meshes, gb, {m: compared_pixels(scene, meshes, gb, m) for m in set(MARGINS.values())})


def check_image(
    scene: Scene,
    stem: str,
    image: InputImage,
    *,
    spp: int = 0,
    seed: int = 0,
    precision: str = "float32",
    geometry: Geometry | None = None,
) -> ImageCheck:
    """Compare ``image`` (rendered with ``scene``'s camera: ``image.size`` must be its resolution, ValueError
    otherwise) with the kernel's image at ``precision`` (module docstring) and, with ``spp`` > 0, the path
    tracer's total; ``geometry``: the scene's (``scene_geometry``), shared by checks of its law variants."""
    check_size(image, scene, stem)
    geometry = scene_geometry(scene) if geometry is None else geometry
    meshes, gb, compared_at = geometry.meshes, geometry.gbuffer, geometry.compared_at
    kernel = shade_image(scene, gb, meshes=meshes)["total"].astype(np.float64)
    if image.format == "png":
        kernel = np.clip(kernel, 0.0, 1.0)
    exponent = power_exponent(scene)

    def check_at(p: str) -> PixelCheck:
        compared = compared_at[MARGINS[p]]
        return PixelCheck.within_interval(image.rgb, kernel, compared, *bounds(image, kernel, compared, p, exponent))

    compared = compared_at[MARGINS[precision]]
    low, high = bounds(image, kernel, compared, precision, exponent)
    f32_low, f32_high = bounds(image, kernel, compared)
    floor = float(np.mean(((f32_high - f32_low) / 2.0)[compared])) if compared.any() else 0.0
    verdict = judge(check_at, precision, image.rgb - kernel, compared, floor)
    physical, numbers = None, {}
    if spp:
        from bench.physical import render_terms

        physical = render_terms(scene, spp, seed, meshes=meshes)["total"]
        numbers = physical_comparison(image.rgb, kernel, physical, compared, seed)
    return ImageCheck(
        stem, scene, image, kernel, compared, low, high, int(gb.hit.sum()), physical, spp, seed, numbers, verdict
    )


def tolerance_text(check: ImageCheck) -> str:
    """The tolerance as the report states it, for the check's precision."""
    if check.verdict is None or check.verdict.precision == "float32":
        return TOLERANCE
    exponent = power_exponent(check.scene)
    atol, rtol, _ = coefficients(SUBPIXEL, check.verdict.precision, exponent)
    return PRECISION_TOLERANCE.format(precision=check.verdict.precision, atol=atol, rtol=rtol, exponent=exponent)


# --law: the image against the scene under each engine's pair of laws.
AUTO = "auto"  # --law auto: every engine of ENGINES in turn


class LawMismatch(ValueError):
    """An engine's laws cannot take a light's parameters; the message names the light's key and the parameter."""


def _distance_parameters(light: Light, key: str, engine: str) -> tuple[float | None, float | None]:
    """(range, decay) of a positional light's distance law: decay None where the light's law has none or leaves
    it at its own default (the engine's default then applies)."""
    law = light.falloff
    if not isinstance(law, WindowedLaw):
        raise LawMismatch(f"{key}: GL's attenuation (constant, linear, quadratic) has no counterpart in {engine}'s "
                          "distance law")  # fmt: skip
    decay = law.decay if law.HAS_DECAY and law.decay != law.DEFAULT_DECAY else None
    return law.range, decay


def _cone_parameters(light: Light, key: str, engine: str) -> tuple[float, float, float | None]:
    """(inner, outer, exponent) of a spot's cone law, in degrees: exponent None where the light's cone has none
    or leaves it at its own default."""
    law = light.cone
    if not isinstance(law, AngleCone):
        raise LawMismatch(f"{key}: GL's spot (spot_cutoff, spot_exponent) has no counterpart in {engine}'s cone")
    exponent = law.exponent if law.HAS_EXPONENT and law.exponent != law.DEFAULT_EXPONENT else None
    return law.inner_angle, law.outer_angle, exponent


def engine_light(light: Light, key: str, engine: str, metres_per_unit: float) -> Light:
    """``light`` with ``engine``'s distance law (a positional light) and cone (a spot) in place of its own, with
    its own range, decay (if it sets one; else the engine's default), angles and exponent (if it sets one);
    ``LawMismatch`` where the engine's law has no place for one of them, or for GL's laws."""
    positional, spot = light.position[3] != 0.0, light.is_spot
    if engine == DEFAULT_LAW:
        foreign = [law.NAME for law, used in ((light.falloff, positional), (light.cone, spot)) if used]
        if any(name != DEFAULT_LAW for name in foreign):
            raise LawMismatch(f"{key}: GL's attenuation and spot take no range or cone angles, and the light has "
                              f"the laws {', '.join(dict.fromkeys(foreign))}")  # fmt: skip
        return light
    changes: dict[str, Any] = {}
    try:
        if positional:
            distance = DISTANCE_LAWS[engine]
            r, decay = _distance_parameters(light, key, engine)
            if r is not None and not distance.HAS_RANGE:
                raise LawMismatch(f"{key}.falloff.range: {engine}'s distance law has no range (the light's is {r:g})")
            if decay is not None and not distance.HAS_DECAY:
                raise LawMismatch(f"{key}.falloff.decay: {engine}'s distance law has no decay (the light's is "
                                  f"{decay:g})")  # fmt: skip
            changes["falloff"] = distance(range=r, decay=decay, metres_per_unit=metres_per_unit)
        if spot:
            cone = CONE_LAWS[engine]
            inner, outer, exponent = _cone_parameters(light, key, engine)
            if inner > 0.0 and not cone.HAS_INNER:
                raise LawMismatch(f"{key}.cone.inner_angle: {engine}'s cone has no inner angle (the light's is "
                                  f"{inner:g} degrees)")  # fmt: skip
            if exponent is not None and not cone.HAS_EXPONENT:
                raise LawMismatch(f"{key}.cone.exponent: {engine}'s cone has no exponent (the light's is "
                                  f"{exponent:g})")  # fmt: skip
            changes["cone"] = cone(inner_angle=inner, outer_angle=outer, exponent=exponent)
    except LawError as err:  # a number the engine's law refuses (Godot's exponent 0, ...)
        raise LawMismatch(f"{key}.{err}") from None
    return dataclasses.replace(light, **changes)


def engine_scene(scene: Scene, engine: str) -> Scene:
    """``scene`` with every light's laws replaced by ``engine``'s pair (``engine_light``); positions, colours,
    ranges and angles kept."""
    lights = tuple(
        engine_light(light, f"lights[{i}]", engine, scene.metres_per_unit) for i, light in enumerate(scene.lights)
    )
    return dataclasses.replace(scene, lights=lights)


@dataclass(frozen=True)
class EngineCheck:
    """One engine's pair of laws against the image: its check, or why it was skipped."""

    engine: str
    check: ImageCheck | None = None
    skipped: str = ""  # the reason its laws cannot take the lights' parameters

    @cached_property
    def numbers(self) -> dict[str, Any]:
        return {} if self.check is None else self.check.numbers()

    @property
    def within(self) -> float:
        """The share of compared pixels within the tolerance (-1: skipped or nothing compared)."""
        w = self.numbers.get("within_tolerance")
        return -1.0 if w is None else float(w)

    @property
    def worst(self) -> float:
        """The largest distance from the kernel's value to the middle of its interval, in half widths."""
        if self.check is None or not self.check.compared.any():
            return math.inf
        return float(np.nan_to_num(self.check.pixels.times_tolerance[self.check.compared].max(), nan=math.inf))

    @property
    def passed(self) -> bool:
        return self.check is not None and bool(self.numbers["compared_pixels"]) and self.check.passed

    def as_dict(self) -> dict[str, Any]:
        if self.check is None:
            return {"skipped": self.skipped}
        n = self.numbers
        keys = ("within_tolerance", "compared_pixels", "pixels_outside", "max_abs_difference", "rmse")
        return {**{k: n[k] for k in keys}, "worst_times_tolerance": finite(self.worst), "passed": self.passed}


@dataclass(frozen=True)
class LawSearch:
    """``--law``: the image against the scene under each engine's laws (``mode`` "auto", or one engine's name)."""

    mode: str
    engines: tuple[EngineCheck, ...]

    @property
    def best(self) -> EngineCheck | None:
        """The engine that explains the image: of those whose check passes, the one whose worst pixel lies
        furthest inside its tolerance (then the smallest RMSE); None where none passes."""
        passing = [e for e in self.engines if e.passed]
        return min(passing, key=lambda e: (e.worst, e.numbers["rmse"] or 0.0), default=None)

    @property
    def closest(self) -> EngineCheck | None:
        """The engine with the largest share of pixels within (the best one where one passes)."""
        checked = [e for e in self.engines if e.check is not None]
        return self.best or max(checked, key=lambda e: (e.within, -e.worst), default=None)

    def as_dict(self) -> dict[str, Any]:
        best, closest = self.best, self.closest
        return {
            "law": self.mode,
            "best_law": None if best is None else best.engine,
            "reported_law": None if closest is None else closest.engine,
            "laws": {e.engine: e.as_dict() for e in self.engines},
        }


def law_variants(scene: Scene, mode: str) -> list[tuple[str, Scene | None, str]]:
    """(engine, the scene under its laws or None, why not) for ``mode`` "auto" (every engine of ``ENGINES``) or
    one engine's name; no rendering."""
    out = []
    for engine in ENGINES if mode == AUTO else (mode,):
        try:
            out.append((engine, engine_scene(scene, engine), ""))
        except LawMismatch as err:
            out.append((engine, None, str(err)))
    return out


def search_laws(
    variants: list[tuple[str, Scene | None, str]], stem: str, image: InputImage, mode: str, precision: str
) -> LawSearch:
    """Check ``image`` against each variant of ``law_variants`` at ``precision`` (one G-buffer for all)."""
    geometry = None
    engines = []
    for engine, variant, skipped in variants:
        if variant is None:
            engines.append(EngineCheck(engine, skipped=skipped))
            continue
        geometry = scene_geometry(variant) if geometry is None else geometry
        engines.append(EngineCheck(engine, check_image(variant, stem, image, precision=precision, geometry=geometry)))
    return LawSearch(mode, tuple(engines))
