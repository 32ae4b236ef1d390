"""The output stage's sRGB encoding against the exact piecewise formula (clreflect.scene.colors)."""

import numpy as np

from clreflect.scene.colors import linear_to_srgb
from tests.kernels.test_shade import texture_quad_scene


def test01_srgb_encoding_within_half_a_level(renderer):
    # Every 8-bit level's neighbourhood, densely (about 60 values a level), shown as emissive
    # texels of an odd-sized image (so the last group of 16 pixels is partial).
    levels = np.linspace(0, 1, 59 * 263, dtype=np.float32).reshape(59, 263, 1)
    texels = np.repeat(levels, 3, axis=2)
    texels[..., 1] *= 0.5
    image = renderer.render(texture_quad_scene(texels, "nearest"))
    want = linear_to_srgb(image.rgb.astype(np.float64)) * 255
    assert np.abs(image.srgb - want).max() <= 0.5 + 1e-3
    # Away from the exact halves, the nearest level exactly (the polynomials err ~1.5e-4 levels).
    clear = np.abs(want - np.floor(want) - 0.5) > 1e-3
    assert np.array_equal(image.srgb[clear], np.rint(want[clear]))
    assert image.srgb.shape == (59, 263, 3)
