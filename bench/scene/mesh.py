"""Indexed triangle meshes and what every tessellation needs: normals, welding, clean-up.

``TriangleMesh`` is the one mesh type both sides render.  Face normals follow
OpenGL: counter-clockwise triangles face the viewer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WELD_TOLERANCE = 1e-6  # vertices closer than this times the mesh size are the same vertex
AREA_EPSILON = 1e-12  # triangles with |cross| below this times size^2 are degenerate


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


def face_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit face normals (F, 3): normalised (p1 - p0) x (p2 - p0).

    This is the OpenGL convention: counter-clockwise triangles face the viewer.
    (The lecture notes write (p2 - p0) x (p1 - p0), which is the same vector
    negated: the normal of a clockwise front face.)  Degenerate (zero-area)
    triangles get the zero vector rather than NaN.
    """
    return unit(cross_products(positions, faces))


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
    crosses = cross_products(positions, faces)
    units = unit(crosses)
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
    return unit(sums)


def cross_products(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def unit(vectors: np.ndarray) -> np.ndarray:
    """Normalise rows; zero rows stay zero."""
    lengths = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.divide(vectors, lengths, out=np.zeros_like(vectors, dtype=np.float64), where=lengths > 0.0)


def size(positions: np.ndarray) -> float:
    """The length of the bounding box diagonal (1 for an empty or point-like set)."""
    if not len(positions):
        return 1.0
    diagonal = float(np.linalg.norm(np.ptp(positions, axis=0)))
    return diagonal if diagonal > 0.0 else 1.0


def degenerate(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangles with a repeated vertex or (numerically) zero area."""
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    area2 = np.linalg.norm(cross_products(positions, faces), axis=1)
    return repeated | (area2 <= AREA_EPSILON * size(positions) ** 2)


def weld(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge vertices that coincide within WELD_TOLERANCE of the mesh size.

    Returns the new positions, the re-indexed faces and, for each old vertex,
    its new index.
    """
    quantum = WELD_TOLERANCE * size(positions)
    keys = np.round(positions / quantum).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    return positions[first], inverse[faces], inverse


def split_touching(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Give each edge-connected surface its own copy of the vertices it shares with another.

    Where separate surfaces merely touch at a vertex (the teapot handle's lower
    end lies on a vertex of the body) they must not mix their normals there.
    The faces keep their order; only vertex indices change.
    """
    labels = np.repeat(edge_components(faces), 3)
    pairs = labels * len(positions) + faces.ravel()
    unique, inverse = np.unique(pairs, return_inverse=True)
    return positions[unique % len(positions)], inverse.reshape(-1, 3)


def edge_components(faces: np.ndarray) -> np.ndarray:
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


def compact(positions: np.ndarray, faces: np.ndarray, *per_vertex: np.ndarray) -> list[np.ndarray]:
    """Drop vertices no face uses; returns positions, faces and the per-vertex arrays."""
    used = np.zeros(len(positions), dtype=bool)
    used[faces.ravel()] = True
    remap = np.cumsum(used) - 1
    return [positions[used], remap[faces], *(array[used] for array in per_vertex)]


def flat(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat shading: each corner takes its face normal; corners share a vertex only if position and normal agree."""
    normals = face_normals(positions, faces)
    corner_vertex = faces.ravel()
    corner_normal = np.repeat(normals, 3, axis=0)
    keys = np.column_stack([corner_vertex, np.round(corner_normal * 1e9).astype(np.int64)])
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return positions[corner_vertex[first]], corner_normal[first], inverse.reshape(-1, 3)
