"""A user's model file as a scene: one shape per part (material) of the model, its emitters' GL stand-ins.

``import_model`` builds the scene in memory (what ``run-bench MODEL.obj``
runs) from any format ``bench.scene.formats`` reads; ``scene_text`` writes it
through the one scene writer (``bench.scene.writer``) as a scene file that
refers to the model by relative path (``run-bench import``); ``import_notes``
names, for the results' mapping notes, what of the model the testbench does
not reproduce.

The material of each part is the format's mapping to GL (for OBJ + MTL,
``bench.scene.formats.obj.gl_material``: Ka ambient, Kd diffuse, Ks
specular, Ns shininess clamped to GL's [0, 128], Ke emission; for glTF,
``bench.scene.formats.gltf_mapping``: metallic-roughness as Blinn-Phong).  A
model has no ambient light: the global ambient is 0 (so the physical side has
no environment); a user who wants GL's 0.2 sets it in the scene file.

The model's own lights (glTF's KHR_lights_punctual) come first, as the
reader maps them; then each emitter's GL stand-in (``bench.scene.standins``).
The camera is the model's (a glTF camera) or ``framing_camera``: a front view
along -z, vertical fov 40 degrees, 256 x 256 pixels, aimed at the centre of
the model's bounding box from the distance at which its bounding sphere just
fills the field of view.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from bench.base.limits import MAX_LIGHTS_LIMIT
from bench.scene.formats import Model, is_model, read_model
from bench.scene.model import MAX_LIGHTS, Camera, LightModel, ModelError, Scene, SceneError, Shape
from bench.scene.standins import STAND_IN_OFFSET, stand_in_light

GL_LIGHTS = ("stand-in", "none")
CAMERA_FOV = 40.0
CAMERA_RESOLUTION = (256, 256)
_BLACK = (0.0, 0.0, 0.0, 1.0)
HEADER = ("Imported from {source} by run-bench import: one shape per usemtl group, its material the MTL's",
          "(Ka ambient, Kd diffuse, Ks specular, Ns shininess, Ke emission). Edit freely.")  # fmt: skip
HEADERS = {"OBJ": HEADER,
           "glTF": ("Imported from {source} by run-bench import: one shape per material (world space), its material",
                    "glTF's as Blinn-Phong, its lights GL's (docs/gltf.md). Edit freely.")}  # fmt: skip


def framing_camera(positions: np.ndarray) -> Camera:
    """The automatic camera: along -z at the bounding box's centre, its bounding sphere filling fov 40."""
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    centre = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)
    distance = radius / math.sin(math.radians(CAMERA_FOV / 2.0))
    eye = centre + np.array([0.0, 0.0, distance])
    return Camera(eye=tuple(eye.tolist()), target=tuple(centre.tolist()), up=(0.0, 1.0, 0.0), fov=CAMERA_FOV,
                  resolution=CAMERA_RESOLUTION)  # fmt: skip


def model_size(positions: np.ndarray) -> float:
    """The length of the bounding box's diagonal."""
    return float(np.linalg.norm(np.ptp(positions, axis=0))) if len(positions) else 0.0


def _shape_name(material: str, taken: set[str]) -> str:
    base = material or "default"
    name, k = base, 2
    while name in taken:
        name, k = f"{base} ({k})", k + 1
    taken.add(name)
    return name


def import_model(path: str | Path, gl_lights: str = "stand-in", scene_path: Path | None = None) -> Scene:
    """The scene of a model file (module docstring); mesh filenames relative to ``scene_path``'s folder.

    ``scene_path``: where the scene file will be (default: the model itself,
    for a scene run in memory).  Raises ``SceneError`` (``ObjError`` for
    OBJ) naming the file and line for bad input.
    """
    if gl_lights not in GL_LIGHTS:
        raise SceneError(f"--gl-lights: must be one of {', '.join(GL_LIGHTS)}, got {gl_lights!r}")
    path = Path(path)
    model = read_model(path)
    scene_path = scene_path or path
    relative = Path(os.path.relpath(path.resolve(), scene_path.resolve().parent)).as_posix()
    shapes, lights, taken = [], [m.light for m in model.lights], set()
    offset = STAND_IN_OFFSET * max(model_size(model.positions), 1e-6)
    for part in model.parts:
        name = _shape_name(part.key, taken)
        shapes.append(Shape(type="mesh", name=name, filename=relative, usemtl=part.key, material=part.material,
                            normals="file" if part.has_normals else "face"))  # fmt: skip
        if gl_lights == "stand-in" and max(part.material.emission[:3]) > 0:
            lights.append(stand_in_light(name, part.material.emission, part.positions, part.faces, offset))
    stand_ins = len(lights) - len(model.lights)
    if len(lights) > MAX_LIGHTS_LIMIT:
        raise ModelError(f"{path}: {len(model.lights)} lights and {stand_ins} emitters, more GL lights than the limit "
                         f"{MAX_LIGHTS_LIMIT}" + ("; import with --gl-lights none" if stand_ins else ""))  # fmt: skip
    light_model = LightModel(ambient=_BLACK, max_lights=max(MAX_LIGHTS, len(lights)))
    own = f"{len(model.lights)} light(s), " if model.lights else ""
    description = (f"{path.name} imported: {len(shapes)} {model.part_kind}(s), {own}{stand_ins} emitter(s) with a GL "
                   "stand-in" + ("" if gl_lights == "stand-in" else " (stand-ins off)"))  # fmt: skip
    camera = model.camera.camera if model.camera is not None else framing_camera(model.positions)
    return Scene(name=path.stem[:200] or "model", camera=camera, lights=tuple(lights), light_model=light_model,
                 shapes=tuple(shapes), description=description, path=scene_path)  # fmt: skip


