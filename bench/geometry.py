"""Tessellation of scene shapes into triangle meshes shared by the GL and the Mitsuba side.

Every shape becomes a `TriangleMesh` in world space: positions, unit normals and
counter-clockwise (seen from outside) triangles.  The canonical shapes are built
first (see `bench.scene.Shape`), then moved by `to_world_matrix`:

* ``sphere``: gluSphere(radius, slices, stacks) with its pole axis turned from
  GLU's z onto our y, i.e. GLU's (x, y, z) becomes (x, z, -y) (a rotation, so the
  winding is kept).  Stack 0 is the north pole at +y; like gluSphere the first
  and last stacks are triangle fans around the poles and the others are quads,
  so no triangle is degenerate.  Each ring has exactly ``slices`` vertices (no
  duplicated seam column), so smooth normals need no welding.
* ``rectangle``: [-1, 1]^2 in the xy plane facing +z, two triangles.
* ``cube``: [-1, 1]^3, 4 vertices per side (24), 12 triangles.
* ``teapot``: Newell's 32 bicubic Bezier patches (``data/teapot.json``, z up)
  turned y up by (x, y, z) -> (x, z, -y), so it stands on y = 0 with the lid
  knob at y = 3.15 and the spout towards +x.
* ``mesh``: an OBJ or PLY file read with Mitsuba's own loaders.

Normal modes (``Shape.normal_mode``): 'face' gives flat normals (a vertex is
shared only by triangles with the same face normal, e.g. the two halves of a
cube side); 'vertex' and 'area' weld the vertices by position first (so seams,
poles and the splits of OBJ loaders stay smooth) and average the adjacent face
normals, unit or area weighted; 'analytic' is the exact surface normal (sphere:
p/|p|, teapot: the cross product of the Bezier partial derivatives); 'file'
keeps a mesh file's own normals.
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from bench.scene import SceneError, Shape

WELD_TOLERANCE = 1e-6  # vertices closer than this times the mesh size are the same vertex
_AREA_EPSILON = 1e-12  # triangles with |cross| below this times size^2 are degenerate
_MITSUBA_VARIANT = "llvm_ad_rgb"  # chosen only if no variant is active yet


@dataclass(frozen=True)
class TriangleMesh:
    """An indexed triangle mesh; the arrays are converted and made read-only.

    ``positions``: (V, 3) float64, world space.  ``normals``: (V, 3) float64,
    unit length, world space.  ``faces``: (F, 3) int32, counter-clockwise seen
    from the front (outside), i.e. (p1 - p0) x (p2 - p0) points outwards.
    """

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        for name, dtype in (("positions", np.float64), ("normals", np.float64), ("faces", np.int32)):
            array = np.array(getattr(self, name), dtype=dtype).reshape(-1, 3)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if self.normals.shape != self.positions.shape:
            raise ValueError(f"normals {self.normals.shape} do not match positions {self.positions.shape}")
        if self.faces.size and (self.faces.min() < 0 or self.faces.max() >= len(self.positions)):
            raise ValueError("faces index vertices that do not exist")


# --------------------------------------------------------------------------- normals and transforms


def face_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit face normals (F, 3): normalised (p1 - p0) x (p2 - p0).

    This is the OpenGL convention: counter-clockwise triangles face the viewer.
    (The lecture notes write (p2 - p0) x (p1 - p0), which is the same vector
    negated: the normal of a clockwise front face.)  Degenerate (zero-area)
    triangles get the zero vector rather than NaN.
    """
    return _unit(_cross_products(positions, faces))


def vertex_normals(positions: np.ndarray, faces: np.ndarray, weighting: str = "uniform") -> np.ndarray:
    """Per-vertex normals (V, 3): the normalised sum of the adjacent face normals.

    ``weighting='uniform'`` sums unit face normals (the classic average),
    ``'area'`` sums the unnormalised cross products, i.e. weights each face by
    its area.  The mesh is used as given: weld it first if shared positions
    should share a normal.  A vertex whose sum vanishes (opposite faces) takes
    the normal of one adjacent face; a vertex no face uses gets the zero vector.
    """
    if weighting not in ("uniform", "area"):
        raise ValueError(f"weighting must be 'uniform' or 'area', got {weighting!r}")
    positions = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    crosses = _cross_products(positions, faces)
    units = _unit(crosses)
    weights = units if weighting == "uniform" else crosses
    sums = np.zeros_like(positions)
    for corner in range(3):
        np.add.at(sums, faces[:, corner], weights)
    lengths = np.linalg.norm(sums, axis=1)
    scale = max(float(np.abs(weights).max(initial=0.0)), np.finfo(float).tiny)
    vanished = lengths <= 1e-12 * scale
    if vanished.any():
        fallback = np.zeros_like(positions)
        for corner in range(3):
            fallback[faces[:, corner]] = units  # any adjacent face will do
        sums[vanished] = fallback[vanished]
    return _unit(sums)


