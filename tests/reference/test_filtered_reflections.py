"""Filtered reflections (cube_filter "trilinear"): the mip chains, the per-pixel level, and the
image against the box-filtered truth, still and in motion."""

import math

import numpy as np
import pytest

from clreflect import Camera, Environment, Material, Mesh, Object, Reflection, Renderer, Scene
from clreflect.reference import accuracy
from clreflect.reference import cubemap as cubemap_ref
from clreflect.reference import reflect as reflect_ref
from clreflect.reference.truth import render_truth
from clreflect.scene import primitives
from clreflect.scenes import mirror as mirror_scenes

from .test_reflections import SEAM_AXIS, direction_environment

CUBE_SIZES = (64, 128, 256, 512)


@pytest.fixture(scope="module")
def trilinear(renderer_with):
    """The session's fitted settings with trilinear cube lookups (what a scene asking for them
    builds, as in the quality and sweep tests)."""
    return renderer_with(cube_filter="trilinear")


def noise_environment(size, seed=3):
    rng = np.random.default_rng(seed)
    return Environment(rng.random((6, size, size, 3)).astype(np.float32), name="noise")


def flat_mirror_scene(size, height):
    """A mirror facing a camera that looks at it obliquely, in a static environment of `size`.

    The mirror's normal is constant, so each pixel's reflected ray cone is the pixel's own
    angle, which the test can restate exactly.
    """
    corners = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], float)
    mesh = Mesh(corners, np.tile([0, 0, 1.0], (4, 1)), np.zeros((4, 2)), [[0, 1, 2], [0, 2, 3]], name="flat")
    mirror = Object(
        mesh,
        Material(color=(0, 0, 0), reflectivity=1.0),
        reflection=Reflection(method="classic", cube_size=size),
        name="mirror",
    )
    cam = Camera(position=(0.7, 0.4, 3.0), target=(0, 0, 0), fov_y=50.0, width=3 * height // 2, height=height)
    return Scene(cam, (mirror,), environment=noise_environment(size))


def test_mip_chain_is_the_two_by_two_mean_of_each_face(trilinear):
    scene = mirror_scenes.mirror_sphere(64, "box", width=80, height=60)
    trilinear.render(scene)
    level0 = trilinear.pipeline.read_cube_map(0)
    chain = cubemap_ref.mip_chain(level0)
    got = trilinear.pipeline.read_cube_mips(0)
    assert [g.shape[1] for g in got] == [32, 16, 8, 4, 2, 1]
    for level, (kernel, ref) in enumerate(zip(got, chain[1:]), start=1):
        np.testing.assert_allclose(kernel, ref, rtol=1e-5, atol=1e-5, err_msg=f"level {level}")


def test_odd_sizes_stop_the_chain():
    assert cubemap_ref.mip_chain(np.zeros((6, 24, 24, 3)))[-1].shape[1] == 3
    assert len(cubemap_ref.mip_chain(np.zeros((6, 5, 5, 3)))) == 1


def test_flat_mirror_matches_the_trilinear_reference(trilinear):
    """Constant normal: the cone is one pixel's angle, 2 / (height * cot(fov / 2)); the image must
    be the reference trilinear lookup at the reference level along the mirror directions."""
    size, height = 256, 32
    scene = flat_mirror_scene(size, height)
    image = trilinear.render(scene)
    np.testing.assert_allclose(trilinear.pipeline.read_cube_map(0)[..., :3], scene.environment.faces, atol=1e-4)
    truth = render_truth(scene)
    mask = accuracy.mirror_mask(truth)
    assert mask.sum() > 200
    dirs = reflect_ref.mirror_direction(truth.points[mask], truth.normals[mask], scene.camera.position)
    chain = cubemap_ref.mip_chain(scene.environment.faces)
    cone = 2.0 / (height / math.tan(math.radians(scene.camera.fov_y) / 2))
    lod = cubemap_ref.cube_lod(size, len(chain), dirs, np.full(len(dirs), cone))
    assert lod.min() > 0.5 and lod.max() < len(chain) - 1  # a real level, blended
    expect = cubemap_ref.sample_cube_trilinear(chain, dirs, lod)
    np.testing.assert_allclose(image.rgb[mask], expect, atol=2e-3)
    # Bilinear at level 0 is another image: the level matters.
    assert np.abs(cubemap_ref.sample_cube(chain[0], dirs) - expect).mean() > 0.05


def test_seamless_across_the_cube_edges(trilinear):
    """test08's ball in a smooth environment seen from both sides: every level blends across face
    edges, so the filtered mirror stays within a blur's difference of the truth (a wrong
    neighbour face would be off by a texel's colour change, ~0.02, at that level more)."""
    size = 32
    ball = Object(
        primitives.sphere(1.0, 128, 64),
        Material(color=(0, 0, 0), reflectivity=1.0),
        reflection=Reflection(method="classic", cube_size=size),
        name="ball",
    )
    for side in (1.0, -1.0):
        eye = tuple(side * 3.2 * SEAM_AXIS)
        scene = Scene(
            Camera(position=eye, target=(0, 0, 0), fov_y=42.0, width=128, height=128),
            (ball,),
            environment=direction_environment(size),
        )
        image = trilinear.render(scene)
        truth = render_truth(scene)
        mask = accuracy.mirror_mask(truth)
        diff = np.abs(image.rgb[mask] - truth.rgb[mask]).max(axis=1)
        assert diff.max() < 6e-3, (side, diff.max())


@pytest.fixture(scope="module")
def sphere_errors(renderer, trilinear):
    """Mirror-pixel MAE of bilinear and trilinear on the mirror ball at every cube size, against
    the 4 x 4 box-filtered truth."""
    truth = render_truth(mirror_scenes.mirror_sphere(64, "depth"), samples=4)
    out = {}
    for size in CUBE_SIZES:
        scene = mirror_scenes.mirror_sphere(size, "depth")
        for name, r in (("bilinear", renderer), ("trilinear", trilinear)):
            out[name, size] = accuracy.image_error(r.render(scene).rgb, truth)["mirror"]["mae"]
    return out


@pytest.mark.parametrize("size", CUBE_SIZES)
def test_trilinear_is_closer_to_the_box_filtered_truth(sphere_errors, size):
    assert sphere_errors["trilinear", size] < sphere_errors["bilinear", size]


def test_trilinear_error_does_not_grow_with_the_cube_size(sphere_errors):
    # Bilinear minifies a finer cube map worse; the filtered lookup converges.
    assert sphere_errors["bilinear", 512] > sphere_errors["bilinear", 64]
    assert sphere_errors["trilinear", 512] <= 1.05 * sphere_errors["trilinear", 64]


@pytest.mark.parametrize("size", (256, 512))
def test_trilinear_halves_the_flicker_of_a_slow_orbit(renderer, trilinear, size):
    scene = mirror_scenes.mirror_sphere(size, "depth")
    truths = accuracy.orbit_truths(scene, frames=4, degrees=0.5, samples=4)
    bilinear = accuracy.orbit_flicker(renderer, scene, truths)
    filtered = accuracy.orbit_flicker(trilinear, scene, truths)
    assert bilinear["truth"] == filtered["truth"] > 0
    assert filtered["excess"] <= 0.5 * bilinear["excess"], (filtered, bilinear)


def test_a_scene_chooses_its_filter_and_the_cli_overrides_it(renderer, trilinear, tmp_path):
    import dataclasses

    from clreflect.cli import main

    scene = mirror_scenes.mirror_sphere(128, "box", width=48, height=36)
    own = Renderer()
    asked = own.render(dataclasses.replace(scene, cube_filter="trilinear"))
    assert own.pipeline.settings.cube_filter == "trilinear" and own.settings.cube_filter == "bilinear"
    np.testing.assert_array_equal(asked.rgb, trilinear.render(scene).rgb)
    np.testing.assert_array_equal(own.render(scene).rgb, renderer.render(scene).rgb)
    assert not np.array_equal(asked.rgb, renderer.render(scene).rgb)
    path = tmp_path / "ball.toml"
    path.write_text(
        'cube_filter = "trilinear"\nambient = [0.5, 0.5, 0.5]\n'
        "[camera]\nposition = [0, 1, 4]\ntarget = [0, 1, 0]\nwidth = 32\nheight = 24\n"
        "[[lights]]\nposition = [0, 4, 4]\n"
        '[[objects]]\nprimitive = "sphere"\nposition = [0, 1, 0]\nreflectivity = 1.0\n'
        '[[objects]]\nprimitive = "box"\nposition = [2, 1, 0]\n'
    )
    filtered, plain = tmp_path / "filtered.npy", tmp_path / "plain.npy"
    assert main(["render", str(path), "-o", str(filtered)]) == 0
    assert main(["render", str(path), "-o", str(plain), "--cube-filter", "bilinear"]) == 0
    assert not np.array_equal(np.load(filtered), np.load(plain))
