"""The BSDFs of ``bench.physical.bsdfs``: sampling against pdf, energy, sampled weights against eval.

For every BSDF (``modphong``; ``glexact`` with both specular models) and shininess 0 (GL's default), 1 and 128:

* the sampler's histogram matches ``pdf`` (Mitsuba's chi-square test);
* the directional albedo, the integral of ``eval`` by a deterministic quadrature, against closed forms:
  <= 1 and = kd + ks at normal incidence for ``modphong``, GL's own (not energy-conserving) values for ``glexact``;
* the mean of ``sample``'s weights equals that albedo: the test an unreachable part of ``pdf`` fails.
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest
from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

import bench  # noqa: F401  (selects the Mitsuba variant)
from bench.physical.mapping import register_plugins

register_plugins()

SHININESS = [0.0, 1.0, 128.0]
# (type, diffuse, specular, extra parameters)
BSDFS = {
    "modphong": ("modphong", 0.3, 0.6, {}),
    "modphong-lobe": ("modphong", 0.0, 1.0, {}),
    "glexact-blinn": ("glexact", 0.3, 0.6, {"specular_model": "blinn"}),
    "glexact-phong": ("glexact", 0.3, 0.6, {"specular_model": "phong"}),
    "glexact-lobe": ("glexact", 0.0, 1.0, {"specular_model": "blinn"}),
}


def _spec(name: str, shininess: float, kd: float | None = None, ks: float | None = None) -> dict:
    kind, kd0, ks0, extra = BSDFS[name]
    kd, ks = kd0 if kd is None else kd, ks0 if ks is None else ks
    return {"type": kind, "diffuse": [kd] * 3, "specular": [ks] * 3, "shininess": shininess, **extra}


def _wi(theta_deg: float) -> list[float]:
    t = math.radians(theta_deg)
    return [math.sin(t), 0.0, math.cos(t)]


def _eval(bsdf, wi, wo: np.ndarray) -> np.ndarray:
    """eval (f cos theta_o) for wi (one, or one per wo) and many wo, as float64."""
    si = dr.zeros(mi.SurfaceInteraction3f, len(wo))
    si.wi = mi.Vector3f(*(mi.Float(c.astype(np.float32)) for c in np.broadcast_to(wi, wo.shape).T))
    value = bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*(mi.Float(c.astype(np.float32)) for c in wo.T)))
    return np.asarray(value[0], dtype=np.float64)


# --- the directional albedo by quadrature -------------------------------------------------------------------------


def _gauss(n: int, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre on [a, b] after t = a + (b - a)(3x^2 - 2x^3): the substitution's Jacobian vanishes at both
    ends, which smooths the square-root edges where the lit range of phi opens or closes."""
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    return a + (b - a) * x * x * (3.0 - 2.0 * x), w * (b - a) * 6.0 * x * (1.0 - x)


def _albedo_rule(bsdf, theta_deg: float, n: int, m: int) -> float:
    """Integral of eval over the upper hemisphere, in coordinates around the mirror direction r.

    wo = t r + sqrt(1 - t^2)(cos(phi) e1 + sin(phi) e2) with e1 = (cos theta, 0, sin theta), so dw = dt dphi and
    n . wo = t cos(theta) + sqrt(1 - t^2) sin(theta) cos(phi) > 0 on |phi| < phi0(t) (all phi for t >= sin theta).
    t is split at -sin(theta), 0 (where r . wo changes sign: the lobe's kink or step) and sin(theta); inside each
    piece the integrand is smooth, so Gauss rules converge fast.  The peak of (r . wo)^s sits at t = 1.
    """
    th = math.radians(theta_deg)
    c, s = math.cos(th), math.sin(th)
    r, e1, e2 = np.array([-s, 0.0, c]), np.array([c, 0.0, s]), np.array([0.0, 1.0, 0.0])
    ts, wts = zip(*(_gauss(n, a, b) for a, b in ((-s, 0.0), (0.0, s), (s, 1.0)) if b > a))
    t, wt = np.concatenate(ts), np.concatenate(wts)
    sin_t = np.sqrt(np.maximum(1.0 - t * t, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        phi0 = np.where(t >= s, math.pi, np.arccos(np.clip(-t * c / (sin_t * s), -1.0, 1.0)))
    y, wy = np.polynomial.legendre.leggauss(m)
    phi = phi0[:, None] * y[None, :]
    weight = (wt * phi0)[:, None] * wy[None, :]
    wo = t[:, None, None] * r + sin_t[:, None, None] * (np.cos(phi)[..., None] * e1 + np.sin(phi)[..., None] * e2)
    return float(np.sum(weight.ravel() * _eval(bsdf, _wi(theta_deg), wo.reshape(-1, 3))))


def albedo(bsdf, theta_deg: float) -> tuple[float, float]:
    """(directional albedo, its error): the change when both rules double (Gauss rules on smooth pieces converge
    much faster than that, so it over-estimates the coarse rule's error), plus 2e-5 relative for eval's float32
    rounding (the power (r . wo)^128 amplifies a 6e-8 error in r . wo 128-fold).  Checked against exact albedos
    here and in the white-furnace tests."""
    coarse, fine = _albedo_rule(bsdf, theta_deg, 96, 48), _albedo_rule(bsdf, theta_deg, 192, 96)
    return coarse, abs(fine - coarse) + 2e-5 * abs(coarse)


def test_the_quadrature_integrates_known_lobes():
    # Lambertian kd: albedo kd at every angle; a cos^128 lobe about n (modphong at normal incidence): exactly ks.
    for theta in (0.0, 45.0, 89.0):
        value, err = albedo(mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.7}}), theta)
        assert err < 1e-4 and value == pytest.approx(0.7, abs=err)
    value, err = albedo(mi.load_dict(_spec("modphong-lobe", 128.0)), 0.0)
    assert err < 1e-4 and value == pytest.approx(1.0, abs=err)


