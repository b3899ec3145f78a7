"""Calibration: the light scales that best match one image with another, by non-negative least squares.

GL's colour before clamping is linear in each light's colours: the scene's
emission and global ambient plus one image L_i per light (``bench.gl.light_images``),
and scaling light i's colours by g_i scales L_i by g_i.  So the light
colours that best imitate a target image T are exact algebra, not a fit of a
model:

    g = argmin_{g >= 0} sum over pixels and channels (sum_i g_i L_i - T)^2,

an NNLS problem (Lawson & Hanson, ``bench.compare.solvers.nnls``).  ``light_scales``
solves it and propagates the target's per-pixel standard error s through
the least-squares solution of the free (non-zero) scales,

    cov(g_F) = (A_F^T A_F)^-1 A_F^T diag(s^2) A_F (A_F^T A_F)^-1,

(scales held at 0 by the constraint get 0), which is what the noise of a
Monte Carlo target does to the fitted scales to first order.

The testbench uses it twice: the calibrated figures (GL's light colours
fitted to the light the path tracer shows) and the ladder's light-units rung
(each light's GL attenuation fitted to 1/d^2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench.compare.solvers import nnls


@dataclass(frozen=True)
class LightScales:
    scale: np.ndarray  # (K,) the fitted g_i >= 0
    stderr: np.ndarray  # (K,) their standard errors from the target's noise (0 for an exact target)
    used: np.ndarray  # (K,) bool: the image is not zero on the compared pixels (else its scale stays 1)
    residual_rms: float  # sqrt(mean (sum g_i L_i - T)^2) over the pixels and channels


def light_scales(
    light_images: Sequence[np.ndarray],
    target: np.ndarray,
    mask: np.ndarray,
    target_stderr: np.ndarray | None = None,
) -> LightScales:
    """The scales g >= 0 of ``light_images`` (each (H, W, 3)) that best match ``target`` over ``mask``.

    A light whose image is zero on every compared pixel keeps the scale 1:
    no choice of its colour changes anything.
    """
    k = len(light_images)
    if k == 0:
        return LightScales(np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool), float("nan"))

    def design() -> np.ndarray:  # A, one column per light image: 8 bytes a pixel, channel and light, formed twice
        return np.stack([np.asarray(img, dtype=np.float64)[mask].reshape(-1) for img in light_images], axis=1)

    a = design()
    t = np.asarray(target, dtype=np.float64)[mask].reshape(-1)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(t))):
        raise ValueError("light_scales: images and target must be finite")
    scale = np.ones(k)
    stderr = np.zeros(k)
    used = np.any(a != 0, axis=0)
    if used.any():
        # Columns of very different magnitude: solve for column-normalised scales, then undo the normalisation.
        m = int(used.sum())
        # np.linalg.norm(a[:, used], axis=0) column by column, without its three copies of A: the same sums
        # (its F-ordered copy makes each column's a pairwise sum over contiguous values, as here)
        norm = np.array(
            [np.sqrt(np.add.reduce(np.square(np.ascontiguousarray(a[:, j])))) for j in np.flatnonzero(used)]
        )
        augmented = np.empty((len(t), m + 1))  # [A / norm, t], formed in place: 9 columns of float64 a pixel
        augmented[:, :m] = a if m == k else a[:, used]
        augmented[:, :m] /= norm
        augmented[:, m] = t
        del a  # not held beside the QR's copy of [A t]: formed again below, the same numbers
        if len(t) > m + 1:
            # [A t] = Q [[R c], [0 r]]: |A x - t|^2 = |R x - c|^2 + r^2, so the (m, m) problem has the same solution
            # (Householder QR is backward stable), for the cost of one QR instead of NNLS's passes over every pixel.
            r_aug = np.linalg.qr(augmented, mode="r")
            an, t_fit = r_aug[:m, :m], r_aug[:m, m]
        else:
            an, t_fit = augmented[:, :m], t
        del augmented
        x, _ = nnls(an, t_fit)
        scale[used] = x / norm
        a = design()
        if target_stderr is not None:
            s = np.asarray(target_stderr, dtype=np.float64)[mask].reshape(-1)
            free = np.flatnonzero(used)[x > 0]
            if free.size:
                af = a if free.size == k else a[:, free]  # every column: A itself, not a copy of it
                inv = np.linalg.pinv(af.T @ af)
                cov = inv @ (af.T * s**2) @ af @ inv
                stderr[free] = np.sqrt(np.maximum(np.diag(cov), 0.0))
    residual = a @ scale - t
    return LightScales(scale, stderr, used, float(np.sqrt(np.mean(residual**2))) if residual.size else float("nan"))
