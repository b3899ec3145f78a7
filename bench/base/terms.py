"""What both sides produce: the names of their terms, and a Monte Carlo image with its error.

GL's lighting splits into emission, ambient (global and per light), diffuse
and specular, and the colour it outputs (``total``); the physical side adds
``indirect`` light, which GL does not have.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GL_TERMS = ("emission", "ambient", "diffuse", "specular", "total")
PHYSICAL_TERMS = ("emission", "ambient", "diffuse", "specular", "indirect", "total")


@dataclass(frozen=True)
class Estimate:
    """A Monte Carlo image: per-pixel mean and its standard error, both (H, W, 3) float64."""

    mean: np.ndarray
    stderr: np.ndarray

    def __add__(self, other: Estimate) -> Estimate:
        return Estimate(self.mean + other.mean, np.hypot(self.stderr, other.stderr))
