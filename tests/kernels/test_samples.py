"""Multisampling (samples.cl): sample coverage against an exact int64 reference of the same
fixed-point rule, watertightness per sample, the resolve, and edges against the box-filtered truth."""

import numpy as np
import pytest

from clreflect import Camera, Light, Material, Mesh, Object, Renderer, Scene, Texture
from clreflect.reference import accuracy
from clreflect.reference.truth import render_truth
from clreflect.scene import primitives

from .test_raster import pixel_camera

# Direct3D's standard sample positions in 1/16 pixel from the centre (x right, y down).
D3D_SAMPLES = {
    4: [(-2, -6), (6, -2), (-6, 2), (2, 6)],
    8: [(1, -3), (-1, 3), (5, 1), (-3, -5), (-5, 5), (-7, -1), (3, 7), (7, -7)],
}


# The session's fitted settings at 4 and 8 samples: the programs that a scene asking for them
# (test05, bench sweep's and quality's candidates) builds too.
@pytest.fixture(scope="module")
def msaa4(renderer_with):
    return renderer_with(samples=4)


@pytest.fixture(scope="module")
def msaa8(renderer_with):
    return renderer_with(samples=8)


def sample_ids(renderer, n):
    """The last frame's (n, H, W) triangle id of each sample of each main-view pixel."""
    cam = renderer.pipeline.packed.views[0]
    ids = renderer.pipeline._read("vis_samples", n * cam.width * cam.height, np.int32)
    return ids.reshape(n, cam.height, cam.width)


def sample_coverage_reference(pos_clip, w, h, offset16, bits=4):
    """Exact top-left coverage of one triangle (all w > 0) at the sample `offset16` (1/16 px) of
    every pixel, in int64: mask (h, w)."""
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
    px = ii * s + s // 2 + (offset16[0] * s >> 4)
    py = jj * s + s // 2 + (offset16[1] * s >> 4)
    inside = np.ones((h, w), bool)
    for a, b in ((1, 2), (2, 0), (0, 1)):
        A = v[a, 1] - v[b, 1]
        B = v[b, 0] - v[a, 0]
        e = A * (px - v[a, 0]) + B * (py - v[a, 1])
        top_left = A > 0 or (A == 0 and B > 0)
        inside &= (e >= 0) if top_left else (e > 0)
    return inside


@pytest.mark.parametrize("n", (4, 8))
def test01_samples_match_the_exact_fixed_point_rule(msaa4, msaa8, n):
    renderer = {4: msaa4, 8: msaa8}[n]
    rng = np.random.default_rng(5)
    cam = Camera((0, 0, 3), (0, 0, 0), width=40, height=32, fov_y=60)
    for k in range(20):
        # Large triangles, and small ones that may cover samples but no pixel centre.
        spread = 1.6 if k % 2 else 0.03
        centre = rng.uniform(-1.2, 1.2, 2)
        tri = np.c_[centre + rng.uniform(-spread, spread, (3, 2)), rng.uniform(-1, 1, 3) * spread]
        normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        mesh = Mesh(tri, np.tile(normal / np.linalg.norm(normal), (3, 1)), np.zeros((3, 2)), [[0, 1, 2]], "tri")
        renderer.render(Scene(cam, (Object(mesh, Material(cull="none")),)))
        got = sample_ids(renderer, n) >= 0
        clip = (np.c_[tri, np.ones(3)] @ cam.clip_from_world.T).astype(np.float32).astype(np.float64)
        for s, offset in enumerate(D3D_SAMPLES[n]):
            want = sample_coverage_reference(clip, cam.width, cam.height, offset)
            assert (got[s] == want).mean() >= 0.998, (k, s)


