"""The Dr.Jit fixed-function kernel: hand-computed cases, the lecture's colour products, properties.

Tolerances: the kernel computes in float32, so hand-computed values are
compared with rtol 1e-6 / atol 1e-6 (a few float32 ulps at these magnitudes).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from glref import light_vertices_ref

from bench.gl import TERMS, light_vertices
from bench.laws import gl as glmath
from bench.scene import Light, LightModel, Material

TOL = {"rtol": 1e-6, "atol": 1e-6}
ORIGIN = np.zeros((1, 3))
UP_Z = np.array([[0.0, 0.0, 1.0]])
BLACK = (0.0, 0.0, 0.0)
NO_AMBIENT = LightModel(ambient=BLACK)


def lit(lights, material=None, model=NO_AMBIENT, p=ORIGIN, n=UP_Z, **kw):
    return light_vertices(p, n, lights, material or Material(), model, **kw)


def test_emission_and_global_ambient():
    m = Material(emission=(0.1, 0.2, 0.3), ambient=(0.5, 0.25, 1.0))
    out = lit([], m, LightModel(ambient=(0.2, 0.4, 0.6)))
    np.testing.assert_allclose(out["emission"][0], [0.1, 0.2, 0.3], **TOL)
    np.testing.assert_allclose(out["ambient"][0], [0.1, 0.1, 0.6], **TOL)
    np.testing.assert_allclose(out["diffuse"][0], 0.0, **TOL)
    np.testing.assert_allclose(out["total"][0], [0.2, 0.3, 0.9], **TOL)


def test_directional_diffuse_is_cosine_weighted_and_unattenuated():
    # Light from 60 degrees off the normal, far away: Kd * Ld * cos 60.  Attenuation is ignored for w = 0.
    d = (math.sin(math.radians(60)), 0.0, math.cos(math.radians(60)), 0.0)
    light = Light(position=d, diffuse=(1.0, 0.5, 0.25), quadratic_attenuation=7.0)
    out = lit([light], Material(diffuse=(0.8, 0.8, 0.4)))
    np.testing.assert_allclose(out["diffuse"][0], np.array([0.8, 0.4, 0.1]) * 0.5, **TOL)


def test_point_light_attenuation():
    # Light 2 above the vertex: att = 1/(1 + 0.5*2 + 0.25*4) = 1/3, cos = 1.
    light = Light(position=(0, 0, 2, 1), constant_attenuation=1, linear_attenuation=0.5, quadratic_attenuation=0.25)
    out = lit([light], Material(diffuse=(0.9, 0.6, 0.3)))
    np.testing.assert_allclose(out["diffuse"][0], np.array([0.9, 0.6, 0.3]) / 3.0, **TOL)


def test_homogeneous_position_divides_by_w():
    a = lit([Light(position=(1, 2, 3, 1), quadratic_attenuation=1)])
    b = lit([Light(position=(2, 4, 6, 2), quadratic_attenuation=1)])
    for term in TERMS:
        np.testing.assert_allclose(a[term], b[term], **TOL)


@pytest.mark.parametrize(
    ("angle_deg", "expected"),
    [(0.0, 1.0), (20.0, math.cos(math.radians(20)) ** 3), (29.0, math.cos(math.radians(29)) ** 3), (31.0, 0.0)],
)
def test_spot_profile_and_cutoff(angle_deg, expected):
    # Spot 1 unit above the origin pointing down; the vertex sits at angle_deg off its axis, at distance 1.
    a = math.radians(angle_deg)
    p = np.array([[math.sin(a), 0.0, 1.0 - math.cos(a)]])
    n = np.array([[-math.sin(a), 0.0, math.cos(a)]])  # facing the light: cos(theta_i) = 1
    light = Light(position=(0, 0, 1, 1), spot_direction=(0, 0, -1), spot_cutoff=30, spot_exponent=3)
    out = lit([light], Material(diffuse=(1, 1, 1)), p=p, n=n)
    np.testing.assert_allclose(out["diffuse"][0], expected, **TOL)


def test_spot_cutoff_180_and_exponent_0():
    # cutoff 180: no spot at all, whatever the exponent; exponent 0 inside the cone: factor 1 (0^0 = 1 too)
    p = np.array([[1.0, 0.0, 0.0]])
    base = {"position": (0, 0, 1, 1), "spot_direction": (0, 0, -1)}
    no_spot = lit([Light(**base, spot_exponent=50)], Material(diffuse=(1, 1, 1)), p=p)
    flat = lit([Light(**base, spot_cutoff=90, spot_exponent=0)], Material(diffuse=(1, 1, 1)), p=p)
    np.testing.assert_allclose(no_spot["diffuse"][0], math.cos(math.radians(45)), **TOL)
    np.testing.assert_allclose(flat["diffuse"][0], math.cos(math.radians(45)), **TOL)


def test_spot_applies_to_directional_lights():
    # A directional light's VP is its direction; -VP . s decides the spot factor.
    out = lit([Light(position=(0, 0, 1, 0), spot_direction=(0, 0, 1), spot_cutoff=45)], Material(diffuse=(1, 1, 1)))
    np.testing.assert_allclose(out["diffuse"][0], 0.0, **TOL)


def test_blinn_specular_infinite_viewer():
    # Light 60 degrees off the normal, viewer along n: h = normalize(l + (0, 0, 1)) is 30 degrees off n.
    theta = math.radians(60)
    light = Light(position=(math.sin(theta), 0, math.cos(theta), 0), specular=(1, 1, 1))
    m = Material(specular=(0.5, 0.5, 0.5), shininess=10)
    out = lit([light], m)
    np.testing.assert_allclose(out["specular"][0], 0.5 * math.cos(theta / 2) ** 10, **TOL)


def test_blinn_specular_local_viewer():
    # Vertex at (1, 0, -1): the eye direction is normalize(-V) = (-1, 0, 1)/sqrt2; light straight above (0,0,1).
    p = np.array([[1.0, 0.0, -1.0]])
    light = Light(position=(0, 0, 1, 0))
    m = Material(specular=(1, 1, 1), shininess=4)
    v = np.array([-1.0, 0.0, 1.0]) / math.sqrt(2)
    h = (v + [0, 0, 1]) / np.linalg.norm(v + [0, 0, 1])
    local = lit([light], m, LightModel(ambient=BLACK, local_viewer=True), p=p)
    infinite = lit([light], m, p=p)
    np.testing.assert_allclose(local["specular"][0], h[2] ** 4, **TOL)
    np.testing.assert_allclose(infinite["specular"][0], 1.0, **TOL)  # h = n for an overhead light


def test_reflect_phong_specular():
    # The lecture's reflect(-l, n) . v with v = n = (0, 0, 1): r mirrors l about n, so r . v = cos 30 for
    # light 30 degrees off n, where Blinn's n . h = cos 15.
    theta = math.radians(30)
    light = Light(position=(math.sin(theta), 0, math.cos(theta), 0))
    m = Material(specular=(1, 1, 1), shininess=8)
    phong = lit([light], m, LightModel(ambient=BLACK, specular="phong"))
    blinn = lit([light], m)
    np.testing.assert_allclose(phong["specular"][0], math.cos(theta) ** 8, **TOL)
    np.testing.assert_allclose(blinn["specular"][0], math.cos(theta / 2) ** 8, **TOL)


@pytest.mark.parametrize("specular", ["blinn", "phong"])
def test_no_highlight_from_behind(specular):
    # Light just below the horizon: n . l < 0, yet n . h > 0 for the infinite viewer. f_i = 0 removes it.
    light = Light(position=(1.0, 0.0, -0.05, 0.0))
    out = lit([light], Material(specular=(1, 1, 1), shininess=1), LightModel(ambient=BLACK, specular=specular))
    np.testing.assert_allclose(out["specular"][0], 0.0, **TOL)
    np.testing.assert_allclose(out["diffuse"][0], 0.0, **TOL)


def test_shininess_zero_is_a_constant_specular_factor():
    light = Light(position=(0, 3, 1, 1), quadratic_attenuation=1.0, constant_attenuation=0.0)
    out = lit([light], Material(specular=(1, 1, 1), shininess=0))
    np.testing.assert_allclose(out["specular"][0], 1.0 / 10.0, **TOL)  # att = 1/d^2 = 1/10, factor 1


def test_per_light_ambient_is_attenuated_and_spotted():
    light = Light(position=(0, 0, 2, 1), ambient=(0.5, 0.5, 0.5), quadratic_attenuation=1, constant_attenuation=0)
    out = lit([light], Material(ambient=(0.4, 0.4, 0.4)), LightModel(ambient=(0.1, 0.1, 0.1)))
    np.testing.assert_allclose(out["ambient"][0], 0.04 + 0.4 * 0.5 / 4, **TOL)
    outside = Light(position=(0, 0, 2, 1), ambient=(0.5,) * 3, spot_direction=(0, 0, 1), spot_cutoff=10)
    out = lit([outside], Material(ambient=(0.4, 0.4, 0.4)), LightModel(ambient=(0.1, 0.1, 0.1)))
    np.testing.assert_allclose(out["ambient"][0], 0.04, **TOL)


def test_lecture_colour_products():
    # White light * red material = red; red * white = red; red * blue = black; yellow * cyan = green.
    cases = [((1, 1, 1), (1, 0, 0), (1, 0, 0)), ((1, 0, 0), (1, 1, 1), (1, 0, 0)),
             ((1, 0, 0), (0, 0, 1), (0, 0, 0)), ((1, 1, 0), (0, 1, 1), (0, 1, 0))]  # fmt: skip
    for light_colour, material_colour, expected in cases:
        out = lit([Light(diffuse=light_colour)], Material(diffuse=material_colour))
        np.testing.assert_allclose(out["total"][0], expected, **TOL)


def test_two_sided_uses_back_material_and_flipped_normal():
    light = Light(position=(0, 0, -1, 0))  # shining on the back of a +z-facing vertex
    front, back = Material(diffuse=(1, 0, 0)), Material(diffuse=(0, 0, 1))
    two = LightModel(ambient=BLACK, two_side=True)
    out = lit([light], front, two, back_facing=np.array([True]), back_material=back)
    np.testing.assert_allclose(out["diffuse"][0], [0, 0, 1], **TOL)
    one = lit([light], front, NO_AMBIENT, back_facing=np.array([True]), back_material=back)
    np.testing.assert_allclose(one["diffuse"][0], 0.0, **TOL)  # one-sided: the back is dark
    front_face = lit([light], front, two, back_facing=np.array([False]), back_material=back)
    np.testing.assert_allclose(front_face["diffuse"][0], 0.0, **TOL)


def test_clamping_and_separate_specular():
    light = Light(position=(0, 0, 1, 0), diffuse=(2, 2, 2), specular=(1, 1, 1))
    m = Material(diffuse=(0.5, 0.25, 0.0), specular=(0.5, 0.5, 0.5), shininess=1)
    clamped = lit([light], m)
    np.testing.assert_allclose(clamped["total"][0], [1.0, 1.0, 0.5], **TOL)
    unclamped = lit([light], m, LightModel(ambient=BLACK, clamp=False))
    np.testing.assert_allclose(unclamped["total"][0], [1.5, 1.0, 0.5], **TOL)
    np.testing.assert_allclose(unclamped["diffuse"][0], [1.0, 0.5, 0.0], **TOL)
    # Separate specular: primary and secondary are clamped apart, then added and clamped.
    bright = Light(position=(0, 0, 1, 0), diffuse=(4, 4, 4), specular=(1, 1, 1))
    sep = lit([bright], m, LightModel(ambient=BLACK, separate_specular=True))
    np.testing.assert_allclose(sep["total"][0], [1.0, 1.0, 0.5], **TOL)


def test_visibility_removes_direct_light_only():
    light = Light(position=(0, 0, 1, 0), ambient=(0.5, 0.5, 0.5))
    m = Material(specular=(1, 1, 1), shininess=5)
    out = lit([light], m, visibility=np.zeros((1, 1)))
    np.testing.assert_allclose(out["diffuse"][0], 0.0, **TOL)
    np.testing.assert_allclose(out["specular"][0], 0.0, **TOL)
    np.testing.assert_allclose(out["ambient"][0], 0.1, **TOL)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="positions"):
        light_vertices(np.zeros((3, 2)), np.zeros((3, 3)), [], Material(), LightModel())
    with pytest.raises(ValueError, match="normals"):
        light_vertices(np.zeros((3, 3)), np.ones((4, 3)), [], Material(), LightModel())
    with pytest.raises(ValueError, match="lights"):
        light_vertices(ORIGIN, UP_Z, [Light()] * 9, Material(), LightModel())


def random_case(rng, count, n_lights):
    p = rng.uniform(-3, 3, (count, 3))
    n = rng.normal(size=(count, 3))
    lights = []
    for i in range(n_lights):
        kind = i % 3
        pos = rng.uniform(-4, 4, 3)
        lights.append(
            Light(
                position=(*pos, 0.0 if kind == 0 else 1.0),
                ambient=tuple(rng.uniform(0, 0.3, 3)),
                diffuse=tuple(rng.uniform(0, 1, 3)),
                specular=tuple(rng.uniform(0, 1, 3)),
                spot_direction=tuple(-pos + rng.normal(size=3)),
                spot_cutoff=float(rng.uniform(10, 90)) if kind == 2 else 180.0,
                spot_exponent=float(rng.uniform(0, 20)),
                constant_attenuation=float(rng.uniform(0.2, 1)),
                linear_attenuation=float(rng.uniform(0, 0.5)),
                quadratic_attenuation=float(rng.uniform(0, 0.5)),
            )
        )
    m = Material(
        ambient=tuple(rng.uniform(0, 1, 3)),
        diffuse=tuple(rng.uniform(0, 1, 3)),
        specular=tuple(rng.uniform(0, 1, 3)),
        emission=tuple(rng.uniform(0, 0.2, 3)),
        shininess=float(rng.uniform(1, 128)),
    )
    return p, n, lights, m


@pytest.mark.parametrize("specular", ["blinn", "phong"])
@pytest.mark.parametrize("local_viewer", [False, True])
@pytest.mark.parametrize("two_side", [False, True])
def test_matches_the_spec_formula_in_float64(specular, local_viewer, two_side):
    # float32 kernel vs float64 formula: powers up to 128 amplify float32 rounding to ~1.5e-5 relative.
    rng = np.random.default_rng(7)
    p, n, lights, m = random_case(rng, 4000, 5)
    back = Material(diffuse=(0.1, 0.9, 0.2), specular=(0.3, 0.3, 0.3), shininess=12)
    facing = rng.random(len(p)) < 0.5
    model = LightModel(local_viewer=local_viewer, two_side=two_side, specular=specular, clamp=False)
    got = light_vertices(p, n, lights, m, model, back_facing=facing, back_material=back)
    want = light_vertices_ref(p, n, lights, m, model, back_facing=facing, back_material=back)
    for term in TERMS:
        np.testing.assert_allclose(got[term], want[term], rtol=2e-5, atol=1e-5, err_msg=term)


def test_outputs_finite_and_nonnegative():
    rng = np.random.default_rng(3)
    p, n, lights, m = random_case(rng, 20000, 8)
    out = light_vertices(p, n, lights, m, LightModel(clamp=False, local_viewer=True))
    for term in TERMS:
        assert out[term].shape == (len(p), 3)
        assert out[term].dtype == np.float32
        assert np.all(np.isfinite(out[term])) and np.all(out[term] >= 0), term
    clamped = light_vertices(p, n, lights, m, LightModel())
    assert clamped["total"].max() <= 1.0


def test_monotone_in_distance():
    # Moving a vertex straight away from a point light: diffuse and specular never increase.
    d = np.linspace(0.1, 20, 500)
    p = np.stack([np.zeros_like(d), np.zeros_like(d), -d], axis=1)
    n = np.tile([0.0, 0.0, 1.0], (len(d), 1))
    light = Light(position=(0, 0, 0, 1), linear_attenuation=0.3, quadratic_attenuation=0.2)
    out = light_vertices(p, n, [light], Material(specular=(1, 1, 1), shininess=20), LightModel(clamp=False))
    for term in ("diffuse", "specular"):
        assert np.all(np.diff(out[term][:, 0]) <= 0), term
        assert out[term][0, 0] > out[term][-1, 0]


def test_monotone_in_spot_angle():
    # Vertices on a unit circle around the spot: the spot factor decreases with the angle off its axis, then cuts off.
    a = np.radians(np.linspace(0, 60, 600))
    p = np.stack([np.sin(a), np.zeros_like(a), -np.cos(a)], axis=1)
    n = -p  # facing the light at the origin
    light = Light(position=(0, 0, 0, 1), spot_direction=(0, 0, -1), spot_cutoff=45, spot_exponent=6)
    out = light_vertices(p, n, [light], Material(diffuse=(1, 1, 1)), LightModel(ambient=BLACK))
    diffuse = out["diffuse"][:, 0]
    assert np.all(np.diff(diffuse) <= 0)
    assert np.all(diffuse[np.degrees(a) > 45.01] == 0) and np.all(diffuse[np.degrees(a) < 44.99] > 0)


def test_equation_pieces_agree_on_floats_numpy_and_drjit():
    # bench.laws.gl serves the kernel (Dr.Jit), the mapping (Python floats) and the analyses (NumPy) alike.
    import drjit as dr
    import mitsuba as mi

    cos = [0.0, 0.3, 0.8, 0.95, -0.2]
    cos_cutoff = glmath.spot_cutoff_cosine(30.0)
    assert cos_cutoff == float(np.cos(np.float32(math.radians(30.0))))
    for exponent in (0.0, 3.0):
        expected = [max(c, 0.0) ** exponent if max(c, 0.0) >= cos_cutoff else 0.0 for c in cos]
        floats = [glmath.spot_factor(c, cos_cutoff, exponent) for c in cos]
        arrays = glmath.spot_factor(np.array(cos), cos_cutoff, exponent)
        jit = glmath.spot_factor(mi.Float(cos), mi.Float(cos_cutoff), dr.opaque(mi.Float, exponent))
        assert floats == expected
        np.testing.assert_array_equal(arrays, expected)
        np.testing.assert_allclose(jit.numpy(), expected, rtol=1e-6)
    for power in (glmath.gl_power(0.0, 0.0), glmath.gl_power(np.zeros(2), 0.0)[0], glmath.gl_power(mi.Float(0.0), 0.0)):
        assert power == 1.0  # 0^0 = 1, as GL
    assert glmath.gl_power(mi.Float(0.0), dr.opaque(mi.Float, 0.0))[0] == 1.0
    d = [0.5, 2.0, 7.0]
    expected = [1.0 / (1.0 + 0.5 * x + 0.25 * x * x) for x in d]
    assert [glmath.gl_attenuation(x, 1.0, 0.5, 0.25) for x in d] == expected
    np.testing.assert_array_equal(glmath.gl_attenuation(np.array(d), 1.0, 0.5, 0.25), expected)
    np.testing.assert_allclose(glmath.gl_attenuation(mi.Float(d), 1.0, 0.5, 0.25).numpy(), expected, rtol=1e-6)
