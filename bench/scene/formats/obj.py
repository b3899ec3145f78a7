"""Wavefront OBJ and MTL files as they are: faces grouped by their ``usemtl`` material, the MTL's values exactly.

A small reader of its own rather than a general one (trimesh, Mitsuba's OBJ
loader): those merge or drop the ``usemtl`` groups, keep only some MTL values
(no Ke, Ns or illum as written) and cannot name the line of a bad value.

OBJ: ``v x y z [w]`` (a w or vertex colours after xyz are ignored), ``vn``,
``vt`` (read and ignored: no textures), ``f`` with 3 or more corners
(triangulated as a fan from the first corner), each ``v``, ``v/vt``,
``v//vn`` or ``v/vt/vn``, indices from 1 or negative (-1 is the latest
vertex); ``g``, ``o``, ``s`` (no effect on the triangles), ``usemtl``,
``mtllib`` (relative to the OBJ); ``#`` starts a comment anywhere.  Faces
before any ``usemtl`` form the group ``""``.  Other statements (lines,
points, free-form surfaces) are read past and named in ``ObjModel.notes``.

MTL: ``newmtl``, ``Ka``, ``Kd``, ``Ks``, ``Ke`` (one number is grey, three
are RGB), ``Ns``, ``illum``; ``d``, ``Tr``, ``Ni``, ``map_*`` and the rest are
kept by name in ``MtlMaterial.unsupported`` (the importer reports them as
not reproduced).  A value missing from a material is 0 (``illum`` 2).

Bad input raises ``ObjError`` (a ``SceneError``), one line naming the file and
the line: a file that is not UTF-8 text, a malformed or non-finite number, a
face index out of range, a missing MTL file or material.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from bench.base.files import read_limited
from bench.base.limits import COORDINATE_LIMIT, MAX_MESH_FILE_BYTES, MAX_SHAPES, MAX_TRIANGLES, SCALE_MIN
from bench.base.messages import shown, shown_path
from bench.scene.model import Material, ModelError

SHININESS_MAX = 128.0  # GL's largest shininess
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_INDEX = re.compile(r"[+-]?\d+")
MAX_FILE_BYTES = MAX_MESH_FILE_BYTES
_FREE_FORM = ("cstype", "deg", "bmat", "step", "curv", "curv2", "surf", "parm", "trim", "hole", "scrv", "sp", "end",
              "con")  # fmt: skip
_RENDER = ("bevel", "c_interp", "d_interp", "lod", "shadow_obj", "trace_obj", "ctech", "stech")
# statements read past: what they hold (None: nothing that changes the triangles' lighting, e.g. smoothing groups)
_IGNORED = {"s": None, "mg": None, "vp": "free-form parameter vertices", "l": "lines", "p": "points",
            "maplib": "texture libraries", "usemap": "texture maps", "call": "included files",
            "csh": "shell commands"} | dict.fromkeys(_FREE_FORM, "free-form geometry") | dict.fromkeys(
            _RENDER, "render attributes")  # fmt: skip


class ObjError(ModelError):
    """A bad OBJ or MTL file; the message names the file and the line."""


@dataclass(frozen=True)
class MtlMaterial:
    """One ``newmtl`` of an MTL file: its colours (RGB), Ns and illum as written, and what the testbench cannot use.

    ``unsupported``: the statements read but not reproduced (``d``, ``Tr``,
    ``Ni``, ``map_Kd``, ...), in the order first seen.
    """

    name: str
    ka: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ks: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ke: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ns: float = 0.0
    illum: int = 2
    unsupported: tuple[str, ...] = ()
    file: str = ""  # the MTL file it came from (as shown in messages)
    line: int = 0  # its newmtl line


@dataclass(frozen=True)
class ObjGroup:
    """The faces of one ``usemtl`` material, fan-triangulated, over their own vertices.

    ``positions`` (V, 3) and ``normals`` (V, 3; NaN where a corner has no
    ``vn``) are per unique (v, vn) corner; ``faces`` (F, 3) index them,
    counter-clockwise as written.  ``has_normals``: every corner has a ``vn``.
    """

    material: str
    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray

    @property
    def has_normals(self) -> bool:
        return bool(np.isfinite(self.normals).all())


@dataclass(frozen=True)
class ObjModel:
    """An OBJ file's groups (in order of first ``usemtl``), its MTL materials by name and what was read past."""

    path: Path
    groups: tuple[ObjGroup, ...]
    materials: dict[str, MtlMaterial]
    positions: np.ndarray  # (V, 3) every vertex the faces use, for the model's extent
    notes: tuple[str, ...] = field(default=())


