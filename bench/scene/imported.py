"""A user's OBJ + MTL model as a scene: one shape per usemtl group, its MTL material, its emitters' GL stand-ins.

``import_model`` builds the scene in memory (what ``run-bench MODEL.obj``
runs); ``scene_text`` writes it as a scene file that refers to the OBJ by
relative path (``run-bench import``); ``import_notes`` names, for the
results' mapping notes, what of the MTL the testbench does not reproduce.

MTL to GL (``gl_material``): Ka ambient, Kd diffuse, Ks specular, Ns
shininess (GL's range is [0, 128]: larger values are clamped, noted), Ke
emission; illum 0 and 1 have no specular (Ks unused; illum 0's unlit
constant colour is not reproduced), illum 2 is Blinn-Phong, and the other
illum models, d / Tr, Ni and map_* are noted as not reproduced.  A model has
no ambient light: the global ambient is 0 (so the physical side has no
environment); a user who wants GL's 0.2 sets it in the scene file.

The camera (``framing_camera``): a front view along -z, vertical fov 40
degrees, 256 x 256 pixels, aimed at the centre of the model's bounding box
from the distance at which its bounding sphere just fills the field of view.

Stand-ins (``stand_in_light``): GL has no area light, so each emitter gets a
GL spot at its area-weighted centroid, moved off its surface along its
normal by ``STAND_IN_OFFSET`` times the model's size (so that shadow rays
from the lit surfaces do not graze the emitter), pointing along the normal,
cutoff 90, exponent 1, attenuation (0, 0, 1), diffuse and specular
Ke A / pi.  Why: far from it, a flat Lambertian emitter of radiance Ke and
area A has radiant intensity I(theta) = Ke A cos(theta), and the mapping's
point light of intensity pi Ld with 1/d^2 falloff and GL's cos^1 spot is
exactly that (``bench.ladder`` measures what the near field adds).
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np
import tomli_w

from bench.limits import MAX_LIGHTS_LIMIT
from bench.scene.mesh import cross_products
from bench.scene.model import MAX_LIGHTS, Camera, Light, LightModel, Material, Scene, SceneError, Shape
from bench.scene.obj import MtlMaterial, ObjError, ObjModel, read_obj

GL_LIGHTS = ("stand-in", "none")
CAMERA_FOV = 40.0
CAMERA_RESOLUTION = (256, 256)
STAND_IN_OFFSET = 2e-3  # of the model's bounding-box diagonal
SHININESS_MAX = 128.0
_BLACK = (0.0, 0.0, 0.0, 1.0)


def gl_material(m: MtlMaterial) -> Material:
    """The GL material of an MTL material (module docstring)."""
    specular = m.ks if m.illum >= 2 else (0.0, 0.0, 0.0)
    return Material(ambient=(*m.ka, 1.0), diffuse=(*m.kd, 1.0), specular=(*specular, 1.0), emission=(*m.ke, 1.0),
                    shininess=min(max(m.ns, 0.0), SHININESS_MAX), name=m.name)  # fmt: skip


def material_notes(m: MtlMaterial) -> list[str]:
    """What of ``m`` GL's material does not hold, one line each, naming the material."""
    where = f"material {m.name!r}"
    notes = []
    if m.ns > SHININESS_MAX:
        notes.append(f"{where}: Ns {m.ns:g} clamped to {SHININESS_MAX:g}, GL's largest shininess")
    if m.ns < 0:
        notes.append(f"{where}: Ns {m.ns:g} raised to 0, GL's smallest shininess")
    if m.illum == 0:
        notes.append(f"{where}: illum 0 (a constant colour, unlit) not reproduced: lit as illum 1 (diffuse only)")
    elif m.illum == 1 and max(m.ks) > 0:
        notes.append(f"{where}: illum 1 has no specular: Ks not used")
    elif m.illum > 2:
        notes.append(f"{where}: illum {m.illum} (reflection, refraction or transparency) not reproduced: lit as "
                     "illum 2 (Blinn-Phong)")  # fmt: skip
    if m.unsupported:
        notes.append(f"{where}: {', '.join(m.unsupported)} read, not reproduced")
    return notes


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
                 spot_direction=tuple(normal.tolist()), spot_exponent=1.0, spot_cutoff=90.0,
                 constant_attenuation=0.0, linear_attenuation=0.0, quadratic_attenuation=1.0,
                 stands_in_for=name)  # fmt: skip


