"""Tests for clreflect.scene.colors and clreflect.io.loaders: meshes, textures, cube maps."""

import re

import numpy as np
import pytest
import trimesh
from PIL import Image

from clreflect.io.loaders import load_environment, load_mesh, load_texture, smooth_normals
from clreflect.scene.colors import linear_to_srgb, srgb_to_linear
from clreflect.scene.model import SceneError
from clreflect.scene.primitives import box

# A 2x2x2 cube as 12 triangles, CCW from outside. With `vn` every corner is
# written once per face, so its edges are hard.
CUBE_V = """\
v -1 -1 -1
v 1 -1 -1
v 1 1 -1
v -1 1 -1
v -1 -1 1
v 1 -1 1
v 1 1 1
v -1 1 1
"""
CUBE_QUADS = [  # (corners, normal index)
    ((5, 6, 7, 8), 1),
    ((2, 1, 4, 3), 2),
    ((6, 2, 3, 7), 3),
    ((1, 5, 8, 4), 4),
    ((8, 7, 3, 4), 5),
    ((1, 2, 6, 5), 6),
]
CUBE_VN = "vn 0 0 1\nvn 0 0 -1\nvn 1 0 0\nvn -1 0 0\nvn 0 1 0\nvn 0 -1 0\n"
CUBE_VT = "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"


def cube_obj(normals: bool, uvs: bool) -> str:
    lines = [CUBE_V, CUBE_VT if uvs else "", CUBE_VN if normals else ""]
    for corners, n in CUBE_QUADS:
        for tri in ((0, 1, 2), (0, 2, 3)):
            refs = []
            for k in tri:
                t = f"{k + 1}" if uvs else ""
                refs.append(f"{corners[k]}/{t}/{n}" if normals else f"{corners[k]}/{t}" if uvs else f"{corners[k]}")
            lines.append("f " + " ".join(refs) + "\n")
    return "".join(lines)


def unit_face_normals(mesh) -> np.ndarray:
    p = mesh.positions.astype(np.float64)
    f = mesh.faces
    n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def save_png(path, pixels, mode="RGB"):
    Image.fromarray(np.asarray(pixels, dtype=np.uint8), mode).save(path)
    return path


# ---- colours -------------------------------------------------------------------


def test_srgb_decode_matches_the_piecewise_formula():
    c = np.linspace(0.0, 1.0, 1001)
    expected = np.array([x / 12.92 if x <= 0.04045 else ((x + 0.055) / 1.055) ** 2.4 for x in c])
    out = srgb_to_linear(c)
    assert out.dtype == np.float64
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-15)
    assert srgb_to_linear(1.0) == 1.0 and srgb_to_linear(0.0) == 0.0


def test_srgb_round_trip_and_continuity_at_the_knee():
    x = np.linspace(0.0, 1.0, 10001)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(x)), x, atol=1e-12)
    np.testing.assert_allclose(srgb_to_linear(linear_to_srgb(x)), x, atol=1e-12)
    below, above = srgb_to_linear([0.04045 - 1e-12, 0.04045 + 1e-12])
    assert abs(above - below) < 1e-7


def test_srgb_keeps_shape_and_handles_negatives_without_nan():
    a = np.full((2, 3, 3), -0.5)
    assert srgb_to_linear(a).shape == (2, 3, 3)
    assert np.isfinite(srgb_to_linear(a)).all() and np.isfinite(linear_to_srgb(a)).all()


# ---- meshes ---------------------------------------------------------------------


def test_obj_with_vn_keeps_hard_edges(tmp_path):
    path = tmp_path / "cube.obj"
    path.write_text(cube_obj(normals=True, uvs=True))
    mesh = load_mesh(path)
    assert len(mesh.positions) == 24 and mesh.num_tris == 12
    # Each vertex keeps its face's normal: corners are not averaged.
    face_n = unit_face_normals(mesh)
    np.testing.assert_allclose(mesh.normals[mesh.faces], np.repeat(face_n[:, None], 3, 1), atol=1e-6)
    assert np.abs(mesh.normals).max(axis=1).min() == pytest.approx(1.0)
    assert mesh.name == str(path)


