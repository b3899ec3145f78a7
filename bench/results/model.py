"""The results model: every number a run computes, typed, as ``results.json`` holds it (schema ``bench-results/3``).

The stages that compute the numbers return it (``bench.compare`` the per-term
metrics and the falloff, ``bench.analysis.equivalence`` the self-check, ``bench.analysis.ladder``
the ladder, ``bench.analysis.calibrated`` the calibration, ``bench.run.scene`` a scene's
entry), ``bench.results`` writes and reads it and the report reads it: one
definition, from which ``docs/results.schema.json`` is generated
(``bench.results.json_schema``).  It needs only the scene model, so it comes
right after the scene stage, before every stage that produces a part of it.
A field that is missing or of the wrong type is an error when a document is
read, never a silent default.  Numbers that do not exist
(a PSNR of identical images, a bias relative to a black reference) are null;
in memory they may be NaN or infinite, and JSON writes them as null.

The scene's own parameters are the scene dataclasses of ``bench.scene.model``
(GL field names), so the schema of a scene in the results is the scene model.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from bench.scene.model import Camera, LightModel, Shape

SCHEMA = "bench-results/3"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, ser_json_inf_nan="null")


class Measured(_Model):
    """A number with its standard error (0 for a deterministic one)."""

    value: float | None
    stderr: float | None


# ------------------------------------------------------------------ per-term metrics (bench.compare.metrics)


class PerChannel(_Model):
    rmse: list[float | None] = Field(min_length=3, max_length=3, description="[R, G, B]")
    bias_percent: list[float | None] = Field(min_length=3, max_length=3, description="[R, G, B]")


class PixelTestResult(_Model):
    fraction_passed: float
    threshold: float = Field(description="|z| bound at the Sidak-corrected level")
    passed: bool


class MeanTestResult(_Model):
    z: float | None
    difference: float = Field(description="mean GL - mean physical")
    stderr: float
    passed: bool


class Significance(_Model):
    verdict: Literal["significant", "within noise", "equal"]
    decided_by: str = Field(description="which test decided the verdict")
    pixel_test: PixelTestResult
    mean_test: MeanTestResult


class TermMetrics(_Model):
    """One GL term (test) against its physical counterpart (reference); see ``conventions``."""

    rmse: Measured
    relmse: Measured
    smape: Measured
    bias_percent: Measured
    psnr_db: Measured
    ciede2000_mean: Measured
    ciede2000_p95: Measured
    flip_mean: Measured = Field(description="null where not computed (the calibrated figures)")
    mse_noise_corrected: Measured = Field(description="mean ((t - r)^2 - s^2): the MSE without the reference's noise")
    relmse_noise_corrected: Measured = Field(description="mean ((t - r)^2 - s^2) / (r^2 + 0.01)")
    rmse_noise_floor: float | None = Field(description="the RMSE that the reference's noise alone gives")
    per_channel: PerChannel
    significance: Significance


# ------------------------------------------------------------- the equivalence self-check (bench.analysis.equivalence)


class TermCheckResult(_Model):
    term: str
    passed: bool
    max_rel_error: float
    compared: int = Field(description="pixels compared")
    excluded: int = Field(description="lit pixels left out as ambiguous (terminator, shadow or cutoff edges)")
    detail: str


class EquivalenceResult(_Model):
    passed: bool
    checks: list[TermCheckResult]

    def summary(self) -> str:
        """The checks in one line, for the console and for why a scene's comparison is withheld."""
        return "; ".join(
            f"{c.term}: {'ok' if c.passed else 'FAILED'} ({c.detail or f'max rel {c.max_rel_error:.2e}'}, "
            f"{c.compared} px, {c.excluded} excluded)"
            for c in self.checks
        )


# ------------------------------------------------------------------ real OpenGL (bench.opengl.opengl_check)


