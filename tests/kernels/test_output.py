"""The output stage's sRGB encoding against the exact piecewise formula (clreflect.colors)."""

import numpy as np

from clreflect.colors import linear_to_srgb
from tests.kernels.test_shade import texture_quad_scene


def test01_srgb_encoding_within_half_a_level(renderer):
    # Every 8-bit level's neighbourhood, shown as emissive texels of an odd-sized image
    # (so the last group of four pixels is partial).
    levels = np.linspace(0, 1, 7 * 37, dtype=np.float32).reshape(7, 37, 1)
    texels = np.repeat(levels, 3, axis=2)
    texels[..., 1] *= 0.5
    image = renderer.render(texture_quad_scene(texels, "nearest"))
    want = linear_to_srgb(image.rgb.astype(np.float64)) * 255
    assert np.abs(image.srgb - want).max() <= 0.5 + 1e-3
    assert image.srgb.shape == (7, 37, 3)
