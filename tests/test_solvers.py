"""The comparison's two least-squares solvers (``bench.compare.solvers``) against SciPy's, on random problems.

* ``nnls`` is the same algorithm as ``scipy.optimize.nnls`` (Lawson & Hanson): on
  well-conditioned problems the minimiser is unique, so the two agree to
  float64 rounding of the least-squares solves (rtol 1e-9 on x, relative to its
  largest component); and both satisfy the KKT conditions, which are checked
  directly (x >= 0, gradient = 0 where x > 0, gradient <= 0 where x = 0).
* ``bounded_least_squares`` ends where its cost stops moving by 1e-14 of itself;
  SciPy's ``least_squares`` (trust-region reflective) at its default tolerances,
  1e-8.  So the test asks for a cost no higher than SciPy's (to 1e-12 of it)
  and the same minimiser to the accuracy SciPy's tolerances give (1e-5).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.optimize import nnls as scipy_nnls

from bench.compare.falloff import fit_keep_constant, ratio_gl_to_physical
from bench.compare.solvers import bounded_least_squares, nnls


@pytest.mark.parametrize("seed", range(20))
def test_nnls_matches_scipy_and_kkt(seed):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(5, 60)), int(rng.integers(1, 12))
    n = min(n, m)
    a = rng.normal(size=(m, n))
    b = rng.normal(size=m) + a @ np.maximum(rng.normal(size=n), 0.0)  # some constraints active, some not
    x, rnorm = nnls(a, b)
    want, want_rnorm = scipy_nnls(a, b)
    np.testing.assert_allclose(x, want, rtol=0, atol=1e-9 * max(1.0, np.abs(want).max()))
    assert rnorm == pytest.approx(want_rnorm, rel=1e-9, abs=1e-12)
    gradient = a.T @ (b - a @ x)
    scale = np.abs(a).sum() * np.abs(b).max()
    assert np.all(x >= 0)
    assert np.all(np.abs(gradient[x > 0]) <= 1e-9 * scale)
    assert np.all(gradient[x == 0] <= 1e-9 * scale)


def test_nnls_edge_cases():
    x, rnorm = nnls(np.eye(3), np.array([1.0, -2.0, 3.0]))
    np.testing.assert_array_equal(x, [1.0, 0.0, 3.0])
    assert rnorm == pytest.approx(2.0)
    x, rnorm = nnls(np.zeros((4, 2)), np.ones(4))  # nothing can be fitted: x stays 0
    np.testing.assert_array_equal(x, [0.0, 0.0])
    assert rnorm == pytest.approx(2.0)
    with pytest.raises(ValueError, match="nnls"):
        nnls(np.eye(3), np.ones(2))


def test_nnls_rank_deficient_columns_meets_kkt():
    """Two equal columns (two lights with the same image): the minimiser is not unique, the residual is."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(40, 3))
    a = np.column_stack([a, a[:, 0]])
    b = a @ np.array([0.5, 0.0, 1.0, 0.5]) + 0.01 * rng.normal(size=40)
    x, rnorm = nnls(a, b)
    assert np.all(np.isfinite(x)) and np.all(x >= 0)
    assert rnorm == pytest.approx(scipy_nnls(a, b)[1], rel=1e-9)
    gradient = a.T @ (b - a @ x)
    assert np.all(gradient <= 1e-9 * np.abs(a).sum() * np.abs(b).max())


def _distances(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    d = np.sort(rng.uniform(0.2, 1.0, 400) * rng.uniform(1.0, 20.0))
    return d, rng.uniform(0.1, 1.0, d.size)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("kc", [0.0, 0.3, 1.0, 4.0])
def test_keep_constant_fit_at_least_as_good_as_scipy(seed, kc):
    """The falloff's fit (a) through ``bounded_least_squares`` against SciPy's ``least_squares`` from the same
    starts: no higher cost, the same (kl, kq) within what SciPy's tolerances allow."""
    d, w = _distances(seed)
    sw = np.sqrt(w / w.sum())

    def residual(x):
        return sw * (ratio_gl_to_physical(d, kc, x[0], x[1]) - 1.0)

    starts = [(0.0, 1.0), (0.0, 0.5), (1.0 / d.max(), 0.5)]
    best = min((least_squares(residual, x0, bounds=([0.0, 0.0], [np.inf, np.inf])) for x0 in starts),
               key=lambda r: r.cost)  # fmt: skip
    fit = fit_keep_constant(d, w, kc)
    ours = 0.5 * float(np.sum(residual(np.array([fit.kl, fit.kq])) ** 2))
    assert ours <= best.cost * (1 + 1e-12) + 1e-300
    np.testing.assert_allclose([fit.kl, fit.kq], best.x, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(best.x).max()))


def test_bounded_least_squares_holds_the_bound_and_finds_an_interior_minimum():
    t = np.linspace(0.0, 1.0, 50)
    target = 2.0 - 3.0 * t  # fitting x0 - x1 t: the unconstrained minimum has x1 = 3 > 0

    def residual(x):
        return x[0] - x[1] * t - target

    def jacobian(x):
        return np.stack([np.ones_like(t), -t], axis=1)

    x, cost = bounded_least_squares(residual, jacobian, np.array([0.0, 0.0]))
    np.testing.assert_allclose(x, [2.0, 3.0], atol=1e-10)
    assert cost < 1e-20

    x, _ = bounded_least_squares(lambda x: residual(-x), lambda x: -jacobian(x), np.array([1.0, 1.0]))
    assert x[1] == 0.0  # wants -3: held at the bound
    np.testing.assert_allclose(x[0], 0.0, atol=1e-12)  # x0 alone would want -0.5: below its bound too
    with pytest.raises(ValueError, match="not finite"):
        bounded_least_squares(lambda x: np.array([np.inf]), jacobian, np.array([0.0, 0.0]))