def _shape_name(material: str, taken: set[str]) -> str:
    base = material or "default"
    name, k = base, 2
    while name in taken:
        name, k = f"{base} ({k})", k + 1
    taken.add(name)
    return name


def import_model(path: str | Path, gl_lights: str = "stand-in", scene_path: Path | None = None) -> Scene:
    """The scene of an OBJ + MTL model (module docstring); mesh filenames relative to ``scene_path``'s folder.

    ``scene_path``: where the scene file will be (default: the OBJ itself, for
    a scene run in memory).  Raises ``ObjError`` / ``SceneError`` naming the
    file and line for bad input.
    """
    if gl_lights not in GL_LIGHTS:
        raise SceneError(f"--gl-lights: must be one of {', '.join(GL_LIGHTS)}, got {gl_lights!r}")
    path = Path(path)
    model = read_obj(path)
    scene_path = scene_path or path
    relative = Path(os.path.relpath(path.resolve(), scene_path.resolve().parent)).as_posix()
    shapes, lights, taken = [], [], set()
    offset = STAND_IN_OFFSET * max(model_size(model.positions), 1e-6)
    for group in model.groups:
        material = gl_material(model.materials[group.material]) if group.material else Material()
        name = _shape_name(group.material, taken)
        shapes.append(Shape(type="mesh", name=name, filename=relative, usemtl=group.material, material=material,
                            normals="file" if group.has_normals else "face"))  # fmt: skip
        if gl_lights == "stand-in" and max(material.emission[:3]) > 0:
            lights.append(stand_in_light(name, material.emission, group.positions, group.faces, offset))
    if len(lights) > MAX_LIGHTS_LIMIT:
        raise ObjError(f"{path}: {len(lights)} emitters, more GL stand-ins than the limit {MAX_LIGHTS_LIMIT}; "
                       "import with --gl-lights none")  # fmt: skip
    light_model = LightModel(ambient=_BLACK, max_lights=max(MAX_LIGHTS, len(lights)))
    description = (f"{path.name} imported: {len(shapes)} usemtl group(s), {len(lights)} emitter(s) with a GL "
                   "stand-in" + ("" if gl_lights == "stand-in" else " (stand-ins off)"))  # fmt: skip
    return Scene(name=path.stem[:200] or "model", camera=framing_camera(model.positions), lights=tuple(lights),
                 light_model=light_model, shapes=tuple(shapes), description=description,
                 path=scene_path)  # fmt: skip


def import_notes(scene: Scene) -> list[str]:
    """What the scene's OBJ + MTL files hold that the testbench does not reproduce, one line each.

    For each OBJ that a shape takes a usemtl group of: the OBJ's own notes
    (``ObjModel.notes``) and each used material's (``material_notes``); and,
    with no global ambient, that the physical side has no environment.
    """
    notes: list[str] = []
    models: dict[Path, ObjModel] = {}
    for shape in scene.shapes:
        if shape.usemtl is None:
            continue
        path = Path(shape.filename)
        if not path.is_absolute() and scene.path is not None:
            path = Path(scene.path).parent / path
        if path not in models:
            models[path] = read_obj(path)
            notes += [f"{path.name}: {note}" for note in models[path].notes]
        material = models[path].materials.get(shape.usemtl)
        if material is not None:
            notes += [f"{path.name}: {note}" for note in material_notes(material)]
    if models and max(scene.light_model.ambient[:3]) <= 0:
        notes.append("light_model.ambient is 0: a model has no ambient light (its emitters are its light), so the "
                     "physical side has no environment")  # fmt: skip
    return list(dict.fromkeys(notes))


def stand_in_indices(scene: Scene) -> list[int]:
    """The indices of the lights that stand in for an emissive shape."""
    return [i for i, light in enumerate(scene.lights) if light.stands_in_for]


