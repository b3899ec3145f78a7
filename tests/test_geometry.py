"""Tests of bench.scene.geometry: tessellation, normals, transforms and mesh files."""

from __future__ import annotations

import itertools
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from bench.scene import SceneError, Shape
from bench.scene import teapot as teapot_patches
from bench.scene.geometry import TriangleMesh, face_normals, tessellate, to_world_matrix, vertex_normals

# --------------------------------------------------------------------------- helpers (independent of the module)


def signed_volume(mesh: TriangleMesh, origin=(0.0, 0.0, 0.0)) -> float:
    """Divergence-theorem volume: positive for a closed surface whose faces wind CCW seen from outside."""
    p = mesh.positions[mesh.faces] - np.asarray(origin)
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def winding_number(mesh: TriangleMesh, point) -> float:
    """Generalised winding number (sum of signed solid angles / 4 pi): ~1 inside outward-facing surfaces, ~0 outside."""
    a, b, c = (mesh.positions[mesh.faces] - np.asarray(point, dtype=float)).transpose(1, 0, 2)
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
    denominator = la * lb * lc + (a * b).sum(1) * lc + (a * c).sum(1) * lb + (b * c).sum(1) * la
    return float(2.0 * np.arctan2(numerator, denominator).sum() / (4.0 * math.pi))


def cross_products(mesh: TriangleMesh) -> np.ndarray:
    p = mesh.positions[mesh.faces]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def directed_edges(faces: np.ndarray) -> Counter:
    return Counter(map(tuple, np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).tolist()))


def assert_consistently_oriented(faces: np.ndarray, closed: bool) -> None:
    """Every directed edge occurs once; for a closed surface its reverse occurs too (two faces per edge)."""
    edges = directed_edges(faces)
    assert max(edges.values()) == 1, "an edge is traversed twice in the same direction: inconsistent winding"
    if closed:
        assert all((b, a) in edges for a, b in edges), "the surface has a boundary edge"


def angles_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    cos = (u * v).sum(axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def assert_valid(mesh: TriangleMesh) -> None:
    assert mesh.positions.dtype == np.float64 and mesh.positions.shape[1] == 3
    assert mesh.normals.shape == mesh.positions.shape and mesh.normals.dtype == np.float64
    assert mesh.faces.dtype == np.int32 and mesh.faces.shape[1] == 3
    assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.positions)
    assert np.isfinite(mesh.positions).all() and np.isfinite(mesh.normals).all()
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-12)
    areas = np.linalg.norm(cross_products(mesh), axis=1)
    assert areas.min() > 1e-12 * np.ptp(mesh.positions, axis=0).max() ** 2, "degenerate triangle"
    assert np.unique(mesh.faces).size == len(mesh.positions), "unused vertices"


VALID_MODES = [
    ("sphere", "analytic"),
    ("sphere", "vertex"),
    ("sphere", "area"),
    ("sphere", "face"),
    ("rectangle", "face"),
    ("rectangle", "vertex"),
    ("cube", "face"),
    ("cube", "vertex"),
    ("cube", "area"),
    ("teapot", "vertex"),
    ("teapot", "area"),
    ("teapot", "face"),
    ("teapot", "analytic"),
]


# --------------------------------------------------------------------------- face and vertex normals


def test_face_normal_is_ccw_cross_product():
    positions = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    # (p1 - p0) x (p2 - p0) = (2,0,0) x (0,3,0) = (0,0,6): CCW seen from +z faces +z.
    np.testing.assert_allclose(face_normals(positions, np.array([[0, 1, 2]])), [[0.0, 0.0, 1.0]])
    np.testing.assert_allclose(face_normals(positions, np.array([[0, 2, 1]])), [[0.0, 0.0, -1.0]])
    # The lecture's (p2 - p0) x (p1 - p0) is the opposite vector (the CW-front convention).
    lecture = np.cross(positions[2] - positions[0], positions[1] - positions[0])
    assert lecture[2] < 0.0


def test_face_normals_of_degenerate_triangle_are_zero_not_nan():
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    assert np.array_equal(face_normals(positions, np.array([[0, 1, 2]])), np.zeros((1, 3)))


