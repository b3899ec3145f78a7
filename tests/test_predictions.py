"""Predictions by hand: each default scene's headline figures from its parameters, in NumPy closed forms.

What is predicted (``tests/handcalc.py`` holds the hand calculation, written from the GL 2.1 specification
(section 2.14.1) and the mapping's derivation, not from ``bench.gl`` / ``bench.laws.gl`` / ``bench.physical``):

* GL's images: OpenGL 2.1's lighting equation (section 2.14.1) evaluated in float64 and world space at the
  G-buffer's hit points (per fragment) or at the mesh vertices and interpolated with the hit's barycentrics
  (per vertex), every term: emission, global and per-light ambient, diffuse, Blinn-Phong or reflect-Phong
  specular, attenuation, spot, two-sided lighting, separate specular, clamping.
* The physical side's deterministic parts in closed form: emitters seen directly, and the direct light of
  the delta lights (intensity pi Ld, 1/d^2, GL's spot profile) through Lambert kd / pi and the normalised
  modified Phong lobe, with shadows from ``bench.gl.gbuffer.light_visibility`` (geometry).
* The error ladder's GL and convention rungs (GL as configured ... physical 1/d^2 falloff): each a GL image
  of a changed scene, with the light-units scales u_i = <L_q, L_p> / <L_q, L_q> computed by hand.
* The as-configured total bias: GL's mean by hand against a physical total made of the closed-form
  emission and direct light plus, taken from the pipeline's render, its Monte Carlo environment
  (``physical['ambient']``) and indirect light (``physical['indirect']``).
* The calibrated figures: the NNLS light and ambient scales (scipy's nnls on the hand-computed GL images
  against the pipeline's physical total - emission) and the calibrated total bias.
* Scaling: geometry, camera and light positions times 2.  With only lights whose physical light falls as
  1/d^2 under the scaling and whose GL attenuation is constant (1, 0, 0) or pure 1/d^2 (0, 0, k), the
  physical image falls to 1/4 exactly (interreflections too: form factors do not change with scale), GL's
  as-configured image of a (1, 0, 0) light does not change, so GL / physical grows 4x, and every calibrated
  figure that is scale free (bias %, per-channel bias, the noise-corrected MSE relative to the mean squared,
  CIEDE2000 of the normalised images) stays, while the scales g become g / 4 (1, 0, 0) or stay (0, 0, k).
  (Not scale free by construction: relMSE and SMAPE add 0.01, PSNR clamps to [0, 1].)  A global ambient
  breaks the invariance, as does an attenuation with kc or kl and kq > 0: the environment's light does not
  fall with the scaling while the lamps' light does, so the NNLS fit of the scaled scene differs; for scenes
  without interreflection the scaled scene's calibrated figures are predicted by hand instead (target' =
  environment + direct / 4, fitted with the hand GL images of the scaled scene).

Every scene runs once (``run_scene`` at 48 x 48 pixels, 32 samples per pixel, seed 1).

Tolerances:

* GL images, per pixel: |hand - pipeline| <= 1e-5 + 2e-5 |hand|.  The pipeline's kernel is float32; this is
  the bound measured for float32 Mesa against a float64 evaluation of the same equation (docs, section 2:
  3e-6 at shininess 10 to 2.4e-5 at 128; the relative error of x^s grows with s).  Measured here: <= 1.1e-5
  relative (the gold teapot's highlight, shininess 51.2).
* Means of deterministic images (the ladder's rungs, the GL mean): 1e-5 relative + 1e-7 absolute, the
  ladder's own float32 allowance (``bench.analysis.ladder.ROUNDING``): a rung within it cannot change its verdict by
  rounding.  Measured: <= 3e-7 relative.
* Closed-form physical passes against Mitsuba's exact (one sample, delta light) renders, per pixel:
  1e-6 + 2e-5 |value| (Mitsuba's float32, the same argument as for GL), except at pixels where one shadow
  ray decides differently (a ray grazing a silhouette): each such pixel must be explained by flipping one
  light's visibility, and they must be rare (<= 1 % of the hit pixels).
* Monte Carlo parts: 5 standard errors of the image mean (pixels independent, a pixel's channels fully
  correlated, as ``bench.compare.stats``), plus the float32 allowance and the shadow-edge pixels' share.
  The comparison of the physical total: the pipeline's total is one render F(seed) of the lights and the
  environment (plus the exact emission); the prediction uses the closed-form direct light, ``ambient`` =
  A(seed') (the environment's direct light, another seed) and ``indirect`` = F(seed) - D(seed) (D: the direct
  light of lights and environment, the same seed), so prediction - pipeline = D_exact + A(seed') - D(seed),
  with standard error at most sqrt((se_F + se_I)^2 + se_A^2) as D = F - I.  D(seed) samples one emitter per
  path, so se_F dominates: the test resolves 0.3-4 % of the physical mean (eight lights: the most).
* Calibrated scales: a first-order bound of the NNLS solution's response to the images' 2e-5 relative
  float32 error (``handcalc.scale_tolerance``); the calibrated bias: that response through the image means.
* Scaling: noise of the calibrated figures from a parametric bootstrap with refit
  (``handcalc.calibrated_noise``), 5 sigma of the two runs combined, plus the float32 allowance.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

import handcalc as hc
import numpy as np
import pytest

from bench.analysis.ladder import AREA_LIGHT, STEPS, error_ladder
from bench.gl import emitter_pixels, light_visibility, render_gbuffer, shade_image
from bench.gl.gbuffer import GBuffer
from bench.physical import render_terms
from bench.run.scene import SceneRun, run_scene
from bench.scene import Camera, LightModel, Material, Scene, Shape, load_scene, scene_from_dict, with_overrides
from bench.scene.geometry import TriangleMesh
from bench.scene.mitsuba import geometry_scene, scene_meshes
from bench.scene.standins import STAND_IN_OFFSET, stand_in_light

SCENE_DIR = Path(__file__).resolve().parents[1] / "scenes"
STEMS = sorted(p.stem for p in SCENE_DIR.glob("*.toml"))
RESOLUTION = (48, 48)
SPP = 32
SEED = 1

GL_RTOL, GL_ATOL = 2e-5, 1e-5  # float32 kernel vs float64 hand calculation, per pixel (docs, section 2)
MEAN_RTOL, MEAN_ATOL = 1e-5, 1e-7  # a deterministic image mean (bench.analysis.ladder.ROUNDING)
PASS_RTOL, PASS_ATOL = 2e-5, 1e-6  # Mitsuba's exact direct-light passes vs the closed form, per pixel
SHADOW_EDGE_SHARE = 0.01  # at most this share of hit pixels may see one shadow ray decide differently
Z = 5.0  # standard errors allowed for a Monte Carlo difference


@dataclass(frozen=True)
class Case:
    """One scene: the pipeline's run and the geometry the hand calculation starts from."""

    scene: Scene
    run: SceneRun
    gb: GBuffer
    meshes: list[TriangleMesh]
    visibility: np.ndarray  # (N, L) light_visibility at the hit pixels
    lit: np.ndarray  # the pixels of the headline figures: they see a surface whose GL emission is 0

    @property
    def hit(self) -> np.ndarray:
        return self.gb.hit


