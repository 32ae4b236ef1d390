"""Tests for clreflect.reference.truth: lighting, texture sampling, ray queries and reference renders."""

import math

import numpy as np
import pytest
import trimesh

from clreflect.reference import truth
from clreflect.scene.model import Camera, Environment, Light, Material, Mesh, Object, Scene, Texture


def from_trimesh(m: trimesh.Trimesh, name: str) -> Mesh:
    return Mesh(m.vertices, m.vertex_normals, np.zeros((len(m.vertices), 2)), m.faces, name=name)


def sphere(subdivisions=4):
    return from_trimesh(trimesh.creation.icosphere(subdivisions=subdivisions), "sphere")


def box():
    return from_trimesh(trimesh.creation.box((1.0, 1.0, 1.0)), "box")


def quad(half):
    """A square in the z = 0 plane facing +Z."""
    p = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], float)
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    return Mesh(p, n, uv, np.array([[0, 1, 2], [0, 2, 3]]), name="quad")


def pixel_tangents(cam: Camera):
    """(H, W) tan of each pixel ray's angle to the view axis in x and y (camera looking along -Z)."""
    _, d = cam.primary_rays()
    d = d.reshape(cam.height, cam.width, 3)
    return d[..., 0] / -d[..., 2], d[..., 1] / -d[..., 2]


def shade_one(material, lights, eye, ambient=(0, 0, 0), normal=(0, 1, 0)):
    return truth.shade_points(
        np.zeros((1, 3)), np.array([normal], float), np.zeros((1, 2)), material, lights, ambient, np.asarray(eye, float)
    )[0]


# ---------------------------------------------------------------- lighting


def test_point_under_light():
    m = Material(color=(0.5, 0.5, 1.0), specular=(0.2, 0.2, 0.2), shininess=8)
    light = Light((0, 4, 0), (1.0, 0.5, 0.25))
    got = shade_one(m, [light], eye=(0, 10, 0), ambient=(0.1, 0.1, 0.1))
    diffuse = np.array([0.5, 0.25, 0.25])  # color * light, N.L = 1
    specular = np.array([0.2, 0.1, 0.05])  # R = N = L
    ambient = np.array([0.05, 0.05, 0.1])  # color * ambient
    np.testing.assert_allclose(got, diffuse + specular + ambient)


@pytest.mark.parametrize(
    "model, expect",
    [
        ("phong", 0.8**10),  # R = (-0.6, 0.8, 0), R.L = 0.8
        ("blinn", (1.8 / math.sqrt(3.6)) ** 10),  # H ~ (0.6, 1.8, 0), N.H = 1.8 / |(0.6, 1.8)|
    ],
)
def test_specular_models_off_axis(model, expect):
    m = Material(color=(0, 0, 0), specular=(1, 1, 1), shininess=10, specular_model=model)
    got = shade_one(m, [Light((0, 4, 0))], eye=(3, 4, 0))  # V = (0.6, 0.8, 0)
    np.testing.assert_allclose(got, expect)


def test_no_light_from_behind():
    # R.L > 0 but N.L < 0: neither diffuse nor specular.
    m = Material(color=(1, 1, 1), specular=(1, 1, 1), shininess=1, specular_model="phong")
    got = shade_one(m, [Light((-10, -0.5, 0))], eye=(10, 1, 0), ambient=(0.25, 0.0, 0.0))
    np.testing.assert_allclose(got, [0.25, 0, 0])


def test_emissive_is_componentwise_max():
    m = Material(color=(0.5, 0.5, 0.5), emissive=(0.9, 0.2, 0.0))
    np.testing.assert_allclose(shade_one(m, [Light((0, 1, 0))], eye=(0, 1, 0)), [0.9, 0.5, 0.5])


def test_lights_add_and_textures_apply():
    red = Texture(np.array([[[1.0, 0.0, 0.5]]]))
    glow = Texture(np.array([[[0.0, 0.3, 0.0]]]))
    m = Material(color=(0.5, 0.5, 0.5), color_texture=red, emissive=(1, 1, 1), emissive_texture=glow)
    lights = [Light((0, 1, 0), (0.5, 0.5, 0.5)), Light((0, 2, 0), (1, 1, 1))]
    # base = (0.5, 0, 0.25); diffuse sums to base * 1.5; the texture replaces emissive (1, 1, 1).
    np.testing.assert_allclose(shade_one(m, lights, eye=(0, 1, 0)), [0.75, 0.3, 0.375])


