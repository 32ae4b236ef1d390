"""`clreflect tune` and the FPGA resource model: table structure, budget choice, the model's
formulas, and the stored choice found again (no timing assertions: CPU times vary)."""

import dataclasses
import json
import re

import pytest

from clreflect.cli import main
from clreflect.fpga import model as fpga_model
from clreflect.fpga import tune
from clreflect.host.device import Device
from clreflect.host.fitted import fitted_settings
from clreflect.scene.model import SceneError
from clreflect.scenes.mirror import mirror_sphere
from clreflect.settings import RenderSettings

# tests/test_distributed.py's grid, so that both files (and test09's command line) share the
# grid's program builds (PoCL's cache: each point is a build of the whole program).
GRID = {"tile_log2": (3, 4), "shade_lanes": (8, 16)}
GRID_TEXT = "tile_log2=3/4,shade_lanes=8/16"


@pytest.fixture(autouse=True)
def store_file(tmp_path, monkeypatch):
    """Every test gets its own store, never the user's cache."""
    path = tmp_path / "cache" / "tuned.json"
    monkeypatch.setenv("CLREFLECT_TUNE_CACHE", str(path))
    return path


@pytest.fixture(scope="module")
def device():
    return Device()


@pytest.fixture(scope="module")
def scene():
    return mirror_sphere(cube_size=16, width=48, height=36)


@pytest.fixture(scope="module")
def candidates(scene, device):
    return tune.measure(scene, device, GRID, frames=2, warmup=1)


def test01_measure_covers_the_grid_and_the_fitted_default_with_stage_times(candidates, device):
    """The grid points change the settings fitted to the device, which are measured too (first,
    unless a grid point equals them), so that a run shows what tuning gains over them."""
    fitted = fitted_settings(device.profile)
    (default,) = [c for c in candidates if c.is_default]
    assert default.settings == fitted
    grid = [dict(tile_log2=t, shade_lanes=n) for t in GRID["tile_log2"] for n in GRID["shade_lanes"]]
    assert [c.knobs for c in candidates] in (grid, [default.knobs] + grid)
    for c in candidates:
        assert set(c.stage_ms) == set(fpga_model.STAGES)
        assert c.median_ms > 0 and all(ms >= 0 for ms in c.stage_ms.values())
        assert c.settings == dataclasses.replace(fitted, **c.knobs)


def test15_the_fitted_default_is_added_only_where_no_grid_point_is_it():
    base = RenderSettings(shade_lanes=8, wg_raster=8)
    rows = tune.with_default(tune.grid_settings({"wg_raster": (4, 16)}, base), base)
    assert [(knobs, is_default) for knobs, _, is_default in rows] == [
        ({"wg_raster": 8}, True),
        ({"wg_raster": 4}, False),
        ({"wg_raster": 16}, False),
    ]
    rows = tune.with_default(tune.grid_settings({"wg_raster": (4, 8)}, base), base)
    want = [({"wg_raster": 4}, False), ({"wg_raster": 8}, True)]
    assert [(knobs, is_default) for knobs, _, is_default in rows] == want


def test02_table_has_one_row_per_setting_and_marks_the_choice(candidates):
    best = min(candidates, key=lambda c: c.median_ms)
    budget = fpga_model.Budget()
    choice = fpga_model.choose(candidates, budget)
    assert choice is best  # no limits: the fastest measured
    lines = tune.format_table(candidates, best, choice, budget).splitlines()
    head = [cell.strip() for cell in lines[0].strip("|").split("|")]
    assert head[:2] == ["tile_log2", "shade_lanes"]
    assert "measured ms" in head and "est. DSP" in head and "est. BRAM KiB" in head
    rows = lines[2:]
    assert len(rows) == len(candidates)
    for line in rows:
        assert len(line.strip("|").split("|")) == len(head)
    assert sum("fastest here" in line for line in rows) == 1
    assert sum("fitted default" in line for line in rows) == 1
    assert sum("budget choice" in line for line in rows) == 1


