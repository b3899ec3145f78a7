"""The fit itself: Levenberg-Marquardt on the AD Jacobian, in the unconstrained parameters u.

``fit_parameters`` minimises the ``Objective``'s loss over u: the residuals
and dr/dv come from the kernel, dr/du = dr/dv dv/du from the
reparametrisation (``bench.analysis.fitting.parameters``).  A Gauss-Newton method suits a
loss that is a sum of squares over tens of thousands of pixels and a few tens
of unknowns: it converges in tens of iterations where a first-order method
takes thousands.  Each step solves the P x P normal equations

    (J^T J + lambda diag(J^T J)) du = -J^T r        (Marquardt's scaling)

so an iteration costs O(N P^2) on the host besides the kernel's P forward
passes (a solver that factorises the N x P Jacobian itself spends most of
the fit there).  lambda falls by 3 after a step that lowers the loss and
rises by 4 after one that does not; no u moves by more than ``MAX_STEP`` in
one step (the linear model in u is only good that far: a parameter on its
way to 0 would otherwise be flung to u = -inf, where nothing moves it).  The fit has converged when the residuals are
orthogonal to every column of the Jacobian that can move the loss (cosine
below ``GRADIENT_TOLERANCE``, rarely met in float32), when a near
Gauss-Newton step lowers the loss by less than ``TOLERANCE`` of itself or
moves u by less than ``TOLERANCE`` of its size, or when no step lowers it any
more (lambda beyond 1e10: the loss is at its float32 floor) and the cosine is
below ``STALLED_TOLERANCE``; otherwise it says it stalled.  A loss below
``EXACT`` is float32 rounding: the images match, whatever the cosine.  Every accepted iterate's
loss is kept (the loss curve).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from bench.analysis.fitting.objective import Objective
from bench.analysis.fitting.parameters import Parameter, with_values
from bench.base.limits import ATTENUATION_MIN
from bench.laws import GLAttenuation
from bench.scene.model import Scene

MAX_ITERATIONS = 200  # accepted steps
TOLERANCE = 1e-10  # relative change of the loss and of u at which the fit has converged
MAX_STEP = 2.0  # the largest change of any u in one step: a parameter far below its bound moves by e^2 at most
U_LIMIT = 50.0  # |u| at most: v stays a number whose derivative the float64 chain rule still holds
BOUND_U = 20.0  # |u| beyond which a parameter is at its bound: v within e^-20 (2e-9) of 0 or of hi, relative to hi
GRADIENT_TOLERANCE = 1e-8  # largest cosine between the residuals and a column of the Jacobian at a minimum
EXACT = 1e-12  # a loss this small is float32 rounding (relative errors of 1e-6): GL matches exactly
STALLED_TOLERANCE = 1e-3  # ... when no step lowers the loss: float32 residuals leave cosines of about 1e-5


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
    cosine: float = float("nan")  # at the end: the largest |cos| between the residuals and a Jacobian column
    moves_image: list[bool] = field(default_factory=list)  # per parameter: whether GL's image depends on it at all
    scene: Scene | None = None  # the fitted scene

    def values(self) -> dict[str, dict]:
        """Per parameter (as ``--params`` names it): its initial and fitted value as the scene file writes them."""
        out = {}
        written = scene_values(self.scene, self.parameters, self.fitted)
        for p, u, moves in zip(self.parameters, self.fitted, self.moves_image or [True] * len(self.parameters)):
            initial = list(p.configured) if p.is_colour else p.configured[0]
            entry = {"initial": initial, "fitted": written[p.key], "kind": p.kind, "reason": p.reason,
                     "moves_image": moves}  # fmt: skip
            if p.kind == "scale":
                entry["scale"] = float(p.kernel_values(u)[0])
            out[p.name] = entry
        return out


def scene_values(scene: Scene, parameters: Sequence[Parameter], fitted: Sequence[np.ndarray]) -> dict:
    """The fitted values as the scene file writes them, by key.

    An attenuation below the format's smallest non-zero value is written as 0
    (``Parameter.scene_value``), unless that would leave a light with kc, kl
    and kq all 0: then its largest fitted coefficient is written as that
    smallest value instead (the light is as bright as the format allows).
    """
    values = {p.key: p.scene_value(u) for p, u in zip(parameters, fitted)}
    raw = {p.key: float(p.kernel_values(u)[0]) for p, u in zip(parameters, fitted) if p.key.endswith("_attenuation")}
    for i, light in enumerate(scene.lights):
        if not isinstance(light.falloff, GLAttenuation):
            continue  # the floor is for GL's coefficients alone
        keys = [f"lights[{i}].{k}_attenuation" for k in ("constant", "linear", "quadratic")]
        written = [values.get(k, getattr(light, k.split(".")[1])) for k in keys]
        fitted_keys = [k for k in keys if k in raw]
        if fitted_keys and not any(written):
            values[max(fitted_keys, key=raw.get)] = ATTENUATION_MIN
    return values


def _cosine(r: np.ndarray, j: np.ndarray, x: np.ndarray) -> float:
    """The largest |cos| between the residuals and a column of the Jacobian: 0 at a minimum (MINPACK's gtol).

    Columns that cannot move the loss do not count: a parameter that does not
    change the image (a column of zeros, or of float noise 1e-9 below the
    largest), and one held at its bound (within e^-20 of it in v/hi) by a
    gradient that pushes it further out.
    """
    if not j.size:
        return 0.0
    column = np.sqrt(np.sum(j * j, axis=0))
    cos = (j.T @ r) / np.maximum(column * np.sqrt(max(float(r @ r), 1e-300)), 1e-300)  # > 0: falls as u decreases
    inert = column <= 1e-9 * float(np.max(column))
    held = ((x <= -BOUND_U) & (cos > 0)) | ((x >= BOUND_U) & (cos < 0))
    return float(np.max(np.abs(np.where(inert | held, 0.0, cos))))


def split(parameters: Sequence[Parameter], x: np.ndarray) -> list[np.ndarray]:
    """The flat vector x as one array per parameter."""
    ends = np.cumsum([p.size for p in parameters])
    return [x[a:b] for a, b in zip([0, *ends[:-1]], ends)]


def _damped_step(
    j: np.ndarray, r: np.ndarray, x: np.ndarray, cost: float, lam: float, fun: Callable[[np.ndarray], np.ndarray]
) -> tuple[np.ndarray, float, float, int]:
    """Levenberg-Marquardt's step from ``x`` (Marquardt's scaling by diag(J^T J)), its damping ``lam`` raised
    x4 until the loss falls below ``cost`` or past 1e10: (step, the loss there, lam, evaluations of ``fun``)."""
    a, g = j.T @ j, j.T @ r
    scale = np.maximum(np.diag(a), 1e-6 * max(float(np.max(np.diag(a))), 1e-300))
    evaluations = 0
    while True:
        try:
            step = np.linalg.solve(a + lam * np.diag(scale), -g)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(a + lam * np.diag(scale), -g, rcond=None)[0]
        step = np.clip(x + np.clip(step, -MAX_STEP, MAX_STEP), -U_LIMIT, U_LIMIT) - x
        r_new = fun(x + step)
        evaluations += 1
        cost_new = float(r_new @ r_new)
        if cost_new < cost:
            break
        lam *= 4.0
        if lam > 1e10:
            break
    return step, cost_new, lam, evaluations


def _stop_message(exact: bool, orthogonal: bool, small_change: bool) -> str:
    """Why a converged fit stopped, the first reason that holds."""
    if exact:
        return "GL matches to float32 rounding (loss below 1e-12)"
    if orthogonal:
        return "the residuals are orthogonal to the Jacobian"
    if small_change:
        return "the loss changes by less than 1e-10 of itself"
    return "u moves by less than 1e-10"


def fit_parameters(
    objective: Objective,
    start: Sequence[np.ndarray] | None = None,
    *,
    max_iterations: int = MAX_ITERATIONS,
    progress: Callable[[int, float], None] | None = None,
) -> FitResult:
    """Fit ``objective.parameters`` from ``start`` (u per parameter; default their configured values)."""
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

    def jac(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, j = objective.jacobian(kernel_values(x))
        history.append(float(np.mean(r**2)))  # at the start and at each accepted iterate
        if progress:
            progress(len(history) - 1, history[-1])
        return r, j * chain(x)[None, :]

    x = np.concatenate(u0) if u0 else np.zeros(0)
    if x.size == 0:
        raise ValueError("nothing to fit: no parameters")
    r, j = jac(x)
    cost = float(r @ r)
    evaluations, iterations, lam = 1, 0, 1e-3
    converged, message = False, f"stopped after {max_iterations} iterations"
    while iterations < max_iterations:
        step, cost_new, lam, tried = _damped_step(j, r, x, cost, lam, fun)
        evaluations += tried
        if lam > 1e10:
            stalled = 0.0 if cost <= EXACT * r.size else _cosine(r, j, x)
            converged = stalled <= STALLED_TOLERANCE
            message = (f"no step lowers the loss: at its float32 floor (gradient cosine {stalled:.1e})" if converged
                       else f"no step lowers the loss, but the gradient cosine is {stalled:.1e}: stalled")  # fmt: skip
            break
        gauss_newton = lam < 1.0  # the step is close to the Gauss-Newton step: its size says how far the minimum is
        small_change = gauss_newton and cost - cost_new <= TOLERANCE * cost
        small_step = gauss_newton and float(np.linalg.norm(step)) <= TOLERANCE * (1.0 + float(np.linalg.norm(x)))
        x, cost, lam = x + step, cost_new, max(lam / 3.0, 1e-12)
        iterations += 1
        r, j = jac(x)
        evaluations += 1
        # MINPACK's gtol: the residuals are orthogonal to every column of the Jacobian (to float32's resolution)
        cosine = _cosine(r, j, x)
        exact = cost <= EXACT * r.size
        orthogonal = cosine <= GRADIENT_TOLERANCE
        if small_change or small_step or orthogonal or exact:
            converged = True
            message = _stop_message(exact, orthogonal, small_change)
            break
    result_x = x
    cosine = _cosine(r, j, x)
    moves = [bool(np.any(column)) for column in split(params, np.any(j != 0, axis=0))]
    fitted = split(params, result_x)
    scene = with_values(objective.scene, scene_values(objective.scene, params, fitted))
    loss_final = float(np.mean(objective.scene_residuals(scene) ** 2))  # of the values as the scene file holds them
    return FitResult(
        parameters=list(params),
        start=u0,
        fitted=fitted,
        loss_initial=loss_initial,
        loss_final=loss_final,
        noise_floor=objective.noise_floor,
        iterations=iterations,
        evaluations=evaluations,
        converged=converged,
        message=message,
        seconds=time.perf_counter() - started,
        history=history,
        cosine=cosine,
        moves_image=moves,
        scene=scene,
    )
