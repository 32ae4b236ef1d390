"""Tests for clreflect.reference.cubemap: GL face selection, texel layout, seam-free filtering."""

import itertools

import numpy as np
import pytest

from clreflect.reference import cubemap as cr
from clreflect.scene.probes import cube_face_view_matrices


def smooth(d):
    """A smooth RGB function of direction with gradients along every axis."""
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return np.stack(
        [np.sin(2 * d[..., 0] + d[..., 1]), np.cos(d[..., 1] - 3 * d[..., 2]), d[..., 0] * d[..., 2] + d[..., 1]], -1
    )


def test_face_coords_axes():
    dirs = np.array([[2, 0, 0], [-1, 0, 0], [0, 3, 0], [0, -1, 0], [0, 0, 1], [0, 0, -5]], float)
    face, s, t = cr.face_coords(dirs)
    np.testing.assert_array_equal(face, np.arange(6))
    np.testing.assert_allclose(s, 0.5)
    np.testing.assert_allclose(t, 0.5)


@pytest.mark.parametrize(
    "d, face, s, t",
    [
        ((1, 0.5, -0.5), 0, 0.75, 0.25),  # +X: sc = -z, tc = -y
        ((-2, 0.5, -1), 1, 0.25, 0.375),  # -X: sc = +z, tc = -y
        ((0.5, 1, -0.5), 2, 0.75, 0.25),  # +Y: sc = +x, tc = +z
        ((0.2, -1, 0.6), 3, 0.6, 0.2),  # -Y: sc = +x, tc = -z
        ((0.5, 0.5, 1), 4, 0.75, 0.25),  # +Z: sc = +x, tc = -y
        ((-0.3, 0.4, -2), 5, 0.575, 0.4),  # -Z: sc = -x, tc = -y
        ((1, 1, 0), 0, 0.5, 0.0),  # ties prefer X ...
        ((1, -1, 1), 0, 0.0, 1.0),
        ((0, -1, -1), 3, 0.5, 1.0),  # ... then Y over Z
    ],
)
def test_face_coords_hand_cases(d, face, s, t):
    f, ss, tt = cr.face_coords(np.array([d], float))
    assert f[0] == face
    assert ss[0] == pytest.approx(s)
    assert tt[0] == pytest.approx(t)


def test_face_directions_round_trip():
    size = 5
    d = cr.face_directions(size)
    assert d.shape == (6, size, size, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0)
    face, s, t = cr.face_coords(d.reshape(-1, 3))
    f, j, i = np.meshgrid(np.arange(6), np.arange(size), np.arange(size), indexing="ij")
    np.testing.assert_array_equal(face, f.ravel())
    np.testing.assert_allclose(s, (i.ravel() + 0.5) / size, atol=1e-12)
    np.testing.assert_allclose(t, (j.ravel() + 0.5) / size, atol=1e-12)


@pytest.mark.parametrize("filter", ["nearest", "bilinear"])
def test_texel_centres_reproduce_texels(filter):
    size = 4
    faces = np.random.default_rng(1).random((6, size, size, 3)).astype(np.float32)
    got = cr.sample_cube(faces, cr.face_directions(size).reshape(-1, 3), filter)
    np.testing.assert_allclose(got, faces.reshape(-1, 3), atol=1e-9)


def test_bilinear_halfway_between_texels():
    size = 4
    faces = np.random.default_rng(2).random((6, size, size, 3))
    # +Z face, between row 1's texel centres in columns 1 and 2: s = 0.5, t = 1.5 / 4.
    d = np.array([[0.0, -(2 * 1.5 / size - 1), 1.0]])
    np.testing.assert_allclose(cr.sample_cube(faces, d), (faces[4, 1, 1] + faces[4, 1, 2])[None] / 2)


