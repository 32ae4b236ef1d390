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
METHODS3 = ("depth", "hybrid", "traced")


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
    traversal and the hits' shading launch over): every mirror pixel, each once; when hybrid,
    most of them answered by their hint, a few traversed."""
    scene = mirror_sphere(method=method, cube_size=256)
    image = two_bounces.render(scene)
    count = image.stats["traced_pixels"] + image.stats["hinted_pixels"]
    pixels = traced_ray_pixels(two_bounces, count)
    mirror = mirror_pixels(scene, image)
    np.testing.assert_array_equal(pixels, mirror)
    if method == "traced":
        assert image.stats["hinted_pixels"] == 0
    else:
        assert 0 < image.stats["traced_pixels"] < len(mirror) // 10


def test_hybrid_is_traced_but_for_rays_leaving_a_facet_into_its_neighbour():
    """A hint is taken only where the ray hits the triangle the cube faces show at the march's
    end and enters no other object's box before it, and then gives the traversal's hit bit for
    bit. Without the boxes, rays that pass the crate's corner between two march steps took the
    wall behind it (14 pixels at 320 x 240). What is left: a ray leaving the tessellated ball
    at a grazing angle that the traversal finds hitting the ball itself (0.007 away), which
    hybrid, like the cube map, leaves out for a convex reflector."""
    renderer = Renderer(settings=RenderSettings(max_bounces=2))
    images = {m: renderer.render(mirror_sphere(256, m, width=320, height=240)) for m in ("hybrid", "traced")}
    hybrid, traced = images["hybrid"], images["traced"]
    assert hybrid.stats["hinted_pixels"] > 0.9 * hybrid.stats["trace_candidates"]
    differs = np.abs(hybrid.rgb - traced.rgb).max(axis=2) > 0.0
    assert differs.sum() <= 2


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


@pytest.mark.parametrize(
    "build, traversed", [(mirror_sphere, 0.1), (mirror_cube, 0.1), (flat_mirror, 0.1), (facing_mirrors, 0.2)]
)
def test_hybrid_has_traceds_error_and_traverses_a_few_rays(two_bounces, build, traversed):
    """Issue 20 item 3: hybrid within 1.2 x traced's error (both 5e-6 or below here); depth's
    error is its cube map's resolution, two thousand times as much on the ball. Facing mirrors:
    a hint on the other mirror is its first hit, the second bounce is traversed."""
    truth = render_truth(build(method="traced", cube_size=256), max_bounces=2, self_hits=True)
    mae = {m: mirror_error(two_bounces.render(build(method=m, cube_size=256)).rgb, truth)["mae"] for m in METHODS3}
    hybrid = two_bounces.render(build(method="hybrid", cube_size=256))
    assert mae["hybrid"] <= 1.2 * mae["traced"] + 1e-7
    assert mae["depth"] > 100 * mae["hybrid"]
    assert 0.0 < hybrid.stats["traced_fraction"] < traversed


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
    size, traced once (it renders no cube map); a budget below what any cube-map lookup can
    reach takes one of them: traced here, where a mirror this small costs less to trace than
    a cube map's faces."""
    from clreflect.reference.quality import CUBE_SIZES, choose, ranked_candidates

    scene = flat_mirror(64, "box", width=160, height=120)
    ((_, candidates),) = ranked_candidates(scene)
    methods = [method for _, _, method, _, _ in candidates]
    assert methods.count("hybrid") == len(CUBE_SIZES) and methods.count("traced") == 1
    (choice,) = choose(scene, 1e-3)
    assert choice.method == "traced" and choice.meets_budget
    lookup_errors = [err for _, err, method, _, _ in candidates if method not in ("hybrid", "traced")]
    assert min(lookup_errors) > 1e-3


def test_quality_models_hybrid_as_traced_where_the_march_answers_everywhere(two_bounces):
    """The auto model is an upper envelope: on a flat mirror at cube 64 the march answers every
    pixel, each hint is verified against the ray, so hybrid's error is traced's, and the model
    predicts traced's floor for it, below depth's resolution term."""
    from clreflect.reference.quality import ranked_candidates

    scene = flat_mirror(64, "hybrid", width=160, height=120)
    image = two_bounces.render(scene)
    assert image.stats["hinted_pixels"] > 0.9 * image.stats["trace_candidates"]
    measured = mirror_error(image.rgb, render_truth(scene, max_bounces=2, self_hits=True))["mae"]
    ((_, candidates),) = ranked_candidates(scene)
    predicted = {(method, size): err for _, err, method, size, _ in candidates}
    assert measured <= predicted["hybrid", 64] < predicted["depth", 64]
