"""Tests for clreflect.scene.primitives: winding, normals, closure, UV layout, argument checks."""

import math

import numpy as np
import pytest
import trimesh

from clreflect.scene.model import Mesh, SceneError
from clreflect.scene.primitives import PRIMITIVES, box, plane, sphere, torus

MESHES = {
    "sphere": lambda: sphere(),
    "sphere_coarse": lambda: sphere(radius=2.5, segments=3, rings=2),
    "box": lambda: box(),
    "box_uneven": lambda: box((0.5, 2.0, 3.0)),
    "plane": lambda: plane((2.0, 3.0), subdivisions=4),
    "torus": lambda: torus(),
    "torus_coarse": lambda: torus(2.0, 0.5, segments=3, sides=3),
}
CLOSED = ["sphere", "sphere_coarse", "box", "box_uneven", "torus", "torus_coarse"]


def face_normals(mesh: Mesh) -> np.ndarray:
    p = mesh.positions.astype(np.float64)
    f = mesh.faces
    return np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])


def merged(mesh: Mesh) -> trimesh.Trimesh:
    t = trimesh.Trimesh(mesh.positions, mesh.faces, process=False)
    # Only positions matter for closure; seams and hard edges split the rest.
    t.merge_vertices(merge_tex=True, merge_norm=True)
    return t


@pytest.mark.parametrize("key", MESHES)
def test_faces_are_ccw_from_outside_and_not_degenerate(key):
    mesh = MESHES[key]()
    fn = face_normals(mesh)
    assert np.linalg.norm(fn, axis=1).min() > 1e-8
    vertex_n = mesh.normals[mesh.faces].astype(np.float64)
    assert (np.einsum("fj,fkj->fk", fn, vertex_n) > 0).all()


@pytest.mark.parametrize("key", MESHES)
def test_normals_are_unit_and_uvs_in_unit_square(key):
    mesh = MESHES[key]()
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    assert mesh.uvs.min() >= 0.0 and mesh.uvs.max() <= 1.0
    assert mesh.positions.dtype == np.float32 and mesh.faces.dtype == np.int32


@pytest.mark.parametrize("key", CLOSED)
def test_closed_primitives_are_watertight_and_outward(key):
    t = merged(MESHES[key]())
    assert t.is_watertight
    assert t.is_winding_consistent
    assert t.volume > 0  # positive volume means the faces wind outwards


def test_volumes_approach_the_analytic_ones():
    assert merged(sphere(2.0, 128, 64)).volume == pytest.approx(4 / 3 * math.pi * 8, rel=2e-3)
    assert merged(torus(1.0, 0.25, 128, 64)).volume == pytest.approx(2 * math.pi**2 * 1.0 * 0.25**2, rel=5e-3)
    assert merged(box((1.0, 2.0, 3.0))).volume == pytest.approx(6.0)


def test_plane_is_an_open_sheet():
    t = merged(plane(subdivisions=3))
    assert not t.is_watertight
    assert t.area == pytest.approx(1.0)


def test_sphere_normals_are_positions_over_radius_and_v_rises_with_y():
    mesh = sphere(radius=3.0, segments=16, rings=8)
    np.testing.assert_allclose(mesh.normals, mesh.positions / 3.0, atol=1e-6)
    y = mesh.positions[:, 1]
    np.testing.assert_allclose(mesh.uvs[:, 1], np.arccos(-y / 3.0) / math.pi, atol=1e-6)
    assert len(mesh.positions) == 7 * 17 + 2 * 16
    assert mesh.num_tris == 2 * 16 * 7


def test_sphere_u_grows_rightwards_seen_from_the_front():
    # Viewed from +Z, right is +X: u must grow with x across the front.
    mesh = sphere(segments=32, rings=16)
    front = mesh.positions[:, 2] > 0.9 * np.linalg.norm(mesh.positions[:, [0, 2]], axis=1)
    front &= np.abs(mesh.positions[:, 1]) < 0.3
    x, u = mesh.positions[front, 0], mesh.uvs[front, 0]
    assert np.corrcoef(x, u)[0, 1] > 0.99
    # The seam (u = 0 and u = 1) is at the back, -Z.
    seam = (mesh.uvs[:, 0] == 0.0) & (np.abs(mesh.positions[:, 1]) < 0.5)
    assert (mesh.positions[seam, 2] < 0).all()


