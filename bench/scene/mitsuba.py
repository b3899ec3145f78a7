"""The scene as Mitsuba sees it: the same triangles, and one ray through each pixel centre.

Both sides of the testbench render the same meshes: every ``Shape`` is
tessellated once (``bench.scene.geometry``) and handed to Mitsuba with exactly
its vertices, normals and faces; the G-buffer and the path tracer start from
the same camera rays.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from bench.base.limits import MAX_TRIANGLES
from bench.base.messages import shown_path
from bench.scene.camera import sensor_dict
from bench.scene.geometry import TriangleMesh, tessellate
from bench.scene.model import Scene, SceneError


def scene_meshes(scene: Scene) -> list[TriangleMesh]:
    """Tessellate every shape of ``scene`` (world space).

    Raises SceneError naming the scene file and ``shapes[i]`` for a mesh file
    that cannot be used, a shape float32 cannot hold, or more than
    ``MAX_TRIANGLES`` triangles in all.
    """
    base = scene.path.parent if scene.path is not None else None
    where = shown_path(scene.path) if scene.path is not None else "<scene>"
    meshes = []
    for i, shape in enumerate(scene.shapes):
        try:
            meshes.append(tessellate(shape, base))
        except SceneError as err:
            raise SceneError(f"{where}: shapes[{i}].{err}") from None
    triangles = sum(len(m.faces) for m in meshes)
    if triangles > MAX_TRIANGLES:
        raise SceneError(
            f"{where}: shapes: {triangles} triangles in all, more than the limit {MAX_TRIANGLES}; "
            "use coarser meshes or lower slices, stacks or subdivisions"
        )
    return meshes


def mitsuba_mesh(
    mesh: TriangleMesh, name: str, bsdf: mi.BSDF | None = None, emitter: mi.Emitter | None = None
) -> mi.Mesh:
    """A Mitsuba mesh with exactly ``mesh``'s vertices, normals and faces (and a BSDF / area emitter)."""
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    m = mi.Mesh(name, len(mesh.positions), len(mesh.faces), props=props, has_vertex_normals=True)
    params = mi.traverse(m)
    params["vertex_positions"] = mi.Float(np.ascontiguousarray(mesh.positions, dtype=np.float32).ravel())
    params["vertex_normals"] = mi.Float(np.ascontiguousarray(mesh.normals, dtype=np.float32).ravel())
    params["faces"] = mi.UInt32(np.ascontiguousarray(mesh.faces, dtype=np.uint32).ravel())
    params.update()
    return m


def geometry_scene(meshes: list[TriangleMesh]) -> tuple[mi.Scene, list[int]]:
    """A Mitsuba scene of the meshes alone, and each mesh's shape id (for ``shape_ids``)."""
    shapes = {f"shape_{i:04d}": mitsuba_mesh(m, f"shape_{i:04d}") for i, m in enumerate(meshes)}
    mi_scene = mi.load_dict({"type": "scene", **shapes})
    return mi_scene, [shape_id(shapes[f"shape_{i:04d}"]) for i in range(len(meshes))]


def shape_id(shape: mi.Shape) -> int:
    return int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])


def pixel_rays(scene: Scene) -> mi.Ray3f:
    """One ray through each pixel centre, in row-major order (y down)."""
    width, height = scene.camera.resolution
    sensor = mi.load_dict(sensor_dict(scene.camera))
    idx = dr.arange(mi.UInt32, width * height)
    x = mi.Float(idx % width) + 0.5
    y = mi.Float(idx // width) + 0.5
    film_uv = mi.Point2f(x / width, y / height)
    ray, _ = sensor.sample_ray(time=0.0, sample1=0.0, sample2=film_uv, sample3=mi.Point2f(0.5, 0.5))
    return ray
