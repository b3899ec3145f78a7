"""Reading TOML scene files: validation that names the file and the key, the classic GL materials, overrides.

``load_scene`` checks every key and type against the dataclasses of
``bench.scene.model`` and raises ``SceneError`` with one line naming the file
and the key; ``with_overrides`` applies command-line overrides, validated the
same way; ``scene_hash`` is the digest of everything that determines a render.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from bench.base.limits import MAX_SCENE_FILE_BYTES, MAX_SHAPES
from bench.base.messages import escape, listing, shown, shown_path
from bench.base.messages import key as shown_key
from bench.laws import LIGHT_LEVEL_KEYS, LawError, read_cone, read_falloff
from bench.laws.base import finite_number
from bench.scene.formats import model_files
from bench.scene.model import SHAPE_TYPES, Camera, Light, LightModel, Material, Scene, SceneError, Shape, to_plain
from bench.scene.ranges import check_ranges


@cache
def gl_materials() -> dict[str, Material]:
    """The classic table of 24 OpenGL materials (emerald ... yellow rubber), by name."""
    text = (resources.files("bench.scene") / "data" / "gl-materials.json").read_text()
    table = {}
    for entry in json.loads(text)["materials"]:
        table[entry["name"]] = Material(
            ambient=entry["ambient"],
            diffuse=entry["diffuse"],
            specular=entry["specular"],
            shininess=entry["shininess"],
            name=entry["name"],
        )
    return table


_TOP_KEYS = {"name", "description", "camera", "light_model", "lights", "materials", "shapes", "metres_per_unit"}
_MATERIAL_KEYS = {f.name for f in dataclasses.fields(Material)} | {"base"}


class _Reader:
    """Checks one TOML table against a dataclass, naming file and key on errors."""

    def __init__(self, path: Path | str):
        self.path = path
        self.shown = shown_path(path)

    def fail(self, key: str, message: str) -> SceneError:
        return SceneError(f"{self.shown}: {key}: {message}")

    def table(self, value: Any, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {type(value).__name__}")
        return value

    def build(self, cls: type, data: dict, key: str, allowed: set[str] | None = None, **extra: Any) -> Any:
        """Construct ``cls`` from ``data``; unknown keys and wrong types name ``key.sub``."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        allowed = set(fields) if allowed is None else allowed
        kwargs = {}
        for name, value in data.items():
            if name not in allowed:
                raise self.fail(f"{key}.{shown_key(name)}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
            if name in fields:
                kwargs[name] = self._typed(value, fields[name], f"{key}.{name}")
        kwargs.update(extra)
        try:
            return cls(**kwargs)
        except SceneError as err:
            # The dataclass names the field; prefix file and table.
            raise SceneError(f"{self.shown}: {key}.{err}") from None

    def _typed(self, value: Any, f: dataclasses.Field, key: str) -> Any:
        ann = str(f.type)
        if ann == "bool":
            if not isinstance(value, bool):
                raise self.fail(key, f"expected true or false, got {shown(value)}")
        elif ann == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.fail(key, f"expected an integer, got {shown(value)}")
        elif ann == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.fail(key, f"expected a number, got {shown(value)}")
            try:
                value = float(value)
            except OverflowError:
                raise self.fail(key, f"expected a finite number, got {shown(value)}") from None
        elif ann == "str":
            if not isinstance(value, str):
                raise self.fail(key, f"expected a string, got {shown(value)}")
        elif ann.startswith("tuple") or ann == "Color":

            def number(c: Any) -> bool:
                return isinstance(c, (int, float)) and not isinstance(c, bool)

            scalar_scale = f.name == "scale" and number(value)
            if not scalar_scale and (not isinstance(value, list) or not all(number(c) for c in value)):
                raise self.fail(key, f"expected a list of numbers, got {shown(value)}")
        return value


def load_scene(path: str | Path) -> Scene:
    """Read and validate a TOML scene file.

    Raises ``SceneError`` (one line, naming the file and the key) for a
    missing or malformed file, unknown keys, wrong types and values outside
    OpenGL's ranges.
    """
    path = Path(path)
    return scene_from_dict(read_toml(path), path)


def read_toml(path: str | Path, kind: str = "scene") -> dict:
    """A TOML file's data; ``SceneError`` (one line naming the file) when it is missing, too large or malformed.

    ``kind`` names the file in messages ("scene", "grid"): other TOML inputs get the scene files' errors.
    """
    path = Path(path)
    where = shown_path(path)
    try:
        if path.stat().st_size > MAX_SCENE_FILE_BYTES:
            hint = " (meshes belong in OBJ or PLY files)" if kind == "scene" else ""
            raise SceneError(
                f"{where}: the file is larger than {MAX_SCENE_FILE_BYTES >> 20} MiB; a {kind} is a few kB of TOML"
                + hint
            )
        return tomllib.loads(path.read_bytes().decode("utf-8-sig"))  # a UTF-8 byte-order mark is allowed
    except FileNotFoundError:
        raise SceneError(f"{where}: no such {kind} file") from None
    except OSError as err:
        raise SceneError(f"{where}: cannot read: {err.strerror or err}") from None
    except UnicodeDecodeError as err:
        raise SceneError(f"{where}: not UTF-8 text (byte {err.start}); save the {kind} file as UTF-8") from None
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{where}: malformed TOML: {err}") from None
    except RecursionError:
        raise SceneError(f"{where}: malformed TOML: arrays or tables nested too deeply") from None
    except ValueError as err:  # e.g. a NUL character in the file name
        raise SceneError(f"{where}: cannot read: {err}") from None


def scene_from_dict(data: dict, path: str | Path = "<scene>") -> Scene:
    """Build a ``Scene`` from already-parsed TOML data (see ``load_scene``)."""
    r = _Reader(path)
    if not isinstance(data, dict):
        raise r.fail("(top level)", f"expected a table, got {type(data).__name__}")
    for key in data:
        if key not in _TOP_KEYS:
            raise r.fail(shown_key(key), f"unknown key (allowed: {', '.join(sorted(_TOP_KEYS))})")
    name = data["name"] if "name" in data else (escape(Path(path).stem)[:200] or "scene")
    if not isinstance(name, str) or not name or not name.isprintable() or len(name) > 200:
        raise r.fail("name", f"expected one printable line of 1 to 200 characters, got {shown(name)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise r.fail("description", f"expected a string, got {shown(description)}")

    camera = r.build(Camera, r.table(data.get("camera", {}), "camera"), "camera")
    model = r.build(LightModel, r.table(data.get("light_model", {}), "light_model"), "light_model")

    lights_data = data.get("lights", [])
    if not isinstance(lights_data, list):
        raise r.fail("lights", "expected an array of tables ([[lights]])")
    if len(lights_data) > model.max_lights:
        raise r.fail(
            "lights",
            f"{len(lights_data)} lights but the light model allows {model.max_lights} (GL_MAX_LIGHTS); "
            "set light_model.max_lights to lift the limit",
        )
    metres_per_unit = data.get("metres_per_unit", 1.0)
    try:
        finite_number(metres_per_unit, "metres_per_unit")
    except LawError as err:
        raise SceneError(f"{r.shown}: {err}") from None
    if metres_per_unit <= 0:
        raise r.fail("metres_per_unit", f"must be > 0 (a scene unit in metres), got {metres_per_unit:g}")
    lights = tuple(
        _light(r, r.table(d, f"lights[{i}]"), f"lights[{i}]", metres_per_unit) for i, d in enumerate(lights_data)
    )
    for i, light in enumerate(lights):
        if light.position[3] not in (0.0, 1.0):
            w = light.position[3]
            raise r.fail(f"lights[{i}].position", f"w must be 0 (directional) or 1 (positional), got {w:g}")

    named = dict(gl_materials())
    for mname, mdata in r.table(data.get("materials", {}), "materials").items():
        named[mname] = _material(r, mdata, f"materials.{shown_key(mname)}", named, mname)

    shapes_data = data.get("shapes", [])
    if not isinstance(shapes_data, list) or not shapes_data:
        raise r.fail("shapes", "expected at least one [[shapes]] table")
    if len(shapes_data) > MAX_SHAPES:
        raise r.fail("shapes", f"{len(shapes_data)} shapes, more than the limit {MAX_SHAPES}")
    shapes = []
    for i, sdata in enumerate(shapes_data):
        key = f"shapes[{i}]"
        sdata = dict(r.table(sdata, key))
        extra = {}
        for mkey in ("material", "back_material"):
            if mkey in sdata:
                extra[mkey] = _material(r, sdata.pop(mkey), f"{key}.{mkey}", named, "")
        if "type" not in sdata:
            raise r.fail(f"{key}.type", f"missing (one of {', '.join(SHAPE_TYPES)})")
        shape = r.build(Shape, sdata, key, **extra)
        if shape.type == "mesh":
            mesh_path = Path(shape.filename)
            if not mesh_path.is_absolute():
                mesh_path = Path(path).parent / mesh_path
            try:
                found = mesh_path.is_file()
            except (OSError, ValueError):  # a NUL character or an over-long name
                found = False
            if not found:
                raise r.fail(f"{key}.filename", f"mesh file not found: {shown_path(mesh_path)}")
        shapes.append(shape)
    scene = Scene(
        name=name,
        camera=camera,
        lights=lights,
        light_model=model,
        shapes=tuple(shapes),
        description=description,
        path=Path(path),
        metres_per_unit=float(metres_per_unit),
    )
    try:
        check_ranges(scene)
    except SceneError as err:
        raise SceneError(f"{r.shown}: {err}") from None
    return scene


_LIGHT_FIELDS = {f.name for f in dataclasses.fields(Light)} - {"cone", "falloff"}


def _light(r: _Reader, data: dict, key: str, metres_per_unit: float = 1.0) -> Light:
    """A light's table: its own fields, and its laws from their fields (``bench.laws``: GL's by default)."""
    allowed = _LIGHT_FIELDS | set(LIGHT_LEVEL_KEYS) | {"falloff", "cone"}
    for name in data:
        if name not in allowed:
            raise r.fail(f"{key}.{shown_key(name)}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    try:
        cone, falloff = read_cone(data), read_falloff(data, metres_per_unit)
    except LawError as err:
        raise SceneError(f"{r.shown}: {key}.{err}") from None
    own = {name: value for name, value in data.items() if name in _LIGHT_FIELDS}
    return r.build(Light, own, key, cone=cone, falloff=falloff)


def _material(r: _Reader, value: Any, key: str, named: dict[str, Material], name: str) -> Material:
    """A material given by name (the GL table or [materials]) or inline, optionally based on a named one."""
    if isinstance(value, str):
        if value not in named:
            raise r.fail(key, f"unknown material {shown(value)} (known: {listing(sorted(named, key=str))})")
        return named[value]
    data = dict(r.table(value, key))
    base = Material()
    if "base" in data:
        base_name = data.pop("base")
        if not isinstance(base_name, str) or base_name not in named:
            known = listing(sorted(named, key=str))
            raise r.fail(f"{key}.base", f"unknown material {shown(base_name)} (known: {known})")
        base = named[base_name]
    for k in data:
        if k not in _MATERIAL_KEYS or k == "name":
            allowed = ", ".join(sorted(_MATERIAL_KEYS - {"name"}))
            raise r.fail(f"{key}.{shown_key(k)}", f"unknown key (allowed: {allowed})")
    merged = {f.name: getattr(base, f.name) for f in dataclasses.fields(Material)}
    checked = r.build(Material, data, key, allowed=_MATERIAL_KEYS, name=name or base.name)
    merged.update({k: getattr(checked, k) for k in data})
    merged["name"] = name or base.name
    return Material(**merged)


def with_overrides(
    scene: Scene,
    *,
    resolution: tuple[int, int] | None = None,
    shading: str | None = None,
    specular: str | None = None,
) -> Scene:
    """The scene with command-line overrides applied (validated like the file's values, named like them)."""
    camera, model = scene.camera, scene.light_model
    where = shown_path(scene.path) if scene.path is not None else "<scene>"
    try:
        if resolution is not None:
            camera = dataclasses.replace(camera, resolution=resolution)  # Camera makes it a tuple
    except SceneError as err:
        raise SceneError(f"{where}: camera.{err}") from None
    try:
        if shading is not None:
            model = dataclasses.replace(model, shading=shading)
        if specular is not None:
            model = dataclasses.replace(model, specular=specular)
    except SceneError as err:
        raise SceneError(f"{where}: light_model.{err}") from None
    return dataclasses.replace(scene, camera=camera, light_model=model)


# Fields added after references were stored, hashed only where set: a scene without them keeps its hash.
_LATER_FIELDS = {"usemtl": None, "stands_in_for": "", "metres_per_unit": 1.0}


def _hashed(plain):
    if isinstance(plain, dict):
        return {k: _hashed(v) for k, v in plain.items() if not (k in _LATER_FIELDS and v == _LATER_FIELDS[k])}
    if isinstance(plain, list):
        return [_hashed(v) for v in plain]
    return plain


def scene_hash(scene: Scene) -> str:
    """A digest of everything that determines the renders (not the file's comments): the scene's data, each mesh
    file's bytes and those of the files a model refers to (``bench.scene.formats.model_files``: a glTF's buffers
    and images)."""
    text = json.dumps(_hashed(to_plain(scene)), sort_keys=True)
    for shape in scene.shapes:
        if shape.type == "mesh" and scene.path is not None:
            mesh = Path(shape.filename)
            mesh = mesh if mesh.is_absolute() else scene.path.parent / mesh
            text += hashlib.sha256(mesh.read_bytes()).hexdigest()
            for other in model_files(mesh):
                text += hashlib.sha256(other.read_bytes()).hexdigest()
    return hashlib.sha256(text.encode()).hexdigest()[:16]


DEFAULT_SCENES = Path("scenes")


def resolve_scenes(names: list[str], folder: Path = DEFAULT_SCENES) -> list[Path]:
    """Scene paths from command-line names: files, or stems of files in ``folder`` (FileNotFoundError naming it).

    No names: every ``*.toml`` in ``folder``.
    """
    from bench.base.messages import one_line

    if not names:
        found = sorted(folder.glob("*.toml"))
        if not found:
            raise FileNotFoundError(f"{folder}/: no scene files (*.toml); run from the project folder")
        return found
    paths = []
    for name in names:
        path = Path(name)
        try:
            if not path.exists() and not path.suffix:
                path = folder / f"{name}.toml"
            found = path.is_file()
        except OSError:  # e.g. a name too long for the file system
            found = False
        if not found:
            shown = one_line(name, 160)
            raise FileNotFoundError(f"{shown}: no such scene file (nor {folder}/{shown}.toml)")
        paths.append(path)
    return paths
