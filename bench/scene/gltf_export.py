"""A scene as a glTF 2.0 asset (``run-bench export``): its meshes, materials, camera and punctual lights.

Sources: the glTF 2.0 specification (Khronos, version 2.0.1, sections 3.6 buffers and accessors, 3.7 meshes,
3.10 cameras, 4.4 the GLB container), ``KHR_lights_punctual``, ``KHR_materials_specular`` and
``KHR_materials_emissive_strength`` (KhronosGroup/glTF, ``extensions/2.0/Khronos/*/README.md``).

What is written (``gltf_asset``):

* **meshes**: each shape's world-space triangles (``bench.scene.geometry``, exactly the ones both sides render) as
  one mesh of one primitive, POSITION and NORMAL float32, indices uint16 or uint32, on a node of its own with no
  transform; a scene unit is ``metres_per_unit`` metres, glTF's unit is the metre, so coordinates are scaled by it;
* **materials**, the inverse of the import mapping (``docs/gltf.md``): metallic 0, baseColor = GL diffuse
  (clamped to [0, 1]), F0 = GL specular through ``KHR_materials_specular`` (specularFactor 1,
  specularColorFactor = Ks / 0.04, so that 0.04 x specularColorFactor = Ks; Ks = 0: specularFactor 0),
  roughness = (2 / (s + 2))^(1/4) for shininess s (the import's s = 2 / alpha^2 - 2 with alpha = roughness^2,
  solved for roughness), emissiveFactor = GL emission, above 1 divided by its largest component, which
  ``KHR_materials_emissive_strength`` carries; doubleSided = the light model's two_side;
* **the camera**: perspective, yfov = the scene's fov in radians, aspectRatio = width / height, znear 1/100 of the
  distance from eye to target, no zfar (infinite); its node placed by gluLookAt's inverse (glTF's camera looks
  along its local -Z with +Y up, as GL's eye space);
* **the lights** (``KHR_lights_punctual``): glTF intensity I and colour c light GL as diffuse = specular =
  I c / pi (the physical radiant intensity, cd, is I c), so colour = diffuse / its largest component and
  intensity = pi x that component (x metres_per_unit^2 for a point or spot, whose 1/d^2 is in metres); a
  directional light's illuminance (lux) the same, without the square.  range and the cone's angles (radians,
  half-angles) are the laws' own; the node's translation is the light's position, its rotation takes the local
  -Z onto the spot direction (a directional light: onto the direction it shines, -position.xyz).

Only a light glTF holds exactly is written (``exact_problem``): a positional light with the ``gltf`` distance law
and the ``gltf`` cone (or no cone), or a directional light without a cone.  Any other is ported first
(``bench.tools.export.port``).  What glTF does not hold (GL's ambient colours, a separate specular light colour,
back materials, one-sided lighting of back faces) is listed in ``notes``, and the GL values themselves in each
object's ``extras``.
"""

from __future__ import annotations

import base64
import json
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.base.messages import BadInput, shown
from bench.laws.cones import GLTFCone
from bench.laws.windowed import GLTFSpec
from bench.scene.geometry import TriangleMesh
from bench.scene.model import Camera, Light, Material, Scene, to_plain

GENERATOR = "run-bench export"  # asset.generator: what marks a file as run-bench's own (``generator_of``)
SUFFIXES = (".gltf", ".glb")
LIGHTS, SPECULAR, EMISSIVE = "KHR_lights_punctual", "KHR_materials_specular", "KHR_materials_emissive_strength"
DIELECTRIC_F0 = 0.04  # glTF's F0 at ior 1.5, ((1.5 - 1) / (1.5 + 1))^2
ZNEAR_FRACTION = 0.01  # znear as a share of the distance from eye to target
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_FLOAT, _UNSIGNED_SHORT, _UNSIGNED_INT = 5126, 5123, 5125
_GLB_MAGIC, _GLB_JSON, _GLB_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942


class ExportError(BadInput, ValueError):
    """A scene or an output that cannot be exported as glTF; the message names the file and key."""