def test_obj_uvs_are_kept(tmp_path):
    path = tmp_path / "cube.obj"
    path.write_text(cube_obj(normals=True, uvs=True))
    mesh = load_mesh(path)
    assert {tuple(uv) for uv in mesh.uvs.tolist()} == {(0, 0), (1, 0), (1, 1), (0, 1)}


def test_obj_without_vn_gets_smooth_area_weighted_normals(tmp_path):
    path = tmp_path / "cube.obj"
    path.write_text(cube_obj(normals=False, uvs=False))
    mesh = load_mesh(path)
    assert len(mesh.positions) == 8
    p = mesh.positions.astype(np.float64)
    # Smooth corner normals lean out diagonally: every component has the corner's sign.
    assert (np.sign(mesh.normals) == np.sign(p)).all()
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    # Area weighting: the sum of (twice) the areas of the faces around each corner.
    f = mesh.faces
    cross = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    expected = np.zeros_like(p)
    np.add.at(expected, f.ravel(), np.repeat(cross, 3, axis=0))
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(mesh.normals, expected, atol=1e-6)


def test_smooth_normals_are_shared_across_uv_seams(tmp_path):
    # With vt but no vn the corners are split by UV, yet must shade as one.
    path = tmp_path / "cube.obj"
    path.write_text(cube_obj(normals=False, uvs=True))
    mesh = load_mesh(path)
    assert len(mesh.positions) > 8
    for corner in np.unique(mesh.positions, axis=0):
        same = (mesh.positions == corner).all(axis=1)
        assert np.ptp(mesh.normals[same], axis=0).max() < 1e-6
        assert (np.sign(mesh.normals[same]) == np.sign(corner)).all()


def test_stl_without_shared_vertices_is_smoothed(tmp_path):
    b = box()
    path = tmp_path / "box.stl"
    trimesh.Trimesh(b.positions, b.faces, process=False).export(path)
    mesh = load_mesh(path)
    assert len(mesh.positions) == 36
    for corner in np.unique(mesh.positions, axis=0):
        same = (mesh.positions == corner).all(axis=1)
        assert np.ptp(mesh.normals[same], axis=0).max() < 1e-6


def test_smooth_normals_fall_back_for_cancelling_and_unused_vertices():
    # Two back-to-back copies of one triangle cancel at the shared positions.
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], float)
    f = np.array([[0, 1, 2], [3, 5, 4]])
    n = smooth_normals(p, f)
    np.testing.assert_allclose(n[:3], [[0, 0, 1]] * 3)
    np.testing.assert_allclose(n[3:6], [[0, 0, -1]] * 3)
    np.testing.assert_allclose(n[6], [0, 0, 1])


def test_glb_node_transforms_are_applied_and_mirroring_keeps_ccw(tmp_path):
    b = box()
    geom = trimesh.Trimesh(
        b.positions, b.faces, vertex_normals=b.normals, process=False, visual=trimesh.visual.TextureVisuals(uv=b.uvs)
    )
    scene = trimesh.Scene()
    shift = np.eye(4)
    shift[:3, 3] = [10, 0, 0]
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    scene.add_geometry(geom, node_name="a", geom_name="box", transform=shift)
    scene.add_geometry(geom, node_name="b", geom_name="box", transform=mirror @ shift)
    path = tmp_path / "two.glb"
    scene.export(path)
    mesh = load_mesh(path)
    assert mesh.num_tris == 24
    xs = np.sort(mesh.positions[:, 0])
    np.testing.assert_allclose(xs[[0, -1]], [-10.5, 10.5], atol=1e-6)
    face_n = unit_face_normals(mesh)
    # File normals survive (hard box edges) and agree with the faces' winding.
    np.testing.assert_allclose(mesh.normals[mesh.faces], np.repeat(face_n[:, None], 3, 1), atol=1e-5)
    centre = mesh.positions[mesh.faces].mean(axis=1) - np.where(
        mesh.positions[mesh.faces[:, 0], :1] > 0, [10, 0, 0], [-10, 0, 0]
    )
    assert (np.einsum("fj,fj->f", face_n, centre) > 0).all()  # outward
    assert np.ptp(mesh.uvs) == pytest.approx(1.0)


