"""The lab's scene as the page edits it: the scene file's data, one value changed at a time, checked by the loader.

A change names a value by its scene key (``bench.scene.keys``: the sweep's and the fit's keys, with an
index for a colour's channel or a vector's component: ``lights[0].diffuse[1]``,
``lights[0].quadratic_attenuation``, ``light_model.shading``).  It is set in a copy of the file's TOML data
and the scene is built again by ``scene_from_dict``, so a value gets exactly the checks a scene file's value
gets and a refusal is the loader's one line naming the file and the key.  What the file leaves to the
defaults (a colour it does not give, a named material) is filled in from the scene first, so every control
can be changed.  Nothing that names a file can be changed (``filename``), and a value is a number, a
boolean, a short string or a list of numbers, never a table.

``controls`` lists the page's controls: one per scene number (a colour by channel, a vector by component),
the light model's switches, each with its key, value and a slider's range.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.base.messages import shown, shown_path
from bench.laws import LIGHT_LEVEL_KEYS
from bench.scene import Scene, SceneError, scene_from_dict, to_plain, with_overrides
from bench.scene.keys import key_text, parse_key, set_value
from bench.scene.loader import read_toml

TESSELLATION = ("radius", "slices", "stacks", "subdivisions")
UNUSED = {"sphere": ("subdivisions",), "teapot": ("radius", "slices", "stacks")}  # others use none of TESSELLATION
MAX_TEXT = 64  # a string value's length: the switches' choices are a few characters
CHOICES = {"specular": ("blinn", "phong"), "shading": ("fragment", "vertex")}
SWITCHES = ("local_viewer", "two_side", "separate_specular", "clamp")
COLOURS = ("ambient", "diffuse", "specular", "emission")
VECTORS = ("position", "spot_direction", "eye", "target", "up", "translate", "rotate", "scale")
# The laws' keys first: GL's at the light's level, then the engines' laws' parameters.
LAW_RANGES = {"falloff.decay": (0, 4, 0.05), "cone.inner_angle": (0, 89.5, 0.5), "cone.outer_angle": (0.5, 90, 0.5),
              "cone.exponent": (0.05, 128, 0.05)}  # fmt: skip
NUMBERS = (*LIGHT_LEVEL_KEYS, "falloff.range", *LAW_RANGES, "shininess", "fov", "radius", "slices", "stacks",
           "subdivisions")  # fmt: skip


class EditError(SceneError):
    """A change the page asked for is refused; the message names the file and the key."""


@dataclass(frozen=True)
class Control:
    """One control of the page: its scene key, kind ("number", "switch" or "choice"), value and slider range."""

    key: str
    label: str
    kind: str
    value: Any
    low: float = 0.0
    high: float = 1.0
    step: float = 0.01
    choices: tuple[str, ...] = ()
    group: str = ""


def _checked_value(key: str, value: Any) -> Any:
    """``value`` if the page may send it (module docstring), else EditError naming the key."""
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if number and not math.isfinite(value):
        raise EditError(f"{key}: expected a finite number, got {shown(value)}")
    if isinstance(value, bool) or number or (isinstance(value, str) and len(value) <= MAX_TEXT):
        return value
    if isinstance(value, list) and 0 < len(value) <= 4 and all(isinstance(c, int | float) and not isinstance(c, bool)
                                                               for c in value):  # fmt: skip
        return value
    raise EditError(f"{key}: expected a number, true or false, a short string or a list of up to 4 numbers, "
                    f"got {shown(value)}")  # fmt: skip


def _filled(data: dict, segments: list[str | int], plain: dict) -> None:
    """Fill in, along ``segments``, what the file leaves to the scene's values (an array or a material by name)."""
    here, there = data, plain
    for i, seg in enumerate(segments[:-1]):
        nxt = segments[i + 1]
        if isinstance(seg, int):
            if not (isinstance(here, list) and isinstance(there, list) and seg < min(len(here), len(there))):
                return
            here, there = here[seg], there[seg]
            continue
        if not (isinstance(here, dict) and isinstance(there, dict) and seg in there):
            return
        if seg in ("material", "back_material") and isinstance(here.get(seg), str):
            here[seg] = {"base": here[seg]}
        if isinstance(nxt, int) and not isinstance(here.get(seg), list):
            here[seg] = copy.deepcopy(there[seg])  # a colour not given, or a scale given as one number
        elif seg not in here:
            here[seg] = {}
        here, there = here[seg], there[seg]