def test03_choice_is_the_fastest_setting_that_fits(candidates):
    dsps = sorted({c.estimate.dsp for c in candidates})
    assert len(dsps) > 1, "the grid must span different resource needs"
    budget = fpga_model.Budget(dsp=dsps[0], bram_kib=1e6, bandwidth_gbs=1e6)
    choice = fpga_model.choose(candidates, budget)
    fitting = [c for c in candidates if c.estimate.dsp <= dsps[0]]
    assert [c.fits for c in candidates] == [c in fitting for c in candidates]
    assert choice is min(fitting, key=lambda c: c.median_ms)
    assert budget.fits(choice.estimate)
    assert fpga_model.choose(candidates, fpga_model.Budget(dsp=dsps[0] - 1)) is None
    assert not any(c.fits for c in candidates)


def test04_model_numbers_follow_the_formulas():
    s = RenderSettings(
        tile_log2=3,
        bin_tiles_log2=2,
        shade_lanes=4,
        wg_raster=4,
        wg_shade=32,
        wg_bin=2,
        wg_setup=64,
        wg_vertex=8,
        wg_output=1,
    )
    counts = fpga_model.FrameCounts(
        num_verts=100,
        num_tris=50,
        num_views=7,
        pixels=10000,
        main_pixels=4000,
        num_tiles=170,
        num_bins=14,
        tile_entries=900,
        clipped_pieces=5,
    )
    est = fpga_model.estimate(s, counts)
    st = est.stages
    # raster: 8 lanes x (3 fma x 1 + 3 imul32 x 2) + (1 fma + 1 imul32 x 2 + 6 imul64 x 4) per tile row
    assert st["raster"].lanes == 8 and st["raster"].dsp == 8 * (3 + 6) + 1 + 2 + 24 == 99
    # shade: 4 lanes x (230 fma + 17 special x 8 + 11 imul32 x 2) + (59 fma + 5 special x 8 + 4 imul32 x 2)
    assert st["shade"].lanes == 4 and st["shade"].dsp == 4 * (230 + 136 + 22) + (59 + 40 + 8)
    # output: 16 channels x 18 fma
    assert st["output"].lanes == 16 and st["output"].dsp == 16 * 18
    assert st["vertex"].lanes == 1 and st["vertex"].dsp == 43 + 8 + 4
    assert st["bin"].dsp == 11 * 2
    assert est.dsp == sum(x.dsp for x in st.values())
    # on-chip: work-group size x private bytes
    assert st["raster"].bram_bytes == 4 * (8 * 8 * 8 + 8 * 8)
    assert st["bin"].bram_bytes == 2 * 2 * 4 * 4 * 4  # count_bins' and write_bins' counters
    assert st["setup"].bram_bytes == 64 * 352
    assert st["shade"].bram_bytes == st["vertex"].bram_bytes == st["output"].bram_bytes == 0
    # bvh: the radix sort's digit counts, 2^6 per work-item; trace: the stack of nodes and distances
    assert st["bvh"].bram_bytes == 64 * 4 * 64 and st["trace"].bram_bytes == 64 * 8 * 32
    assert est.bram_kib == (4 * 576 + 256 + 64 * 352 + 64 * 4 * 64 + 64 * 8 * 32) / 1024
    # traffic (contract.frame_traffic, each kernel launch's elements once): spot checks of the
    # per-stage byte formulas, then the GB/s conversion. One object's 16 + 3 rows and seven
    # views' 9 + 2 rows are read by every launch that needs them; 7 * 50 + 5 records, all live.
    objects, views, records = (16 + 3) * 16, 7 * (9 + 2) * 16, 7 * 50 + 5
    assert st["vertex"].bytes_per_frame == 100 * (16 + 16 + 4 + 16 + 16) + 7 * 100 * 16 + objects + views
    assert st["setup"].bytes_per_frame == 50 * 16 + 7 * 100 * 16 + objects + views + records * 96 + 4
    assert st["raster"].bytes_per_frame == 170 * (16 + 4 + 4) + 900 * 4 + records * 96 + 10000 * 4 + views
    # bin: bound_chunks (the view slots' boxes, one chunk per view), then count_bins and
    # write_bins each read every record's box, the pieces' view tags, the bins and views.
    scan = records * 16 + 5 * 16 + 14 * 16 + views + 4
    assert st["bin"].bytes_per_frame == (350 * 16 + 7 * 16) + (scan + 7 * 16 + 170 * 4 + 14 * 8) + (14 * 8 + 15 * 8) + (
        scan + 7 * 16 + 15 * 8 + 170 * 12 + 900 * 4
    )
    assert st["output"].bytes_per_frame == 4000 * 15
    assert est.bandwidth_gbs(30) == pytest.approx(est.bytes_per_frame * 30 / 1e9)


