"""The streaming form (host/stream.py, kernels/stream.cl) renders the NDRange pipeline's images
bit for bit on Intel's FPGA emulator, the one device here with cl_intel_channels: rgb, sRGB,
distances and triangle ids, on every built-in scene at a reduced size (view and cube maps),
with one unit per stage and with replicated stages; its kernels' own counts agree with the NDRange pipeline's
records; a device without channels is refused in one line before anything is written.

Without the emulator (`pip install 'clreflect[intel]' && clreflect setup-icd`) the emulator
tests skip. Time on 2 cores (AMD EPYC): about 65 s, `heavy` (marked slow) 33 s of it.
"""

import dataclasses

import numpy as np
import pytest

from clreflect import Renderer, RenderSettings
from clreflect.bench.scenes import load_bench_scene
from clreflect.errors import DeviceError
from clreflect.host.device import Device
from clreflect.host.fitted import fitted_settings
from clreflect.scene.model import SceneError
from clreflect.scenes import mirror

EMULATOR = "FPGA Emulation"


def _emulator():
    try:
        return Device(EMULATOR)
    except DeviceError:
        return None


EMULATOR_DEVICE = _emulator()
needs_emulator = pytest.mark.skipif(
    EMULATOR_DEVICE is None,
    reason="Intel's FPGA emulator is not installed (pip install 'clreflect[intel]' && clreflect setup-icd)",
)

WIDTH, HEIGHT = 64, 48
# The emulator's fitted settings (lanes 8: the stream form needs lanes <= tile), so that
# tests/test_implementations.py's emulator renderer, on this device too, is this program
# (built once for both files).
BASE = fitted_settings(EMULATOR_DEVICE.profile) if EMULATOR_DEVICE else RenderSettings(shade_lanes=8)
# Replicated stages, the raster's units more than the shade's (tests/fpga/test_stream_model.py
# counts this program's work too: the device keeps the build).
REPLICATED = dataclasses.replace(
    BASE, pipeline="stream", stream_setup_units=2, stream_raster_units=4, stream_shade_units=2
)


CUBE_SIZE = 32


def small(scene):
    """`scene` at the reduced size: the main view WIDTH x HEIGHT, cube maps at most CUBE_SIZE
    (heavy's 512-texel faces took most of its time on the emulator; its 300 000 triangles stay)."""
    objects = tuple(
        dataclasses.replace(o, reflection=dataclasses.replace(o.reflection, cube_size=CUBE_SIZE))
        if o.is_reflective and (o.reflection.cube_size or 0) > CUBE_SIZE
        else o
        for o in scene.objects
    )
    camera = dataclasses.replace(scene.camera, width=WIDTH, height=HEIGHT)
    return dataclasses.replace(scene, camera=camera, objects=objects)


SCENES = {
    "default": lambda: small(load_bench_scene("default")[2]),
    "standard": lambda: small(load_bench_scene("standard")[2]),
    "heavy": lambda: small(load_bench_scene("heavy")[2]),
    "mirror_sphere_depth": lambda: mirror.mirror_sphere(cube_size=16, method="depth", width=WIDTH, height=HEIGHT),
    "mirror_sphere_sphere": lambda: mirror.mirror_sphere(cube_size=16, method="sphere", width=WIDTH, height=HEIGHT),
    "flat_mirror": lambda: mirror.flat_mirror(cube_size=16, width=WIDTH, height=HEIGHT),
    "mirror_cube": lambda: mirror.mirror_cube(cube_size=16, width=WIDTH, height=HEIGHT),
}


@pytest.fixture(scope="module")
def ndrange():
    return Renderer(EMULATOR_DEVICE, BASE)


@pytest.fixture(scope="module")
def stream():
    return Renderer(EMULATOR_DEVICE, dataclasses.replace(BASE, pipeline="stream"))


def assert_same_image(a, b):
    for field in ("rgb", "srgb", "distance", "tri_id"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    for name in ("sphere_misses", "box_misses", "depth_escapes"):
        assert a.stats[name] == b.stats[name], name


@needs_emulator
@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n == "heavy" else n for n in SCENES], ids=str
)
def test_stream_renders_the_ndrange_image(name, ndrange, stream):
    scene = SCENES[name]()
    expected, got = ndrange.render(scene), stream.render(scene)
    assert (expected.tri_id >= 0).any() and got.stats["pieces"] > 0
    assert_same_image(expected, got)


