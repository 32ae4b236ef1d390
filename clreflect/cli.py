"""The `clreflect` command line: render scenes and animations, reproduce the paper's figures,
benchmark, tune and export the kernels. `clreflect COMMAND -h` describes each command; docs/cli.md lists them."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

from . import __version__
from .extras import require
from .image import FORMAT_HELP, check_output_path, output_bits
from .scene.model import CUBE_FILTERS, TEXTURE_MIP_FILTERS, SceneError

DEVICE_HELP = (
    "OpenCL device: a substring of 'platform version | device name' as `clreflect devices` "
    "lists them, '#N' for the N-th match (default: CLREFLECT_DEVICE, else pip's PoCL CPU device)"
)


# ---- shared by the commands ------------------------------------------------------------------


def _say(args, text: str) -> None:
    """Normal output (stdout), silenced by -q."""
    if not args.quiet:
        print(text)


def _note(args, text: str) -> None:
    """A remark on how the command runs (stderr), silenced by -q."""
    if not args.quiet:
        print(f"clreflect: note: {text}", file=sys.stderr)


def _check_json_path(path) -> Path | None:
    """The --json path if its folder exists (checked before any work); None when not given."""
    if path is None:
        return None
    path = Path(path)
    if not path.parent.is_dir():
        raise SceneError(f"{path}: folder {str(path.parent)!r} does not exist")
    return path


def _write_json(path: Path, data) -> None:
    """Writes `data` as JSON to `path` through a temporary file renamed into place."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(json.dumps(data, indent=1))
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _engine(args, purpose: str):
    """The Engine (clreflect.distributed) that --workers / --scheduler or $CLREFLECT_SCHEDULER
    ask for; without either, an embedded cluster sized to the machine (`default_workers`),
    or this process when that is one worker or Dask is not installed."""
    from .distributed import SCHEDULER_ENV, Engine, default_workers
    from .extras import missing_modules

    workers, scheduler = args.workers, args.scheduler
    if (
        workers is None
        and scheduler is None
        and not os.environ.get(SCHEDULER_ENV)
        and default_workers() > 1
        and missing_modules("dask")
    ):
        _note(args, f"{purpose} runs in this process; pip install 'clreflect[dask]' to use every core")
        workers = 1
    return Engine(workers, scheduler, device=args.device, settings=getattr(args, "render_settings", None))


def _scene_path(spec) -> Path:
    from .scenes import default_scene_path

    return Path(spec) if spec else default_scene_path()


# ---- the commands ----------------------------------------------------------------------------


def _render(args) -> int:
    from .io.scenefile import load_scene
    from .render import Renderer

    out = check_output_path(args.output)
    bits = output_bits(out, args.bits)
    json_out = _check_json_path(args.json)
    scene_path = _scene_path(args.scene)
    scene = load_scene(scene_path)
    if args.cube_filter is not None:
        scene = dataclasses.replace(scene, cube_filter=args.cube_filter)
    if args.texture_filter is not None:
        scene = dataclasses.replace(scene, texture_filter=args.texture_filter)
    if scene.quality == "auto":
        require("reference", f'{scene_path.name}: quality = "auto"')
    settings, device = ("tuned" if args.tuned else None), args.device
    if args.pipeline == "stream":
        from .host.device import Device
        from .host.fitted import fitted_settings
        from .settings import RenderSettings

        device = Device(args.device)
        base = RenderSettings.tuned(device) if args.tuned else fitted_settings(device.profile)
        settings = dataclasses.replace(base, pipeline="stream")
    renderer = Renderer(device=device, settings=settings, show_progress=not args.quiet)
    image = renderer.render(scene)
    image.save(out, bits=bits)
    cam = scene.camera
    probes = len(renderer.pipeline.packed.probes)
    _say(
        args,
        f"{scene_path.name}: {cam.width}x{cam.height}, {scene.num_tris} triangles, "
        f"{probes} cube map{'' if probes == 1 else 's'} on {renderer.device}",
    )
    _say(args, image.timing_table())
    for line in image.notes():
        _say(args, line)
    if json_out:
        _write_json(
            json_out,
            {
                "scene": str(scene_path),
                "output": str(out),
                "bits": bits,
                "device": renderer.device.describe(),
                "width": cam.width,
                "height": cam.height,
                "num_tris": scene.num_tris,
                "stage_times": image.stage_times,
                "stats": image.stats,
                "notes": image.notes(),
            },
        )
    _say(args, f"wrote {out}" + (f" and {json_out}" if json_out else ""))
    return 0