def make_case(scene: Scene, stem: str) -> Case:
    run = run_scene(scene, stem, spp=SPP, seed=SEED)
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    hit = gb.hit
    vis = light_visibility(geometry_scene(meshes)[0], gb.position[hit], gb.geometric_normal[hit], list(scene.lights))
    lit = hit & ~hc.gl_image(scene, gb, meshes)["emission"].any(axis=-1)  # an emitter's own pixels are apart
    return Case(scene, run, gb, meshes, vis, lit)


@functools.cache
def default_case(stem: str) -> Case:
    """A default scene at RESOLUTION, SPP and SEED, run once per test session."""
    return make_case(with_overrides(load_scene(SCENE_DIR / f"{stem}.toml"), resolution=RESOLUTION), stem)


@pytest.fixture(scope="module", params=STEMS)
def case(request) -> Case:
    return default_case(request.param)


def mean(img: np.ndarray, hit: np.ndarray) -> float:
    return hc.image_mean(np.asarray(img, dtype=np.float64), hit)


def mean_allowance(*values: float) -> float:
    return MEAN_RTOL * max(abs(v) for v in values) + MEAN_ATOL


# -------------------------------------------------------------------------------------------------------------
# GL's images


def assert_gl_images_match(mine: dict, pipeline: dict, hit: np.ndarray, what: str) -> None:
    for term in hc.TERMS:
        a, b = mine[term], np.asarray(pipeline[term], dtype=np.float64)
        assert np.all(b[~hit] == 0.0), f"{what} {term}: pixels that see nothing must be black"
        err = np.abs(a - b)[hit]
        limit = GL_ATOL + GL_RTOL * np.abs(a[hit])
        worst = np.unravel_index(np.argmax(err - limit), err.shape)
        assert np.all(err <= limit), f"{what} {term}: hand {a[hit][worst]} vs pipeline {b[hit][worst]}"


def test_gl_images_by_hand(case):
    """Every GL term image of the scene as configured, per pixel, to float32 tolerance."""
    mine = hc.gl_image(case.scene, case.gb, case.meshes)
    assert_gl_images_match(mine, case.run.gl, case.hit, case.run.stem)


def test_gl_switches_no_default_scene_uses():
    """Separate specular, a spot on a directional light, per-fragment two-sided lighting with a back material,
    reflect-Phong with a local viewer, per-light ambient under a spot, shininess 0: the same equation by hand."""
    scene = scene_from_dict(
        {
            "name": "switches",
            "camera": {"eye": [0.5, 2.0, 4.0], "target": [0.0, 0.3, 0.0], "fov": 45.0, "resolution": [40, 32]},
            "light_model": {"ambient": [0.3, 0.2, 0.1], "two_side": True, "separate_specular": True,
                            "specular": "phong", "local_viewer": True},
            "lights": [
                {"position": [0.2, 1.0, 0.5, 0.0], "spot_direction": [-0.1, -1.0, -0.4], "spot_cutoff": 60.0,
                 "spot_exponent": 3.0, "diffuse": [0.9, 0.8, 0.7], "specular": [1.0, 1.0, 1.0]},
                {"position": [-0.8, 1.5, 1.2, 1.0], "spot_direction": [0.4, -1.0, -0.5], "spot_cutoff": 40.0,
                 "spot_exponent": 2.0, "ambient": [0.2, 0.1, 0.3], "diffuse": [0.6, 0.7, 1.0],
                 "specular": [0.8, 0.9, 1.0], "constant_attenuation": 0.3, "linear_attenuation": 0.2,
                 "quadratic_attenuation": 0.4},
            ],
            "shapes": [
                {"type": "rectangle", "rotate": [1.0, 0.0, 0.0, -90.0], "scale": 2.0,
                 "material": {"ambient": [0.4, 0.4, 0.4], "diffuse": [0.7, 0.6, 0.5], "specular": [0.9, 0.9, 0.9],
                              "shininess": 0.0}},
                {"type": "rectangle", "translate": [0.3, 0.6, 0.2], "rotate": [0.0, 1.0, 0.0, 150.0],
                 "scale": [0.6, 0.5, 1.0],
                 "material": {"diffuse": [0.9, 0.1, 0.1], "specular": [0.5, 0.5, 0.5], "shininess": 12.0,
                              "emission": [0.1, 0.0, 0.0]},
                 "back_material": {"ambient": [0.1, 0.3, 0.1], "diffuse": [0.1, 0.2, 0.9],
                                   "specular": [0.7, 0.7, 0.7], "shininess": 40.0, "emission": [0.0, 0.05, 0.1]}},
            ],
        }
    )  # fmt: skip
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    assert (~gb.front_facing & gb.hit).any() and (gb.front_facing & gb.hit).any()
    for shading in ("fragment", "vertex"):
        s = hc.with_model(scene, shading=shading)
        assert_gl_images_match(hc.gl_image(s, gb, meshes), shade_image(s, gb, meshes=meshes), gb.hit, shading)


