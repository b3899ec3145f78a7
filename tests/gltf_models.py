"""Small glTF 2.0 models built with numpy for the tests, and the example room (examples/models/gltf-room.*).

``GltfBuilder`` assembles a document in memory (meshes from arrays, nodes,
materials, lights, cameras) and writes it three ways: ``.gltf`` + ``.bin``,
``.gltf`` with its buffer as a base64 data: URI, or one ``.glb``.  It is a
test fixture, not an exporter: just enough of the format to write what the
reader must read.  ``room()`` is the example model; regenerate it with

    .venv/bin/python tests/gltf_models.py examples/models
"""

from __future__ import annotations

import base64
import json
import math
import struct
import sys
from pathlib import Path

import numpy as np

FLOAT, U8, U16, U32 = 5126, 5121, 5123, 5125
_COMPONENT = {np.dtype(np.float32): FLOAT, np.dtype(np.uint8): U8, np.dtype(np.uint16): U16,
              np.dtype(np.uint32): U32, np.dtype(np.int8): 5120, np.dtype(np.int16): 5122}  # fmt: skip
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


class GltfBuilder:
    """A glTF document and its one binary buffer, built up by the methods below (each returns the new index)."""

    def __init__(self) -> None:
        self.doc: dict = {"asset": {"version": "2.0", "generator": "tests/gltf_models.py"}}
        self.blob = bytearray()

    def _add(self, name: str, entry: dict) -> int:
        self.doc.setdefault(name, []).append(entry)
        return len(self.doc[name]) - 1

    def accessor(self, array: np.ndarray, *, normalized: bool = False, stride: int | None = None) -> int:
        """An accessor of ``array`` ((N,) or (N, k)), in a bufferView of its own (interleaving padding to ``stride``
        bytes per element when given)."""
        array = np.ascontiguousarray(array)
        width = 1 if array.ndim == 1 else array.shape[1]
        rows = array.reshape(len(array), -1)
        element = rows.dtype.itemsize * width
        data = rows.tobytes()
        if stride is not None:
            padded = np.zeros((len(rows), stride), np.uint8)
            padded[:, :element] = np.frombuffer(data, np.uint8).reshape(len(rows), element)
            data = padded.tobytes()
        while len(self.blob) % 4:
            self.blob.append(0)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride is not None:
            view["byteStride"] = stride
        self.blob += data
        entry = {"bufferView": self._add("bufferViews", view), "componentType": _COMPONENT[rows.dtype],
                 "count": len(rows), "type": _TYPE[width]}  # fmt: skip
        if normalized:
            entry["normalized"] = True
        if rows.dtype == np.float32 and width == 3:
            entry["min"], entry["max"] = rows.min(axis=0).tolist(), rows.max(axis=0).tolist()
        return self._add("accessors", entry)

    def mesh(self, primitives: list[dict], name: str = "") -> int:
        """A mesh of primitives, each dict: positions (N, 3), optional normals, indices (with their dtype), material,
        mode."""
        out = []
        for p in primitives:
            prim: dict = {"attributes": {"POSITION": self.accessor(np.asarray(p["positions"], np.float32))}}
            if p.get("normals") is not None:
                prim["attributes"]["NORMAL"] = self.accessor(np.asarray(p["normals"], np.float32))
            if p.get("indices") is not None:
                prim["indices"] = self.accessor(np.asarray(p["indices"]))
            for key in ("material", "mode"):
                if p.get(key) is not None:
                    prim[key] = p[key]
            out.append(prim)
        return self._add("meshes", {"primitives": out, **({"name": name} if name else {})})

    def material(self, name: str, base=(0.8, 0.8, 0.8), metallic: float = 0.0, roughness: float = 0.5,
                 emissive=None, specular: float | None = None) -> int:  # fmt: skip
        entry: dict = {
            "name": name,
            "pbrMetallicRoughness": {
                "baseColorFactor": [*base, 1.0],
                "metallicFactor": metallic,
                "roughnessFactor": roughness,
            },
        }
        if emissive is not None:
            entry["emissiveFactor"] = list(emissive)
        if specular is not None:
            entry["extensions"] = {"KHR_materials_specular": {"specularFactor": specular}}
            self.use("KHR_materials_specular")
        return self._add("materials", entry)

    def use(self, extension: str) -> None:
        used = self.doc.setdefault("extensionsUsed", [])
        if extension not in used:
            used.append(extension)

    def light(self, kind: str, color=(1.0, 1.0, 1.0), intensity: float = 1.0, name: str = "", **more) -> int:
        """A KHR_lights_punctual light; ``more``: range, spot={innerConeAngle, outerConeAngle}."""
        self.use("KHR_lights_punctual")
        lights = self.doc.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})["lights"]
        lights.append({"type": kind, "color": list(color), "intensity": intensity, **({"name": name} if name else {}),
                       **more})  # fmt: skip
        return len(lights) - 1

    def camera(self, yfov: float, aspect: float | None = None) -> int:
        perspective = {"yfov": yfov, "znear": 0.05, **({"aspectRatio": aspect} if aspect else {})}
        return self._add("cameras", {"type": "perspective", "perspective": perspective})

    def node(self, light: int | None = None, **fields) -> int:
        if light is not None:
            fields["extensions"] = {"KHR_lights_punctual": {"light": light}}
        return self._add("nodes", fields)

    def scene(self, nodes: list[int]) -> None:
        self.doc["scene"] = self._add("scenes", {"nodes": nodes})

    def write(self, folder: Path, stem: str, how: str = "bin") -> Path:
        """The model as ``stem.gltf`` + ``stem.bin`` (how='bin'), ``stem.gltf`` with a data: URI ('embedded') or
        ``stem.glb`` ('glb'), in ``folder``; the path of the model file."""
        doc = json.loads(json.dumps(self.doc))
        blob = bytes(self.blob)
        if how == "glb":
            doc["buffers"] = [{"byteLength": len(blob)}]
            text = json.dumps(doc, separators=(",", ":")).encode()
            text += b" " * (-len(text) % 4)
            data = blob + b"\0" * (-len(blob) % 4)
            body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(data), 0x004E4942) + data
            path = folder / f"{stem}.glb"
            path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
            return path
        if how == "embedded":
            uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        else:
            uri = f"{stem}.bin"
            (folder / uri).write_bytes(blob)
        doc["buffers"] = [{"byteLength": len(blob), "uri": uri}]
        path = folder / f"{stem}.gltf"
        path.write_text(json.dumps(doc, indent=1) + "\n")
        return path