def test_uniform_and_area_weighting_differ_on_asymmetric_fan():
    # Vertex 0 is shared by a big triangle facing +z (area 50) and a small one facing +x (area 0.5).
    positions = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 3, 4]])
    np.testing.assert_allclose(face_normals(positions, faces), [[0, 0, 1], [1, 0, 0]])
    uniform = vertex_normals(positions, faces, "uniform")
    area = vertex_normals(positions, faces, "area")
    np.testing.assert_allclose(uniform[0], np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0))
    np.testing.assert_allclose(area[0], np.array([1.0, 0.0, 100.0]) / math.sqrt(10001.0))
    assert angles_deg(uniform[:1], area[:1])[0] > 40.0
    # Vertices of one face only have that face's normal under either weighting.
    np.testing.assert_allclose(uniform[1], [0, 0, 1])
    np.testing.assert_allclose(area[4], [1, 0, 0])
    with pytest.raises(ValueError):
        vertex_normals(positions, faces, "angle")


def test_vertex_normals_without_nan_for_cancelling_faces():
    # Two coincident triangles with opposite winding: the sums vanish, the result must still be unit.
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    normals = vertex_normals(positions, np.array([[0, 1, 2], [0, 2, 1]]))
    assert np.isfinite(normals).all()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)


# --------------------------------------------------------------------------- all shapes


@pytest.mark.parametrize(("kind", "mode"), VALID_MODES)
def test_every_mode_gives_valid_unit_normals(kind, mode):
    assert_valid(tessellate(Shape(kind, normals=mode)))


# --------------------------------------------------------------------------- sphere


def test_sphere_default_size_and_closed_outward():
    mesh = tessellate(Shape("sphere"))  # slices 32, stacks 16, analytic normals
    assert mesh.positions.shape == (32 * 15 + 2, 3)  # 15 rings + 2 poles, no duplicated seam
    assert mesh.faces.shape == (2 * 32 * 15, 3)  # fans at the poles, quads in between
    assert_consistently_oriented(mesh.faces, closed=True)
    centroids = mesh.positions[mesh.faces].mean(axis=1)
    assert ((cross_products(mesh) * centroids).sum(axis=1) > 0.0).all(), "a face points inwards"
    np.testing.assert_allclose(mesh.normals, mesh.positions, atol=1e-12)  # radius 1: analytic = p