# --- 1. sampling matches pdf ---------------------------------------------------------------------------------------


class _AroundMirror(SphericalDomain):
    """Mitsuba's (phi, cos) chart of the sphere turned so that its centre (phi = 0 on the equator) is r.

    A narrow lobe then gets the chart's best cells, not one polar cap, and the great circle r . wo = 0 (the
    s = 0 lobe's edge) runs along the meridians phi = +-pi/2, cell boundaries for an even resolution.  A rotation
    keeps the area measure the chi-square test integrates pdf with.
    """

    def __init__(self, theta_deg: float) -> None:
        t = math.radians(theta_deg)
        self.c, self.s = math.cos(t), math.sin(t)  # columns r = (-s, 0, c), y, r x y = (-c, 0, -s)

    def map_forward(self, p):
        v = super().map_forward(p)
        return mi.Vector3f(-self.s * v.x - self.c * v.z, v.y, self.c * v.x - self.s * v.z)

    def map_backward(self, p):
        v = mi.Vector3f(-self.s * p.x + self.c * p.z, p.y, -self.c * p.x - self.s * p.z)
        return super().map_backward(v)


CHI2_CASES = [(name, s, theta) for name in BSDFS for s in SHININESS for theta in (0.0, 45.0, 75.0)]


@pytest.mark.parametrize(("name", "shininess", "theta"), CHI2_CASES)
def test_sampling_matches_the_pdf(name, shininess, theta):
    spec = _spec(name, shininess)
    _, pdf = BSDFAdapter(spec["type"], spec, wi=_wi(theta))
    bsdf = mi.load_dict(spec)

    def sample(u):
        # BSDFAdapter's sampler drops samples of weight 0, as if pdf were 0 wherever eval is: not so where
        # float32 underflows (n . h)^128 to 0.  The test is of directions against pdf; weights are test 3's.
        si = dr.zeros(mi.SurfaceInteraction3f, dr.width(u))
        si.wi = mi.Vector3f(*_wi(theta))
        bs, _ = bsdf.sample(mi.BSDFContext(), si, u[0], mi.Point2f(u[1], u[2]))
        return bs.wo, dr.select(bs.pdf > 0, mi.Float(1.0), mi.Float(0.0))

    # ires 10: cells cut by the horizon (where pdf jumps) are integrated to ~2 %, below the counts' noise.
    chi2 = ChiSquareTest(domain=_AroundMirror(theta), sample_func=sample, pdf_func=pdf, sample_dim=3,
                         sample_count=1_000_000, res=100, ires=10, seed=5)  # fmt: skip
    # Sidak-corrected over all cases: a correct sampler fails one of them with probability 1 %.
    assert chi2.run(0.01, test_count=len(CHI2_CASES), quiet=True), chi2.messages


# --- 2. energy: the directional albedo of eval ---------------------------------------------------------------------


@pytest.mark.parametrize("shininess", SHININESS)
@pytest.mark.parametrize(("kd", "ks"), [(0.5, 0.5), (0.0, 1.0)])
def test_modified_phong_white_furnace(shininess, kd, ks):
    """kd + ks = 1: the albedo never exceeds 1, and at normal incidence it is exactly kd + ks (the (s + 2) / (2 pi)
    normalisation of the cos^s lobe).  At s = 0 the lobe is ks / pi on the half-sphere r . wo > 0: its albedo is
    ks / pi times that region's area projected onto the surface, the half-disc on r's side plus, on wi's side, the
    half-ellipse (semi-axes cos theta and 1) that the great circle r . wo = 0 projects to: ks (1 + cos theta) / 2."""
    bsdf = mi.load_dict(_spec("modphong", shininess, kd, ks))
    for theta in (0.0, 30.0, 60.0, 75.0, 85.0, 89.0):
        value, err = albedo(bsdf, theta)
        assert err < 2e-4
        assert value <= 1.0 + err, theta
        if theta == 0.0:
            assert value == pytest.approx(kd + ks, abs=err)
        if shininess == 0.0:
            assert value == pytest.approx(kd + ks * (1 + math.cos(math.radians(theta))) / 2, abs=err), theta
    below = np.array([[0.3, 0.2, -0.93], [-0.5, 0.1, -0.86], [0.0, 0.0, -1.0]])
    assert np.all(_eval(bsdf, _wi(30.0), below) == 0)  # nothing below the surface: the hemisphere is the sphere


