"""Tests for the box-filtered truth (render_truth(samples=N)) and the image grading against it."""

import math

import numpy as np
import pytest
from scipy import ndimage

from clreflect.reference import accuracy, truth
from clreflect.scene.model import Camera, Material, Mesh, Object, Scene
from clreflect.scenes import mirror

from .test_truth import sphere

WHITE = Material(color=(0, 0, 0), emissive=(1, 1, 1))


def rectangle(x0, x1, y0, y1):
    """An axis-aligned rectangle in the z = 0 plane facing +Z."""
    p = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    return Mesh(p, n, np.zeros((4, 2)), np.array([[0, 1, 2], [0, 2, 3]]), name="rectangle")


def edge_scene(x_edge, width=40, height=8):
    """A white rectangle right of world x = x_edge on black, seen head-on from z = 5."""
    cam = Camera(position=(0, 0, 5), fov_y=30, width=width, height=height)
    return Scene(cam, (Object(rectangle(x_edge, 10.0, -10.0, 10.0), WHITE),))


def edge_column(scene, x_edge):
    """The image x (pixels from the left edge) where the rectangle's edge projects."""
    cam = scene.camera
    tan_x = math.tan(math.radians(cam.fov_y) / 2) * cam.width / cam.height
    return (x_edge / 5.0 / tan_x + 1.0) * cam.width / 2.0


def test_one_sample_is_the_pixel_centre_truth():
    scene = mirror.mirror_sphere(64, "box", width=32, height=24)
    centre, one = truth.render_truth(scene), truth.render_truth(scene, samples=1)
    np.testing.assert_array_equal(centre.rgb, one.rgb)
    assert one.samples == 1 and not one.edges.any()


def test_offsets_take_one_ray_in_every_cell():
    n = 4
    offsets = truth.sample_offsets(5, 3, n)
    assert offsets.shape == (15, n * n, 2) and (offsets >= 0).all() and (offsets < 1).all()
    cells = np.floor(offsets * n).astype(int)
    for pixel in cells:
        assert len({tuple(c) for c in pixel}) == n * n
    # Fixed: every frame of a sequence samples the same sub-pixel positions.
    np.testing.assert_array_equal(offsets, truth.sample_offsets(5, 3, n))
    np.testing.assert_array_equal(truth.sample_offsets(2, 2, 1), np.full((4, 1, 2), 0.5))


def test_offsets_through_the_centre_are_the_primary_rays():
    cam = Camera(position=(1, 2, 3), target=(0, 0, 0), fov_y=50, width=7, height=5)
    _, dirs = cam.primary_rays()
    i, j = np.meshgrid(np.arange(7), np.arange(5))
    xy = np.stack([i.ravel() + 0.5, j.ravel() + 0.5], -1)
    np.testing.assert_allclose(truth.camera_rays(cam, xy), dirs, atol=1e-15)


@pytest.mark.parametrize("x_edge", [0.13, -0.31])
def test_box_filter_is_the_covered_fraction(x_edge):
    n = 8
    scene = edge_scene(x_edge)
    img = truth.render_truth(scene, samples=n)
    u = edge_column(scene, x_edge)
    coverage = np.clip(np.arange(scene.camera.width) + 1.0 - u, 0.0, 1.0)
    # Per row of cells a jittered ray decides one cell: off by at most one cell's width.
    for row in img.rgb[..., 0]:
        assert np.abs(row - coverage).max() <= 1.0 / n + 1e-12
    # Over the image's rows the jitter averages out.
    assert np.abs(img.rgb[..., 0].mean(0) - coverage).max() < 0.5 / n
    # Pixels wholly on one side are exact.
    whole = (coverage == 0) | (coverage == 1)
    np.testing.assert_array_equal(img.rgb[:, whole, 0], np.broadcast_to(coverage[whole], img.rgb[:, whole, 0].shape))


def test_edges_are_the_pixels_the_edge_crosses():
    scene = edge_scene(0.13)
    img = truth.render_truth(scene, samples=4)
    column = int(edge_column(scene, 0.13))
    assert img.edges[:, column].all()
    others = np.ones(scene.camera.width, bool)
    others[column] = False
    assert not img.edges[:, others].any()


def test_facet_seams_are_no_edges_but_silhouettes_are():
    cam = Camera(position=(0, 0, 5), fov_y=30, width=48, height=36)
    scene = Scene(cam, (Object(sphere(3), WHITE),))
    img = truth.render_truth(scene, samples=4)
    centre = truth.render_truth(scene)
    inside = centre.object_id == 0
    # An icosphere's neighbouring facets turn by a few degrees: seams, not creases.
    interior = ndimage.binary_erosion(inside, iterations=2)
    assert not img.edges[interior].any()
    # The silhouette's pixels are edges, and only pixels next to it.
    band = ndimage.binary_dilation(inside, iterations=1) & ~ndimage.binary_erosion(inside, iterations=1)
    assert img.edges.sum() > 0.5 * (inside & ~ndimage.binary_erosion(inside)).sum()
    assert not img.edges[~band].any()


def test_image_error_grades_all_edge_and_mirror_pixels():
    scene = mirror.mirror_sphere(64, "box", width=48, height=36)
    box = truth.render_truth(scene, samples=4)
    centre = truth.render_truth(scene)
    perfect = accuracy.image_error(box.rgb, box)
    assert set(perfect) == {"all", "edges", "mirror"}
    assert all(v["mae"] == 0.0 and v["psnr"] == math.inf for v in perfect.values())
    assert perfect["all"]["pixels"] == 48 * 36 and perfect["edges"]["pixels"] == box.edges.sum()
    assert perfect["mirror"]["pixels"] == accuracy.mirror_mask(box).sum()
    # The centre samples stair-step the edges: their error is above the image's (whose sharp
    # texture patterns alias too).
    stepped = accuracy.image_error(centre.rgb, box)
    assert stepped["edges"]["mae"] > 1.5 * stepped["all"]["mae"] > 0
    # Against a one-ray truth there are no edge pixels to grade.
    assert "edges" not in accuracy.image_error(centre.rgb, centre)