def test_sphere_poles_on_y_axis():
    mesh = tessellate(Shape("sphere", radius=2.0, slices=12, stacks=6))
    np.testing.assert_allclose(mesh.positions[:, 1].max(), 2.0)
    np.testing.assert_allclose(mesh.positions[:, 1].min(), -2.0)
    top = mesh.positions[np.argmax(mesh.positions[:, 1])]
    np.testing.assert_allclose(top, [0.0, 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(mesh.positions, axis=1), 2.0)
    # Rings are at constant y: stacks - 1 distinct ring heights plus the two poles.
    assert np.unique(np.round(mesh.positions[:, 1], 9)).size == 6 + 1


@pytest.mark.parametrize("radius", [1.0, 0.5, 3.0])
def test_sphere_volume_converges_to_analytic(radius):
    exact = 4.0 / 3.0 * math.pi * radius**3
    errors = []
    for slices, stacks in [(8, 4), (16, 8), (32, 16), (64, 32), (128, 64)]:
        volume = signed_volume(tessellate(Shape("sphere", radius=radius, slices=slices, stacks=stacks)))
        assert 0.0 < volume < exact  # inscribed polyhedron, outward faces
        errors.append((exact - volume) / exact)
    assert all(b < 0.3 * a for a, b in itertools.pairwise(errors)), errors  # ~ quarter per doubling
    assert errors[2] < 0.02 and errors[-1] < 1.5e-3


def test_sphere_smallest_tessellation_has_no_degenerate_pole_triangles():
    mesh = tessellate(Shape("sphere", slices=3, stacks=2, normals="vertex"))
    assert mesh.positions.shape == (5, 3) and mesh.faces.shape == (6, 3)  # two fans: a triangular bipyramid
    assert_valid(mesh)
    assert_consistently_oriented(mesh.faces, closed=True)
    assert signed_volume(mesh) > 0.0


@pytest.mark.parametrize("mode", ["vertex", "area"])
def test_sphere_vertex_normals_approach_radial(mode):
    worst = []
    for slices, stacks in [(8, 4), (32, 16), (128, 64)]:
        mesh = tessellate(Shape("sphere", slices=slices, stacks=stacks, normals=mode))
        assert_consistently_oriented(mesh.faces, closed=True)  # welded: seam and poles are shared
        worst.append(angles_deg(mesh.normals, mesh.positions).max())
    assert worst[0] > worst[1] > worst[2]
    assert worst[1] < 2.5 and worst[2] < 0.6, worst
    # The poles average the whole fan: exactly the pole axis.
    pole = np.argmax(mesh.positions[:, 1])
    np.testing.assert_allclose(mesh.normals[pole], [0.0, 1.0, 0.0], atol=1e-12)


def test_sphere_flat_normals_are_face_normals():
    mesh = tessellate(Shape("sphere", slices=16, stacks=8, normals="face"))
    fn = face_normals(mesh.positions, mesh.faces)
    for corner in range(3):
        np.testing.assert_allclose(mesh.normals[mesh.faces[:, corner]], fn, atol=1e-8)
    assert (np.einsum("ij,ij->i", fn, mesh.positions[mesh.faces].mean(axis=1)) > 0.0).all()


# --------------------------------------------------------------------------- rectangle and cube


def test_rectangle():
    mesh = tessellate(Shape("rectangle"))
    assert mesh.positions.shape == (4, 3) and mesh.faces.shape == (2, 3)
    np.testing.assert_allclose(mesh.positions.min(axis=0), [-1.0, -1.0, 0.0])
    np.testing.assert_allclose(mesh.positions.max(axis=0), [1.0, 1.0, 0.0])
    np.testing.assert_allclose(mesh.normals, np.tile([0.0, 0.0, 1.0], (4, 1)))
    np.testing.assert_allclose(cross_products(mesh), [[0, 0, 4], [0, 0, 4]])  # CCW from +z, total area 4


def test_cube_flat_closed_outward():
    mesh = tessellate(Shape("cube"))
    assert mesh.positions.shape == (24, 3) and mesh.faces.shape == (12, 3)
    assert set(np.unique(mesh.positions)) == {-1.0, 1.0}
    assert signed_volume(mesh) == pytest.approx(8.0, abs=1e-12)
    assert signed_volume(mesh, origin=(0.3, -0.7, 0.2)) == pytest.approx(8.0, abs=1e-12)
    fn = face_normals(mesh.positions, mesh.faces)
    centroids = mesh.positions[mesh.faces].mean(axis=1)
    # A side's triangle centroids are +-1 along its axis and +-1/3 along the others: the outward axis of each side.
    np.testing.assert_allclose(fn, np.round(centroids * 0.9), atol=1e-12)
    for corner in range(3):
        np.testing.assert_allclose(mesh.normals[mesh.faces[:, corner]], fn)
    assert np.unique(np.round(fn, 6), axis=0).shape == (6, 3)


def test_cube_vertex_normals_weld_the_corners():
    mesh = tessellate(Shape("cube", normals="vertex"))
    assert mesh.positions.shape == (8, 3)
    assert_consistently_oriented(mesh.faces, closed=True)
    assert signed_volume(mesh) == pytest.approx(8.0)
    # Smooth corners: each normal points into the corner's octant.
    assert (np.sign(mesh.normals) == np.sign(mesh.positions)).all()


# --------------------------------------------------------------------------- teapot


@pytest.fixture(scope="module")
def teapot() -> TriangleMesh:
    return tessellate(Shape("teapot"))


def test_teapot_default_size_and_no_degenerate_faces(teapot):
    # 32 patches x 8 x 8 quads x 2 = 4096 triangles, less the 8 patches' collapsed first row (8 x 8).
    assert teapot.faces.shape == (4096 - 64, 3)
    assert teapot.positions.shape == (2082, 3)
    assert_valid(teapot)


def test_teapot_bounding_box_is_y_up(teapot):
    lo, hi = teapot.positions.min(axis=0), teapot.positions.max(axis=0)
    np.testing.assert_allclose([lo[1], hi[1]], [0.0, 3.15], atol=1e-12)  # stands on y = 0, knob top at 3.15
    np.testing.assert_allclose([lo[0], lo[2], hi[2]], [-3.0, -2.0, 2.0], atol=1e-12)  # handle at -x
    assert 3.4 < hi[0] < 3.525  # spout tip towards +x, inside its control polygon


def test_teapot_orientation_consistent_and_outward(teapot):
    assert_consistently_oriented(teapot.faces, closed=False)
    # Inside every part the winding number is +1 (it would be -1 with inward faces), outside 0.
    for inside in [(0, 1.2, 0), (0, 0.2, 0), (0, 2.6, 0), (-2.85, 1.8, 0), (2.6, 1.9, 0)]:
        assert winding_number(teapot, inside) == pytest.approx(1.0, abs=0.06), inside
    for outside in [(0, 5, 0), (5, 1, 0), (0, 1.2, 3), (0, -1, 0)]:
        assert winding_number(teapot, outside) == pytest.approx(0.0, abs=0.02), outside
    # The body is open only at the planar rim gap around (0, 2.4, 0): its volume about that point is positive.
    volume = signed_volume(teapot, origin=(0.0, 2.4, 0.0))
    assert 25.0 < volume < 27.0
    # Nearly all the surface faces away from the teapot's centre (not all: the handle's and rim's insides).
    cross = cross_products(teapot)
    dots = np.einsum("ij,ij->i", cross, teapot.positions[teapot.faces].mean(axis=1) - [0.0, 1.575, 0.0])
    assert np.linalg.norm(cross, axis=1)[dots > 0].sum() / np.linalg.norm(cross, axis=1).sum() > 0.88
    # Extreme faces: the bottom faces -y, the knob top +y, the handle's back -x.
    fn = face_normals(teapot.positions, teapot.faces)
    centroids = teapot.positions[teapot.faces].mean(axis=1)
    assert fn[np.argmin(centroids[:, 1])][1] < -0.99
    assert fn[np.argmax(centroids[:, 1])][1] > 0.9
    assert fn[np.argmin(centroids[:, 0])][0] < -0.9


def test_teapot_volume_converges(teapot):
    volumes = [signed_volume(tessellate(Shape("teapot", subdivisions=n)), (0, 2.4, 0)) for n in (4, 8, 16, 32)]
    steps = np.abs(np.diff(volumes))
    assert (steps[1:] < 0.35 * steps[:-1]).all(), volumes


def test_teapot_normals_agree_across_modes(teapot):
    analytic = tessellate(Shape("teapot", normals="analytic"))
    np.testing.assert_array_equal(analytic.positions, teapot.positions)
    angle = angles_deg(analytic.normals, teapot.normals)
    assert np.median(angle) < 1.5 and np.mean(angle) < 4.0
    # The collapsed points take the vertex normal: the knob top faces +y, the bottom centre -y.
    top, bottom = np.argmax(teapot.positions[:, 1]), np.argmin(np.linalg.norm(teapot.positions, axis=1))
    np.testing.assert_allclose(analytic.normals[top], [0, 1, 0], atol=1e-9)
    np.testing.assert_allclose(analytic.normals[bottom], [0, -1, 0], atol=1e-9)
    # Analytic normals point out of the surface like the faces do.
    fn = face_normals(teapot.positions, teapot.faces)
    for corner in range(3):
        assert (np.einsum("ij,ij->i", analytic.normals[teapot.faces[:, corner]], fn) > 0.0).mean() > 0.99


def test_teapot_handle_touching_body_does_not_share_normal(teapot):
    # The handle's lower end ends on a body vertex at (-2, 0.9, 0); the two surfaces keep separate vertices.
    here = np.flatnonzero(np.linalg.norm(teapot.positions - [-2.0, 0.9, 0.0], axis=1) < 1e-9)
    assert len(here) == 2
    body, handle = teapot.normals[here[np.argsort(teapot.normals[here, 0])]]
    assert body[0] < -0.99  # the body's own normal: radial, at its widest
    assert angles_deg(body[None], handle[None])[0] > 60.0  # unmixed with the handle end's


def test_teapot_detects_a_patch_with_reversed_parametrisation(monkeypatch, teapot):
    # Swapping u and v of one patch reverses its Su x Sv: the orientation check must flip it back.
    original = teapot_patches.control_points()
    swapped = original.copy()
    swapped[5] = original[5].transpose(1, 0, 2)
    swapped[17] = original[17].transpose(1, 0, 2)
    monkeypatch.setattr(teapot_patches, "control_points", lambda: swapped)
    teapot_patches.patch_flips.cache_clear()
    try:
        flips = teapot_patches.patch_flips()
        mesh = tessellate(Shape("teapot"))
    finally:
        teapot_patches.patch_flips.cache_clear()
    assert not flips[5] and not flips[17] and flips.sum() == 30
    assert_consistently_oriented(mesh.faces, closed=False)
    assert signed_volume(mesh, (0, 2.4, 0)) == pytest.approx(signed_volume(teapot, (0, 2.4, 0)), rel=1e-9)
    assert winding_number(mesh, (2.6, 1.9, 0)) == pytest.approx(1.0, abs=0.06)


# --------------------------------------------------------------------------- transforms


def test_to_world_matrix_is_t_r_s():
    shape = Shape("cube", translate=(0.0, 0.0, 5.0), rotate=(0.0, 0.0, 2.0, 90.0), scale=(2.0, 3.0, 4.0))
    m = to_world_matrix(shape)
    np.testing.assert_allclose(m @ [1.0, 0.0, 0.0, 1.0], [0.0, 2.0, 5.0, 1.0], atol=1e-12)  # x -> y (right-handed)
    np.testing.assert_allclose(m @ [0.0, 1.0, 0.0, 1.0], [-3.0, 0.0, 5.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(m @ [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 4.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(to_world_matrix(Shape("cube")), np.eye(4))
    about_x = to_world_matrix(Shape("cube", rotate=(1.0, 0.0, 0.0, 90.0)))
    np.testing.assert_allclose(about_x @ [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], atol=1e-12)  # y -> z


def test_transformed_sphere_has_ellipsoid_normals():
    shape = Shape("sphere", translate=(1.0, 2.0, 3.0), rotate=(0.0, 1.0, 0.0, 30.0), scale=(1.0, 2.0, 0.5))
    mesh = tessellate(shape)
    m = to_world_matrix(shape)
    local = (mesh.positions - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
    np.testing.assert_allclose(np.linalg.norm(local, axis=1), 1.0)  # on the unit sphere before to_world
    # The ellipsoid's normal is the gradient of |M^-1 (p - t)|^2, i.e. M^-T (M^-1 (p - t)).
    expected = local @ np.linalg.inv(m[:3, :3])
    np.testing.assert_allclose(mesh.normals, expected / np.linalg.norm(expected, axis=1, keepdims=True), atol=1e-12)
    unit_volume = signed_volume(tessellate(Shape("sphere")))
    assert signed_volume(mesh, m[:3, 3]) == pytest.approx(unit_volume * 1.0 * 2.0 * 0.5, rel=1e-9)


@pytest.mark.parametrize("scale", [(-1.0, 1.0, 1.0), (1.0, -2.0, 1.0), (-1.0, -1.0, -1.0)])
def test_mirroring_scale_keeps_faces_and_normals_outward(scale):
    for kind, mode in [("cube", "face"), ("sphere", "analytic"), ("sphere", "vertex")]:
        mesh = tessellate(Shape(kind, normals=mode, scale=scale, translate=(4.0, 0.0, 0.0)))
        centre = np.array([4.0, 0.0, 0.0])
        assert signed_volume(mesh, centre) > 0.0
        assert (np.einsum("ij,ij->i", mesh.normals, mesh.positions - centre) > 0.0).all()
        fn = face_normals(mesh.positions, mesh.faces)
        assert (np.einsum("ij,ij->i", fn, mesh.positions[mesh.faces].mean(axis=1) - centre) > 0.0).all()
    cube = tessellate(Shape("cube", scale=scale))
    assert signed_volume(cube) == pytest.approx(8.0 * abs(np.prod(scale)))


def test_mirrored_teapot_stays_outward(teapot):
    mirrored = tessellate(Shape("teapot", scale=(-1.0, 1.0, 1.0)))
    assert winding_number(mirrored, (-2.6, 1.9, 0)) == pytest.approx(1.0, abs=0.06)  # the spout now at -x
    assert signed_volume(mirrored, (0, 2.4, 0)) == pytest.approx(signed_volume(teapot, (0, 2.4, 0)))


# --------------------------------------------------------------------------- mesh files

CUBE_OBJ = """# unit cube with one normal per side, quads
v -1 -1 -1
v 1 -1 -1
v 1 1 -1
v -1 1 -1
v -1 -1 1
v 1 -1 1
v 1 1 1
v -1 1 1
vn 0 0 -1
vn 0 0 1
vn 0 -1 0
vn 0 1 0
vn -1 0 0
vn 1 0 0
f 1//1 4//1 3//1 2//1
f 5//2 6//2 7//2 8//2
f 1//3 2//3 6//3 5//3
f 4//4 8//4 7//4 3//4
f 1//5 5//5 8//5 4//5
f 2//6 3//6 7//6 6//6
"""


def octahedron_ply(normals: bool) -> str:
    vertices = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    faces = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    props = "property float x\nproperty float y\nproperty float z\n"
    if normals:
        props += "property float nx\nproperty float ny\nproperty float nz\n"
    lines = ["ply", "format ascii 1.0", "element vertex 6", props.rstrip(), "element face 8"]
    lines += ["property list uchar int vertex_indices", "end_header"]
    for v in vertices:
        lines.append(" ".join(str(c) for c in (v + v if normals else v)))
    lines += ["3 " + " ".join(map(str, f)) for f in faces]
    return "\n".join(lines) + "\n"


def test_obj_file_normals_and_welding(tmp_path):
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    flat = tessellate(Shape("mesh", filename="cube.obj", normals="file"), base_dir=tmp_path)
    assert flat.positions.shape == (24, 3) and flat.faces.shape == (12, 3)  # split at the normal seams
    assert signed_volume(flat) == pytest.approx(8.0)
    fn = face_normals(flat.positions, flat.faces)
    for corner in range(3):
        np.testing.assert_allclose(flat.normals[flat.faces[:, corner]], fn, atol=1e-6)  # the file's normals
    smooth = tessellate(Shape("mesh", filename=str(tmp_path / "cube.obj")))  # absolute; default 'vertex'
    assert smooth.positions.shape == (8, 3)
    assert_consistently_oriented(smooth.faces, closed=True)
    assert (np.sign(smooth.normals) == np.sign(smooth.positions)).all()
    face = tessellate(Shape("mesh", filename="cube.obj", normals="face"), base_dir=tmp_path)
    assert face.positions.shape == (24, 3)


def test_ply_file_through_mitsuba(tmp_path):
    (tmp_path / "octa.ply").write_text(octahedron_ply(normals=True))
    mesh = tessellate(Shape("mesh", filename="octa.ply", normals="file", translate=(0, 1, 0)), base_dir=tmp_path)
    assert mesh.positions.shape == (6, 3) and mesh.faces.shape == (8, 3)
    np.testing.assert_allclose(mesh.normals, mesh.positions - [0, 1, 0], atol=1e-6)
    assert signed_volume(mesh, (0, 1, 0)) == pytest.approx(4.0 / 3.0)
    area = tessellate(Shape("mesh", filename="octa.ply", normals="area"), base_dir=tmp_path)
    np.testing.assert_allclose(area.normals, area.positions, atol=1e-6)


def test_mesh_file_without_normals_has_no_file_normals(tmp_path):
    (tmp_path / "plain.ply").write_text(octahedron_ply(normals=False))
    assert_valid(tessellate(Shape("mesh", filename="plain.ply"), base_dir=tmp_path))
    with pytest.raises(SceneError, match=r"plain\.ply"):
        tessellate(Shape("mesh", filename="plain.ply", normals="file"), base_dir=tmp_path)


@pytest.mark.parametrize(
    ("name", "content"),
    [("missing.obj", None), ("cube.stl", "solid x\n"), ("broken.obj", "v 0 0 0\nf 1 2 3\n"), ("broken.ply", "ply\n")],
)
def test_bad_mesh_files_raise_scene_error_naming_the_file(tmp_path: Path, name, content):
    if content is not None:
        (tmp_path / name).write_text(content)
    with pytest.raises(SceneError) as info:
        tessellate(Shape("mesh", filename=name), base_dir=tmp_path)
    message = str(info.value)
    assert name in message and "\n" not in message
