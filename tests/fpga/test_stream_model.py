"""The FPGA model of the streaming form (clreflect.fpga.model): what the emulator can check it
does check, the per-kernel work and the channel traffic that the kernels count themselves
(stream_counts) against `stream_work` and `stream_channel_messages`, with the frame's counts
from the NDRange pipeline; the resource arithmetic (FIFO blocks, replication, the budgets'
published figures, the choice) is checked by hand. Clock, II and area only an offline
compile reports (docs/fpga.md)."""

import dataclasses

import pytest

from clreflect import Renderer, RenderSettings
from clreflect.fpga import model
from clreflect.fpga.tune import frame_counts, parse_device_budget
from clreflect.scene.model import SceneError
from clreflect.scenes import mirror
from tests.host.test_stream import BASE, EMULATOR_DEVICE, REPLICATED, needs_emulator

# tests/host/test_stream.py's replicated stages and NDRange settings: their programs, built on
# the same device, are built once for both files.
SETTINGS = REPLICATED


def summed(counts: dict, name: str) -> int:
    """One count over every unit and both launches."""
    return sum(v for c in counts.values() for k, v in c.items() if k == name or k.startswith(name + "_"))


@needs_emulator
def test_kernel_counts_are_the_models_work_and_channel_traffic():
    scene = mirror.mirror_sphere(cube_size=16, method="box", width=56, height=40)
    ndrange = Renderer(EMULATOR_DEVICE, BASE)
    frame = ndrange.pipeline.render(scene)
    counts = frame_counts(ndrange.pipeline, frame.stats)
    views = [(v.width, v.height) for v in ndrange.pipeline.packed.views]
    stream = Renderer(EMULATOR_DEVICE, SETTINGS)
    stream.render(scene)
    got = stream.pipeline.last_counts
    work = model.stream_work(SETTINGS, counts, views)
    assert summed(got, "vertices") == work["vertex"]["vertices"]
    assert summed(got, "triangles") == work["vertex"]["triangles"]
    assert summed(got, "setup_triangles") == work["setup"]["triangles"]
    assert summed(got, "setup_pieces") == work["setup"]["pieces"] == summed(got, "bin_pieces")
    assert summed(got, "bin_entries") == work["bin"]["entries"] == summed(got, "raster_records")
    assert summed(got, "raster_tiles") == work["raster"]["tiles"]
    assert summed(got, "raster_rows") == work["raster"]["rows"] == summed(got, "shade_rows")
    assert summed(got, "shade_runs") == work["shade"]["runs"]
    assert summed(got, "output_runs") == work["output"]["runs"]
    # Both setup units worked (the triangles alternate between them).
    main = got["main_view"]
    assert main["setup_triangles_0"] > 0 and main["setup_triangles_1"] > 0
    messages = model.stream_channel_messages(SETTINGS, work)
    assert messages["vertex->setup"][0] == summed(got, "setup_triangles")
    assert messages["setup->bin"][0] == summed(got, "setup_pieces") + summed(got, "setup_triangles")
    assert messages["raster->shade"] == (summed(got, "shade_rows"), 4 * SETTINGS.tile)
    assert messages["shade->output"] == (summed(got, "output_runs"), 3 * 4 * SETTINGS.shade_lanes)


