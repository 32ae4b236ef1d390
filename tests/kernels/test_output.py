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


def test02_srgb_bytes_identical_at_4_8_and_16_lanes(renderer, monkeypatch):
    """The encoding takes the same operations per channel at every vector width (16 channels a
    work-item, as 16 / width vectors stepped side by side), so the bytes are identical."""
    from clreflect import Renderer
    from clreflect.host import program

    levels = np.linspace(0, 1, 17 * 101, dtype=np.float32).reshape(17, 101, 1)
    scene = texture_quad_scene(np.repeat(levels, 3, axis=2), "nearest")
    native = program.device_options
    images = {}
    for width in (4, 8, 16):
        options = tuple(o for o in native(renderer.device) if not o.startswith("-DCLR_VECTOR_WIDTH="))
        monkeypatch.setattr(program, "device_options", lambda d, o=options, w=width: (*o, f"-DCLR_VECTOR_WIDTH={w}"))
        images[width] = Renderer(device=renderer.device, settings=renderer.pipeline.settings).render(scene).srgb
    assert np.array_equal(images[4], images[8]) and np.array_equal(images[8], images[16])
