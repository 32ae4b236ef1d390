"""`clreflect tune`: measure knob settings on the current device, keep the best per device.

A small grid of image-neutral knobs (tile size, binning granularity, shade lanes,
work-group sizes: the knobs whose images are bit-identical, tests/host/test_settings.py)
is rendered on the device, each grid point applied to the settings fitted to the device
(`clreflect.host.fitted`: what a user who never tunes renders with), and those fitted
settings themselves as one more candidate, so that every run reports how far the fitted
defaults are from the fastest setting it found. Each setting gets warm-up frames first (PoCL compiles a kernel
per local size at its first launch, and overflow retries size the buffers), then the
median over several frames, taken round-robin over the settings, of the summed
device-event stage times. The fastest setting is stored per device and scene size class
in a JSON file, and `tuned_settings` returns it next time.

The store is ``$CLREFLECT_TUNE_CACHE`` if set (a file path), else
``$XDG_CACHE_HOME/clreflect/tuned.json``, else ``~/.cache/clreflect/tuned.json``.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import os
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from ..host import layout
from ..io.tables import option_items
from ..scene.model import Scene, SceneError, check_int
from ..settings import RenderSettings
from . import model as fpga_model

# Image-neutral knobs only, so a tuned default never changes a picture, only its speed. TUNABLE
# (what the store keeps) holds every knob the device profile fits, so that a stored setting
# measured from the fitted ones is found again whole.
DEFAULT_GRID = {
    "tile_log2": (3, 4),
    "bin_tiles_log2": (3, 4),
    "wg_raster": (4, 16),
    "shade_lanes": (4, 8, 16),
}
TUNABLE = (
    "tile_log2",
    "bin_tiles_log2",
    "shade_lanes",
    "setup_lanes",
    "vertex_lanes",
    "wg_vertex",
    "wg_setup",
    "wg_bound",
    "wg_bin",
    "wg_raster",
    "wg_shade",
    "wg_output",
)
STORE_VERSION = 1
# The knobs that set a vector width: on a stand-in profile (host/fitted.py, CLREFLECT_CPU_CLASS)
# tune measures them at most at the class's native width, since wider lanes would run the
# host CPU's wider vectors, which the class it stands in for does not have.
LANE_KNOBS = ("shade_lanes", "setup_lanes", "vertex_lanes")


def store_path() -> Path:
    """Where tuned settings are kept (see the module docstring)."""
    override = os.environ.get("CLREFLECT_TUNE_CACHE")
    if override:
        return Path(override)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "clreflect" / "tuned.json"


def device_key(device) -> str:
    """The store key of a device: platform, version, device name and driver version, and a
    stand-in class's "sse stand-in on avx2" (its settings are not the CPU's own; a key already
    made is returned as it is)."""
    if isinstance(device, str):
        return device
    d = getattr(device, "device", device)  # a clreflect Device or a pyopencl Device
    key = f"{d.platform.name} {d.platform.version} | {d.name} | driver {d.driver_version}"
    stand_in = getattr(device, "stand_in", "")
    return f"{key} | {stand_in}" if stand_in else key


def stand_in_grid(grid: dict, profile, explicit: bool) -> dict:
    """`grid` for `profile`: on a stand-in profile the LANE_KNOBS' values at most its native
    float width, the wider ones dropped where the grid is the default (`explicit` False) and
    refused with a SceneError where the user gave them; other profiles' grids as they are."""
    if not profile.stand_in_on:
        return grid
    width = profile.native_float_width
    narrowed = {}
    for knob, values in grid.items():
        if knob in LANE_KNOBS:
            wider = [v for v in values if v > width]
            if wider and explicit:
                raise SceneError(
                    f"--grid: {knob}={'/'.join(map(str, wider))}: wider than the {width}-float vectors of the "
                    f"{profile.cpu_class} profile (a stand-in measures only what its class runs); at most {width}"
                )
            values = tuple(v for v in values if v <= width)
        narrowed[knob] = values
    return narrowed


