"""Every size and parallelism knob is a -D macro; changing one must not change the image."""

import dataclasses

import numpy as np
import pytest

from clreflect import Renderer, RenderSettings
from clreflect.scenes import load_default_scene
from tests.conftest import KNOB_VARIANTS


@pytest.fixture(scope="module")
def scene():
    s = load_default_scene()
    return dataclasses.replace(s, camera=dataclasses.replace(s.camera, width=100, height=76))


@pytest.fixture(scope="module")
def reference(scene, renderer_of):
    return renderer_of(RenderSettings()).render(scene)


@pytest.mark.parametrize("knobs", KNOB_VARIANTS, ids=lambda k: ",".join(f"{a}={b}" for a, b in k.items()))
def test01_knobs_leave_the_image_bit_identical(scene, reference, renderer_of, knobs):
    """Arithmetic order does not depend on these knobs, so the images are bit-identical (the
    variants, tests/conftest.py, share their builds with the lane tests)."""
    image = renderer_of(RenderSettings(**knobs)).render(scene)
    assert np.array_equal(image.tri_id, reference.tri_id)
    assert np.array_equal(image.rgb, reference.rgb)


def test02_subpixel_precision_moves_only_edge_pixels(scene, reference):
    """Snapping precision changes which triangle owns a pixel only along edges."""
    image = Renderer(settings=RenderSettings(subpixel_bits=2)).render(scene)
    moved = (image.tri_id != reference.tri_id).mean()
    assert 0 < moved < 0.05, "the knob must take effect, and only at the (many, small) triangles' edges"
    assert np.abs(image.rgb - reference.rgb).mean() < 2e-3