# ---------------------------------------------------------------- textures


@pytest.fixture
def texels():
    return np.random.default_rng(0).random((3, 4, 3)).astype(np.float32)


def centre_uv(row, col, h, w):
    return np.array([[(col + 0.5) / w, 1.0 - (row + 0.5) / h]])


@pytest.mark.parametrize("filter", ["nearest", "bilinear"])
def test_texel_centres_reproduce_texels(texels, filter):
    tex = Texture(texels, filter=filter)
    h, w = texels.shape[:2]
    for row in range(h):
        for col in range(w):
            got = truth.sample_texture(tex, centre_uv(row, col, h, w))[0]
            np.testing.assert_allclose(got, texels[row, col], atol=1e-6)


def test_bilinear_halfway_is_average(texels):
    tex = Texture(texels, filter="bilinear")
    uv = np.array([[2.0 / 4, 1.0 - 1.5 / 3]])  # between row 1's columns 1 and 2
    np.testing.assert_allclose(truth.sample_texture(tex, uv)[0], (texels[1, 1] + texels[1, 2]) / 2, atol=1e-6)


@pytest.mark.parametrize("wrap", ["repeat", "clamp"])
def test_uv_origin_is_bottom_left(texels, wrap):
    tex = Texture(texels, filter="nearest", wrap=wrap)
    np.testing.assert_array_equal(truth.sample_texture(tex, [[0.01, 0.01]])[0], texels[-1, 0])
    np.testing.assert_array_equal(truth.sample_texture(tex, [[0.99, 0.99]])[0], texels[0, -1])
    np.testing.assert_array_equal(truth.sample_texture(tex, [[0.99, 0.01]])[0], texels[-1, -1])


def test_v_zero_is_on_the_wrap_boundary(texels):
    # Row floor((1 - v) * h) = h at v = 0: clamp keeps the bottom row, repeat wraps to the top.
    for wrap, row in (("clamp", -1), ("repeat", 0)):
        tex = Texture(texels, filter="nearest", wrap=wrap)
        np.testing.assert_array_equal(truth.sample_texture(tex, [[0.0, 0.0]])[0], texels[row, 0])


def test_repeat_and_clamp(texels):
    last, first = texels[1, -1].astype(float), texels[1, 0].astype(float)
    v = 1.0 - 1.5 / 3
    for filter in ("nearest", "bilinear"):
        clamp = Texture(texels, filter=filter, wrap="clamp")
        edge = np.array([[1.0 - 1e-9, v]])
        np.testing.assert_allclose(truth.sample_texture(clamp, edge)[0], last, atol=1e-6)
        beyond = np.array([[1.02, v]])
        np.testing.assert_allclose(truth.sample_texture(clamp, beyond)[0], last, atol=1e-6)
    nearest = Texture(texels, filter="nearest", wrap="repeat")
    np.testing.assert_allclose(truth.sample_texture(nearest, [[1.0 - 1e-9, v]])[0], last)
    np.testing.assert_allclose(truth.sample_texture(nearest, [[1.02, v]])[0], first)
    bilinear = Texture(texels, filter="bilinear", wrap="repeat")
    # x = u * 4 - 0.5: 3.5 blends the last and first columns equally, 3.58 mostly the first.
    np.testing.assert_allclose(truth.sample_texture(bilinear, [[1.0 - 1e-9, v]])[0], (last + first) / 2, atol=1e-6)
    np.testing.assert_allclose(truth.sample_texture(bilinear, [[1.02, v]])[0], 0.42 * last + 0.58 * first, atol=1e-6)


# ---------------------------------------------------------------- renders


def test_sphere_silhouette_depth_and_shading():
    cam = Camera(position=(0, 0, 5), fov_y=30, width=65, height=49)
    color = (0.6, 0.3, 0.1)
    scene = Scene(cam, (Object(sphere(), Material(color=color)),), lights=(Light((0, 0, 5)),))
    img = truth.render_truth(scene)
    tx, ty = pixel_tangents(cam)
    r = np.hypot(tx, ty)
    edge = 1 / math.sqrt(24)  # tan of the silhouette angle, asin(1 / 5)
    assert (img.object_id[r < 0.99 * edge] == 0).all()
    assert (img.object_id[r > 1.01 * edge] == -1).all()
    hit = img.object_id == 0
    assert (img.tri_id[hit] >= 0).all() and (img.tri_id[~hit] == -1).all()
    assert img.depth[24, 32] == pytest.approx(4.0, abs=2e-3)
    np.testing.assert_allclose(img.depth[hit], 5.0 - img.points[hit][:, 2], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(img.points[hit], axis=1), 1.0, atol=2e-3)
    assert np.isinf(img.depth[~hit]).all() and np.isnan(img.points[~hit]).all()
    np.testing.assert_allclose(img.normals[24, 32], [0, 0, 1], atol=2e-3)
    np.testing.assert_allclose(img.rgb[24, 32], color, atol=2e-3)
    assert (img.rgb[~hit] == 0).all()
    assert not img.reflective.any()


