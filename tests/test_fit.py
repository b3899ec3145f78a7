"""``run-bench fit``: derivatives of the kernel in AD mode, recovery of known parameters, and 1/d^2 found on its own.

Tolerances and where they come from:

* gradients: the loss is a mean over float32 images, so a central difference
  with step h carries a rounding error of about 1e-7 L / h and a truncation
  error of order h^2 L'''; with h = 1e-3 (relative) both stay below 1e-4 of
  the gradient, and AD is held to that (``GRADIENT_RTOL``).
* the spot cutoff: its derivative is the moving edge's, spread over a few
  pixels (``bench.gl.kernel._edge_derivative``); a finite difference over a
  step that moves the edge across many pixels measures the same thing up to
  the edge's discretisation, held to 10 %.
* recovery: a target rendered by the kernel itself is matched to float32
  precision, so the recovered values are as exact as the conditioning allows;
  the issue's bound, 1e-3 relative, leaves a factor of at least 100.
* falloff-plane: the path tracer's direct light is exact (no noise), and GL
  with attenuation (0, 0, 1) is the same light (the mapping), equal to float32
  rounding (1e-6 relative, the equivalence check's own floor): kc, kl below
  1e-5, kq within 1e-5 of 1, the loss below (1e-5)^2.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import bench  # noqa: F401  (selects the variant)
from bench.analysis.fitting.objective import Objective
from bench.analysis.fitting.parameters import default_parameters, make_parameter, parse_parameters
from bench.analysis.fitting.solve import fit_parameters
from bench.base.terms import Estimate
from bench.compare.falloff import fit_keep_constant
from bench.gl import render_gbuffer, shade_image
from bench.physical import render_terms
from bench.scene import SceneError, load_scene, scene_hash, with_overrides
from bench.scene.loader import scene_from_dict
from bench.scene.mitsuba import scene_meshes
from bench.scene.writer import scene_toml
from bench.tools.fit import main as fit_main

GRADIENT_RTOL = 1e-4
RECOVERY_RTOL = 1e-3


def _setup(name: str, resolution=(48, 48)):
    scene = with_overrides(load_scene(f"scenes/{name}.toml"), resolution=resolution)
    meshes = scene_meshes(scene)
    return scene, meshes, render_gbuffer(scene, meshes)


def _self_target(scene, gb, meshes) -> Estimate:
    """The kernel's own total of ``scene``, as a noiseless target."""
    total = shade_image(scene, gb, meshes=meshes)["total"].astype(np.float64)
    return Estimate(total, np.zeros_like(total))


def _loss(objective: Objective, v) -> float:
    return float(np.mean(objective.residuals(v) ** 2))


@pytest.fixture(scope="module")
def spot_square():
    scene, meshes, gb = _setup("spot-square")
    target_scene = dataclasses.replace(scene, lights=(dataclasses.replace(scene.lights[0], quadratic_attenuation=0.3),))
    return scene, meshes, gb, _self_target(target_scene, gb, meshes)


GRADIENT_KEYS = [
    "lights[0].diffuse",  # a scale on a colour
    "lights[0].specular.rgb",  # a colour's channels
    "lights[0].constant_attenuation",
    "lights[0].linear_attenuation",
    "lights[0].quadratic_attenuation",
    "lights[0].spot_exponent",
    "shapes[0].material.shininess",
    "shapes[0].material.specular",
    "light_model.ambient.rgb",
]


@pytest.mark.parametrize("key", GRADIENT_KEYS)
def test_gradient_matches_finite_differences(spot_square, key):
    """Reverse-mode d loss / dv and the forward-mode Jacobian against central differences of the loss, per kind."""
    scene, meshes, gb, target = spot_square
    (param,) = parse_parameters(scene, key)
    objective = Objective(scene, gb, meshes, target, "total", [param])
    v0 = param.kernel_values(param.start())
    v0 = np.where(v0 > 0.05, v0, 0.3)  # off the bound, where the loss has a slope in every channel
    loss, (grad,) = objective.gradient([v0])
    r, jac = objective.jacobian([v0])
    assert loss == pytest.approx(_loss(objective, [v0]), rel=1e-5)
    assert np.allclose(2.0 * jac.T @ r / r.size, grad, rtol=1e-4, atol=1e-7)  # the two AD modes agree
    for k in range(param.size):
        h = 1e-3 * max(abs(v0[k]), 1.0)
        up, down = v0.copy(), v0.copy()
        up[k] += h
        down[k] -= h
        fd = (_loss(objective, [up]) - _loss(objective, [down])) / (2 * h)
        assert abs(fd) > 1e-6, f"{key}[{k}]: no slope to compare"
        assert grad[k] == pytest.approx(fd, rel=GRADIENT_RTOL, abs=1e-7), f"{key}[{k}]: AD {grad[k]}, FD {fd}"