class EditedScene:
    """The scene file ``path`` as the page has changed it; ``scene`` is the last good one (with ``resolution``)."""

    def __init__(self, path: Path, resolution: tuple[int, int] | None = None):
        self.path = Path(path)
        self.resolution = resolution
        self.data = read_toml(self.path)
        self.scene = self._built(self.data)

    def _built(self, data: dict) -> Scene:
        return with_overrides(scene_from_dict(data, self.path), resolution=self.resolution)

    def change(self, key: Any, value: Any) -> Scene:
        """The scene with ``value`` at ``key``, which becomes the current one; EditError or the loader's
        SceneError (one line naming the file and the key), the current scene unchanged, if refused."""
        where = shown_path(self.path)
        try:
            segments = parse_key(key)
        except ValueError as err:
            raise EditError(f"{where}: {err}") from None
        key = key_text(segments)
        if "filename" in segments or segments[0] in ("name", "description", "materials"):
            raise EditError(f"{where}: {key}: not a value the lab changes (the scene is the one given to run-bench)")
        try:
            value = _checked_value(key, value)
        except EditError as err:
            raise EditError(f"{where}: {err}") from None
        data = copy.deepcopy(self.data)
        _filled(data, segments, _plain(self.scene))
        try:
            set_value(data, segments, value)
        except ValueError as err:
            raise EditError(f"{where}: {key}: {err}") from None
        scene = self._built(data)
        self.data, self.scene = data, scene
        return scene

    def file_scene(self) -> Scene:
        """The current scene at the file's own resolution (what "save scene" and "report" write)."""
        return scene_from_dict(self.data, self.path)


def _plain(scene: Scene) -> dict:
    """The scene's values as scene-file data (materials by their values; no missing back material)."""
    data = to_plain(scene)
    for shape in data["shapes"]:
        if shape.get("back_material") is None:
            shape.pop("back_material", None)
    return data


def _range(field: str, value: float) -> tuple[float, float, float]:
    """A slider's (low, high, step) for a number at ``field`` now ``value`` (a typed value may leave it)."""
    fixed = {"spot_exponent": (0, 128, 0.5), "shininess": (0, 128, 0.5), "fov": (1, 179, 0.5),
             "slices": (3, 128, 1), "stacks": (2, 128, 1), "subdivisions": (1, 32, 1)}  # fmt: skip
    if field in fixed or field in LAW_RANGES:
        return fixed.get(field) or LAW_RANGES[field]
    if field == "falloff.range":
        return (0.05, max(10.0, 2 * abs(value)), 0.05)
    if field == "spot_cutoff":
        return (0, 180 if value > 90 else 90, 0.5)
    if field.endswith("attenuation") or field in COLOURS or field in ("radius", "scale"):
        return (0, max(1.0, 2 * abs(value)), 0.01)
    return (min(-10.0, value - 5), max(10.0, value + 5), 0.05)  # coordinates, directions, angles


def _fields(obj: Any) -> list[tuple[str, Any]]:
    """(scene key, value) of each field of ``obj`` as a scene file names it: a light's laws by their parameters."""
    out = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if f.name in ("cone", "falloff") and hasattr(value, "parameters"):
            out += list(value.parameters().items())
        else:
            out.append((f.name, value))
    return out


def _numbers(prefix: str, obj: Any, group: str, skip: tuple[str, ...] = ()) -> list[Control]:
    out = []
    for name, value in _fields(obj):
        if name in skip:
            continue
        key = f"{prefix}.{name}"
        if isinstance(value, tuple) and (name in COLOURS or name in VECTORS):
            parts = ("r", "g", "b") if name in COLOURS else ("x", "y", "z", "w")
            for i, v in enumerate(value[:3] if name in COLOURS else value):
                low, high, step = _range(name, float(v))
                if i == 3:  # a rotation's angle, a position's w (0: directional, 1: positional)
                    low, high, step = (-180, 180, 0.5) if name == "rotate" else (0, 1, 1)
                label = f"{name} {'angle' if name == 'rotate' and i == 3 else parts[i]}"
                out.append(Control(f"{key}[{i}]", label, "number", float(v), low, high, step, group=group))
        elif isinstance(value, str) and name in CHOICES:
            out.append(Control(key, name, "choice", value, choices=CHOICES[name], group=group))
        elif isinstance(value, bool) and name in SWITCHES:
            out.append(Control(key, name.replace("_", " "), "switch", value, group=group))
        elif isinstance(value, int | float) and name in NUMBERS:
            low, high, step = _range(name, float(value))
            out.append(Control(key, name.replace("_", " "), "number", value, low, high, step, group=group))
    return out


def controls(scene: Scene) -> list[Control]:
    """The page's controls for ``scene``: the light model's, each light's, each shape's and its materials',
    the camera's (module docstring)."""
    out = _numbers("light_model", scene.light_model, "light model")
    for i, light in enumerate(scene.lights):
        out += _numbers(f"lights[{i}]", light, f"lights[{i}]")
    for i, shape in enumerate(scene.shapes):
        name = f"shapes[{i}] ({shape.name or shape.type})"
        out += _numbers(f"shapes[{i}]", shape, name, UNUSED.get(shape.type, TESSELLATION))
        for side in ("material", "back_material"):
            material = getattr(shape, side)
            if material is not None:
                out += _numbers(f"shapes[{i}].{side}", material, f"shapes[{i}].{side}")
    return out + _numbers("camera", scene.camera, "camera")
