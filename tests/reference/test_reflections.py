"""Cube-map reflections end to end: the five lookup methods against the ray-traced truth.

The mirror scenes (`clreflect.scenes.mirror`) are rendered at 160 x 120 for every
method and cube size; their truths do not depend on either, so each is traced
once. Hand-checked lookup vectors are checked on the NumPy reference
(`clreflect.reference.reflect`) and through the kernel on a scene built so that one
pixel has exactly the vector's B, B' and R.
"""

import dataclasses
import itertools

import numpy as np
import pytest

from clreflect import Camera, Environment, Material, Mesh, Object, Reflection, Renderer, RenderSettings, Scene
from clreflect.reference import accuracy
from clreflect.reference import cubemap as cubemap_ref
from clreflect.reference import reflect as reflect_ref
from clreflect.reference.truth import render_truth
from clreflect.scene import primitives
from clreflect.scenes import mirror as mirror_scenes

METHODS = ("classic", "paper", "sphere", "box", "depth")
CUBE_SIZES = (64, 128, 256, 512)
OFF_PROXY_SCENES = tuple(mirror_scenes.MIRROR_SCENES)


@pytest.fixture(scope="module")
def tables(renderer):
    """Scene name -> `accuracy.error_table` rows, every method at every cube size."""
    return {
        name: accuracy.error_table(fn, METHODS, CUBE_SIZES, renderer)
        for name, fn in mirror_scenes.MIRROR_SCENES.items()
    }


def mae(rows, method, size):
    return accuracy.lookup_error(rows, method, size)


# ---------------------------------------------------------------- reference formulas


B_PRIME = np.array([0.25, 0.5, 0.75])
R_DIAGONAL = np.full((1, 3), 1.0 / np.sqrt(3.0))


def test01_box_lookup_hand_checked_vector():
    """The box proxy's check by hand: R ∝ (1,1,1), B = 0, B' = (0.25,0.5,0.75), box [-1,1]³ → (0.75,0.5,0.25).

    The ray from the origin leaves the box at its corner (1,1,1), t = √3, and
    the corner seen from B' is (1,1,1) - B'.
    """
    lookup, hit = reflect_ref.box_lookup(np.zeros((1, 3)), R_DIAGONAL, B_PRIME, (-1, -1, -1), (1, 1, 1))
    np.testing.assert_allclose(lookup[0], [0.75, 0.5, 0.25], atol=1e-12)
    assert hit.all()


def test02_box_lookup_axis_ray_and_miss():
    # A zero direction component uses ±DIR_EPS instead of dividing by zero.
    r = np.array([[1.0, 0.0, -0.0]])
    lookup, hit = reflect_ref.box_lookup(np.zeros((1, 3)), r, B_PRIME, (-1, -1, -1), (1, 1, 1))
    np.testing.assert_allclose(lookup[0], [0.75, -0.5, -0.75], atol=1e-12)
    assert hit.all()
    outside = np.array([[0.0, 3.0, 0.0]])
    lookup, hit = reflect_ref.box_lookup(outside, R_DIAGONAL, B_PRIME, (-1, -1, -1), (1, 1, 1))
    assert not hit.any()
    np.testing.assert_array_equal(lookup, R_DIAGONAL)


def test03_sphere_and_paper_lookups_hand_checked():
    x, y = np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])
    # From B' itself the sphere is r away in every direction.
    lookup, hit = reflect_ref.sphere_lookup(B_PRIME[None], R_DIAGONAL, B_PRIME, 2.0)
    np.testing.assert_allclose(lookup, 2.0 * R_DIAGONAL)
    # B one unit off centre along +X, ray along +X: exits at x = 2, t = 1.
    lookup, hit = reflect_ref.sphere_lookup(x, x, np.zeros(3), 2.0)
    np.testing.assert_allclose(lookup, [[2.0, 0.0, 0.0]])
    # B (3,0,0) outside a unit sphere, ray along +Y: misses, falls back to R.
    lookup, hit = reflect_ref.sphere_lookup(3 * x, y, np.zeros(3), 1.0)
    assert not hit.any()
    np.testing.assert_array_equal(lookup, y)
    np.testing.assert_allclose(reflect_ref.paper_lookup(x, y, np.zeros(3), 3.0), [[1.0, 3.0, 0.0]])