def test_cutoff_derivative_is_the_moving_edge():
    """The cutoff's derivative (the edge's, spread over a few pixels) against a difference that moves the edge."""
    scene, meshes, gb = _setup("spot-square", (128, 128))
    target = _self_target(dataclasses.replace(scene, lights=(dataclasses.replace(scene.lights[0], spot_cutoff=30.0),)),
                          gb, meshes)  # fmt: skip
    (param,) = parse_parameters(scene, "lights[0].spot_cutoff")
    objective = Objective(scene, gb, meshes, target, "total", [param])
    v0 = np.array([scene.lights[0].spot_cutoff])
    _, (grad,) = objective.gradient([v0])
    h = 1.0  # degrees: the edge crosses tens of pixels
    fd = (_loss(objective, [v0 + h]) - _loss(objective, [v0 - h])) / (2 * h)
    assert fd > 0  # the target's cone is narrower
    assert grad[0] == pytest.approx(fd, rel=0.10)


def _recover(name: str, keys: str, distant) -> None:
    scene, meshes, gb = _setup(name)
    params = parse_parameters(scene, keys)
    objective = Objective(scene, gb, meshes, _self_target(scene, gb, meshes), "total", params)
    start = [p.start(far) for p, far in zip(params, distant)]
    result = fit_parameters(objective, start)
    assert result.converged, result.message
    for p, u in zip(params, result.fitted):
        truth = np.asarray(p.configured if p.kind != "scale" else (1.0,))
        found = p.kernel_values(u)
        assert np.allclose(found, truth, rtol=RECOVERY_RTOL, atol=RECOVERY_RTOL * np.max(truth)), (p.name, found, truth)
    assert result.loss_final < 1e-10


def test_recovers_attenuation_spot_lobe_and_ambient():
    """spot-square: (kc, kl, kq), the spot exponent, the specular scale, shininess and ambient from far away."""
    scene = load_scene("scenes/spot-square.toml")
    light = scene.lights[0]
    assert (light.constant_attenuation, light.linear_attenuation, light.quadratic_attenuation) != (0, 0, 0)
    attenuation = ",".join(f"lights[0].{k}_attenuation" for k in ("constant", "linear", "quadratic"))
    keys = f"{attenuation},lights[0].spot_exponent,lights[0].specular,shapes[0].material.shininess"
    keys += ",light_model.ambient.rgb"
    distant = [(3.0,), (0.5,), (0.4,), (light.spot_exponent * 3 + 5,), (0.4, 0.4, 0.4), (48.0,), (0.6, 0.05, 0.3)]
    _recover("spot-square", keys, distant)


def test_recovers_colours_and_material():
    """point-sphere: a light's colour scale, the material's specular channels (its highlight), the ambient scale."""
    _recover(
        "point-sphere",
        "lights[0].diffuse,shapes[0].material.specular.rgb,light_model.ambient",
        [(3.0, 3.0, 3.0), (0.05, 0.9, 0.1), (0.5, 0.5, 0.5)],
    )


@pytest.fixture(scope="module")
def falloff_plane():
    scene, meshes, gb = _setup("falloff-plane", (96, 96))
    physical = render_terms(scene, 4, 0, meshes=meshes)
    assert not physical["total"].stderr.any()  # direct light only: exact, so the loss has no noise floor
    return scene, meshes, gb, physical["total"]