def _bucket(n: int) -> int:
    """The power of four at or above n."""
    return 4 ** max(0, math.ceil(math.log(max(n, 1), 4)))


def size_class(scene: Scene) -> str:
    """A scene's size class: its pixel count over all views (main camera and cube faces) and
    its triangle count times views, each rounded up to a power of four."""
    from ..host import layout

    packed = layout.pack_scene(scene)
    pixels = sum(v.width * v.height for v in packed.views)
    return f"pixels<={_bucket(pixels)},tri_views<={_bucket(packed.num_tris * len(packed.views))}"


def parse_grid(text: str) -> dict:
    """'tile_log2=3/4,wg_shade=16/64' to {'tile_log2': (3, 4), 'wg_shade': (16, 64)}.

    Raises SceneError naming the bad item; the values are checked by RenderSettings.
    """
    grid = {}
    for key, raw in option_items(
        text, "--grid", TUNABLE, form="knob=value/value/...", unknown="{key!r} is not a tunable knob", noun="knobs"
    ):
        try:
            values = tuple(int(v) for v in raw.split("/"))
        except ValueError:
            raise SceneError(f"--grid: {key}={raw!r} is not integers separated by '/'") from None
        for value in values:
            RenderSettings(**{key: value})  # one clear error for an out-of-range value
        grid[key] = values
    return grid


def grid_settings(grid: dict, base: RenderSettings | None = None) -> list:
    """Every combination of `grid` applied to `base` (default settings), as (knobs, settings)."""
    base = base or RenderSettings()
    names = list(grid)
    rows = []
    for values in itertools.product(*(grid[n] for n in names)):
        knobs = dict(zip(names, values))
        rows.append((knobs, dataclasses.replace(base, **knobs)))
    return rows


def with_default(rows: list, default: RenderSettings) -> list:
    """`grid_settings` rows with `default` among them, as (knobs, settings, is_default): marked
    where a grid point equals it, else first; its knobs are the grid knobs' values in it."""
    marked = [(knobs, settings, settings == default) for knobs, settings in rows]
    if any(is_default for *_, is_default in marked):
        return marked
    return [({name: getattr(default, name) for name in rows[0][0]}, default, True)] + marked


def frame_counts(pipeline, stats: dict) -> fpga_model.FrameCounts:
    """The model's counts of the frame `pipeline` rendered last, with its measured stats and
    its records that cover pixels (the others are written as empty slots)."""
    p, plan = pipeline.packed, pipeline.plan
    live = layout.live_records(pipeline.read_record_boxes(len(p.views) * p.num_tris + stats["clipped_pieces"]))
    return layout.frame_sizes(
        p,
        plan,
        pipeline.settings,
        tile_entries=stats["tile_entries"],
        clipped_pieces=stats["clipped_pieces"],
        live_records=live,
        clip_slots=layout.clip_slots(p),
    )


def _stage_ms(frame) -> dict:
    """Each kernel stage's device time in `frame` (0 for stages the frame did not launch, as
    the ray-tracing stages of a scene without traced reflectors)."""
    return {name: frame.stage_times.get(name, {}).get("total_ms", 0.0) for name in fpga_model.STAGES}


