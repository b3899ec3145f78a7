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
* ``teapot``: Newell's 32 bicubic Bezier patches (``data/teapot.json``, ``bench.scene.teapot``, z up)
  turned y up by (x, y, z) -> (x, z, -y), so it stands on y = 0 with the lid
  knob at y = 3.15 and the spout towards +x.
* ``mesh``: an OBJ or PLY file read with Mitsuba's own loaders; with ``usemtl``
  the faces of one material of an OBJ, glTF or GLB file (``bench.scene.formats``).

Normal modes (``Shape.normal_mode``): 'face' gives flat normals (a vertex is
shared only by triangles with the same face normal, e.g. the two halves of a
cube side); 'vertex' and 'area' weld the vertices by position first (so seams,
poles and the splits of OBJ loaders stay smooth) and average the adjacent face
normals, unit or area weighted; 'analytic' is the exact surface normal (sphere:
p/|p|, teapot: the cross product of the Bezier partial derivatives); 'file'
keeps a mesh file's own normals.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from bench.base.limits import COORDINATE_LIMIT, MAX_MESH_FILE_BYTES, MAX_TRIANGLES, SCALE_MIN
from bench.base.messages import escape, shown, shown_path, truncate
from bench.scene.formats import read_model
from bench.scene.mesh import (
    TriangleMesh,
    compact,
    cross_products,
    degenerate,
    face_normals,
    flat,
    unit,
    vertex_normals,
    weld,
)
from bench.scene.model import SceneError, Shape
from bench.scene.teapot import teapot

__all__ = ["TriangleMesh", "face_normals", "tessellate", "to_world_matrix", "transform_mesh", "vertex_normals"]

_MITSUBA_VARIANT = "llvm_ad_rgb"  # chosen only if no variant is active yet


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
    normals = unit(mesh.normals @ np.linalg.inv(linear))  # (L^-T n^T)^T = n L^-1
    faces = mesh.faces[:, [0, 2, 1]] if det < 0.0 else mesh.faces
    return TriangleMesh(positions, normals, faces)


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
        positions, faces, given = teapot(shape.subdivisions)
    elif shape.type == "mesh" and shape.usemtl is not None:
        positions, faces, given = _obj_group(shape, base_dir, need_normals=mode == "file")
    elif shape.type == "mesh":
        positions, faces, given = _mesh_file(shape, base_dir, need_normals=mode == "file")
        welded = False
    else:  # Shape validates its type; this guards against a new type without a tessellator
        raise SceneError(f"type: no tessellation for {shape.type!r}")
    mesh = _canonical_mesh(positions, faces, mode, welded, given if mode in ("analytic", "file") else None)
    world = transform_mesh(mesh, to_world_matrix(shape))
    _check_world(world, mesh, shape)
    return world


def _check_world(world: TriangleMesh, canonical: TriangleMesh, shape: Shape) -> None:
    """Refuse a shape float32 cannot hold: vertices beyond the coordinate limit, or every triangle collapsed."""
    reach = float(np.abs(world.positions).max())
    if not reach <= COORDINATE_LIMIT:
        linear = to_world_matrix(shape)[:3, :3]
        key = "scale" if float(np.abs(canonical.positions @ linear.T).max()) > COORDINATE_LIMIT / 2 else "translate"
        raise SceneError(
            f"{key}: the shape reaches {reach:.3g} in world space, beyond the coordinate limit "
            f"{COORDINATE_LIMIT:g} (radius, scale and translate together); make it smaller or move it nearer the origin"
        )
    if not np.any(cross_products(world.positions.astype(np.float32), world.faces)):
        raise SceneError(
            "scale: every triangle collapses to zero area in float32 (the shape is too small for its distance "
            "from the origin); make it larger or move it nearer the origin"
        )


def _canonical_mesh(
    positions: np.ndarray, faces: np.ndarray, mode: str, welded: bool, given: np.ndarray | None
) -> TriangleMesh:
    """The mesh with the normals of ``mode``, without degenerate triangles or unused vertices.

    ``given`` holds the per-vertex normals of the modes 'analytic' and 'file';
    where they are missing (NaN, e.g. at a singular point of a Bezier patch)
    or zero, the vertex normal is used instead.
    """
    if mode in ("vertex", "area") and not welded:
        positions, faces, _ = weld(positions, faces)
    faces = faces[~degenerate(positions, faces)]
    if not len(faces):
        raise SceneError("filename: the mesh has no triangles of non-zero area")
    if mode in ("analytic", "file"):
        if given is None:
            raise SceneError(f"normals: '{mode}' normals are not available for this shape")
        positions, faces, normals = compact(positions, faces, given)
        normals = unit(np.nan_to_num(normals, nan=0.0, posinf=0.0, neginf=0.0))
        missing = np.linalg.norm(normals, axis=1) < 0.5
        if missing.any():
            normals[missing] = vertex_normals(positions, faces)[missing]
    elif mode == "face":
        positions, faces = compact(positions, faces)
        positions, normals, faces = flat(positions, faces)
    else:
        positions, faces = compact(positions, faces)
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


