"""glTF's materials, punctual lights and camera as GL's: the testbench's documented approximations.

Materials (glTF 2.0, section 3.9 metallic-roughness; KHR_materials_specular,
KHR_materials_ior, KHR_materials_emissive_strength) as GL's Blinn-Phong:

* diffuse = baseColor (1 - metallic): a metal has no diffuse lobe;
* specular = F0 = lerp(F0 dielectric, baseColor, metallic), the reflectance
  at normal incidence, F0 dielectric = min(((ior - 1) / (ior + 1))^2
  specularColorFactor, 1) specularFactor (0.04 at glTF's ior 1.5; the
  glTF BRDF's own mix, KHR_materials_specular's README);
* shininess = 2 / alpha^2 - 2 with alpha = roughness^2, clamped to GL's
  [0, 128]: the Phong exponent whose lobe matches a Beckmann distribution of
  width alpha (Walter et al. 2007, "Microfacet models for refraction through
  rough surfaces", eq. 30);
* ambient = diffuse (a model has no ambient light; it matters only where a
  user sets one, and then GL's Ka A is the physical side's albedo times A);
* emission = emissiveFactor x emissiveStrength.

glTF's defaults: baseColorFactor 1, metallicFactor 1, roughnessFactor 1,
emissiveFactor 0.  Textures, alpha, and the other extensions are read and
named, by material, as not reproduced (``gl_material``'s notes).

Lights (KHR_lights_punctual), intensity used as viewers use it, with no
photometric conversion: a white Lambertian surface facing a light of
intensity I at distance d shows I / (pi d^2) times its albedo, so GL's
diffuse = specular = I colour / pi, and the mapping's point light (radiant
intensity pi Ld, ``bench.physical.mapping``) has I colour.  A directional
light's illuminance likewise: diffuse = I colour / pi.  A light shines along
its node's local -Z; point and spot lights sit at the node's origin, a
directional light's position is (-direction, 0), towards the light.  Point and
spot lights take the ``gltf`` distance law with their range (absent: none);
spots the ``gltf`` cone, innerConeAngle (default 0) and outerConeAngle (pi/4)
in degrees.  The node's scale changes neither intensity nor range.

Camera: a perspective camera's yfov (radians) is the vertical fov in
degrees, its aspectRatio the resolution's (``CAMERA_HEIGHT`` pixels high);
eye, target and up from the node's world transform: it looks down local -Z,
up +Y.  znear and zfar are not used (the testbench has no clip planes).
"""

from __future__ import annotations

import math

import numpy as np

from bench.base.messages import shown
from bench.laws import CONE_LAWS, DISTANCE_LAWS, LawError
from bench.scene.formats.gltf_file import GltfError, GltfFile
from bench.scene.model import Camera, Light, Material, SceneError

SHININESS_MAX = 128.0  # GL's largest shininess
CAMERA_HEIGHT = 256  # pixels, as the automatic camera's (bench.scene.imported.CAMERA_RESOLUTION)
LIGHTS = "KHR_lights_punctual"
# extensions the mapping reproduces; any other on a material is named as not reproduced
MAPPED_MATERIAL_EXTENSIONS = ("KHR_materials_specular", "KHR_materials_ior", "KHR_materials_emissive_strength")
_TEXTURES = (("pbrMetallicRoughness", "baseColorTexture"), ("pbrMetallicRoughness", "metallicRoughnessTexture"),
             (None, "normalTexture"), (None, "occlusionTexture"), (None, "emissiveTexture"))  # fmt: skip


def shininess(roughness: float) -> float:
    """GL's shininess for a glTF roughness: 2 / alpha^2 - 2, alpha = roughness^2, in GL's [0, 128]."""
    alpha = roughness * roughness
    if alpha == 0.0:
        return SHININESS_MAX
    return min(max(2.0 / (alpha * alpha) - 2.0, 0.0), SHININESS_MAX)