def test02_a_fan_covers_every_sample_exactly_once(msaa4):
    cam = pixel_camera(24, 24)
    rng = np.random.default_rng(11)
    centre = np.array([11.3, -12.7, 0])
    angles = np.sort(rng.uniform(0, 2 * np.pi, 9))
    rim = np.c_[centre[0] + 9.5 * np.cos(angles), centre[1] + 9.5 * np.sin(angles), np.zeros(9)]
    pts = np.vstack([centre, rim])
    faces = [[0, 1 + k, 1 + (k + 1) % 9] for k in range(9)]
    count = np.zeros((4, 24, 24), np.int32)
    for f in faces:
        one = Mesh(pts, np.tile((0, 0, 1.0), (10, 1)), np.zeros((10, 2)), [f], "one")
        msaa4.render(Scene(cam, (Object(one, Material(cull="none")),)))
        count += sample_ids(msaa4, 4) >= 0
    fan = Mesh(pts, np.tile((0, 0, 1.0), (10, 1)), np.zeros((10, 2)), faces, "fan")
    msaa4.render(Scene(cam, (Object(fan, Material(cull="none")),)))
    union = sample_ids(msaa4, 4) >= 0
    assert count.max() == 1 and (count == union).all() and union.sum() > 400


def plain_scene(width=160, height=120):
    """Untextured, lit objects on a floor: the edges are geometric only (no texture detail that
    multisampling, which shades once per triangle, leaves as it is)."""
    objects = (
        Object(primitives.plane((8, 8)), Material(color=(0.6, 0.6, 0.55)), name="floor"),
        Object(
            primitives.box((1, 1, 1)),
            Material(color=(0.9, 0.2, 0.1)),
            position=(-1.2, 0.5, 0),
            rotation=(0, 30, 0),
            name="red",
        ),
        Object(
            primitives.box((0.6, 1.6, 0.6)),
            Material(color=(0.1, 0.3, 0.9)),
            position=(0.9, 0.8, -0.6),
            rotation=(0, -20, 0),
            name="blue",
        ),
        Object(
            primitives.sphere(0.6, 48, 24),
            Material(color=(0.2, 0.8, 0.3), specular=(0.3, 0.3, 0.3)),
            position=(0.2, 0.6, 1.0),
            name="ball",
        ),
    )
    cam = Camera(position=(0.5, 2.2, 4.5), target=(0, 0.6, 0), width=width, height=height, fov_y=45)
    return Scene(cam, objects, lights=(Light((3, 5, 4)),), ambient=(0.15, 0.15, 0.15))


def test03_pixels_of_one_triangle_are_shaded_as_with_one_sample(renderer, msaa4):
    scene = plain_scene()
    single = renderer.render(scene).rgb
    multi = msaa4.render(scene)
    ids = sample_ids(msaa4, 4)
    one = (ids == multi.tri_id[None]).all(0)
    assert one.mean() > 0.9
    np.testing.assert_array_equal(multi.rgb[one], single[one])
    assert not np.array_equal(multi.rgb[~one], single[~one])


def test04_edges_against_the_box_filtered_truth(renderer, msaa4, msaa8):
    scene = plain_scene()
    truth = render_truth(scene, samples=4)
    edges = {
        n: accuracy.image_error(r.render(scene).rgb, truth)["edges"]["mae"]
        for n, r in ((1, renderer), (4, msaa4), (8, msaa8))
    }
    assert edges[4] <= 0.5 * edges[1], edges
    assert edges[8] < edges[4], edges


def test05_the_scene_asks_for_its_samples(renderer, msaa4):
    import dataclasses

    scene = plain_scene(48, 36)
    own = Renderer()
    np.testing.assert_array_equal(own.render(dataclasses.replace(scene, samples=4)).rgb, msaa4.render(scene).rgb)
    assert own.pipeline.settings.samples == 4 and own.settings.samples == 1


def ramp_texture(size=64):
    """A clamped texture whose bilinear lookup is linear in uv inside [0.5, size - 0.5] texels:
    red = u's texel column / (size - 1), green = v's texel row from the bottom / (size - 1)."""
    ramp = np.arange(size) / (size - 1.0)
    texels = np.zeros((size, size, 3), np.float32)
    texels[..., 0] = ramp[None, :]
    texels[..., 1] = ramp[::-1, None]
    texels[..., 2] = 0.5
    return Texture(texels, wrap="clamp", name="ramp")


def ramp_value(uv, size=64):
    """The ramp texture's bilinear value at uv (n, 2), in float64."""
    red = (uv[:, 0] * size - 0.5) / (size - 1)
    green = (uv[:, 1] * size - 0.5) / (size - 1)
    return np.stack([red, green, np.full(len(uv), 0.5)], -1)