def scene_text(scene: Scene, source: str) -> str:
    """``scene`` (from ``import_model``) as a scene file at ``scene.path``, with comments on where each part came
    from (``bench.scene.writer.scene_toml``, which checks that it loads back)."""
    from bench.scene.writer import scene_toml  # the writer reads scenes back through the loader

    model = _model_of(scene)
    camera = "automatic: a front view along -z framing the model; edit it for another view"
    if model is not None and model.camera is not None:
        camera = f"the glTF camera of {model.camera.node}: yfov, aspectRatio and its node's world transform"
    comments = {
        "camera": camera,
        "light_model": "a model has no ambient light: its emitters are its light (GL's default ambient is 0.2)",
    }
    for i, own in enumerate(model.lights if model is not None else ()):
        comments[f"lights[{i}]"] = (f"the glTF {own.kind} light {own.name!r} at {own.node}: intensity x colour / pi, "
                                    "the gltf law")  # fmt: skip
    for i, light in enumerate(scene.lights):
        if light.stands_in_for:
            comments[f"lights[{i}]"] = (f"GL's stand-in for the area light of {light.stands_in_for!r}: a spot at its "
                                        "centroid along its normal, Ke A / pi")  # fmt: skip
    for shape in scene.shapes:
        if shape.material.name and (model is None or model.format == "OBJ"):
            comments[f"materials.{shape.material.name}"] = f"the MTL's newmtl {shape.material.name!r}"
        elif shape.material.name:
            comments[f"materials.{shape.material.name}"] = f"the glTF material {shape.material.name!r} as Blinn-Phong"
    header = [line.format(source=source) for line in HEADERS.get(model.format if model else "OBJ", HEADER)]
    return scene_toml(scene, Path(scene.path or source), absolute_paths=False, header=header, comments=comments)


def _model_of(scene: Scene) -> Model | None:
    """The model file the scene's first part-selecting shape reads (the import's model), None if none."""
    for shape in scene.shapes:
        if shape.usemtl is not None:
            path = Path(shape.filename)
            if not path.is_absolute() and scene.path is not None:
                path = Path(scene.path).parent / path
            return read_model(path)
    return None


def import_notes(scene: Scene) -> list[str]:
    """What the scene's model files hold that the testbench does not reproduce, one line each.

    For each model that a shape takes a part of: the file's own notes
    (``Model.notes``) and each used part's (``ModelPart.notes``, on its
    material); and, with no global ambient, that the physical side has no
    environment.
    """
    notes: list[str] = []
    models = {}
    for shape in scene.shapes:
        if shape.usemtl is None:
            continue
        path = Path(shape.filename)
        if not path.is_absolute() and scene.path is not None:
            path = Path(scene.path).parent / path
        if path not in models:
            models[path] = read_model(path)
            notes += [f"{path.name}: {note}" for note in models[path].notes]
        part = models[path].part(shape.usemtl)
        if part is not None:
            notes += [f"{path.name}: {note}" for note in part.notes]
    if models and max(scene.light_model.ambient[:3]) <= 0:
        notes.append("light_model.ambient is 0: a model has no ambient light (its emitters are its light), so the "
                     "physical side has no environment")  # fmt: skip
    return list(dict.fromkeys(notes))


def load_scene_or_model(path: str | Path) -> Scene:
    """A scene file, or a model file imported in memory (``import_model``, stand-ins on)."""
    from bench.base.messages import shown_path
    from bench.scene.loader import load_scene  # the loader's module needs this one's names at import
    from bench.scene.ranges import check_ranges

    path = Path(path)
    if not is_model(path):
        return load_scene(path)
    try:
        scene = import_model(path)
        check_ranges(scene)
    except ModelError:
        raise
    except SceneError as err:  # a value of the model beyond the scene files' ranges: name the model
        raise SceneError(f"{shown_path(path)}: {err}") from None
    return scene


__all__ = ["framing_camera", "import_model", "import_notes", "load_scene_or_model", "scene_text"]