def _edge_points(w, delta):
    """Directions just either side of all 12 cube edges.

    Yields (on_a, on_b): (len(w), 3) directions 2 * delta apart (relative)
    across the edge between faces of axes a and b, at edge coordinate w.
    """
    for a, b in itertools.combinations(range(3), 2):
        c = 3 - a - b
        for sa, sb in itertools.product((1.0, -1.0), repeat=2):
            d = np.zeros((len(w), 3))
            d[:, a], d[:, b], d[:, c] = sa, sb, w
            on_a, on_b = d.copy(), d.copy()
            on_a[:, a] *= 1 + delta
            on_a[:, b] *= 1 - delta
            on_b[:, a] *= 1 - delta
            on_b[:, b] *= 1 + delta
            yield on_a, on_b


def test_bilinear_is_seam_free_across_edges():
    size = 16
    faces = smooth(cr.face_directions(size))
    w = np.linspace(-1.0, 1.0, 401)[1:-1]
    for on_a, on_b in _edge_points(w, 5e-5):
        fa, fb = cr.face_coords(on_a)[0], cr.face_coords(on_b)[0]
        assert (fa != fb).all()
        va, vb = cr.sample_cube(faces, on_a), cr.sample_cube(faces, on_b)
        # Within what bilinear filtering of a smooth function allows at this size ...
        assert np.abs(va - smooth(on_a)).max() < 0.05
        assert np.abs(vb - smooth(on_b)).max() < 0.05
        # ... and continuous: directions ~1e-4 apart differ by about gradient * 1e-4,
        # whereas clamping at the face edge jumps by about gradient * half a texel.
        assert np.abs(va - vb).max() < 1e-3


def test_bilinear_is_seam_free_at_corners():
    size = 16
    faces = smooth(cr.face_directions(size))
    for corner in itertools.product((1.0, -1.0), repeat=3):
        c = np.array(corner)
        near = [c]
        for axis, sign in itertools.product(range(3), (1, -1)):
            p = c.copy()
            p[axis] *= 1 + sign * 1e-4
            near.append(p)
        near = np.array(near)
        assert len(set(cr.face_coords(near)[0])) == 3
        v = cr.sample_cube(faces, near)
        assert np.abs(v - smooth(near)).max() < 0.05
        assert np.ptp(v, axis=0).max() < 1e-3


def test_nearest_picks_containing_texel():
    size = 8
    faces = np.random.default_rng(3).random((6, size, size, 3))
    rng = np.random.default_rng(4)
    d = rng.normal(size=(500, 3))
    face, s, t = cr.face_coords(d)
    expect = faces[face, np.minimum((t * size).astype(int), size - 1), np.minimum((s * size).astype(int), size - 1)]
    np.testing.assert_array_equal(cr.sample_cube(faces, d, "nearest"), expect)


def test_view_matrices_match_face_directions():
    size = 6
    center = np.array([0.5, -2.0, 3.0])
    views = cube_face_view_matrices(center)
    assert views.shape == (6, 4, 4)
    texel_dirs = cr.face_directions(size)
    i, j = np.meshgrid(np.arange(size), np.arange(size))
    nx = 2 * (i + 0.5) / size - 1
    ny = 1 - 2 * (j + 0.5) / size
    ray_view = np.stack([nx, ny, -np.ones_like(nx)], -1)
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    ups = np.array([[0, -1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0], [0, -1, 0]], float)
    for f in range(6):
        rot = views[f, :3, :3]
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(rot) == pytest.approx(1.0)
        np.testing.assert_allclose(views[f] @ np.append(center, 1), [0, 0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(rot.T @ [0, 0, -1], axes[f], atol=1e-12)  # looks along the axis
        np.testing.assert_allclose(rot.T @ [0, 1, 0], ups[f], atol=1e-12)  # with the GL up vector
        world = ray_view @ rot  # = rot.T @ ray per pixel
        world /= np.linalg.norm(world, axis=-1, keepdims=True)
        # Pixel (i, j) of a row-0-at-top image is texel [size - 1 - j, i].
        np.testing.assert_allclose(world, texel_dirs[f, ::-1], atol=1e-12)
