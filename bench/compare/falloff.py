"""How a light's distance law differs from physical 1/d^2, over the distances a scene shows.

For GL's law, 1/(kc + kl d + kq d^2), as below; for an engine's law A(d)
(``bench.laws.windowed``) the same curves with the ratio A(d) d^2, its
crossings found numerically, and the intensity fit; the fit of GL's
coefficients (a) is GL's alone (``fit_keep_kc`` None for the others).

With the mapping of ``bench.physical`` (intensity pi Ld), a positional light's
diffuse term is GL: Kd Ld cos(theta) / q(d), q(d) = kc + kl d + kq d^2, and
physical: Kd Ld cos(theta) / d^2.  Their ratio GL / physical is
d^2 / q(d): it tends to 1/kq far away and to 0 close to the light, where
1/d^2 diverges; (0, 0, 1) reproduces physics exactly.

``analyse_light`` takes the distances from the G-buffer (the pixels the light
reaches, weighted by how many pixels see each distance) and reports the
curves, their crossings, where GL is within 10 % of physical, and two fits:

(a) ``fit_keep_constant``: holding kc (kept > 0 so light stays bounded near
    the source), the kl, kq >= 0 that best imitate 1/d^2 over the shown
    range, least squares in relative error (ratio - 1), with what remains;
(b) ``fit_intensity``: the physical intensity scale s (intensity s pi Ld)
    that best matches the GL light as configured over the pixels it lights,
    least squares in error relative to GL, so a GL scene can be turned into
    a physical one.

``measured_exponent`` fits the falloff exponent p in L ~ C cos(theta) spot / d^p
to one light's own rendered diffuse image (log-log regression after dividing
out the cosine and the spot factor known from the G-buffer, one constant C
per material): the path tracer gives p = 2, GL the slope of ln q(d).
"""

from __future__ import annotations

import math

import numpy as np

from bench.compare.solvers import bounded_least_squares
from bench.laws import DistanceLaw, GLAttenuation, attenuation_denominator, gl_attenuation, spot_cosine
from bench.results.model import FalloffAnalysis, FalloffCurve, IntensityFit, KeepConstantFit, MeasuredExponent
from bench.scene.model import Light

TOLERANCE = 0.10  # "GL within 10 % of physical"
ROUNDING = 2.0**-20  # 16 float32 ulps: the relative error a rendered radiance may carry


def physical_falloff(d: np.ndarray) -> np.ndarray:
    """Inverse-square falloff 1/d^2 of a point light (irradiance per unit intensity, normal incidence)."""
    return 1.0 / (d * d)


def ratio_gl_to_physical(d: np.ndarray, kc: float, kl: float, kq: float) -> np.ndarray:
    """GL / physical = d^2 / (kc + kl d + kq d^2)."""
    return d * d / attenuation_denominator(d, kc, kl, kq)


def _law(law: DistanceLaw, d: np.ndarray) -> np.ndarray:
    """The law on a grid, GL's as ``gl_attenuation`` computes it."""
    if isinstance(law, GLAttenuation):
        return gl_attenuation(d, *law.coefficients)
    return np.asarray(law.attenuation(d), dtype=np.float64)


def ratio_to_physical(law: DistanceLaw, d: np.ndarray) -> np.ndarray:
    """The law over 1/d^2: A(d) d^2 (GL's: d^2 / q(d), as ``ratio_gl_to_physical``)."""
    if isinstance(law, GLAttenuation):
        return ratio_gl_to_physical(d, *law.coefficients)
    return _law(law, d) * d * d


def crossings(kc: float, kl: float, kq: float) -> list[float]:
    """Distances d > 0 where GL and physical agree: (kq - 1) d^2 + kl d + kc = 0."""
    a, b, c = kq - 1.0, kl, kc
    if abs(a) < 1e-15:
        return [] if b == 0 else [d for d in (-c / b,) if d > 0]
    disc = b * b - 4 * a * c
    if disc < 0:
        return []
    roots = sorted({(-b + s * math.sqrt(disc)) / (2 * a) for s in (-1.0, 1.0)})
    return [r for r in roots if r > 0]


def law_crossings(law: DistanceLaw, lo: float, hi: float, samples: int = 4001) -> list[float]:
    """Distances in [lo, hi] where the law and 1/d^2 agree: GL's in closed form (all d > 0), any other law's where
    its ratio to 1/d^2 crosses 1 on a fine grid, refined by bisection."""
    if isinstance(law, GLAttenuation):
        return crossings(*law.coefficients)
    d = np.geomspace(max(lo, 1e-9), max(hi, lo * 1.001 + 1e-9), samples)
    excess = np.asarray(law.attenuation(d)) * d * d - 1.0
    found = []
    for i in np.flatnonzero(np.sign(excess[:-1]) * np.sign(excess[1:]) < 0):
        a, b = float(d[i]), float(d[i + 1])
        for _ in range(60):
            m = 0.5 * (a + b)
            same = np.sign(float(law.attenuation(m)) * m * m - 1.0) == np.sign(excess[i])
            a, b = (m, b) if same else (a, m)
        found.append(0.5 * (a + b))
    return found


