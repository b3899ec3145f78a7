"""One reader per model format, chosen by the file's suffix (``READERS``), each returning one ``Model``.

A ``Model`` is format-neutral: its parts (the faces of one material, GL's
material for them and the part's key in its file, which a mesh shape's
``usemtl`` selects), every vertex for its extent, and what the file holds
that the testbench does not reproduce, by part.  ``bench.scene.imported``
turns a model into a scene; ``bench.scene.geometry`` reads a mesh shape's part.
A new format is one reader here, behind its suffix.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.base.messages import shown_path
from bench.scene.formats import obj
from bench.scene.model import Material, ModelError


@dataclass(frozen=True)
class ModelPart:
    """The faces of one material: ``key`` its name in the file (an OBJ's ``usemtl``), GL's ``material`` for it,
    ``positions`` (V, 3), ``faces`` (F, 3), ``normals`` (V, 3) or None, and ``notes`` on its material."""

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
class Model:
    """A model file's parts (in the file's order), every vertex they use, and notes on the file as a whole."""

    path: Path
    parts: tuple[ModelPart, ...]
    positions: np.ndarray
    notes: tuple[str, ...] = ()

    def part(self, key: str) -> ModelPart | None:
        return next((p for p in self.parts if p.key == key), None)


def _read_obj(path: Path) -> Model:
    model = obj.read_obj(path)
    parts = []
    for group in model.groups:
        mtl = model.materials.get(group.material) if group.material else None
        parts.append(ModelPart(key=group.material, material=obj.gl_material(mtl) if mtl else Material(),
                               positions=group.positions, faces=group.faces,
                               normals=group.normals if group.has_normals else None,
                               notes=tuple(obj.material_notes(mtl)) if mtl else ()))  # fmt: skip
    return Model(path=model.path, parts=tuple(parts), positions=model.positions, notes=model.notes)


READERS: dict[str, Callable[[Path], Model]] = {".obj": _read_obj}


def is_model(path: str | Path) -> bool:
    """Whether ``path`` names a model file a reader takes (by its suffix)."""
    return Path(path).suffix.lower() in READERS


def read_model(path: str | Path) -> Model:
    """The model in ``path``, by the reader of its suffix; ``SceneError`` naming the file for another suffix."""
    path = Path(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise ModelError(f"{shown_path(path)}: not a model file this testbench reads (suffixes: {', '.join(READERS)})")
    return reader(path)
