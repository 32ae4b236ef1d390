"""Precision limits of the fixed-point rasterizer, stated in clreflect.scene.model and docs/testing.md:
exact top-left coverage up to the 8192-pixel viewport, vertices anywhere in front of the eye
(guard-band clipping), near-plane clipping up to MAX_NEAR_CLIP_RANGE x near, and refusals
beyond. Property-based tests use a fixed, derandomized hypothesis profile."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from clreflect import Camera, Material, Object, Scene
from clreflect.scene import model as scene_mod
from clreflect.scene.model import MAX_NEAR_CLIP_RANGE, MAX_VIEWPORT, Mesh, SceneError
from clreflect.studies import stability
from tests.kernels.test_raster import coverage_reference

SUBPIXELS = 16
GUARD = 8192
PROFILE = settings(
    derandomize=True,
    max_examples=40,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def triangle_scene(camera, view_points, cull="none"):
    """One triangle given in the camera's view space (-Z forward)."""
    world = np.c_[view_points, np.ones(3)] @ camera.world_from_view.T
    n = np.cross(world[1, :3] - world[0, :3], world[2, :3] - world[0, :3])
    n = n / max(np.linalg.norm(n), 1e-300)
    mesh = Mesh(world[:, :3], np.tile(n, (3, 1)), np.zeros((3, 2)), [[0, 1, 2]], "tri")
    return Scene(camera, (Object(mesh, Material(cull=cull)),))


def view_point(camera, sub_x, sub_y, w):
    """The view-space point at depth w whose snapped screen position is (sub_x, sub_y) / 16 px,
    a quarter subpixel off the rounding boundary so float32 transforms cannot change the snap."""
    sx, sy = (sub_x + 0.25) / SUBPIXELS, (sub_y + 0.25) / SUBPIXELS
    nx, ny = 2 * sx / camera.width - 1, 1 - 2 * sy / camera.height
    t = math.tan(math.radians(camera.fov_y) / 2)
    return (nx * w * t * camera.width / camera.height, ny * w * t, -w)


def coordinate(size):
    """Subpixel coordinates near a viewport edge of `size` px, or anywhere in the guard band."""
    near_view = st.integers(-2 * size * SUBPIXELS, 3 * size * SUBPIXELS)
    band = st.integers(-(GUARD - 1) * SUBPIXELS, (size + GUARD - 1) * SUBPIXELS)
    return st.one_of(near_view, near_view, band)


@st.composite
def cameras(draw):
    pos = draw(st.tuples(*[st.floats(-100, 100)] * 3))
    direction = draw(st.tuples(*[st.floats(-1, 1)] * 3))
    assume(np.linalg.norm(direction) > 0.1 and np.linalg.norm(np.cross(direction, (0, 1, 0))) > 0.05)
    return Camera(
        pos,
        tuple(np.add(pos, direction)),
        width=draw(st.integers(1, 48)),
        height=draw(st.integers(1, 40)),
        fov_y=draw(st.floats(20, 120)),
        near=0.05,
        far=1e4,
    )


@PROFILE
@given(data=st.data())
def test01_random_triangles_within_the_guard_band_match_exact_int64_coverage(renderer, data):
    cam = data.draw(cameras())
    pts = [
        view_point(
            cam, data.draw(coordinate(cam.width)), data.draw(coordinate(cam.height)), data.draw(st.floats(0.5, 500))
        )
        for _ in range(3)
    ]
    scene = triangle_scene(cam, np.array(pts))
    got = renderer.render(scene).tri_id >= 0
    clip = np.c_[scene.objects[0].world_positions(), np.ones(3)] @ cam.clip_from_world.T
    want = coverage_reference(clip, cam.width, cam.height)
    assert (got == want).all(), f"{(got != want).sum()} pixels differ"


