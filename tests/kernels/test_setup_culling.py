"""Back-face culling uses the snapped integer area, the same numbers the coverage test uses.

A sub-pixel sliver that is back-facing in float and front-facing once its vertices snap to
the 1/16-pixel grid must be drawn: its neighbours' snapped edges leave the pixel centres
inside it to it alone. Culled on the float determinant it left a hole through closed meshes
(one pixel of a 100k-triangle scan; 491 of its triangles flip on snapping). The oracle is a
NumPy int64 evaluation of the snapped edge functions with the top-left rule."""

import numpy as np
import pytest

from clreflect import Material, Object, Scene
from clreflect.scene.model import Mesh
from tests.kernels.test_raster import pixel_camera

SUBPIXELS = 16
W, H = 22, 16
# The sheet's rectangle and a sliver A, B, C across it (screen pixels, y down). In float, C lies
# 0.002 px below the line AB, so the sheet folds over and the sliver A, B, C is back-facing;
# snapped, C lies above the snapped line AB and the sliver is front-facing, owning the pixel
# centre (12.5, 6.5). Every coordinate is at least 0.1/16 px from a rounding tie, so the
# device's float32 transform snaps exactly as the float64 oracle does.
X_LEFT, X_RIGHT, Y_TOP, Y_BOTTOM = 1.3, 20.7, 1.2, 14.8
A = (X_LEFT, 4.31174786)
B = (X_RIGHT, 8.10126798)
C = (11.85279442, 6.38585102)


def sheet_faces():
    """Screen points and faces (counter-clockwise seen from the camera) of the folded sheet:
    the part above the chain A-C-B, the part below the segment A-B, and the sliver between."""
    pts = [(X_LEFT, Y_TOP), (X_RIGHT, Y_TOP), (X_RIGHT, Y_BOTTOM), (X_LEFT, Y_BOTTOM), A, B, C]
    tl, tr, br, bl, a, b, c = range(7)
    # Screen y points down, so counter-clockwise from the camera is clockwise on screen.
    faces = [(tl, a, c), (tl, c, tr), (tr, c, b), (a, bl, br), (a, br, b), (a, b, c)]
    return np.array(pts, float), np.array(faces)


def closed_slab(camera, depth=3.0):
    """The sheet at z = 0, a back `depth` further along the eye rays (its boundary at the same
    screen points, a fan without the sliver, facing away) and side walls joining them: a
    closed, consistently oriented mesh."""
    screen, front = sheet_faces()
    eye = np.asarray(camera.position)
    on_plane = np.c_[screen[:, 0], -screen[:, 1], np.zeros(len(screen))]
    behind = eye + (on_plane - eye) * (1.0 + depth / eye[2])
    n = len(screen)
    tl, tr, br, bl, a, b = range(6)
    back_fan = ((a, bl, br), (a, br, b), (a, b, tr), (a, tr, tl))  # as the front would wind them
    faces = [tuple(f) for f in front] + [(f[0] + n, f[2] + n, f[1] + n) for f in back_fan]
    for i, j in ((0, 4), (4, 3), (3, 2), (2, 5), (5, 1), (1, 0)):  # the boundary, walked as the front faces do
        faces += [(j, i, i + n), (j, i + n, j + n)]
    positions = np.r_[on_plane, behind]
    normals = np.tile((0, 0, 1.0), (2 * n, 1))
    return Mesh(positions, normals, np.zeros((2 * n, 2)), faces, "slab")


def snapped(camera, positions):
    """Float64 screen positions of world points, snapped to int64 subpixels."""
    clip = np.c_[positions, np.ones(len(positions))] @ camera.clip_from_world.T
    sx = (clip[:, 0] / clip[:, 3] * 0.5 + 0.5) * camera.width
    sy = (0.5 - clip[:, 1] / clip[:, 3] * 0.5) * camera.height
    return np.stack([np.rint(sx * SUBPIXELS), np.rint(sy * SUBPIXELS)], -1).astype(np.int64), np.c_[sx, sy]


def twice_area(v):
    return (v[1, 0] - v[0, 0]) * (v[2, 1] - v[0, 1]) - (v[2, 0] - v[0, 0]) * (v[1, 1] - v[0, 1])


def covered(v):
    """Top-left coverage of pixel centres by the snapped triangle v (3, 2) int64, either winding."""
    if twice_area(v) < 0:
        v = v[[0, 2, 1]]
    jj, ii = np.mgrid[0:H, 0:W]
    px, py = ii * SUBPIXELS + SUBPIXELS // 2, jj * SUBPIXELS + SUBPIXELS // 2
    inside = np.ones((H, W), bool)
    for a, b in ((1, 2), (2, 0), (0, 1)):
        ea, eb = v[a, 1] - v[b, 1], v[b, 0] - v[a, 0]
        e = ea * (px - v[a, 0]) + eb * (py - v[a, 1])
        top_left = ea > 0 or (ea == 0 and eb > 0)
        inside &= (e >= 0) if top_left else (e > 0)
    return inside


