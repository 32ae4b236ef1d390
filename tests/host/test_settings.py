"""Every size and parallelism knob is a -D macro; changing one must not change the image."""

import dataclasses

import numpy as np
import pytest

from clreflect import Renderer, RenderSettings
from clreflect.scenes import load_default_scene


@pytest.fixture(scope="module")
def scene():
    s = load_default_scene()
    return dataclasses.replace(s, camera=dataclasses.replace(s.camera, width=100, height=76))


@pytest.fixture(scope="module")
def reference(scene):
    return Renderer(settings=RenderSettings()).render(scene)


# Knobs that do not interact share a build (each variant is a full program build, the suite's
# main cost): every knob still takes a value other than the reference's in some variant, the
# three lane widths included, and a failure names the variant's knobs.
@pytest.mark.parametrize(
    "knobs",
    [
        dict(
            tile_log2=3, bin_tiles_log2=4, bin_chunk_log2=0, shade_lanes=4, setup_lanes=4, wg_setup=16, vertex_lanes=4
        ),
        dict(bin_tiles_log2=1, bin_chunk_log2=1, shade_lanes=8, wg_shade=4, setup_lanes=8, wg_setup=8),
        dict(
            bin_chunk_log2=10, shade_lanes=16, wg_shade=4, initial_pool=16, initial_extra=1, setup_lanes=16, wg_setup=2
        ),
        dict(wg_vertex=16, wg_setup=128, wg_bin=1, wg_raster=32, wg_shade=64, wg_output=16),
    ],
    ids=lambda k: ",".join(f"{a}={b}" for a, b in k.items()),
)
def test01_knobs_leave_the_image_bit_identical(scene, reference, knobs):
    """Arithmetic order does not depend on these knobs, so the images are bit-identical."""
    image = Renderer(settings=RenderSettings(**knobs)).render(scene)
    assert np.array_equal(image.tri_id, reference.tri_id)
    assert np.array_equal(image.rgb, reference.rgb)


def test02_subpixel_precision_moves_only_edge_pixels(scene, reference):
    """Snapping precision changes which triangle owns a pixel only along edges."""
    image = Renderer(settings=RenderSettings(subpixel_bits=2)).render(scene)
    moved = (image.tri_id != reference.tri_id).mean()
    assert 0 < moved < 0.05, "the knob must take effect, and only at the (many, small) triangles' edges"
    assert np.abs(image.rgb - reference.rgb).mean() < 2e-3