def _mesh_file(shape: Shape, base_dir: Path | None, need_normals: bool) -> tuple[np.ndarray, np.ndarray, Any]:
    """Load an OBJ/PLY file with Mitsuba: positions, faces and the file's normals (or None)."""
    path = Path(shape.filename).expanduser()
    if not path.is_absolute():
        path = Path(base_dir if base_dir is not None else Path.cwd()) / path
    where = shown_path(path)
    kind = path.suffix.lower().lstrip(".")
    if kind not in ("obj", "ply"):
        raise SceneError(f"filename: {where}: unknown mesh file type {path.suffix[:20]!r} (expected .obj or .ply)")
    try:
        found, size = path.is_file(), path.stat().st_size if path.is_file() else 0
    except (OSError, ValueError):
        found, size = False, 0
    if not found:
        raise SceneError(f"filename: mesh file {where} not found")
    if size > MAX_MESH_FILE_BYTES:
        raise SceneError(f"filename: mesh file {where} is larger than the limit {MAX_MESH_FILE_BYTES >> 20} MiB")
    has_normals, has_faces = _scan(path, kind)
    if not has_faces:
        raise SceneError(f"filename: mesh file {where} has no triangles")
    if need_normals and not has_normals:
        raise SceneError(f"normals: 'file' but mesh file {where} has no vertex normals")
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
        detail = truncate(escape(" ".join(str(exc).split())), 200)
        raise SceneError(f"filename: cannot load mesh file {where}: {detail}") from None
    if not len(faces):
        raise SceneError(f"filename: mesh file {where} has no triangles")
    if len(faces) > MAX_TRIANGLES:
        raise SceneError(f"filename: mesh file {where} has {len(faces)} triangles, more than the limit {MAX_TRIANGLES}")
    reach = COORDINATE_LIMIT / SCALE_MIN
    if not (np.isfinite(positions).all() and np.abs(positions).max() <= reach):
        raise SceneError(f"filename: mesh file {where} has vertex coordinates that are not finite or beyond {reach:g}")
    if need_normals and (normals is None or len(normals) != len(positions)):
        raise SceneError(f"normals: 'file' but Mitsuba read no vertex normals from {where}")
    return positions, faces, normals


def _obj_group(shape: Shape, base_dir: Path | None, need_normals: bool) -> tuple[np.ndarray, np.ndarray, Any]:
    """One part of a model file (an OBJ's usemtl group, a glTF's material; ``bench.scene.formats``): positions,
    faces, the file's normals."""
    path = Path(shape.filename).expanduser()
    if not path.is_absolute():
        path = Path(base_dir if base_dir is not None else Path.cwd()) / path
    group = read_model(path).part(shape.usemtl)
    if group is None:
        raise SceneError(f"usemtl: mesh file {shown_path(path)} has no faces of material {shown(shape.usemtl)}")
    if need_normals and not group.has_normals:
        raise SceneError(f"normals: 'file' but the faces of {shown(shape.usemtl)} in {shown_path(path)} lack vn")
    return group.positions, group.faces, group.normals


def _scan(path: Path, kind: str) -> tuple[bool, bool]:
    """Whether the file has vertex normals and faces: an OBJ's 'vn' and 'f' lines, a PLY header's nx property and
    face element (a face count of 0 counts as none)."""
    try:
        if kind == "obj":
            normals = faces = False
            with path.open("rb") as f:
                for line in f:
                    word = line.split()[:1]
                    normals, faces = normals or word == [b"vn"], faces or word == [b"f"]
            return normals, faces
        with path.open("rb") as f:
            header = []
            for line in f:
                header.append(line.strip())
                if line.strip() == b"end_header" or len(header) > 1000:
                    break
    except OSError as exc:
        raise SceneError(f"filename: cannot read mesh file {shown_path(path)}: {exc.strerror}") from None
    normals = any(line.split()[-1:] == [b"nx"] and line.startswith(b"property") for line in header)
    return normals, not any(line.split() == [b"element", b"face", b"0"] for line in header)


def _mitsuba() -> Any:
    """Import Mitsuba, selecting a variant only when none is active yet."""
    import mitsuba as mi

    if mi.variant() is None:
        try:
            mi.set_variant(_MITSUBA_VARIANT)
        except Exception:  # no LLVM on this machine
            mi.set_variant("scalar_rgb")
    return mi