def measure(
    scene: Scene,
    device,
    grid: dict | None = None,
    frames: int = 5,
    warmup: int = 2,
    show_progress: bool = False,
    base: RenderSettings | None = None,
) -> list:
    """Renders `scene` under every grid setting on `device`, and under `base` itself; one
    `fpga_model.Candidate` each (`base`'s has `is_default`).

    The measured frames go round-robin over the settings, so that a change in the machine's
    load during the run affects every setting alike instead of the ones measured last.

    Parameters
    ----------
    scene : the scene to render.
    device : a `clreflect.host.device.Device`.
    grid : knob -> values (DEFAULT_GRID if None).
    frames : measured frames per setting (the median is kept).
    warmup : unmeasured frames first, per setting.
    show_progress : draw a progress bar on stderr, one step per frame.
    base : the settings the grid points change (default: those fitted to `device`).
    """
    from tqdm import tqdm

    from ..host.fitted import fitted_settings
    from ..host.pipeline import Pipeline

    check_int(frames, "frames", lo=1)
    check_int(warmup, "warmup", lo=0)
    base = base or fitted_settings(device.profile)
    settings_grid = with_default(grid_settings(grid or DEFAULT_GRID, base), base)
    runs = []
    with tqdm(
        total=len(settings_grid) * (warmup + frames), desc="tune", unit="frame", disable=not show_progress
    ) as bar:
        bar.set_postfix_str("warm-up (builds the programs)")
        for knobs, settings, is_default in settings_grid:
            pipeline = Pipeline(device, settings)
            for _ in range(warmup):
                pipeline.render(scene)
                bar.update()
            runs.append((knobs, settings, is_default, pipeline, [], {}))
        bar.set_postfix_str("measuring")
        for _ in range(frames):
            for *_, pipeline, times, stats in runs:
                frame = pipeline.render(scene)
                # Kernel stages only: the counter clears are host writes, not a stage.
                times.append(_stage_ms(frame))
                stats.update(frame.stats)
                bar.update()
    return [_candidate(*run) for run in runs]


def _candidate(knobs, settings, is_default, pipeline, times, stats) -> fpga_model.Candidate:
    """A setting's Candidate from its frames' kernel stage times and the last frame's stats."""
    return fpga_model.Candidate(
        settings=settings,
        knobs=knobs,
        is_default=is_default,
        median_ms=statistics.median(sum(t.values()) for t in times),
        stage_ms={name: statistics.median(t[name] for t in times) for name in times[0]},
        estimate=fpga_model.estimate(settings, frame_counts(pipeline, stats)),
    )


def _setting_task(renderer, shared, item) -> tuple:
    """(device key, Candidate) of one setting measured alone on a worker's device; `shared`
    is (scene, frames, warmup, the grid's knob names), item (knobs, is_default): the knobs
    applied to the settings fitted to the worker's device (`is_default`: those settings
    themselves); the Candidate's knobs are the grid knobs' values in the settings measured."""
    from ..host.fitted import fitted_settings
    from ..host.pipeline import Pipeline

    scene, frames, warmup, names = shared
    knobs, is_default = item
    stand_in_grid({k: (v,) for k, v in knobs.items()}, renderer.device.profile, explicit=True)
    settings = dataclasses.replace(fitted_settings(renderer.device.profile), **knobs)
    knobs = {name: getattr(settings, name) for name in names}
    pipeline = Pipeline(renderer.device, settings)
    for _ in range(warmup):
        pipeline.render(scene)
    times, stats = [], {}
    for _ in range(frames):
        frame = pipeline.render(scene)
        times.append(_stage_ms(frame))
        stats.update(frame.stats)
    return device_key(renderer.device), _candidate(knobs, settings, is_default, pipeline, times, stats)


def measure_on(
    engine, scene: Scene, grid: dict | None = None, frames: int = 5, warmup: int = 2, show_progress: bool = False
) -> tuple:
    """(device key, Candidates): every grid setting, applied to the settings fitted to the
    workers' device, and those fitted settings, measured as tasks on `engine`'s workers, each
    setting's frames back to back on one worker (not round-robin as `measure` does);
    `show_progress` counts the settings on stderr.

    Raises SceneError when the workers have different devices: a tuning is per device.
    """
    from tqdm import tqdm

    check_int(frames, "frames", lo=1)
    check_int(warmup, "warmup", lo=0)
    # The default is the knobs' empty change of the fitted settings, measured as a setting of its
    # own (a grid point can equal it only once the workers' device is known).
    grid = grid or DEFAULT_GRID
    items = [({}, True)] + [(knobs, False) for knobs, _ in grid_settings(grid)]
    results = [None] * len(items)
    with tqdm(total=len(items), desc="tune", unit="setting", disable=not show_progress) as bar:
        for i, result in engine.map_unordered(_setting_task, items, shared=(scene, frames, warmup, list(grid))):
            results[i] = result
            bar.update()
    keys = sorted({key for key, _ in results})
    if len(keys) > 1:
        raise SceneError(f"tune: the workers have different devices ({'; '.join(keys)}); tune on one kind of machine")
    return keys[0], [candidate for _, candidate in results]