def within_ranges(d: np.ndarray, ratio: np.ndarray, tolerance: float = TOLERANCE) -> list[list[float]]:
    """Intervals of the sorted grid ``d`` where |ratio - 1| <= tolerance."""
    ok = np.abs(ratio - 1.0) <= tolerance
    out, start = [], None
    for i, flag in enumerate(ok):
        if flag and start is None:
            start = i
        if start is not None and (not flag or i == len(ok) - 1):
            end = i if flag else i - 1
            out.append([float(d[start]), float(d[end])])
            start = None
    return out


def fit_keep_constant(d: np.ndarray, w: np.ndarray, kc: float) -> KeepConstantFit:
    """(a): kl, kq >= 0 minimising sum w (d^2 / (kc + kl d + kq d^2) - 1)^2 with kc held."""
    sw = np.sqrt(w / w.sum())

    def residual(x: np.ndarray) -> np.ndarray:
        return sw * (ratio_gl_to_physical(d, kc, x[0], x[1]) - 1.0)

    def jacobian(x: np.ndarray) -> np.ndarray:  # d/dk of d^2 / q is -d^2 dq/dk / q^2, dq/dkl = d, dq/dkq = d^2
        ratio = ratio_gl_to_physical(d, kc, x[0], x[1])
        return -(sw * ratio * ratio)[:, None] * np.stack([1.0 / d, np.ones_like(d)], axis=1)

    starts = [(0.0, 1.0), (0.0, 0.5), (1.0 / max(d.max(), 1e-9), 0.5)]
    fits = [bounded_least_squares(residual, jacobian, np.array(x0)) for x0 in starts]
    kl, kq = (float(v) for v in min(fits, key=lambda fit: fit[1])[0])
    rel = ratio_gl_to_physical(d, kc, kl, kq) - 1.0
    return KeepConstantFit(
        kc=kc,
        kl=kl,
        kq=kq,
        rms_rel_error=float(np.sqrt(np.sum(w * rel**2) / w.sum())),
        max_rel_error=float(np.max(np.abs(rel))),
    )


def fit_intensity(
    d: np.ndarray, w: np.ndarray, law: DistanceLaw | float, kl: float | None = None, kq: float | None = None
) -> IntensityFit:
    """(b): scale s of the physical intensity (s pi Ld) best matching the law: min sum w (s u - 1)^2 over the pixels
    the law lights, u = (1/d^2) / A(d) (GL's: q(d) / d^2); GL's law may be given as kc, kl, kq."""
    if kl is not None:
        law = GLAttenuation(law, kl, kq)
    if isinstance(law, GLAttenuation):
        u = attenuation_denominator(d, *law.coefficients) / (d * d)  # physical / GL for s = 1
    else:
        a = np.asarray(law.attenuation(d), dtype=np.float64)
        keep = a > 0  # beyond a range the law is 0 and no scale helps
        d, w, u = d[keep], w[keep], 1.0 / (a[keep] * d[keep] * d[keep])
    s = float(np.sum(w * u) / np.sum(w * u * u))
    rel = s * u - 1.0
    return IntensityFit(
        scale=s,
        rms_rel_error=float(np.sqrt(np.sum(w * rel**2) / w.sum())),
        max_rel_error=float(np.max(np.abs(rel))),
    )


