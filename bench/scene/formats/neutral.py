"""The format-neutral model every reader returns: world-space parts by material, and a file's lights and camera.

``bench.scene.imported`` turns a ``Model`` into a scene: a mesh shape per
part (its ``usemtl`` is the part's key), the model's own lights (glTF's; an
OBJ has none) and GL stand-ins for its emitters, the model's camera or an
automatic one.  What a file holds that the testbench does not reproduce is in
``Model.notes`` (the file) and ``ModelPart.notes`` (a part's material).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.scene.model import Camera, Light, Material


@dataclass(frozen=True)
class ModelPart:
    """The faces of one material: ``key`` its name in the file (an OBJ's ``usemtl``), GL's ``material`` for it,
    ``positions`` (V, 3) in world space, ``faces`` (F, 3), ``normals`` (V, 3) or None, and ``notes`` on its
    material."""

    key: str
    material: Material
    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    notes: tuple[str, ...] = ()

    @property
    def has_normals(self) -> bool:
        return self.normals is not None


@dataclass(frozen=True)
class ModelLight:
    """A light of the file as GL's (world space): ``name`` in the file, the ``node`` it sits at, its ``kind``
    in the file's words (glTF's ``point``, ``spot``, ``directional``)."""

    name: str
    node: str
    light: Light
    kind: str = ""


@dataclass(frozen=True)
class ModelCamera:
    """The file's camera as the scene's, and the ``node`` that holds it."""

    camera: Camera
    node: str = ""


@dataclass(frozen=True)
class Model:
    """A model file's parts (in the file's order), every vertex they use, notes on the file as a whole, its own
    lights and camera (None: the importer frames the model), ``format`` (``OBJ``, ``glTF``) and what one part
    is, as the import's description counts them (``part_kind``)."""

    path: Path
    parts: tuple[ModelPart, ...]
    positions: np.ndarray
    notes: tuple[str, ...] = ()
    lights: tuple[ModelLight, ...] = ()
    camera: ModelCamera | None = None
    format: str = "OBJ"
    part_kind: str = "usemtl group"

    def part(self, key: str) -> ModelPart | None:
        return next((p for p in self.parts if p.key == key), None)
