"""Visibility (vertex + setup + bin + raster) against independent oracles.

The oracle for which triangle is seen is trimesh's ray query through each pixel
centre (clreflect.reference.truth.trace); the oracle for exact coverage is a NumPy int64
evaluation of the same fixed-point edge functions with the top-left rule.
"""

import math

import numpy as np
import pytest
import trimesh

from clreflect import Camera, Light, Material, Object, RenderSettings, Scene
from clreflect.reference.truth import render_truth
from clreflect.scene import primitives
from clreflect.scene.model import Mesh
from tests.conftest import knob_variant, mesh_from_trimesh, quad_mesh

SUBPIXELS = 16  # RenderSettings().subpixel_bits = 4


def room(size=4.0):
    """Six inward-facing walls (cull back): a room to be seen from inside."""
    walls = []
    plane = primitives.plane((2 * size, 2 * size), subdivisions=3)
    for rot, pos in (
        ((0, 0, 0), (0, -size, 0)),
        ((180, 0, 0), (0, size, 0)),
        ((90, 0, 0), (0, 0, -size)),
        ((-90, 0, 0), (0, 0, size)),
        ((0, 0, -90), (-size, 0, 0)),
        ((0, 0, 90), (size, 0, 0)),
    ):
        walls.append(Object(plane, Material(color=(0.6, 0.6, 0.6)), position=pos, rotation=rot, name="wall"))
    return walls


def scene_closed_meshes(w=160, h=120):
    ico = mesh_from_trimesh(trimesh.creation.icosphere(2), "ico")
    box = mesh_from_trimesh(trimesh.creation.box((1.2, 0.8, 1.0)), "box")
    objs = (Object(ico, position=(-0.8, 0.1, 0)), Object(box, position=(1.0, -0.2, -0.5), rotation=(20, 35, 0)))
    return Scene(Camera((0.3, 0.8, 4.5), (0, 0, 0), width=w, height=h, fov_y=50), objs, (Light((3, 4, 5)),))


def scene_room_inside(w=160, h=120):
    ico = mesh_from_trimesh(trimesh.creation.icosphere(2), "ico")
    objs = tuple(room()) + (Object(ico, position=(0.5, -0.5, -1.0)),)
    return Scene(Camera((0, 0.5, 3.0), (0, 0, -1), width=w, height=h, fov_y=70), objs, (Light((0, 3, 0)),))


def scene_near_plane(w=160, h=120):
    """A floor and a box that cross the near plane and extend behind the camera."""
    floor = primitives.plane((20, 20), subdivisions=2)
    box = mesh_from_trimesh(trimesh.creation.box((1.0, 3.0, 8.0)), "long box")
    objs = (Object(floor, position=(0, -1, 0)), Object(box, position=(0.9, 0, 0.5)))
    cam = Camera((0, 0, 2.0), (0, -0.3, -2), width=w, height=h, fov_y=70, near=0.5)
    return Scene(cam, objs, (Light((0, 3, 0)),))


def scene_back_faces(w=160, h=120):
    """Back faces: an open box of two-sided quads next to a culled one seen from behind."""
    q = quad_mesh([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)])
    objs = (
        Object(q, Material(cull="none"), position=(-1.1, 0, 0), rotation=(0, 160, 0)),
        Object(q, Material(cull="back"), position=(1.1, 0, 0), rotation=(0, 160, 0)),
        Object(q, Material(cull="back"), position=(0, 0, -2)),
    )
    return Scene(Camera((0, 0, 4), (0, 0, 0), width=w, height=h, fov_y=60), objs, (Light((0, 0, 5)),))


def edge_distance_px(scene, truth):
    """Per pixel, the screen distance (pixels) from its centre to the nearest edge of the
    oracle's hit triangle (float64); inf for background."""
    cam = scene.camera
    verts = np.concatenate([o.world_positions() for o in scene.objects])
    base = np.cumsum([0] + [len(o.mesh.positions) for o in scene.objects])
    faces = np.concatenate([o.mesh.faces + base[i] for i, o in enumerate(scene.objects)])
    clip = np.c_[verts, np.ones(len(verts))] @ cam.clip_from_world.T
    tri = truth.tri_id.ravel()
    hit = tri >= 0
    out = np.full(tri.shape, np.inf)
    c = clip[faces[tri[hit]]]  # (n, 3, 4)
    w, h = cam.width, cam.height
    jj, ii = np.divmod(np.arange(w * h)[hit], w)
    p = np.stack([ii + 0.5, jj + 0.5], -1)
    # Edge lines in screen space from the homogeneous edge functions (exact for w < 0 too).
    hom = np.stack([c[..., 0], c[..., 1], c[..., 3]], -1)  # (n, 3, 3) rows (x, y, w)
    nx = 2 * p[:, 0] / w - 1
    ny = 1 - 2 * p[:, 1] / h
    q = np.stack([nx, ny, np.ones_like(nx)], -1)
    best = np.full(len(q), np.inf)
    for k in range(3):
        e = np.cross(hom[:, (k + 1) % 3], hom[:, (k + 2) % 3])  # e . (nx, ny, 1) = 0 on the edge
        grad = np.hypot(e[:, 0] * 2 / w, e[:, 1] * 2 / h)
        best = np.minimum(best, np.abs(np.einsum("ij,ij->i", e, q)) / np.maximum(grad, 1e-300))
    out[hit] = best
    return out.reshape(h, w)