def test05_lanes_scale_dsp_and_work_groups_scale_on_chip_memory():
    counts = fpga_model.FrameCounts(1, 1, 1, 1, 1, 1, 1, 1, 0)
    shade = [fpga_model.estimate(RenderSettings(shade_lanes=n), counts).stages["shade"].dsp for n in (4, 8, 16)]
    # per-lane DSPs double with the lanes; the per-work-item ones stay
    assert shade[2] - shade[1] == 2 * (shade[1] - shade[0]) > 0
    raster = [fpga_model.estimate(RenderSettings(wg_raster=w), counts).stages["raster"] for w in (4, 8)]
    assert raster[1].bram_bytes == 2 * raster[0].bram_bytes and raster[1].dsp == raster[0].dsp


@pytest.mark.parametrize(
    "text, message",
    [
        ("dsp=100,dps=3", "unknown key 'dps'"),
        ("dsp=abc", "dsp='abc' is not a positive integer"),
        ("dsp=1.5", "dsp='1.5' is not a positive integer"),
        ("bram_kib=-1", "bram_kib='-1' is not a positive number"),
        ("bandwidth_gbs=nan", "bandwidth_gbs='nan'"),
        ("dsp", "'dsp' is not key=value"),
        ("dsp=1,dsp=2", "'dsp' given twice"),
        ("", "'' is not key=value"),
    ],
)
def test06_malformed_budget_names_the_bad_item(text, message):
    with pytest.raises(SceneError, match=re.escape(message)):
        fpga_model.parse_budget(text)


def test07_budget_parses_all_keys():
    b = fpga_model.parse_budget("dsp=1500, bram_kib=4096,bandwidth_gbs=19.2,fps=30")
    assert b == fpga_model.Budget(dsp=1500, bram_kib=4096.0, bandwidth_gbs=19.2, fps=30.0)


@pytest.mark.parametrize(
    "text, message",
    [
        ("tile_log2=3/5", "settings.tile_log2"),
        ("wg_shade=3", "power of two"),
        ("march_steps=4", "not a tunable knob"),
        ("tile_log2=a", "not integers"),
    ],
)
def test08_malformed_grid_names_the_bad_item(text, message):
    with pytest.raises(SceneError, match=re.escape(message)):
        tune.parse_grid(text)