# -------------------------------------------------------------------------------------------------------------
# The physical side's closed forms


def shadow_edge_pairs(case: Case) -> np.ndarray:
    """(N, L) pixel-light pairs where Mitsuba's shadow ray decided differently from light_visibility.

    Found from the exact one-sample renders of the two lobes: a pixel that disagrees with the closed form is
    explained by flipping one light's visibility (the test fails on one that is not).
    """
    scene, hit, vis = case.scene, case.hit, case.visibility
    flips = np.zeros(vis.shape, dtype=bool)
    for part in ("diffuse", "specular"):
        c = hc.direct_contributions(scene, case.gb, part, part)
        mine = (vis[:, :, None] * c).sum(axis=1)
        ref = case.run.physical[part].mean[hit]
        bad = np.any(np.abs(mine - ref) > PASS_ATOL + PASS_RTOL * np.abs(ref), axis=1)
        for k in np.flatnonzero(bad):
            flipped = mine[k][None, :] + (1.0 - 2.0 * vis[k])[:, None] * c[k]  # (L, 3): light i's ray flipped
            ok = np.all(np.abs(flipped - ref[k]) <= PASS_ATOL + PASS_RTOL * np.abs(ref[k]), axis=1)
            assert ok.any(), f"{case.run.stem} {part}: pixel {k}: hand {mine[k]} vs Mitsuba {ref[k]}"
            flips[k, np.argmax(ok)] = True
    return flips


def test_physical_closed_forms(case):
    """Emission seen directly, and each lobe's direct light (pi Ld through kd, pi Ls through ks), per pixel."""
    hit = case.hit
    emission = hc.physical_emission(case.scene, case.gb)
    ref = case.run.physical["emission"].mean
    assert np.all(np.abs(emission - ref) <= PASS_ATOL + PASS_RTOL * np.abs(emission))
    flips = shadow_edge_pairs(case)
    assert flips.any(axis=1).sum() <= SHADOW_EDGE_SHARE * hit.sum()


# -------------------------------------------------------------------------------------------------------------
# The error ladder


def ladder_by_hand(case: Case) -> tuple[list[float], np.ndarray]:
    """The means of the rungs 'GL as configured' ... 'physical 1/d^2 falloff', and the light units u_i."""
    scene, gb, meshes, hit = case.scene, case.gb, case.meshes, case.hit
    scenes = [scene, hc.with_model(scene, clamp=False)]
    scenes.append(hc.with_model(scenes[-1], shading="fragment"))
    scenes.append(hc.with_model(scenes[-1], local_viewer=True))
    for change in (hc.one_colour_per_light, hc.no_per_light_ambient, hc.energy_rescale, hc.ambient_reflectance):
        scenes.append(change(scenes[-1]))
    conventional = scenes[-1]
    physical_lights = hc.inverse_square(conventional).lights
    units = []
    for light, physical_light in zip(conventional.lights, physical_lights):
        q = hc.light_image(conventional, light, gb, meshes)[hit].reshape(-1)
        p = hc.light_image(conventional, physical_light, gb, meshes)[hit].reshape(-1)
        units.append(1.0 if light.position[3] == 0.0 or not q.any() else float(q @ p / (q @ q)))
    scenes.append(hc.scaled_lights(conventional, units))
    scenes.append(hc.inverse_square(conventional))
    images = [hc.gl_image(s, gb, meshes) for s in scenes]
    rungs = [images[0]["total"]] + [hc.unclamped_sum(img) for img in images[1:]]
    return [mean(r, case.lit) for r in rungs], np.asarray(units)  # the headline's pixels; the units fit every hit


def test_ladder_rungs_by_hand(case):
    """GL's own rungs, the conventions' rungs and the 1/d^2 rung: values, contributions and light units."""
    values, units = ladder_by_hand(case)
    ladder = case.run.result.ladder
    steps = ladder.steps[: len(values)]
    assert [s.name for s in steps] == list(STEPS[: len(values)])
    np.testing.assert_allclose(ladder.light_units, units, rtol=MEAN_RTOL, atol=1e-9)
    for k, step in enumerate(steps):
        contribution = values[k] - values[k - 1] if k else 0.0
        assert step.value == pytest.approx(values[k], abs=mean_allowance(values[k])), step.name
        allowed = mean_allowance(values[k], values[k - 1] if k else values[k])
        assert step.contribution == pytest.approx(contribution, abs=allowed), step.name
        assert step.stderr == 0.0