@pytest.mark.parametrize("make_scene", [scene_closed_meshes, scene_room_inside, scene_near_plane, scene_back_faces])
def test01_visible_triangle_matches_ray_queries(renderer, make_scene):
    scene = make_scene()
    image = renderer.render(scene)
    truth = render_truth(scene, max_bounces=0)
    # Pixel centres closer than 0.1 px to a triangle edge are decided by snapping
    # (1/16 px) and by the oracle's float rounding: they are the "edge" pixels.
    interior = edge_distance_px(scene, truth) > 0.1
    # Surfaces nearer than the near plane are clipped away by design.
    beyond_near = ~(truth.depth < scene.camera.near * 1.001)
    both = (interior | (truth.tri_id < 0)) & beyond_near
    agree = (image.tri_id == truth.tri_id)[both]
    assert agree.mean() >= 0.999, f"{(~agree).sum()} of {agree.size} pixels disagree"
    hit = both & (truth.tri_id >= 0) & (image.tri_id == truth.tri_id)
    dist_truth = np.linalg.norm(truth.points - np.asarray(scene.camera.position), axis=-1)
    rel = np.abs(image.distance[hit] - dist_truth[hit]) / dist_truth[hit]
    assert rel.max() < 1e-4


def render_each_triangle(renderer, mesh, camera, cull="none"):
    """Coverage count per pixel: every triangle rendered alone, masks summed."""
    count = np.zeros((camera.height, camera.width), np.int32)
    for f in mesh.faces:
        one = Mesh(mesh.positions, mesh.normals, mesh.uvs, f[None], "one")
        image = renderer.render(Scene(camera, (Object(one, Material(cull=cull)),)))
        count += image.tri_id >= 0
    return count


def pixel_camera(w, h):
    """A camera whose z = 0 plane maps x in [0, w] to pixel columns and y in [0, -h] to rows
    (pixel (i, j) centre at world (i + 0.5, -(j + 0.5), 0))."""
    fov = 60.0
    dist = (h / 2) / math.tan(math.radians(fov / 2))
    return Camera((w / 2, -h / 2, dist), (w / 2, -h / 2, 0), width=w, height=h, fov_y=fov, near=1.0)


def test02_two_triangles_of_a_square_cover_15_and_10_pixels(renderer):
    cam = pixel_camera(9, 9)
    square = quad_mesh([(2, -7, 0), (7, -7, 0), (7, -2, 0), (2, -2, 0)])
    counts = []
    for f in square.faces:
        one = Mesh(square.positions, square.normals, square.uvs, f[None], "one")
        counts.append(int((renderer.render(Scene(cam, (Object(one),))).tri_id >= 0).sum()))
    assert sorted(counts) == [10, 15]


def test03_fan_and_grid_cover_every_pixel_exactly_once(renderer):
    cam = pixel_camera(24, 24)
    # A fan of 9 triangles around an off-grid centre and a 3x3 grid of quads, both
    # with vertices on awkward sub-pixel positions.
    rng = np.random.default_rng(7)
    centre = np.array([11.3, -12.7, 0])
    angles = np.sort(rng.uniform(0, 2 * np.pi, 9))
    rim = np.c_[centre[0] + 9.5 * np.cos(angles), centre[1] + 9.5 * np.sin(angles), np.zeros(9)]
    pts = np.vstack([centre, rim])
    faces = [[0, 1 + k, 1 + (k + 1) % 9] for k in range(9)]
    fan = Mesh(pts, np.tile((0, 0, 1.0), (10, 1)), np.zeros((10, 2)), faces, "fan")
    count = render_each_triangle(renderer, fan, cam)
    inside = render_scene_union(renderer, fan, cam)
    assert count.max() == 1 and (count == inside).all()

    gx = np.array([1.1, 7.37, 15.06, 22.9])
    gy = -np.array([0.7, 8.2, 13.55, 23.3])
    X, Y = np.meshgrid(gx, gy)
    pts = np.c_[X.ravel() + rng.uniform(-0.3, 0.3, 16), Y.ravel(), np.zeros(16)]
    faces = []
    for r in range(3):
        for c in range(3):
            a = r * 4 + c
            faces += [[a, a + 4, a + 5], [a, a + 5, a + 1]]
    grid = Mesh(pts, np.tile((0, 0, 1.0), (16, 1)), np.zeros((16, 2)), faces, "grid")
    count = render_each_triangle(renderer, grid, cam)
    assert count.max() == 1
    assert (count == render_scene_union(renderer, grid, cam)).all()


