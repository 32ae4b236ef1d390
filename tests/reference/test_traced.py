"""The `traced` and `hybrid` reflection methods against the ray-traced truth
(clreflect.reference.truth, float64 and embree): on the mirror scenes, on a concave mirror
that reflects itself, and on two facing mirrors (a mirror seen in a mirror)."""

import dataclasses

import numpy as np
import pyopencl as cl
import pytest

from clreflect import Renderer, RenderSettings
from clreflect.reference.accuracy import mirror_error
from clreflect.reference.truth import render_truth
from clreflect.scene import primitives
from clreflect.scene.model import Camera, Material, Object, Reflection, Scene, SceneError
from clreflect.scenes.mirror import flat_mirror, floor_box, mirror_cube, mirror_sphere, room

# Traced equals the truth to filtering error where both filter the same textures.
TRACED_MAE = 0.002


def concave_mirror(method: str, cube_size: int = 128) -> Scene:
    """A mirror torus lying tilted in the room: its inner side reflects the torus itself."""
    torus = Object(
        primitives.torus(1.0, 0.45, 64, 32),
        Material(color=(0.0, 0.0, 0.0), reflectivity=1.0),
        position=(0.3, 1.5, -0.6),
        rotation=(60.0, 0.0, 15.0),
        reflection=Reflection(method=method, cube_size=cube_size),
        name="mirror",
    )
    cam = Camera(position=(-0.4, 2.2, 3.0), target=(0.3, 1.4, -0.6), fov_y=50.0, width=160, height=120, near=0.05)
    return Scene(camera=cam, objects=room() + (floor_box((-1.6, 0.7, 0.2)), torus), name="concave_mirror")


def facing_mirrors(method: str, cube_size: int = 128) -> Scene:
    """Two square mirrors facing each other across the room, the camera between and behind,
    looking at one: it shows the other, which shows the first again."""
    mirrors = tuple(
        Object(
            primitives.plane((2.4, 2.4)),
            Material(color=(0.05, 0.05, 0.05), reflectivity=0.9, cull="none"),
            position=(x, 1.8, -1.0),
            rotation=(90.0, angle, 0.0),
            reflection=Reflection(method=method, cube_size=cube_size),
            name=f"mirror{i}",
        )
        for i, (x, angle) in enumerate(((-2.0, 80.0), (2.0, -80.0)))
    )
    cam = Camera(position=(0.6, 1.9, 3.0), target=(-2.0, 1.8, -1.0), fov_y=55.0, width=160, height=120, near=0.05)
    return Scene(camera=cam, objects=room() + (floor_box((0.0, 0.7, -2.0)),) + mirrors, name="facing_mirrors")


def with_method(scene: Scene, method: str) -> Scene:
    objects = tuple(
        dataclasses.replace(o, reflection=dataclasses.replace(o.reflection, method=method)) if o.is_reflective else o
        for o in scene.objects
    )
    return dataclasses.replace(scene, objects=objects)


@pytest.fixture(scope="module")
def two_bounces():
    return Renderer(settings=RenderSettings(max_bounces=2))


@pytest.mark.parametrize("build", [mirror_sphere, flat_mirror, mirror_cube, concave_mirror, facing_mirrors])
def test_traced_equals_the_truth(two_bounces, build):
    scene = build(method="traced")
    image = two_bounces.render(scene)
    truth = render_truth(scene, max_bounces=2, self_hits=True)
    assert mirror_error(image.rgb, truth)["mae"] <= TRACED_MAE
    assert image.stats["traced_fraction"] == 1.0
    assert image.stats["traced_pixels"] == image.stats["trace_candidates"] > 1000


def traced_ray_pixels(renderer, count):
    """The main-view pixel of each of the last frame's `count` traced rays (reflect.cl's list)."""
    out = np.empty(count, np.int32)
    cl.enqueue_copy(renderer.device.queue, out, renderer.pipeline.buffers["ray_pixel"])
    return out


def mirror_pixels(scene, image):
    """Flat indices of the main-view pixels that show the scene's reflector."""
    sizes = np.cumsum([0] + [len(o.mesh.faces) for o in scene.objects])
    k = next(i for i, o in enumerate(scene.objects) if o.is_reflective)
    return np.flatnonzero((image.tri_id >= sizes[k]) & (image.tri_id < sizes[k + 1]))


@pytest.mark.parametrize("method", ["traced", "hybrid"])
def test_the_traced_rays_are_a_dense_list_of_the_flagged_pixels(two_bounces, method):
    """reflect.cl compacts the pixels to trace into one ray list in pixel order (what the
    traversal and the hits' shading launch over): every mirror pixel when traced, a few of
    them when hybrid, each once."""
    scene = mirror_sphere(method=method, cube_size=256)
    image = two_bounces.render(scene)
    count = image.stats["traced_pixels"]
    pixels = traced_ray_pixels(two_bounces, count)
    mirror = mirror_pixels(scene, image)
    if method == "traced":
        np.testing.assert_array_equal(pixels, mirror)
    else:
        assert 0 < count < len(mirror) // 10
        assert np.all(np.diff(pixels) > 0) and np.all(np.isin(pixels, mirror))