# -------------------------------------------------------------------------------------------------------------
# The as-configured bias


def test_as_configured_total_bias_by_hand(case):
    """bias = 100 (mean GL - mean physical) / mean physical, GL by hand, the physical total part by hand.

    Closed form: GL's total; the physical emission and direct light.  From the render: the environment light
    (``physical['ambient']``) and the indirect light (``physical['indirect']``).
    """
    scene, gb, hit, phys = case.scene, case.gb, case.lit, case.run.physical  # over the pixels that see a lit surface
    gl = mean(hc.gl_image(scene, gb, case.meshes)["total"], hit)
    closed = hc.physical_emission(scene, gb) + hc.physical_direct(scene, gb, case.visibility)
    predicted = mean(closed + phys["ambient"].mean + phys["indirect"].mean, hit)
    pipeline = mean(phys["total"].mean, hit)

    se = [hc.mean_stderr(phys[t].stderr, hit) for t in ("total", "indirect", "ambient")]
    sigma = float(np.hypot(se[0] + se[1], se[2]))
    edge = shadow_edge_pairs(case)
    edge_share = float(np.abs(hc.direct_contributions(scene, gb))[edge].sum() / (3 * hit.sum()))
    allowed = Z * sigma + mean_allowance(predicted) + edge_share
    assert predicted == pytest.approx(pipeline, abs=allowed)

    bias = 100.0 * (gl - predicted) / predicted
    reported = case.run.result.metrics["total"].bias_percent.value
    allowed_bias = 100.0 * (gl * allowed / (predicted * pipeline) + mean_allowance(gl) / pipeline)
    assert reported == pytest.approx(bias, abs=allowed_bias)


# -------------------------------------------------------------------------------------------------------------
# The calibrated figures


def calibration_columns(scene: Scene, gb, meshes) -> list[np.ndarray]:
    """Each light's GL image (unclamped, as configured otherwise) and the global ambient image, last."""
    return [hc.light_image(scene, light, gb, meshes) for light in scene.lights] + [
        hc.global_ambient_image(scene, gb, meshes)
    ]


def test_calibrated_figures_by_hand(case):
    """The NNLS scales of the lights and the global ambient, and the calibrated total bias."""
    scene, gb, meshes, hit, phys = case.scene, case.gb, case.meshes, case.lit, case.run.physical  # lit surfaces
    columns = calibration_columns(scene, gb, meshes)
    target = phys["total"].mean - phys["emission"].mean
    g = hc.nnls_scales(columns, target, hit)
    tolerance = hc.scale_tolerance(columns, g, target, hit, GL_RTOL) + 1e-9 * np.abs(g) + 1e-12

    calibration = case.run.result.calibration
    reported = np.array([light.scale for light in calibration.lights] + [calibration.ambient.scale])
    used = [bool(np.any(c[hit] != 0)) for c in columns]
    assert [light.lights_anything for light in calibration.lights] == used[:-1]
    assert np.all(np.abs(reported - g) <= tolerance), f"hand {g} vs pipeline {reported} (allowed {tolerance})"

    calibrated = hc.with_global_ambient_scale(hc.scaled_lights(scene, g[:-1]), g[-1])
    gl = mean(hc.gl_image(calibrated, gb, meshes)["total"], hit)
    physical = mean(phys["total"].mean, hit)
    bias = 100.0 * (gl - physical) / physical
    moved = sum(t * mean(np.abs(c), hit) for t, c in zip(tolerance, columns))
    allowed = 100.0 * (moved + mean_allowance(gl)) / physical
    assert calibration.metrics["total"].bias_percent.value == pytest.approx(bias, abs=allowed)


# -------------------------------------------------------------------------------------------------------------
# Scaling the scene by 2


def scaled(scene: Scene, k: float = 2.0) -> Scene:
    """Geometry (translate, radius, scale), camera eye and target and positional lights' positions times k."""

    def times(v):
        return tuple(k * c for c in v)

    camera = dataclasses.replace(scene.camera, eye=times(scene.camera.eye), target=times(scene.camera.target))
    lights = tuple(
        light
        if light.position[3] == 0.0
        else dataclasses.replace(light, position=(*times(light.position[:3]), light.position[3]))
        for light in scene.lights
    )
    shapes = tuple(
        dataclasses.replace(
            shape,
            translate=times(shape.translate),
            radius=k * shape.radius if shape.type == "sphere" else shape.radius,
            scale=shape.scale if shape.type == "sphere" else times(shape.scale),
        )
        for shape in scene.shapes
    )
    return dataclasses.replace(scene, camera=camera, lights=lights, shapes=shapes)


def columns_of(case: Case) -> list[np.ndarray]:
    return calibration_columns(case.scene, case.gb, case.meshes)


def figures_of(case: Case, columns=None) -> tuple[dict, dict]:
    """Calibrated figures by hand of a per-fragment case against its own physical total, and their noise."""
    scene, hit, phys = case.scene, case.hit, case.run.physical
    columns = columns_of(case) if columns is None else columns
    args = (phys["emission"].mean, columns, phys["total"].mean)
    figures = hc.calibrated_figures(*args, hit, scene.light_model.clamp, phys["total"].stderr)
    noise = hc.calibrated_noise(*args, phys["total"].stderr, hit, scene.light_model.clamp, SEED)
    return figures, noise