def test04_classic_lookup_is_the_world_mirror_direction():
    """Eq. 8-9 in view space and back (T = R V⁻¹) equal the world-space mirror direction."""
    rng = np.random.default_rng(4)
    cam = Camera(position=(1.5, 2.0, 3.0), target=(-0.3, 0.2, 0.1), up=(0.1, 1.0, 0.2))
    b = rng.uniform(-1, 1, (50, 3))
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    classic = reflect_ref.classic_lookup(b, n, cam.view_from_world)
    np.testing.assert_allclose(classic, reflect_ref.mirror_direction(b, n, cam.position), atol=1e-12)
    # By hand: looking down -Z at a surface facing +Z, the reflection comes straight back.
    np.testing.assert_allclose(
        reflect_ref.classic_lookup([[0, 0, -1]], [[0, 0, 1]], np.eye(4)), [[0, 0, 1]], atol=1e-15
    )


def spherical_march(box_half):
    """The depth march through a stored distance of 3 everywhere around the origin."""
    rng = np.random.default_rng(5)
    b = rng.uniform(-0.5, 0.5, (40, 3))
    r = rng.normal(size=(40, 3))
    r /= np.linalg.norm(r, axis=1, keepdims=True)

    def distance(d):
        return np.full(len(d), 3.0)

    lo, hi = np.full(3, -box_half), np.full(3, box_half)
    lookup, hit = reflect_ref.depth_lookup(b, r, np.zeros(3), lo, hi, distance)
    return b, r, lo, hi, lookup, hit


def test05_depth_march_brackets_a_spherical_environment():
    """Stored distance 3 everywhere: the lookup lies on the reflected ray, at most one
    march step beyond the sphere of radius 3 (where the sphere lookup lands)."""
    b, r, lo, hi, lookup, hit = spherical_march(5.0)
    sphere, _ = reflect_ref.sphere_lookup(b, r, np.zeros(3), 3.0)
    step = reflect_ref.MARCH_REACH * reflect_ref.box_exit(b, r, lo, hi) / 32
    beyond = np.einsum("ij,ij->i", lookup - sphere, r)
    assert hit.all()
    np.testing.assert_allclose(np.cross(lookup - b, r), np.cross(sphere - b, r), atol=1e-9)
    assert np.all((beyond > -1e-9) & (beyond <= step + 1e-9))
    # Nothing within reach: the march escapes and falls back to the box lookup.
    b, r, lo, hi, lookup, hit = spherical_march(1.0)
    box, _ = reflect_ref.box_lookup(b, r, np.zeros(3), lo, hi)
    assert not hit.any()
    np.testing.assert_allclose(lookup, box)


def test05b_depth_march_lands_on_a_spherical_environment():
    b, r, _, _, lookup, _ = spherical_march(5.0)
    sphere, _ = reflect_ref.sphere_lookup(b, r, np.zeros(3), 3.0)
    np.testing.assert_allclose(lookup, sphere, atol=1e-4)


# ---------------------------------------------------------------- the kernel, one pixel


def direction_colors(dirs):
    """A smooth environment that encodes direction: rgb = 0.5 + 0.45 d̂ (plus a mild twist)."""
    d = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    return 0.5 + 0.45 * d + 0.04 * np.roll(d, 1, axis=-1) * d


def direction_environment(size=64):
    return Environment(direction_colors(cubemap_ref.face_directions(size)).astype(np.float32), name="directions")


def vector_scene(method, **reflection):
    """A two-sided mirror on the plane x + y - z = 0, centred at B', seen so that the
    centre pixel hits B = 0 with mirror direction R ∝ (1,1,1), box proxy [-1,1]³.

    The normal n ∝ (1,1,-1) is perpendicular to B' (so B' lies on the plane), and the
    camera looks along d = R - 2(R.n)n ∝ (1,1,5), which reflects to R. With an odd
    image size the centre pixel's ray passes exactly through the camera target B = 0.
    """
    n = np.array([1.0, 1.0, -1.0]) / np.sqrt(3.0)
    u = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    v = np.cross(n, u)
    corners = B_PRIME + 1.5 * np.array([-u - v, u - v, u + v, -u + v])
    mesh = Mesh(
        corners, np.tile(n, (4, 1)), [[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2], [0, 2, 3]], name="vector_mirror"
    )
    fields = dict(method=method, cube_size=64, box_min=(-1, -1, -1), box_max=(1, 1, 1), radius=2.0, distance=2.0)
    fields.update(reflection)
    mirror = Object(
        mesh, Material(color=(0, 0, 0), reflectivity=1.0, cull="none"), reflection=Reflection(**fields), name="mirror"
    )
    d = np.array([1.0, 1.0, 5.0]) / np.sqrt(27.0)
    camera = Camera(position=tuple(-2.5 * d), target=(0, 0, 0), fov_y=40.0, width=33, height=33)
    return Scene(camera, (mirror,), environment=direction_environment(), name="vector")


