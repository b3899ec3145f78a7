"""The error ladder: its rungs add up to the whole GL-vs-physical difference, and each rung does its one job."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench.analysis.ladder import KINDS, STEPS, error_ladder
from bench.gl import render_gbuffer
from bench.physical import PhysicalOptions, render_terms
from bench.scene import Camera, Light, LightModel, Material, Scene, Shape
from bench.scene.mitsuba import scene_meshes

PLASTIC = Material(ambient=(0.2, 0.2, 0.2), diffuse=(0.6, 0.4, 0.3), specular=(0.3, 0.3, 0.3), shininess=20)
SHAPES = (
    Shape(type="rectangle", rotate=(1, 0, 0, -90), scale=(3, 3, 3), material=PLASTIC),
    Shape(type="sphere", radius=0.6, translate=(0, 0.6, 0), material=PLASTIC),
)
SPOT = Light(position=(0.5, 2.5, 0.5, 1), spot_direction=(-0.2, -1, -0.2), spot_cutoff=35, spot_exponent=6,
             constant_attenuation=0.5, quadratic_attenuation=0.3)  # fmt: skip


def ladder_for(model: LightModel, lights=(SPOT,), options=None):
    scene = Scene("t", Camera(eye=(0, 2.5, 4), target=(0, 0.4, 0), fov=45, resolution=(40, 32)), tuple(lights),
                  model, SHAPES)  # fmt: skip
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    return error_ladder(scene, gb, meshes, render_terms(scene, 16, 1, meshes=meshes), options)


@pytest.fixture(scope="module")
def ladder():
    return ladder_for(LightModel(shading="vertex"))


def test_rungs_sum_to_the_total_difference(ladder):
    steps = ladder.steps
    assert [s.name for s in steps] == list(STEPS)
    assert [s.kind for s in steps] == [KINDS[n] for n in STEPS]
    total = sum(s.contribution for s in steps)
    assert total == pytest.approx(ladder.total_difference.value, abs=1e-12)
    assert steps[-1].rmse_to_physical == 0.0  # the last rung is the path-traced image itself


MONTE_CARLO = ("cos theta_i and the normalised specular lobe", "environment occlusion", "indirect light")


def test_each_rung_changes_what_it_says(ladder):
    by_name = {s.name: s for s in ladder.steps}
    assert by_name["light units"].contribution != 0  # (0.5, 0, 0.3) at pi Ld is not 1/d^2's level
    assert by_name["physical 1/d^2 falloff"].contribution != 0  # nor its shape
    assert by_name["per-fragment shading"].contribution != 0  # the scene is lit per vertex
    assert by_name["physical spot profile"].contribution == pytest.approx(0.0, abs=1e-6)  # glspot is exact
    assert by_name["physical spot profile"].verdict == "within noise"
    assert by_name["shadows"].contribution < 0  # the sphere shadows the floor
    assert by_name["shadows"].verdict == "significant"
    assert by_name["one colour per light"].contribution == 0.0  # Ls = Ld: nothing to change
    assert by_name["no per-light ambient"].contribution == 0.0
    for step in ladder.steps:
        assert (step.stderr > 0) == (step.name in MONTE_CARLO), step.name
        if step.stderr > 0:
            assert step.z == pytest.approx(step.contribution / step.stderr)


def test_the_light_units_rung_leaves_the_shape_of_the_falloff(ladder):
    """u minimises the squared difference between u x GL's light and the 1/d^2 light: the falloff rung that is
    left is orthogonal to GL's image, so it is smaller than the whole change from GL's attenuation to 1/d^2."""
    by_name = {s.name: s for s in ladder.steps}
    units, shape = by_name["light units"].contribution, by_name["physical 1/d^2 falloff"].contribution
    assert abs(shape) < abs(units + shape)
    assert ladder.light_units[0] > 0


def test_a_directional_light_has_no_units_or_falloff_rung():
    sun = Light(position=(0.3, 1, 0.4, 0), diffuse=(0.8, 0.8, 0.8), specular=(0.8, 0.8, 0.8))
    out = ladder_for(LightModel(), lights=(sun,))
    by_name = {s.name: s for s in out.steps}
    assert out.light_units == [1.0]
    assert by_name["light units"].contribution == 0.0
    assert by_name["physical 1/d^2 falloff"].contribution == 0.0


def test_conventions_show_up_in_their_own_rungs():
    odd = dataclasses.replace(SPOT, specular=(0.2, 0.2, 0.2, 1.0), ambient=(0.3, 0.3, 0.3, 1.0))
    out = ladder_for(LightModel(), lights=(odd,))
    by_name = {s.name: s for s in out.steps}
    assert by_name["one colour per light"].contribution > 0  # Ls 0.2 -> Ld 1: a brighter highlight
    assert by_name["no per-light ambient"].contribution < 0
    assert by_name["ambient reflectance"].contribution > 0  # a_cm 0.2 -> kd + ks 0.9, 0.7, 0.6


def test_mitsubas_spot_shows_up_in_the_spot_rung():
    out = ladder_for(LightModel(), options=PhysicalOptions(spot="mitsuba"))
    spot = next(s for s in out.steps if s.name == "physical spot profile")
    assert abs(spot.contribution) > 1e-4


def test_clamping_rung():
    bright = Light(position=(0, 3, 1, 1), diffuse=(3, 3, 3), specular=(3, 3, 3))
    out = ladder_for(LightModel(), lights=(bright,))
    assert next(s for s in out.steps if s.name == "unclamped colours").contribution > 0
    assert np.isfinite(out.total_difference.value)