SCALE_FREE = ("bias_percent", "relative_mse_corrected", "channel_bias_percent")


def rescaled(figures: dict, factors: dict) -> dict:
    """The figures named in ``factors``, each times its factor."""
    return {key: figures[key] * factor for key, factor in factors.items()}


def assert_figures_close(a: dict, b: dict, noise_a: dict, noise_b: dict, keys, what: str) -> None:
    """Within Z standard errors of the two combined, plus float32 rounding of the ratios the figures are.

    A bias % is 100 (G / T - 1), so its rounding scales with 100 + bias; the other figures with themselves.
    """
    for key in keys:
        x, y = np.asarray(a[key], dtype=np.float64), np.asarray(b[key], dtype=np.float64)
        size = np.abs(x) + (100.0 if "bias" in key else 0.0)
        allowed = Z * np.hypot(noise_a[key], noise_b[key]) + 4 * MEAN_RTOL * size + 1e-12
        assert np.all(np.abs(x - y) <= allowed), f"{what} {key}: {x} vs {y} (allowed {allowed})"


def assert_reported(case: Case, figures: dict, columns: list[np.ndarray]) -> None:
    """The pipeline's calibrated figures are the hand calculation's, given its own render.

    The scales within ``handcalc.scale_tolerance``; the bias, RMSE and residual within what those scales
    and the images' float32 error move them.
    """
    hit, calibration = case.hit, case.run.result.calibration
    target = case.run.physical["total"].mean - case.run.physical["emission"].mean
    g = figures["scales"]
    tolerance = hc.scale_tolerance(columns, g, target, hit, GL_RTOL) + 1e-9 * np.abs(g) + 1e-12
    reported = np.array([light.scale for light in calibration.lights] + [calibration.ambient.scale])
    assert np.all(np.abs(reported - g) <= tolerance), f"hand {g} vs pipeline {reported} (allowed {tolerance})"
    physical = mean(case.run.physical["total"].mean, hit)
    fit = sum((gi * c for gi, c in zip(g, columns)), np.zeros_like(target))
    moved = sum(t * np.sqrt(np.mean(c[hit] ** 2)) for t, c in zip(tolerance, columns))
    moved += GL_RTOL * np.sqrt(np.mean(fit[hit] ** 2)) + GL_ATOL
    total = calibration.metrics["total"]
    assert total.bias_percent.value == pytest.approx(figures["bias_percent"], abs=100 * moved / physical)
    assert total.rmse.value == pytest.approx(figures["rmse"], abs=moved)
    assert calibration.residual_rms == pytest.approx(figures["residual_rms"], abs=moved)


def sphere_scene(k: float) -> Scene:
    """One unattenuated point light over a convex sphere, black ambient: no indirect light, nothing clamps."""
    return scene_from_dict(
        {
            "name": f"sphere x{k:g}",
            "camera": {"eye": [0.0, 0.0, 5.0 * k], "target": [0.0, 0.0, 0.0], "fov": 40.0, "resolution": [48, 48]},
            "light_model": {"ambient": [0.0, 0.0, 0.0]},
            "lights": [{"position": [2.0 * k, 2.0 * k, 3.0 * k, 1.0], "diffuse": [1.0, 0.9, 0.8],
                        "specular": [1.0, 0.9, 0.8]}],
            "shapes": [{"type": "sphere", "radius": 1.0 * k,
                        "material": {"diffuse": [0.6, 0.5, 0.4], "specular": [0.3, 0.3, 0.3], "shininess": 16.0}}],
        }
    )  # fmt: skip


@functools.cache
def sphere_cases() -> tuple[Case, Case]:
    return make_case(sphere_scene(1.0), "sphere"), make_case(sphere_scene(2.0), "sphere x2")


def test_scaling_an_unattenuated_light_over_a_sphere():
    """GL / physical of an unattenuated light grows by exactly 4; every calibrated figure stays, g becomes g/4."""
    one, two = sphere_cases()
    assert dataclasses.replace(scaled(one.scene), name=two.scene.name) == two.scene
    assert np.array_equal(one.hit, two.hit)
    hit = one.hit
    # the premises: nothing but the direct light (a convex sphere, a black environment), and nothing clamps
    for c in (one, two):
        assert mean(np.abs(c.run.physical["indirect"].mean), hit) <= 1e-5 * mean(c.run.physical["total"].mean, hit)
        assert np.all(c.run.physical["ambient"].mean == 0)
        assert c.run.gl["total"].max() < 1.0
    # GL does not change, the physical image falls to 1/4
    for term in hc.TERMS:
        np.testing.assert_allclose(two.run.gl[term], one.run.gl[term], rtol=GL_RTOL, atol=GL_ATOL)
    for term in ("diffuse", "specular", "total"):
        a, b = one.run.physical[term], two.run.physical[term]
        limit = Z * np.hypot(a.stderr / 4, b.stderr) + PASS_ATOL + PASS_RTOL * np.abs(b.mean)
        assert np.all(np.abs(b.mean - a.mean / 4)[hit] <= limit[hit]), term
    # as configured: (bias' + 100) = 4 (bias + 100), each lit term and the total
    for term in ("diffuse", "specular", "total"):
        b1, b2 = one.run.result.metrics[term].bias_percent, two.run.result.metrics[term].bias_percent
        allowed = Z * np.hypot(4 * b1.stderr, b2.stderr) + 4 * MEAN_RTOL * (b2.value + 100)
        assert b2.value + 100 == pytest.approx(4 * (b1.value + 100), abs=allowed), term
    # calibrated: every scale-free figure unchanged; the light's scale and the fit's residual fall to 1/4
    (f1, n1), (f2, n2) = figures_of(one), figures_of(two)
    assert_reported(one, f1, columns_of(one))
    assert_reported(two, f2, columns_of(two))
    assert f1["max_total"] < 1.0 and f2["max_total"] < 1.0  # the calibrated GL image does not clamp
    assert_figures_close(f1, f2, n1, n2, SCALE_FREE, "x2")
    quarter = {"scales": np.array([0.25, 1.0]), "residual_rms": 0.25}  # the black ambient's column keeps g = 1
    assert_figures_close(rescaled(f1, quarter), f2, rescaled(n1, quarter), n2, quarter, "x2")
    for name in ("ciede2000_mean", "ciede2000_p95"):
        m1, m2 = (c.run.result.calibration.metrics["total"] for c in (one, two))
        x, y = getattr(m1, name), getattr(m2, name)
        assert y.value == pytest.approx(x.value, abs=Z * np.hypot(x.stderr, y.stderr) + 1e-4 * x.value), name