def ray_triangle(origin, dirs, tri):
    """Distances t (inf where missed) and barycentrics (n, 3) of rays against one triangle, in
    float64 (both sides; barycentrics of the plane hit even where t is inf)."""
    e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
    p = np.cross(dirs, e2)
    det = p @ e1
    s = origin - tri[0]
    b1 = (p @ s) / det
    q = np.cross(s, e1)
    b2 = (dirs @ q) / det
    t = (q @ e2) / det
    inside = (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1) & (t > 0)
    return np.where(inside, t, np.inf), np.stack([1 - b1 - b2, b1, b2], -1)


@pytest.mark.parametrize("n", (4, 8))
def test06_edge_triangles_are_shaded_at_their_samples_centroid(msaa4, msaa8, n):
    """Each distinct triangle of an edge pixel is shaded at the mean of the sample positions it
    covers: against a float64 restatement (rays through the samples and the centroids, the
    ramp texture's exact bilinear value), where shading at the pixel centre is 10x off."""
    from clreflect.reference.truth import camera_rays

    renderer = {4: msaa4, 8: msaa8}[n]
    cam = Camera((0.3, 0.2, 4.0), (0, 0, 0), width=48, height=40, fov_y=40)
    # A tilted triangle in front of a larger one, both unlit, their colour the ramp texture.
    front = [[-1.1, -0.9, 0.4], [1.0, -0.3, -0.2], [-0.2, 1.0, 0.1]]
    back = [[-1.4, -1.2, -0.6], [1.4, -1.0, -0.8], [0.2, 1.3, -0.7]]
    verts = np.array(front + back)
    uvs = np.array([[0.08, 0.1], [0.92, 0.3], [0.4, 0.9], [0.9, 0.9], [0.1, 0.8], [0.5, 0.08]])
    normal = np.tile((0, 0, 1.0), (6, 1))
    mesh = Mesh(verts, normal, uvs, [[0, 1, 2], [3, 4, 5]], "ramps")
    material = Material(color=(0, 0, 0), emissive_texture=ramp_texture(), cull="none")
    image = renderer.render(Scene(cam, (Object(mesh, material),)))
    got_ids = sample_ids(renderer, n)

    eye = np.asarray(cam.position, np.float64)
    tris = [verts[0:3], verts[3:6]]
    offsets = np.array(D3D_SAMPLES[n], np.float64) / 16.0
    jj, ii = np.mgrid[0 : cam.height, 0 : cam.width]
    centres = np.stack([ii.ravel() + 0.5, jj.ravel() + 0.5], -1)

    def nearest(xy):
        dirs = camera_rays(cam, xy)
        hits = [ray_triangle(eye, dirs, tri) for tri in tris]
        t = np.stack([h[0] for h in hits], -1)
        return np.where(np.isfinite(t.min(-1)), t.argmin(-1), -1)

    ids = np.stack([nearest(centres + o) for o in offsets])  # (n, pixels)
    # Pixels whose samples the rasterizer puts on the same triangles as the float64 rays
    # (snapping moves a few samples near the edges) and that show more than one triangle.
    agree = (ids == got_ids.reshape(n, -1)).all(0)
    assert agree.mean() > 0.97
    edge = agree & (ids != ids[:1]).any(0)
    assert edge.sum() > 40

    def shaded(pixel, tri_id, xy):
        if tri_id < 0:
            return np.zeros(3)
        _, bary = ray_triangle(eye, camera_rays(cam, xy[None]), tris[tri_id])
        return ramp_value(bary @ uvs[3 * tri_id : 3 * tri_id + 3])[0]

    want, at_centre = [], []
    for pixel in np.flatnonzero(edge):
        mine, centre_only = np.zeros(3), np.zeros(3)
        for tri_id in np.unique(ids[:, pixel]):
            covered = ids[:, pixel] == tri_id
            share = covered.mean()
            mine += share * shaded(pixel, tri_id, centres[pixel] + offsets[covered].mean(0))
            centre_only += share * shaded(pixel, tri_id, centres[pixel])
        want.append(mine)
        at_centre.append(centre_only)
    got = image.rgb.reshape(-1, 3)[edge]
    want, at_centre = np.array(want), np.array(at_centre)
    np.testing.assert_allclose(got, want, atol=2e-4)
    assert np.abs(at_centre - want).max() > 10 * 2e-4