def test_mesh_errors_name_the_file(tmp_path):
    missing = tmp_path / "nothere.obj"
    with pytest.raises(SceneError, match=f"^{re.escape(str(missing))}: mesh file not found$"):
        load_mesh(missing)
    corrupt = tmp_path / "corrupt.glb"
    corrupt.write_bytes(b"this is not a GLB file at all" * 4)
    with pytest.raises(SceneError, match=f"^{re.escape(str(corrupt))}: cannot read mesh: "):
        load_mesh(corrupt)
    unknown = tmp_path / "thing.xyz123"
    unknown.write_text("1 2 3\n")
    with pytest.raises(SceneError, match=f"^{re.escape(str(unknown))}: cannot read mesh: .*xyz123"):
        load_mesh(unknown)
    empty = tmp_path / "points.obj"
    empty.write_text(CUBE_V)
    with pytest.raises(SceneError, match=f"^{re.escape(str(empty))}: mesh has no faces$"):
        load_mesh(empty)
    with pytest.raises(SceneError, match="mesh file is a directory, not a regular file$"):
        load_mesh(tmp_path)  # a folder is not a mesh file


# ---- textures ---------------------------------------------------------------------


def test_texture_row_zero_is_the_top_row_and_srgb_is_decoded(tmp_path):
    pixels = np.zeros((3, 2, 3), np.uint8)
    pixels[0] = [[255, 0, 0], [0, 255, 0]]  # top row: red, green
    pixels[2] = [[10, 128, 200], [0, 0, 255]]
    path = save_png(tmp_path / "t.png", pixels)
    tex = load_texture("t.png", tmp_path, "objects[0].color_texture")
    assert tex.texels.shape == (3, 2, 3) and tex.texels.dtype == np.float32
    np.testing.assert_array_equal(tex.texels[0], [[1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(tex.texels[2, 0], srgb_to_linear(np.array([10, 128, 200]) / 255), rtol=1e-6)
    assert (tex.filter, tex.wrap, tex.name) == ("bilinear", "repeat", str(path))


def test_texture_table_options(tmp_path):
    save_png(tmp_path / "t.png", np.full((4, 4, 3), 128))
    tex = load_texture(
        {"path": "t.png", "color_space": "linear", "filter": "nearest", "wrap": "clamp"}, tmp_path, "tex"
    )
    np.testing.assert_allclose(tex.texels, 128 / 255, rtol=1e-6)
    assert (tex.filter, tex.wrap) == ("nearest", "clamp")


def test_texture_modes_greyscale_alpha_and_16_bit(tmp_path):
    save_png(tmp_path / "grey.png", np.full((2, 2), 255), "L")
    save_png(tmp_path / "rgba.png", np.full((2, 2, 4), [255, 0, 0, 7]), "RGBA")
    Image.fromarray(np.full((2, 2), 65535, np.uint16)).save(tmp_path / "deep.png")
    for name, expected in (("grey.png", [1, 1, 1]), ("rgba.png", [1, 0, 0]), ("deep.png", [1, 1, 1])):
        tex = load_texture(name, tmp_path, "tex")
        assert tex.texels.shape == (2, 2, 3)
        np.testing.assert_allclose(tex.texels[0, 0], expected)


def test_texture_cache_shares_one_texture(tmp_path):
    save_png(tmp_path / "t.png", np.zeros((2, 2, 3)))
    cache = {}
    a = load_texture("t.png", tmp_path, "a", cache)
    b = load_texture({"path": "./t.png"}, tmp_path, "b", cache)
    c = load_texture({"path": "t.png", "wrap": "clamp"}, tmp_path, "c", cache)
    assert a is b and a is not c


@pytest.mark.parametrize(
    "spec, pattern",
    [
        ("nothere.png", r"^tex: image file not found: .*nothere\.png$"),
        ({"path": "t.png", "filtr": "nearest"}, r"^tex\.filtr: unknown key \(did you mean 'filter'\?\)$"),
        ({"path": "t.png", "filter": "linear"}, r"^tex\.filter: must be one of 'bilinear', 'nearest', got 'linear'"),
        ({"path": "t.png", "wrap": "mirror"}, r"^tex\.wrap: must be one of 'repeat', 'clamp', got 'mirror'$"),
        (
            {"path": "t.png", "color_space": "srbg"},
            r"^tex\.color_space: must be one of .*got 'srbg' \(did you mean 'srgb'\?\)$",
        ),
        ({"filter": "nearest"}, r"^tex: missing required key 'path'$"),
        ({"path": 3}, r"^tex\.path: expected a string, got 3$"),
        (3, r"^tex: expected a file name or a table, got 3$"),
        ("bad.png", r"^tex: cannot read image .*bad\.png"),
    ],
)
def test_texture_errors_name_field_and_value(tmp_path, spec, pattern):
    save_png(tmp_path / "t.png", np.zeros((2, 2, 3)))
    (tmp_path / "bad.png").write_bytes(b"\x89PNG not really")
    with pytest.raises(SceneError, match=pattern):
        load_texture(spec, tmp_path, "tex")


# ---- environments -------------------------------------------------------------------

FACE_COLOURS = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0], [0, 255, 255], [255, 0, 255]], np.uint8)


