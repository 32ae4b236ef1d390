"""The speed-vs-accuracy sweep on a tiny grid: rows, Pareto front, auto row, files."""

import csv
import json

from clreflect.bench.sweep import FIELDS, pareto, plot, sweep_scene, write_tables

# One box-method point of the mirror ball, small and untimed: test03 and test05 sweep one image
# dimension over it.
ONE_BOX_POINT = dict(
    methods=("box",), cube_sizes=(64,), resolutions=((48, 36),), segments=(24,), max_error=0.5, min_time=0.0
)


def test01_pareto_front():
    rows = [{"ms": 1, "mae": 0.5}, {"ms": 2, "mae": 0.6}, {"ms": 3, "mae": 0.1}, {"ms": 4, "mae": 0.1}]
    assert pareto(rows) == [rows[0], rows[2]]


def test02_tiny_sweep_writes_tables_and_chart(renderer, tmp_path):
    rows = sweep_scene(
        "mirror_sphere",
        renderer,
        methods=("box", "depth"),
        cube_sizes=(16, 32),
        resolutions=((48, 36),),
        segments=(12, 24),
        max_error=0.5,
        min_time=0.0,
    )
    grid = [r for r in rows if not r["auto"]]
    assert len(grid) == 2 * 2 * 2
    assert {r["segments"] for r in grid} == {12, 24}
    assert any(r["pareto"] for r in grid)
    (auto,) = [r for r in rows if r["auto"]]
    assert auto["meets_budget"] == (auto["mae"] <= 0.5) and auto["front_ms"] is not None
    write_tables(rows, tmp_path / "s.csv", tmp_path / "s.json")
    plot(rows, tmp_path / "s.png")
    with open(tmp_path / "s.csv") as f:
        assert next(csv.reader(f)) == list(FIELDS)
    assert json.loads((tmp_path / "s.json").read_text())["schema_version"] == 1
    assert (tmp_path / "s.png").stat().st_size > 1000


def test03_samples_and_filter_are_dimensions_graded_against_the_box_filtered_truth(renderer):
    rows = sweep_scene("mirror_sphere", renderer, filters=("bilinear", "trilinear"), samples=(1, 4), **ONE_BOX_POINT)
    grid = {(r["cube_filter"], r["samples"]): r for r in rows if not r["auto"]}
    assert set(grid) == {("bilinear", 1), ("bilinear", 4), ("trilinear", 1), ("trilinear", 4)}
    # Against the box-filtered truth the filtered lookup is the closer one.
    assert grid["trilinear", 1]["mae"] < grid["bilinear", 1]["mae"]
    assert len({r["ms"] for r in grid.values()}) == 4


def test04_traced_and_hybrid_are_on_the_chart(renderer, tmp_path):
    """Issue 20 item 3: both tracing methods are swept by default and drawn; traced, which
    renders no cube map, is one point per tessellation, at the truth (the sphere is convex,
    so the truth's one bounce is what traced's two show), and hybrid beside it at every cube
    size."""
    import inspect

    from clreflect.bench.sweep import grid_size, run_sweep

    for function in (sweep_scene, run_sweep, grid_size):
        assert {"hybrid", "traced"} <= set(inspect.signature(function).parameters["methods"].default)
    axes = dict(methods=("depth", "hybrid", "traced"), cube_sizes=(16, 32), resolutions=((48, 36),), segments=(12,))
    rows = sweep_scene("mirror_sphere", renderer, max_error=0.5, min_time=0.0, **axes)
    assert grid_size(["mirror_sphere"], **axes) == len(rows) == 2 + 2 + 1 + 1
    grid = [r for r in rows if not r["auto"]]
    assert sorted((r["method"], r["cube_size"] or 0) for r in grid) == [
        ("depth", 16),
        ("depth", 32),
        ("hybrid", 16),
        ("hybrid", 32),
        ("traced", 0),
    ]
    (traced,) = [r for r in grid if r["method"] == "traced"]
    assert traced["cube_size"] is None and traced["mae"] <= 0.002
    # hybrid's images are traced's (every ray's hit verified or traversed), so where a hybrid
    # point costs less it takes traced's place at the front's low-error end; depth's error is
    # its cube map's.
    assert traced["pareto"] or any(r["pareto"] and r["mae"] <= traced["mae"] for r in grid if r["method"] == "hybrid")
    assert all(traced["mae"] < r["mae"] for r in grid if r["method"] == "depth")
    assert all(r["mae"] <= 1.2 * traced["mae"] + 1e-6 for r in grid if r["method"] == "hybrid")
    assert plot(rows, tmp_path / "s.png") == ["depth", "hybrid", "traced"]


def test05_the_texture_filter_is_a_dimension(renderer, renderer_with):
    from clreflect.bench.scenes import load_bench_scene
    from clreflect.bench.sweep import _resized, _tessellated
    from clreflect.reference import accuracy
    from clreflect.reference.truth import render_truth
    from clreflect.scenes.mirror import with_reflection

    rows = sweep_scene("mirror_sphere", renderer, texture_filters=("bilinear", "anisotropic"), **ONE_BOX_POINT)
    grid = {r["texture_filter"]: r for r in rows if not r["auto"]}
    assert set(grid) == {"bilinear", "anisotropic"}
    # Graded against the box-filtered truth (a mip-mapped filter is in the grid), as the
    # renderer with that filter measures against it here.
    sized = _tessellated(_resized(load_bench_scene("mirror_sphere")[2], 48, 36), 24)
    scene = with_reflection(sized, method="box", cube_size=64)
    truth = render_truth(sized, samples=4)
    image = renderer_with(texture_filter="anisotropic").render(scene)
    assert abs(accuracy.mirror_error(image.rgb, truth)["mae"] - grid["anisotropic"]["mae"]) < 1e-6
