"""A testbench scene as three.js r188 draws it (``engines.threejs_oracle``), and GL's equation in float64.

``oracle_scene`` gives the oracle the scene's camera (eye, target, up, the vertical ``fov`` in degrees, which
``PerspectiveCamera.fov`` also is, and the resolution), its meshes in world space (``scene_meshes``, the faces
counterclockwise seen from the front, as three.js's ``FrontSide`` wants them), each shape's diffuse colour as
``MeshLambertMaterial.color``, and each light as three.js's ``GLTFLoader`` makes it from
``KHR_lights_punctual``: ``distance`` = the falloff's range (0: none), ``decay`` = its decay (2 for a law
without one), ``angle`` = the outer angle and ``penumbra`` = 1 - inner / outer.  A GL light's diffuse colour
Ld is a three.js light of colour Ld and intensity pi: three.js's Lambert surface of colour kd shows
kd / pi * color * intensity * cos * law, GL's kernel Kd Ld cos law.

``FLOOR`` is the scene the law tests share (``write_floor_scene``): a 5 x 5 floor at y = 0 of diffuse colour
(0.8, 0.7, 0.6), no ambient or specular anywhere, a point light with three.js's distance law (range 3, the
decay given) and a spot light with three.js's distance law (range 6, decay 2) and cone (inner 20, outer 35
degrees), a camera of 96 x 72 pixels looking down at it.

``gl_reference`` is GL's diffuse term with the scene's own light laws (``Light.falloff.attenuation``,
``Light.cone.factor``, on NumPy in float64) at world positions on a surface of one normal: the float64
value the kernel's float32 evaluation approximates.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bench.scene import Scene
from bench.scene.mitsuba import scene_meshes

FLOOR = """
name = "three.js laws on a floor"
description = "A point light and a spot light with three.js r188's laws on a Lambert floor, diffuse only."

[camera]
eye = [0.0, 4.0, 3.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = 50.0
resolution = [96, 72]

[light_model]
ambient = [0.0, 0.0, 0.0]
clamp = false

[[lights]]   # point light: three.js's window W2 and its decay
position = [0.8, 1.2, -0.5, 1.0]
diffuse = [1.0, 0.8, 0.6]
specular = [0.0, 0.0, 0.0]
falloff = { law = "threejs", range = 3.0POINT_DECAY }

[[lights]]   # spot light: three.js's window (decay 2) and smoothstep cone
position = [-0.5, 2.0, 0.8, 1.0]
diffuse = [0.6, 0.9, 1.0]
specular = [0.0, 0.0, 0.0]
spot_direction = [0.2, -1.0, -0.3]
falloff = { law = "threejs", range = 6.0 }
cone = { law = "threejs", inner_angle = 20.0, outer_angle = 35.0 }

[[shapes]]
type = "rectangle"
rotate = [1.0, 0.0, 0.0, -90.0]   # the xy square becomes the y = 0 floor, facing up
scale = 2.5
material = { ambient = [0.0, 0.0, 0.0], diffuse = [0.8, 0.7, 0.6], specular = [0.0, 0.0, 0.0] }
"""


def write_floor_scene(folder: Path, point_decay: float | None = None, stem: str = "threejs-floor") -> Path:
    """``FLOOR`` as ``folder/<stem>.toml``, the point light's decay ``point_decay`` (None: three.js's default 2,
    not written)."""
    path = Path(folder) / f"{stem}.toml"
    path.write_text(FLOOR.replace("POINT_DECAY", "" if point_decay is None else f", decay = {point_decay!r}"))
    return path


def three_light(light) -> dict:
    """One positional light of the scene (world space) as the oracle takes it."""
    x, y, z, w = light.position
    if w == 0.0:
        raise ValueError("three.js's point and spot lights are positional; a directional light is not")
    law = light.falloff
    out = {
        "type": "spot" if light.is_spot else "point",
        "position": (x / w, y / w, z / w),
        "color": tuple(light.diffuse[:3]),
        "intensity": math.pi,
        "distance": 0.0 if getattr(law, "range", None) is None else float(law.range),
        "decay": float(getattr(law, "decay", None) or 2.0) if getattr(law, "HAS_DECAY", False) else 2.0,
    }
    if light.is_spot:
        cone = light.cone
        out["direction"] = tuple(light.spot_direction)
        out["angle_rad"] = math.radians(cone.outer_angle)
        out["penumbra"] = 1.0 - cone.inner_angle / cone.outer_angle
    return out


def oracle_scene(scene: Scene) -> dict:
    """``scene`` as ``render_threejs``'s dict (module docstring)."""
    camera = scene.camera
    meshes = [
        {
            "positions": mesh.positions,
            "normals": mesh.normals,
            "indices": mesh.faces,
            "diffuse": tuple(shape.material.diffuse[:3]),
        }
        for shape, mesh in zip(scene.shapes, scene_meshes(scene))
    ]
    return {
        "resolution": camera.resolution,
        "camera": {"eye": camera.eye, "target": camera.target, "up": camera.up, "fovy_deg": camera.fov},
        "meshes": meshes,
        "lights": [three_light(light) for light in scene.lights],
    }


def gl_reference(scene: Scene, lights, positions: np.ndarray, normal) -> np.ndarray:
    """(N, 3) float64: sum over ``lights`` (world space) of Kd Ld max(n . l, 0) falloff(d) cone(-l . s) at the
    world ``positions`` (N, 3) of the first shape, of unit ``normal``."""
    p = np.asarray(positions, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    kd = np.asarray(scene.shapes[0].material.diffuse[:3], dtype=np.float64)
    total = np.zeros(p.shape[:-1] + (3,))
    for light in lights:
        x, y, z, w = light.position
        to_light = np.array([x, y, z]) / w - p
        d = np.linalg.norm(to_light, axis=-1)
        unit = to_light / d[..., None]
        scale = np.asarray(light.falloff.attenuation(d), dtype=np.float64)
        if light.is_spot:
            axis = np.asarray(light.spot_direction, dtype=np.float64)
            scale = scale * np.asarray(light.cone.factor(-(unit @ (axis / np.linalg.norm(axis)))), dtype=np.float64)
        lambert = np.maximum(unit @ n, 0.0)
        total += (scale * lambert)[..., None] * np.asarray(light.diffuse[:3], dtype=np.float64)
    return total * kd