def floor_scene(k: float) -> Scene:
    """A sphere over a floor and a cube: interreflections and shadows, two lights with scale-free falloff
    ((1, 0, 0) and (0, 0, 0.5)), no global ambient, no emission."""
    return scaled(
        scene_from_dict(
            {
                "name": "floor",
                "camera": {"eye": [0.5, 2.5, 4.5], "target": [0.0, 0.5, 0.0], "fov": 45.0, "resolution": [48, 48]},
                "light_model": {"ambient": [0.0, 0.0, 0.0]},
                "lights": [
                    {"position": [1.5, 3.0, 2.0, 1.0], "diffuse": [0.8, 0.8, 0.7], "specular": [0.8, 0.8, 0.7]},
                    {"position": [-2.0, 1.5, 1.0, 1.0], "diffuse": [0.3, 0.4, 1.0], "specular": [0.3, 0.4, 1.0],
                     "constant_attenuation": 0.0, "quadratic_attenuation": 0.5},
                ],
                "shapes": [
                    {"type": "rectangle", "rotate": [1.0, 0.0, 0.0, -90.0], "scale": 3.0,
                     "material": {"diffuse": [0.7, 0.7, 0.7], "specular": [0.2, 0.2, 0.2], "shininess": 10.0}},
                    {"type": "sphere", "radius": 0.7, "translate": [-0.3, 0.7, 0.0],
                     "material": {"diffuse": [0.8, 0.3, 0.2], "specular": [0.3, 0.3, 0.3], "shininess": 30.0}},
                    {"type": "cube", "translate": [1.0, 0.4, -0.5], "scale": 0.4,
                     "material": {"diffuse": [0.2, 0.6, 0.3], "specular": [0.1, 0.1, 0.1], "shininess": 5.0}},
                ],
            }
        ),
        k,
    )  # fmt: skip


def test_scaling_several_shapes_without_ambient():
    """Interreflected light falls by 1/4 too: calibrated figures unchanged within noise; GL's (1, 0, 0) light
    keeps its image and its scale becomes g / 4, the (0, 0, 0.5) light's image falls by 1/4 and its scale stays."""
    one, two = make_case(floor_scene(1.0), "floor"), make_case(floor_scene(2.0), "floor x2")
    assert np.array_equal(one.hit, two.hit)
    hit = one.hit
    assert mean(one.run.physical["indirect"].mean, hit) > 10 * hc.mean_stderr(one.run.physical["indirect"].stderr, hit)
    l1, l2 = (calibration_columns(c.scene, c.gb, c.meshes) for c in (one, two))
    np.testing.assert_allclose(l2[0], l1[0], rtol=GL_RTOL, atol=GL_ATOL)
    np.testing.assert_allclose(l2[1], l1[1] / 4, rtol=GL_RTOL, atol=GL_ATOL)
    # the physical image falls to 1/4 within noise
    p1, p2 = (mean(c.run.physical["total"].mean, hit) for c in (one, two))
    s1, s2 = (hc.mean_stderr(c.run.physical["total"].stderr, hit) for c in (one, two))
    assert p2 == pytest.approx(p1 / 4, abs=Z * np.hypot(s1 / 4, s2) + mean_allowance(p2))
    # as configured: GL' (by hand) against physical / 4
    gl2 = mean(hc.gl_image(two.scene, two.gb, two.meshes)["total"], hit)
    predicted = 100 * (gl2 - p1 / 4) / (p1 / 4)
    allowed = 100 * gl2 / (p1 / 4) ** 2 * (Z * np.hypot(s1 / 4, s2) + mean_allowance(p2))
    assert two.run.result.metrics["total"].bias_percent.value == pytest.approx(predicted, abs=allowed)
    # calibrated
    (f1, n1), (f2, n2) = figures_of(one, l1), figures_of(two, l2)
    assert_reported(one, f1, l1)
    assert_reported(two, f2, l2)
    assert f1["max_total"] < 1.0 and f2["max_total"] < 1.0  # the calibrated GL image does not clamp
    assert_figures_close(f1, f2, n1, n2, SCALE_FREE, "x2")
    change = {"scales": np.array([0.25, 1.0, 1.0]), "residual_rms": 0.25}  # (1, 0, 0), (0, 0, 0.5), black ambient
    assert_figures_close(rescaled(f1, change), f2, rescaled(n1, change), n2, change, "x2")


