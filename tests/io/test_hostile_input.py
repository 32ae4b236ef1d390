"""Hostile input, round two: every failure is one line naming the file, field or value (no
traceback, no NumPy warning), only regular files are read, memory follows the image's size,
saves leave no temporaries behind, and a Renderer shared by threads hands each its own frame."""

import errno
import os
import re
import threading
import time
import tracemalloc
import warnings

import numpy as np
import pytest
from PIL import Image as PILImage

from clreflect import Camera, Light, Material, Object, Scene, cli
from clreflect import image as image_mod
from clreflect.image import Image
from clreflect.io.loaders import load_mesh, load_texture
from clreflect.io.scenefile import load_scene
from clreflect.render import Renderer
from clreflect.scene import primitives
from clreflect.scene.model import SceneError

SCENE = """
[camera]
position = [0, 0, 4]
target = [0, 0, 0]
width = 32
height = 24
[[lights]]
position = [2, 3, 4]
[[objects]]
primitive = "sphere"
{extra}
"""


def write_scene(tmp_path, extra="", name="s.toml"):
    path = tmp_path / name
    path.write_text(SCENE.format(extra=extra))
    return path


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("clreflect: error: "), err
    assert "Traceback" not in err
    return lines[0]


# ---- output targets ---------------------------------------------------------------------


def test01_output_naming_a_folder_is_refused_before_rendering(tmp_path, capsys, monkeypatch):
    (tmp_path / "out.png").mkdir()
    monkeypatch.setattr(Renderer, "render", lambda *a: pytest.fail("rendered before checking the output"))
    assert cli.main(["render", "-o", str(tmp_path / "out.png")]) == 2
    assert one_error_line(capsys).endswith("out.png: is a folder; name the output file inside it")


def test02_read_only_folder_is_refused_before_rendering(tmp_path, capsys, monkeypatch):
    # Tests run as any user, root included (who may write anywhere): the file system's answer
    # is simulated where the check asks it.
    class ReadOnly:
        f_flag = os.ST_RDONLY

    monkeypatch.setattr(image_mod.os, "access", lambda path, mode: False)
    monkeypatch.setattr(image_mod.os, "statvfs", lambda path: ReadOnly)
    monkeypatch.setattr(Renderer, "render", lambda *a: pytest.fail("rendered before checking the output"))
    assert cli.main(["render", "-o", str(tmp_path / "out.png")]) == 2
    assert one_error_line(capsys).endswith(f"cannot write into folder {str(tmp_path)!r}: read-only file system")