def test_environment_faces_in_gl_order(tmp_path):
    names = ["px.png", "nx.png", "py.png", "ny.png", "pz.png", "nz.png"]
    for name, colour in zip(names, FACE_COLOURS):
        save_png(tmp_path / name, np.broadcast_to(colour, (4, 4, 3)))
    env = load_environment({"faces": names, "color_space": "linear"}, tmp_path)
    assert env.faces.shape == (6, 4, 4, 3)
    np.testing.assert_allclose(env.faces[:, 0, 0], FACE_COLOURS / 255)


def _gl_direction(face: int, sc, tc):
    """Direction of cube-map coordinates (sc, tc) in [-1, 1] on a GL face (OpenGL spec table)."""
    one = np.ones_like(sc)
    return np.stack(
        [
            (one, -tc, -sc),
            (-one, -tc, sc),
            (sc, one, tc),
            (sc, -one, -tc),
            (sc, -tc, one),
            (-sc, -tc, -one),
        ][face],
        -1,
    )


def _gl_lookup(d, s):
    """(face, row, col) of the texel a GL sampler reads in direction d, faces s x s."""
    axis = int(np.argmax(np.abs(d)))
    face = 2 * axis + (d[axis] < 0)
    m = abs(d[axis])
    x, y, z = d / m
    sc, tc = [(-z, -y), (z, -y), (x, z), (x, -z), (x, -y), (-x, -y)][face]

    def to_index(c):
        return min(int((c + 1) / 2 * s), s - 1)

    return face, to_index(tc), to_index(sc)