@pytest.mark.parametrize("stem", ["point-sphere", "spot-square"])
def test_scaling_with_ambient_predicted_by_hand(stem):
    """With a global ambient the calibrated figures are not scale free: the environment's light stays while the
    lamp's falls to 1/4.  Both scenes have no interreflection (a convex sphere, a plane), so the scaled target is
    predicted by hand from the unscaled scene, environment (its render) + closed-form direct light / 4, and
    fitted with the hand GL images of the scaled scene (spot-square's attenuation (0.2, 0.1, 0.25) changes shape)."""
    one = default_case(stem)
    two = make_case(scaled(one.scene), f"{stem} x2")
    assert np.array_equal(one.hit, two.hit)
    hit, phys = one.hit, one.run.physical
    # the premise: no interreflection (up to a few rays sampled about the shading normal into their own facet)
    assert mean(np.abs(phys["indirect"].mean), hit) <= 1e-5 * mean(phys["total"].mean, hit)
    assert np.all(phys["emission"].mean == 0)
    direct = hc.physical_direct(one.scene, one.gb, one.visibility)
    target = phys["ambient"].mean + phys["indirect"].mean + direct / 4
    columns = calibration_columns(two.scene, two.gb, two.meshes)
    clamp = one.scene.light_model.clamp
    zero = np.zeros_like(target)
    predicted = hc.calibrated_figures(zero, columns, target, hit, clamp, phys["ambient"].stderr)
    noise = hc.calibrated_noise(zero, columns, target, phys["ambient"].stderr, hit, clamp, SEED)
    figures, pipeline_noise = figures_of(two, columns)
    assert_reported(two, figures, columns)
    keys = ("scales", "bias_percent", "relative_mse_corrected", "channel_bias_percent")
    assert_figures_close(predicted, figures, noise, pipeline_noise, keys, stem)
    # and the naive prediction (the unscaled scales / 4) is not what happens
    unscaled, unscaled_noise = figures_of(one)
    g, g4 = figures["scales"][0], unscaled["scales"][0] / 4
    assert abs(g - g4) > Z * np.hypot(pipeline_noise["scales"][0], unscaled_noise["scales"][0] / 4)


# -------------------------------------------------------------------------------------------------------------
# An area light against its point stand-in


def test_square_emitter_against_its_stand_in_to_the_near_field_term():
    """GL's stand-in (a cos^1 spot of Ke A / pi) and the path tracer's direct light from the square it stands in for
    differ by the near-field term of ``hc.square_over_point``: (a^2 / 3)(2 s^2 - h^2) / R^4.

    A square of side a = 0.25 at height h = 1 above a grey floor.  Predicted: the path-traced direct light =
    GL's stand-in image (by the kernel: it is the mapping's point light, proven equal by the self-check) times
    the distance change of the stand-in's offset (h^2 / R^4 over h'^2 / R'^4) times the bracket.  Compared over
    the pixels near the axis (s < 0.4 h, where the bracket is about 1 - 2 %) and far from it (s > 0.9 h, about
    + 0.5 %): within Z standard errors of the mean plus the O((a/h)^4) remainder (5e-4 relative) and float32
    rounding; and without the bracket the near-axis prediction fails, so the test sees the term.
    """
    a, h, L = 0.25, 1.0, 10.0
    floor = Shape(type="rectangle", name="floor", rotate=(1.0, 0.0, 0.0, -90.0), scale=(3.0, 3.0, 1.0),
                  material=Material(ambient=(0, 0, 0), diffuse=(0.5, 0.5, 0.5)))  # fmt: skip
    glow = Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), emission=(L, L, L))
    lamp = Shape(type="rectangle", name="lamp", rotate=(1.0, 0.0, 0.0, 90.0), scale=(a / 2, a / 2, 1.0),
                 translate=(0.0, h, 0.0), material=glow)  # fmt: skip
    bare = Scene("square", Camera(eye=(0.0, 2.2, 2.2), target=(0.0, 0.0, 0.0), fov=60.0, resolution=(64, 64)),
                 (), LightModel(ambient=(0, 0, 0)), (floor, lamp))  # fmt: skip
    meshes = scene_meshes(bare)
    offset = STAND_IN_OFFSET * 6.0
    stand_in = stand_in_light("lamp", lamp.material.emission, meshes[1].positions, meshes[1].faces, offset)
    scene = dataclasses.replace(bare, lights=(stand_in,))
    gb = render_gbuffer(scene, meshes)
    on_floor = gb.shape_index == 0
    physical = render_terms(scene, spp=32, seed=5, meshes=meshes)
    gl = shade_image(dataclasses.replace(scene, light_model=dataclasses.replace(scene.light_model, clamp=False)),
                     gb, meshes=meshes)["diffuse"]  # fmt: skip
    p = gb.position[on_floor]
    s = np.hypot(p[:, 0], p[:, 2])
    h_light = stand_in.position[1] - p[:, 1]
    distance = (h * h / (h * h + s * s) ** 2) / (h_light**2 / (h_light**2 + s * s) ** 2)
    predicted = gl[on_floor] * (distance * hc.square_over_point(a, h, s))[:, None]
    traced, stderr = physical["area_direct"].mean[on_floor], physical["area_direct"].stderr[on_floor]
    remainder = hc.NEAR_FIELD_REMAINDER * (a / h) ** 4
    for region in (s < 0.4 * h, s > 0.9 * h):
        assert region.sum() > 50
        measured, expected = traced[region].mean(), predicted[region].mean()
        se = hc.mean_stderr(stderr[region], np.ones(len(stderr[region]), dtype=bool))
        allowed = Z * se + (remainder + 1e-5) * expected
        assert measured == pytest.approx(expected, abs=allowed)
    near = s < 0.4 * h
    far_field = (gl[on_floor] * distance[:, None])[near].mean()  # the stand-in's own prediction, no bracket
    se = hc.mean_stderr(stderr[near], np.ones(int(near.sum()), dtype=bool))
    assert abs(traced[near].mean() - far_field) > Z * se + (remainder + 1e-5) * far_field  # the same test fails

    ladder = error_ladder(scene, gb, meshes, physical, mask=gb.hit & ~emitter_pixels(scene, gb))
    (rung,) = [step for step in ladder.steps if step.name == AREA_LIGHT]
    lit = gb.hit & ~emitter_pixels(scene, gb)
    expected = (physical["area_direct"].mean[lit].sum() - gl[lit].sum()) / (3 * lit.sum())
    assert rung.kind == "physics" and rung.contribution == pytest.approx(expected, rel=1e-4, abs=1e-7)
    assert AREA_LIGHT not in [step.name for step in error_ladder(bare, gb, meshes, physical).steps]