def test_falloff_free_fit_finds_inverse_square(falloff_plane):
    scene, meshes, gb, target = falloff_plane
    params = parse_parameters(scene, "lights[0].constant_attenuation,lights[0].linear_attenuation,"
                                     "lights[0].quadratic_attenuation")  # fmt: skip
    result = fit_parameters(Objective(scene, gb, meshes, target, "total", params))
    kc, kl, kq = (p.scene_value(u) for p, u in zip(params, result.fitted))
    assert result.converged
    assert kc < 1e-5 and kl < 1e-5 and kq == pytest.approx(1.0, abs=1e-5), (kc, kl, kq)
    assert result.loss_final < 1e-10 and result.noise_floor == 0.0


def test_falloff_fit_with_kc_held_is_the_falloff_least_squares(falloff_plane):
    """With kc = 1 the image fit is ``fit_keep_constant`` over the pixels' distances, weighted as the loss weighs them.

    For a light alone on a Lambertian plane g / f = d^2 / q(d) at every pixel, so the loss's
    residual (g - f) / sqrt(f^2 + 0.01) is sqrt(w) (ratio - 1) with w = f^2 / (f^2 + 0.01).
    """
    scene, meshes, gb, target = falloff_plane
    params = parse_parameters(scene, "lights[0].linear_attenuation,lights[0].quadratic_attenuation")
    result = fit_parameters(Objective(scene, gb, meshes, target, "total", params))
    kl, kq = (p.scene_value(u) for p, u in zip(params, result.fitted))
    light = scene.lights[0]
    _, d = light.towards(gb.position[gb.hit])
    f = target.mean[gb.hit][:, 0]
    expected = fit_keep_constant(d, f * f / (f * f + 0.01), light.constant_attenuation)
    assert kl == pytest.approx(expected.kl, rel=1e-3)
    assert kq == pytest.approx(expected.kq, rel=1e-3)


def test_defaults_say_why():
    scene = load_scene("scenes/eight-lights.toml")
    params = default_parameters(scene)
    names = [p.name for p in params]
    assert "lights[0].diffuse" in names  # directional: its colour scale
    assert "lights[1].quadratic_attenuation" in names  # positional: the attenuation
    assert "lights[0].linear_attenuation" not in names
    assert all(p.reason for p in params)
    assert "lights[6].specular" not in names  # black specular: nothing to scale