def front_coverage(camera, mesh, facing):
    """Per pixel, how many triangles `facing` ("snapped" or "float") calls front-facing cover it."""
    v, s = snapped(camera, mesh.positions.astype(np.float64))
    count = np.zeros((H, W), np.int64)
    for f in mesh.faces:
        area = twice_area(v[f]) if facing == "snapped" else twice_area(s[f])
        if area < 0 and twice_area(v[f]) != 0:  # y down: counter-clockwise from the front is < 0
            count += covered(v[f])
    return count


def inside_rectangle():
    jj, ii = np.mgrid[0:H, 0:W]
    return (ii + 0.5 > X_LEFT) & (ii + 0.5 < X_RIGHT) & (jj + 0.5 > Y_TOP) & (jj + 0.5 < Y_BOTTOM)


def test01_the_constructed_sliver_flips_on_snapping_and_owns_a_pixel_centre():
    camera = pixel_camera(W, H)
    mesh = closed_slab(camera)
    edges = {(int(f[k]), int(f[(k + 1) % 3])) for f in mesh.faces for k in range(3)}
    assert len(edges) == 3 * mesh.num_tris and all((b, a) in edges for a, b in edges), "not closed"
    v, s = snapped(camera, mesh.positions.astype(np.float64))
    sliver = mesh.faces[5]
    assert twice_area(s[sliver]) > 0 > twice_area(v[sliver])  # back in float, front snapped
    assert covered(v[sliver])[6, 12]
    # The float rule leaves that pixel to no front face: the hole (to the background) this test
    # guards against.
    assert front_coverage(camera, mesh, "float")[6, 12] == 0
    want = front_coverage(camera, mesh, "snapped")
    assert (want == inside_rectangle()).all(), "the snapped rule covers the slab once"


def render_each_triangle(renderer, mesh, camera):
    count = np.zeros((camera.height, camera.width), np.int64)
    for f in mesh.faces:
        one = Mesh(mesh.positions, mesh.normals, mesh.uvs, f[None], "one")
        count += renderer.render(Scene(camera, (Object(one),))).tri_id >= 0
    return count


def test02_a_closed_mesh_with_a_flipping_sliver_covers_every_pixel_exactly_once(renderer):
    camera = pixel_camera(W, H)
    mesh = closed_slab(camera)
    count = render_each_triangle(renderer, mesh, camera)
    assert (count == front_coverage(camera, mesh, "snapped")).all()
    assert (count == inside_rectangle()).all()
    whole = renderer.render(Scene(camera, (Object(mesh),))).tri_id
    assert ((whole >= 0) == inside_rectangle()).all(), "a hole through the closed mesh"
    assert whole[6, 12] == 5


def test03_a_sliver_that_snaps_to_a_back_face_is_culled(renderer):
    """The reverse case: the same triangle wound the other way is front-facing in float and
    back-facing once snapped; culled by the snapped area it draws nothing, two-sided it draws
    its snapped pixels."""
    camera = pixel_camera(W, H)
    screen, faces = sheet_faces()
    pts = np.c_[screen[:, 0], -screen[:, 1], np.zeros(len(screen))]
    reverse = Mesh(pts, np.tile((0, 0, 1.0), (len(pts), 1)), np.zeros((len(pts), 2)), [faces[5][::-1]], "sliver")
    v, s = snapped(camera, pts)
    assert twice_area(s[faces[5][::-1]]) < 0 < twice_area(v[faces[5][::-1]])
    assert not (renderer.render(Scene(camera, (Object(reverse),))).tri_id >= 0).any()
    two_sided = renderer.render(Scene(camera, (Object(reverse, Material(cull="none")),))).tri_id >= 0
    assert (two_sided == covered(v[faces[5]])).all() and two_sided.sum() >= 1


def away_from_ties(screen):
    """Screen points moved by 0.1 subpixel where they lie within 0.05 subpixel of a rounding tie,
    so that the device's float32 projection snaps them as float64 does."""
    frac = screen * SUBPIXELS - np.floor(screen * SUBPIXELS)
    return screen + np.where(np.abs(frac - 0.5) < 0.05, 0.1 / SUBPIXELS, 0.0)


