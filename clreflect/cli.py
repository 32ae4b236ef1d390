"""The `clreflect` command line: render a scene file (or the built-in default scene)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .image import check_output_path
from .scene.model import SceneError


def _render(args) -> int:
    from .render import Renderer
    from .io.scenefile import load_scene
    from .scenes import default_scene_path

    out = check_output_path(args.output)
    scene_path = Path(args.scene) if args.scene else default_scene_path()
    scene = load_scene(scene_path)
    renderer = Renderer(device=args.device, settings="tuned" if args.tuned else None)
    image = renderer.render(scene)
    image.save(out)
    cam = scene.camera
    print(f"{scene_path.name}: {cam.width}x{cam.height}, {scene.num_tris} triangles, "
          f"{len(renderer.pipeline.packed.probes)} cube maps on {renderer.device}")
    print(image.timing_table())
    print(f"wrote {out}")
    return 0


def _figure(args) -> int:
    from .studies import figures

    out = check_output_path(args.output or f"figure{args.number}.png")
    make = {"6": figures.figure6, "7": figures.figure7}[args.number]
    make(out)
    print(f"wrote {out}")
    return 0


def _tune(args) -> int:
    from .fpga.tune import run

    with _engine(args, "tune") as engine:
        print(run(args.scene, args.device, args.budget, args.grid, args.frames, engine=engine))
    return 0


def _export_kernels(args) -> int:
    from .fpga.export import export_kernels, parse_settings

    paths = export_kernels(args.dir, parse_settings(args.settings))
    print(f"wrote {len(paths)} files to {args.dir} (see {args.dir}/README.md)")
    return 0


def _bench_stability(args) -> int:
    from .studies import stability

    chart = check_output_path(args.output)
    if Path(args.table).suffix.lower() not in (".csv", ".json"):
        raise SceneError(f"{args.table}: the table must end in .csv or .json")
    with _engine(args, "bench stability") as engine:
        rows = stability.run(width=args.width, height=args.height, engine=engine)
    stability.plot(rows, chart)
    stability.write_table(rows, args.table)
    for b in stability.breakpoints(rows):
        state = ("out of bound throughout" if not b["holds_at_start"] else
                 f"leaves the bound at {b['breaks_at']:g}" if b["breaks_at"] is not None else "within the bound")
        print(f"{b['sweep']:<17} {b['method']:<8} {state:<28} first {b['first_error']:.4g}  "
              f"worst {b['worst_error']:.4g}")
    print(f"wrote {chart} and {args.table}")
    return 0


def _devices(_args) -> int:
    from .host.device import describe_all

    for row in describe_all():
        print(row)
    return 0


def _bench(args) -> int:
    from .bench import format_report, run_bench
    from .bench.peer import PeerUnavailable

    if args.json:
        json_out = Path(args.json)
        if not json_out.parent.is_dir():
            raise SceneError(f"{json_out}: folder {str(json_out.parent)!r} does not exist")
    peer = args.peer != "off"
    try:
        report = run_bench(args.scene, device=args.device, settings="tuned" if args.tuned else None,
                           min_time=args.min_time, roofline=not args.no_roofline, peer=peer)
    except PeerUnavailable as exc:
        if args.peer == "on":
            raise RuntimeError(str(exc)) from None
        print(f"clreflect: note: llvmpipe peer skipped: {exc}", file=sys.stderr)
        report = run_bench(args.scene, device=args.device, settings="tuned" if args.tuned else None,
                           min_time=args.min_time, roofline=not args.no_roofline, peer=False)
    print(format_report(report))
    if args.json:
        import json

        json_out.write_text(json.dumps(report, indent=1))
        print(f"wrote {json_out}")
    return 0


def _bench_sweep(args) -> int:
    from .bench.sweep import SWEEP_SCENES, run_sweep

    with _engine(args, "bench sweep") as engine:
        result = run_sweep(args.scenes or SWEEP_SCENES, args.out_dir, device=args.device, max_error=args.max_error,
                           min_time=args.min_time, engine=engine)
    for row in result["rows"]:
        if row["auto"]:
            gap = "n/a" if row["gap"] is None else f"{100 * row['gap']:+.1f}%"
            print(f"{row['scene']}: auto -> {row['auto_method']} {row['cube_size']}, {row['ms']:.1f} ms, "
                  f"MAE {row['mae']:.4f} (budget {row['max_error']}, "
                  f"{'met' if row['meets_budget'] else 'MISSED'}), vs Pareto front at budget {gap}")
    for path in result["paths"].values():
        print(f"wrote {path}")
    return 0


def _engine(args, purpose: str):
    """The Engine that --workers / --scheduler (or $CLREFLECT_SCHEDULER) ask for; without
    either, an embedded cluster sized to the machine (`default_workers`), or this process
    when that is one worker or Dask is not installed."""
    from .distributed import SCHEDULER_ENV, Engine, default_workers
    from .extras import missing_modules

    workers, scheduler = args.workers, args.scheduler
    if workers is None and scheduler is None and not os.environ.get(SCHEDULER_ENV) and default_workers() > 1 \
            and missing_modules("dask"):
        print(f"clreflect: note: {purpose} runs in this process; pip install 'clreflect[dask]' to use "
              f"every core", file=sys.stderr)
        workers = 1
    return Engine(workers, scheduler, device=args.device,
                  settings="tuned" if getattr(args, "tuned", False) else getattr(args, "settings", None))


def _add_engine_flags(p) -> None:
    p.add_argument("--workers", type=int, help="Dask workers of an embedded LocalCluster; 1: this process "
                                               "(default: $CLREFLECT_SCHEDULER, else one per 4 cores, at most 8; "
                                               "below 8 cores this process)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://host:8786) whose workers "
                                       "do the work (default: $CLREFLECT_SCHEDULER)")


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
    # Frames of one camera-only animation share their cube faces (images identical).
    args.settings = RenderSettings(reuse_cube_maps=True)
    with _engine(args, "animate") as engine:
        fingerprint = {"scene_sha256": hashlib.sha256(scene_path.read_bytes()).hexdigest()}
        result = write_animation(scene, args.output, engine=engine, fingerprint=fingerprint,
                                 progress=not args.no_progress, output=output)
        where = engine.describe()
    print(f"{scene_path.name}: {result['rendered']} frames rendered ({where}), {result['skipped']} already in "
          f"{result['folder']}")
    if result["video"] is not None:
        print(f"wrote {result['video']}")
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
    scene, _ = load_named_scene(args.scene)
    camera = dataclasses.replace(scene.camera, width=args.width, height=args.height)
    scene = orbit_of(dataclasses.replace(scene, camera=camera), args.frames)
    rows = measure(scene, counts, rounds=args.rounds, device=args.device)
    print(format_rows(rows, scene, cpu_description()))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="clreflect", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("render", help="render a scene file to .png (8-bit sRGB) or .npy (linear float32)")
    p.add_argument("scene", nargs="?", help="scene .toml file (default: the built-in default scene)")
    p.add_argument("-o", "--output", default="clreflect.png", help="output .png or .npy (default: %(default)s)")
    p.add_argument("--device", help="OpenCL device name substring (default: CLREFLECT_DEVICE, else PoCL CPU)")
    p.add_argument("--tuned", action="store_true", help="use the settings `clreflect tune` stored for this device")
    p.set_defaults(run=_render)
    p = sub.add_parser("animate", help="render a scene file's [animation] to numbered frames, an .mp4 or a .gif "
                                       "(resumable: a re-run renders only missing frames)")
    p.add_argument("scene", help="scene .toml file with an [animation] table")
    p.add_argument("-o", "--output", required=True, help="a folder of numbered frames, or OUT.mp4 / OUT.gif "
                                                         "(frames kept in OUT.mp4.frames/)")
    p.add_argument("--format", default="png", help="frame format in a folder: png or npy (default: %(default)s)")
    p.add_argument("--device", help="OpenCL device name substring (default: CLREFLECT_DEVICE, else PoCL CPU)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    _add_engine_flags(p)
    p.set_defaults(run=_animate)
    p = sub.add_parser("figure", help="reproduce a figure of paper 1 (6: flat mirror, uncorrected vs "
                                      "corrected; 7: increasing reflection intensity)")
    p.add_argument("number", choices=("6", "7"))
    p.add_argument("-o", "--output", help="output .png (default: figureN.png)")
    p.set_defaults(run=_figure)
    p = sub.add_parser("devices", help="list OpenCL devices")
    p.set_defaults(run=_devices)
    p = sub.add_parser("bench", help="per-stage device times, throughput, roofline and the llvmpipe peer "
                                     "on one scene; 'bench sweep' maps speed against accuracy")
    p.add_argument("--scene", default="standard",
                   help="standard | heavy | default | mirror_sphere | flat_mirror | mirror_cube | FILE.toml "
                        "(default: %(default)s)")
    p.add_argument("--device", help="OpenCL device name substring (default: CLREFLECT_DEVICE, else PoCL CPU)")
    p.add_argument("--json", help="also write the report as JSON to this file")
    p.add_argument("--min-time", type=float, default=0.2, help="timed seconds per renderer (default: %(default)s)")
    p.add_argument("--no-roofline", action="store_true", help="skip measuring the device ceilings")
    p.add_argument("--tuned", action="store_true", help="use the settings `clreflect tune` stored for this device")
    p.add_argument("--peer", choices=("auto", "on", "off"), default="auto",
                   help="the llvmpipe OpenGL peer: auto runs it when a GL context can be made (default: %(default)s)")
    p.set_defaults(run=_bench)
    bench_sub = p.add_subparsers(dest="bench_command")
    q = bench_sub.add_parser("sweep", help="method x cube size x resolution x tessellation: error vs time "
                                           "chart (PNG) and table (CSV, JSON)")
    q.add_argument("scenes", nargs="*", help="scene names or .toml files (default: the three mirror "
                                             "scenes and standard)")
    q.add_argument("--out-dir", default=".", help="folder for sweep.png, sweep.csv, sweep.json (default: %(default)s)")
    q.add_argument("--max-error", type=float, default=0.04, help="auto quality's mirror MAE budget (default: %(default)s)")
    q.add_argument("--min-time", type=float, default=0.2, help="timed seconds per set-up (default: %(default)s)")
    q.add_argument("--device", help="OpenCL device name substring")
    _add_engine_flags(q)
    q.set_defaults(run=_bench_sweep)
    q = bench_sub.add_parser("stability", help="error against the truth as each method is swept into its "
                                               "failure region: chart (PNG) and table (CSV, JSON)")
    q.add_argument("-o", "--output", default="stability.png", help="chart .png (default: %(default)s)")
    q.add_argument("--table", default="stability.csv", help="table .csv or .json (default: %(default)s)")
    q.add_argument("--width", type=int, default=160, help="reflection sweeps' image width (default: %(default)s)")
    q.add_argument("--height", type=int, default=120, help="reflection sweeps' image height (default: %(default)s)")
    q.add_argument("--device", help="OpenCL device name substring")
    _add_engine_flags(q)
    q.set_defaults(run=_bench_stability)
    q = bench_sub.add_parser("scaling", help="animation frames per second for 1, 2, ... Dask workers on "
                                             "this machine (each worker given cores / N PoCL threads)")
    q.add_argument("--scene", default="default", help="built-in scene name or .toml (default: %(default)s)")
    q.add_argument("--frames", type=int, default=24, help="orbit frames per round (default: %(default)s)")
    q.add_argument("--width", type=int, default=320, help="frame width (default: %(default)s)")
    q.add_argument("--height", type=int, default=240, help="frame height (default: %(default)s)")
    q.add_argument("--workers-list", default="1,2", help="worker counts to measure (default: %(default)s)")
    q.add_argument("--rounds", type=int, default=3, help="timed rounds per count, median kept (default: %(default)s)")
    q.add_argument("--device", help="OpenCL device name substring")
    q.set_defaults(run=_bench_scaling)
    p = sub.add_parser("tune", help="measure knob settings on this device, store the fastest, and pick the "
                                    "fastest that fits an FPGA budget (estimated resources)")
    p.add_argument("--scene", help="built-in scene name or scene .toml file (default: the default scene)")
    p.add_argument("--budget", help="FPGA limits, e.g. dsp=1500,bram_kib=4096,bandwidth_gbs=19.2[,fps=60]")
    p.add_argument("--grid", help="knob values to try, e.g. tile_log2=3/4,wg_shade=16/64 (default: a small grid)")
    p.add_argument("--frames", type=int, default=5, help="measured frames per setting (default: %(default)s)")
    p.add_argument("--device", help="OpenCL device name substring (default: CLREFLECT_DEVICE, else PoCL CPU)")
    _add_engine_flags(p)
    p.set_defaults(run=_tune)
    p = sub.add_parser("export-kernels", help="write the kernels, a config header and a README for offline compilers")
    p.add_argument("dir", help="output folder (created if needed)")
    p.add_argument("--settings", default="", help="knob values, e.g. tile_log2=3,wg_raster=4 (default: defaults)")
    p.set_defaults(run=_export_kernels)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except SceneError as exc:
        print(f"clreflect: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # device and build errors carry their own explanation
        print(f"clreflect: error: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