@pytest.mark.parametrize("shininess", SHININESS)
@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_gl_equation_albedo_is_gls(shininess, model):
    """GL's equation conserves no energy: its albedo is Kd (diffuse) + Ks (1/pi) integral of the highlight.

    The highlight has no cos(theta_o) and no normalisation.  At s = 0 it is 1 wherever n . l > 0 (GL's 0^0 = 1),
    so the specular albedo is 2 Ks at every angle.  At normal incidence (r = n, h = normalize(n + wo)):
    Phong (1/pi) integral cos^s = 2 / (s + 1);
    Blinn (1/pi) integral cos^s(theta_o / 2) = 8 (1 - 2^-(s/2 + 1)) / (s + 2).
    """
    diffuse = mi.load_dict(_spec(f"glexact-{model}", shininess, 0.3, 0.0))
    specular = mi.load_dict(_spec(f"glexact-{model}", shininess, 0.0, 1.0))
    s = shininess
    normal = 2.0 / (s + 1.0) if model == "phong" else 8.0 * (1.0 - 2.0 ** -(s / 2 + 1)) / (s + 2)
    for theta in (0.0, 30.0, 60.0, 85.0):
        value, err = albedo(diffuse, theta)
        assert value == pytest.approx(0.3, abs=err)
        value, err = albedo(specular, theta)
        assert err < 2e-4
        if s == 0.0:
            assert value == pytest.approx(2.0, abs=err)
        if theta == 0.0:
            assert value == pytest.approx(normal, abs=err)


# --- 3. the sampled weights average to the albedo ------------------------------------------------------------------


@pytest.mark.parametrize("shininess", SHININESS)
@pytest.mark.parametrize("theta", [0.0, 30.0, 60.0, 80.0])
@pytest.mark.parametrize("name", list(BSDFS))
def test_sampled_weights_average_to_the_albedo(name, theta, shininess):
    """E[weight] = E[f cos / pdf] = the integral of eval: it fails where the sampler misses part of eval's support.

    1e6 independent samples (fixed seed): tolerance 5 standard errors of the mean plus the quadrature's error.
    """
    bsdf = mi.load_dict(_spec(name, shininess))
    n = 1_000_000
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(*_wi(theta))
    u = np.random.default_rng(11).random((3, n)).astype(np.float32)
    _, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(mi.Float(u[1]), mi.Float(u[2])))
    w = np.asarray(weight[0], dtype=np.float64)
    mean, se = w.mean(), w.std() / math.sqrt(n)
    expected, err = albedo(bsdf, theta)
    assert abs(mean - expected) <= 5 * se + err, f"mean weight {mean:.5f} +- {se:.5f}, albedo {expected:.5f}"


# --- 4. the formulas -----------------------------------------------------------------------------------------------


def _directions(n: int, seed: int) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    d[:, 2] = np.abs(d[:, 2])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.mark.parametrize("shininess", [0.0, 1.0, 20.0, 128.0])
def test_modified_phong_is_reciprocal_and_matches_its_formula(shininess):
    a, b = _directions(2000, 0), _directions(2000, 1)
    kd, ks = 0.3, 0.5
    bsdf = mi.load_dict(_spec("modphong", shininess, kd, ks))

    def f(wi, wo):
        return _eval(bsdf, wi, wo) / wo[:, 2]

    np.testing.assert_allclose(f(a, b), f(b, a), rtol=2e-4, atol=1e-6)
    cos_alpha = np.sum(a * [-1, -1, 1] * b, axis=1)
    lobe = np.where(cos_alpha > 0, np.abs(cos_alpha) ** shininess, 0.0)  # 0 where r . wo <= 0, also at s = 0
    expected = kd / math.pi + ks * (shininess + 2) / (2 * math.pi) * lobe
    np.testing.assert_allclose(f(a, b), expected, rtol=2e-4, atol=1e-6)


def test_glexact_bsdf_is_the_gl_equation():
    bsdf = mi.load_dict({"type": "glexact", "diffuse": [0.5] * 3, "specular": [0.4] * 3, "shininess": 16.0})
    wi, wo = np.array(_wi(30.0)), np.array(_wi(-50.0))
    value = _eval(bsdf, wi, wo[None, :])[0]
    h = (wi + wo) / np.linalg.norm(wi + wo)
    assert value == pytest.approx(0.5 * wo[2] / math.pi + 0.4 * h[2] ** 16 / math.pi, rel=1e-5)
    # s = 0, Phong: GL's 0^0 = 1 gives the whole highlight Ks even where r . wo < 0, but nothing below the surface.
    bsdf = mi.load_dict(_spec("glexact-phong", 0.0, 0.5, 0.4))
    wo = np.array([_wi(80.0), [0.0, 0.6, -0.8]])
    assert np.dot(np.array(_wi(30.0)) * [-1, -1, 1], wo[0]) < 0
    value = _eval(bsdf, wi, wo)
    np.testing.assert_allclose(value, [0.5 * wo[0, 2] / math.pi + 0.4 / math.pi, 0.0], rtol=1e-5)
