"""Conformance of the Dr.Jit kernel with real OpenGL: Mesa's fixed-function pipeline (OSMesa, llvmpipe).

Per-vertex lit colours come back from Mesa through feedback mode (``bench.opengl.mesa``)
and are compared with ``bench.gl.light_vertices`` on thousands of random
vertices per configuration.

Tolerance: rtol 2e-5, atol 1e-5.  Both sides compute in float32 with a
different order of operations; measured against a float64 evaluation of the
equation, Mesa deviates by up to 6e-6 (shininess <= 10) and 2.6e-5 at
shininess 128, where the power amplifies float32 rounding of n . h (about
128 ulps relative).

Avoided corner: Mesa 22.3.6 computes the specular factor for shininess 0 as
(n . VP)^(n . VP) instead of 1 for attenuated and spot lights (errors up to
0.31; see ``bench.opengl.mesa``), so random materials here have shininess >= 1; a
separate test pins the bug down so a fixed Mesa is noticed.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench.gl import light_vertices
from bench.opengl.mesa import mesa_info, mesa_light_vertices
from bench.scene import Light, LightModel, Material

RTOL, ATOL = 2e-5, 1e-5
COUNT = 5000


def random_lights(rng: np.random.Generator, kinds: list[str]) -> list[Light]:
    lights = []
    for kind in kinds:
        pos = rng.uniform(-4, 4, 3)
        spot = kind in ("spot", "dirspot")
        lights.append(
            Light(
                position=(*pos, 0.0 if kind in ("directional", "dirspot") else 1.0),
                ambient=tuple(rng.uniform(0, 0.2, 3)),
                diffuse=tuple(rng.uniform(0.2, 1, 3)),
                specular=tuple(rng.uniform(0.2, 1, 3)),
                spot_direction=tuple(-pos + rng.normal(scale=0.5, size=3)),
                spot_cutoff=float(rng.uniform(15, 90)) if spot else 180.0,
                spot_exponent=float(rng.uniform(0, 30)) if spot else 0.0,
                constant_attenuation=float(rng.uniform(0.3, 1.5)),
                linear_attenuation=float(rng.uniform(0, 0.4)),
                quadratic_attenuation=float(rng.uniform(0, 0.3)),
            )
        )
    return lights


def random_material(rng: np.random.Generator, shininess: float | None = None) -> Material:
    return Material(
        ambient=tuple(rng.uniform(0, 0.5, 3)),
        diffuse=tuple(rng.uniform(0, 1, 3)),
        specular=tuple(rng.uniform(0, 1, 3)),
        emission=tuple(rng.uniform(0, 0.1, 3)),
        shininess=float(rng.uniform(1, 128)) if shininess is None else shininess,
    )


def random_vertices(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    # Eye space: mostly in front of the eye (z < 0), as after the modelview.
    p = rng.uniform([-3, -3, -8], [3, 3, 1], (count, 3))
    n = rng.normal(size=(count, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return p, n


CONFIGS = {
    "directional": (["directional"], {}),
    "point": (["point"], {}),
    "spot": (["spot"], {}),
    "directional-spot": (["dirspot"], {}),
    "8-mixed": (["directional", "point", "spot", "dirspot", "point", "spot", "directional", "spot"], {}),
    "8-mixed-local-viewer": (["directional", "point", "spot", "point", "spot", "directional", "point", "spot"],
                             {"local_viewer": True}),
    "point-local-viewer": (["point"], {"local_viewer": True}),
    "mixed-unclamped": (["directional", "point", "spot"], {"clamp": False}),
    "8-mixed-unclamped-local": (["spot", "point", "directional", "spot", "point", "spot", "dirspot", "point"],
                                {"clamp": False, "local_viewer": True}),
}  # fmt: skip


def test_mesa_is_the_reference_implementation():
    info = mesa_info()
    assert "Mesa" in info["GL_VERSION"], info
    assert info["GL_MAX_LIGHTS"] == 8


@pytest.mark.parametrize("name", list(CONFIGS))
def test_kernel_matches_mesa(name):
    kinds, model_kw = CONFIGS[name]
    rng = np.random.default_rng(list(CONFIGS).index(name))
    p, n = random_vertices(rng, COUNT)
    lights = random_lights(rng, kinds)
    material = random_material(rng)
    model = LightModel(ambient=tuple(rng.uniform(0, 0.3, 3)), **model_kw)
    want = mesa_light_vertices(p, n, lights, material, model)
    got = light_vertices(p, n, lights, material, model)["total"]
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL, err_msg=name)
    # The comparison means something only if the lights actually light the vertices.
    assert np.mean(want.max(axis=1) > 0.05) > 0.3


@pytest.mark.parametrize("clamp", [True, False])
def test_two_sided_lighting_matches_mesa(clamp):
    # Back faces (clockwise in window space) use -n and the back material in both.
    rng = np.random.default_rng(11 + clamp)
    p, n = random_vertices(rng, COUNT)
    lights = random_lights(rng, ["directional", "point", "spot", "point"])
    front, back = random_material(rng), random_material(rng)
    facing_back = rng.random(COUNT) < 0.5
    model = LightModel(two_side=True, clamp=clamp, local_viewer=True)
    want = mesa_light_vertices(p, n, lights, front, model, back_facing=facing_back, back_material=back)
    got = light_vertices(p, n, lights, front, model, back_facing=facing_back, back_material=back)["total"]
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL)
    # One-sided: the back face is lit with the front material and the unflipped normal.
    one = LightModel(two_side=False, clamp=clamp, local_viewer=True)
    want1 = mesa_light_vertices(p, n, lights, front, one, back_facing=facing_back, back_material=back)
    got1 = light_vertices(p, n, lights, front, one, back_facing=facing_back, back_material=back)["total"]
    np.testing.assert_allclose(got1, want1, rtol=RTOL, atol=ATOL)
    assert np.abs(want - want1)[facing_back].max() > 0.1  # two-sided really changed the back faces


def test_separate_specular_primary_colour_matches_mesa():
    # Feedback returns the primary colour only: emission + ambient + diffuse, clamped.
    rng = np.random.default_rng(5)
    p, n = random_vertices(rng, COUNT)
    lights = random_lights(rng, ["directional", "point", "spot"])
    material = random_material(rng)
    model = LightModel(separate_specular=True)
    want = mesa_light_vertices(p, n, lights, material, model)
    terms = light_vertices(p, n, lights, material, model)
    primary = np.clip(terms["emission"] + terms["ambient"] + terms["diffuse"], 0, 1)
    np.testing.assert_allclose(primary, want, rtol=RTOL, atol=ATOL)


def test_mesa_shininess_zero_bug_is_still_there():
    # With shininess 0 the specular factor must be 1 where n . VP > 0; Mesa 22.3.6 gives (n . VP)^(n . VP)
    # for spot lights.  If this starts failing, Mesa was fixed and the conformance corner can be re-included.
    p = np.zeros((1, 3))
    n = np.array([[0.0, 0.0, 1.0]])
    c = 0.3
    light = Light(position=(np.sqrt(1 - c * c), 0.0, c, 0.0), spot_cutoff=90.0, diffuse=(0, 0, 0))
    material = Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=(1, 1, 1), shininess=0.0)
    model = LightModel(ambient=(0, 0, 0))
    mesa = mesa_light_vertices(p, n, [light], material, model)[0, 0]
    ours = light_vertices(p, n, [light], material, model)["specular"][0, 0]
    assert ours == pytest.approx(1.0, abs=1e-6)
    assert mesa == pytest.approx(c**c, abs=1e-5)


def test_a_90_degree_spot_lights_the_half_space_in_front_as_mesa_does():
    # cos(90 degrees) is -4.4e-8 in float32: compared with the clamped cosine, a spot of exponent 0 would light
    # what lies behind it too. GL implementations store the cutoff cosine clamped to >= 0 and compare the unclamped
    # cosine; the kernel, the physical glspot and the falloff analysis share that one spot factor (bench.laws.gl).
    rng = np.random.default_rng(90)
    p, n = random_vertices(rng, COUNT)
    light = Light(position=(0.0, 0.0, -6.0, 1.0), spot_direction=(0.0, 1.0, 0.0), spot_cutoff=90.0)
    material = Material(ambient=(0, 0, 0), specular=(0, 0, 0))
    model = LightModel(ambient=(0, 0, 0))
    want = mesa_light_vertices(p, n, [light], material, model)
    got = light_vertices(p, n, [light], material, model)["total"]
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL)
    behind = p[:, 1] < -0.01  # below the spot's plane y = 0
    assert behind.sum() > 100 and want[behind].max() == 0.0 and want[~behind].max() > 0.1