def _figure(args) -> int:
    from .render import Renderer

    out = Path(args.output or f"figure{args.number}.png")
    if out.suffix.lower() != ".png":
        raise SceneError(f"{out}: a figure is written as .png, got {out.suffix or 'no suffix'!r}")
    out = check_output_path(out)
    require("reference", f"clreflect figure {args.number} (the ray-traced truth)")
    from .studies import figures

    make = {"6": figures.figure6, "7": figures.figure7}[args.number]
    make(out, renderer=Renderer(device=args.device))
    _say(args, f"wrote {out}")
    return 0


def _animate(args) -> int:
    import hashlib

    from .animate import plan_output, write_animation
    from .io.scenefile import load_scene
    from .settings import RenderSettings

    scene_path = Path(args.scene)
    scene = load_scene(scene_path)
    if scene.animation is None:
        raise SceneError(f"{scene_path}: no [animation] table (docs/animation.md)")
    output = plan_output(args.output, scene.animation.frames, args.format)
    if scene.quality == "auto":
        require("reference", f'{scene_path.name}: quality = "auto"')
    # Camera-only frames keep their cube faces (the images are identical).
    args.render_settings = RenderSettings(reuse_cube_maps=True)
    with _engine(args, "animate") as engine:
        fingerprint = {"scene_sha256": hashlib.sha256(scene_path.read_bytes()).hexdigest()}
        result = write_animation(
            scene, args.output, engine=engine, fingerprint=fingerprint, progress=not args.quiet, output=output
        )
        where = engine.describe()
    _say(
        args,
        f"{scene_path.name}: {result['rendered']} frames rendered ({where}), {result['skipped']} already "
        f"in {result['folder']}",
    )
    if result["video"] is not None:
        _say(args, f"wrote {result['video']}")
    return 0


def _tune(args) -> int:
    from .fpga.tune import run, run_stream

    if args.pipeline == "stream":
        _say(args, run_stream(args.scene, args.device, args.budget))
        return 0
    with _engine(args, "tune") as engine:
        _say(
            args,
            run(
                args.scene,
                args.device,
                args.budget,
                args.grid,
                args.frames,
                show_progress=not args.quiet,
                engine=engine,
            ),
        )
    return 0


def _export_kernels(args) -> int:
    from .fpga.export import export_kernels, parse_settings

    paths = export_kernels(args.dir, parse_settings(args.settings), args.pipeline)
    _say(args, f"wrote {len(paths)} files to {args.dir} (see {args.dir}/README.md)")
    return 0


def _bench_stability(args) -> int:
    suffix = Path(args.output).suffix
    if suffix.lower() != ".png":
        raise SceneError(f"{args.output}: the chart is written as .png, got {suffix or 'no suffix'!r}")
    chart = check_output_path(args.output)
    table = Path(args.table) if args.table else chart.with_suffix(".csv")
    if table.suffix.lower() not in (".csv", ".json"):
        raise SceneError(f"{table}: the table must end in .csv or .json")
    if not table.parent.is_dir():
        raise SceneError(f"{table}: folder {str(table.parent)!r} does not exist")
    require("bench", "clreflect bench stability (its chart and the ray-traced truth)")
    from .studies import stability

    with _engine(args, "bench stability") as engine:
        rows = stability.run(width=args.width, height=args.height, show_progress=not args.quiet, engine=engine)
    stability.plot(rows, chart)
    stability.write_table(rows, table)
    for b in stability.breakpoints(rows):
        state = (
            "out of bound throughout"
            if not b["holds_at_start"]
            else f"leaves the bound at {b['breaks_at']:g}"
            if b["breaks_at"] is not None
            else "within the bound"
        )
        _say(
            args,
            f"{b['sweep']:<17} {b['method']:<8} {state:<28} first {b['first_error']:.4g}  worst {b['worst_error']:.4g}",
        )
    _say(args, f"wrote {chart} and {table}")
    return 0