def gl_material(file: GltfFile, index: int | None, key: str) -> tuple[Material, tuple[str, ...]]:
    """GL's material for glTF material ``index`` (None: glTF's default material) and what it does not reproduce,
    one note each, naming the material by ``key`` (module docstring)."""
    m = {} if index is None else file.item("materials", index)
    where = "(the default material)" if index is None else f"materials[{index}]"
    pbr = file.table(m, "pbrMetallicRoughness", where)
    at = f"{where}.pbrMetallicRoughness"
    base = file.numbers(pbr, "baseColorFactor", at, 4, (1.0, 1.0, 1.0, 1.0), 0.0, 1.0)
    metallic = file.number(pbr, "metallicFactor", at, 1.0, 0.0, 1.0)
    roughness = file.number(pbr, "roughnessFactor", at, 1.0, 0.0, 1.0)
    extensions = file.table(m, "extensions", where)
    ext_at = f"{where}.extensions"
    specular = file.table(extensions, "KHR_materials_specular", ext_at)
    spec_at = f"{ext_at}.KHR_materials_specular"
    factor = file.number(specular, "specularFactor", spec_at, 1.0, 0.0, 1.0)
    colour = file.numbers(specular, "specularColorFactor", spec_at, 3, (1.0, 1.0, 1.0), 0.0)
    ior = file.number(file.table(extensions, "KHR_materials_ior", ext_at), "ior", f"{ext_at}.KHR_materials_ior", 1.5,
                      1.0, 10.0)  # fmt: skip
    strength = file.number(file.table(extensions, "KHR_materials_emissive_strength", ext_at), "emissiveStrength",
                           f"{ext_at}.KHR_materials_emissive_strength", 1.0, 0.0, 1e6)  # fmt: skip
    emissive = file.numbers(m, "emissiveFactor", where, 3, (0.0, 0.0, 0.0), 0.0, 1.0)
    f0 = ((ior - 1.0) / (ior + 1.0)) ** 2
    dielectric = [min(f0 * c, 1.0) * factor for c in colour]
    diffuse = tuple(b * (1.0 - metallic) for b in base[:3])
    spec = tuple(d * (1.0 - metallic) + b * metallic for d, b in zip(dielectric, base[:3]))
    material = Material(ambient=(*diffuse, 1.0), diffuse=(*diffuse, 1.0), specular=(*spec, 1.0),
                        emission=(*(e * strength for e in emissive), 1.0), shininess=shininess(roughness),
                        name=key)  # fmt: skip
    return material, tuple(f"material {shown(key)}: {note}" for note in _notes(file, m, where, base, roughness))


def _notes(file: GltfFile, m: dict, where: str, base: tuple[float, ...], roughness: float) -> list[str]:
    notes = []
    if where.startswith("(the default"):
        notes.append("glTF's default material (base colour 1, metallic 1, roughness 1), mapped as any other")
    textures = [name for table, name in _TEXTURES if name in (file.table(m, table, where) if table else m)]
    if textures:
        notes.append(f"{', '.join(textures)} read, not reproduced: the factors alone are used")
    alpha_mode = m.get("alphaMode", "OPAQUE")
    if alpha_mode not in ("OPAQUE", "MASK", "BLEND"):
        raise file.fail(f"{where}.alphaMode", f"expected 'OPAQUE', 'MASK' or 'BLEND', got {shown(alpha_mode)}")
    if alpha_mode != "OPAQUE" or base[3] < 1.0:
        notes.append(f"alphaMode {alpha_mode}, base colour alpha {base[3]:g}: transparency not reproduced (opaque)")
    if m.get("doubleSided") is True:
        notes.append("doubleSided: lit as GL's one-sided light model lights it (set light_model.two_side)")
    if 2.0 / max(roughness**4, 1e-300) - 2.0 > SHININESS_MAX:
        notes.append(f"roughness {roughness:g}: shininess 2/alpha^2 - 2 clamped to {SHININESS_MAX:g}, GL's largest")
    others = [name for name in file.table(m, "extensions", where) if name not in MAPPED_MATERIAL_EXTENSIONS]
    if others:
        notes.append(f"{', '.join(shown(n) for n in others)} read, not reproduced")
    return notes