def records_kept(camera, positions, faces):
    """The float64 oracle of which triangles keep their record: the snapped area front-facing
    (twice_area < 0, y down) and the snapped box holding a pixel centre; and the areas."""
    v, _ = snapped(camera, positions)
    areas = np.array([twice_area(v[f]) for f in faces])
    want = []
    for f, area in zip(faces, areas):
        lo, hi = v[f].min(0) - SUBPIXELS // 2, v[f].max(0) - SUBPIXELS // 2
        x0, y0 = np.maximum(-((-lo) // SUBPIXELS), 0)
        x1, y1 = np.minimum(hi // SUBPIXELS, (camera.width - 1, camera.height - 1))
        want.append(area < 0 and x0 <= x1 and y0 <= y1)
    return np.array(want), areas


def test04_the_early_back_face_exit_keeps_every_record_the_snapped_area_keeps(renderer):
    """Back faces that need no clipping are culled before the divide where their area exceeds
    what snapping can change (setup.cl, clearly_back); the records must be those of the snapped
    test alone. Slivers a fraction of a subpixel from degenerate, both windings, among clearly
    front and back triangles: the record of a triangle is kept exactly where its snapped area
    is front-facing and its snapped box holds a pixel centre (float64 oracle)."""
    rng = np.random.default_rng(15)
    w, h, n = 64, 48, 600
    camera = pixel_camera(w, h)
    a = rng.uniform(4, [w - 4, h - 4], (n, 2))
    direction = rng.normal(size=(n, 2))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    b = a + direction * rng.uniform(2, 20, (n, 1))
    # The apex off the edge's midpoint: slivers within +-0.2 subpixel for half, up to 3 px for the rest.
    offset = np.where(rng.random(n) < 0.5, rng.uniform(-0.2, 0.2, n) / SUBPIXELS, rng.uniform(-3, 3, n))
    c = (a + b) / 2 + offset[:, None] * np.c_[-direction[:, 1], direction[:, 0]]
    screen = away_from_ties(np.stack([a, b, c], 1).reshape(-1, 2))
    positions = np.c_[screen[:, 0], -screen[:, 1], np.zeros(len(screen))]
    faces = np.arange(3 * n).reshape(n, 3)
    mesh = Mesh(positions, np.tile((0, 0, 1.0), (3 * n, 1)), np.zeros((3 * n, 2)), faces, "slivers")
    want, areas = records_kept(camera, positions, faces)
    assert (areas > 0).sum() > 100 and (np.abs(areas) < 4 * SUBPIXELS).sum() > 100, "too few back faces or slivers"
    renderer.render(Scene(camera, (Object(mesh),)))
    boxes = renderer.pipeline.read_record_boxes(n)
    kept = boxes[:, 0] <= boxes[:, 2]
    assert np.array_equal(kept, want), np.flatnonzero(kept != want)[:10]


@pytest.mark.parametrize("path", ["fitted", "scalar"])
def test05_tiny_tilted_back_faces_keep_the_records_of_the_snapped_area(renderer, renderer_of, path):
    """The early exit's bound of the determinant's rounding (CLR_DET_ROUNDING, 3.3 times the
    float error) where it matters: triangles of a fraction of a pixel to a few pixels, tilted in
    depth, whose determinant is a small difference of large terms (a fine mesh's back faces, the
    mirror ball's of `heavy`). Half wound each way; the record of a triangle is kept exactly where
    its snapped area is front-facing and its snapped box holds a pixel centre (float64 oracle),
    on the lane path (fitted) and the scalar path. Fails with the bound below the rounding it
    bounds (CLR_DET_ROUNDING -1e-4: front faces culled)."""
    from clreflect import RenderSettings

    r = renderer if path == "fitted" else renderer_of(RenderSettings())
    rng = np.random.default_rng(187)
    w, h, n = 64, 48, 1500
    camera = pixel_camera(w, h)
    a = rng.uniform(2, [w - 2, h - 2], (n, 2))
    size = np.exp(rng.uniform(np.log(0.3), np.log(4.0), (n, 1)))
    screen = a[:, None, :] + size[:, None] * rng.normal(size=(n, 3, 2))
    screen = away_from_ties(screen.reshape(-1, 2))
    # Along each corner's eye ray, up to 30 units behind or 20 in front of the z = 0 plane: the
    # same screen points on triangles tilted in depth.
    eye = np.asarray(camera.position)
    on_plane = np.c_[screen[:, 0], -screen[:, 1], np.zeros(len(screen))]
    depth = rng.uniform(-20.0, 30.0, (len(screen), 1))
    positions = eye + (on_plane - eye) * (1.0 + depth / eye[2])
    faces = np.arange(3 * n).reshape(n, 3)
    mesh = Mesh(positions, np.tile((0, 0, 1.0), (3 * n, 1)), np.zeros((3 * n, 2)), faces, "tiny")
    want, areas = records_kept(camera, positions, faces)
    assert (areas > 0).sum() > 500 and want.sum() > 300, "too few back faces or drawn front faces"
    r.render(Scene(camera, (Object(mesh),)))
    boxes = r.pipeline.read_record_boxes(n)
    kept = boxes[:, 0] <= boxes[:, 2]
    assert np.array_equal(kept, want), np.flatnonzero(kept != want)[:10]
