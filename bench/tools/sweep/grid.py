"""GRID.toml: a base scene and axes over its fields; every point of the grid is a full scene.

A value is set in the base scene's TOML data at its dotted key (``lights[0].quadratic_attenuation``,
``lights[0].position[1]``, ``shapes[0].material.shininess``, ``camera.eye``) and the point's scene is
then built by the scene loader (``scene_from_dict``), so every value gets exactly the checks a scene
file's value gets.  An axis with several keys sets them together (zipped); separate axes are crossed,
or zipped with ``combine = "zip"``.  Anything wrong is a ``GridError``: one line naming the grid
file and the key (``docs/sweep.md`` gives the format).
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Any

from bench.base.limits import MAX_RESOLUTION, check_seed, check_spp
from bench.base.messages import escape, shown, shown_path
from bench.base.messages import key as shown_key
from bench.report.format import compact, slug
from bench.scene import Scene, SceneError, scene_from_dict, scene_hash
from bench.scene.keys import key_text, parse_key, set_value
from bench.scene.loader import read_toml
from bench.tools.sweep.figures import check_figure

MAX_POINTS = 4096  # a sweep is a parameter study, not a render farm's queue
MAX_AXES = 8
_TOP_KEYS = {"name", "description", "scene", "combine", "run", "axes", "atlas"}
_AXIS_KEYS = {"name", "key", "keys", "values", "range", "labels"}
_RUN_KEYS = {"spp", "seed", "resolution"}


class GridError(SceneError):
    """A grid file is invalid; the message names the file and the key."""


@dataclass(frozen=True)
class Axis:
    """One dimension of the grid: its keys (several: set together) and, per value, one entry per key."""

    name: str
    keys: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]
    labels: tuple[str, ...]


@dataclass(frozen=True)
class Point:
    """One variant of the base scene: where it sits in the grid, what it sets, its scene and TOML data."""

    index: int
    coords: tuple[int, ...]  # per axis, the index of its value
    labels: tuple[str, ...]  # per axis, the value's label
    values: dict[str, Any]  # dotted key -> value set
    data: dict[str, Any]  # the point's scene as TOML data (what a worker is sent)
    scene: Scene

    @property
    def scene_hash(self) -> str:
        return scene_hash(self.scene)


@dataclass(frozen=True)
class Grid:
    """A parsed grid file (``load_grid``)."""

    path: Path
    name: str
    description: str
    base: Path  # the base scene file
    base_data: dict[str, Any]
    combine: str  # "cross" or "zip"
    axes: tuple[Axis, ...]
    run: dict[str, Any]  # defaults of --spp, --seed, --resolution
    figures: tuple[str, ...] | None  # the atlas's figures, None: the default choice

    @property
    def stem(self) -> str:
        """The base scene's stem: the folder each point's scene page is written to."""
        return self.base.stem


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def load_grid(path: str | Path) -> Grid:
    """Read and check a grid file and its base scene; ``GridError`` (or the loader's ``SceneError``) if bad."""
    path = Path(path)
    where = shown_path(path)
    data = read_toml(path, "grid")

    def fail(key: str, message: str) -> GridError:
        return GridError(f"{where}: {key}: {message}")

    for k in data:
        if k not in _TOP_KEYS:
            raise fail(shown_key(k), f"unknown key (allowed: {', '.join(sorted(_TOP_KEYS))})")
    for k in ("name", "description"):
        if not isinstance(data.get(k, ""), str):
            raise fail(k, f"expected a string, got {shown(data[k])}")
    if "scene" not in data:
        raise fail("scene", "missing: the base scene file, relative to the grid file")
    if not isinstance(data["scene"], str) or not data["scene"]:
        raise fail("scene", f"expected the base scene's file name, got {shown(data['scene'])}")
    base = Path(os.path.normpath(path.parent / data["scene"]))
    if slug(base.stem, set()) != base.stem:
        raise fail(
            "scene",
            f"the file name {shown(base.stem)} names each point's folder: use letters, digits, '.', '_' and '-' only",
        )
    try:
        base_data = read_toml(base)
        scene_from_dict(copy.deepcopy(base_data), base)  # the base scene itself must load
    except SceneError as err:
        raise fail("scene", str(err)) from None
    combine = data.get("combine", "cross")
    if combine not in ("cross", "zip"):
        raise fail("combine", f"must be 'cross' (every combination) or 'zip' (side by side), got {shown(combine)}")
    run = _run_table(data.get("run", {}), fail)
    axes_data = data.get("axes")
    if not isinstance(axes_data, list) or not axes_data or not all(isinstance(a, dict) for a in axes_data):
        raise fail("axes", "expected at least one [[axes]] table")
    if len(axes_data) > MAX_AXES:
        raise fail("axes", f"{len(axes_data)} axes, more than the limit {MAX_AXES}")
    axes = [_axis(a, f"axes[{i}]", fail) for i, a in enumerate(axes_data)]
    _check_keys(axes, fail)
    if combine == "zip":
        for i, axis in enumerate(axes[1:], 1):
            if len(axis.values) != len(axes[0].values):
                raise fail(
                    f"axes[{i}].values",
                    f"{len(axis.values)} values, but axes[0] has {len(axes[0].values)}: "
                    "zipped axes need the same number",
                )
    count = len(axes[0].values) if combine == "zip" else math.prod(len(a.values) for a in axes)
    if count > MAX_POINTS:
        raise fail("axes", f"{count} points, more than the limit {MAX_POINTS}; sweep fewer values")
    atlas = data.get("atlas", {})
    if not isinstance(atlas, dict):
        raise fail("atlas", f"expected a table, got {shown(atlas)}")
    for k in atlas:
        if k != "figures":
            raise fail(f"atlas.{shown_key(k)}", "unknown key (allowed: figures)")
    figures = atlas.get("figures")
    if figures is not None:
        if not isinstance(figures, list) or not figures:
            raise fail("atlas.figures", f"expected a non-empty array of figure names, got {shown(figures)}")
        for i, name in enumerate(figures):
            problem = check_figure(name)
            if problem:
                raise fail(f"atlas.figures[{i}]", problem)
        figures = tuple(figures)
    grid = Grid(
        path,
        data.get("name", "") or base.stem,
        data.get("description", ""),
        base,
        base_data,
        combine,
        tuple(axes),
        run,
        figures,
    )
    for a, axis in enumerate(axes):  # each value alone: an error names its axis and value
        for j, values in enumerate(axis.values):
            _build(grid, {k: v for k, v in zip(axis.keys, values)}, None, f"axes[{a}]", j)
    return grid


def _run_table(run: Any, fail) -> dict[str, Any]:
    if not isinstance(run, dict):
        raise fail("run", f"expected a table, got {shown(run)}")
    for k in run:
        if k not in _RUN_KEYS:
            raise fail(f"run.{shown_key(k)}", f"unknown key (allowed: {', '.join(sorted(_RUN_KEYS))})")
    for name, check in (("spp", check_spp), ("seed", check_seed)):
        try:
            if name in run:
                check(run[name])
        except ValueError as err:
            raise fail(f"run.{name}", str(err).removeprefix(f"{name}: ")) from None
    res = run.get("resolution")
    if res is not None and not (
        isinstance(res, list)
        and len(res) == 2
        and all(isinstance(r, int) and not isinstance(r, bool) and 1 <= r <= MAX_RESOLUTION for r in res)
    ):
        raise fail("run.resolution", f"expected [width, height], integers in [1, {MAX_RESOLUTION}], got {shown(res)}")
    return {k: (tuple(v) if k == "resolution" else v) for k, v in run.items()}


def _axis(data: dict[str, Any], at: str, fail) -> Axis:
    for k in data:
        if k not in _AXIS_KEYS:
            raise fail(f"{at}.{shown_key(k)}", f"unknown key (allowed: {', '.join(sorted(_AXIS_KEYS))})")
    if ("key" in data) == ("keys" in data):
        raise fail(at, "give either key (one field) or keys (several, set together)")
    if "keys" in data:
        keys = data["keys"]
        if not isinstance(keys, list) or not keys:
            raise fail(f"{at}.keys", f"expected a non-empty array of dotted keys, got {shown(keys)}")
        keys_at = [f"{at}.keys[{i}]" for i in range(len(keys))]
    else:
        keys, keys_at = [data["key"]], [f"{at}.key"]
    for k, k_at in zip(keys, keys_at):
        try:
            parse_key(k)
        except ValueError as err:
            raise fail(k_at, str(err)) from None
    if ("values" in data) == ("range" in data):
        raise fail(at, "give either values (a list) or range (start, stop and num or step)")
    if "range" in data:
        if len(keys) != 1:
            raise fail(f"{at}.range", "a range sets one key; give values (one list per value) for several keys")
        raw = [[v] for v in _range(data["range"], f"{at}.range", fail)]
    else:
        raw = data["values"]
        if not isinstance(raw, list) or not raw:
            raise fail(f"{at}.values", f"expected a non-empty array, got {shown(raw)}")
        if "key" in data:  # one key: each value is the value itself
            raw = [[v] for v in raw]
        for j, v in enumerate(raw):
            if not isinstance(v, list) or len(v) != len(keys):
                raise fail(
                    f"{at}.values[{j}]",
                    f"expected a list of {len(keys)} value{'s' * (len(keys) > 1)} (one per key), got {shown(v)}",
                )
    if len(raw) > MAX_POINTS:
        raise fail(f"{at}.values", f"{len(raw)} values, more than the limit {MAX_POINTS}")
    labels = data.get("labels")
    if labels is None:
        labels = [
            escape(compact(v[0]) if len(keys) == 1 else "(" + ", ".join(compact(x) for x in v) + ")") or "''"
            for v in raw
        ]
    elif not isinstance(labels, list) or len(labels) != len(raw) or not all(isinstance(s, str) for s in labels):
        raise fail(f"{at}.labels", f"expected {len(raw)} strings, one per value, got {shown(labels)}")
    for j, label in enumerate(labels):
        if not label or not label.isprintable():
            raise fail(f"{at}.labels[{j}]", f"expected one printable line, got {shown(label)}")
    name = data.get("name", keys[0] if len(keys) == 1 else ", ".join(keys))
    if not isinstance(name, str) or not name.isprintable():
        raise fail(f"{at}.name", f"expected one printable line, got {shown(name)}")
    return Axis(name[:120], tuple(keys), tuple(tuple(v) for v in raw), tuple(s[:120] for s in labels))


def _range(spec: Any, at: str, fail) -> list[float]:
    """start, stop and num (evenly spaced, both ends included) or step (from start while <= stop)."""
    if not isinstance(spec, dict) or set(spec) - {"start", "stop", "num", "step"}:
        raise fail(at, f"expected a table of start, stop and num or step, got {shown(spec)}")
    if not all(_is_number(spec.get(k)) for k in ("start", "stop")) or ("num" in spec) == ("step" in spec):
        raise fail(at, f"expected numbers start and stop and one of num or step, got {shown(spec)}")
    start, stop = float(spec["start"]), float(spec["stop"])
    if "num" in spec:
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_POINTS:
            raise fail(f"{at}.num", f"expected an integer in [1, {MAX_POINTS}], got {shown(num)}")
        if num == 1:
            return [start]
        return [float(f"{start + (stop - start) * k / (num - 1):.12g}") for k in range(num)]
    step = spec["step"]
    if not _is_number(step) or step == 0 or (stop - start) / step < 0:
        raise fail(f"{at}.step", f"expected a number that goes from start towards stop, got {shown(step)}")
    count = math.floor((stop - start) / step + 1e-9) + 1
    if count > MAX_POINTS:
        raise fail(f"{at}.step", f"{count} values, more than the limit {MAX_POINTS}")
    return [float(f"{start + k * step:.12g}") for k in range(count)]


def _check_keys(axes: list[Axis], fail) -> None:
    """No field may be set twice: equal keys, or one inside another (``lights[0]`` and ``lights[0].position``)."""
    seen: list[tuple[list[str | int], str]] = []
    for a, axis in enumerate(axes):
        for k, key in enumerate(axis.keys):
            at = f"axes[{a}].keys[{k}]" if len(axis.keys) > 1 else f"axes[{a}].key"
            segs = parse_key(key)
            for other, other_at in seen:
                n = min(len(segs), len(other))
                if segs[:n] == other[:n]:
                    raise fail(at, f"{key_text(segs)} overlaps {key_text(other)}, which {other_at} sets already")
            seen.append((segs, at))


def _build(grid: Grid, values: dict[str, Any], resolution: tuple[int, int] | None, at: str, j: int | None) -> tuple:
    """The scene TOML data and the ``Scene`` with ``values`` set; a ``GridError`` naming ``at`` when one is bad."""
    data = copy.deepcopy(grid.base_data)
    where = shown_path(grid.path)
    for key, value in values.items():
        try:
            set_value(data, parse_key(key), copy.deepcopy(value))
        except ValueError as err:
            key_at = at if j is None else f"{at}.key{'s' if len(values) > 1 else ''}"
            raise GridError(f"{where}: {key_at}: {err}") from None
    if resolution is not None:
        set_value(data, ["camera", "resolution"], list(resolution))
    try:
        scene = scene_from_dict(data, grid.base)
    except SceneError as err:
        message = str(err).removeprefix(f"{shown_path(grid.base)}: ")
        unknown = j is not None and "unknown key" in message
        value_at = at if j is None else f"{at}.{'key' if unknown else f'values[{j}]'}"
        raise GridError(f"{where}: {value_at}: {message}") from None
    return data, scene


def expand(grid: Grid, resolution: tuple[int, int] | None = None) -> list[Point]:
    """Every point of the grid in order (the first axis slowest), each scene loaded and checked.

    ``resolution`` overrides the base scene's camera resolution for every point (``--resolution``).
    Each point's scene is named after the base scene and the point's labels.
    """
    if grid.combine == "zip":
        combos = [tuple(j for _ in grid.axes) for j in range(len(grid.axes[0].values))]
    else:
        combos = list(product(*(range(len(a.values)) for a in grid.axes)))
    base_name = grid.base_data.get("name") or grid.base.stem
    points = []
    for index, coords in enumerate(combos):
        values = {k: v for axis, j in zip(grid.axes, coords) for k, v in zip(axis.keys, axis.values[j])}
        labels = tuple(axis.labels[j] for axis, j in zip(grid.axes, coords))
        if "name" not in values:
            values_named = {"name": f"{base_name} ({', '.join(labels)})"[:200], **values}
        else:
            values_named = values
        shown_labels = ", ".join(f"{a.name} = {s}" for a, s in zip(grid.axes, labels))
        data, scene = _build(grid, values_named, resolution, f"points[{index}] ({shown_labels})"[:200], None)
        points.append(Point(index, coords, labels, values, data, scene))
    return points


def describe(grid: Grid) -> list[dict[str, Any]]:
    """The axes as sweep.json records them."""
    return [
        {
            "name": a.name,
            "keys": list(a.keys),
            "values": [list(v) if len(a.keys) > 1 else v[0] for v in a.values],
            "labels": list(a.labels),
        }
        for a in grid.axes
    ]