def reference_lookup(method, b, n, eye, view_from_world, probe, cube_map):
    """The NumPy reference of `method` at points b with normals n."""
    r = reflect_ref.mirror_direction(b, n, eye)
    if method == "classic":
        return reflect_ref.classic_lookup(b, n, view_from_world)
    if method == "paper":
        return reflect_ref.paper_lookup(b, r, probe.center, probe.distance)
    if method == "sphere":
        return reflect_ref.sphere_lookup(b, r, probe.center, probe.radius)[0]
    if method == "box":
        return reflect_ref.box_lookup(b, r, probe.center, probe.box_min, probe.box_max)[0]
    return reflect_ref.depth_lookup(
        b, r, probe.center, probe.box_min, probe.box_max, reflect_ref.cube_distance(cube_map)
    )[0]


@pytest.mark.parametrize("method", METHODS)
def test06_kernel_centre_pixel_hand_checked_vector(renderer, method):
    """The centre pixel's colour is the environment along the method's lookup vector.

    The environment encodes direction in colour, so the box lookup's colour names
    (0.75, 0.5, 0.25) directly; depth finds no surface in an empty cube map (all
    distances far) and falls back to the box lookup, counted as an escape.
    """
    scene = vector_scene(method)
    image = renderer.render(scene)
    probe = renderer.pipeline.packed.probes[0]
    np.testing.assert_allclose(probe.center, B_PRIME, atol=1e-6)
    env = scene.environment.faces
    got = image.rgb[16, 16]
    expected = reference_lookup(
        method,
        np.zeros((1, 3)),
        [[1 / np.sqrt(3), 1 / np.sqrt(3), -1 / np.sqrt(3)]],
        scene.camera.position,
        scene.camera.view_from_world,
        probe,
        renderer.pipeline.read_cube_map(0),
    )
    np.testing.assert_allclose(got, cubemap_ref.sample_cube(env, expected)[0], atol=1e-3)
    if method in ("box", "depth"):
        # B' is the float32 mesh's bounding-box centre: equal to the vector's to 1e-7.
        np.testing.assert_allclose(expected[0], [0.75, 0.5, 0.25], atol=1e-6)
        np.testing.assert_allclose(got, direction_colors(np.array([0.75, 0.5, 0.25])), atol=2e-3)
    if method == "classic":
        np.testing.assert_allclose(got, direction_colors(R_DIAGONAL[0]), atol=2e-3)
    # Different methods must give visibly different colours here, or this test proves nothing.
    assert np.abs(direction_colors(np.array([0.75, 0.5, 0.25])) - direction_colors(R_DIAGONAL[0])).max() > 0.05
    assert image.stats["depth_escapes"] == (image.tri_id >= 0).sum() * (method == "depth")


@pytest.mark.parametrize("method", METHODS)
def test07_kernel_lookup_matches_reference_on_every_mirror_pixel(renderer, method):
    """Every mirror pixel of the sphere scene is the cube map sampled along the reference lookup.

    B and N are the truth's (float64, the same interpolation the kernel does), the
    cube map is the kernel's own; the reference samples it with `cubemap_ref`. The
    depth march is discontinuous (first crossing, nearest-texel distances), so up
    to 1 % of the pixels there may pick another crossing than float64 does.
    """
    scene = mirror_scenes.mirror_sphere(128, method)
    image = renderer.render(scene)
    truth = render_truth(scene)
    probe = renderer.pipeline.packed.probes[0]
    cube_map = renderer.pipeline.read_cube_map(0)
    mask = accuracy.mirror_mask(truth)
    lookup = reference_lookup(
        method,
        truth.points[mask],
        truth.normals[mask],
        scene.camera.position,
        scene.camera.view_from_world,
        probe,
        cube_map,
    )
    diff = np.abs(image.rgb[mask] - cubemap_ref.sample_cube(cube_map[..., :3], lookup)).max(axis=1)
    if method == "depth":
        assert np.mean(diff > 2e-3) < 0.01, f"{np.mean(diff > 2e-3):.1%} of pixels off"
    else:
        assert np.percentile(diff, 99.5) < 2e-3 and diff.mean() < 2e-4, (diff.max(), diff.mean())