def _devices(args) -> int:
    from .errors import DeviceError
    from .host.device import default_label, describe_all, profiles_all
    from .host.icd import stale_icds

    rows = describe_all()
    try:
        default = default_label()
    except DeviceError as exc:
        default = None
        _note(args, f"no default device: {exc}")
    profiles = dict(profiles_all())
    for row in rows:
        _say(args, f"* {row}  (default)" if row == default else f"  {row}")
        _say(args, profiles[row])
    if not rows:
        _say(args, "no OpenCL device found; install 'pyopencl[pocl]'")
    for line in stale_icds():
        _note(args, line)
    return 0


def _setup_icd(args) -> int:
    from .host.icd import write_environment_icds

    for path in write_environment_icds():
        _say(args, f"wrote {path}: {path.read_text().strip()}")
    return 0


def _bench(args) -> int:
    from .bench import format_report, run_bench
    from .bench.peer import unavailable
    from .bench.scenes import load_bench_scene

    json_out = _check_json_path(args.json)
    _, _, scene = load_bench_scene(args.scene)
    peer = args.peer != "off"
    if peer:
        reason = unavailable(scene)
        if reason and args.peer == "on":
            raise RuntimeError(f"--peer on: the llvmpipe peer cannot run: {reason}")
        if reason:
            _note(args, f"llvmpipe peer skipped: {reason}")
            peer = False
    report = run_bench(
        args.scene,
        device=args.device,
        settings="tuned" if args.tuned else None,
        min_time=args.min_time,
        roofline=not args.no_roofline,
        peer=peer,
    )
    _say(args, format_report(report))
    if json_out:
        _write_json(json_out, report)
        _say(args, f"wrote {json_out}")
    return 0


def _choices(text: str, flag: str, allowed) -> tuple:
    """A comma-separated list of `allowed` values; SceneError names the first other one."""
    items = tuple(item.strip() for item in text.split(","))
    for item in items:
        if item not in allowed:
            raise SceneError(f"{flag}: must be one of {', '.join(allowed)}, got {item!r}")
    return items


def _bench_sweep(args) -> int:
    require("bench", "clreflect bench sweep (its chart and the ray-traced truth)")
    from .bench.sweep import SWEEP_SCENES, run_sweep

    filters = _choices(args.filters, "--filters", CUBE_FILTERS)
    texture_filters = _choices(args.texture_filters, "--texture-filters", TEXTURE_MIP_FILTERS)
    samples = tuple(int(n) for n in _choices(args.samples, "--samples", ("1", "4", "8")))
    with _engine(args, "bench sweep") as engine:
        result = run_sweep(
            args.scenes or SWEEP_SCENES,
            args.out_dir,
            device=args.device,
            max_error=args.max_error,
            min_time=args.min_time,
            filters=filters,
            texture_filters=texture_filters,
            samples=samples,
            show_progress=not args.quiet,
            engine=engine,
        )
    for row in result["rows"]:
        if row["auto"]:
            gap = "n/a" if row["gap"] is None else f"{100 * row['gap']:+.1f}%"
            _say(
                args,
                f"{row['scene']}: auto -> {row['auto_method']} {row['cube_size']}, {row['ms']:.1f} ms, "
                f"MAE {row['mae']:.4f} (budget {row['max_error']}, "
                f"{'met' if row['meets_budget'] else 'MISSED'}), vs Pareto front at budget {gap}",
            )
    for path in result["paths"].values():
        _say(args, f"wrote {path}")
    return 0


def _bench_scaling(args) -> int:
    import dataclasses

    from .bench.scaling import cpu_description, format_rows, measure, orbit_of
    from .fpga.tune import load_named_scene
    from .scene.model import check_int

    counts = []
    for item in args.workers_list.split(","):
        try:
            counts.append(check_int(int(item), "--workers-list", lo=1, hi=1024))
        except ValueError:
            raise SceneError(f"--workers-list: {item!r} is not an integer") from None
    check_int(args.frames, "--frames", lo=1, hi=100000)
    check_int(args.rounds, "--rounds", lo=1, hi=1000)
    scene, _ = load_named_scene(args.scene)
    camera = dataclasses.replace(scene.camera, width=args.width, height=args.height)
    scene = orbit_of(dataclasses.replace(scene, camera=camera), args.frames)
    rows = measure(scene, counts, rounds=args.rounds, device=args.device)
    _say(args, format_rows(rows, scene, cpu_description()))
    return 0


# ---- the parser ------------------------------------------------------------------------------


