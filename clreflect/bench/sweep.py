"""`clreflect bench sweep`: time per frame against mirror error over a grid of set-ups.

For each scene the grid is method x cube size x resolution x tessellation x cube filter x
texture filter x samples per pixel (sphere-shaped reflectors are rebuilt with each segment
count; other reflectors have one level; the filters and sample counts default to bilinear and
1; `traced`, which renders no cube map, is one point per level with cube_size None). Every
method of `quality.METHODS` is swept by default, `hybrid` and `traced` among them. The
error is `clreflect.reference.accuracy.mirror_error` (mean absolute linear-RGB difference over the
mirror's pixels) against the ray-traced truth of the *finest* tessellation at that
resolution, so coarse spheres pay for their facets; a grid with more than one sample per
pixel, the trilinear cube filter or a mip-mapped texture filter in it is graded, every point
alike, against the box-filtered truth (`render_truth(samples=BOX_SAMPLES)`), which is what
those converge to. Time is the median end-to-end wall time per frame (one warm-up, then
frames until `min_time` s). `quality = "auto"` at the budget `max_error` is rendered too and
compared with the Pareto front: the cheapest grid point that meets the same budget.

Writes a CSV and a JSON table and a PNG chart (one panel per scene, time against error,
one series per method, the Pareto front as a line, auto as a star).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import statistics
from pathlib import Path

from ..reference.accuracy import FALLBACK_STATS, mirror_error
from ..reference.quality import METHODS, calibrate, sphere_radius
from ..reference.truth import render_truth
from ..render import Renderer
from ..scene import primitives
from ..scenes.mirror import with_reflection
from .harness import _timed_loop
from .scenes import load_bench_scene

SWEEP_SCENES = ("mirror_sphere", "flat_mirror", "mirror_cube", "standard")
CUBE_SIZES = (64, 128, 256, 512)
RESOLUTIONS = ((160, 120), (320, 240))
SEGMENTS = (24, 48, 96)
FILTERS = ("bilinear",)
TEXTURE_FILTERS = ("bilinear",)
SAMPLES = (1,)
BOX_SAMPLES = 4
"""Rays per pixel along each axis of the truth of a grid with samples > 1 or filtered lookups."""
FIELDS = (
    "scene",
    "method",
    "cube_size",
    "width",
    "height",
    "segments",
    "cube_filter",
    "texture_filter",
    "samples",
    "tris",
    "ms",
    "mae",
    "psnr",
    "fallbacks",
    "auto",
    "pareto",
)


def _resized(scene, width: int, height: int):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))


def _tessellated(scene, segments):
    """`scene` with every sphere-shaped reflector rebuilt with `segments` (rings = half)."""
    if segments is None:
        return scene
    objects = tuple(
        dataclasses.replace(o, mesh=primitives.sphere(sphere_radius(o.mesh), segments, segments // 2))
        if o.is_reflective and sphere_radius(o.mesh) is not None
        else o
        for o in scene.objects
    )
    return dataclasses.replace(scene, objects=objects)


def _has_sphere(scene) -> bool:
    return any(o.is_reflective and sphere_radius(o.mesh) is not None for o in scene.objects)


def _method_cube_sizes(method: str, cube_sizes) -> tuple:
    """The cube sizes a method is swept at: `traced` renders no cube map, so one point (None)."""
    return (None,) if method == "traced" else tuple(cube_sizes)


def pareto(rows: list) -> list:
    """The rows on the time-error Pareto front (no other row is both faster and more accurate)."""
    front, best = [], float("inf")
    for row in sorted(rows, key=lambda r: (r["ms"], r["mae"])):
        if row["mae"] < best:
            front.append(row)
            best = row["mae"]
    return front


def _measure(renderer, scene, truth, min_time: float) -> dict:
    images = []
    times = _timed_loop([lambda: images.append(renderer.render(scene))], 1, min_time, 3)[0]
    image = images[-1]
    err = mirror_error(image.rgb, truth)
    return {
        "ms": 1e3 * statistics.median(times),
        "mae": err["mae"],
        "psnr": err["psnr"],
        "fallbacks": sum(image.stats[k] for k in FALLBACK_STATS),
        "tris": scene.num_tris,
    }


def _paired_ratio(renderer, scene_a, scene_b, min_time: float, rounds: int = 7) -> float:
    """Median of per-round wall-time ratios a / b, the two rendered alternately, each by its
    own Renderer on the same device (so neither re-uploads its scene every frame)."""
    settings = renderer.pipeline.settings
    render_a = Renderer(device=renderer.device, settings=settings).render
    render_b = Renderer(device=renderer.device, settings=settings).render
    times = _timed_loop([lambda: render_a(scene_a), lambda: render_b(scene_b)], 1, min_time, rounds)
    pairs = min(len(times[0]), len(times[1]))
    return statistics.median(a / b for a, b in zip(times[0][:pairs], times[1][:pairs]))


def _point_task(renderer, shared, item) -> dict:
    """One grid point's measures; `shared` is (scene at the resolution, truth, min_time)."""
    sized, truth, min_time = shared
    segments, method, size, cube_filter, texture_filter, samples = item
    scene = with_reflection(_tessellated(sized, segments), method=method, cube_size=size)
    scene = dataclasses.replace(scene, cube_filter=cube_filter, texture_filter=texture_filter, samples=samples)
    return _measure(renderer, scene, truth, min_time)