# ---------------------------------------------------------------- seams


# Two eyes on opposite sides of the ball, off every symmetry plane of the cube.
SEAM_AXIS = np.array([0.55, 0.62, 0.56]) / np.linalg.norm([0.55, 0.62, 0.56])


def test08_seamless_cube_map_across_all_12_edges(renderer):
    """A mirror ball in a smooth static environment, seen from two opposite sides.

    The rendered cube map must equal the environment (same size: texel centres
    coincide), and the mirror pixels must equal the truth, which samples the
    environment with the reference sampler, within 1e-3. Together the two views
    put at least 5 reflected directions within a texel of each of the 12 cube
    edges, where a wrong neighbour face or a clamped fetch would show as a jump
    of about a texel's colour change (~0.02).
    """
    size = 32
    env = direction_environment(size)
    ball = Object(
        primitives.sphere(1.0, 128, 64),
        Material(color=(0, 0, 0), reflectivity=1.0),
        reflection=Reflection(method="classic", cube_size=size),
        name="ball",
    )
    dirs = []
    for side in (1.0, -1.0):
        eye = tuple(side * 3.2 * SEAM_AXIS)
        scene = Scene(
            Camera(position=eye, target=(0, 0, 0), fov_y=42.0, width=128, height=128), (ball,), environment=env
        )
        image = renderer.render(scene)
        np.testing.assert_allclose(renderer.pipeline.read_cube_map(0)[..., :3], env.faces, atol=1e-5)
        truth = render_truth(scene)
        mask = accuracy.mirror_mask(truth)
        diff = np.abs(image.rgb[mask] - truth.rgb[mask]).max(axis=1)
        assert diff.max() < 1e-3, (side, diff.max())
        dirs.append(reflect_ref.mirror_direction(truth.points[mask], truth.normals[mask], eye))
    r = np.concatenate(dirs)
    a = np.abs(r)
    order = np.argsort(-a, axis=1)
    rows = np.arange(len(r))
    first, second = a[rows, order[:, 0]], a[rows, order[:, 1]]
    near_edge = (first - second) / first < 2.0 / size
    for i, j in itertools.combinations(range(3), 2):
        pair = np.sort(order[:, :2], axis=1)
        for si, sj in itertools.product((1, -1), repeat=2):
            on_edge = near_edge & (pair[:, 0] == i) & (pair[:, 1] == j)
            on_edge &= (np.sign(r[:, i]) == si) & (np.sign(r[:, j]) == sj)
            assert on_edge.sum() >= 5, f"edge {'xyz'[i]}{si:+d}/{'xyz'[j]}{sj:+d}: {on_edge.sum()} pixels"


# ---------------------------------------------------------------- accuracy


def test09_error_table_is_complete(tables):
    for name, rows in tables.items():
        assert [(r["method"], r["cube_size"]) for r in rows] == list(itertools.product(METHODS, CUBE_SIZES))
        for row in rows:
            assert row["scene"] == name and row["pixels"] > 1000 and np.isfinite(row["mae"])
            # B lies inside the room and inside the fitted sphere: these never fall back.
            if row["method"] in ("sphere", "box"):
                assert row["fallbacks"] == 0, row
        for size in CUBE_SIZES:
            classic = mae(rows, "classic", size)
            assert all(mae(rows, m, size) < classic for m in METHODS[1:]), (name, size)


def test10_box_corrects_the_flat_mirror(tables):
    rows = tables["flat_mirror"]
    assert mae(rows, "box", 256) <= 0.35 * mae(rows, "classic", 256)


@pytest.mark.parametrize("name", OFF_PROXY_SCENES)
def test11_box_error_falls_with_cube_size(tables, name):
    errors = [mae(tables[name], "box", size) for size in CUBE_SIZES]
    # Each doubling may not raise the error by more than 0.001 (float and coverage noise).
    assert np.all(np.diff(errors) <= 1e-3), errors
    assert errors[-1] < errors[0], errors


@pytest.mark.parametrize("name", OFF_PROXY_SCENES)
@pytest.mark.parametrize("size", [256, 512])
def test12_depth_halves_the_box_error_off_the_proxy(tables, name, size):
    """The crate stands off the box proxy; the depth march finds it, the box proxy cannot."""
    assert mae(tables[name], "depth", size) <= 0.5 * mae(tables[name], "box", size)


