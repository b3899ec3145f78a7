"""A glTF-law scene run end to end: the real-OpenGL check passes, the total bias is the window's closed form, and
as the range grows without bound the bias falls into the noise and the ladder's falloff rung goes to zero.

The scene is built so that the window is the only difference between GL and physical light: a Lambert floor
(no specular, no ambient) under a point light, nothing for light to bounce from.  GL then shows
Kd Ld cos(theta) W1(d) / d^2 at each pixel centre and the path tracer Kd Ld cos(theta) / d^2 (intensity pi Ld,
``docs/mapping.md``), so the bias over the lit pixels is 100 (sum cos W1 / d^2 / sum cos / d^2 - 1), computed
here from the G-buffer's points, not from either renderer.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench.gl import render_gbuffer
from bench.run.scene import run_scene
from bench.scene import scene_from_dict
from bench.scene.mitsuba import scene_meshes

LIGHT = np.array([0.4, 1.2, -0.3])
# Both renderers in float32 (a relative 2^-20 or so, 1e-4 %): with a delta light and no bounce the path tracer's
# estimate here has no Monte Carlo error, so its standard error can be 0.
ROUNDING_PERCENT = 1e-4


def _scene(range_: float) -> dict:
    return {
        "name": f"glTF floor, range {range_:g}",
        "camera": {"eye": [0.0, 3.2, 2.4], "target": [0.0, 0.0, 0.0], "resolution": [64, 64]},
        "light_model": {"ambient": [0.0, 0.0, 0.0]},
        "lights": [{"position": [*LIGHT, 1.0], "diffuse": [0.8, 0.8, 0.8], "specular": [0.0, 0.0, 0.0],
                    "falloff": {"law": "gltf", "range": range_}}],
        "shapes": [{"type": "rectangle", "rotate": [1.0, 0.0, 0.0, -90.0], "scale": 2.0,
                    "material": {"ambient": [0, 0, 0], "diffuse": [0.6, 0.6, 0.6], "specular": [0, 0, 0]}}],
    }  # fmt: skip


def _predicted_bias(scene, range_: float) -> float:
    """100 (sum cos W1 / d^2 / sum cos / d^2 - 1) over the pixels that see the floor (the light is above it)."""
    gb = render_gbuffer(scene, scene_meshes(scene))
    p = gb.position[gb.hit]
    to_light = LIGHT - p
    d = np.linalg.norm(to_light, axis=1)
    cos = to_light[:, 1] / d
    window = np.clip(1.0 - (d / range_) ** 4, 0.0, 1.0)
    return 100.0 * (np.sum(cos * window / d**2) / np.sum(cos / d**2) - 1.0)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for range_ in (2.5, 5.0, 10.0, 1e5):
        scene = scene_from_dict(_scene(range_))
        out[range_] = (scene, run_scene(scene, f"gltf-floor-{range_:g}", spp=16, seed=3).result)
    return out


def test_the_real_opengl_check_compares_and_passes(runs):
    for _, result in runs.values():
        assert result.opengl.compared and result.opengl.passed, result.opengl
        assert "laws" in result.opengl.renderer


def test_the_total_bias_is_the_windows_closed_form(runs):
    """|measured - predicted| within 4 standard errors of the measured bias (the path tracer's pixel noise)."""
    scene, result = runs[2.5]
    bias = result.metrics["total"].bias_percent
    predicted = _predicted_bias(scene, 2.5)
    assert predicted < -5.0  # the window removes a visible share of the light at this range
    assert abs(bias.value - predicted) <= 4.0 * bias.stderr + ROUNDING_PERCENT, (bias, predicted)


def test_with_a_range_large_against_the_scene_the_bias_is_within_noise(runs):
    scene, result = runs[1e5]
    bias = result.metrics["total"].bias_percent
    assert abs(_predicted_bias(scene, 1e5)) < 1e-12
    assert abs(bias.value) <= 4.0 * bias.stderr + ROUNDING_PERCENT, bias


def test_the_falloff_rung_names_the_law_and_goes_to_zero_with_the_range(runs):
    contributions = []
    for _, result in runs.values():
        (rung,) = [step for step in result.ladder.steps if step.name.endswith("-> 1/d^2")]
        assert rung.name == "glTF window -> 1/d^2" and rung.kind == "physics"
        light_units = next(step for step in result.ladder.steps if step.name == "light units")
        assert light_units.contribution == 0.0  # glTF light is in physical units: no scale to take out
        contributions.append(rung.contribution)
    mean = runs[1e5][1].ladder.steps[0].value
    assert contributions[0] > contributions[1] > contributions[2] > 0  # physical light is brighter: a window cuts
    # At range 1e5 the window differs from 1 by (d/r)^4 < 1e-18: float32 sees nothing.
    assert abs(contributions[3]) <= 1e-6 * mean