def gl_light(file: GltfFile, index: int, world: np.ndarray, node: str) -> Light:
    """The GL light of KHR_lights_punctual light ``index`` at a node of world matrix ``world`` (module docstring);
    ``node`` names the node in messages."""
    lights = file.table(file.table(file.data, "extensions", ""), LIGHTS, "extensions")
    where = f"extensions.{LIGHTS}.lights"
    array = lights.get("lights", [])
    if not isinstance(array, list) or not 0 <= index < len(array) or not isinstance(array[index], dict):
        raise file.fail(f"{node}.extensions.{LIGHTS}.light", f"no light {index} in {where}")
    spec, where = array[index], f"{where}[{index}]"
    kind = spec.get("type")
    if kind not in ("point", "spot", "directional"):
        raise file.fail(f"{where}.type", f"expected 'point', 'spot' or 'directional', got {shown(kind)}")
    colour = file.numbers(spec, "color", where, 3, (1.0, 1.0, 1.0), 0.0)
    intensity = file.number(spec, "intensity", where, 1.0, 0.0)
    value = (*(intensity * c / math.pi for c in colour), 1.0)
    axis = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
    length = float(np.linalg.norm(axis))
    if not (math.isfinite(length) and length > 0.0):
        raise file.fail(node, "a light's node must have an invertible transform (it gives the light's direction)")
    direction = tuple((axis / length).tolist())
    try:
        if kind == "directional":
            return Light(position=(*(-c for c in direction), 0.0), diffuse=value, specular=value)
        light_range = None
        if "range" in spec:
            light_range = file.number(spec, "range", where)
            if light_range <= 0.0:
                raise file.fail(f"{where}.range", f"must be > 0 (absent: no range), got {light_range:g}")
        cone = None
        if kind == "spot":
            spot = file.table(spec, "spot", where)
            inner = file.number(spot, "innerConeAngle", f"{where}.spot", 0.0, 0.0, math.pi / 2 + 1e-6)
            outer = file.number(spot, "outerConeAngle", f"{where}.spot", math.pi / 4, 0.0, math.pi / 2 + 1e-6)
            if inner >= outer:
                raise file.fail(f"{where}.spot.innerConeAngle", f"{inner:g} must be less than outerConeAngle "
                                                                 f"{outer:g} (radians)")  # fmt: skip
            cone = CONE_LAWS["gltf"](inner_angle=min(math.degrees(inner), 90.0),
                                     outer_angle=min(math.degrees(outer), 90.0))  # fmt: skip
        origin = world[:3, 3].tolist()
        return Light(position=(*origin, 1.0), diffuse=value, specular=value, spot_direction=direction, cone=cone,
                     falloff=DISTANCE_LAWS["gltf"](range=light_range))  # fmt: skip
    except GltfError:
        raise
    except (SceneError, LawError) as err:  # a value beyond what GL's light takes
        raise file.fail(where, str(err)) from None


def gl_camera(file: GltfFile, index: int, world: np.ndarray, size: float, node: str) -> tuple[Camera | None, str]:
    """The scene camera of glTF camera ``index`` at a node of world matrix ``world`` (module docstring), or None
    and a note for an orthographic one; ``size`` (the model's) sets how far ahead the target is."""
    cam, where = file.item("cameras", index), f"cameras[{index}]"
    kind = cam.get("type")
    if kind == "orthographic":
        return None, f"{where}: an orthographic camera is not reproduced: the automatic camera is used"
    if kind != "perspective":
        raise file.fail(f"{where}.type", f"expected 'perspective' or 'orthographic', got {shown(kind)}")
    perspective, at = file.table(cam, "perspective", where), f"{where}.perspective"
    yfov = file.number(perspective, "yfov", at, None, 0.0, math.pi)
    aspect = file.number(perspective, "aspectRatio", at, 1.0, 1.0 / 64.0, 64.0)
    linear, eye = world[:3, :3], world[:3, 3]
    forward, up = linear @ np.array([0.0, 0.0, -1.0]), linear @ np.array([0.0, 1.0, 0.0])
    lengths = float(np.linalg.norm(forward)), float(np.linalg.norm(up))
    if not all(math.isfinite(n) and n > 0.0 for n in lengths):
        raise file.fail(node, "a camera's node must have an invertible transform (it gives the view)")
    distance = max(size, 1e-3 * max(1.0, float(np.abs(eye).max())))
    try:
        camera = Camera(eye=tuple(eye.tolist()), target=tuple((eye + distance * forward / lengths[0]).tolist()),
                        up=tuple((up / lengths[1]).tolist()), fov=math.degrees(yfov),
                        resolution=(max(1, round(CAMERA_HEIGHT * aspect)), CAMERA_HEIGHT))  # fmt: skip
    except SceneError as err:
        raise file.fail(f"{where} (at {node})", str(err)) from None
    return camera, ""
