"""glTF 2.0 models (``.gltf`` with its buffers, ``.glb``) as world-space parts, GL lights and a camera.

What is read (Khronos, glTF 2.0 specification; the file itself:
``bench.scene.formats.gltf_file``; materials, lights and the camera in GL's
terms: ``bench.scene.formats.gltf_mapping``):

* the default scene (``scene``, else ``scenes[0]``; a file without scenes:
  every root node), its node hierarchy depth first in the file's order, each
  node's ``matrix`` or translation, rotation (a unit quaternion x, y, z, w)
  and scale (world = parent world @ T R S, section 3.5.2); a mesh instanced
  by several nodes is drawn at each;
* primitives of mode triangles (4), triangle strip (5) and fan (6), as
  section 3.7.2.1 orders their vertices; points and lines (0 to 3) are
  skipped with a note; indices u8, u16 or u32, or none; POSITION and
  NORMAL; where a primitive has no normals, flat normals (as the
  specification says), the part's mode 'face' where none of its primitives
  has them;
* KHR_lights_punctual lights at their nodes, and the camera of the first node
  in the traversal that has one.

Parts: one per material, merged over every node that draws it, as OBJ's
usemtl groups are, each primitive in world space: positions by its node's
world matrix, normals by the inverse transpose, and a mirroring matrix
(negative determinant) flips the winding so the triangles keep facing out.
The instances of an emissive material are parts of their own, one per node
(``"KEY @ node N"``), so that each area light gets its own GL stand-in.  A
part's key, which a mesh shape's ``usemtl`` selects, is its material's name
(``"NAME (i)"`` for a repeated name, ``"material i"`` for none; ``""`` for
primitives without a material, which take glTF's default material).

Bad input raises ``GltfError`` (a ``ModelError``), one line naming the file
and the key: an index out of range, a non-finite position or normal, node
cycles and nodes with two parents, the triangles beyond the limit (counted
before any buffer is read), and everything ``gltf_file`` and
``gltf_mapping`` check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from bench.base.limits import COORDINATE_LIMIT, MAX_SHAPES, MAX_TRIANGLES, SCALE_MIN
from bench.base.messages import shown
from bench.scene.formats.gltf_file import GltfError, GltfFile, read_file, referenced_files
from bench.scene.formats.gltf_mapping import LIGHTS, gl_camera, gl_light, gl_material
from bench.scene.formats.neutral import Model, ModelCamera, ModelLight, ModelPart
from bench.scene.mesh import flat, unit
from bench.scene.model import Material

TRIANGLE_MODES = {4: "triangles", 5: "triangle strip", 6: "triangle fan"}
SKIPPED_MODES = {0: "points", 1: "lines", 2: "line loop", 3: "line strip"}
REPRODUCED_EXTENSIONS = ("KHR_lights_punctual", "KHR_materials_specular", "KHR_materials_ior",
                         "KHR_materials_emissive_strength", "KHR_mesh_quantization")  # fmt: skip
_TRS = ("translation", "rotation", "scale")


@dataclass(frozen=True)
class _Primitive:
    """A primitive as its JSON says, before any buffer is read."""

    where: str
    mode: int
    position: int
    normal: int | None
    indices: int | None
    material: int | None
    count: int  # indices, or vertices without them

    @property
    def triangles(self) -> int:
        return self.count // 3 if self.mode == 4 else max(self.count - 2, 0)


def triangles(indices: np.ndarray, mode: int) -> np.ndarray:
    """(F, 3) corners of a triangles (4), strip (5) or fan (6) primitive, as section 3.7.2.1 orders them:
    strip p_i = (v_i, v_{i + 1 + i % 2}, v_{i + 2 - i % 2}), fan p_i = (v_{i + 1}, v_{i + 2}, v_0)."""
    if mode == 4:
        return indices.reshape(-1, 3)
    i = np.arange(max(len(indices) - 2, 0))
    if mode == 5:
        return np.column_stack([indices[i], indices[i + 1 + i % 2], indices[i + 2 - i % 2]])
    return np.column_stack([indices[i + 1], indices[i + 2], np.full(len(i), indices[0])])


def quaternion_matrix(q: tuple[float, ...]) -> np.ndarray:
    """The 3x3 rotation of a unit quaternion (x, y, z, w), glTF's order."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])  # fmt: skip