@PROFILE
@given(data=st.data())
def test02_random_triangles_crossing_the_near_plane_and_the_guard_band_match_float64_rays(renderer, data):
    cam = data.draw(cameras())
    # View-space vertices up to 1e4 x near away, some behind the eye, some far off-screen.
    pts = np.array(
        [
            [data.draw(st.floats(-1, 1)) * r, data.draw(st.floats(-1, 1)) * r, data.draw(st.floats(-1, 0.3)) * r]
            for r in (data.draw(st.floats(0.02, 500)) for _ in range(3))
        ]
    )
    assume(np.linalg.norm(np.cross(pts[1] - pts[0], pts[2] - pts[0])) > 1e-6)
    scene = triangle_scene(cam, pts)
    check = stability.raster_check(renderer, scene)
    assert (check["wrong"], check["nonfinite"]) == (0, 0), check


def test03_largest_viewport_a_full_width_sliver_is_exact(renderer):
    with pytest.raises(SceneError, match=r"camera\.width: must be in \[1, 8192\], got 8193"):
        Camera(width=MAX_VIEWPORT + 1, height=4)
    cam = Camera((0, 0, 5), (0, 0, 0), width=MAX_VIEWPORT, height=3, fov_y=10)
    # A sliver from the left edge to the right edge, under a pixel high.
    pts = np.array(
        [
            view_point(cam, -40, 8, 2.0),
            view_point(cam, MAX_VIEWPORT * SUBPIXELS + 40, 20, 3.0),
            view_point(cam, MAX_VIEWPORT * SUBPIXELS + 37, 31, 1.0),
        ]
    )
    scene = triangle_scene(cam, pts)
    got = renderer.render(scene).tri_id >= 0
    clip = np.c_[scene.objects[0].world_positions(), np.ones(3)] @ cam.clip_from_world.T
    want = coverage_reference(clip, cam.width, cam.height)
    assert want.sum() > 2000 and (got == want).all()


def test04_a_quad_far_beyond_the_guard_band_covers_every_pixel_exactly_once(renderer):
    cam = Camera((0, 0, 0), (0, 0, -1), width=40, height=30, fov_y=60)
    d = 1e6 * 2 * math.tan(math.radians(30)) / 30  # 1e6 pixels at distance 1
    count = np.zeros((30, 40), int)
    corners = np.array([(-d, -1.3 * d, -1), (1.1 * d, -d, -1), (d, 0.9 * d, -1), (-0.8 * d, d, -1)])
    for face in ([0, 1, 2], [0, 2, 3]):
        count += renderer.render(triangle_scene(cam, corners[face], cull="back")).tri_id >= 0
    assert (count == 1).all()


def test05_vertices_a_million_units_away_and_one_close_to_the_eye(renderer):
    # A wall 1e6 units away filling the view, and a triangle from near the eye to 1e6 away.
    cam = Camera((3e5, -2e5, 1e5), (3e5, -2e5, 0), width=32, height=24, fov_y=60, near=1.0, far=1e7)
    far_wall = np.array([(-3e6, -3e6, -1e6), (3e6, -3e6, -1e6), (0, 3e6, -1e6)])
    assert (renderer.render(triangle_scene(cam, far_wall)).tri_id >= 0).all()
    # World space is float32: near the eye, coverage is exact while the eye stays near the
    # origin (an eye at 1e6 would carry 1e6 * 2^-24 = 0.06 units of error into every vertex).
    cam = Camera((10.0, 20.0, 30.0), (10.0, 20.0, 0), width=32, height=24, fov_y=60, near=0.05)
    spear = np.array([(-0.3, -0.2, -2.0), (0.4, -0.3, -2.0), (50.0, 4e3, -1e6)])
    check = stability.raster_check(renderer, triangle_scene(cam, spear))
    assert check["wrong"] == 0 and check["pixels"] > 500


