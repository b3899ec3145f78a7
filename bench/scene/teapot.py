"""The Utah teapot from Newell's 32 bicubic Bezier patches, every patch turned to face outwards.

The patches (``data/teapot.json``, z up) are turned y up by (x, y, z) -> (x, z, -y),
so the teapot stands on y = 0 with the lid knob at y = 3.15 and the spout towards +x.
"""

from __future__ import annotations

import json
from collections import deque
from functools import cache
from importlib import resources

import numpy as np

from bench.scene.mesh import AREA_EPSILON, degenerate, face_normals, size, split_touching, unit, weld

VOTERS_PER_PART = 32  # faces whose rays vote on a part's outside: every part's faces agree, 32 decide at once


@cache
def control_points() -> np.ndarray:
    """The 32 patches' 4x4 control points (32, 4, 4, 3), already turned y up."""
    text = (resources.files("bench.scene") / "data" / "teapot.json").read_text(encoding="utf-8")
    data = json.loads(text)
    vertices = np.asarray(data["vertices"], dtype=np.float64)
    vertices = np.column_stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]])  # z up -> y up
    control = vertices[np.asarray(data["patches"])].reshape(-1, 4, 4, 3)
    control.setflags(write=False)  # cached and shared
    return control


def _bernstein(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Bernstein polynomials and their derivatives at t, each (len(t), 4)."""
    s = 1.0 - t
    basis = np.stack([s**3, 3 * t * s**2, 3 * t**2 * s, t**3], axis=-1)
    deriv = np.stack([-3 * s**2, 3 * s**2 - 6 * t * s, 6 * t * s - 3 * t**2, 3 * t**2], axis=-1)
    return basis, deriv


def _patch_grids(n: int, flip: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Evaluate every patch on an (n+1)^2 grid: unwelded positions, Su x Sv normals and faces.

    Row index i follows the patch's u (first control index), column j its v.
    A grid triangle (i, j), (i+1, j), (i+1, j+1) winds around Su x Sv; the
    patches in ``flip`` get the opposite winding and negated normals.
    """
    control = control_points()
    count = len(control)
    basis, deriv = _bernstein(np.linspace(0.0, 1.0, n + 1))
    points = np.einsum("ui,vj,pijk->puvk", basis, basis, control)
    normals = np.cross(
        np.einsum("ui,vj,pijk->puvk", deriv, basis, control), np.einsum("ui,vj,pijk->puvk", basis, deriv, control)
    )
    grid = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = grid[:-1, :-1].ravel(), grid[1:, :-1].ravel(), grid[1:, 1:].ravel(), grid[:-1, 1:].ravel()
    local = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    faces = local[None] + ((n + 1) ** 2 * np.arange(count))[:, None, None]  # (patch, 2n^2, 3)
    if flip is not None:
        faces[flip] = faces[flip][..., [0, 2, 1]]
        normals[flip] *= -1.0
    return points.reshape(-1, 3), normals.reshape(-1, 3), faces


def teapot(subdivisions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The welded teapot: positions, outward faces and analytic normals (NaN where singular)."""
    points, normals, grid_faces = _patch_grids(subdivisions, patch_flips())
    grid_faces = grid_faces.reshape(-1, 3)
    positions, faces, _ = weld(points, grid_faces)
    keep = ~degenerate(positions, faces)  # the collapsed rows at the knob top and the bottom centre
    grid_faces, faces = grid_faces[keep], faces[keep]
    positions, faces = split_touching(positions, faces)
    # Analytic normal of a vertex: the mean of the unit normals of the patch
    # points welded into it, leaving out singular points (a patch row collapsed
    # to a point, where Su x Sv vanishes); a vertex with only those gets NaN.
    vertex_of = np.full(len(points), -1)
    vertex_of[grid_faces.ravel()] = faces.ravel()
    lengths = np.linalg.norm(normals, axis=1)
    regular = (vertex_of >= 0) & (lengths > AREA_EPSILON * size(points) ** 2)
    sums = np.zeros_like(positions)
    np.add.at(sums, vertex_of[regular], normals[regular] / lengths[regular, None])
    analytic = np.full_like(positions, np.nan)
    has = np.linalg.norm(sums, axis=1) > 1e-9
    analytic[has] = unit(sums[has])
    return positions, faces, analytic


@cache
def patch_flips() -> np.ndarray:
    """Which teapot patches must have their winding reversed so that all face outwards.

    Found in ``data/teapot.json``: with a grid triangle winding around Su x Sv
    (u = the first control index of a patch) every one of the 32 patches faces
    *inwards* (each face's ray vote says so), and all patches agree with their
    neighbours across every shared edge (none is mirrored).  So all 32 are
    flipped.  We do not hard-code that: on a coarse tessellation the patches
    are oriented consistently with their welded neighbours (breadth-first over
    shared edges), then each connected part (body with rim and bottom, lid,
    handle, spout) is turned outwards by a visibility vote: a ray from a face
    along its outward normal leaves the teapot more often than one along the
    inward normal (``VOTERS_PER_PART`` faces spread over the part vote, each
    against every face of the teapot).
    """
    n = 4
    points, _, grid_faces = _patch_grids(n)
    count = len(grid_faces)
    positions, faces, _ = weld(points, grid_faces.reshape(-1, 3))
    patch = np.repeat(np.arange(count), grid_faces.shape[1])
    keep = ~degenerate(positions, faces)
    faces, patch = faces[keep], patch[keep]

    # Relative orientation of neighbouring patches from their shared edges: an
    # edge traversed in opposite directions means the two agree.
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(patch, 3)
    forward = edges[:, 0] < edges[:, 1]
    key = np.where(forward, edges[:, 0], edges[:, 1]) * len(positions) + np.where(forward, edges[:, 1], edges[:, 0])
    order = np.argsort(key, kind="stable")
    key, owner, forward = key[order], owner[order], forward[order]
    pair = (key[1:] == key[:-1]) & (owner[1:] != owner[:-1])
    relations: dict[int, list[tuple[int, bool]]] = {p: [] for p in range(count)}
    for p, q, same in zip(owner[:-1][pair], owner[1:][pair], (forward[1:] == forward[:-1])[pair]):
        relations[int(p)].append((int(q), bool(same)))
        relations[int(q)].append((int(p), bool(same)))

    flip = np.zeros(count, dtype=bool)
    part = np.full(count, -1)
    for start in range(count):
        if part[start] >= 0:
            continue
        part[start] = start
        queue = deque([start])
        while queue:
            p = queue.popleft()
            for q, same in relations[p]:
                want = flip[p] ^ same  # same direction across the edge: opposite orientation
                if part[q] < 0:
                    part[q], flip[q] = start, want
                    queue.append(q)
                elif flip[q] != want:
                    raise RuntimeError(f"teapot patches {p} and {q} cannot be oriented consistently")

    faces = np.where(flip[patch, None], faces[:, [0, 2, 1]], faces)
    for root in np.unique(part):
        members = part == root
        voters = np.flatnonzero(members[patch])
        voters = voters[:: max(1, len(voters) // VOTERS_PER_PART)]  # evenly spread over the part's faces
        if _escape_votes(positions, faces, voters).sum() < 0:
            flip[members] ^= True
    return flip


def _escape_votes(positions: np.ndarray, faces: np.ndarray, voters: np.ndarray) -> np.ndarray:
    """Per face of ``voters`` (indices into ``faces``) +1 if a ray along its normal escapes the mesh and one
    against it does not, -1 vice versa, else 0."""
    triangles = positions[faces]
    centroids = triangles[voters].mean(axis=1)
    normals = face_normals(positions, faces[voters])
    offset = 1e-6 * size(positions)
    escapes = []
    for sign in (1.0, -1.0):
        dirs = sign * normals
        hits = [_any_hit(centroids[s] + offset * dirs[s], dirs[s], triangles) for s in _chunks(len(voters), 128)]
        escapes.append(~np.concatenate(hits))
    return escapes[0].astype(int) - escapes[1].astype(int)


def _any_hit(origins: np.ndarray, dirs: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Whether each ray (origin, direction) hits any of the triangles (Moeller-Trumbore, vectorised)."""
    v0, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    p = np.cross(dirs[:, None, :], e2[None, :, :])
    det = np.einsum("rtk,tk->rt", p, e1)
    usable = np.abs(det) > 1e-15
    inv = 1.0 / np.where(usable, det, 1.0)
    s = origins[:, None, :] - v0[None, :, :]
    u = np.einsum("rtk,rtk->rt", s, p) * inv
    q = np.cross(s, e1[None, :, :])
    v = np.einsum("rtk,rk->rt", q, dirs) * inv
    t = np.einsum("rtk,tk->rt", q, e2) * inv
    return (usable & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 0.0)).any(axis=1)


def _chunks(n: int, size: int) -> list[slice]:
    return [slice(i, min(i + size, n)) for i in range(0, n, size)]