def test_environment_cross_cuts_gl_oriented_faces(tmp_path):
    s = 8
    # Paint the cross with its own pixel coordinates, so that continuity across a
    # fold shows up as neighbouring texels having neighbouring colours.
    y, x = np.mgrid[0 : 3 * s, 0 : 4 * s]
    cross = np.stack([x * 7, y * 10, np.zeros_like(x)], -1)
    save_png(tmp_path / "cross.png", cross)
    env = load_environment({"cross": "cross.png", "color_space": "linear"}, tmp_path)
    faces = np.round(env.faces * 255).astype(int)
    assert faces.shape == (6, s, s, 3)
    # The cross's cells are +Y (0, 1); -X, +Z, +X, -Z (row 1); -Y (2, 1).
    np.testing.assert_array_equal(faces[4][0, 0, :2], [s * 7, s * 10])
    # Faces that touch in the unfolded cross must also touch under GL's mapping.
    centre = (np.arange(s) + 0.5) / s * 2 - 1
    beyond = 1 + 1 / s
    edges = [  # face, coordinate pushed beyond its edge
        (4, "sc", beyond),
        (4, "sc", -beyond),
        (4, "tc", beyond),
        (4, "tc", -beyond),
        (0, "sc", beyond),
    ]
    for face, which, value in edges:
        for k, c in enumerate(centre):
            sc, tc = (value, c) if which == "sc" else (c, value)
            inside = (min(max(sc, centre[0]), centre[-1]), min(max(tc, centre[0]), centre[-1]))
            row_in, col_in = [int(round((v + 1) / 2 * s - 0.5)) for v in (inside[1], inside[0])]
            other, row, col = _gl_lookup(_gl_direction(face, np.float64(sc), np.float64(tc)), s)
            assert other != face
            step = np.abs(faces[other][row, col, :2] - faces[face][row_in, col_in, :2])
            assert step[0] <= 7 and step[1] <= 10, (face, other, k)


def test_environment_srgb_default(tmp_path):
    save_png(tmp_path / "cross.png", np.full((6, 8, 3), 128))
    env = load_environment({"cross": "cross.png"}, tmp_path)
    np.testing.assert_allclose(env.faces, srgb_to_linear(128 / 255), rtol=1e-6)


@pytest.mark.parametrize(
    "spec, pattern",
    [
        ({}, r"^environment: give exactly one of 'faces' \(six files\) or 'cross' \(one file\)$"),
        ({"cross": "cross.png", "faces": ["a.png"] * 6}, r"^environment: give exactly one of"),
        ({"faces": ["sq.png"] * 5}, r"^environment\.faces: expected 6 file names .*got \['sq\.png'"),
        (
            {"faces": ["sq.png"] * 5 + ["wide.png"]},
            r"^environment\.faces\[5\]: .*wide\.png is 8x4, faces must be square$",
        ),
        (
            {"faces": ["sq.png"] * 5 + ["big.png"]},
            r"^environment\.faces\[5\]: .*big\.png is 8x8, but faces\[0\] is 4x4; all faces must be the same size$",
        ),
        ({"faces": ["sq.png"] * 5 + ["gone.png"]}, r"^environment\.faces\[5\]: image file not found: .*gone\.png$"),
        ({"cross": "wide.png"}, r"^environment\.cross: .*wide\.png is 8x4, expected a 4:3 horizontal cross"),
        (
            {"cross": "cross.png", "colour_space": "srgb"},
            r"^environment\.colour_space: unknown key \(did you mean 'color_space'\?\)$",
        ),
        (
            {"cross": "cross.png", "color_space": "rgb"},
            r"^environment\.color_space: must be one of 'srgb', 'linear', got 'rgb'",
        ),
        ("sky.png", r"^environment: expected a table, got 'sky\.png'$"),
    ],
)
def test_environment_errors_name_field_and_value(tmp_path, spec, pattern):
    save_png(tmp_path / "sq.png", np.zeros((4, 4, 3)))
    save_png(tmp_path / "big.png", np.zeros((8, 8, 3)))
    save_png(tmp_path / "wide.png", np.zeros((4, 8, 3)))
    save_png(tmp_path / "cross.png", np.zeros((6, 8, 3)))
    with pytest.raises(SceneError, match=pattern):
        load_environment(spec, tmp_path)
