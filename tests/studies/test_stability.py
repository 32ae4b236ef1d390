"""Stability sweeps (clreflect.studies.stability): graceful degradation at every sweep point, exact
rasterization within the stated limits, counted fallbacks, and the CLI chart and table."""

import json

import numpy as np
import pytest

from clreflect import cli
from clreflect.reference.accuracy import FALLBACK_STATS
from clreflect.scene.model import MAX_NEAR_CLIP_RANGE
from clreflect.studies import stability

REFLECTION_POINTS = [(s, v) for s in stability.REFLECTION_SWEEPS for v in s.values]


@pytest.mark.parametrize("sweep, value", REFLECTION_POINTS, ids=[f"{s.name}={v:g}" for s, v in REFLECTION_POINTS])
def test01_every_reflection_sweep_point_renders_finite_with_counted_fallbacks(renderer, sweep, value):
    for method in stability.REFLECTION_METHODS:
        image = renderer.render(sweep.build(value, method, 48, 36))
        assert np.isfinite(image.rgb).all() and np.isfinite(image.distance).all()
        assert (image.tri_id >= 0).any()
        counts = {k: image.stats[k] for k in FALLBACK_STATS}
        assert all(c >= 0 for c in counts.values())
        # Only the method that owns a fallback counts it.
        owner = {"sphere": "sphere_misses", "box": "box_misses", "depth": "depth_escapes"}.get(method)
        assert all(c == 0 for k, c in counts.items() if k != owner), (method, counts)


def test02_points_outside_the_proxy_fall_back_and_are_counted(renderer):
    def fallbacks(scale, method):
        return renderer.render(stability.proxy_scene(scale, method, 64, 48)).stats

    # The proxies enclose the room: nothing falls back.
    for method in ("sphere", "box"):
        assert sum(fallbacks(1.0, method)[k] for k in FALLBACK_STATS) == 0
    # A sphere proxy of radius 0.3 inside a 0.8 ball misses; a box proxy smaller than the
    # ball leaves surface points outside it; a depth march inside a small box escapes.
    assert fallbacks(0.1, "sphere")["sphere_misses"] > 100
    assert fallbacks(0.1, "box")["box_misses"] > 100
    assert fallbacks(0.5, "depth")["depth_escapes"] > 100


@pytest.mark.parametrize("sweep", stability.RASTER_SWEEPS, ids=lambda s: s.name)
def test03_rasterizer_is_exact_and_watertight_within_the_stated_limits(renderer, sweep):
    rows = stability.run_raster_sweep(sweep, renderer, 48, 36)
    for row in rows:
        assert row["nonfinite"] == 0, row
        if not row["refused"]:
            assert (row["wrong"], row["holes"], row["doubles"]) == (0, 0, 0), row
    if sweep.name == "coordinate_range":
        # Beyond the limit the rasterizer does lose coverage: the reason Scene refuses it.
        assert rows[-1]["refused"] and rows[-1]["holes"] > 0


def test04_the_reference_itself_sees_the_near_plane_and_backfaces():
    inside = stability.near_plane_scene(0.5, 32, 24)
    ref = stability.reference_visibility(inside)
    assert (ref["tri_id"] >= 0).all()  # the eye inside a closed room sees walls everywhere
    outside = stability.near_plane_scene(-3.0, 32, 24)
    ref = stability.reference_visibility(outside)
    assert 0 < (ref["tri_id"] >= 0).mean() < 1


def test05_breakpoints_and_tables(tmp_path):
    rows = [
        dict(sweep="s", method="m", value=v, error=e, within_bound=e <= 0.05)
        for v, e in ((1, 0.01), (2, 0.04), (3, 0.2), (4, 0.01))
    ]
    (b,) = stability.breakpoints(rows)
    assert b["holds_at_start"] and b["breaks_at"] == 3 and b["worst_error"] == 0.2
    stability.write_table(rows, tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text().splitlines()[0] == "sweep,method,value,error,within_bound"
    stability.write_table(rows, tmp_path / "t.json")
    assert json.loads((tmp_path / "t.json").read_text()) == rows


def test06_cli_writes_chart_and_table(tmp_path, monkeypatch, capsys):
    run = stability.run
    few = (stability.REFLECTION_SWEEPS[1], stability.RASTER_SWEEPS[0])
    monkeypatch.setattr(stability, "run", lambda width, height, **kw: run(width=width, height=height, sweeps=few, **kw))
    out, table = tmp_path / "s.png", tmp_path / "s.json"
    assert (
        cli.main(
            [
                "bench",
                "stability",
                "-o",
                str(out),
                "--table",
                str(table),
                "--width",
                "64",
                "--height",
                "48",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    rows = json.loads(table.read_text())
    assert {r["sweep"] for r in rows} == {"environment_gap", "triangle_size"}
    assert out.stat().st_size > 1000
    captured = capsys.readouterr()
    assert "environment_gap" in captured.out and "triangle_size" in captured.out
    assert "stability" in captured.err  # the progress bar
    # Without --table, the table goes beside the chart (not into the current folder), and -q
    # prints nothing and no progress bar.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "charts").mkdir()
    assert cli.main(["bench", "stability", "-o", "charts/x.png", "--width", "64", "--height", "48", "-q"]) == 0
    assert sorted(p.name for p in (tmp_path / "charts").iterdir()) == ["x.csv", "x.png"]
    captured = capsys.readouterr()
    assert captured.out == "" and "stability" not in captured.err


def test07_limit_is_the_one_the_sweep_marks():
    sweep = next(s for s in stability.RASTER_SWEEPS if s.name == "coordinate_range")
    assert any(v < MAX_NEAR_CLIP_RANGE for v in sweep.values)
    assert any(v > MAX_NEAR_CLIP_RANGE for v in sweep.values)
