"""One reader per model format, chosen by the file's suffix (``READERS``), each returning one ``Model``.

A ``Model`` is format-neutral (``bench.scene.formats.neutral``): its parts
(the faces of one material in world space, GL's material for them and the
part's key in its file, which a mesh shape's ``usemtl`` selects), every
vertex for its extent, what the file holds that the testbench does not
reproduce, by part, and the file's own lights and camera.
``bench.scene.imported`` turns a model into a scene;
``bench.scene.geometry`` reads a mesh shape's part.  A new format is one
reader here, behind its suffix.  ``model_files`` names the other files a
model refers to (a glTF's buffers and images), which its scene's hash covers.
Readers: ``.obj`` (``bench.scene.formats.obj``), ``.gltf`` and ``.glb``
(``bench.scene.formats.gltf``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from bench.base.messages import shown_path
from bench.scene.formats import obj
from bench.scene.formats.gltf import read_gltf
from bench.scene.formats.gltf_file import referenced_files
from bench.scene.formats.neutral import Model, ModelCamera, ModelLight, ModelPart
from bench.scene.model import Material, ModelError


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


READERS: dict[str, Callable[[Path], Model]] = {".obj": _read_obj, ".gltf": read_gltf, ".glb": read_gltf}
# The other files a model refers to, by suffix (an OBJ's MTL files are not among them: its scenes keep their hash).
REFERENCED: dict[str, Callable[[Path], tuple[Path, ...]]] = {".gltf": referenced_files, ".glb": referenced_files}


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


def model_files(path: str | Path) -> tuple[Path, ...]:
    """The files besides ``path`` that its model is read from (a glTF's external buffers and images), checked as
    the reader checks them; () for a format whose other files are not hashed, or a file of no model format."""
    path = Path(path)
    referenced = REFERENCED.get(path.suffix.lower())
    return referenced(path) if referenced is not None else ()


__all__ = ["READERS", "Model", "ModelCamera", "ModelLight", "ModelPart", "is_model", "model_files", "read_model"]