def without_stand_ins(scene: Scene) -> Scene:
    """``scene`` without its stand-in lights: the physical scene, whose emitters are the light."""
    return dataclasses.replace(scene, lights=tuple(light for light in scene.lights if not light.stands_in_for))


# ---------------------------------------------------------------------------
# The scene file


def _value(v) -> str:
    """One TOML value: numbers as Python's shortest round-trip repr, number lists on one line."""
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_value(c) for c in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return tomli_w.dumps({"x": v})[4:].strip()


def _table(data: dict) -> list[str]:
    return [f"{key} = {_value(value)}" for key, value in data.items()]


def _key(name: str) -> str:
    """A TOML key, quoted where it must be."""
    return tomli_w.dumps({name: 0}).rsplit(" = ", 1)[0]


def _material_fields(m: Material) -> dict:
    return {"ambient": m.ambient[:3], "diffuse": m.diffuse[:3], "specular": m.specular[:3],
            "emission": m.emission[:3], "shininess": m.shininess}  # fmt: skip


def _inline(m: Material) -> str:
    return "{ " + ", ".join(f"{k} = {_value(v)}" for k, v in _material_fields(m).items()) + " }"


def scene_text(scene: Scene, source: str) -> str:
    """``scene`` (from ``import_model``) as a scene file, with comments on where each part came from."""
    c = scene.camera
    out = [f"# Imported from {source} by run-bench import: one shape per usemtl group, its material the MTL's",
           "# (Ka ambient, Kd diffuse, Ks specular, Ns shininess, Ke emission). Edit freely.",
           *_table({"name": scene.name, "description": scene.description}), "",
           "[camera]  # automatic: a front view along -z framing the model; edit it for another view",
           *_table({"eye": c.eye, "target": c.target, "up": c.up, "fov": c.fov, "resolution": list(c.resolution)}), "",
           "[light_model]  # a model has no ambient light: its emitters are its light (GL's default ambient is 0.2)",
           *_table({"ambient": scene.light_model.ambient[:3]})]  # fmt: skip
    if scene.light_model.max_lights != MAX_LIGHTS:
        out += _table({"max_lights": scene.light_model.max_lights})
    for light in scene.lights:
        out += ["", f"[[lights]]  # GL's stand-in for the area light of {light.stands_in_for!r}: a spot at its "
                "centroid along its normal, Ke A / pi",
                *_table({"position": light.position, "diffuse": light.diffuse[:3], "specular": light.specular[:3],
                         "spot_direction": light.spot_direction, "spot_cutoff": light.spot_cutoff,
                         "spot_exponent": light.spot_exponent, "constant_attenuation": light.constant_attenuation,
                         "linear_attenuation": light.linear_attenuation,
                         "quadratic_attenuation": light.quadratic_attenuation,
                         "stands_in_for": light.stands_in_for})]  # fmt: skip
    named = {shape.material.name: shape.material for shape in scene.shapes if shape.material.name}
    for name, material in named.items():
        out += ["", f"[materials.{_key(name)}]  # the MTL's newmtl {name!r}", *_table(_material_fields(material))]
    for shape in scene.shapes:
        m = shape.material
        out += ["", "[[shapes]]",
                *_table({"type": shape.type, "name": shape.name, "filename": shape.filename, "usemtl": shape.usemtl,
                         "normals": shape.normals}),
                f"material = {_value(m.name) if m.name else _inline(m)}"]  # fmt: skip
    return "\n".join(out) + "\n"


def load_scene_or_model(path: str | Path) -> Scene:
    """A scene file, or an OBJ model imported in memory (``import_model``, stand-ins on)."""
    from bench.messages import shown_path
    from bench.scene.loader import load_scene  # the loader's module needs this one's names at import
    from bench.scene.ranges import check_ranges

    path = Path(path)
    if path.suffix.lower() != ".obj":
        return load_scene(path)
    try:
        scene = import_model(path)
        check_ranges(scene)
    except ObjError:
        raise
    except SceneError as err:  # a value of the MTL beyond the scene files' ranges: name the model
        raise SceneError(f"{shown_path(path)}: {err}") from None
    return scene