def test03_full_disk_is_one_line_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    def full(self, f, **kwargs):
        f.write(b"\x89PNG partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(PILImage.Image, "save", full)
    out = tmp_path / "out.png"
    assert cli.main(["render", str(write_scene(tmp_path)), "-o", str(out)]) == cli.EXIT_WRITE
    assert one_error_line(capsys) == f"clreflect: error: {out}: cannot write: No space left on device"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test04_ctrl_c_exits_130_with_one_line(tmp_path, capsys, monkeypatch):
    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(Renderer, "render", interrupted)
    assert cli.main(["render", str(write_scene(tmp_path)), "-o", str(tmp_path / "o.png")]) == 130
    assert capsys.readouterr().err == "clreflect: interrupted\n"


def test05_interrupted_save_removes_its_temporary(tmp_path, monkeypatch):
    image = Image(rgb=np.zeros((4, 4, 3), np.float32), srgb=np.zeros((4, 4, 3), np.uint8))

    def interrupted(self, f, **kwargs):
        f.write(b"\x89PNG partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(PILImage.Image, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        image.save(tmp_path / "out.png")
    assert list(tmp_path.iterdir()) == []


def test06_the_next_save_removes_stale_temporaries_of_a_killed_save(tmp_path):
    image = Image(rgb=np.zeros((4, 4, 3), np.float32), srgb=np.zeros((4, 4, 3), np.uint8))
    stale = tmp_path / ".out.png.k3j_x9ab.png"  # what a SIGKILLed save leaves
    stale.write_bytes(b"\x89PNG partial")
    old = time.time() - 60
    os.utime(stale, (old, old))
    other = tmp_path / ".other.png.k3j_x9ab.png"  # another target's: not ours to remove
    other.write_bytes(b"x")
    os.utime(other, (old, old))
    fresh = tmp_path / ".out.png.zz12ab34.png"  # could be a save in progress right now
    fresh.write_bytes(b"x")
    image.save(tmp_path / "out.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([other.name, fresh.name, "out.png"])


def test07_a_save_in_progress_keeps_its_temporary(tmp_path):
    import fcntl

    live = tmp_path / ".out.png.live1234.png"
    with open(live, "wb") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        old = time.time() - 60
        os.utime(live, (old, old))
        assert image_mod.remove_stale_temporaries(tmp_path / "out.png") == []
    assert image_mod.remove_stale_temporaries(tmp_path / "out.png") == [live]


# ---- scene files and the files they name --------------------------------------------------


def test08_nul_byte_in_a_texture_path_names_the_field(tmp_path):
    path = write_scene(tmp_path, 'color_texture = "a\\u0000b.png"')
    with pytest.raises(
        SceneError,
        match=r"^.*s\.toml: objects\[0\]\.color_texture\.path: file name 'a\\x00b\.png' "
        r"contains a NUL character$",
    ):
        load_scene(path)


def test09_fifo_and_symlink_loop_are_named_and_never_read(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(SceneError, match=r"pipe\.toml: scene file is a FIFO, not a regular file$"):
        load_scene(fifo)  # opening it for reading would block forever
    os.symlink(tmp_path / "b.obj", tmp_path / "a.obj")
    os.symlink(tmp_path / "a.obj", tmp_path / "b.obj")
    path = write_scene(tmp_path, "").read_text().replace('primitive = "sphere"', 'mesh = "a.obj"')
    (tmp_path / "loop.toml").write_text(path)
    with pytest.raises(
        SceneError,
        match=r"loop\.toml: objects\[0\]\.mesh: .*a\.obj: mesh file is a symbolic link "
        r"loop$",
    ):
        load_scene(tmp_path / "loop.toml")
    os.mkfifo(tmp_path / "tex.png")
    with pytest.raises(SceneError, match=r"objects\[0\]\.color_texture: image file is a FIFO, not a regular file"):
        load_scene(write_scene(tmp_path, 'color_texture = "tex.png"'))


def test10_deeply_nested_toml_names_the_file(tmp_path, capsys):
    path = tmp_path / "deep.toml"
    path.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    assert cli.main(["render", str(path), "-o", str(tmp_path / "o.png")]) == 2
    assert one_error_line(capsys).startswith(
        f"clreflect: error: {path}: invalid TOML: arrays or inline tables nested too deeply"
    )


@pytest.mark.parametrize("suffix", [".obj", ".stl"])
def test11_garbage_meshes_are_one_clear_line(tmp_path, suffix):
    path = tmp_path / f"junk{suffix}"
    path.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(SceneError) as info:
        load_mesh(path)
    message = str(info.value)
    assert message.startswith(f"{path}: cannot read mesh") and "\n" not in message
    assert "charset_normalizer" not in message and "ModuleNotFoundError" not in message


@pytest.mark.parametrize(
    "value, message",
    [
        ("inf", "contains NaN or Inf"),
        ("1e39", "value 1e+39 exceeds the float32 range (largest 3.40282e+38)"),
        ("-1e39", "value -1e+39 exceeds the float32 range (largest 3.40282e+38)"),
    ],
)
def test12_non_float32_vertices_without_numpy_warnings(tmp_path, value, message):
    path = tmp_path / "v.obj"
    path.write_text(f"v 0 0 0\nv {value} 0 0\nv 0 1 0\nf 1 2 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SceneError, match=f"^{re.escape(str(path))}\\.positions: {re.escape(message)}$"):
            load_mesh(path)


# ---- textures: memory, limit, stats --------------------------------------------------------


def test13_texture_memory_is_proportional_to_the_texels(tmp_path):
    """A greyscale PNG compresses to almost nothing; decoding must cost about the 12 bytes per
    texel of the float32 RGB result (plus the 8-bit image and a 4-byte scratch), not float64
    copies of it (the old path peaked at ~100 bytes per texel)."""
    n = 1024
    PILImage.fromarray((np.add.outer(np.arange(n), np.arange(n)) % 256).astype(np.uint8), "L").save(tmp_path / "g.png")
    tracemalloc.start()
    texture = load_texture("g.png", tmp_path, "tex")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert texture.texels.shape == (n, n, 3) and texture.texels.dtype == np.float32
    assert peak < 18 * n * n, f"{peak / (n * n):.1f} bytes per texel"
    # Values decoded exactly as the sRGB transfer function says (float64 then float32).
    from clreflect.scene.colors import srgb_to_linear

    codes = np.asarray(PILImage.open(tmp_path / "g.png"))
    assert np.array_equal(texture.texels[..., 1], srgb_to_linear(codes / 255.0).astype(np.float32))


def test14_max_texture_texels_refuses_before_decoding(tmp_path, monkeypatch):
    PILImage.fromarray(np.zeros((20, 30, 3), np.uint8)).save(tmp_path / "t.png")
    monkeypatch.setattr(PILImage.Image, "load", lambda self: pytest.fail("decoded an image over the limit"))
    path = write_scene(tmp_path, 'color_texture = "t.png"').read_text()
    (tmp_path / "small.toml").write_text("max_texture_texels = 500\n" + path)
    with pytest.raises(
        SceneError,
        match=r"small\.toml: objects\[0\]\.color_texture: .*t\.png is 30x20 = 600 texels, "
        r"more than max_texture_texels = 500$",
    ):
        load_scene(tmp_path / "small.toml")


def test15_texture_memory_is_reported_and_the_scene_limit_applies(renderer, tmp_path):
    PILImage.fromarray(np.full((16, 8, 3), 90, np.uint8)).save(tmp_path / "t.png")
    scene = load_scene(write_scene(tmp_path, 'color_texture = "t.png"'))
    stats = renderer.render(scene).stats
    assert stats["texture_texels"] == 128
    assert stats["texture_host_bytes"] == 128 * 12 and stats["texture_device_bytes"] == (128 + 16) * 16
    import dataclasses

    with pytest.raises(
        SceneError, match=r"textures and environment hold 128 texels, more than max_texture_texels = 100"
    ):
        dataclasses.replace(scene, max_texture_texels=100)


# ---- quality = "auto" ----------------------------------------------------------------------


def test16_unreachable_auto_budget_renders_the_best_candidate_and_says_so(renderer, tmp_path, capsys):
    import dataclasses

    from clreflect.scenes import mirror as mirror_scenes

    fixed = mirror_scenes.flat_mirror(16, "classic", 48, 36)
    # Below even the traced method's float rounding (about 5e-7 on this mirror).
    scene = dataclasses.replace(fixed, quality="auto", max_error=1e-9)
    image = renderer.render(scene)  # once a TypeError: nothing was measured
    (choice,) = image.stats["auto"]
    assert not choice["meets_budget"] and choice["measured_error"] > 1e-9
    assert np.isfinite(image.rgb).all()
    (note,) = [line for line in image.notes() if line.startswith('quality = "auto"')]
    assert "budget 1e-09 MISSED" in note


# ---- threads -------------------------------------------------------------------------------


def test17_one_renderer_shared_by_two_threads_gives_each_its_own_frame():
    renderer = Renderer()
    cam = Camera((0, 0, 4), (0, 0, 0), width=40, height=30)
    scenes = [
        Scene(cam, (Object(primitives.sphere(1.0, 24, 12), Material(color=(0.9, 0.2, 0.1))),), (Light((2, 3, 4)),)),
        Scene(
            cam,
            (Object(primitives.box(1.4), Material(color=(0.1, 0.3, 0.9)), rotation=(20, 30, 0)),),
            (Light((-2, 3, 4)),),
        ),
    ]
    expected = [renderer.render(s).rgb for s in scenes]
    wrong, errors = [], []

    def work(k):
        try:
            for _ in range(30):
                rgb = renderer.render(scenes[k]).rgb
                if not np.array_equal(rgb, expected[k]):
                    wrong.append(k)
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and not wrong, f"{len(wrong)} frames of 60 were another thread's ({errors})"