class OpenGLCheck(_Model):
    """The kernel's total against Mesa's render of the scene as configured, on interior pixels."""

    renderer: str = Field(description="fixed-function pipeline (per vertex) or the GLSL 1.20 shader (per fragment)")
    compared: bool
    reason: str | None = Field(description="why not compared, or null")
    interior_pixels: int
    within_tolerance: float | None = Field(description="share of interior pixels within the stated tolerance")
    max_abs_difference: float | None
    passed: bool | None


# ------------------------------------------------------------------ falloff (bench.compare.falloff)


class FalloffCurve(_Model):
    """On a grid of distances: GL's attenuation, 1/d^2, their ratio and the share of lit pixels at each."""

    d: list[float]
    gl: list[float]
    physical: list[float]
    ratio: list[float]
    weight: list[float]


class KeepConstantFit(_Model):
    """The kl, kq >= 0 that best imitate 1/d^2 holding kc."""

    kc: float
    kl: float
    kq: float
    rms_rel_error: float
    max_rel_error: float


class IntensityFit(_Model):
    """The physical intensity scale x pi x diffuse colour that best matches the GL light as configured."""

    scale: float
    rms_rel_error: float
    max_rel_error: float


class MeasuredExponent(_Model):
    """The exponent p of L ~ C cos(theta) spot / d^p fitted to the light's own rendered diffuse images."""

    physical_exponent: float = Field(description="the path tracer's: 2 for a point light")
    physical_stderr: float
    gl_exponent: float
    gl_stderr: float
    gl_predicted_exponent: float = Field(description="the same regression of ln q(d) over the same pixels")
    gl_local_exponent: tuple[float, float] = Field(description="d ln q / d ln d at the nearest and farthest pixel")
    pixels: int = Field(description="pixels fitted")
    materials: int = Field(description="materials (shape and side), each with its own constant")


class FalloffAnalysis(_Model):
    light: int = Field(description="index into parameters.lights")
    law: str = Field("gl", description="the light's distance law (bench.laws.DISTANCE_LAWS)")
    kc: float | None = Field(description="GL's coefficients; null for another law")
    kl: float | None
    kq: float | None
    distance_range: tuple[float, float]
    pixels: int
    curve: FalloffCurve
    crossings: list[float]
    within_10_percent: list[tuple[float, float]]
    fit_keep_kc: KeepConstantFit | None = Field(description="GL's law only: null for another")
    fit_intensity: IntensityFit
    measured: MeasuredExponent | None = Field(description="null when too few pixels (``measured_note`` says why)")
    measured_note: str | None = Field(description="why the exponent was not measured, or null")


# ------------------------------------------------------------------ the error ladder (bench.analysis.ladder)


class LadderStep(_Model):
    name: str
    kind: Literal["gl", "convention", "physics"] = Field(description="GL's settings, the mapping's convention, physics")
    value: float = Field(description="the rung's mean")
    contribution: float = Field(description="value - previous value")
    stderr: float = Field(description="of the contribution (0: deterministic)")
    z: float | None = Field(description="contribution / stderr, null when deterministic")
    verdict: Literal["significant", "within noise"]
    percent_of_physical: float | None = Field(description="100 contribution / the physical total's mean")
    rmse_to_physical: float | None


class Ladder(_Model):
    metric: str
    steps: list[LadderStep]
    total_difference: Measured = Field(description="physical total - GL total, which the contributions add up to")
    light_units: list[float] = Field(description="per light, the scale u_i of the light-units rung")


# ------------------------------------------------------------------ calibrated figures (bench.analysis.calibrated)


class CalibratedLight(_Model):
    light: int = Field(description="index into parameters.lights")
    scale: float = Field(description="g_i, the factor on the light's GL colours")
    stderr: float
    lights_anything: bool = Field(description="false when its GL image is black everywhere (the scale stays 1)")
    gl_diffuse: tuple[float, float, float] = Field(description="the calibrated GL diffuse colour, g_i Ld")
    gl_specular: tuple[float, float, float] = Field(description="the calibrated GL specular colour, g_i Ls")
    physical_intensity: tuple[float | None, float | None, float | None] = Field(
        description="pi Ld / g_i: the physical intensity that GL's light as configured matches"
    )


