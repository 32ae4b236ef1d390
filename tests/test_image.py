"""Image outputs: every format against an independent encode or read-back, notebooks' PNG,
bad paths and bit depths refused before anything is written."""

import io

import numpy as np
import OpenEXR
import png
import pytest
from PIL import Image as PILImage

from clreflect.image import Image
from clreflect.scene.model import SceneError


def _srgb8(rgb):
    """The IEC 61966-2-1 encode in float64, rounded to 8 bits (independent of clreflect's)."""
    c = np.clip(rgb.astype(np.float64), 0, 1)
    encoded = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return encoded


@pytest.fixture
def image():
    rng = np.random.default_rng(7)
    rgb = rng.uniform(-0.1, 1.3, (12, 20, 3)).astype(np.float32)  # out-of-range values too
    srgb = np.round(_srgb8(rgb) * 255).astype(np.uint8)
    return Image(rgb=rgb, srgb=srgb, stats={"box_misses": 3, "sphere_misses": 0, "retries": 1})


def test01_png_8_and_16_bit(tmp_path, image):
    image.save(tmp_path / "a.png")
    assert np.array_equal(np.asarray(PILImage.open(tmp_path / "a.png")), image.srgb)
    image.save(tmp_path / "b.png", bits=16)
    width, height, rows, info = png.Reader(filename=str(tmp_path / "b.png")).asDirect()
    assert info["bitdepth"] == 16 and (width, height) == (20, 12)
    sixteen = np.vstack([np.asarray(r, np.uint16) for r in rows]).reshape(12, 20, 3)
    assert np.abs(sixteen / 65535.0 - _srgb8(image.rgb)).max() <= 0.5 / 65535 + 1e-9


def test02_jpeg_and_exr(tmp_path, image):
    # JPEG is lossy: a smooth gradient comes back within a few levels.
    ramp = np.linspace(0, 1, 32 * 48 * 3).reshape(32, 48, 3).astype(np.float32)
    smooth = Image(rgb=ramp, srgb=np.round(_srgb8(ramp) * 255).astype(np.uint8))
    smooth.save(tmp_path / "a.jpg")
    jpeg = np.asarray(PILImage.open(tmp_path / "a.jpg"), dtype=np.float64)
    assert jpeg.shape == smooth.srgb.shape and np.abs(jpeg - smooth.srgb).mean() < 3
    image.save(tmp_path / "half.exr")
    image.save(tmp_path / "float.exr", bits=32)
    half = OpenEXR.File(str(tmp_path / "half.exr")).channels()["RGB"].pixels
    full = OpenEXR.File(str(tmp_path / "float.exr")).channels()["RGB"].pixels
    assert half.dtype == np.float16 and full.dtype == np.float32
    assert np.array_equal(full, image.rgb)  # linear, unclamped
    assert np.allclose(half, image.rgb, rtol=1e-3, atol=1e-4)


def test03_notebook_and_pil(image):
    assert np.array_equal(np.asarray(image.to_pil()), image.srgb)
    shown = PILImage.open(io.BytesIO(image._repr_png_()))
    assert shown.format == "PNG" and np.array_equal(np.asarray(shown), image.srgb)


def test04_notes_name_each_non_zero_fallback(image):
    notes = image.notes()
    assert len(notes) == 2
    assert notes[0].startswith("box_misses = 3:") and notes[1].startswith("retries = 1:")
    auto = {
        "object": "ball",
        "method": "depth",
        "cube_size": 128,
        "segments": 48,
        "measured_error": 0.0123,
        "meets_budget": True,
        "measured_ms": 4.5,
        "max_error": 0.04,
        "scene_method": "box",
    }
    (line,) = Image(rgb=image.rgb, srgb=image.srgb, stats={"auto": [auto]}).notes()
    assert "'ball'" in line and "depth" in line and "128" in line and "48 sphere segments" in line
    assert "0.0123" in line and "met" in line and "replaces the scene's method 'box'" in line


@pytest.mark.parametrize(
    "name, bits, message",
    [
        ("a.tif", None, "must end in"),
        ("a.jpg", 16, ".jpg is written with 8 bits"),
        ("a.png", 32, ".png is written with 8 or 16 bits"),
        ("a.exr", 8, ".exr is written with 16 or 32 bits"),
        ("missing/a.png", None, "does not exist"),
    ],
)
def test05_bad_output_is_refused_before_writing(tmp_path, image, name, bits, message):
    with pytest.raises(SceneError, match=message):
        image.save(tmp_path / name, bits=bits)
    assert not any(tmp_path.iterdir())