def test_hybrid_is_depth_where_the_march_answers_and_traced_where_it_traces(two_bounces):
    """So hybrid's error is depth's (the cube map's resolution) on the pixels it does not trace."""
    hybrid = two_bounces.render(mirror_sphere(method="hybrid", cube_size=256))
    traced = np.zeros(hybrid.tri_id.size, bool)
    traced[traced_ray_pixels(two_bounces, hybrid.stats["traced_pixels"])] = True
    traced = traced.reshape(hybrid.tri_id.shape)
    assert traced.any()
    depth = two_bounces.render(mirror_sphere(method="depth", cube_size=256))
    np.testing.assert_array_equal(hybrid.rgb[~traced], depth.rgb[~traced])
    full = two_bounces.render(mirror_sphere(method="traced", cube_size=256))
    np.testing.assert_array_equal(hybrid.rgb[traced], full.rgb[traced])
    assert np.abs(depth.rgb[traced] - full.rgb[traced]).max() > 0.1


def test_a_concave_mirror_reflects_itself_only_when_traced(two_bounces):
    """The cube map leaves the reflector out: the depth method misses the torus seen in itself."""
    truth = render_truth(concave_mirror("traced"), max_bounces=2, self_hits=True)
    depth = mirror_error(two_bounces.render(concave_mirror("depth")).rgb, truth)["mae"]
    traced = mirror_error(two_bounces.render(concave_mirror("traced")).rgb, truth)["mae"]
    assert depth > 10 * traced and depth > 0.01


def test_the_second_bounce_shows_the_mirror_in_the_mirror():
    scene = facing_mirrors("traced")
    one = Renderer(settings=RenderSettings(max_bounces=1)).render(scene)
    truth_one = render_truth(scene, max_bounces=1, self_hits=True)
    truth_two = render_truth(scene, max_bounces=2, self_hits=True)
    assert mirror_error(one.rgb, truth_one)["mae"] <= TRACED_MAE
    # A second bounce changes the mirrors' pixels by more than the tolerance: the tests above see it.
    assert mirror_error(truth_one.rgb, truth_two)["mae"] > 5 * TRACED_MAE


def test_hybrid_traces_a_few_pixels_and_removes_most_of_depths_error(two_bounces):
    """On the mirror ball the cube map cannot answer where the march passes behind the crate as
    seen from the ball's centre: hybrid traces those pixels only."""
    truth = render_truth(mirror_sphere(method="traced", cube_size=256), max_bounces=2, self_hits=True)
    depth = two_bounces.render(mirror_sphere(method="depth", cube_size=256))
    hybrid = two_bounces.render(mirror_sphere(method="hybrid", cube_size=256))
    depth_mae = mirror_error(depth.rgb, truth)["mae"]
    hybrid_mae = mirror_error(hybrid.rgb, truth)["mae"]
    assert 0.0 < hybrid.stats["traced_fraction"] < 0.1
    assert hybrid_mae < 0.6 * depth_mae


def test_hybrid_traces_every_pixel_of_a_reflector_that_may_reflect_itself(two_bounces):
    image = two_bounces.render(concave_mirror("hybrid"))
    assert image.stats["traced_fraction"] == 1.0
    truth = render_truth(concave_mirror("traced"), max_bounces=2, self_hits=True)
    assert mirror_error(image.rgb, truth)["mae"] <= TRACED_MAE


def test_max_bounces_is_checked():
    with pytest.raises(SceneError, match="settings.max_bounces"):
        RenderSettings(max_bounces=0)


def test_convexity_decides_which_reflectors_may_reflect_themselves():
    from clreflect.host.layout import is_convex

    sphere = primitives.sphere(1.0, 16, 8)
    assert is_convex(Object(sphere)) and is_convex(Object(primitives.box())) and is_convex(Object(primitives.plane()))
    assert not is_convex(Object(primitives.torus(1.0, 0.3, 32, 16)))
    # Two convex pieces in one object: a ray leaving one may hit the other.
    two = dataclasses.replace(
        sphere,
        positions=np.vstack([sphere.positions, sphere.positions + 5.0]),
        normals=np.vstack([sphere.normals] * 2),
        uvs=np.vstack([sphere.uvs] * 2),
        faces=np.vstack([sphere.faces, sphere.faces + len(sphere.positions)]),
    )
    assert not is_convex(Object(two))


def test_traced_and_hybrid_are_candidates_of_quality_auto():
    """Issue 20 item 3: `quality = "auto"` weighs both tracing methods: hybrid at every cube
    size, traced once (it renders no cube map); a budget below what any cube map can reach
    takes traced."""
    from clreflect.reference.quality import CUBE_SIZES, choose, ranked_candidates

    scene = flat_mirror(64, "box", width=160, height=120)
    ((_, candidates),) = ranked_candidates(scene)
    methods = [method for _, _, method, _, _ in candidates]
    assert methods.count("hybrid") == len(CUBE_SIZES) and methods.count("traced") == 1
    (choice,) = choose(scene, 1e-3)
    assert choice.method == "traced" and choice.meets_budget
    cube_errors = [err for _, err, method, _, _ in candidates if method != "traced"]
    assert min(cube_errors) > 1e-3


def test_quality_models_hybrid_no_better_than_depth_where_it_traces_nothing(two_bounces):
    """The auto model is an upper envelope: on a flat mirror hybrid traces no pixel (the march
    answers everywhere), so its error is depth's, resolution term and all, and the model must
    not predict less."""
    from clreflect.reference.quality import ranked_candidates

    scene = flat_mirror(64, "hybrid", width=160, height=120)
    image = two_bounces.render(scene)
    assert image.stats["traced_pixels"] == 0
    measured = mirror_error(image.rgb, render_truth(scene, max_bounces=2, self_hits=True))["mae"]
    ((_, candidates),) = ranked_candidates(scene)
    predicted = {(method, size): err for _, err, method, size, _ in candidates}
    assert measured <= predicted["hybrid", 64]
    assert predicted["hybrid", 64] >= predicted["depth", 64]
