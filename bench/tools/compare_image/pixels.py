"""The pixels ``run-bench compare-image`` compares: where any rasteriser draws what the camera rays see.

Another renderer samples each pixel at its centre too, but a rasteriser snaps
the vertices to its sub-pixel grid (1/256 pixel: the 8 bits Direct3D 10 and
most OpenGL implementations use) and has its own edge rules.  A snapped
vertex moves by at most sqrt(2)/512 = 0.0028 pixel, so an edge, and the
point at which a triangle's attributes are interpolated, move by at most
that.  ``SUBPIXEL`` = 1/128 pixel bounds it with a margin of 2.8.

A pixel is compared (``compared_pixels``) when

* the rays through it and its eight neighbours hit the same shape (a
  silhouette against another shape or the background lies a pixel away), and
* no *discontinuity edge* passes within ``SUBPIXEL`` of its centre: an edge of
  the triangle it hits, or of a triangle a neighbour hits, across which the
  image may jump: a mesh boundary, a crease or seam where the vertices'
  position or normal differ on the two sides, an edge shared by more than two
  triangles, or a fold, where one side faces the camera and the other does not
  (a silhouette in front of the same shape).  Across any other edge the two
  triangles interpolate the same vertex attributes, so the image is continuous
  there and the tolerance's gradient term covers a moved sample point.

With ``--precision highp`` or ``mediump`` the rasteriser may have as few
sub-pixel bits as GL ES 3.0 allows (4: a vertex moves by up to 1/32 pixel
per axis, sqrt(2)/32 = 0.044 pixel), and the margin is ``SNAPPED_EDGE``.
"""

from __future__ import annotations

import math

import numpy as np

from bench.gl import GBuffer
from bench.opengl.pixel_check import SNAP_SHIFT, same_shape_neighbourhood
from bench.scene import Scene
from bench.scene.camera import eye_from_world, transform_points
from bench.scene.geometry import TriangleMesh

SUBPIXEL = 1.0 / 128.0  # pixels: a rasteriser's vertex snapping (at most 0.0028 pixel) with a margin
SNAPPED_EDGE = math.sqrt(2.0) * SNAP_SHIFT  # pixels: how far an edge moves on a 1/16-pixel grid (highp, mediump)

__all__ = [
    "SNAPPED_EDGE",
    "SUBPIXEL",
    "compared_pixels",
    "discontinuity_edges",
    "near_discontinuity",
    "same_shape_neighbourhood",
]


def discontinuity_edges(mesh: TriangleMesh, eye: np.ndarray) -> np.ndarray:
    """(F, 3) bool: whether edge j of each triangle (the one opposite its vertex j) is a discontinuity edge.

    Vertices are identified by their position and normal (so a seam whose two
    sides carry the same attributes is continuous); an edge is continuous when
    exactly two triangles share it and both face the camera ``eye`` the same way.
    """
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if not len(faces):
        return np.zeros((0, 3), dtype=bool)
    attributes = np.concatenate([mesh.positions, mesh.normals], axis=1).astype(np.float64)
    _, vertex = np.unique(attributes, axis=0, return_inverse=True)
    vertex = vertex.reshape(-1)
    corners = mesh.positions[faces].astype(np.float64)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    facing = np.einsum("fk,fk->f", normal, corners.mean(axis=1) - eye) < 0.0
    ids = vertex[faces]
    a = np.stack([ids[:, 1], ids[:, 2], ids[:, 0]], axis=1).reshape(-1)  # edge j joins vertices j+1 and j+2
    b = np.stack([ids[:, 2], ids[:, 0], ids[:, 1]], axis=1).reshape(-1)
    key = np.minimum(a, b) * (int(vertex.max()) + 1) + np.maximum(a, b)
    _, edge, count = np.unique(key, return_inverse=True, return_counts=True)
    order = np.argsort(edge, kind="stable")  # an edge's two occurrences lie side by side
    run = edge[order]
    i = np.nonzero((run[:-1] == run[1:]) & (count[run[:-1]] == 2))[0]
    partner = np.full(len(edge), -1)
    partner[order[i]], partner[order[i + 1]] = order[i + 1], order[i]
    shared = partner >= 0
    face_of = np.repeat(np.arange(len(faces)), 3)
    continuous = shared.copy()
    continuous[shared] = facing[face_of[shared]] == facing[face_of[partner[shared]]]
    return ~continuous.reshape(-1, 3)