def lit_distances(light: Light, position: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Distances (world units) from a positional light to the surface points it lights (n . l > 0, spot factor > 0)."""
    l_dir, d = light.towards(position)
    lit = np.einsum("nk,nk->n", normal, l_dir) > 0
    if light.is_spot:
        lit &= light.cone.factor(spot_cosine(l_dir, light.spot_direction)) > 0
    return d[lit & (d > 0)]


def analyse_light(
    light: Light, index: int, position: np.ndarray, normal: np.ndarray, bins: int = 64
) -> FalloffAnalysis | None:
    """The falloff analysis of one positional light over the given surface points (None if it lights none).

    The exponent measured on renders is not part of it (``measured`` and ``measured_note`` None): that needs the
    light's images (``measured_falloff``).
    """
    if light.is_directional:
        return None
    d = lit_distances(light, position, normal)
    if d.size == 0:
        return None
    law = light.falloff
    kc, kl, kq = law.coefficients if isinstance(law, GLAttenuation) else (None, None, None)
    lo, hi = float(d.min()), float(d.max())
    hi = hi if hi > lo else lo * 1.001 + 1e-9
    edges = np.linspace(lo, hi, bins + 1)
    counts, _ = np.histogram(d, edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    weight = counts / counts.sum()
    fine = np.linspace(lo, hi, 2000)
    used = weight > 0
    return FalloffAnalysis(
        light=index,
        law=law.NAME,
        kc=kc,
        kl=kl,
        kq=kq,
        distance_range=(lo, hi),
        pixels=int(d.size),
        curve=FalloffCurve(
            d=centres.tolist(),
            gl=_law(law, centres).tolist(),
            physical=physical_falloff(centres).tolist(),
            ratio=ratio_to_physical(law, centres).tolist(),
            weight=weight.tolist(),
        ),
        crossings=law_crossings(law, lo, hi),
        within_10_percent=within_ranges(fine, ratio_to_physical(law, fine)),
        fit_keep_kc=fit_keep_constant(centres[used], weight[used], kc) if kc is not None else None,
        fit_intensity=fit_intensity(centres[used], weight[used], law),
        measured=None,
        measured_note=None,
    )


def measured_exponent(
    radiance: np.ndarray, distance: np.ndarray, known: np.ndarray, group: np.ndarray | None = None
) -> tuple[float, float, int]:
    """Falloff exponent p of L = C_g known / d^p, by least squares in logs: (p, its uncertainty, pixels used).

    ``known`` is every factor the image has besides the falloff and a
    constant per ``group`` (cos(theta_i), the spot factor); each group (a
    material and side) gets its own intercept ln C_g, so the materials'
    albedos drop out without being known.  The uncertainty is the
    regression's standard error and a float32 rounding bound (``ROUNDING``).
    """
    group = np.zeros(distance.shape, dtype=np.int64) if group is None else np.asarray(group)
    ok = (radiance > 0) & (known > 1e-3) & (distance > 0)
    x = np.log(distance[ok])
    y = np.log(radiance[ok] / known[ok])
    labels, g = np.unique(group[ok], return_inverse=True)
    if x.size < labels.size + 2 or np.ptp(x) == 0:
        raise ValueError("measured_exponent: need at least 3 lit pixels at different distances")
    a = np.zeros((x.size, labels.size + 1))
    a[np.arange(x.size), g] = 1.0
    a[:, -1] = x
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    resid = y - a @ coef
    dof = max(x.size - a.shape[1], 1)
    cov = np.linalg.pinv(a.T @ a) * float(resid @ resid) / dof
    # float32 renders: a relative error up to ROUNDING that varies with d tilts the line by up to 2 ROUNDING / ptp(ln d)
    rounding = 2.0 * ROUNDING / float(np.ptp(x))
    return float(-coef[-1]), math.hypot(math.sqrt(max(float(cov[-1, -1]), 0.0)), rounding), int(x.size)


def measured_falloff(
    light: Light,
    position: np.ndarray,
    normal: np.ndarray,
    group: np.ndarray,
    gl_diffuse: np.ndarray,
    physical_diffuse: np.ndarray,
) -> MeasuredExponent | None:
    """Falloff exponents of one light's own diffuse images, GL's and the path tracer's (None: too few pixels).

    ``position``, ``normal``: (N, 3) surface points (world space) that the
    images show at those N pixels, (N, 3) RGB, each lit by this light alone;
    ``group``: (N,) the material (shape and side) at each pixel.  The cosine
    to the light and the spot factor are divided out, each material gets its
    own constant.  GL's exponent is compared with the same regression of
    the light's law (for GL's, ln q(d), q = kc + kl d + kq d^2) over the same
    pixels, and with the law's local exponent (``local_exponent``; GL's
    d ln q / d ln d = (kl d + 2 kq d^2) / q) at the nearest and farthest of them.
    """
    l_dir, d = light.towards(position)
    known = np.einsum("nk,nk->n", normal, l_dir)
    if light.is_spot:
        known = known * light.cone.factor(spot_cosine(l_dir, light.spot_direction))
    try:
        p_phys, se_phys, n_phys = measured_exponent(physical_diffuse.mean(axis=1), d, known, group)
        p_gl, se_gl, _ = measured_exponent(gl_diffuse.mean(axis=1), d, known, group)
        lit = (gl_diffuse.mean(axis=1) > 0) & (known > 1e-3)
        p_pred, _, _ = measured_exponent(light.falloff.attenuation(d) * np.where(lit, 1.0, 0.0), d,
                                         np.ones_like(d), group)  # fmt: skip
    except ValueError:
        return None
    near, far = float(d[lit].min()), float(d[lit].max())
    local = light.falloff.local_exponent

    return MeasuredExponent(
        physical_exponent=p_phys,
        physical_stderr=se_phys,
        gl_exponent=p_gl,
        gl_stderr=se_gl,
        gl_predicted_exponent=p_pred,
        gl_local_exponent=(local(near), local(far)),
        pixels=n_phys,
        materials=int(np.unique(group[lit]).size),
    )