def test09_cli_tune_stores_the_fastest_and_reports_the_choice(tmp_path, capsys, store_file, device, scene):
    assert (
        main(
            [
                "tune",
                "--scene",
                "mirror_sphere",
                "--grid",
                GRID_TEXT,
                "--frames",
                "1",
                "--budget",
                "dsp=1000000,bram_kib=1000000",
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    out = captured.out
    assert "estimates" in out and "budget dsp=1000000, bram_kib=1000000.0: choice tile_log2=" in out
    fitted = fitted_settings(device.profile)
    assert tune.parse_grid(GRID_TEXT) == GRID
    frames = 3 * len(tune.with_default(tune.grid_settings(GRID, fitted), fitted))
    assert "tune: 100%" in captured.err and f"{frames}/{frames}" in captured.err  # settings x (2 warm-up + 1)
    assert re.search(r"fitted default \(what renders without tune\): [\d.]+ ms, [\d.]+x the fastest", out)
    data = json.loads(store_file.read_text())
    (entries,) = data["devices"].values()
    (entry,) = entries.values()
    # The fastest of the grid's points and the fitted default, which is measured too (and can win).
    assert entry["scene"] == "mirror_sphere"
    for knob, values in GRID.items():
        assert entry["settings"][knob] in (*values, getattr(fitted, knob)), knob
    stored = RenderSettings(**entry["settings"])
    assert tune.tuned_settings(device) == stored
    assert tune.tuned_settings(device, mirror_sphere()) == stored  # same size class as the CLI's scene
    assert tune.tuned_settings(device, scene) is None  # a smaller scene: another class


def test10_bad_cli_input_is_one_line_and_exit_2(capsys):
    assert main(["tune", "--budget", "dsp=many"]) == 2
    assert main(["tune", "--scene", "no_such_scene"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "dsp='many'" in err[0] and "no_such_scene" in err[1]


def test11_unusable_store_warns_and_falls_back(store_file, device, scene, candidates):
    store_file.parent.mkdir(parents=True)
    store_file.write_text("{not json")
    with pytest.warns(UserWarning, match="tuned settings"):
        assert tune.tuned_settings(device) is None
    with pytest.raises(SceneError, match="not a clreflect tune store"):
        tune.store(device, scene, candidates[0], "x")  # never overwrites what it cannot read
    store_file.write_text(
        json.dumps(
            {
                "version": 1,
                "devices": {tune.device_key(device): {"c": {"settings": {"tile_log2": 7}, "measured_at": "1"}}},
            }
        )
    )
    with pytest.warns(UserWarning, match="tile_log2"):
        assert tune.tuned_settings(device) is None


def test12_store_location_honours_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv("CLREFLECT_TUNE_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert tune.store_path() == tmp_path / "xdg" / "clreflect" / "tuned.json"


def test13_size_class_rounds_up_to_powers_of_four(scene):
    cls = tune.size_class(scene)
    # 48 x 36 main view + one cube map of 6 x 16 x 16 texels = 3264 pixels -> 4096
    assert cls.startswith("pixels<=4096,")
    bigger = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=96, height=72))
    assert tune.size_class(bigger).startswith("pixels<=16384,")


def test14_renderer_uses_the_stored_choice_only_when_asked(device, scene, candidates):
    from clreflect import Renderer

    fitted = fitted_settings(device.profile)
    best = next(c for c in candidates if c.settings not in (RenderSettings(), fitted))
    tune.store(device, scene, best, "test")
    assert Renderer(device, settings="tuned").pipeline.settings == best.settings
    assert RenderSettings.tuned(device) == best.settings
    # Without settings: the defaults fitted to the device (host/fitted.py), never the store.
    assert Renderer(device).pipeline.settings == fitted_settings(Renderer(device).device.profile)
    assert Renderer(device, settings=RenderSettings()).pipeline.settings == RenderSettings()


def test16_the_store_keeps_every_knob_the_profile_fits(device):
    """A stored setting is read back as RenderSettings of the stored knobs: each knob the
    profile fits must be among them, or a tuned setting would lose it."""
    from clreflect.host.fitted import fitted_knobs

    assert set(fitted_knobs(device.profile)) <= set(tune.TUNABLE)


def test17_a_stand_in_is_tuned_and_stored_as_its_class(device, stand_in):
    """On a stand-in (CLREFLECT_CPU_CLASS) the default grid keeps the lane widths its class
    has, a grid asking for wider ones is refused, and the store keeps its settings apart from
    the CPU's own."""
    assert tune.stand_in_grid(tune.DEFAULT_GRID, device.profile, explicit=False) == tune.DEFAULT_GRID
    narrowed = tune.stand_in_grid(tune.DEFAULT_GRID, stand_in.profile, explicit=False)
    assert narrowed == {**tune.DEFAULT_GRID, "shade_lanes": (4,)}
    with pytest.raises(SceneError, match=r"--grid: shade_lanes=8/16: wider than the 4-float vectors of the sse"):
        tune.stand_in_grid(GRID, stand_in.profile, explicit=True)
    assert tune.device_key(stand_in) == f"{tune.device_key(device)} | {stand_in.stand_in}"