class _Lines:
    """A text file's statements: (line number, keyword, arguments), comments and blank lines skipped."""

    def __init__(self, path: Path, kind: str):
        self.shown = shown_path(path)
        data = read_limited(path, MAX_FILE_BYTES, kind, ObjError)
        if b"\0" in data:
            line = data.count(b"\n", 0, data.index(b"\0")) + 1
            raise ObjError(f"{self.shown}: line {line}: not a text file (a NUL byte); an {kind} file is text")
        try:
            self.text = data.decode("utf-8-sig")
        except UnicodeDecodeError as err:
            line = data.count(b"\n", 0, err.start) + 1
            raise ObjError(
                f"{self.shown}: line {line}: not UTF-8 text (byte {err.start}); an {kind} file is text"
            ) from None

    def __iter__(self):
        for number, raw in enumerate(self.text.split("\n"), start=1):  # numbered as editors number them
            words = raw.split("#", 1)[0].split()
            if words:
                yield number, words[0], words[1:]

    def fail(self, line: int, message: str) -> ObjError:
        return ObjError(f"{self.shown}: line {line}: {message}")

    def number(self, line: int, word: str, what: str) -> float:
        """A finite decimal number, or ObjError naming the line."""
        value = float(word) if _NUMBER.fullmatch(word) else math.nan
        if not _NUMBER.fullmatch(word) or not math.isfinite(value):
            raise self.fail(line, f"{what}: expected a finite number, got {shown(word)}")
        return value


def _colour(lines: _Lines, line: int, keyword: str, args: list[str]) -> tuple[float, float, float]:
    if args[:1] in (["spectral"], ["xyz"]):
        raise lines.fail(line, f"{keyword}: only r g b colours are read, not {shown(args[0])}")
    if len(args) not in (1, 3):
        raise lines.fail(line, f"{keyword}: expected 1 or 3 numbers, got {len(args)}")
    values = [lines.number(line, a, keyword) for a in args]
    return (values[0], values[0], values[0]) if len(values) == 1 else (values[0], values[1], values[2])


def read_mtl(path: Path) -> dict[str, MtlMaterial]:
    """The materials of an MTL file by name (module docstring)."""
    lines = _Lines(path, "MTL")
    found: dict[str, MtlMaterial] = {}
    current: dict | None = None

    def close() -> None:
        if current is not None:
            found[current["name"]] = MtlMaterial(**current)

    for line, keyword, args in lines:
        if keyword == "newmtl":
            close()
            name = " ".join(args)
            if not name:
                raise lines.fail(line, "newmtl: a material needs a name")
            current = {"name": name, "file": lines.shown, "line": line, "unsupported": ()}
            continue
        if current is None:
            raise lines.fail(line, f"{shown(keyword)} before the first newmtl")
        key = keyword.lower()
        if key in ("ka", "kd", "ks", "ke"):
            current[key] = _colour(lines, line, keyword, args)
        elif key == "ns":
            if len(args) != 1:
                raise lines.fail(line, f"Ns: expected 1 number, got {len(args)}")
            current["ns"] = lines.number(line, args[0], "Ns")
        elif key == "illum":
            if len(args) != 1 or not _INDEX.fullmatch(args[0]) or not 0 <= int(args[0]) <= 10:
                raise lines.fail(line, f"illum: expected an integer in [0, 10], got {shown(' '.join(args))}")
            current["illum"] = int(args[0])
        elif keyword not in current["unsupported"]:
            current["unsupported"] = (*current["unsupported"], keyword)
    close()
    return found


def _index(lines: _Lines, line: int, word: str, count: int, what: str) -> int:
    """A 0-based index from an OBJ index (1-based, or negative from the end of the ``count`` read so far)."""
    if not _INDEX.fullmatch(word):
        raise lines.fail(line, f"f: {what} index {shown(word)} is not an integer")
    i = int(word)
    resolved = i - 1 if i > 0 else count + i
    if i == 0 or not 0 <= resolved < count:
        raise lines.fail(line, f"f: {what} index {i} is out of range ({count} defined so far)")
    return resolved


class _Builder:
    """The OBJ's faces collected per ``usemtl`` group as corner (v, vn) index pairs."""

    def __init__(self) -> None:
        self.corners: dict[str, list[tuple[int, int]]] = {}
        self.triangles = 0

    def face(self, material: str, corners: list[tuple[int, int]]) -> None:
        group = self.corners.setdefault(material, [])
        for k in range(1, len(corners) - 1):  # a fan from the first corner
            group += [corners[0], corners[k], corners[k + 1]]
        self.triangles += len(corners) - 2

    def groups(self, v: np.ndarray, vn: np.ndarray) -> list[ObjGroup]:
        out = []
        for material, corners in self.corners.items():
            pairs = np.asarray(corners, dtype=np.int64).reshape(-1, 2)
            unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
            normals = np.full((len(unique), 3), np.nan)
            has = unique[:, 1] >= 0
            normals[has] = vn[unique[has, 1]]
            out.append(ObjGroup(material, v[unique[:, 0]], normals, inverse.reshape(-1, 3)))
        return out