class CalibratedAmbient(_Model):
    scale: float = Field(description="g_A, the factor on the global ambient colour (1 when it is black)")
    stderr: float
    gl_ambient: tuple[float, float, float] = Field(description="the calibrated global ambient, g_A a_cs")
    environment_radiance: tuple[float | None, float | None, float | None] = Field(
        description="a_cs / g_A: the environment radiance that GL's ambient as configured matches"
    )


class Calibration(_Model):
    method: str
    lights: list[CalibratedLight]
    ambient: CalibratedAmbient
    residual_rms: float | None
    metrics: dict[str, TermMetrics] = Field(description="per GL term, GL calibrated against physical (no FLIP)")


# ------------------------------------------------------------------ a scene, a run


class EmitterPixels(_Model):
    """The pixels that see an emitter directly: GL's (clamped) emission against its radiance, apart from the
    headline figures (an emitter's radiance is not lighting)."""

    pixels: int = Field(description="pixels whose visible surface emits light")
    metrics: TermMetrics = Field(description="GL's total against the physical total over those pixels (no FLIP)")


class PhysicalOptionsResult(_Model):
    spot: str
    bsdf: str
    max_depth: int


class SceneParameters(_Model):
    """The scene itself (GL field names, ``bench.scene.model``), without its file path."""

    camera: Camera
    light_model: LightModel
    lights: list[dict[str, Any]] = Field(
        description="each light as the scene file gives it (bench.scene.to_plain): position, colours, spot_direction, "
        "its cone and distance laws' fields (GL's: spot_exponent, spot_cutoff, constant/linear/quadratic_attenuation), "
        "stands_in_for"
    )
    shapes: list[Shape]


class SceneResult(_Model):
    stem: str = Field(description="the scene file's stem")
    name: str
    description: str
    file: str | None
    scene_hash: str = Field(description="digest of everything that determines the renders")
    resolution: tuple[int, int]
    spp: int = Field(description="samples per pixel of the physical render (reached, with --target-error)")
    seed: int
    physical_total_relative_stderr: float | None = Field(
        description="median over the pixels that see a surface of the physical total's stderr / mean"
    )
    physical_options: PhysicalOptionsResult
    parameters: SceneParameters
    mapping_notes: list[str] = Field(description="what the physical side cannot reproduce")
    equivalence: EquivalenceResult
    opengl: OpenGLCheck = Field(description="the kernel's image against real OpenGL's (Mesa)")
    metrics: dict[str, TermMetrics] | None = Field(
        description="per GL term, over the pixels that see a lit surface (not an emitter); null when withheld"
    )
    emitter_pixels: EmitterPixels | None = Field(
        description="the pixels that see an emitter directly, apart; null when none is seen or when withheld"
    )
    falloff: list[FalloffAnalysis] = Field(description="per positional light that lights something")
    ladder: Ladder | None = Field(description="null when withheld")
    calibration: Calibration | None = Field(description="null when withheld")
    summary: str | None = Field(description="what dominates the difference, from the numbers; null when withheld")
    withheld: str | None = Field(description="why metrics, falloff and ladder are absent, or null")
    seconds: float = Field(description="wall time of the scene")


class Settings(_Model):
    """The run's options."""

    spp: int
    seed: int
    resolution: tuple[int, int] | None = Field(description="override, or null")
    shading: str | None
    specular: str | None
    spot: str
    variant: str
    target_error: float | None = Field(description="--target-error, or null")
    time_budget: float | None = Field(description="--time-budget in seconds per scene, or null")


class Results(_Model):
    """The whole document: schema, provenance, conventions and one entry per scene, in the order run."""

    model_config = ConfigDict(title="bench-results", populate_by_name=True)

    schema_: Literal["bench-results/3"] = Field(alias="schema")
    created: str = Field(description="ISO 8601 UTC time of the run")
    software: dict[str, str] = Field(description="versions of everything that shapes the numbers, and the variant")
    settings: Settings
    conventions: dict[str, str] = Field(description="every convention behind the metrics, as text")
    scenes: list[SceneResult]