def _screen_lines(scene: Scene, meshes: list[TriangleMesh], gb: GBuffer) -> np.ndarray:
    """(H, W, 3, 3): per pixel, its triangle's three edges as screen lines a x + b y + c = 0 with a^2 + b^2 = 1
    (pixel units, x right and y down from the top-left corner); (0, 0, inf) for a continuous edge or no hit."""
    camera = scene.camera
    width, height = camera.resolution
    view = eye_from_world(camera)
    eye = np.asarray(camera.eye, dtype=np.float64)
    ty = math.tan(math.radians(camera.fov) / 2.0)
    tx = ty * width / height
    lines = np.zeros((height, width, 3, 3))
    lines[..., 2] = np.inf
    hit = gb.hit
    shape, prim = gb.shape_index[hit], gb.prim_index[hit]
    corners = np.empty((len(shape), 3, 3))
    broken = np.zeros((len(shape), 3), dtype=bool)
    for s, mesh in enumerate(meshes):
        sel = shape == s
        if sel.any():
            corners[sel] = mesh.positions[mesh.faces[prim[sel]]]
            broken[sel] = discontinuity_edges(mesh, eye)[prim[sel]]
    corners = transform_points(view, corners)  # eye space: the camera looks down -z
    depth = transform_points(view, gb.position[hit])[:, 2]  # < 0, the hit in front of the eye

    def project(p: np.ndarray) -> np.ndarray:
        w = -p[:, 2]
        return np.stack([width / 2.0 * (1.0 + p[:, 0] / (w * tx)), height / 2.0 * (1.0 - p[:, 1] / (w * ty))], axis=1)

    out = np.zeros((len(shape), 3, 3))
    for j in range(3):
        start, direction = corners[:, (j + 1) % 3], corners[:, (j + 2) % 3] - corners[:, (j + 1) % 3]
        # two points of the edge's line in front of the eye, at the hit's depth and twice it (a line parallel to the
        # image plane: its own end points); the projection of a line is the line through their projections
        level = np.abs(direction[:, 2]) <= 1e-12 * np.linalg.norm(direction, axis=1)
        dz = np.where(level, 1.0, direction[:, 2])
        s1 = np.where(level, 0.0, (depth - start[:, 2]) / dz)
        s2 = np.where(level, 1.0, (2.0 * depth - start[:, 2]) / dz)
        p1, p2 = project(start + s1[:, None] * direction), project(start + s2[:, None] * direction)
        along = p2 - p1
        length = np.linalg.norm(along, axis=1)
        behind = level & (start[:, 2] >= 0.0)  # a line parallel to the image plane behind the eye is never seen
        n = np.stack([-along[:, 1], along[:, 0]], axis=1) / np.maximum(length, 1e-300)[:, None]
        c = -np.einsum("nk,nk->n", n, p1)
        c = np.where(length > 1e-9, c, 0.0)  # an edge seen end-on (its line through the eye) passes through the pixel
        keep = broken[:, j] & ~behind
        out[:, j, 0], out[:, j, 1] = np.where(keep, n[:, 0], 0.0), np.where(keep, n[:, 1], 0.0)
        out[:, j, 2] = np.where(keep, c, np.inf)
    lines[hit] = np.nan_to_num(out, nan=0.0, posinf=np.inf)
    return lines


def near_discontinuity(scene: Scene, meshes: list[TriangleMesh], gb: GBuffer, margin: float = SUBPIXEL) -> np.ndarray:
    """(H, W) bool: a discontinuity edge of the pixel's triangle or a neighbour's passes within ``margin`` pixel."""
    lines = _screen_lines(scene, meshes, gb)
    height, width = gb.hit.shape
    padded = np.pad(lines, ((1, 1), (1, 1), (0, 0), (0, 0)))
    padded[0, :, :, 2] = padded[-1, :, :, 2] = padded[:, 0, :, 2] = padded[:, -1, :, 2] = np.inf
    x = (np.arange(width) + 0.5)[None, :, None]
    y = (np.arange(height) + 0.5)[:, None, None]
    near = np.zeros((height, width), dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            ln = padded[1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width]
            near |= (np.abs(ln[..., 0] * x + ln[..., 1] * y + ln[..., 2]) < margin).any(axis=-1)
    return near


def compared_pixels(scene: Scene, meshes: list[TriangleMesh], gb: GBuffer, margin: float = SUBPIXEL) -> np.ndarray:
    """(H, W) bool: the pixels compared (module docstring), clear of discontinuities by ``margin`` pixel."""
    return same_shape_neighbourhood(gb.shape_index) & ~near_discontinuity(scene, meshes, gb, margin)