def _read_store(path: Path) -> dict:
    """The store's contents; a missing file is empty, an unreadable one is an error."""
    if not path.exists():
        return {"version": STORE_VERSION, "devices": {}}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SceneError(f"{path}: not a clreflect tune store ({exc})") from None
    if not isinstance(data, dict) or data.get("version") != STORE_VERSION or not isinstance(data.get("devices"), dict):
        raise SceneError(f"{path}: not a version-{STORE_VERSION} clreflect tune store")
    return data


def store(device, scene: Scene, best: fpga_model.Candidate, scene_name: str, path: Path | None = None) -> Path:
    """Records `best` for `device` and the scene's size class (atomic write); returns the path."""
    path = path or store_path()
    data = _read_store(path)
    entries = data["devices"].setdefault(device_key(device), {})
    entries[size_class(scene)] = {
        "settings": {k: getattr(best.settings, k) for k in TUNABLE},
        "median_ms": round(best.median_ms, 3),
        "scene": scene_name,
        "measured_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, prefix=".tuned-", suffix=".json", delete=False) as tmp:
        json.dump(data, tmp, indent=2, sort_keys=True)
    os.replace(tmp.name, path)
    return path


def tuned_settings(device, scene: Scene | None = None) -> RenderSettings | None:
    """The stored best settings for `device` (a clreflect Device or pyopencl Device).

    With a scene, the entry of its size class; without, the device's most recently measured
    entry. None when nothing is stored. A store that cannot be used (unreadable, or naming
    knobs this version does not accept) gives a warning and None, so rendering goes on
    with the defaults.
    """
    path = store_path()
    try:
        entries = _read_store(path)["devices"].get(device_key(device), {})
    except SceneError as exc:
        warnings.warn(f"ignoring tuned settings: {exc}", stacklevel=2)
        return None
    if scene is not None:
        entry = entries.get(size_class(scene))
    else:
        entry = max(entries.values(), key=lambda e: e.get("measured_at", ""), default=None)
    if entry is None:
        return None
    try:
        return RenderSettings(**entry["settings"])
    except (SceneError, TypeError, KeyError) as exc:
        warnings.warn(f"ignoring tuned settings in {path}: {exc}", stacklevel=2)
        return None


def tuned_or_fitted(device, scene: Scene | None = None) -> RenderSettings:
    """`tuned_settings` of `device` (a clreflect Device), else the defaults fitted to it."""
    from ..host.fitted import fitted_settings

    return tuned_settings(device, scene) or fitted_settings(device.profile)


def format_table(candidates: list, best, choice, budget: fpga_model.Budget) -> str:
    """The tune table in Markdown: knobs, measured ms, estimated DSP / BRAM / bandwidth, fit;
    the fitted default, the fastest and the budget's choice marked."""
    knob_names = list(candidates[0].knobs)
    head = knob_names + ["measured ms", "est. DSP", "est. BRAM KiB", f"est. GB/s @{budget.fps:g} fps", "fits", ""]
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---:" if i < len(head) - 1 else "---" for i in range(len(head))) + "|",
    ]
    for c in candidates:
        marks = []
        if c.is_default:
            marks.append("fitted default")
        if c is best:
            marks.append("fastest here (stored)")
        if c is choice:
            marks.append("**budget choice**")
        est = c.estimate
        cells = [str(c.knobs[k]) for k in knob_names] + [
            f"{c.median_ms:.2f}",
            str(est.dsp),
            f"{est.bram_kib:.1f}",
            f"{est.bandwidth_gbs(budget.fps):.2f}",
            "yes" if c.fits else "no",
            ", ".join(marks),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def budget_text(budget: fpga_model.Budget) -> str:
    limits = [
        f"{k}={getattr(budget, k)}" for k in ("dsp", "bram_kib", "bandwidth_gbs") if getattr(budget, k) is not None
    ]
    return ", ".join(limits) or "none"


def builtin_scenes() -> dict:
    """Built-in scene name -> a function making it: the package's scene files and the
    mirror scenes of the accuracy tables."""
    from ..io.scenefile import load_scene
    from ..scenes import default_scene_path
    from ..scenes.mirror import MIRROR_SCENES

    folder = default_scene_path().parent
    scenes = {path.stem: functools.partial(load_scene, path) for path in sorted(folder.glob("*.toml"))}
    scenes.update(MIRROR_SCENES)
    return scenes


def load_named_scene(spec: str | None) -> tuple:
    """(scene, name) for `--scene`: None (the default scene), a built-in name or a .toml file."""
    from ..io.scenefile import load_scene

    scenes = builtin_scenes()
    spec = spec or "default"
    if spec in scenes:
        return scenes[spec](), spec
    path = Path(spec)
    if path.is_file():
        return load_scene(path), path.name
    raise SceneError(f"--scene: {spec!r} is neither a built-in scene ({', '.join(scenes)}) nor a file")


def run(
    scene_spec: str | None = None,
    device_spec: str | None = None,
    budget: str | None = None,
    grid: str | None = None,
    frames: int = 5,
    show_progress: bool = False,
    engine=None,
) -> str:
    """`clreflect tune`: measures, stores the fastest, and reports the table and the choice
    (`show_progress`: a progress bar on stderr while measuring); with a Dask `engine`
    (clreflect.distributed), the settings are measured as its tasks."""
    from ..host.device import Device

    frames = check_int(frames, "--frames", lo=1, hi=1000)
    limits = fpga_model.parse_budget(budget) if budget else fpga_model.Budget()
    knob_grid = parse_grid(grid) if grid else DEFAULT_GRID
    scene, name = load_named_scene(scene_spec)
    if engine is None or engine.is_local:
        device = Device(device_spec)
        knob_grid = stand_in_grid(knob_grid, device.profile, explicit=bool(grid))
        candidates = measure(scene, device, knob_grid, frames=frames, show_progress=show_progress)
    else:
        device, candidates = measure_on(engine, scene, knob_grid, frames=frames, show_progress=show_progress)
    best = min(candidates, key=lambda c: c.median_ms)
    default = next(c for c in candidates if c.is_default)
    choice = fpga_model.choose(candidates, limits)
    path = store(device, scene, best, name)
    cam = scene.camera
    lines = [
        f"{name}: {cam.width}x{cam.height}, {scene.num_tris} triangles ({size_class(scene)}) on {device}",
        f"median of {frames} frames after warm-up, device-event stage times summed; "
        f"DSP / BRAM / bandwidth are estimates (clreflect.fpga.model), not synthesis results",
        "",
        format_table(candidates, best, choice, limits),
        "",
        f"fitted default (what renders without tune): {default.median_ms:.2f} ms, "
        f"{default.median_ms / best.median_ms:.2f}x the fastest measured here",
        f"stored the fastest here in {path}",
    ]
    if budget:
        if choice is None:
            lines.append(f"budget {budget_text(limits)}: no measured setting fits")
        else:
            knobs = ", ".join(f"{k}={v}" for k, v in choice.knobs.items())
            lines.append(f"budget {budget_text(limits)}: choice {knobs} ({choice.median_ms:.2f} ms here)")
    return "\n".join(lines)


def parse_device_budget(text: str) -> tuple:
    """'arria10' or 'stratix10', optionally ',fps=30', to (DeviceBudget, fps); SceneError names
    the bad part."""
    name, _, rest = (text or "").partition(",")
    if name not in fpga_model.DEVICE_BUDGETS:
        raise SceneError(
            f"--budget: {name!r} is not a named FPGA budget for --pipeline stream "
            f"(one of {', '.join(fpga_model.DEVICE_BUDGETS)}, optionally followed by ,fps=N)"
        )
    fps = fpga_model.DEFAULT_FPS
    if rest:
        limits = fpga_model.parse_budget(rest)
        if (limits.dsp, limits.bram_kib, limits.bandwidth_gbs) != (None, None, None):
            raise SceneError(f"--budget: with a named FPGA only fps=N may follow, got {rest!r}")
        fps = limits.fps
    return fpga_model.DEVICE_BUDGETS[name], fps


ROWS_SHOWN = 12


def run_stream(scene_spec: str | None, device_spec: str | None, budget: str | None) -> str:
    """`clreflect tune --pipeline stream --budget NAME`: the streaming form's replication per
    stage for a named FPGA, from the resource model (clreflect.fpga.model), with the frame's
    counts (pieces, tile-list entries) from one NDRange render of the scene on this device."""
    from ..host.device import Device
    from ..host.pipeline import Pipeline

    device_budget, fps = parse_device_budget(budget or "")
    scene, name = load_named_scene(scene_spec)
    device = Device(device_spec)
    base = RenderSettings()
    pipeline = Pipeline(device, base)
    frame = pipeline.render(scene)
    counts = frame_counts(pipeline, frame.stats)
    views = [(v.width, v.height) for v in pipeline.packed.views]
    rows = fpga_model.choose_stream_units(base, counts, views, device_budget)
    b = device_budget
    lines = [
        f"{name}: {scene.camera.width}x{scene.camera.height}, {scene.num_tris} triangles, {len(views)} views; "
        f"budget {b.name}: {b.dsp} DSP, {b.m20k} M20K, {b.bandwidth_gbs:g} GB/s, assumed fmax {b.fmax_mhz:g} MHz, "
        f"{fps:g} fps",
        "estimates of the streaming form at II = 1 (clreflect.fpga.model), not synthesis results",
        "",
        "| shade lanes | setup | raster | shade | DSP | M20K | cube M20K | bottleneck | Mcycles/frame | fps | fits |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    shown = rows if len(rows) <= ROWS_SHOWN else rows[:ROWS_SHOWN]
    for settings, est, fits, on_chip in shown:
        lines.append(
            f"| {settings.shade_lanes} | {settings.stream_setup_units} | {settings.stream_raster_units} | "
            f"{settings.stream_shade_units} | "
            f"{est.dsp} | {est.m20k} | {est.cube_m20k}{' (on chip)' if fits and on_chip else ''} | {est.bottleneck} | "
            f"{est.cycles / 1e6:.2f} | {est.fps(b.fmax_mhz):.1f} | {'yes' if fits else 'no'} |"
        )
    if len(rows) > len(shown):
        lines.append(f"({len(rows) - len(shown)} slower or non-fitting settings not shown)")
    chosen = next((r for r in rows if r[2]), None)
    lines.append("")
    if chosen is None:
        least = min(rows, key=lambda r: r[1].dsp)[1]
        lines.append(
            f"no replication fits {b.name}: the smallest needs {least.dsp} DSP and {least.m20k} M20K "
            f"(shade alone {least.stages['shade'].dsp} DSP)"
        )
    else:
        s, est = chosen[0], chosen[1]
        lines.append(
            f"choice for {b.name}: shade_lanes={s.shade_lanes}, stream_setup_units={s.stream_setup_units}, "
            f"stream_raster_units={s.stream_raster_units}, stream_shade_units={s.stream_shade_units} "
            f"({est.fps(b.fmax_mhz):.1f} fps estimated, bottleneck {est.bottleneck})"
        )
    return "\n".join(lines)