def to_world_matrix(shape: Shape) -> np.ndarray:
    """The 4x4 object-to-world matrix T @ R @ S of a shape.

    S scales by ``shape.scale``, R rotates by ``shape.rotate`` = (axis x, y, z,
    angle in degrees) counter-clockwise looking down the axis (right-handed,
    as glRotate), T translates by ``shape.translate``.
    """
    scale = np.diag([*shape.scale, 1.0])
    rotation = np.eye(4)
    *axis, degrees = shape.rotate
    if degrees != 0.0:
        k = np.asarray(axis, dtype=np.float64) / math.hypot(*axis)
        c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
        k_cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        rotation[:3, :3] = c * np.eye(3) + s * k_cross + (1.0 - c) * np.outer(k, k)
    translation = np.eye(4)
    translation[:3, 3] = shape.translate
    return translation @ rotation @ scale


def transform_mesh(mesh: TriangleMesh, matrix: np.ndarray) -> TriangleMesh:
    """Apply an affine 4x4 matrix: positions by it, normals by its inverse transpose.

    A mirroring matrix (negative determinant) turns counter-clockwise triangles
    clockwise, so the winding is flipped back to keep them facing outwards.
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    linear, offset = matrix[:3, :3], matrix[:3, 3]
    det = float(np.linalg.det(linear))
    if not math.isfinite(det) or det == 0.0:
        raise ValueError("the transform is singular")
    positions = mesh.positions @ linear.T + offset
    normals = _unit(mesh.normals @ np.linalg.inv(linear))  # (L^-T n^T)^T = n L^-1
    faces = mesh.faces[:, [0, 2, 1]] if det < 0.0 else mesh.faces
    return TriangleMesh(positions, normals, faces)


# --------------------------------------------------------------------------- tessellation


def tessellate(shape: Shape, base_dir: Path | None = None) -> TriangleMesh:
    """Triangulate a shape with its normals (``shape.normal_mode``), in world space.

    ``base_dir`` is the folder mesh filenames are relative to (the scene file's
    folder); without it they are relative to the working directory.  Raises
    SceneError for mesh files that are missing, of an unknown type, unreadable
    or lack the normals that 'file' asks for.
    """
    mode = shape.normal_mode
    given = None  # per-vertex normals the shape brings along: analytic ones or the file's
    welded = True  # whether coincident positions already share one vertex
    if shape.type == "sphere":
        positions, faces = _sphere(shape.radius, shape.slices, shape.stacks)
        given = positions / shape.radius
    elif shape.type == "rectangle":
        positions, faces = _rectangle()
    elif shape.type == "cube":
        positions, faces = _cube()
        welded = False
    elif shape.type == "teapot":
        positions, faces, given = _teapot(shape.subdivisions)
    elif shape.type == "mesh":
        positions, faces, given = _mesh_file(shape, base_dir, need_normals=mode == "file")
        welded = False
    else:  # Shape validates its type; this guards against a new type without a tessellator
        raise SceneError(f"type: no tessellation for {shape.type!r}")
    mesh = _canonical_mesh(positions, faces, mode, welded, given if mode in ("analytic", "file") else None)
    return transform_mesh(mesh, to_world_matrix(shape))


def _canonical_mesh(
    positions: np.ndarray, faces: np.ndarray, mode: str, welded: bool, given: np.ndarray | None
) -> TriangleMesh:
    """The mesh with the normals of ``mode``, without degenerate triangles or unused vertices.

    ``given`` holds the per-vertex normals of the modes 'analytic' and 'file';
    where they are missing (NaN, e.g. at a singular point of a Bezier patch)
    or zero, the vertex normal is used instead.
    """
    if mode in ("vertex", "area") and not welded:
        positions, faces, _ = _weld(positions, faces)
    faces = faces[~_degenerate(positions, faces)]
    if not len(faces):
        raise SceneError("the shape has no triangles of non-zero area")
    if mode in ("analytic", "file"):
        if given is None:
            raise SceneError(f"normals: '{mode}' normals are not available for this shape")
        positions, faces, normals = _compact(positions, faces, given)
        normals = _unit(np.nan_to_num(normals, nan=0.0, posinf=0.0, neginf=0.0))
        missing = np.linalg.norm(normals, axis=1) < 0.5
        if missing.any():
            normals[missing] = vertex_normals(positions, faces)[missing]
    elif mode == "face":
        positions, faces = _compact(positions, faces)
        positions, normals, faces = _flat(positions, faces)
    else:
        positions, faces = _compact(positions, faces)
        normals = vertex_normals(positions, faces, "uniform" if mode == "vertex" else "area")
    if not (np.isfinite(normals).all() and np.allclose(np.linalg.norm(normals, axis=1), 1.0)):
        raise SceneError(f"normals: '{mode}' left zero or invalid normals")
    return TriangleMesh(positions, normals, faces)


def _sphere(radius: float, slices: int, stacks: int) -> tuple[np.ndarray, np.ndarray]:
    """gluSphere's vertices and triangles, pole axis along y: north pole, rings, south pole."""
    rho = np.pi * np.arange(1, stacks) / stacks  # ring polar angles, poles excluded
    theta = 2.0 * np.pi * np.arange(slices) / slices
    sin_rho, cos_rho = np.sin(rho)[:, None], np.cos(rho)[:, None]
    # GLU: (sin rho sin theta, sin rho cos theta, cos rho); ours: (x, z, -y) of that.
    x, z = sin_rho * np.sin(theta), -sin_rho * np.cos(theta)
    rings = np.stack([x, np.broadcast_to(cos_rho, x.shape), z], axis=-1).reshape(-1, 3)
    positions = radius * np.vstack([[0.0, 1.0, 0.0], rings, [0.0, -1.0, 0.0]])
    south = len(positions) - 1
    j = np.arange(slices)
    j1 = (j + 1) % slices

    def ring(i: int | np.ndarray, col: np.ndarray) -> np.ndarray:
        return 1 + np.asarray(i)[..., None] * slices + col  # ring i = 0 .. stacks-2

    top = np.column_stack([np.zeros(slices, int), ring(0, j1), ring(0, j)])
    bottom = np.column_stack([np.full(slices, south), ring(stacks - 2, j), ring(stacks - 2, j1)])
    upper = np.arange(stacks - 2)  # quads between ring i and ring i + 1
    a, b = ring(upper, j).ravel(), ring(upper, j1).ravel()
    c, d = ring(upper + 1, j1).ravel(), ring(upper + 1, j).ravel()
    quads = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return positions, np.vstack([top, quads, bottom]).astype(np.int64)