def test_box_has_flat_faces_with_full_uvs():
    mesh = box((2.0, 4.0, 6.0))
    assert len(mesh.positions) == 24 and mesh.num_tris == 12
    np.testing.assert_allclose(np.abs(mesh.positions), np.tile([1.0, 2.0, 3.0], (24, 1)))
    for k in range(6):
        quad = slice(4 * k, 4 * k + 4)
        n = mesh.normals[quad]
        assert (n == n[0]).all() and np.abs(n[0]).sum() == 1.0
        # Every vertex of a face lies on the face's plane, at its normal's side.
        extent = np.abs(mesh.positions[0:1]).ravel()
        axis = int(np.argmax(np.abs(n[0])))
        np.testing.assert_allclose(mesh.positions[quad, axis], n[0, axis] * extent[axis])
        assert sorted(map(tuple, mesh.uvs[quad].tolist())) == [(0, 0), (0, 1), (1, 0), (1, 1)]


@pytest.mark.parametrize(
    "normal, right, up",
    [
        ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
        ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
        ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
        ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
        ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
        ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ],
)
def test_box_textures_are_unmirrored_seen_from_outside(normal, right, up):
    mesh = box()
    face = np.flatnonzero((mesh.normals == normal).all(axis=1))
    p, uv = mesh.positions[face].astype(np.float64), mesh.uvs[face]
    np.testing.assert_allclose(uv[:, 0], p @ np.array(right) + 0.5)
    np.testing.assert_allclose(uv[:, 1], p @ np.array(up) + 0.5)


def test_plane_layout():
    mesh = plane((4.0, 2.0), subdivisions=2)
    assert len(mesh.positions) == 9 and mesh.num_tris == 8
    assert (mesh.positions[:, 1] == 0).all() and (mesh.normals == [0, 1, 0]).all()
    np.testing.assert_allclose(mesh.positions[:, 0], (mesh.uvs[:, 0] - 0.5) * 4.0)
    np.testing.assert_allclose(mesh.positions[:, 2], (0.5 - mesh.uvs[:, 1]) * 2.0)


def test_plane_accepts_one_number_for_both_sides():
    np.testing.assert_allclose(np.ptp(plane(3.0).positions, axis=0), [3.0, 0.0, 3.0])


def test_torus_normals_point_away_from_the_tube_centre():
    mesh = torus(2.0, 0.5, segments=24, sides=12)
    p = mesh.positions.astype(np.float64)
    ring = p * [1, 0, 1]
    ring *= 2.0 / np.linalg.norm(ring, axis=1, keepdims=True)
    np.testing.assert_allclose((p - ring) / 0.5, mesh.normals, atol=1e-5)


def test_registry_names_every_primitive():
    assert set(PRIMITIVES) == {"sphere", "box", "plane", "torus"}


@pytest.mark.parametrize(
    "make, pattern",
    [
        (lambda: sphere(radius=0), r"^radius: must be in \(0\.0, inf\], got 0$"),
        (lambda: sphere(radius=float("nan")), r"^radius: must be finite, got nan$"),
        (lambda: sphere(segments=2), r"^segments: must be in \[3, 4096\], got 2$"),
        (lambda: sphere(rings=1), r"^rings: must be in \[2, 4096\], got 1$"),
        (lambda: sphere(segments=8.0), r"^segments: expected an integer, got 8\.0$"),
        (lambda: box((1, -1, 1)), r"^size: must be in \(0\.0, inf\], got -1$"),
        (lambda: box((1, 1)), r"^size: expected a number or 3 numbers, got \(1, 1\)$"),
        (lambda: plane(0), r"^size: must be in \(0\.0, inf\], got 0$"),
        (lambda: plane(subdivisions=0), r"^subdivisions: must be in \[1, 4096\], got 0$"),
        (lambda: torus(1.0, 1.0), r"^minor_radius: must be less than major_radius 1\.0, got 1\.0$"),
        (lambda: torus(-1.0), r"^major_radius: must be in \(0\.0, inf\], got -1\.0$"),
        (lambda: torus(sides=2), r"^sides: must be in \[3, 4096\], got 2$"),
    ],
)
def test_bad_arguments_raise_scene_error_naming_field_and_value(make, pattern):
    with pytest.raises(SceneError, match=pattern):
        make()