class _Reader:
    """One reading of a glTF file into a ``Model``."""

    def __init__(self, file: GltfFile) -> None:
        self.file = file
        self.nodes = file.array("nodes")
        self.notes: list[str] = []
        self.skipped: dict[str, int] = {}
        self.meshes: dict[int, list[_Primitive]] = {}
        self.data: dict[str, tuple[np.ndarray, np.ndarray | None, np.ndarray]] = {}
        self.materials: dict[int | None, tuple[str, Material, tuple[str, ...]]] = {}
        self.keys = self._material_keys()

    def _material_keys(self) -> list[str]:
        """Each material's key: its name (at most 100 characters), ``"NAME (i)"`` where it is not unique,
        ``"material i"`` for none; never ``""`` (primitives without a material) and never twice."""
        names = [m.get("name")[:100] if isinstance(m.get("name"), str) and m.get("name") else None
                 for m in self.file.array("materials")]  # fmt: skip
        keys: list[str] = []
        for i, name in enumerate(names):
            key = f"material {i}" if name is None else name if names.count(name) == 1 else f"{name} ({i})"
            while key in keys:
                key = f"{key} ({i})"
            keys.append(key)
        return keys

    # -- the node hierarchy ----------------------------------------------------------------------------------------

    def parents(self) -> list[int | None]:
        """Each node's parent; a node with two parents, or a cycle, is refused."""
        parent: list[int | None] = [None] * len(self.nodes)
        for i, node in enumerate(self.nodes):
            children = node.get("children", [])
            if not isinstance(children, list):
                raise self.file.fail(f"nodes[{i}].children", f"expected an array of indices, got {shown(children)}")
            for k in range(len(children)):
                child = self.file.reference(children[k], f"nodes[{i}].children[{k}]", "nodes")
                if parent[child] is not None:
                    twice = "twice in its children" if parent[child] == i else f"and of nodes[{parent[child]}]"
                    raise self.file.fail(f"nodes[{child}]", f"a child of nodes[{i}] {twice}: a node has one parent "
                                                            "at most")  # fmt: skip
                parent[child] = i
        state = [0] * len(self.nodes)  # 1: on the path being followed, 2: known to end at a root
        for start in range(len(self.nodes)):
            path, i = [], start
            while i is not None and state[i] == 0:
                state[i] = 1
                path.append(i)
                i = parent[i]
            if i is not None and state[i] == 1:
                loop = path[path.index(i) :]
                chain = " -> ".join(f"nodes[{j}]" for j in reversed([*loop, i]))
                raise self.file.fail(f"nodes[{i}]", f"a cycle of children: {chain}; the nodes must form trees")
            for j in path:
                state[j] = 2
        return parent

    def roots(self, parent: list[int | None]) -> list[int]:
        scenes = self.file.array("scenes")
        if not scenes:
            self.notes.append("no scenes: every root node is drawn")
            return [i for i, p in enumerate(parent) if p is None]
        k = self.file.index(self.file.data, "scene", "", "scenes") if "scene" in self.file.data else 0
        where = f"scenes[{k}]"
        roots = scenes[k].get("nodes", [])
        if not isinstance(roots, list):
            raise self.file.fail(f"{where}.nodes", f"expected an array of node indices, got {shown(roots)}")
        found = [self.file.reference(r, f"{where}.nodes[{j}]", "nodes") for j, r in enumerate(roots)]
        for i in found:
            if parent[i] is not None:
                raise self.file.fail(f"{where}.nodes", f"nodes[{i}] is a child of nodes[{parent[i]}]; a scene lists "
                                                       "root nodes")  # fmt: skip
        if len(set(found)) != len(found):
            raise self.file.fail(f"{where}.nodes", "a node listed twice")
        if len(scenes) > 1:
            name = scenes[k].get("name")
            self.notes.append(f"{len(scenes)} scenes: the default scene {k}"
                              + (f" ({shown(name)})" if isinstance(name, str) else "") + " is drawn")  # fmt: skip
        return found

    def local(self, i: int) -> np.ndarray:
        """Node ``i``'s local matrix: its ``matrix`` (column-major) or T R S."""
        node, where = self.nodes[i], f"nodes[{i}]"
        if "matrix" in node:
            if any(key in node for key in _TRS):
                raise self.file.fail(where, "matrix beside translation, rotation or scale: a node has one or the other")
            m = np.array(self.file.numbers(node, "matrix", where, 16, ()), dtype=np.float64).reshape(4, 4).T
            if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
                raise self.file.fail(f"{where}.matrix", "not an affine transform (its last row must be 0, 0, 0, 1)")
            m[3] = [0.0, 0.0, 0.0, 1.0]
            return m
        t = self.file.numbers(node, "translation", where, 3, (0.0, 0.0, 0.0))
        q = self.file.numbers(node, "rotation", where, 4, (0.0, 0.0, 0.0, 1.0))
        s = self.file.numbers(node, "scale", where, 3, (1.0, 1.0, 1.0))
        length = math.hypot(*q)
        if not 0.5 < length < 2.0:
            raise self.file.fail(f"{where}.rotation", f"expected a unit quaternion, got one of length {length:.3g}")
        m = np.eye(4)
        m[:3, :3] = quaternion_matrix(tuple(c / length for c in q)) * np.asarray(s)
        m[:3, 3] = t
        return m

    def traverse(self, roots: list[int]) -> list[tuple[int, np.ndarray]]:
        """(node, world matrix) depth first from the roots, children in the file's order."""
        order, stack = [], [(r, np.eye(4)) for r in reversed(roots)]
        while stack:
            i, above = stack.pop()
            world = above @ self.local(i)
            order.append((i, world))
            stack.extend((c, world) for c in reversed(self.nodes[i].get("children", [])))
        return order

    # -- meshes ----------------------------------------------------------------------------------------------------

    def primitives(self, mesh: int) -> list[_Primitive]:
        """Mesh ``mesh``'s triangle primitives, from the JSON alone (the others are noted and skipped)."""
        if mesh in self.meshes:
            return self.meshes[mesh]
        where = f"meshes[{mesh}]"
        entries = self.file.item("meshes", mesh).get("primitives")
        if not isinstance(entries, list) or not entries or not all(isinstance(p, dict) for p in entries):
            raise self.file.fail(f"{where}.primitives", f"expected an array of primitive objects, got {shown(entries)}")
        found = []
        for p, prim in enumerate(entries):
            at = f"{where}.primitives[{p}]"
            mode = self.file.integer(prim, "mode", at, 4)
            if mode in SKIPPED_MODES:
                self.skipped[SKIPPED_MODES[mode]] = self.skipped.get(SKIPPED_MODES[mode], 0) + 1
                continue
            if mode not in TRIANGLE_MODES:
                raise self.file.fail(f"{at}.mode", f"expected 0 to 6, got {mode}")
            attributes = self.file.table(prim, "attributes", at)
            if "POSITION" not in attributes:
                self.skipped["primitives without POSITION"] = self.skipped.get("primitives without POSITION", 0) + 1
                continue
            position = self.file.index(attributes, "POSITION", f"{at}.attributes", "accessors")
            normal = self.file.index(attributes, "NORMAL", f"{at}.attributes", "accessors") \
                if "NORMAL" in attributes else None  # fmt: skip
            indices = self.file.index(prim, "indices", at, "accessors") if "indices" in prim else None
            material = self.file.index(prim, "material", at, "materials") if "material" in prim else None
            counted = self.file.item("accessors", position if indices is None else indices)
            count = self.file.integer(counted, "count", f"accessors[{position if indices is None else indices}]", low=1)
            if mode == 4 and count % 3:
                raise self.file.fail(at, f"{count} {'indices' if indices is not None else 'vertices'}: triangles "
                                         "need a multiple of 3")  # fmt: skip
            if "COLOR_0" in attributes:
                self.notes.append("vertex colours (COLOR_0) read, not reproduced")
            if "targets" in prim:
                self.notes.append("morph targets read, not reproduced: the base meshes are drawn")
            found.append(_Primitive(at, mode, position, normal, indices, material, count))
        self.meshes[mesh] = found
        return found

    def local_data(self, prim: _Primitive) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """A primitive's positions, normals (or None) and triangles, read from its buffers and checked."""
        if prim.where in self.data:
            return self.data[prim.where]
        positions = self._finite(self.file.accessor(prim.position, 3), prim.position, f"{prim.where} POSITION")
        normals = None
        if prim.normal is not None:
            normals = self._finite(self.file.accessor(prim.normal, 3), prim.normal, f"{prim.where} NORMAL")
            if len(normals) != len(positions):
                raise self.file.fail(f"{prim.where}.attributes.NORMAL", f"{len(normals)} normals for "
                                                                         f"{len(positions)} positions")  # fmt: skip
        if prim.indices is None:
            indices = np.arange(len(positions), dtype=np.int64)
        else:
            indices = self.file.accessor(prim.indices, 1, indices=True)
            if indices.max() >= len(positions):
                k = int(np.argmax(indices >= len(positions)))
                raise self.file.fail(f"{prim.where}.indices", f"index {int(indices[k])} (element {k} of "
                                                               f"accessors[{prim.indices}]) is out of range: POSITION "
                                                               f"has {len(positions)} vertices")  # fmt: skip
        self.data[prim.where] = (positions, normals, triangles(indices, prim.mode))
        return self.data[prim.where]

    def _finite(self, values: np.ndarray, accessor: int, what: str) -> np.ndarray:
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            raise self.file.fail(f"accessors[{accessor}]", f"a non-finite {what.split()[-1].lower()} (NaN or "
                                                           f"infinity) at element {int(np.argmax(bad))}, "
                                                           f"used by {what.split()[0]}")  # fmt: skip
        return values

    def material(self, index: int | None) -> tuple[str, Material, tuple[str, ...]]:
        if index not in self.materials:
            key = "" if index is None else self.keys[index]
            material, notes = gl_material(self.file, index, key)
            self.materials[index] = (key, material, notes)
        return self.materials[index]

    # -- the model -------------------------------------------------------------------------------------------------

    def model(self) -> Model:
        order = self.traverse(self.roots(self.parents()))
        drawn = [(i, w) for i, w in order if "mesh" in self.nodes[i]]
        meshes = [self.file.index(self.nodes[i], "mesh", f"nodes[{i}]", "meshes") for i, _ in drawn]
        total = sum(p.triangles for mesh in meshes for p in self.primitives(mesh))
        if total > MAX_TRIANGLES:
            raise self.file.fail("meshes", f"the default scene draws {total} triangles, more than the limit "
                                           f"{MAX_TRIANGLES}")  # fmt: skip
        chunks: dict[str, list[tuple[np.ndarray, np.ndarray | None, np.ndarray]]] = {}
        owner: dict[str, int | None] = {}  # each part's material
        for i, world in drawn:
            linear = world[:3, :3]
            det = float(np.linalg.det(linear)) if np.isfinite(world).all() else math.nan
            if not math.isfinite(det) or abs(det) < 1e-300:
                self.notes.append(f"nodes[{i}]: a singular transform (a zero scale): its mesh is not drawn")
                continue
            for prim in self.primitives(self.nodes[i]["mesh"]):
                positions, normals, faces = self.local_data(prim)
                key, material, _ = self.material(prim.material)
                if max(material.emission[:3]) > 0:
                    key = f"{key} @ node {i}"
                while owner.setdefault(key, prim.material) != prim.material:  # a name that looks like another's key
                    key = f"{key} (material {prim.material})"
                world_positions = positions @ linear.T + world[:3, 3]
                world_normals = None if normals is None else unit(normals @ np.linalg.inv(linear))
                chunks.setdefault(key, []).append((world_positions, world_normals,
                                                   faces[:, [0, 2, 1]] if det < 0 else faces))  # fmt: skip
        if not chunks:
            raise self.file.fail("meshes", "no triangles: the default scene draws no triangle primitive")
        if len(chunks) > MAX_SHAPES:
            raise self.file.fail("materials", f"{len(chunks)} parts (materials, emissive instances), more than the "
                                              f"limit {MAX_SHAPES}")  # fmt: skip
        parts = [self._part(key, owner[key], pieces) for key, pieces in chunks.items()]
        used = np.concatenate([p.positions[np.unique(p.faces)] for p in parts])
        reach = COORDINATE_LIMIT / SCALE_MIN
        if not np.isfinite(used).all() or np.abs(used).max() > reach:
            raise self.file.fail("nodes", f"vertex coordinates in world space beyond {reach:g}")
        lights, camera = self._lights(order), self._camera(order, used)
        return Model(path=self.file.path, parts=tuple(parts), positions=used, notes=tuple(self._notes()),
                     lights=tuple(lights), camera=camera, format="glTF", part_kind="material part")  # fmt: skip

    def _part(self, key: str, index: int | None, pieces: list) -> ModelPart:
        _, material, notes = self.material(index)
        mixed = any(n is None for _, n, _ in pieces) and any(n is not None for _, n, _ in pieces)
        if mixed:  # flat normals for the primitives without, so that the part has normals throughout
            pieces = [(p, n, f) if n is not None else flat(p, f) for p, n, f in pieces]
        positions, normals, faces, offset = [], [], [], 0
        for p, n, f in pieces:
            positions.append(p)
            normals.append(n)
            faces.append(f + offset)
            offset += len(p)
        has_normals = all(n is not None for n in normals)
        return ModelPart(key=key, material=material, positions=np.concatenate(positions),
                         faces=np.concatenate(faces).astype(np.int64),
                         normals=np.concatenate(normals) if has_normals else None, notes=notes)  # fmt: skip

    def _lights(self, order: list[tuple[int, np.ndarray]]) -> list[ModelLight]:
        found = []
        for i, world in order:
            extension = self.file.table(self.file.table(self.nodes[i], "extensions", f"nodes[{i}]"), LIGHTS,
                                        f"nodes[{i}].extensions")  # fmt: skip
            if "light" not in extension:
                continue
            index = self.file.integer(extension, "light", f"nodes[{i}].extensions.{LIGHTS}")
            light = gl_light(self.file, index, world, f"nodes[{i}]")
            spec = self.file.data["extensions"][LIGHTS]["lights"][index]
            name = spec.get("name") if isinstance(spec.get("name"), str) else f"light {index}"
            found.append(ModelLight(name=name[:100], node=_label(self.nodes[i], i), light=light,
                                    kind=spec["type"]))  # fmt: skip
        return found

    def _camera(self, order: list[tuple[int, np.ndarray]], used: np.ndarray) -> ModelCamera | None:
        with_camera = [(i, w) for i, w in order if "camera" in self.nodes[i]]
        if not with_camera:
            return None
        i, world = with_camera[0]
        if len(with_camera) > 1:
            self.notes.append(f"{len(with_camera)} nodes with a camera: the first in the scene's order "
                              f"(nodes[{i}]) gives the view")  # fmt: skip
        index = self.file.index(self.nodes[i], "camera", f"nodes[{i}]", "cameras")
        size = float(np.linalg.norm(np.ptp(used, axis=0)))
        camera, note = gl_camera(self.file, index, world, size, f"nodes[{i}]")
        if camera is None:
            self.notes.append(note)
            return None
        return ModelCamera(camera=camera, node=_label(self.nodes[i], i))

    def _notes(self) -> list[str]:
        notes = list(self.notes)
        notes += [f"{what} ({count} primitive(s)) skipped: only triangles are drawn"
                  for what, count in self.skipped.items()]  # fmt: skip
        for name, what in (("animations", "animation(s)"), ("skins", "skin(s)")):
            if self.file.array(name):
                notes.append(f"{len(self.file.array(name))} {what} read, not reproduced: the model as it stands")
        others = [n for n in self.file.data.get("extensionsUsed", []) if n not in REPRODUCED_EXTENSIONS]
        if others:
            notes.append(f"extensions {', '.join(shown(n) for n in others)} read, not reproduced")
        return list(dict.fromkeys(notes))


def _label(node: dict, index: int) -> str:
    name = node.get("name")
    return f"nodes[{index}] {shown(name[:60])}" if isinstance(name, str) and name else f"nodes[{index}]"


def read_gltf(path: str | Path) -> Model:
    """The glTF model at ``path`` (module docstring); cached while it and the files it refers to are unchanged."""
    path = Path(path)
    read_file(path)  # the container and its URIs, checked before any other file is looked at
    key = []
    for target in (path, *referenced_files(path)):
        try:
            stat = target.stat()
            key.append((str(target.resolve()), stat.st_mtime_ns, stat.st_size))
        except (OSError, ValueError):
            key.append((str(target), 0, -1))
    return _read_gltf(path, tuple(key))


@lru_cache(maxsize=8)
def _read_gltf(path: Path, _key: tuple) -> Model:
    return _Reader(read_file(path)).model()


__all__ = ["GltfError", "quaternion_matrix", "read_gltf", "triangles"]