def quad(size_x: float, size_z: float) -> tuple[np.ndarray, np.ndarray]:
    """A rectangle in the xz plane facing +y: four corners, counter-clockwise seen from above."""
    x, z = size_x / 2, size_z / 2
    return np.array([[-x, 0, z], [x, 0, z], [x, 0, -z], [-x, 0, -z]], np.float32), np.array([0, 1, 2, 0, 2, 3])


def cube(half: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[-half, half]^3 with 4 vertices a side: positions, normals, indices (counter-clockwise from outside)."""
    positions, normals, indices = [], [], []
    eye = np.eye(3)
    for axis in range(3):
        for sign in (1.0, -1.0):
            u, v = eye[(axis + 1) % 3], eye[(axis + 2) % 3]
            if sign < 0:
                u, v = v, u
            base = len(positions)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                positions.append(half * (sign * eye[axis] + a * u + b * v))
                normals.append(sign * eye[axis])
            indices += [base, base + 1, base + 2, base, base + 2, base + 3]
    return np.array(positions, np.float32), np.array(normals, np.float32), np.array(indices)


def rotation_y(degrees: float) -> list[float]:
    """glTF's unit quaternion (x, y, z, w) of a rotation about +y."""
    h = math.radians(degrees) / 2
    return [0.0, math.sin(h), 0.0, math.cos(h)]


def rotation_x(degrees: float) -> list[float]:
    h = math.radians(degrees) / 2
    return [math.sin(h), 0.0, 0.0, math.cos(h)]


def room() -> GltfBuilder:
    """The example room: a 4 x 4 floor (triangles, u16 indices), a back wall (a triangle strip without normals:
    flat normals), one box mesh drawn by two nodes (one turned 25 degrees, one scaled to half and mirrored), a
    point light of range 6, a spot with a 15 to 30 degree cone, and a camera looking down at the boxes."""
    g = GltfBuilder()
    floor_m = g.material("floor", base=(0.8, 0.8, 0.8), roughness=0.9)
    wall_m = g.material("wall", base=(0.55, 0.6, 0.75), roughness=0.8)
    box_m = g.material("box", base=(0.85, 0.45, 0.2), roughness=0.45)
    p, i = quad(4.0, 4.0)
    floor = g.mesh([{"positions": p, "normals": np.tile([0, 1, 0], (4, 1)), "indices": i.astype(np.uint16),
                     "material": floor_m}], "floor")  # fmt: skip
    wall = g.mesh([{"positions": np.array([[-2, 0, 0], [2, 0, 0], [-2, 2.5, 0], [2, 2.5, 0]], np.float32),
                    "indices": np.array([0, 1, 2, 3], np.uint8), "mode": 5, "material": wall_m}], "wall")  # fmt: skip
    cp, cn, ci = cube(0.5)
    box = g.mesh([{"positions": cp, "normals": cn, "indices": ci.astype(np.uint8), "material": box_m}], "box")
    nodes = [g.node(mesh=floor, name="floor"), g.node(mesh=wall, name="wall", translation=[0, 0, -2]),
             g.node(mesh=box, name="box", translation=[-0.5, 0.5, -0.4], rotation=rotation_y(25)),
             g.node(mesh=box, name="small box", translation=[0.9, 0.25, 0.4], scale=[-0.5, 0.5, 0.5])]  # fmt: skip
    point = g.light("point", (1.0, 0.85, 0.7), 6.0, "warm point", range=6.0)
    spot = g.light("spot", (0.8, 0.9, 1.0), 14.0, "cool spot", spot={"innerConeAngle": math.radians(15),
                                                                   "outerConeAngle": math.radians(30)})  # fmt: skip
    nodes.append(g.node(light=point, name="point", translation=[-1.2, 2.0, 1.0]))
    # the spot at (1.6, 2.6, 1.2) aimed down at the small box: pitch -60 degrees, then yaw 30
    lamp = g.node(light=spot, name="spot", rotation=rotation_x(-60))
    nodes.append(g.node(name="spot arm", translation=[1.6, 2.6, 1.2], rotation=rotation_y(30), children=[lamp]))
    nodes.append(g.node(camera=g.camera(math.radians(45), 4 / 3), name="camera", translation=[0, 1.6, 4.2],
                        rotation=rotation_x(-14)))  # fmt: skip
    g.scene(nodes)
    return g


if __name__ == "__main__":
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "examples/models")
    print(room().write(folder, "gltf-room"))