def exact_problem(light: Light) -> str | None:
    """Why glTF cannot hold ``light`` exactly (its laws), or None where it can (module docstring)."""
    if light.is_directional:
        return None if not light.is_spot else f"a directional light with a cone ({light.cone.NAME!r})"
    if type(light.falloff) is not GLTFSpec:
        return f"the distance law {light.falloff.NAME!r}"
    if light.is_spot and type(light.cone) is not GLTFCone:
        return f"the cone {light.cone.NAME!r}"
    return None


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)[:3]
    return v / np.linalg.norm(v)


def quaternion(m: np.ndarray) -> list[float]:
    """The unit quaternion [x, y, z, w] of a 3x3 rotation matrix (Shepperd's method: the largest of the four
    squared components is taken first, so no division is by a small number)."""
    m = np.asarray(m, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    squares = [trace, m[0, 0], m[1, 1], m[2, 2]]
    k = int(np.argmax(squares))
    if k == 0:
        w = 0.5 * math.sqrt(1.0 + trace)
        x, y, z = (m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w), (m[1, 0] - m[0, 1]) / (4 * w)
    elif k == 1:
        x = 0.5 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, y, z = (m[2, 1] - m[1, 2]) / (4 * x), (m[0, 1] + m[1, 0]) / (4 * x), (m[0, 2] + m[2, 0]) / (4 * x)
    elif k == 2:
        y = 0.5 * math.sqrt(1.0 - m[0, 0] + m[1, 1] - m[2, 2])
        w, x, z = (m[0, 2] - m[2, 0]) / (4 * y), (m[0, 1] + m[1, 0]) / (4 * y), (m[1, 2] + m[2, 1]) / (4 * y)
    else:
        z = 0.5 * math.sqrt(1.0 - m[0, 0] - m[1, 1] + m[2, 2])
        w, x, y = (m[1, 0] - m[0, 1]) / (4 * z), (m[0, 2] + m[2, 0]) / (4 * z), (m[1, 2] + m[2, 1]) / (4 * z)
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    return [float(c) for c in (q if q[3] >= 0 else -q)]


def facing(direction, up=(0.0, 1.0, 0.0)) -> list[float]:
    """The rotation (quaternion [x, y, z, w]) taking the local -Z onto ``direction`` and the local +Y as close to
    ``up`` as it allows (another axis where ``up`` is within 0.1 degrees of ``direction``)."""
    back = -_unit(direction)
    up = _unit(up)
    if np.linalg.norm(np.cross(up, back)) < 2e-3:
        up = np.array([0.0, 0.0, 1.0]) if abs(back[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    side = _unit(np.cross(up, back))
    return quaternion(np.column_stack([side, np.cross(back, side), back]))


def _colour(values, key: str) -> list[float]:
    rgb = [float(c) for c in values[:3]]
    if min(rgb) < 0:
        raise ExportError(f"{key}: glTF's colours are not negative, got {shown(rgb)}")
    return rgb


def gltf_light(light: Light, metres_per_unit: float = 1.0, key: str = "lights[0]") -> tuple[dict, dict]:
    """The ``KHR_lights_punctual`` light of an exactly exportable ``light`` and its node's transform (module
    docstring); ``ExportError`` naming ``key`` for a light glTF cannot hold exactly or a negative colour."""
    if problem := exact_problem(light):
        raise ExportError(f"{key}: glTF holds no light of {problem} exactly (run-bench export ports it)")
    rgb = _colour(light.diffuse, f"{key}.diffuse")
    peak = max(rgb)
    out: dict[str, Any] = {"color": [c / peak for c in rgb] if peak > 0 else [1.0, 1.0, 1.0]}
    x, y, z, w = light.position
    if light.is_directional:
        out.update(type="directional", intensity=math.pi * peak)
        return out, {"rotation": facing(-np.array([x, y, z]))}
    out["intensity"] = math.pi * peak * metres_per_unit**2
    if light.falloff.range is not None:
        out["range"] = light.falloff.range * metres_per_unit
    node: dict[str, Any] = {"translation": [float(c / w * metres_per_unit) for c in (x, y, z)]}
    if light.is_spot:
        out.update(type="spot", spot={"innerConeAngle": math.radians(light.cone.inner_angle),
                                      "outerConeAngle": math.radians(light.cone.outer_angle)})  # fmt: skip
        node["rotation"] = facing(light.spot_direction)
    else:
        out["type"] = "point"
    return out, node


def check_scene(scene: Scene, meshes: Sequence[TriangleMesh]) -> None:
    """``ExportError`` naming the key of the first thing of ``scene`` no glTF file can hold, before any work: a
    negative colour (glTF's are >= 0), a spot of cutoff 0 (glTF's outer angle is > 0), a shape without
    triangles (a primitive needs one)."""
    for i, light in enumerate(scene.lights):
        _colour(light.diffuse, f"lights[{i}].diffuse")
        if light.is_spot and light.cone.parameters().get("spot_cutoff", 1.0) <= 0:
            raise ExportError(f"lights[{i}].spot_cutoff: a cutoff of 0 lights nothing; glTF's outer cone angle is > 0")
    for i, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        for side in ("material", "back_material"):
            material = getattr(shape, side)
            for key in ("diffuse", "specular", "emission") if material is not None else ():
                _colour(getattr(material, key), f"shapes[{i}].{side}.{key}")
        if len(mesh.faces) == 0:
            raise ExportError(f"shapes[{i}]: no triangles to export (a glTF primitive needs at least one)")


def roughness(shininess: float) -> float:
    """glTF's roughness for GL's shininess s: (2 / (s + 2))^(1/4), the inverse of the import's
    s = 2 / alpha^2 - 2, alpha = roughness^2 (Blinn-Phong's exponent of a Beckmann lobe of width alpha)."""
    return (2.0 / (shininess + 2.0)) ** 0.25


def gltf_material(material: Material, two_side: bool, key: str) -> tuple[dict, list[str]]:
    """The glTF material of a GL ``material`` (module docstring) and what of it glTF does not hold."""
    notes = []
    diffuse = _colour(material.diffuse, f"{key}.diffuse")
    if max(diffuse) > 1:
        notes.append(f"{key}.diffuse: {shown(diffuse)} is clamped to glTF's baseColor range [0, 1]")
    base = [min(c, 1.0) for c in diffuse] + [min(max(float(material.diffuse[3]), 0.0), 1.0)]
    out: dict[str, Any] = {
        "pbrMetallicRoughness": {"baseColorFactor": base, "metallicFactor": 0.0,
                                 "roughnessFactor": roughness(material.shininess)},
        "doubleSided": bool(two_side),
    }  # fmt: skip
    specular = _colour(material.specular, f"{key}.specular")
    extensions: dict[str, Any] = {}
    if specular != [DIELECTRIC_F0] * 3:  # the default F0 needs no extension
        extensions[SPECULAR] = ({"specularFactor": 0.0} if max(specular) == 0 else
                                {"specularColorFactor": [c / DIELECTRIC_F0 for c in specular]})  # fmt: skip
    emission = _colour(material.emission, f"{key}.emission")
    if max(emission) > 0:
        strength = max(max(emission), 1.0)
        out["emissiveFactor"] = [c / strength for c in emission]
        if strength > 1:
            extensions[EMISSIVE] = {"emissiveStrength": strength}
    if extensions:
        out["extensions"] = extensions
    out["extras"] = {"run-bench": {"gl": to_plain(material)}}
    return out, notes


def gltf_camera(camera: Camera, metres_per_unit: float = 1.0) -> tuple[dict, dict]:
    """The glTF perspective camera of a gluLookAt + gluPerspective camera, and its node (module docstring)."""
    eye, target = np.asarray(camera.eye, dtype=np.float64), np.asarray(camera.target, dtype=np.float64)
    width, height = camera.resolution
    distance = float(np.linalg.norm(target - eye)) * metres_per_unit
    perspective = {"aspectRatio": width / height, "yfov": math.radians(camera.fov), "znear": ZNEAR_FRACTION * distance}
    node = {"translation": [float(c) for c in eye * metres_per_unit], "rotation": facing(target - eye, camera.up)}
    return {"type": "perspective", "perspective": perspective}, node


@dataclass
class _Buffer:
    """The one binary buffer: each array a buffer view (4-byte aligned) and an accessor."""

    data: bytearray = field(default_factory=bytearray)
    views: list[dict] = field(default_factory=list)
    accessors: list[dict] = field(default_factory=list)

    def add(self, array: np.ndarray, kind: str, target: int, bounds: bool = False) -> int:
        component = {np.float32: _FLOAT, np.uint16: _UNSIGNED_SHORT, np.uint32: _UNSIGNED_INT}[array.dtype.type]
        raw = np.ascontiguousarray(array).astype(array.dtype.newbyteorder("<")).tobytes()
        self.data += b"\0" * (-len(self.data) % 4)
        self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw), "target": target})
        self.data += raw
        accessor = {"bufferView": len(self.views) - 1, "componentType": component, "count": int(array.shape[0]),
                    "type": kind}  # fmt: skip
        if bounds:
            accessor["min"] = [float(c) for c in array.min(axis=0)]
            accessor["max"] = [float(c) for c in array.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


@dataclass(frozen=True)
class GltfAsset:
    """A glTF asset: its JSON document and its binary buffer; ``encode`` writes it as .gltf or .glb."""

    document: dict
    binary: bytes
    notes: tuple[str, ...]


def gltf_asset(scene: Scene, meshes: list[TriangleMesh], *, lights: Sequence[Light] | None = None,
               light_extras: Sequence[dict] | None = None, extras: dict | None = None) -> GltfAsset:  # fmt: skip
    """``scene`` as a glTF asset (module docstring): ``meshes`` its shapes' world-space meshes
    (``bench.scene.mitsuba.scene_meshes``); ``lights`` the lights written in place of the scene's, one each
    (default: the scene's own; the notes name what the scene's own lights lose), ``light_extras`` a dict per light
    for its ``extras`` (how it was exported), ``extras`` the asset's own.  ``ExportError`` naming the key for a
    light glTF cannot hold exactly (port it first) or a negative colour."""
    lights_out = list(scene.lights if lights is None else lights)
    if len(lights_out) != len(scene.lights):
        raise ValueError(f"lights: {len(lights_out)} given for the scene's {len(scene.lights)}")
    check_scene(scene, meshes)
    s = scene.metres_per_unit
    buffer, nodes, materials, notes = _Buffer(), [], [], []
    gltf_meshes, material_index = [], {}
    for i, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        key = f"shapes[{i}].material"
        if shape.material not in material_index:
            material, lost = gltf_material(shape.material, scene.light_model.two_side, key)
            material["name"] = shape.material.name or f"material {len(materials)}"
            material_index[shape.material] = len(materials)
            materials.append(material)
            notes += lost
        if shape.back_material is not None and shape.back_material != shape.material:
            notes.append(f"shapes[{i}].back_material: glTF has one material per primitive; the front one is written")
        positions = (mesh.positions * s).astype(np.float32)
        faces = mesh.faces.astype(np.uint16 if len(positions) <= 65535 else np.uint32).reshape(-1)
        attributes = {"POSITION": buffer.add(positions, "VEC3", _ARRAY_BUFFER, bounds=True),
                      "NORMAL": buffer.add(mesh.normals.astype(np.float32), "VEC3", _ARRAY_BUFFER)}  # fmt: skip
        primitive = {"attributes": attributes, "indices": buffer.add(faces, "SCALAR", _ELEMENT_ARRAY_BUFFER),
                     "material": material_index[shape.material], "mode": 4}  # fmt: skip
        name = shape.name or f"shapes[{i}] ({shape.type})"
        gltf_meshes.append({"name": name, "primitives": [primitive]})
        nodes.append({"name": name, "mesh": i, "extras": {"run-bench": {"shape": f"shapes[{i}]"}}})
    camera, camera_node = gltf_camera(scene.camera, s)
    nodes.append({"name": "camera", "camera": 0, **camera_node})
    lights = []
    for i, light in enumerate(lights_out):
        definition, node = gltf_light(light, s, f"lights[{i}]")
        definition["name"] = f"lights[{i}]" + (f" (stand-in for {light.stands_in_for})" if light.stands_in_for else "")
        if light_extras is not None:
            definition["extras"] = {"run-bench": light_extras[i]}
        lights.append(definition)
        nodes.append({"name": definition["name"], **node, "extensions": {LIGHTS: {"light": i}}})
    notes += _lost(scene)
    used = sorted({LIGHTS} if lights else set())
    used += sorted({e for m in materials for e in m.get("extensions", {})})
    document: dict[str, Any] = {"asset": {"version": "2.0", "generator": GENERATOR}}
    if used:
        document["extensionsUsed"] = used
    if lights:
        document["extensions"] = {LIGHTS: {"lights": lights}}
    document.update(scene=0, scenes=[{"name": scene.name, "nodes": list(range(len(nodes)))}], nodes=nodes,
                    cameras=[camera])  # fmt: skip
    if gltf_meshes:
        document.update(meshes=gltf_meshes, materials=materials, accessors=buffer.accessors,
                        bufferViews=buffer.views, buffers=[{"byteLength": len(buffer.data)}])  # fmt: skip
    document["extras"] = {"run-bench": {"scene": scene.name, "metres_per_unit": s, "notes": notes, **(extras or {})}}
    return GltfAsset(document, bytes(buffer.data), tuple(notes))


def _lost(scene: Scene) -> list[str]:
    """The scene-wide GL state glTF has no place for, one line each (only what is set and seen: a light's own
    specular colour only where a material has a specular one)."""
    out = []
    shiny = any(max(m.specular[:3]) > 0 for s in scene.shapes for m in (s.material, s.back_material) if m is not None)
    if max(scene.light_model.ambient[:3]) > 0:
        out.append(f"light_model.ambient {shown(list(scene.light_model.ambient[:3]))}: glTF has no global ambient "
                   "(nor the materials' ambient colours)")  # fmt: skip
    if not scene.light_model.two_side:
        out.append("light_model.two_side is false: GL lights back faces with the front normal; glTF culls them "
                   "(doubleSided false)")  # fmt: skip
    for i, light in enumerate(scene.lights):
        if max(light.ambient[:3]) > 0:
            out.append(f"lights[{i}].ambient: glTF's lights have no ambient colour")
        if tuple(light.specular[:3]) != tuple(light.diffuse[:3]) and shiny:
            out.append(f"lights[{i}].specular {shown(list(light.specular[:3]))}: glTF's lights have one colour, "
                       "the diffuse one is written")  # fmt: skip
    return out


def encode(asset: GltfAsset, suffix: str) -> bytes:
    """The asset as a file: ``.gltf`` JSON with its buffer embedded as a base64 data: URI, or ``.glb``, the binary
    container (a JSON chunk padded with spaces and a BIN chunk padded with zeros to 4 bytes)."""
    document = json.loads(json.dumps(asset.document))  # a copy: the buffer's uri is the .gltf's alone
    if suffix == ".gltf":
        if "buffers" in document:
            document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
                asset.binary
            ).decode("ascii")
        return (json.dumps(document, indent=1, allow_nan=False) + "\n").encode("utf-8")
    if suffix != ".glb":
        raise ValueError(f"suffix: {suffix!r} is not one of {', '.join(SUFFIXES)}")
    text = json.dumps(document, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), _GLB_JSON) + text
    if "buffers" in document:
        binary = asset.binary + b"\0" * (-len(asset.binary) % 4)
        chunks += struct.pack("<II", len(binary), _GLB_BIN) + binary
    return struct.pack("<III", _GLB_MAGIC, 2, 12 + len(chunks)) + chunks


def read_document(data: bytes) -> dict | None:
    """The JSON document of glTF or GLB bytes, or None where they are neither."""
    try:
        if data[:4] == struct.pack("<I", _GLB_MAGIC):
            length, kind = struct.unpack_from("<II", data, 12)
            if kind != _GLB_JSON:
                return None
            data = data[20 : 20 + length]
        document = json.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, struct.error):
        return None
    return document if isinstance(document, dict) else None


def generator_of(data: bytes) -> str | None:
    """``asset.generator`` of glTF or GLB bytes; None where there is none (or they are not glTF)."""
    document = read_document(data)
    asset = document.get("asset") if document else None
    generator = asset.get("generator") if isinstance(asset, dict) else None
    return generator if isinstance(generator, str) else None


__all__ = ["ExportError", "GltfAsset", "check_scene", "encode", "exact_problem", "generator_of", "gltf_asset",
           "gltf_camera", "gltf_light", "gltf_material", "read_document", "roughness"]  # fmt: skip