def test_uvs_interpolate_across_the_surface():
    texels = np.array([[[1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 1, 0]]], float)
    tex = Texture(texels, filter="nearest")
    cam = Camera(position=(0, 0, 5), fov_y=30, width=40, height=30)
    scene = Scene(cam, (Object(quad(2.0), Material(color=(1, 1, 1), color_texture=tex)),), ambient=(1, 1, 1))
    img = truth.render_truth(scene)
    # The image's top-left quadrant is the quad's uv (0, 1) corner: the texture's top-left texel.
    for (j, i), (row, col) in (((5, 5), (0, 0)), ((5, 34), (0, 1)), ((24, 5), (1, 0)), ((24, 34), (1, 1))):
        np.testing.assert_array_equal(img.rgb[j, i], texels[row, col])


def test_global_triangle_ids():
    cam = Camera(position=(0, 0, 6), fov_y=40, width=48, height=32)
    ball, cube = sphere(2), box()
    scene = Scene(cam, (Object(ball, position=(-1, 0, 0)), Object(cube, position=(1.2, 0, 0))))
    img = truth.render_truth(scene)
    assert {0, 1} <= set(np.unique(img.object_id))
    first = img.object_id == 0
    second = img.object_id == 1
    assert (img.tri_id[first] < ball.num_tris).all()
    assert (img.tri_id[second] >= ball.num_tris).all()
    assert (img.tri_id[second] < ball.num_tris + cube.num_tris).all()
    assert (img.points[second][:, 0] > 0.6).all()


def test_back_faces_are_culled_or_two_sided():
    cam = Camera(position=(0, 0, 0), target=(0, 0, -1), fov_y=30, width=16, height=12)
    target = Object(box(), position=(0, 0, -5), name="target")
    lights = (Light((0, 0, 0)),)
    for cull, seen in (("back", 1), ("none", 0)):
        shell = Object(sphere(2), Material(cull=cull), scale=3.0, name="shell")
        img = truth.render_truth(Scene(cam, (shell, target), lights=lights))
        assert img.object_id[6, 8] == seen
    # Two-sided: seen from inside, the shell's normals are flipped towards the viewer.
    _, d = cam.primary_rays()
    assert (np.einsum("ij,ij->i", img.normals.reshape(-1, 3), d) < 0).all()
    assert (img.rgb > 0.7).all()


def mirror_scene(reflectivity=1.0, **kw):
    cam = Camera(position=(0, 0, 5), fov_y=30, width=80, height=60)
    mirror = Object(quad(3.0), Material(reflectivity=reflectivity, **kw), name="mirror")
    red = Object(box(), Material(color=(0, 0, 0), emissive=(1, 0, 0)), position=(1, 0, 8), name="red")
    return Scene(cam, (mirror, red))


def test_mirror_shows_box_behind_camera():
    scene = mirror_scene()
    img = truth.render_truth(scene)
    tx, ty = pixel_tangents(scene.camera)
    assert (img.object_id == 0).all() and img.reflective.all()
    # The box's face at z = 7.5 appears 12.5 away at x in [0.5, 1.5], y in [-0.5, 0.5].
    inside = (tx > 0.045) & (tx < 0.11) & (np.abs(ty) < 0.035)
    outside = (tx < 0.03) | (tx > 0.13) | (np.abs(ty) > 0.05)
    assert inside.sum() > 20
    np.testing.assert_array_equal(img.rgb[inside], np.tile([1.0, 0.0, 0.0], (inside.sum(), 1)))
    assert (img.rgb[outside] == 0).all()