@pytest.fixture(scope="module")
def empty_room(renderer):
    """(scene, truth, box image, filtering error) of the empty box room at cube size 512."""
    scene = mirror_scenes.empty_box_room_cube(512, "box")
    truth = render_truth(scene)
    image = renderer.render(scene)
    floor = accuracy.filtering_error(
        scene, truth, renderer.pipeline.read_cube_map(0), renderer.pipeline.packed.probes[0]
    )
    return scene, truth, image, floor


def test13_box_is_exact_when_the_environment_is_the_proxy(empty_room):
    """Box lookup on the empty box room at 512 is within the filtering error of the truth.

    Filtering error: the MAE against the truth of the same rendered cube map
    sampled (bilinear, `cubemap_ref`) along the *exact* lookup vectors, from the
    capture centre to the traced reflected hits. No lookup through this cube map
    can do better; with every wall on the proxy the box lookup is exact, so it
    must match that floor up to float32 rounding (2e-4).
    """
    _, truth, image, floor = empty_room
    error = accuracy.mirror_error(image.rgb, truth)
    assert floor["pixels"] == error["pixels"]
    assert floor["mae"] < 0.005
    assert error["mae"] <= floor["mae"] + 2e-4, (error, floor)


def test14_depth_matches_box_when_the_environment_is_the_proxy(renderer):
    scene = mirror_scenes.empty_box_room_cube(256, "depth")
    truth = render_truth(scene)
    depth = accuracy.mirror_error(renderer.render(scene).rgb, truth)["mae"]
    box = accuracy.mirror_error(renderer.render(mirror_scenes.with_reflection(scene, method="box")).rgb, truth)["mae"]
    assert depth <= box + 5e-4, (depth, box)


# ---------------------------------------------------------------- settings and counters


@pytest.fixture(scope="module")
def fast_renderer():
    return Renderer(settings=RenderSettings(fast_math=True))


@pytest.mark.parametrize("method", METHODS)
def test15_fast_math_gives_the_same_reflections(renderer, fast_renderer, method):
    """-cl-fast-relaxed-math changes no closed-form lookup by more than 1e-3 on any pixel.

    The depth march's first crossing is discontinuous in rounding, so there at
    most 0.2 % of the pixels may move by more than 1/255.
    """
    for fn in mirror_scenes.MIRROR_SCENES.values():
        scene = fn(128, method)
        diff = np.abs(renderer.render(scene).rgb - fast_renderer.render(scene).rgb).max(axis=-1)
        if method == "depth":
            assert np.mean(diff > 1 / 255) < 0.002, (scene.name, np.mean(diff > 1 / 255))
        else:
            assert diff.max() < 1e-3, (scene.name, diff.max())


def test16_one_shade_launch_per_reflective_object(renderer):
    """The six faces of a cube map are one shade launch over the view index."""
    base = mirror_scenes.mirror_sphere(64, "box")
    ball = base.objects[-1]
    second = dataclasses.replace(ball, position=(2.5, 1.0, -2.5), scale=(0.5, 0.5, 0.5), name="mirror2")
    dull = dataclasses.replace(ball, material=dataclasses.replace(ball.material, reflectivity=0.0))
    counts, shades = [], []
    for objects in (base.objects[:-1] + (dull,), base.objects, base.objects + (second,)):
        image = renderer.render(dataclasses.replace(base, objects=objects))
        counts.append(renderer.pipeline.enqueues_per_frame)
        shades.append(image.stage_times["shade"]["launches"])
    assert len(renderer.pipeline.packed.probes) == 2
    assert np.diff(counts).tolist() == [1, 1], counts
    assert shades == [1, 2, 3]


@pytest.mark.parametrize(
    "method, fields, stat",
    [
        ("sphere", dict(radius=0.1), "sphere_misses"),
        ("box", dict(box_min=(-3, -3, -3), box_max=(-2, -2, -2)), "box_misses"),
    ],
)
def test17_fallbacks_are_counted(renderer, method, fields, stat):
    """A sphere proxy of radius 0.1 around B' (|B - B'| up to 2) is missed by almost every
    reflected ray; a box proxy behind the mirror (every ray's exit plane behind B) by all."""
    image = renderer.render(vector_scene(method, **fields))
    mirror_pixels = int((image.tri_id >= 0).sum())
    assert mirror_pixels > 300
    assert image.stats[stat] >= 0.9 * mirror_pixels
    assert all(image.stats[k] == 0 for k in accuracy.FALLBACK_STATS if k != stat)