def render_scene_union(renderer, mesh, camera):
    return (renderer.render(Scene(camera, (Object(mesh, Material(cull="none")),))).tri_id >= 0).astype(np.int32)


def test04_closed_mesh_front_faces_cover_the_silhouette_once(renderer):
    cam = Camera((0.2, 0.3, 3.2), (0, 0, 0), width=48, height=40, fov_y=50)
    ico = mesh_from_trimesh(trimesh.creation.icosphere(1), "ico")
    count = render_each_triangle(renderer, ico, cam, cull="back")
    union = renderer.render(Scene(cam, (Object(ico),))).tri_id >= 0
    assert union.sum() > 300
    assert (count == union).all(), "cracks or double hits along shared edges"


def coverage_reference(pos_clip, w, h, bits=4):
    """Exact top-left coverage of one triangle (all w > 0) in int64: pixel mask (h, w)."""
    s = 1 << bits
    sx = (pos_clip[:, 0] / pos_clip[:, 3] * 0.5 + 0.5) * w
    sy = (0.5 - pos_clip[:, 1] / pos_clip[:, 3] * 0.5) * h
    v = np.stack([np.rint(sx * s), np.rint(sy * s)], -1).astype(np.int64)
    area = (v[1, 0] - v[0, 0]) * (v[2, 1] - v[0, 1]) - (v[2, 0] - v[0, 0]) * (v[1, 1] - v[0, 1])
    if area == 0:
        return np.zeros((h, w), bool)
    if area < 0:
        v = v[[0, 2, 1]]
    jj, ii = np.mgrid[0:h, 0:w]
    px, py = ii * s + s // 2, jj * s + s // 2
    inside = np.ones((h, w), bool)
    for a, b in ((1, 2), (2, 0), (0, 1)):
        A = v[a, 1] - v[b, 1]
        B = v[b, 0] - v[a, 0]
        e = A * (px - v[a, 0]) + B * (py - v[a, 1])
        top_left = A > 0 or (A == 0 and B > 0)
        inside &= (e >= 0) if top_left else (e > 0)
    return inside


def test05_random_triangles_match_exact_fixed_point_coverage(renderer):
    rng = np.random.default_rng(3)
    cam = Camera((0, 0, 3), (0, 0, 0), width=40, height=32, fov_y=60)
    for _ in range(25):
        tri = np.c_[rng.uniform(-1.6, 1.6, (3, 2)), rng.uniform(-1, 1, 3)]
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        mesh = Mesh(tri, np.tile(n / np.linalg.norm(n), (3, 1)), np.zeros((3, 2)), [[0, 1, 2]], "tri")
        got = renderer.render(Scene(cam, (Object(mesh, Material(cull="none")),))).tri_id >= 0
        clip = np.c_[tri, np.ones(3)] @ cam.clip_from_world.T
        want = coverage_reference(clip.astype(np.float32).astype(np.float64), cam.width, cam.height)
        assert (got == want).mean() >= 0.998, "coverage differs from the exact fixed-point rule"


def test06_tile_size_does_not_change_the_image(renderer_of):
    """Tiles of 16 and of 8 pixels (in bins of 4 x 4 tiles: tests/conftest.py's variant, which
    changes other knobs too and is built once for the session)."""
    scene = scene_room_inside(72, 56)
    a = renderer_of(RenderSettings()).render(scene)
    small_tiles = knob_variant(tile_log2=3, bin_tiles_log2=2)
    assert RenderSettings().tile_log2 == 4
    b = renderer_of(small_tiles).render(scene)
    assert (a.tri_id == b.tri_id).all()
    assert np.array_equal(a.rgb, b.rgb)


def test07_near_clipped_shared_edge_is_covered_once(renderer):
    """Regression: two triangles clipped by the near plane along their shared edge once
    computed the clipped point from opposite ends and double-covered a pixel."""
    e = 53.762336658475235
    floor = Mesh(
        [(-e, 0, -e), (e, 0, -e), (e, 0, e), (-e, 0, e)],
        np.tile((0, 1.0, 0), (4, 1)),
        np.zeros((4, 2)),
        [[0, 3, 2], [0, 2, 1]],
        "floor",
    )
    cam = Camera(
        (0.0032965716292974036, 0.07418018637500093, -0.0031105954707821093),
        (0.0855786782377148, -0.40293389297808724, 0.5540501407850421),
        width=64,
        height=48,
        fov_y=60,
        near=0.005376233665847523,
        far=537.6,
    )
    count = render_each_triangle(renderer, floor, cam, cull="back")
    assert count.max() == 1
    assert (count == (renderer.render(Scene(cam, (Object(floor),))).tri_id >= 0)).all()