def _common_options() -> argparse.ArgumentParser:
    """-q and -v, which every command takes."""
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_mutually_exclusive_group()
    group.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="print nothing but errors (no progress bars, no decisions, no tables)",
    )
    group.add_argument(
        "-v", "--verbose", action="store_true", help="also show the OpenCL compiler's output of each kernel build"
    )
    return common


def _device_option() -> argparse.ArgumentParser:
    device = argparse.ArgumentParser(add_help=False)
    device.add_argument("--device", help=DEVICE_HELP)
    return device


def _engine_options() -> argparse.ArgumentParser:
    """--workers and --scheduler: where the independent renders of a command run."""
    engine = argparse.ArgumentParser(add_help=False)
    engine.add_argument(
        "--workers",
        type=int,
        help="Dask workers of an embedded LocalCluster; 1: this process (default: "
        "$CLREFLECT_SCHEDULER, else one per 4 cores, at most 8; below 8 cores this process)",
    )
    engine.add_argument(
        "--scheduler",
        help="address of a running Dask scheduler (tcp://host:8786) whose workers "
        "do the work (default: $CLREFLECT_SCHEDULER); docs/distributed.md",
    )
    return engine


def _command(sub, name: str, summary: str, details: str = "", parents=()) -> argparse.ArgumentParser:
    """A subcommand whose one-line `summary` is its entry in the command list and the first
    line of its own -h, followed by `details`."""
    return sub.add_parser(
        name,
        help=summary,
        description=f"{summary}\n\n{details}".strip(),
        parents=list(parents),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clreflect", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    common, device = _common_options(), _device_option()
    with_device = (common, device)
    with_engine = (common, device, _engine_options())
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = _command(
        sub,
        "render",
        "render a scene file to an image, with per-stage device times",
        "Prints the image size, the per-stage device times, one line per non-zero fallback "
        'counter and what quality = "auto" chose.\nOutput formats: ' + FORMAT_HELP + ".",
        with_device,
    )
    p.add_argument("scene", nargs="?", help="scene .toml, .gltf or .glb file (default: the built-in default scene)")
    p.add_argument("-o", "--output", default="clreflect.png", help="output image (default: %(default)s)")
    p.add_argument(
        "--bits",
        type=int,
        choices=(8, 16, 32),
        help="bits per channel: .png 8 or 16, .exr 16 (half) or 32 (float) (default: 8, exr 16)",
    )
    p.add_argument("--json", help="also write the stats, notes and stage times as JSON to this file")
    p.add_argument("--tuned", action="store_true", help="use the settings `clreflect tune` stored for this device")
    p.add_argument(
        "--cube-filter",
        choices=CUBE_FILTERS,
        help="reflection filter, replacing the scene file's cube_filter (default: the scene's, else bilinear)",
    )
    p.add_argument(
        "--texture-filter",
        choices=TEXTURE_MIP_FILTERS,
        help="texture filter, replacing the scene file's texture_filter (default: the scene's, else bilinear)",
    )
    p.add_argument(
        "--pipeline",
        choices=("ndrange", "stream"),
        default="ndrange",
        help="ndrange: NDRange stages through global memory; stream: single-work-item stages joined by "
        "channels, for a device with cl_intel_channels such as Intel's FPGA emulator (default: %(default)s)",
    )
    p.set_defaults(run=_render)

    p = _command(
        sub,
        "animate",
        "render a scene file's [animation] to numbered frames, an .mp4 or a .gif",
        "Resumable: frames are written whole or not at all, a re-run renders only the missing "
        "ones, and a video is assembled once every frame exists. The frames run as Dask tasks "
        "(--workers, --scheduler; docs/distributed.md). .mp4 needs the [video] extra; "
        "docs/animation.md describes the [animation] table.",
        with_engine,
    )
    p.add_argument("scene", help="scene .toml file with an [animation] table")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="a folder of numbered frames, or OUT.mp4 / OUT.gif (its frames kept in OUT.mp4.frames/)",
    )
    p.add_argument(
        "--format",
        default="png",
        help="frame format in a folder: png (8-bit sRGB), jpg, exr (linear half) or npy (linear float32) "
        "(default: %(default)s)",
    )
    p.set_defaults(run=_animate)

    p = _command(
        sub,
        "figure",
        "reproduce a figure of paper 1",
        "6: a flat mirror, uncorrected against corrected lookups; 7: increasing reflection "
        "intensity. Needs the [reference] extra (the ray-traced truth).",
        with_device,
    )
    p.add_argument("number", choices=("6", "7"))
    p.add_argument("-o", "--output", help="output .png (default: figureN.png)")
    p.set_defaults(run=_figure)

    p = _command(
        sub,
        "devices",
        "list the OpenCL devices, the default marked with *, each with its profile and fitted knobs",
        "The default is what --device falls back to: CLREFLECT_DEVICE's match, else pip's PoCL "
        "CPU device. Under each device: what it reports (vector widths, compute units, for PoCL's "
        "CPU device the ISA and L1 data cache) and the knobs fitted to it (clreflect.host.fitted).",
        (common,),
    )
    p.set_defaults(run=_devices)

    p = _command(
        sub,
        "setup-icd",
        "register the OpenCL runtimes installed in this environment (clreflect[intel])",
        "Rewrites the ICD files that Intel's wheels put in <environment>/etc/OpenCL/vendors to name "
        "the environment's lib/libintelocl.so and lib/libintelocl_emu.so; clreflect then loads them "
        "beside the system's and pip's PoCL (docs/fpga.md).",
        (common,),
    )
    p.set_defaults(run=_setup_icd)

    p = _command(
        sub,
        "bench",
        "per-stage device times, throughput, roofline and the llvmpipe peer on one scene",
        "'bench sweep' maps speed against accuracy; 'bench stability' sweeps each method into its failure region.",
        with_device,
    )
    p.add_argument(
        "--scene",
        default="standard",
        help="standard | heavy | default | mirror_sphere | flat_mirror | mirror_cube | FILE (default: %(default)s)",
    )
    p.add_argument("--json", help="also write the report as JSON to this file")
    p.add_argument("--min-time", type=float, default=0.2, help="timed seconds per renderer (default: %(default)s)")
    p.add_argument("--no-roofline", action="store_true", help="skip measuring the device ceilings")
    p.add_argument("--tuned", action="store_true", help="use the settings `clreflect tune` stored for this device")
    p.add_argument(
        "--peer",
        choices=("auto", "on", "off"),
        default="auto",
        help="the llvmpipe OpenGL peer: auto runs it if it can run here (the [peer] extra, a "
        "headless GL context and a scene it supports), on requires it (default: %(default)s)",
    )
    p.set_defaults(run=_bench)
    bench_sub = p.add_subparsers(dest="bench_command", metavar="STUDY")
    q = _command(
        bench_sub,
        "sweep",
        "method x cube size x resolution x tessellation: error against time",
        "Writes sweep.png (chart), sweep.csv and sweep.json to the output folder. Needs the [bench] extra.",
        with_engine,
    )
    q.add_argument("scenes", nargs="*", help="scene names or files (default: the three mirror scenes and standard)")
    q.add_argument(
        "-o",
        "--out-dir",
        default=".",
        help="folder for sweep.png, sweep.csv, sweep.json, created if needed (default: %(default)s)",
    )
    q.add_argument(
        "--max-error", type=float, default=0.04, help="auto quality's mirror MAE budget (default: %(default)s)"
    )
    q.add_argument("--min-time", type=float, default=0.2, help="timed seconds per set-up (default: %(default)s)")
    q.add_argument(
        "--filters",
        default="bilinear",
        help="cube filters swept, comma-separated: bilinear, nearest, trilinear (default: %(default)s)",
    )
    q.add_argument(
        "--texture-filters",
        default="bilinear",
        help="texture filters swept, comma-separated: bilinear, trilinear, anisotropic (default: %(default)s)",
    )
    q.add_argument(
        "--samples", default="1", help="samples per pixel swept, comma-separated: 1, 4, 8 (default: %(default)s)"
    )
    q.set_defaults(run=_bench_sweep)
    q = _command(
        bench_sub,
        "stability",
        "error against the truth as each method is swept into its failure region",
        "Writes the chart (PNG) and the table (CSV or JSON, beside the chart unless --table "
        "says otherwise). Needs the [bench] extra.",
        with_engine,
    )
    q.add_argument("-o", "--output", default="stability.png", help="chart .png (default: %(default)s)")
    q.add_argument("--table", help="table .csv or .json (default: the chart's path with .csv)")
    q.add_argument("--width", type=int, default=160, help="reflection sweeps' image width (default: %(default)s)")
    q.add_argument("--height", type=int, default=120, help="reflection sweeps' image height (default: %(default)s)")
    q.set_defaults(run=_bench_stability)
    q = _command(
        bench_sub,
        "scaling",
        "animation frames per second for 1, 2, ... Dask workers on this machine",
        "Each worker gives PoCL cores / N threads; every worker is warm before the clock starts; "
        "the counts are timed in turn, the median of the rounds kept. docs/distributed.md.",
        with_device,
    )
    q.add_argument("--scene", default="default", help="built-in scene name or file (default: %(default)s)")
    q.add_argument("--frames", type=int, default=24, help="orbit frames per round (default: %(default)s)")
    q.add_argument("--width", type=int, default=320, help="frame width (default: %(default)s)")
    q.add_argument("--height", type=int, default=240, help="frame height (default: %(default)s)")
    q.add_argument("--workers-list", default="1,2", help="worker counts to measure (default: %(default)s)")
    q.add_argument("--rounds", type=int, default=3, help="timed rounds per count (default: %(default)s)")
    q.set_defaults(run=_bench_scaling)

    p = _command(
        sub,
        "tune",
        "measure knob settings on this device, store the fastest, fit an FPGA budget",
        "The FPGA resources are estimates (clreflect.fpga.model), not synthesis results.",
        with_engine,
    )
    p.add_argument("--scene", help="built-in scene name or scene file (default: the default scene)")
    p.add_argument(
        "--budget",
        help="FPGA limits, e.g. dsp=1500,bram_kib=4096,bandwidth_gbs=19.2[,fps=60]; with --pipeline stream a "
        "named FPGA: arria10 or stratix10[,fps=60]",
    )
    p.add_argument(
        "--pipeline",
        choices=("ndrange", "stream"),
        default="ndrange",
        help="stream: choose the streaming form's replication per stage for --budget from the resource model "
        "(no measuring) (default: %(default)s)",
    )
    p.add_argument("--grid", help="knob values to try, e.g. tile_log2=3/4,wg_shade=16/64 (default: a small grid)")
    p.add_argument("--frames", type=int, default=5, help="measured frames per setting (default: %(default)s)")
    p.set_defaults(run=_tune)

    p = _command(
        sub,
        "export-kernels",
        "write the kernels, a config header and a README for offline compilers",
        parents=(common,),
    )
    p.add_argument("dir", help="output folder (created if needed)")
    p.add_argument("--settings", default="", help="knob values, e.g. tile_log2=3,wg_raster=4 (default: defaults)")
    p.add_argument(
        "--pipeline",
        choices=("ndrange", "stream"),
        default="ndrange",
        help="ndrange: one file per stage; stream: the streaming program (stream.cl) for Intel's aoc, "
        "-march=emulator or a board (default: %(default)s)",
    )
    p.set_defaults(run=_export_kernels)
    return parser