def test_reflection_blends_with_the_reflected_hits_own_shading():
    scene = Scene(
        Camera(position=(0, 0, 5), fov_y=30, width=80, height=60),
        (
            Object(quad(3.0), Material(reflectivity=0.6, color=(0.2, 0.4, 0.6))),
            Object(sphere(), Material(specular=(1, 1, 1), shininess=5), position=(0.5, 0, 7)),
        ),
        lights=(Light((2, 3, 4)),),
        ambient=(0.1, 0.1, 0.1),
    )
    img = truth.render_truth(scene)
    j, i = 30, 45
    p, n = img.points[j, i], img.normals[j, i]
    d = p - np.asarray(scene.camera.position)
    d /= np.linalg.norm(d)
    r = d - 2 * n * (d @ n)
    lo, hi = scene.bounds()
    offset = 1e-4 * np.linalg.norm(hi - lo)  # the documented reflection-ray offset
    sub = truth.trace(scene, (p + offset * n)[None], r[None], exclude_object=0)
    assert sub.object_id[0] == 1
    reflected = truth.shade_hits(scene, sub, r[None], eye=p)[0]
    own = truth.shade_points(
        p[None],
        n[None],
        [[0, 0]],
        scene.objects[0].material,
        scene.lights,
        scene.ambient,
        np.asarray(scene.camera.position),
    )[0]
    np.testing.assert_allclose(img.rgb[j, i], 0.4 * own + 0.6 * reflected, atol=1e-9)
    # Without bounces the mirror is just lit.
    np.testing.assert_allclose(truth.render_truth(scene, max_bounces=0).rgb[j, i], own, atol=1e-9)


def test_environment_in_background_and_reflections():
    colors = np.eye(6, 3) + np.arange(6)[:, None] / 10.0
    env = Environment(np.broadcast_to(colors[:, None, None, :], (6, 4, 4, 3)))
    cam = Camera(position=(0, 0, 5), fov_y=30, width=40, height=30)
    scene = Scene(cam, (Object(quad(0.5), Material(reflectivity=1.0)),), environment=env)
    img = truth.render_truth(scene)
    mirror = img.object_id == 0
    assert mirror.any() and (~mirror).any()
    np.testing.assert_allclose(img.rgb[mirror], np.tile(colors[4], (mirror.sum(), 1)), atol=1e-6)  # +Z
    np.testing.assert_allclose(img.rgb[~mirror], np.tile(colors[5], ((~mirror).sum(), 1)), atol=1e-6)  # -Z


def test_trace_excludes_objects_per_ray():
    scene = mirror_scene()
    o = np.array([[1.0, 0, 5], [1.0, 0, 5]])
    d = np.array([[0, 0, -1.0], [0, 0, -1.0]])
    hits = truth.trace(scene, o, d, exclude_object=np.array([-1, 0]))
    np.testing.assert_array_equal(hits.object_id, [0, -1])
    assert hits.t[0] == pytest.approx(5.0)
    assert hits.tri_id[1] == -1 and np.isinf(hits.t[1])
    up = truth.trace(scene, [[1.0, 0, 5]], [[0, 0, 1.0]])
    assert up.object_id[0] == 1 and up.t[0] == pytest.approx(2.5)
    np.testing.assert_allclose(up.bary.sum(1), 1.0)


@pytest.mark.skipif("embreex" not in truth._INTERSECTORS, reason="embreex not installed")
def test_backends_agree(monkeypatch):
    cam = Camera(position=(0.3, 1.0, 5), fov_y=40, width=40, height=30)
    scene = Scene(
        cam,
        (
            Object(sphere(3), Material(reflectivity=0.5, specular=(1, 1, 1))),
            Object(box(), Material(color=(0.2, 0.8, 0.2)), position=(1.5, 0.2, -1), rotation=(10, 30, 0)),
        ),
        lights=(Light((4, 5, 6)),),
        ambient=(0.05, 0.05, 0.05),
    )
    fast = truth.render_truth(scene)
    monkeypatch.setattr(truth, "RAY_BACKEND", "ray_triangle")
    slow = truth.render_truth(scene)
    same = (fast.object_id == slow.object_id) & (fast.tri_id == slow.tri_id)
    assert same.mean() > 0.99
    np.testing.assert_allclose(fast.depth[same], slow.depth[same], atol=1e-9)
    # Reflection rays may also graze edges differently; nearly all pixels agree exactly.
    assert (np.abs(fast.rgb - slow.rgb)[same].max(-1) < 1e-9).mean() > 0.99