def _auto_task(renderer, shared, item) -> dict:
    """The auto set-up's measures and, with a front set-up, its paired time ratio to it."""
    auto_scene, truth, min_time = shared
    row = _measure(renderer, auto_scene, truth, min_time)
    if item is not None:
        row["ratio"] = _paired_ratio(renderer, auto_scene, item, min_time)
    return row


def sweep_scene(
    name,
    renderer=None,
    *,
    methods=METHODS,
    cube_sizes=CUBE_SIZES,
    resolutions=RESOLUTIONS,
    segments=SEGMENTS,
    filters=FILTERS,
    texture_filters=TEXTURE_FILTERS,
    samples=SAMPLES,
    max_error: float = 0.04,
    min_time: float = 0.2,
    progress=None,
    engine=None,
) -> list:
    """Rows (dicts with `FIELDS`) of one scene's grid plus its auto row.

    Parameters
    ----------
    name : a bench scene name or .toml path (`scenes.load_bench_scene`).
    renderer : a clreflect.Renderer (the in-process run; None with a Dask `engine`).
    methods, cube_sizes, resolutions, segments : the grid axes (resolutions as (w, h) pairs;
        segments apply to sphere-shaped reflectors only).
    filters, texture_filters, samples : the cube filters (RenderSettings.cube_filter), texture
        filters (RenderSettings.texture_filter) and samples per pixel (RenderSettings.samples)
        swept, as each scene's own `cube_filter`, `texture_filter` and `samples`.
    max_error : the auto set-up's budget (mirror MAE).
    min_time : timed seconds per grid point.
    progress : a tqdm bar (or None) advanced once per rendered set-up.
    engine : a `clreflect.distributed.Engine` whose workers measure the grid points (and the
        auto calibration's candidates) as tasks; None: `renderer` in this process. The rows
        are the same either way but for the measured times.

    Returns
    -------
    list of dict rows; `pareto` marks the front per resolution-independent scene set, `auto`
    the auto row, which also carries `front_ms` (the cheapest grid time meeting the budget)
    and `gap` (auto time / front_ms - 1).
    """
    from ..distributed import in_process

    engine = engine if engine is not None else in_process(renderer)
    scene_name, _, base = load_bench_scene(name)
    levels = tuple(segments) if _has_sphere(base) else (None,)
    rows = []
    box = any(n > 1 for n in samples) or "trilinear" in filters or any(t != "bilinear" for t in texture_filters)
    for width, height in resolutions:
        sized = _resized(base, width, height)
        truth = render_truth(_tessellated(sized, max(levels) if levels[0] else None), samples=BOX_SAMPLES if box else 1)
        grid = [
            (seg, method, size, cube_filter, texture_filter, n)
            for seg in levels
            for method in methods
            for size in _method_cube_sizes(method, cube_sizes)
            for cube_filter in filters
            for texture_filter in texture_filters
            for n in samples
        ]
        measured = [None] * len(grid)
        for i, row in engine.map_unordered(_point_task, grid, shared=(sized, truth, min_time)):
            measured[i] = row
            if progress is not None:
                progress.update()
        for (seg, method, size, cube_filter, texture_filter, n), row in zip(grid, measured, strict=True):
            rows.append(
                {
                    "scene": scene_name,
                    "method": method,
                    "cube_size": size,
                    "width": width,
                    "height": height,
                    "segments": seg,
                    "cube_filter": cube_filter,
                    "texture_filter": texture_filter,
                    "samples": n,
                    "auto": False,
                    **row,
                }
            )
        if (width, height) == tuple(resolutions[-1]):
            auto_scene, choices = calibrate(sized, max_error, renderer, truth=truth, engine=engine)
            c = choices[0]
            auto_sized, auto_truth = sized, truth
    same_res = [r for r in rows if (r["width"], r["height"]) == tuple(resolutions[-1])]
    meeting = [r for r in same_res if r["mae"] <= max_error]
    front_scene = None
    if meeting:
        # The grid's times were taken minutes apart on a shared machine; auto against the
        # front is timed again side by side, alternating, as a median ratio.
        front = min(meeting, key=lambda r: r["ms"])
        front_scene = with_reflection(
            _tessellated(auto_sized, front["segments"]), method=front["method"], cube_size=front["cube_size"]
        )
        front_scene = dataclasses.replace(
            front_scene,
            cube_filter=front["cube_filter"],
            texture_filter=front["texture_filter"],
            samples=front["samples"],
        )
    measured = engine.map(_auto_task, [front_scene], shared=(auto_scene, auto_truth, min_time))[0]
    if progress is not None:
        progress.update()
    ratio = measured.pop("ratio", None)
    auto = {
        "scene": scene_name,
        "method": "auto",
        "cube_size": c.cube_size,
        "width": auto_sized.camera.width,
        "height": auto_sized.camera.height,
        "segments": c.segments,
        "cube_filter": auto_scene.cube_filter or "bilinear",
        "texture_filter": auto_scene.texture_filter or "bilinear",
        "samples": auto_scene.samples or 1,
        "auto": True,
        "auto_method": c.method,
        "max_error": max_error,
        "predicted_error": c.predicted_error,
        **measured,
    }
    auto["front_ms"] = min(r["ms"] for r in meeting) if meeting else None
    auto["gap"] = None if ratio is None else ratio - 1.0
    auto["meets_budget"] = auto["mae"] <= max_error
    front = {id(r) for r in pareto(rows)}
    for r in rows:
        r["pareto"] = id(r) in front
    auto["pareto"] = False
    return rows + [auto]