# -------------------------------------------------------------------------------------------------------------
# An engine's law: the glTF window's rung, from the scene file alone


def test_gltf_window_rung_by_hand():
    """examples/laws/spot-square-gltf.toml at 64 x 64 (the figures docs/mapping.md quotes): the ladder's
    'local viewer' value and its 'glTF window -> 1/d^2' contribution, from the file's numbers alone.

    The floor's points are the camera's pixel-centre rays meeting y = 0 within |x|, |z| <= 2.5 (the rectangle
    of scale 2.5 turned to face up); per point GL 2.1's per-fragment Blinn-Phong with a local viewer, the
    spot's glTF cone t^2 with t = clamp((cos theta - cos 35) / (cos 20 - cos 35), 0, 1) and KHR_lights_punctual's
    window clamp(1 - (d / 8)^4, 0, 1) / d^2 (its README's recommended attenuation, unsquared).  Replacing the
    window by 1 is the rung; the mean is over the floor's pixels and the three channels.  Tolerance: the
    ladder's float32 allowance (MEAN_RTOL, MEAN_ATOL).
    """
    path = Path(__file__).parent.parent / "examples" / "laws" / "spot-square-gltf.toml"
    scene = with_overrides(load_scene(path), resolution=(64, 64))
    width, height = scene.camera.resolution
    eye, target, up = (np.array(v, dtype=np.float64) for v in (scene.camera.eye, scene.camera.target, (0, 1, 0)))
    forward = hc.unit(target - eye)
    right = hc.unit(np.cross(forward, up))
    true_up = np.cross(right, forward)
    half = np.tan(np.radians(scene.camera.fov) / 2)
    i, j = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    rays = hc.unit(forward + ((2 * i / width - 1) * half * width / height)[..., None] * right
                   + ((1 - 2 * j / height) * half)[..., None] * true_up)  # fmt: skip
    s = -eye[1] / rays[..., 1]
    p = eye + s[..., None] * rays
    floor = (s > 0) & (np.abs(p[..., 0]) <= 2.5) & (np.abs(p[..., 2]) <= 2.5)
    p = p[floor]
    (light,) = scene.lights
    to_light = np.array(light.position[:3]) - p
    d = np.linalg.norm(to_light, axis=-1)
    wi = to_light / d[:, None]  # towards the light
    n_dot_l = np.clip(wi[:, 1], 0.0, None)
    cos_theta = -(wi @ hc.unit(np.array(light.spot_direction, dtype=np.float64)))
    cos_inner, cos_outer = np.cos(np.radians(20.0)), np.cos(np.radians(35.0))
    cone = np.clip((cos_theta - cos_outer) / (cos_inner - cos_outer), 0.0, 1.0) ** 2
    window = np.clip(1 - (d / 8.0) ** 4, 0.0, 1.0)
    h = hc.unit(wi + hc.unit(eye - p))
    specular = np.where(n_dot_l > 0, np.clip(h[:, 1], 0.0, None) ** 16, 0.0)
    colour = np.array(light.diffuse[:3])  # the light's diffuse and specular colours are the same
    lit = (0.7 * n_dot_l + 0.3 * specular)[:, None] * colour * (cone / d**2)[:, None]
    ambient = 0.2 * 0.2  # the global ambient (GL's default) times the material's
    local_viewer = float(np.mean(ambient + window[:, None] * lit))
    rung = float(np.mean((1.0 - window)[:, None] * lit))

    run = run_scene(scene, path.stem, spp=4, seed=1)
    steps = {step.name: step for step in run.result.ladder.steps}
    assert steps["local viewer"].value == pytest.approx(local_viewer, rel=MEAN_RTOL, abs=MEAN_ATOL)
    assert steps["glTF window -> 1/d^2"].contribution == pytest.approx(rung, rel=MEAN_RTOL, abs=MEAN_ATOL)
    assert 2.5 < d.min() and d.max() < 4.6  # the distances docs/mapping.md quotes against the range 8