def test06_geometry_beyond_the_near_clip_range_is_refused_with_the_fix(renderer):
    ok = stability.coordinate_range_scene(1e4, 32, 24)
    assert stability.raster_check(renderer, ok)["wrong"] == 0
    cam = ok.camera
    e = 2 * MAX_NEAR_CLIP_RANGE * cam.near
    floor = Mesh(
        [(-e, 0, -e), (e, 0, -e), (e, 0, e), (-e, 0, e)],
        np.tile((0, 1.0, 0), (4, 1)),
        np.zeros((4, 2)),
        [[0, 3, 2], [0, 2, 1]],
        "floor",
    )
    with pytest.raises(
        SceneError,
        match=r"^camera\.near: triangles crossing the near plane reach [0-9.e+]+ "
        r"units from the eye, more than 100000 x near = 5000; raise near to "
        r"at least [0-9.]+ or split those triangles$",
    ):
        Scene(cam, (Object(floor),))
    # The same floor split into small tiles is accepted: only near-crossing triangles count.
    assert scene_mod.near_clip_reach(Scene(cam, (Object(floor, position=(0, 0, -3 * e)),))) == 0.0


def test07_triangle_limit_names_the_mesh(monkeypatch):
    monkeypatch.setattr(scene_mod, "MAX_TRIS", 1)
    with pytest.raises(SceneError, match=r"^two: 2 triangles, more than the limit of 1$"):
        Mesh(np.eye(4, 3), np.tile((0, 0, 1.0), (4, 1)), np.zeros((4, 2)), [[0, 1, 2], [1, 2, 3]], "two")
    one = Mesh(np.eye(3), np.tile((0, 0, 1.0), (3, 1)), np.zeros((3, 2)), [[0, 1, 2]], "one")
    with pytest.raises(SceneError, match=r"^scene: 2 triangles, more than the limit of 1$"):
        Scene(Camera(), (Object(one), Object(one)))


def test08_a_centre_a_fraction_of_a_subpixel_from_the_near_clipped_edge_is_left_to_snapping(renderer):
    """test02's shrunk case for hypothesis seed 1: two corners on the eye plane (w = 0), the
    triangle's plane 0.0074 from the eye, closer than near = 0.05. Not a clipping bug: the
    near plane cuts the triangle where w = near (no division by w = 0), and float64 clipping
    and snapping leave pixel (18, 5) out exactly as the device does; its centre lies 0.0016 px
    from the edge the near plane adds, which the snapped clip vertices (up to 1/32 px off)
    decide. The float64 rays' oracle had left such centres unambiguous (its near tolerance was a
    depth band of 0.1 % of near, a few thousandths of a pixel wide here), now it measures the
    near-clipped edge in pixels as it does the others (stability.reference_visibility)."""
    cam = Camera((0, 0, 0), (0, 0, 1), width=6, height=20, fov_y=82, near=0.05, far=1e4)
    scene = triangle_scene(cam, np.array([(0.25, 1, 0), (0, -4, -4), (0.0078125, 0, 0)]))
    clip = np.c_[scene.objects[0].world_positions(), np.ones(3)] @ cam.clip_from_world.T
    assert (clip[[0, 2], 3] == 0).all() and clip[1, 3] > 0
    # The near-clipped edge: the two points where the edges from corner 1 reach w = near.
    ends = [clip[1] + (clip[k] - clip[1]) * (clip[1, 3] - cam.near) / (clip[1, 3] - clip[k, 3]) for k in (0, 2)]
    (x0, y0), (x1, y1) = [((p[0] / p[3] + 1) * cam.width / 2, (1 - p[1] / p[3]) * cam.height / 2) for p in ends]
    cx, cy = 5.5, 18.5
    distance = abs((x1 - x0) * (cy - y0) - (y1 - y0) * (cx - x0)) / math.hypot(x1 - x0, y1 - y0)
    assert distance < 0.5 / SUBPIXELS
    ref = stability.reference_visibility(scene)
    assert ref["tri_id"][18, 5] == 0 and ref["ambiguous"][18, 5]
    check = stability.raster_check(renderer, scene)
    assert (check["wrong"], check["holes"], check["nonfinite"]) == (0, 0, 0), check
