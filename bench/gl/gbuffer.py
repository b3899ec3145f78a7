"""The G-buffer: what each pixel centre sees, from Mitsuba primary rays, as the GL side shades it.

The GL side shades the G-buffer's hit points (``bench.gl.shading``); the
physical side renders the same meshes through the same pixel centres.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from bench.scene.geometry import TriangleMesh
from bench.scene.mitsuba import geometry_scene, pixel_rays, scene_meshes
from bench.scene.model import Light, Scene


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


def emitter_pixels(scene: Scene, gb: GBuffer) -> np.ndarray:
    """(H, W) bool: the pixels whose visible surface emits light (GL's emission of the material on the side seen).

    Their colour is the emitter's own (GL's clamped emission, the physical
    radiance), not light it receives: the comparison reports them apart.
    """
    emits = np.array([max(s.material.emission[:3]) > 0 for s in scene.shapes] + [False])
    back = np.array([max((s.back_material or s.material).emission[:3]) > 0 for s in scene.shapes] + [False])
    if not scene.light_model.two_side:
        back = emits
    index = np.where(gb.hit, gb.shape_index, -1)  # -1: the appended False
    return np.where(gb.front_facing, emits[index], back[index]) & gb.hit


def render_gbuffer(scene: Scene, meshes: list[TriangleMesh] | None = None) -> GBuffer:
    """Trace one primary ray per pixel centre and record what it hits.

    Mitsuba interpolates the hit (float32, as it stores the meshes): the
    position and shading normal from the barycentrics, the geometric normal
    from the triangle's CCW edges; for a mesh without texture coordinates
    ``si.uv`` holds the barycentrics (b1, b2).
    """
    meshes = scene_meshes(scene) if meshes is None else meshes
    mi_scene, ids = geometry_scene(meshes)
    width, height = scene.camera.resolution
    ray = pixel_rays(scene)
    si = mi_scene.ray_intersect(ray)
    hit_id = dr.reinterpret_array(mi.UInt32, si.shape)
    fields = (si.t, si.prim_index, si.uv, si.p, si.n, si.sh_frame.n, ray.d, hit_id)
    dr.eval(*fields)

    def columns(v) -> np.ndarray:
        return np.stack([np.asarray(c.numpy(), dtype=np.float64) for c in v], axis=-1)

    shape_of_id = np.full(max(ids) + 1, -1, dtype=np.int32)
    shape_of_id[ids] = np.arange(len(ids), dtype=np.int32)
    raw_id = hit_id.numpy().astype(np.int64)
    shape_index = np.where(raw_id < len(shape_of_id), shape_of_id[np.minimum(raw_id, len(shape_of_id) - 1)], -1)
    t = si.t.numpy().astype(np.float64)
    hit = np.isfinite(t) & (shape_index >= 0)
    b12 = np.where(hit[:, None], columns(si.uv), 0.0)
    bary = np.concatenate([np.where(hit, 1.0 - b12.sum(axis=1), 0.0)[:, None], b12], axis=1)

    def img(a: np.ndarray) -> np.ndarray:
        return a.reshape(height, width, *a.shape[1:])

    def surface(v) -> np.ndarray:
        return img(np.where(hit[:, None], columns(v), 0.0))

    return GBuffer(
        shape_index=img(np.where(hit, shape_index, -1).astype(np.int32)),
        prim_index=img(np.where(hit, si.prim_index.numpy(), 0).astype(np.int32)),
        barycentric=img(bary),
        position=surface(si.p),
        normal=surface(si.sh_frame.n),
        geometric_normal=surface(si.n),
        ray_direction=img(columns(ray.d)),
        distance=img(np.where(hit, t, np.inf)),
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
    if not len(points):  # no rays to trace (Dr.Jit cannot launch over zero lanes)
        return np.ones((0, len(lights)), dtype=np.float32)
    bbox = mi_scene.bbox()
    extent = float(dr.norm(bbox.max - bbox.min)) if bbox.valid() else 1.0
    offset = epsilon * max(extent, 1e-6)
    out = np.ones((len(points), len(lights)), dtype=np.float32)
    for i, light in enumerate(lights):
        wi, dist = light.towards(points)
        maxt = np.where(np.isfinite(dist), dist * (1.0 - 1e-4) - offset, np.inf)
        side = np.sign(np.einsum("nk,nk->n", normals, wi))[:, None]
        origin = points + side * offset * normals
        ray = mi.Ray3f(mi.Point3f(*(mi.Float(c) for c in origin.T)), mi.Vector3f(*(mi.Float(c) for c in wi.T)))
        ray.maxt = mi.Float(np.maximum(maxt, 0.0))
        blocked = mi_scene.ray_test(ray).numpy()
        out[:, i] = np.where(blocked, 0.0, 1.0)
    return out


# float32 intersection error: what another CPU may see at the same pixel centre
FLOAT32_EPS = 2.0**-24
INTERSECTION_ROUNDINGS = 8  # roundings in a float32 ray-triangle test and in the camera ray it starts from


def rounding_variants(gb: GBuffer, meshes: list[TriangleMesh]) -> tuple[list[GBuffer], np.ndarray]:
    """G-buffers with every hit moved by the float32 intersection error bound, and the pixels it may move off.

    A float32 ray-triangle test (and the float32 camera ray before it) rounds
    about ``INTERSECTION_ROUNDINGS`` times on quantities of the size of the ray
    distance t, so the hit may land off the exact one by ds = k eps t / cos_g
    along the surface (cos_g: the cosine between the ray and the geometric
    normal; grazing hits move furthest).  In barycentric terms that is
    db_j = ds / h_j, h_j the triangle's height over the edge opposite vertex j.
    Other instruction sets (AVX2, AVX-512) round differently within that bound.

    Returns four G-buffers, each with the barycentrics moved by +-db along one
    of two edges (position and shading normal re-interpolated from the mesh,
    as Mitsuba does), and an (H, W) mask of the pixels where a moved hit leaves
    its triangle next to another shape or the background: there the hit may
    land on something else altogether.
    """
    hit = gb.hit
    b = gb.barycentric[hit]
    shape, prim = gb.shape_index[hit], gb.prim_index[hit]
    cos_g = np.abs(np.einsum("nk,nk->n", gb.geometric_normal[hit], gb.ray_direction[hit]))
    ds = INTERSECTION_ROUNDINGS * FLOAT32_EPS * gb.distance[hit] / np.maximum(cos_g, 1e-3)
    corners = np.empty((len(b), 3, 3))
    corner_normals = np.empty((len(b), 3, 3))
    for s, mesh in enumerate(meshes):
        sel = shape == s
        tri = mesh.faces[prim[sel]]
        corners[sel], corner_normals[sel] = mesh.positions[tri], mesh.normals[tri]
    edges = [corners[:, 2] - corners[:, 1], corners[:, 0] - corners[:, 2], corners[:, 1] - corners[:, 0]]
    double_area = np.linalg.norm(np.cross(edges[2], -edges[1]), axis=1)
    height = [double_area / np.maximum(np.linalg.norm(e, axis=1), 1e-30) for e in edges]
    db = [ds / np.maximum(h, 1e-30) for h in height]

    variants, leaves = [], np.zeros(len(b), dtype=bool)
    for j in (1, 2):
        for sign in (1.0, -1.0):
            moved = b.copy()
            moved[:, j] += sign * db[j]
            moved[:, 0] -= sign * db[j]
            leaves |= (moved < 0.0).any(axis=1) | (moved > 1.0).any(axis=1)
            position, normal = gb.position.copy(), gb.normal.copy()
            position[hit] = np.einsum("nj,njk->nk", moved, corners)
            n = np.einsum("nj,njk->nk", moved, corner_normals)
            normal[hit] = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
            bary = gb.barycentric.copy()
            bary[hit] = moved
            variants.append(dataclasses.replace(gb, barycentric=bary, position=position, normal=normal))
    # a pixel at a coverage edge: a 4-neighbour sees another shape or the background
    padded = np.pad(gb.shape_index, 1, mode="edge")
    centre = padded[1:-1, 1:-1]
    edge = (padded[:-2, 1:-1] != centre) | (padded[2:, 1:-1] != centre)
    edge |= (padded[1:-1, :-2] != centre) | (padded[1:-1, 2:] != centre)
    off = np.zeros(hit.shape, dtype=bool)
    off[hit] = leaves
    return variants, off & edge