def read_obj(path: str | Path) -> ObjModel:
    """An OBJ file and its MTL files (module docstring); cached while the file is unchanged."""
    path = Path(path)
    try:
        stat = path.stat()
        key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    except OSError:
        key = (str(path), 0, -1)  # _Lines names the problem
    return _read_obj(path, key)


@lru_cache(maxsize=8)
def _read_obj(path: Path, _key: tuple) -> ObjModel:
    lines = _Lines(path, "OBJ")
    v: list[tuple[float, ...]] = []
    vn: list[tuple[float, ...]] = []
    vt = 0
    builder = _Builder()
    material, material_line = "", 0
    libraries: list[tuple[int, str]] = []
    used: dict[str, int] = {}  # material -> the usemtl line of its first face
    ignored: dict[str, str] = {}
    for line, keyword, args in lines:
        if keyword in ("v", "vn"):
            if len(args) < 3:
                raise lines.fail(line, f"{keyword}: expected 3 numbers, got {len(args)}")
            values = [lines.number(line, a, keyword) for a in args]
            (v if keyword == "v" else vn).append(tuple(values[:3]))
        elif keyword == "vt":
            for a in args:
                lines.number(line, a, "vt")
            vt += 1
        elif keyword == "f":
            if len(args) < 3:
                raise lines.fail(line, f"f: a face needs 3 or more vertices, got {len(args)}")
            corners = []
            for word in args:
                parts = word.split("/")
                if len(parts) > 3 or not parts[0]:
                    raise lines.fail(line, f"f: {shown(word)} is not v, v/vt, v//vn or v/vt/vn")
                vi = _index(lines, line, parts[0], len(v), "vertex")
                if len(parts) > 1 and parts[1]:
                    _index(lines, line, parts[1], vt, "texture coordinate")
                ni = _index(lines, line, parts[2], len(vn), "normal") if len(parts) == 3 and parts[2] else -1
                corners.append((vi, ni))
            builder.face(material, corners)
            used.setdefault(material, material_line or line)
            if builder.triangles > MAX_TRIANGLES:
                raise lines.fail(line, f"more than the limit of {MAX_TRIANGLES} triangles")
        elif keyword == "usemtl":
            material, material_line = " ".join(args), line
            if not material:
                raise lines.fail(line, "usemtl: expected a material name")
        elif keyword == "mtllib":
            libraries += [(line, name) for name in args]
        elif keyword in ("g", "o"):
            pass  # names only: the groups that matter to lighting are the materials
        elif keyword in _IGNORED:
            if _IGNORED[keyword]:
                ignored.setdefault(_IGNORED[keyword], keyword)
        else:
            ignored.setdefault(f"the statement {shown(keyword)}", keyword)
    if not builder.corners:
        raise ObjError(f"{lines.shown}: no faces (f lines)")
    if len(builder.corners) > MAX_SHAPES:
        raise ObjError(f"{lines.shown}: {len(builder.corners)} usemtl groups, more than the limit {MAX_SHAPES}")
    materials = _libraries(path, lines, libraries)
    for name, line in used.items():
        if name and name not in materials:
            where = ", ".join(f[1] for f in libraries) or "no mtllib"
            raise lines.fail(line, f"usemtl: material {shown(name)} is not in the MTL file(s) ({shown(where)})")
    positions = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    reach = COORDINATE_LIMIT / SCALE_MIN
    if len(positions) and np.abs(positions).max() > reach:
        raise ObjError(f"{lines.shown}: vertex coordinates beyond {reach:g}")
    normals = np.asarray(vn, dtype=np.float64).reshape(-1, 3)
    groups = builder.groups(positions, normals)
    notes = []
    if vt:
        notes.append(f"{vt} texture coordinates (vt) read and ignored: no textures")
    notes += [f"{what} ({keyword}) read past: not rendered" for what, keyword in ignored.items()]
    if "" in builder.corners:
        notes.append(f"faces before any usemtl (line {used['']}) take GL's default material")
    used_vertices = np.unique(np.concatenate([np.asarray(c)[:, 0] for c in builder.corners.values()]))
    return ObjModel(path, tuple(groups), materials, positions[used_vertices], tuple(notes))


def _libraries(obj: Path, lines: _Lines, libraries: list[tuple[int, str]]) -> dict[str, MtlMaterial]:
    materials: dict[str, MtlMaterial] = {}
    for line, name in libraries:
        mtl = obj.parent / name
        if not mtl.is_file():
            raise lines.fail(line, f"mtllib: MTL file {shown_path(mtl)} not found")
        for mname, m in read_mtl(mtl).items():
            materials.setdefault(mname, m)  # the first library that defines a name wins
    return materials


# MTL to GL (the importer's mapping, bench.scene.imported): Ka ambient, Kd diffuse, Ks specular, Ns shininess
# (clamped to GL's [0, 128], noted), Ke emission; illum 0 and 1 have no specular.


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
