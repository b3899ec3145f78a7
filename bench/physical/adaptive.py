"""Rendering until the physical total is precise enough (``--target-error``) or time runs out (``--time-budget``).

``render_terms_to_target`` renders ``render_terms`` in batches with seeds
seed, seed + 1, ... (each batch independent), pools them and stops when the
median relative standard error of the total (``median_relative_stderr``)
reaches the target or the next batch would overrun the budget.  A standard
error falls as 1/sqrt(spp), so after a batch the samples the target needs
are predicted as spp (error / target)^2, with a 10 % margin
(``PREDICTION_MARGIN``) and rounded up to a multiple of the first batch's
spp: one more batch usually reaches the target, and it is missed by little
if not.  Without a target (a time budget alone) batches double the samples
so far.  A batch the budget cannot afford, as the time so far per sample
predicts it, is cut to what it can, or not rendered.  The same scene, seed
and target give the same samples and numbers on any machine; a time budget
makes the reached spp depend on the machine's speed (the results carry it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from bench.base.limits import MAX_SPP, SEED_BOUND
from bench.base.terms import Estimate
from bench.physical.render import render_terms

PREDICTION_MARGIN = 1.1  # the predicted spp times this: the median error is itself an estimate


def median_relative_stderr(total: Estimate, mask: np.ndarray) -> float | None:
    """The median over ``mask``'s pixels with a positive mean of stderr / mean (channels averaged); None if none."""
    mean, se = total.mean[mask].mean(axis=-1), total.stderr[mask].mean(axis=-1)
    positive = mean > 0
    return float(np.median(se[positive] / mean[positive])) if positive.any() else None


def pool(a: Estimate, n_a: int, b: Estimate, n_b: int) -> Estimate:
    """Two independent estimates of n_a and n_b samples per pixel as one of n_a + n_b (exact pooled variance)."""
    n = n_a + n_b
    mean = (n_a * a.mean + n_b * b.mean) / n
    var_a, var_b = a.stderr**2 * n_a, b.stderr**2 * n_b  # per-sample variances (unbiased, n - 1 in the denominator)
    pooled = ((n_a - 1) * var_a + (n_b - 1) * var_b + n_a * n_b / n * (a.mean - b.mean) ** 2) / (n - 1)
    return Estimate(mean, np.sqrt(np.maximum(pooled, 0.0) / n))


def render_terms_to_target(
    scene,
    mask: np.ndarray,
    *,
    spp: int,
    seed: int,
    target_error: float | None = None,
    time_budget: float | None = None,
    max_spp: int = MAX_SPP,
    progress: Callable[[str], None] | None = None,
    **render_options,
) -> tuple[dict[str, Estimate], int]:
    """(terms, samples per pixel reached): ``render_terms`` in batches until the target, the budget or
    ``max_spp`` (module docstring)."""
    step = progress or (lambda _what: None)
    started = time.perf_counter()
    terms = render_terms(scene, spp, seed, progress=step, **render_options)
    done, batch = spp, 1
    while (target_error is not None or time_budget is not None) and done < max_spp:
        error = median_relative_stderr(terms["total"], mask)
        if target_error is not None and (error is None or error <= target_error):
            break
        if target_error is not None:
            needed = done * (error / target_error) ** 2 * PREDICTION_MARGIN  # error ~ 1 / sqrt(spp)
            more = max(math.ceil(needed / spp) * spp - done, spp)
        else:
            more = done
        more = min(more, max_spp - done)
        if time_budget is not None:
            elapsed = time.perf_counter() - started
            affordable = int(done * (time_budget / elapsed - 1.0)) if elapsed > 0 else more  # at the rate so far
            more = min(more, affordable // spp * spp)
            if more <= 0:
                break
        step(f"{done} spp (median relative error {error if error is None else round(error, 4)}): {more} more")
        extra = render_terms(scene, more, (seed + batch) % SEED_BOUND, **render_options)
        terms = {name: pool(terms[name], done, extra[name], more) for name in terms}
        done, batch = done + more, batch + 1
    return terms, done