# Exit statuses: 2 bad input (scene, options, output path), 3 device or build failure,
# 4 writing the output failed (full disk, I/O error), 130 interrupted (Ctrl-C).
EXIT_INPUT, EXIT_DEVICE, EXIT_WRITE, EXIT_INTERRUPTED = 2, 3, 4, 130


def describe_os_error(exc: OSError) -> str:
    """One line for an OSError: the file, then the system's reason (e.g. "No space left on device")."""
    reason = exc.strerror or str(exc)
    return f"{exc.filename}: cannot write: {reason}" if exc.filename else f"cannot write output: {reason}"


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except SceneError as exc:
        print(f"clreflect: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except RuntimeError as exc:  # device, build and missing-extra errors carry their own explanation
        print(f"clreflect: error: {exc}", file=sys.stderr)
        return EXIT_DEVICE
    except OSError as exc:  # what the checks before rendering cannot know: a full disk, I/O errors
        print(f"clreflect: error: {describe_os_error(exc)}", file=sys.stderr)
        return EXIT_WRITE
    except KeyboardInterrupt:
        print("clreflect: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        # The compiler's output, which the host keeps instead of printing (host/program.py).
        if args.verbose:
            from .host.program import build_logs

            for source, log in build_logs.items():
                if log:
                    print(f"clreflect: compiler output of {source}:\n{log}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
