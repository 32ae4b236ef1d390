"""Property tests of the files around a scene: texture images of every Pillow mode and format
(whole, truncated or with bytes flipped) and output targets of every kind. Each case ends in
one clear SceneError line or a correct result, never a traceback or a half-written file.

Example counts come from the hypothesis profile (tests/conftest.py): few in CI, thousands
with CLREFLECT_HYPOTHESIS_PROFILE=fuzz."""

import io
import os

import numpy as np
from hypothesis import assume, event, given
from hypothesis import strategies as st
from PIL import Image as PILImage

from clreflect.image import Image
from clreflect.io.loaders import load_texture
from clreflect.scene.colors import srgb_to_linear
from clreflect.scene.model import SceneError

MODES = ("1", "L", "LA", "P", "RGB", "RGBA", "I;16", "I", "F", "CMYK")
FORMATS = {"PNG": ".png", "TIFF": ".tif", "BMP": ".bmp", "JPEG": ".jpg", "GIF": ".gif", "WEBP": ".webp", "PPM": ".ppm"}


def reference_texels(path, color_space):
    """Independent of the loader's code tables: Pillow's pixels in float64, then the sRGB curve."""
    with PILImage.open(path) as img:
        img.load()
        if img.mode == "F":
            pixels = np.asarray(img, np.float64)
        elif img.mode.startswith("I"):
            pixels = np.asarray(img, np.float64) / 65535.0
        else:
            pixels = np.asarray(img.convert("RGB"), np.float64) / 255.0
    if pixels.ndim == 2:
        pixels = np.repeat(pixels[:, :, None], 3, axis=2)
    return (srgb_to_linear(pixels) if color_space == "srgb" else pixels).astype(np.float32)


@st.composite
def images(draw):
    mode = draw(st.sampled_from(MODES))
    w, h = draw(st.integers(1, 40)), draw(st.integers(1, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if mode == "F":
        data = rng.uniform(-0.5, 2.0, (h, w)).astype(np.float32)
        img = PILImage.fromarray(data, "F")
    elif mode in ("I;16", "I"):
        img = PILImage.fromarray(rng.integers(0, 65536, (h, w)).astype(np.uint16))
        img = img if mode == "I;16" else img.convert("I")
    else:
        img = PILImage.fromarray(rng.integers(0, 256, (h, w, 3)).astype(np.uint8), "RGB").convert(mode)
    return img


@given(
    img=images(),
    fmt=st.sampled_from(sorted(FORMATS)),
    color_space=st.sampled_from(["srgb", "linear"]),
    damage=st.sampled_from(["none", "none", "truncate", "flip"]),
    cut=st.floats(0.0, 1.0),
    flips=st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), min_size=1, max_size=8),
)
def test01_texture_files_load_exactly_or_fail_in_one_line(tmp_path_factory, img, fmt, color_space, damage, cut, flips):
    buf = io.BytesIO()
    try:
        img.save(buf, format=fmt)
    except (OSError, ValueError, KeyError):
        assume(False)  # Pillow cannot write this mode in this format
    data = bytearray(buf.getvalue())
    if damage == "truncate":
        data = data[: int(cut * len(data))]
    elif damage == "flip":
        for where, value in flips:
            data[min(int(where * len(data)), len(data) - 1)] = value
    folder = tmp_path_factory.mktemp("tex")
    path = folder / f"t{FORMATS[fmt]}"
    path.write_bytes(bytes(data))
    try:
        texture = load_texture({"path": path.name, "color_space": color_space}, folder, "objects[0].color_texture")
    except SceneError as exc:
        message = str(exc)
        assert message.startswith("objects[0].color_texture: ") and "\n" not in message, message
        event(f"refused ({damage})")
        return
    event(f"loaded ({damage})")
    want = reference_texels(path, color_space)
    assert texture.texels.shape == want.shape and texture.texels.dtype == np.float32
    assert np.array_equal(texture.texels, want)


KINDS = (
    "new",
    "existing",
    "folder",
    "missing_parent",
    "bad_suffix",
    "no_suffix",
    "symlink",
    "dangling_symlink",
    "symlink_loop",
    "fifo",
    "nul",
    "unicode",
    "stale_temporary",
)


@given(kind=st.sampled_from(KINDS), suffix=st.sampled_from([".png", ".npy", ".PNG"]), seed=st.integers(0, 2**16))
def test02_output_targets_get_the_image_or_one_line_and_no_debris(tmp_path_factory, kind, suffix, seed):
    rng = np.random.default_rng(seed)
    rgb = rng.uniform(0, 1, (5, 7, 3)).astype(np.float32)
    image = Image(rgb=rgb, srgb=(rgb * 255).astype(np.uint8))
    folder = tmp_path_factory.mktemp("out")
    target = folder / f"out{suffix}"
    if kind == "existing":
        target.write_bytes(b"old")
    elif kind == "folder":
        target.mkdir()
    elif kind == "missing_parent":
        target = folder / "nowhere" / target.name
    elif kind == "bad_suffix":
        target = folder / "out.gif"
    elif kind == "no_suffix":
        target = folder / "out"
    elif kind == "symlink":
        (folder / "real.bin").write_bytes(b"keep")
        os.symlink(folder / "real.bin", target)
    elif kind == "dangling_symlink":
        os.symlink(folder / "gone.bin", target)
    elif kind == "symlink_loop":
        os.symlink(folder / f"other{suffix}", target)
        os.symlink(target, folder / f"other{suffix}")
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "nul":
        target = folder / f"o\0ut{suffix}"
    elif kind == "unicode":
        target = folder / f"ünï cödé {seed}{suffix}"
    elif kind == "stale_temporary":
        stale = folder / f".{target.name}.abcd1234{target.suffix}"
        stale.write_bytes(b"partial")
        os.utime(stale, (0, 0))
    before = {p.name: (p.is_symlink(), p.is_dir()) for p in folder.iterdir()}
    try:
        written = image.save(target)
    except SceneError as exc:
        message = str(exc)
        assert "\n" not in message and ("out" in message or "o\\x00ut" in message), message
        assert {p.name: (p.is_symlink(), p.is_dir()) for p in folder.iterdir()} == before
        assert kind in ("folder", "missing_parent", "bad_suffix", "no_suffix", "symlink_loop", "fifo", "nul"), kind
        event("refused")
        return
    event("written")
    assert kind not in ("folder", "missing_parent", "bad_suffix", "no_suffix", "symlink_loop", "fifo", "nul"), kind
    assert written == target and target.is_file() and not target.is_symlink()
    if suffix.lower() == ".png":
        assert np.array_equal(np.asarray(PILImage.open(target)), image.srgb)
    else:
        assert np.array_equal(np.load(target), rgb)
    assert not [p for p in folder.iterdir() if p.name.startswith(".")], "temporaries left behind"
    if kind == "symlink":
        assert (folder / "real.bin").read_bytes() == b"keep"  # the link is replaced, not its target