@pytest.mark.parametrize(
    "keys, message",
    [
        ("lights[5].diffuse", "the scene has 1 light(s)"),
        ("lights[0].colour", "fields that can be fitted"),
        ("lights[0].spot_cutoff.rgb", ".rgb is for colours only"),
        ("lights[0].diffuse,lights[0].diffuse", "given twice"),
        ("", "expected one or more"),
        ("shapes[0].back_material.shininess", "has no back material"),
    ],
)
def test_bad_parameter_keys(keys, message):
    scene = load_scene("scenes/spot-square.toml")
    with pytest.raises(SceneError, match=message.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        parse_parameters(scene, keys)


def test_directional_attenuation_is_refused():
    scene = load_scene("scenes/directional-cube.toml")
    with pytest.raises(SceneError, match="ignores the attenuation of a directional light"):
        make_parameter(scene, "lights[0].quadratic_attenuation")


def test_cli_writes_the_fit_and_a_scene_that_loads(tmp_path, capsys):
    out = tmp_path / "fit"
    code = fit_main(["falloff-plane", "--resolution", "32x32", "--spp", "4", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    doc = json.loads((out / "fit.json").read_text())
    assert doc["scene"] == "falloff-plane" and doc["term"] == "total" and doc["converged"]
    for key in ("parameters", "loss", "iterations", "converged", "seconds"):
        assert key in doc
    assert set(doc["loss"]) >= {"initial", "final"}
    kq = doc["parameters"]["lights[0].quadratic_attenuation"]
    assert kq["initial"] == 0.02 and kq["fitted"] == pytest.approx(1.0, abs=1e-4)
    fitted = scene_from_dict(tomllib.loads((out / "fitted.toml").read_text()), out / "fitted.toml")
    assert fitted.lights[0].quadratic_attenuation == kq["fitted"]
    assert doc["fitted_scene_hash"] == scene_hash(dataclasses.replace(fitted, name=load_scene(
        "scenes/falloff-plane.toml").name))  # fmt: skip
    calls = (out / "gl-calls.c").read_text()
    assert "glLightf(GL_LIGHT0, GL_QUADRATIC_ATTENUATION, " in calls and "0.0f);" in calls
    page = (out / "index.html").read_text()
    assert "<svg" in page and "fitted.toml" in page and "http" not in page.replace("http://www.w3.org", "")


def test_cli_bad_params_is_one_line(capsys):
    assert fit_main(["spot-square", "--params", "lights[9].diffuse"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenes/spot-square.toml" in err[0] and "lights[9].diffuse" in err[0]


@pytest.mark.parametrize("path", sorted(Path("scenes").glob("*.toml")), ids=lambda p: p.stem)
def test_every_scene_writes_back_as_itself(path, tmp_path):
    """``scene_toml`` of a scene loads back with the same hash (named materials included, e.g. teapot-gold's)."""
    scene = load_scene(path)
    text = scene_toml(scene, tmp_path / "fitted.toml")
    again = scene_from_dict(tomllib.loads(text), tmp_path / "fitted.toml")
    assert scene_hash(again) == scene_hash(scene)


def test_configured_loss_is_the_closed_form_on_falloff_plane(falloff_plane):
    """The loss the fit page leads with, recomputed from the scene file: g / f = d^2 / q(d) at every pixel there."""
    scene, meshes, gb, target = falloff_plane
    params = parse_parameters(scene, "lights[0].quadratic_attenuation")
    loss = float(np.mean(Objective(scene, gb, meshes, target, "total", params).scene_residuals() ** 2))
    light = scene.lights[0]
    _, d = light.towards(gb.position[gb.hit])
    ratio = d * d / (light.constant_attenuation + light.linear_attenuation * d + light.quadratic_attenuation * d * d)
    f = target.mean[gb.hit]  # (P, 3): the path tracer's exact direct light
    expected = float(np.mean(f**2 * (ratio[:, None] - 1.0) ** 2 / (f**2 + 0.01)))
    assert loss == pytest.approx(expected, rel=1e-5)  # float32 images against float64 distances


def test_the_fitted_falloff_plane_is_equal_not_significant(tmp_path):
    """The fit makes GL's falloff-plane the physical one (kq = 1, kc = kl = 0); the path tracer is exact there
    (standard error 0), so a difference at float32 rounding is equality, not a significant bias."""
    from bench.run.scene import run_scene

    out = tmp_path / "fit"
    assert fit_main(["falloff-plane", "--resolution", "32x32", "--spp", "4", "--out", str(out), "--quiet"]) == 0
    fitted = scene_from_dict(tomllib.loads((out / "fitted.toml").read_text()), out / "fitted.toml")
    total = run_scene(fitted, "fitted", spp=4).result.metrics["total"]
    assert total.significance.verdict == "equal", total.significance
    assert total.significance.decided_by == "every pixel within float32 rounding of an exact reference"
    assert abs(total.bias_percent.value) < 1e-3 and total.bias_percent.stderr == 0.0


def test_a_pattern_says_which_keys_it_skipped_and_why(tmp_path, capsys):
    out = tmp_path / "fit"
    assert fit_main(["eight-lights", "--params", "lights[*].quadratic_attenuation", "--resolution", "16x16",
                     "--spp", "2", "--out", str(out)]) == 0  # fmt: skip
    lines = capsys.readouterr().out.splitlines()
    directional = [i for i, light in enumerate(load_scene("scenes/eight-lights.toml").lights) if light.is_directional]
    assert directional  # eight-lights has directional lights, which have no attenuation
    for i in directional:
        assert (f"eight-lights: lights[{i}].quadratic_attenuation: skipped (lights[*].quadratic_attenuation): GL "
                "ignores the attenuation of a directional light (w = 0)") in lines  # fmt: skip


def test_the_page_says_why_a_partial_fit_ends_above_the_calibration(tmp_path):
    out = tmp_path / "fit"
    assert fit_main(["point-sphere", "--params", "lights[0].quadratic_attenuation", "--resolution", "48x48",
                     "--spp", "8", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    loss = json.loads((out / "fit.json").read_text())["loss"]
    assert loss["final"] > loss["calibrated"]  # the calibration also scales the light's colour and the ambient
    page = (out / "index.html").read_text()
    assert 'id="above-calibrated"' in page and "the calibration scales every light&#39;s colour" in page
