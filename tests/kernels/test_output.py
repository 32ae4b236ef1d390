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


def test02_srgb_bytes_identical_at_4_8_and_16_lanes(renderer):
    """The encoding takes the same operations per channel at every vector width (16 channels a
    work-item, as 16 / width vectors stepped side by side), so the bytes are identical. Only
    output.cl is built per width (the stage's kernel on its own, with the options the pipeline
    builds it with but the width), not a whole Renderer's program."""
    import pyopencl as cl

    from clreflect.host import program
    from clreflect.host.stages import OutputStage

    device, settings = renderer.device, renderer.settings
    # An odd pixel count (the last group of 16 pixels is partial), the padding left zero.
    num_pixels = 17 * 101
    levels = np.linspace(0, 1, num_pixels, dtype=np.float32)
    rgb = np.zeros((-(-num_pixels // 16) * 16, 3), np.float32)
    rgb[:num_pixels] = levels[:, None] * np.float32([1.0, 0.5, 0.25])
    flags = cl.mem_flags
    buffers = {
        "rgb": cl.Buffer(device.context, flags.READ_ONLY | flags.COPY_HOST_PTR, hostbuf=rgb),
        "srgb": cl.Buffer(device.context, flags.WRITE_ONLY, rgb.size),
    }
    options = program.build_options(settings) + program.device_options(device)
    images = {}
    for width in (4, 8, 16):
        at_width = tuple(f"-DCLR_VECTOR_WIDTH={width}" if o.startswith("-DCLR_VECTOR_WIDTH=") else o for o in options)
        stage = OutputStage(program._build_file(device, "output", at_width), settings.wg_output)
        stage.enqueue(device.queue, buffers, num_pixels)
        srgb = np.empty(rgb.shape, np.uint8)
        cl.enqueue_copy(device.queue, srgb, buffers["srgb"])
        images[width] = srgb[:num_pixels]
    assert np.array_equal(images[4], images[8]) and np.array_equal(images[8], images[16])
    # And the bytes are the encoding (not, say, a buffer left unwritten).
    want = linear_to_srgb(rgb[:num_pixels].astype(np.float64)) * 255
    assert np.abs(images[8] - want).max() <= 0.5 + 1e-3