@needs_emulator
def test_replicated_stages_render_the_same_image(ndrange):
    """Two setup units, four raster units and two shade units; and four setup and shade units
    with 8-pixel tiles at 4 lanes. Both against the NDRange image at the base tiles and lanes,
    which neither knob changes (tests/host/test_settings.py), so that no second NDRange program
    is built on the emulator."""
    scene = SCENES["mirror_sphere_depth"]()
    expected = ndrange.render(scene)
    assert_same_image(expected, Renderer(EMULATOR_DEVICE, REPLICATED).render(scene))
    small_tiles = dataclasses.replace(BASE, tile_log2=3, shade_lanes=4)
    settings = dataclasses.replace(small_tiles, pipeline="stream", stream_setup_units=4, stream_shade_units=4)
    assert_same_image(expected, Renderer(EMULATOR_DEVICE, settings).render(scene))


@needs_emulator
def test_overflowing_capacities_grow_and_render_the_same_image(ndrange):
    """Tile slices of one entry and no room for clipped pieces: the launch runs again."""
    scene = SCENES["default"]()
    settings = dataclasses.replace(BASE, pipeline="stream", initial_pool=16, initial_extra=1)
    got = Renderer(EMULATOR_DEVICE, settings).render(scene)
    assert got.stats["retries"] >= 1
    assert_same_image(ndrange.render(scene), got)


@needs_emulator
def test_kernel_counts_agree_with_the_ndrange_records(ndrange, stream):
    """Every triangle of every view reaches setup once; the pieces bin stores are the NDRange
    setup's live records; every tile row goes from raster to shade, every main-view run to output."""
    scene = SCENES["mirror_sphere_depth"]()
    ndrange.render(scene)
    stream.render(scene)
    p = ndrange.pipeline
    boxes = p.read_record_boxes(len(p.packed.views) * p.packed.num_tris + p.max_extra)
    live = boxes[:, 0] <= boxes[:, 2]
    counts = stream.pipeline.last_counts
    main, faces = counts["main_view"], counts["cube_faces"]
    num_views = len(p.packed.views)
    assert main["triangles"] == p.packed.num_tris and faces["triangles"] == (num_views - 1) * p.packed.num_tris
    assert main["setup_triangles_0"] == main["triangles"]
    assert main["bin_pieces"] + faces["bin_pieces"] == int(live.sum())
    for c in (main, faces):
        assert c["setup_pieces_0"] == c["bin_pieces"] and c["raster_records_0"] == c["bin_entries"]
        assert c["raster_rows_0"] == c["shade_rows_0"]
    assert main["output_runs"] == main["shade_runs_0"] == HEIGHT * -(-WIDTH // BASE.shade_lanes)


def test_a_device_without_channels_is_refused_before_anything_is_written(tmp_path):
    from clreflect.cli import main

    out = tmp_path / "x.png"
    code = main(["render", "--pipeline", "stream", "--device", "Portable Computing Language", "-q", "-o", str(out)])
    assert code == 3 and not out.exists()
    with pytest.raises(DeviceError, match=r"^pipeline 'stream': device '.*' .* lacks cl_intel_channels"):
        Renderer("Portable Computing Language", RenderSettings(pipeline="stream"))


def test_stream_settings_are_checked():
    with pytest.raises(SceneError, match="settings.pipeline"):
        RenderSettings(pipeline="dataflow")
    with pytest.raises(SceneError, match="settings.stream_raster_units: must be 1, 2 or 4, got 3"):
        RenderSettings(stream_raster_units=3)
    with pytest.raises(SceneError, match="settings.shade_lanes: the stream pipeline"):
        RenderSettings(pipeline="stream", tile_log2=3, shade_lanes=16)


@needs_emulator
def test_reused_cube_maps_skip_the_cube_launch(ndrange):
    """With reuse_cube_maps, a frame that only moves the camera runs the main view's launch
    alone and still renders the NDRange image."""
    scene = SCENES["mirror_sphere_depth"]()
    settings = dataclasses.replace(BASE, pipeline="stream", reuse_cube_maps=True)
    renderer = Renderer(EMULATOR_DEVICE, settings)
    renderer.render(scene)
    moved = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, position=(0.3, 1.2, 3.0)))
    got = renderer.render(moved)
    assert got.stats["cube_maps_reused"] and set(renderer.pipeline.last_counts) == {"main_view"}
    assert_same_image(ndrange.render(moved), got)