def grid_size(
    names,
    methods=METHODS,
    cube_sizes=CUBE_SIZES,
    resolutions=RESOLUTIONS,
    segments=SEGMENTS,
    filters=FILTERS,
    texture_filters=TEXTURE_FILTERS,
    samples=SAMPLES,
) -> int:
    """Rendered set-ups of a sweep (for the progress bar)."""
    total = 0
    for name in names:
        levels = len(segments) if _has_sphere(load_bench_scene(name)[2]) else 1
        per_level = sum(len(_method_cube_sizes(m, cube_sizes)) for m in methods)
        points = len(resolutions) * levels * per_level * len(filters) * len(texture_filters) * len(samples)
        total += points + 1
    return total


def write_tables(rows: list, csv_path, json_path) -> None:
    """The sweep rows as CSV (the `FIELDS` columns, auto extras in JSON only) and JSON."""
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    Path(json_path).write_text(json.dumps({"schema_version": 1, "rows": rows}, indent=1))


def plot(rows: list, path) -> list:
    """The chart: one panel per scene, time per frame (x) against mirror MAE (y, log), one
    series per method; returns the methods drawn, in legend order."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    cols = min(2, len(scenes))
    nrows = -(-len(scenes) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(5.2 * cols, 3.6 * nrows), squeeze=False)
    # Not red for any method: the auto set-up is the red star.
    colors = dict(
        zip(METHODS, ("tab:gray", "tab:orange", "tab:purple", "tab:blue", "tab:green", "tab:cyan", "tab:brown"))
    )
    drawn = []
    markers = {res: m for res, m in zip(sorted({(r["width"], r["height"]) for r in rows}), "o^sD")}
    for ax, scene in zip(axes.flat, scenes):
        grid = [r for r in rows if r["scene"] == scene and not r["auto"]]
        for method in METHODS:
            for res, marker in markers.items():
                pts = [r for r in grid if r["method"] == method and (r["width"], r["height"]) == res]
                if pts:
                    drawn += [] if method in drawn else [method]
                    ax.scatter(
                        [r["ms"] for r in pts],
                        [r["mae"] for r in pts],
                        s=14,
                        marker=marker,
                        color=colors[method],
                        alpha=0.75,
                        label=method if res == min(markers) else None,
                    )
        # One front per resolution: auto is compared with the front of its own resolution.
        for res, style in zip(sorted(markers, reverse=True), ("k-", "k:", "k-.")):
            front = pareto([r for r in grid if (r["width"], r["height"]) == res])
            ax.plot(
                [r["ms"] for r in front],
                [r["mae"] for r in front],
                style,
                lw=1,
                label=f"Pareto front {res[0]}x{res[1]}",
            )
        for auto in (r for r in rows if r["scene"] == scene and r["auto"]):
            ax.scatter(
                [auto["ms"]],
                [auto["mae"]],
                marker="*",
                s=160,
                color="red",
                zorder=5,
                label=f"auto ({auto['auto_method']} {auto['cube_size']}, budget {auto['max_error']})",
            )
            ax.axhline(auto["max_error"], color="red", lw=0.6, ls="--")
        ax.set_yscale("log")
        ax.set_title(scene, fontsize=10)
        ax.set_xlabel("ms / frame")
        ax.set_ylabel("mirror MAE vs truth")
        ax.legend(fontsize=6, loc="upper right")
    for ax in list(axes.flat)[len(scenes) :]:
        ax.axis("off")
    marker_note = ", ".join(f"{m} {w}x{h}" for (w, h), m in markers.items())
    fig.suptitle(f"speed vs accuracy (markers: {marker_note})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return drawn


def run_sweep(
    names=SWEEP_SCENES,
    out_dir=".",
    *,
    device=None,
    max_error: float = 0.04,
    min_time: float = 0.2,
    methods=METHODS,
    cube_sizes=CUBE_SIZES,
    resolutions=RESOLUTIONS,
    segments=SEGMENTS,
    filters=FILTERS,
    texture_filters=TEXTURE_FILTERS,
    samples=SAMPLES,
    show_progress: bool = True,
    engine=None,
) -> dict:
    """Runs the sweep on `names` and writes sweep.csv, sweep.json and sweep.png to `out_dir`;
    `engine` (a `clreflect.distributed.Engine`) runs the grid points as tasks, None in this
    process on `device`.

    Returns
    -------
    dict with rows and the written paths.
    """
    from tqdm import tqdm

    from ..render import Renderer

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    renderer = Renderer(device=device) if engine is None else None
    axes = dict(
        methods=methods,
        cube_sizes=cube_sizes,
        resolutions=resolutions,
        segments=segments,
        filters=filters,
        texture_filters=texture_filters,
        samples=samples,
    )
    rows = []
    with tqdm(total=grid_size(names, **axes), desc="sweep", unit="set-up", disable=not show_progress) as bar:
        for name in names:
            bar.set_postfix_str(str(name))
            rows += sweep_scene(
                name, renderer, max_error=max_error, min_time=min_time, progress=bar, engine=engine, **axes
            )
    paths = {"csv": out_dir / "sweep.csv", "json": out_dir / "sweep.json", "png": out_dir / "sweep.png"}
    write_tables(rows, paths["csv"], paths["json"])
    plot(rows, paths["png"])
    return {"rows": rows, "paths": paths}
