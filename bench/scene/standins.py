"""GL stand-ins for emissive shapes: GL has no area light, so each emitter gets a GL spot in its place.

``stand_in_light``: a GL spot at the emitter's area-weighted centroid, moved
off its surface along its normal by ``STAND_IN_OFFSET`` times the model's
size (so that shadow rays from the lit surfaces do not graze the emitter),
pointing along the normal, cutoff 90, exponent 1, falloff 1/d^2, diffuse and
specular Ke A / pi.  Why: far from it, a flat Lambertian emitter of radiance
Ke and area A has radiant intensity I(theta) = Ke A cos(theta), and the
mapping's point light of intensity pi Ld with 1/d^2 falloff and GL's cos^1
spot is exactly that (``bench.analysis.ladder`` measures what the near field adds).

The physical side leaves stand-ins out (``without_stand_ins``): there the
shape's emission is the light, so the light is counted once.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from bench.laws import INVERSE_SQUARE, GLSpot
from bench.scene.mesh import cross_products
from bench.scene.model import Light, Scene, SceneError

STAND_IN_OFFSET = 2e-3  # of the model's bounding-box diagonal
STAND_IN_CONE = GLSpot(cutoff=90.0, exponent=1.0)  # a flat emitter's cos(theta)


def emitter_frame(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(area-weighted centroid, unit mean normal, area A, flatness |sum n dA| / A) of a triangle mesh."""
    crosses = cross_products(positions, faces)
    areas = np.linalg.norm(crosses, axis=1) / 2.0
    area = float(areas.sum())
    centres = np.asarray(positions, dtype=np.float64)[np.asarray(faces)].mean(axis=1)
    centroid = (centres * areas[:, None]).sum(axis=0) / max(area, 1e-300)
    summed = crosses.sum(axis=0) / 2.0
    length = float(np.linalg.norm(summed))
    normal = summed / length if length > 0 else np.zeros(3)
    return centroid, normal, area, length / area if area > 0 else 0.0


def stand_in_light(name: str, emission, positions: np.ndarray, faces: np.ndarray, offset: float) -> Light:
    """The GL spot that stands in for the emissive shape ``name`` (module docstring), ``offset`` off its surface."""
    centroid, normal, area, _ = emitter_frame(positions, faces)
    if not np.any(normal):
        raise SceneError(f"shape {name!r}: its emitting faces enclose it (no mean normal): no direction for a GL "
                         "stand-in; import with --gl-lights none")  # fmt: skip
    colour = tuple(float(c) * area / math.pi for c in emission[:3]) + (1.0,)
    return Light(position=(*(centroid + offset * normal).tolist(), 1.0), diffuse=colour, specular=colour,
                 spot_direction=tuple(normal.tolist()), cone=STAND_IN_CONE, falloff=INVERSE_SQUARE,
                 stands_in_for=name)  # fmt: skip


def stand_in_indices(scene: Scene) -> list[int]:
    """The indices of the lights that stand in for an emissive shape."""
    return [i for i, light in enumerate(scene.lights) if light.stands_in_for]


def without_stand_ins(scene: Scene) -> Scene:
    """``scene`` without its stand-in lights: the physical scene, whose emitters are the light."""
    return dataclasses.replace(scene, lights=tuple(light for light in scene.lights if not light.stands_in_for))
