"""The G-buffer: what each pixel centre sees, from Mitsuba primary rays.

Both sides of the testbench see the same triangles: every ``Shape`` is
tessellated once (``bench.geometry``) and handed to Mitsuba as a mesh.  The
GL side shades the G-buffer's hit points; the physical side renders the same
meshes through the same sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from bench.camera import sensor_dict
from bench.geometry import TriangleMesh, tessellate
from bench.scene import Light, Scene


def scene_meshes(scene: Scene) -> list[TriangleMesh]:
    """Tessellate every shape of ``scene`` (world space)."""
    base = scene.path.parent if scene.path is not None else None
    return [tessellate(shape, base) for shape in scene.shapes]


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
    return mi_scene, [_shape_id(shapes[f"shape_{i:04d}"]) for i in range(len(meshes))]


def _shape_id(shape: mi.Shape) -> int:
    return int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])


@dataclass(frozen=True)
class GBuffer:
    """Per-pixel geometry, (H, W, ...) arrays in world space; pixel (0, 0) is top left.

    ``shape_index`` is -1 where the ray escapes; ``barycentric`` weights the
    vertices of ``faces[prim_index]`` of mesh ``shape_index``; ``normal`` is the
    interpolated (shading) normal, ``geometric_normal`` the CCW face normal.
    """

    shape_index: np.ndarray  # (H, W) int32
    prim_index: np.ndarray  # (H, W) int32
    barycentric: np.ndarray  # (H, W, 3) float64
    position: np.ndarray  # (H, W, 3) float64
    normal: np.ndarray  # (H, W, 3) float64, unit
    geometric_normal: np.ndarray  # (H, W, 3) float64, unit
    ray_direction: np.ndarray  # (H, W, 3) float64, unit
    distance: np.ndarray  # (H, W) float64, inf where nothing is hit

    @property
    def hit(self) -> np.ndarray:
        return self.shape_index >= 0

    @property
    def front_facing(self) -> np.ndarray:
        """True where the visible side of the triangle is its front (CCW) side."""
        return np.einsum("hwk,hwk->hw", self.geometric_normal, self.ray_direction) < 0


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


def render_gbuffer(scene: Scene, meshes: list[TriangleMesh] | None = None) -> GBuffer:
    """Trace one primary ray per pixel centre and record what it hits."""
    meshes = scene_meshes(scene) if meshes is None else meshes
    mi_scene, ids = geometry_scene(meshes)
    width, height = scene.camera.resolution
    ray = pixel_rays(scene)
    pi = mi_scene.ray_intersect_preliminary(ray)
    hit_id = dr.reinterpret_array(mi.UInt32, pi.shape)
    dr.eval(pi.t, pi.prim_index, pi.prim_uv, hit_id)

    shape_of_id = np.full(max(ids) + 1, -1, dtype=np.int32)
    shape_of_id[ids] = np.arange(len(ids), dtype=np.int32)
    raw_id = hit_id.numpy().astype(np.int64)
    shape_index = np.where(raw_id < len(shape_of_id), shape_of_id[np.minimum(raw_id, len(shape_of_id) - 1)], -1)
    hit = np.isfinite(pi.t.numpy()) & (shape_index >= 0)
    shape_index = np.where(hit, shape_index, -1).astype(np.int32)
    prim = np.where(hit, pi.prim_index.numpy().astype(np.int64), 0)
    b1, b2 = (np.asarray(c.numpy(), dtype=np.float64) for c in (pi.prim_uv.x, pi.prim_uv.y))
    bary = np.stack([1.0 - b1 - b2, b1, b2], axis=-1)
    direction = np.stack([np.asarray(c.numpy(), dtype=np.float64) for c in ray.d], axis=-1)

    n_pix = width * height
    position = np.zeros((n_pix, 3))
    normal = np.zeros((n_pix, 3))
    geo = np.zeros((n_pix, 3))
    for s, mesh in enumerate(meshes):
        sel = np.nonzero(shape_index == s)[0]
        if sel.size == 0:
            continue
        tri = mesh.faces[prim[sel]]
        b = bary[sel]
        p = mesh.positions.astype(np.float32).astype(np.float64)  # what Mitsuba stores
        nv = mesh.normals.astype(np.float32).astype(np.float64)
        p0, p1, p2 = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
        position[sel] = b[:, :1] * p0 + b[:, 1:2] * p1 + b[:, 2:] * p2
        nrm = b[:, :1] * nv[tri[:, 0]] + b[:, 1:2] * nv[tri[:, 1]] + b[:, 2:] * nv[tri[:, 2]]
        normal[sel] = nrm / np.sqrt(np.einsum("nk,nk->n", nrm, nrm))[:, None]
        g = np.cross(p1 - p0, p2 - p0)
        geo[sel] = g / np.sqrt(np.einsum("nk,nk->n", g, g))[:, None]
    bary[~hit] = 0.0
    distance = np.where(hit, pi.t.numpy().astype(np.float64), np.inf)

    def img(a: np.ndarray) -> np.ndarray:
        return a.reshape(height, width, *a.shape[1:])

    return GBuffer(
        shape_index=img(shape_index),
        prim_index=img(prim.astype(np.int32)),
        barycentric=img(bary),
        position=img(position),
        normal=img(normal),
        geometric_normal=img(geo),
        ray_direction=img(direction),
        distance=img(distance),
    )


def light_visibility(
    mi_scene: mi.Scene, points: np.ndarray, normals: np.ndarray, lights: list[Light], epsilon: float = 1e-4
) -> np.ndarray:
    """(N, L) visibility (0 or 1) of each light from each world-space point.

    The shadow ray starts ``epsilon`` (relative to the scene's size) off the
    surface, on the side of ``normals`` facing the light.
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    bbox = mi_scene.bbox()
    extent = float(dr.norm(bbox.max - bbox.min)) if bbox.valid() else 1.0
    offset = epsilon * max(extent, 1e-6)
    out = np.ones((len(points), len(lights)), dtype=np.float32)
    for i, light in enumerate(lights):
        x, y, z, w = light.position
        if w != 0.0:
            to_light = np.array([x, y, z]) / w - points
            dist = np.linalg.norm(to_light, axis=1, keepdims=True)
            wi = to_light / np.maximum(dist, 1e-30)
            maxt = dist[:, 0] * (1.0 - 1e-4) - offset
        else:
            wi = np.broadcast_to(np.array([x, y, z]) / np.linalg.norm([x, y, z]), points.shape)
            maxt = np.full(len(points), np.inf)
        side = np.sign(np.einsum("nk,nk->n", normals, wi))[:, None]
        origin = points + side * offset * normals
        ray = mi.Ray3f(mi.Point3f(*(mi.Float(c) for c in origin.T)), mi.Vector3f(*(mi.Float(c) for c in wi.T)))
        ray.maxt = mi.Float(np.maximum(maxt, 0.0))
        blocked = mi_scene.ray_test(ray).numpy()
        out[:, i] = np.where(blocked, 0.0, 1.0)
    return out