def counts_of(num_tris=1000, pixels=64 * 48, views=1, cube_sizes=()):
    tiles = -(-64 // 16) * -(-48 // 16)
    return model.FrameCounts(
        num_verts=3 * num_tris,
        num_tris=num_tris,
        num_views=views,
        pixels=pixels,
        main_pixels=pixels,
        num_tiles=tiles,
        num_bins=1,
        tile_entries=2 * num_tris,
        clipped_pieces=0,
        live_records=num_tris // 2,
        cube_sizes=cube_sizes,
    )


def test_fifo_blocks_follow_the_m20k_geometry():
    assert model.fifo_m20k(4, 512) == 1  # 32 bits fit one 40-bit word
    assert model.fifo_m20k(5, 512) == 1 and model.fifo_m20k(6, 512) == 2  # 48 bits need two
    assert model.fifo_m20k(64, 513) == 13 * 2  # 512 bits are 13 words wide, 513 deep two blocks


def test_replication_multiplies_a_stage_and_divides_its_cycles():
    counts, views = counts_of(), [(64, 48)]
    one = model.estimate_stream(RenderSettings(pipeline="stream"), counts, views)
    four = model.estimate_stream(RenderSettings(pipeline="stream", stream_raster_units=4), counts, views)
    assert four.stages["raster"].dsp == 4 * one.stages["raster"].dsp
    assert four.stages["raster"].cycles == -(-one.stages["raster"].cycles // 4)
    assert four.stages["shade"] == one.stages["shade"]
    # Four raster units feed one shade unit through four FIFOs.
    assert four.stages["raster"].m20k > one.stages["raster"].m20k
    assert one.fps(250.0) == pytest.approx(250e6 / one.cycles)


def test_the_named_budgets_and_the_choice():
    arria, fps = parse_device_budget("arria10,fps=30")
    assert (arria.dsp, arria.m20k, arria.alms, fps) == (1518, 2713, 427_200, 30.0)
    stratix, _ = parse_device_budget("stratix10")
    assert (stratix.dsp, stratix.m20k, stratix.alms) == (5760, 11721, 933_120)
    rows = model.choose_stream_units(RenderSettings(), counts_of(cube_sizes=(64,), views=7), [(64, 48)] * 7, stratix)
    settings, est, fits, on_chip = rows[0]
    assert fits and on_chip and est.dsp <= stratix.dsp
    # Nothing that fits is faster than the choice, and the choice is the smallest among equals.
    fitting = [r for r in rows if r[2]]
    assert all(r[1].cycles >= est.cycles for r in fitting)
    assert all(r[1].dsp >= est.dsp for r in fitting if r[1].cycles == est.cycles)
    tiny = dataclasses.replace(stratix, dsp=10)
    assert not any(r[2] for r in model.choose_stream_units(RenderSettings(), counts_of(), [(64, 48)], tiny))


def test_cube_buffers_that_do_not_fit_cost_bandwidth():
    counts = counts_of(cube_sizes=(512,), views=7)
    est = model.estimate_stream(RenderSettings(pipeline="stream"), counts, [(64, 48)] * 7)
    roomy = model.DeviceBudget("roomy", 1, 10**6, 10**6, 300.0, 1e6)
    assert model.fits_device(est, roomy) == (True, True)
    small = dataclasses.replace(roomy, m20k=est.m20k)
    assert model.fits_device(est, small) == (True, False)
    starved = dataclasses.replace(small, bandwidth_gbs=(est.bytes_per_frame + est.cube_bytes) * 60 / 1e9 * 0.99)
    assert model.fits_device(est, starved) == (False, False)


def test_bad_budget_names_are_refused():
    with pytest.raises(SceneError, match="'virtex' is not a named FPGA budget"):
        parse_device_budget("virtex")
    with pytest.raises(SceneError, match="only fps=N may follow"):
        parse_device_budget("arria10,dsp=5")


def test_cli_tune_stream_chooses_the_units_for_a_named_budget(capsys):
    from clreflect.cli import main

    assert main(["tune", "--pipeline", "stream", "--budget", "stratix10", "--scene", "flat_mirror"]) == 0
    out = capsys.readouterr().out
    assert "budget Intel Stratix 10 GX 2800: 5760 DSP, 11721 M20K" in out
    assert "| shade lanes | setup | raster | shade | DSP | M20K |" in out
    assert "choice for Intel Stratix 10 GX 2800: shade_lanes=" in out
    assert main(["tune", "--pipeline", "stream", "--budget", "dsp=100", "--scene", "flat_mirror"]) == 2
    assert "not a named FPGA budget" in capsys.readouterr().err
