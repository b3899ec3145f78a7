"""The two small least-squares problems of the comparison: non-negative linear, and bounded nonlinear.

* ``nnls``: min |A x - b| subject to x >= 0, Lawson & Hanson's active-set
  algorithm (Solving Least Squares Problems, 1974, chapter 23, algorithm
  NNLS), the same method as ``scipy.optimize.nnls``.  The calibration's light
  scales (``bench.compare.calibration``) solve it on an (m, m) system, m the
  number of lights.
* ``bounded_least_squares``: min sum r(x)^2 subject to x >= 0 for a handful of
  parameters, by projected Levenberg-Marquardt on an analytic Jacobian: each
  step solves (J_F^T J_F + lambda diag(J_F^T J_F)) dx = -J_F^T r over the free
  parameters F (those not held at 0 by a gradient pointing below it) and
  clips the step at 0.  The falloff's keep-constant fit
  (``bench.compare.falloff.fit_keep_constant``) has two.

Both are written here rather than imported from SciPy: importing
``scipy.optimize`` costs a run 0.3 s on a 2-core EPYC, more than every other
step of a 16 x 16 run but the libraries' own import, for problems of at most
64 unknowns.  ``tests/test_solvers.py`` holds each to SciPy's on random
problems: the same minimiser (NNLS) and a cost no higher (the fit).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["bounded_least_squares", "nnls"]

TOLERANCE = 1e-14  # relative change of the cost (or size of the step) that ends the fit: float64 rounding's order
MAX_DAMPING = 1e12  # no step lowers the cost any more: the cost is at its floor


def nnls(a: np.ndarray, b: np.ndarray, max_iter: int | None = None) -> tuple[np.ndarray, float]:
    """(x, |A x - b|): the x >= 0 minimising |A x - b| for a (m, n) matrix ``a`` and an (m,) vector ``b``.

    Lawson & Hanson's algorithm: move into the passive set P the index whose
    gradient w = A^T (b - A x) is largest, solve the unconstrained problem on
    P, and while that solution z has a component <= 0 step from x towards z
    as far as feasibility allows and drop the indices that reached 0.  It
    stops when no index outside P has w above the tolerance
    10 eps |A|_1 max(m, n) (scipy's), or after ``max_iter`` (default 3 n)
    outer steps, raising ``RuntimeError``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.shape != (a.shape[0],):
        raise ValueError(f"nnls: A must be (m, n) and b (m,), got {a.shape} and {b.shape}")
    m, n = a.shape
    tol = 10.0 * np.finfo(np.float64).eps * (np.abs(a).sum(axis=0).max() if a.size else 0.0) * max(m, n)
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    for _ in range(3 * n if max_iter is None else max_iter):
        w = a.T @ (b - a @ x)
        candidates = np.where(passive, -np.inf, w)
        if n == 0 or candidates.max() <= tol:
            return x, float(np.linalg.norm(a @ x - b))
        passive[int(np.argmax(candidates))] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(a[:, passive], b, rcond=None)[0]
            if z[passive].min() > 0:
                x = z
                break
            blocking = passive & (z <= 0)
            step = np.maximum(x[blocking] - z[blocking], np.finfo(np.float64).tiny)  # >= 0: z <= 0 <= x there
            alpha = np.min(x[blocking] / step)
            x = x + alpha * (z - x)
            passive &= x > tol
            x[~passive] = 0.0
    raise RuntimeError(f"nnls: no solution within {3 * n if max_iter is None else max_iter} iterations")


def bounded_least_squares(
    residual: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    max_iter: int = 500,
) -> tuple[np.ndarray, float]:
    """(x, cost): x >= 0 minimising cost = sum r(x)^2 / 2, from ``x0`` (clipped to x >= 0).

    ``residual(x)`` is the (N,) vector r, ``jacobian(x)`` its (N, P)
    derivative.  Projected Levenberg-Marquardt (module docstring): lambda
    falls by 3 after a step that lowers the cost and rises by 4 after one that
    does not; the fit ends when a step changes the cost or x by less than
    ``TOLERANCE`` of itself, or when lambda passes ``MAX_DAMPING``.  A cost
    that is not finite at a trial point counts as no lower.
    """
    x = np.maximum(np.asarray(x0, dtype=np.float64), 0.0)
    r = residual(x)
    cost = 0.5 * float(r @ r)
    if not np.isfinite(cost):
        raise ValueError(f"bounded_least_squares: the cost is not finite at the start {x.tolist()}")
    damping = 1e-3
    for _ in range(max_iter):
        jac = jacobian(x)
        gradient = jac.T @ r
        free = ~((x <= 0) & (gradient > 0))  # held at the bound by a gradient that points below it
        if not free.any():
            break
        hessian = jac[:, free].T @ jac[:, free]
        while damping <= MAX_DAMPING:
            lhs = hessian + damping * np.diag(np.maximum(np.diag(hessian), 1e-300))
            step = np.zeros_like(x)
            step[free] = np.linalg.lstsq(lhs, -gradient[free], rcond=None)[0]
            trial = np.maximum(x + step, 0.0)
            r_trial = residual(trial)
            cost_trial = 0.5 * float(r_trial @ r_trial)
            if np.isfinite(cost_trial) and cost_trial < cost:
                break
            damping *= 4.0
        else:
            break
        moved = np.abs(trial - x).max() <= TOLERANCE * (1.0 + np.abs(x).max())
        settled = cost - cost_trial <= TOLERANCE * cost
        x, r, cost, damping = trial, r_trial, cost_trial, damping / 3.0
        if moved or settled:
            break
    return x, cost
