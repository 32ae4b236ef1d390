"""Resource safety: a thousand frames in one process do not grow memory, and a kernel that
fails to build surfaces as a BuildError carrying the compiler's log."""

import shutil

import numpy as np
import pytest

from clreflect import Camera, Material, Object, Scene
from clreflect.host import program
from clreflect.host.program import BuildError
from clreflect.render import Renderer
from clreflect.scene import primitives


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def tiny_scene(k: int) -> Scene:
    mirror = Object(primitives.sphere(0.5, 8, 4), Material(reflectivity=0.5), position=(0.1 * (k % 3), 0, 0))
    floor = Object(primitives.plane((4, 4)), position=(0, -0.5, 0))
    return Scene(Camera((0, 1, 3), (0, 0, 0), width=16, height=12), (mirror, floor))


def test01_a_thousand_frames_do_not_grow_memory(renderer):
    scenes = [tiny_scene(k) for k in range(3)]
    for k in range(100):  # warm up: programs, buffers, allocator pools
        renderer.render(scenes[k % 3])
    before = rss_bytes()
    for k in range(1000):
        # A new scene every frame re-uploads its tables into the same buffers.
        image = renderer.render(scenes[k % 3])
    growth = rss_bytes() - before
    assert np.isfinite(image.rgb).all()
    assert growth < 8 << 20, f"RSS grew by {growth / 2**20:.1f} MiB over 1000 frames"


def test02_a_broken_kernel_raises_build_error_with_the_compiler_log(tmp_path, monkeypatch):
    broken = tmp_path / "kernels"
    shutil.copytree(program.kernels_dir(), broken)
    raster = broken / "raster.cl"
    raster.write_text(raster.read_text().replace("int t = get_global_id(0);", "int t = get_global_id(0)  oops;"))
    monkeypatch.setattr(program, "kernels_dir", lambda: broken)
    with pytest.raises(BuildError) as info:
        Renderer()  # a fresh device: nothing cached
    message = str(info.value)
    assert message.startswith(f"{raster}: build failed")
    assert "expected ';'" in message  # the compiler's own diagnostic
