"""The fit itself: trust-region least squares on the AD Jacobian, in the unconstrained parameters u.

``fit_parameters`` minimises the ``Objective``'s loss over u with SciPy's
``least_squares`` (trust region reflective, variables scaled by the Jacobian's
columns): the residuals and dr/dv come from the kernel, dr/du = dr/dv dv/du
from the reparametrisation (``bench.fit.parameters``).  A Gauss-Newton method
suits a loss that is a sum of squares over tens of thousands of pixels and a
few tens of unknowns: it converges in tens of iterations where a first-order
method takes thousands.  Every accepted iterate's loss is kept (the loss curve).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from bench.fit.objective import Objective
from bench.fit.parameters import Parameter, with_value
from bench.scene.model import Scene

MAX_ITERATIONS = 100  # Jacobian evaluations; the default scenes converge in well under half of this
TOLERANCE = 1e-10  # relative change of the loss and of u at which the fit has converged


@dataclass
class FitResult:
    """A finished fit: the values, the losses, how it went."""

    parameters: list[Parameter]
    start: list[np.ndarray]  # u at the start
    fitted: list[np.ndarray]  # u at the end
    loss_initial: float  # the scene as configured
    loss_final: float
    noise_floor: float  # the loss a GL image equal to the path tracer's expectation would score, on average
    iterations: int
    evaluations: int
    converged: bool
    message: str
    seconds: float
    history: list[float] = field(default_factory=list)  # the loss at the start and at every accepted iterate
    scene: Scene | None = None  # the fitted scene

    def values(self) -> dict[str, dict]:
        """Per parameter (as ``--params`` names it): its initial and fitted value as the scene file writes them."""
        out = {}
        for p, u in zip(self.parameters, self.fitted):
            initial = list(p.configured) if p.is_colour else p.configured[0]
            entry = {"initial": initial, "fitted": p.scene_value(u), "kind": p.kind, "reason": p.reason}
            if p.kind == "scale":
                entry["scale"] = float(p.kernel_values(u)[0])
            out[p.name] = entry
        return out


def split(parameters: Sequence[Parameter], x: np.ndarray) -> list[np.ndarray]:
    """The flat vector x as one array per parameter."""
    ends = np.cumsum([p.size for p in parameters])
    return [x[a:b] for a, b in zip([0, *ends[:-1]], ends)]


def fit_parameters(
    objective: Objective,
    start: Sequence[np.ndarray] | None = None,
    *,
    max_iterations: int = MAX_ITERATIONS,
    progress: Callable[[int, float], None] | None = None,
) -> FitResult:
    """Fit ``objective.parameters`` from ``start`` (u per parameter; default their configured values)."""
    from scipy.optimize import least_squares

    params = objective.parameters
    started = time.perf_counter()
    u0 = [p.start() for p in params] if start is None else [np.asarray(u, dtype=np.float64) for u in start]
    loss_initial = float(np.mean(objective.scene_residuals() ** 2))
    history: list[float] = []

    def kernel_values(x: np.ndarray) -> list[np.ndarray]:
        return [p.kernel_values(u) for p, u in zip(params, split(params, x))]

    def chain(x: np.ndarray) -> np.ndarray:
        return np.concatenate([p.derivative(u) for p, u in zip(params, split(params, x))])

    def fun(x: np.ndarray) -> np.ndarray:
        return objective.residuals(kernel_values(x))

    def jac(x: np.ndarray) -> np.ndarray:
        r, j = objective.jacobian(kernel_values(x))
        history.append(float(np.mean(r**2)))  # least_squares asks for the Jacobian at each accepted iterate
        if progress:
            progress(len(history), history[-1])
        return j * chain(x)[None, :]

    x0 = np.concatenate(u0) if u0 else np.zeros(0)
    if x0.size == 0:
        raise ValueError("nothing to fit: no parameters")
    result = least_squares(fun, x0, jac=jac, method="trf", x_scale="jac", ftol=TOLERANCE, xtol=TOLERANCE,
                           gtol=TOLERANCE, max_nfev=4 * max_iterations)  # fmt: skip
    fitted = split(params, result.x)
    scene = objective.scene
    for p, u in zip(params, fitted):
        scene = with_value(scene, p.key, p.scene_value(u))
    loss_final = float(np.mean(objective.scene_residuals(scene) ** 2))  # of the values as the scene file holds them
    return FitResult(
        parameters=list(params),
        start=u0,
        fitted=fitted,
        loss_initial=loss_initial,
        loss_final=loss_final,
        noise_floor=objective.noise_floor,
        iterations=int(result.njev or 0),
        evaluations=int(result.nfev),
        converged=bool(result.status > 0),
        message=str(result.message),
        seconds=time.perf_counter() - started,
        history=history + [loss_final],
        scene=scene,
    )
