"""bench/bench_table.py: its rows and the busy-process comparison, from synthetic reports."""

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "bench" / "bench_table.py"


def load_script():
    spec = importlib.util.spec_from_file_location("bench_table", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def report(clreflect_ms, atlas_ms, native_ms):
    modes = {"atlas": {"wall_ms": {"median": atlas_ms}}, "native": {"wall_ms": {"median": native_ms}}}
    faster = min(modes, key=lambda m: modes[m]["wall_ms"]["median"])
    return {
        "profile": {"isa": "avx2", "native_float_width": 8, "compute_units": 2},
        "device": {"device": "cpu", "platform_version": "OpenCL 3.0 PoCL 3.0  Linux"},
        "date": "2026-12-17T09:30:00+00:00",
        "scene": {"name": "standard"},
        "wall_ms": {"median": clreflect_ms},
        "peer": {
            "modes": modes,
            "mode": faster,
            "ratio": clreflect_ms / modes[faster]["wall_ms"]["median"],
            "psnr_db": 48.3,
        },
    }


def test_busy_row_and_slowdowns():
    table = load_script()
    quiet, busy = report(45.0, 200.0, 90.0), report(72.0, 300.0, 135.0)
    line = table.row(busy, " + 1 busy")
    assert "`standard` + 1 busy" in line and "| 72.0 |" in line and "0.53 (native)" in line
    note = table.slowdowns(quiet, busy)
    assert "clreflect x1.60" in note and "atlas x1.50" in note and "native x1.50" in note
    assert "ratio 0.50 -> 0.53" in note


def test_split_rounds_takes_alternate_rounds():
    table = load_script()
    whole = report(1.0, 2.0, 3.0)
    whole["wall_ms"] = {"all": [40.0, 60.0, 42.0, 66.0, 41.0, 64.0]}
    whole["peer"]["modes"]["native"]["wall_ms"] = {"all": [80.0, 100.0, 82.0, 104.0, 81.0, 102.0]}
    whole["peer"]["modes"]["atlas"]["wall_ms"] = {"all": [200.0, 90.0, 200.0, 90.0, 200.0, 90.0]}
    quiet, busy = table.split_rounds(whole, busy=False), table.split_rounds(whole, busy=True)
    assert quiet["wall_ms"]["median"] == 41.0 and busy["wall_ms"]["median"] == 64.0
    assert quiet["peer"]["mode"] == "native" and quiet["peer"]["ratio"] == 41.0 / 81.0
    # The faster peer is chosen per half: atlas in the busy rounds here.
    assert busy["peer"]["mode"] == "atlas" and busy["peer"]["ratio"] == 64.0 / 90.0


def test_a_stand_in_row_says_so():
    table = load_script()
    line = table.row(report(45.0, 200.0, 90.0))
    assert line.startswith("| avx2 x8, ") and "stand-in" not in line
    standing = report(60.0, 200.0, 90.0)
    standing["profile"] = {"isa": "sse", "native_float_width": 4, "compute_units": 4, "stand_in_on": "avx2"}
    assert table.row(standing).startswith("| sse x4 stand-in (avx2 CPU), ")
    assert "4 CU |" in table.row(standing)
