"""The scene: GL state as data, read from TOML, tessellated into the triangles both sides render.

``model`` the dataclasses (GL names, GL defaults), ``loader`` the TOML files,
``geometry`` and ``teapot`` the triangle meshes, ``camera`` gluLookAt and its
Mitsuba sensor, ``mitsuba`` the meshes and pixel-centre rays as Mitsuba sees them.
"""

from bench.scene.loader import gl_materials, load_scene, scene_from_dict, scene_hash, with_overrides
from bench.scene.model import (
    MAX_LIGHTS,
    NORMAL_MODES,
    SHAPE_TYPES,
    Camera,
    Color,
    Light,
    LightModel,
    Material,
    Scene,
    SceneError,
    Shape,
    to_plain,
)

__all__ = [
    "MAX_LIGHTS",
    "NORMAL_MODES",
    "SHAPE_TYPES",
    "Camera",
    "Color",
    "Light",
    "LightModel",
    "Material",
    "Scene",
    "SceneError",
    "Shape",
    "gl_materials",
    "load_scene",
    "scene_from_dict",
    "scene_hash",
    "to_plain",
    "with_overrides",
]