def _rectangle() -> tuple[np.ndarray, np.ndarray]:
    """[-1, 1]^2 at z = 0, counter-clockwise seen from +z."""
    positions = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    return positions, np.array([[0, 1, 2], [0, 2, 3]])


def _cube() -> tuple[np.ndarray, np.ndarray]:
    """[-1, 1]^3 with 4 vertices per side, each side two triangles counter-clockwise from outside."""
    eye = np.eye(3)
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    positions, faces = [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            u, v = eye[(axis + 1) % 3], eye[(axis + 2) % 3]  # u x v = +axis
            if sign < 0.0:
                u, v = v, u
            base = 4 * len(positions)
            positions.append(sign * eye[axis] + corners[:, :1] * u + corners[:, 1:] * v)
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return np.vstack(positions), np.array(faces)


# --------------------------------------------------------------------------- teapot


@cache
def _teapot_control_points() -> np.ndarray:
    """The 32 patches' 4x4 control points (32, 4, 4, 3), already turned y up."""
    text = (resources.files("bench") / "data" / "teapot.json").read_text(encoding="utf-8")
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
    control = _teapot_control_points()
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


def _teapot(subdivisions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The welded teapot: positions, outward faces and analytic normals (NaN where singular)."""
    points, normals, grid_faces = _patch_grids(subdivisions, _teapot_patch_flips())
    grid_faces = grid_faces.reshape(-1, 3)
    positions, faces, _ = _weld(points, grid_faces)
    keep = ~_degenerate(positions, faces)  # the collapsed rows at the knob top and the bottom centre
    grid_faces, faces = grid_faces[keep], faces[keep]
    positions, faces = _split_touching(positions, faces)
    # Analytic normal of a vertex: the mean of the unit normals of the patch
    # points welded into it, leaving out singular points (a patch row collapsed
    # to a point, where Su x Sv vanishes); a vertex with only those gets NaN.
    vertex_of = np.full(len(points), -1)
    vertex_of[grid_faces.ravel()] = faces.ravel()
    lengths = np.linalg.norm(normals, axis=1)
    regular = (vertex_of >= 0) & (lengths > _AREA_EPSILON * _size(points) ** 2)
    sums = np.zeros_like(positions)
    np.add.at(sums, vertex_of[regular], normals[regular] / lengths[regular, None])
    analytic = np.full_like(positions, np.nan)
    has = np.linalg.norm(sums, axis=1) > 1e-9
    analytic[has] = _unit(sums[has])
    return positions, faces, analytic


@cache
def _teapot_patch_flips() -> np.ndarray:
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
    inward normal.
    """
    n = 4
    points, _, grid_faces = _patch_grids(n)
    count = len(grid_faces)
    positions, faces, _ = _weld(points, grid_faces.reshape(-1, 3))
    patch = np.repeat(np.arange(count), grid_faces.shape[1])
    keep = ~_degenerate(positions, faces)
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
    outward = _escape_votes(positions, faces)
    for root in np.unique(part):
        members = part == root
        if outward[members[patch]].sum() < 0:
            flip[members] ^= True
    return flip


def _escape_votes(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per face +1 if a ray along its normal escapes the mesh and one against it does not, -1 vice versa, else 0."""
    triangles = positions[faces]
    centroids = triangles.mean(axis=1)
    normals = face_normals(positions, faces)
    offset = 1e-6 * _size(positions)
    escapes = []
    for sign in (1.0, -1.0):
        dirs = sign * normals
        hits = [_any_hit(centroids[s] + offset * dirs[s], dirs[s], triangles) for s in _chunks(len(faces), 128)]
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


# --------------------------------------------------------------------------- mesh files


def _mesh_file(shape: Shape, base_dir: Path | None, need_normals: bool) -> tuple[np.ndarray, np.ndarray, Any]:
    """Load an OBJ/PLY file with Mitsuba: positions, faces and the file's normals (or None)."""
    path = Path(shape.filename).expanduser()
    if not path.is_absolute():
        path = Path(base_dir if base_dir is not None else Path.cwd()) / path
    kind = path.suffix.lower().lstrip(".")
    if kind not in ("obj", "ply"):
        raise SceneError(f"filename: {path}: unknown mesh file type {path.suffix!r} (expected .obj or .ply)")
    if not path.is_file():
        raise SceneError(f"filename: mesh file {path} not found")
    has_normals = _file_has_normals(path, kind)
    if need_normals and not has_normals:
        raise SceneError(f"normals: 'file' but mesh file {path} has no vertex normals")
    mi = _mitsuba()
    try:
        params = mi.traverse(mi.load_dict({"type": kind, "filename": str(path)}))
        positions = np.array(params["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        faces = np.array(params["faces"], dtype=np.int64).reshape(-1, 3)
        # Mitsuba computes vertex normals when the file has none: use them only if the file had its own.
        normals = None
        if has_normals and "vertex_normals" in params:
            normals = np.array(params["vertex_normals"], dtype=np.float64).reshape(-1, 3)
    except Exception as exc:  # Mitsuba raises RuntimeError with a multi-part message
        detail = " ".join(str(exc).split())
        raise SceneError(f"filename: cannot load mesh file {path}: {detail}") from None
    if not len(faces):
        raise SceneError(f"filename: mesh file {path} has no triangles")
    if need_normals and (normals is None or len(normals) != len(positions)):
        raise SceneError(f"normals: 'file' but Mitsuba read no vertex normals from {path}")
    return positions, faces, normals


def _file_has_normals(path: Path, kind: str) -> bool:
    """Whether an OBJ has 'vn' lines / a PLY header declares nx ny nz vertex properties."""
    try:
        if kind == "obj":
            with path.open("rb") as f:
                return any(line.split()[:1] == [b"vn"] for line in f)
        with path.open("rb") as f:
            header = []
            for line in f:
                header.append(line.strip())
                if line.strip() == b"end_header" or len(header) > 1000:
                    break
    except OSError as exc:
        raise SceneError(f"filename: cannot read mesh file {path}: {exc.strerror}") from None
    return any(line.split()[-1:] == [b"nx"] and line.startswith(b"property") for line in header)


def _mitsuba() -> Any:
    """Import Mitsuba, selecting a variant only when none is active yet."""
    import mitsuba as mi

    if mi.variant() is None:
        try:
            mi.set_variant(_MITSUBA_VARIANT)
        except Exception:  # no LLVM on this machine
            mi.set_variant("scalar_rgb")
    return mi


# --------------------------------------------------------------------------- mesh helpers


def _cross_products(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def _unit(vectors: np.ndarray) -> np.ndarray:
    """Normalise rows; zero rows stay zero."""
    lengths = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.divide(vectors, lengths, out=np.zeros_like(vectors, dtype=np.float64), where=lengths > 0.0)


def _size(positions: np.ndarray) -> float:
    """The length of the bounding box diagonal (1 for an empty or point-like set)."""
    if not len(positions):
        return 1.0
    diagonal = float(np.linalg.norm(np.ptp(positions, axis=0)))
    return diagonal if diagonal > 0.0 else 1.0


def _degenerate(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangles with a repeated vertex or (numerically) zero area."""
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    area2 = np.linalg.norm(_cross_products(positions, faces), axis=1)
    return repeated | (area2 <= _AREA_EPSILON * _size(positions) ** 2)


def _weld(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge vertices that coincide within WELD_TOLERANCE of the mesh size.

    Returns the new positions, the re-indexed faces and, for each old vertex,
    its new index.
    """
    quantum = WELD_TOLERANCE * _size(positions)
    keys = np.round(positions / quantum).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    return positions[first], inverse[faces], inverse


def _split_touching(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Give each edge-connected surface its own copy of the vertices it shares with another.

    Where separate surfaces merely touch at a vertex (the teapot handle's lower
    end lies on a vertex of the body) they must not mix their normals there.
    The faces keep their order; only vertex indices change.
    """
    labels = np.repeat(_edge_components(faces), 3)
    pairs = labels * len(positions) + faces.ravel()
    unique, inverse = np.unique(pairs, return_inverse=True)
    return positions[unique % len(positions)], inverse.reshape(-1, 3)


def _edge_components(faces: np.ndarray) -> np.ndarray:
    """A label per face, equal for faces connected through shared edges (vectorised union-find)."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    same = (edges[1:] == edges[:-1]).all(axis=1)
    a, b = owner[:-1][same], owner[1:][same]
    parent = np.arange(len(faces))
    while True:
        ra, rb = parent[a], parent[b]
        differ = ra != rb
        if not differ.any():
            return parent
        np.minimum.at(parent, np.maximum(ra, rb)[differ], np.minimum(ra, rb)[differ])
        while not np.array_equal(parent[parent], parent):  # point every face at its root
            parent = parent[parent]


def _compact(positions: np.ndarray, faces: np.ndarray, *per_vertex: np.ndarray) -> list[np.ndarray]:
    """Drop vertices no face uses; returns positions, faces and the per-vertex arrays."""
    used = np.zeros(len(positions), dtype=bool)
    used[faces.ravel()] = True
    remap = np.cumsum(used) - 1
    return [positions[used], remap[faces], *(array[used] for array in per_vertex)]


def _flat(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat shading: each corner takes its face normal; corners share a vertex only if position and normal agree."""
    normals = face_normals(positions, faces)
    corner_vertex = faces.ravel()
    corner_normal = np.repeat(normals, 3, axis=0)
    keys = np.column_stack([corner_vertex, np.round(corner_normal * 1e9).astype(np.int64)])
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return positions[corner_vertex[first]], corner_normal[first], inverse.reshape(-1, 3)
