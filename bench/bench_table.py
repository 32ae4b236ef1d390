"""The README's performance table: one row per scene for this machine's CPU class.

Usage: .venv/bin/python bench/bench_table.py [SCENE ...] [--min-time S] [--device NAME] [--busy]
[--cpu-class CLASS] (default scenes: standard heavy; --min-time 4). Runs `clreflect bench` with
both llvmpipe peer modes on each scene (frames alternating in one process) and prints Markdown
rows: CPU class (the device profile's ISA and vector width), device string, date, clreflect's
frame (wall ms, median), both peers' frames, the ratio against the faster peer, and its image
agreement. Also writes bench_table_<scene>.json (the full reports).

--cpu-class CLASS (default: CLREFLECT_CPU_CLASS, else the CPU's own): clreflect renders with
the knobs and target macros fitted to a narrower CPU class than this CPU's, as a stand-in for
such a CPU (sse on an AVX2 CPU; host/fitted.py, `narrowed_profile`); its rows' CPU class says
so ("sse x4 stand-in (avx2 CPU), ..."). The kernels are still compiled for this CPU.

--busy: one more process spins on the CPU (`while True: pass`) during every second timed round
(it is stopped and continued with SIGSTOP / SIGCONT between rounds, so that the machine's other
load drifts alike for both halves); each scene then gives two rows, the quiet rounds' and the
busy rounds' (its scene reads "+ 1 busy"), and a line with each renderer's busy / quiet frame
time, so that one sees whether clreflect's ratio degrades more than the peers' when a core is
taken away. No roofline is sampled in this mode (its copies would run busy and quiet too).
"""

import argparse
import json
import multiprocessing
import os
import signal
import statistics

from clreflect.bench import run_bench
from clreflect.distributed import available_cores
from clreflect.host.device import Device

HEADER = (
    "| CPU class | device | date (UTC) | scene | clreflect ms | peer atlas ms | peer native ms | "
    "ratio (vs faster) | PSNR vs faster |\n|---|---|---|---|---|---|---|---|---|"
)


def row(report: dict, note: str = "") -> str:
    prof, peer = report["profile"], report["peer"]
    modes = peer["modes"]
    # PoCL's CPU device reports its thread count as compute units (two per core, host/device.py).
    width, units = prof["native_float_width"], prof["compute_units"]
    stand_in = f" stand-in ({prof['stand_in_on']} CPU)" if prof.get("stand_in_on") else ""
    cpu = f"{prof['isa'] or 'device'} x{width}{stand_in}, {available_cores()} cores, {units} CU"
    return (
        f"| {cpu} | {report['device']['device']} ({report['device']['platform_version'].split('  ')[0]}) | "
        f"{report['date'][:16].replace('T', ' ')} | `{report['scene']['name']}`{note} | "
        f"{report['wall_ms']['median']:.1f} | {modes['atlas']['wall_ms']['median']:.1f} | "
        f"{modes['native']['wall_ms']['median']:.1f} | {peer['ratio']:.2f} ({peer['mode']}) | "
        f"{peer['psnr_db']:.1f} dB |"
    )


def spin() -> None:
    """The busy process: one core's worth of pure CPU work, until terminated."""
    while True:
        pass


def out_name(scene: str, args, suffix: str = "") -> str:
    """bench_table_<scene>[_<stand-in class>][_busy].json"""
    as_class = f"_{args.cpu_class}" if args.cpu_class else ""
    return f"bench_table_{scene.replace('/', '_')}{as_class}{suffix}.json"


def measure(scene: str, args) -> dict:
    """One bench run of `scene` with both peers (bench_table_<scene>.json)."""
    report = run_bench(scene, device=args.opened, min_time=args.min_time, peer=True)
    with open(out_name(scene, args), "w") as f:
        json.dump(report, f, indent=1)
    return report


def split_rounds(report: dict, busy: bool) -> dict:
    """The report restricted to its quiet (even) or busy (odd) timed rounds: medians and
    ratios recomputed from each renderer's per-round wall times."""

    def half(wall: dict) -> dict:
        kept = wall["all"][int(busy) :: 2]
        return {"median": statistics.median(kept), "min": min(kept), "max": max(kept), "all": kept}

    modes = {mode: {**m, "wall_ms": half(m["wall_ms"])} for mode, m in report["peer"]["modes"].items()}
    faster = min(modes, key=lambda mode: modes[mode]["wall_ms"]["median"])
    out = {**report, "wall_ms": half(report["wall_ms"])}
    ratio = out["wall_ms"]["median"] / modes[faster]["wall_ms"]["median"]
    out["peer"] = {**modes[faster], "mode": faster, "ratio": ratio, "modes": modes}
    return out


def measure_busy(scene: str, args) -> tuple:
    """One bench run of `scene` whose odd timed rounds run beside a spinning process: the
    (quiet, busy) halves (bench_table_<scene>_busy.json holds the whole run)."""
    spinner = multiprocessing.get_context("spawn").Process(target=spin, daemon=True)
    spinner.start()
    os.kill(spinner.pid, signal.SIGSTOP)
    running = [False]

    def toggle():
        os.kill(spinner.pid, signal.SIGSTOP if running[0] else signal.SIGCONT)
        running[0] = not running[0]

    try:
        report = run_bench(
            scene,
            device=args.opened,
            min_time=2 * args.min_time,
            min_frames=6,
            peer=True,
            roofline=False,
            each_round=(toggle,),
        )
    finally:
        os.kill(spinner.pid, signal.SIGCONT)
        spinner.terminate()
        spinner.join()
    with open(out_name(scene, args, "_busy"), "w") as f:
        json.dump(report, f, indent=1)
    return split_rounds(report, busy=False), split_rounds(report, busy=True)


def slowdowns(quiet: dict, busy: dict) -> str:
    """Each renderer's busy / quiet median frame time, and the ratio in both runs."""
    parts = [f"clreflect x{busy['wall_ms']['median'] / quiet['wall_ms']['median']:.2f}"]
    for mode, m in quiet["peer"]["modes"].items():
        parts.append(f"{mode} x{busy['peer']['modes'][mode]['wall_ms']['median'] / m['wall_ms']['median']:.2f}")
    return (
        f"`{quiet['scene']['name']}` with one busy process, busy / quiet: {', '.join(parts)}; "
        f"ratio {quiet['peer']['ratio']:.2f} -> {busy['peer']['ratio']:.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", default=["standard", "heavy"])
    parser.add_argument("--min-time", type=float, default=4.0)
    parser.add_argument("--device")
    parser.add_argument("--busy", action="store_true", help="also measure each scene beside one busy process")
    parser.add_argument(
        "--cpu-class", help="fit the knobs to this narrower CPU class as a stand-in (sse, avx, avx2; see above)"
    )
    args = parser.parse_args()
    # One device for every scene: its programs build once; a bad class is refused before any frame.
    args.opened = Device(args.device, cpu_class=args.cpu_class)
    rows, notes = [], []
    for scene in args.scenes:
        if args.busy:
            quiet, busy = measure_busy(scene, args)
            rows += [row(quiet), row(busy, " + 1 busy")]
            notes.append(slowdowns(quiet, busy))
            print("\n".join(rows[-2:] + notes[-1:]), flush=True)
        else:
            rows.append(row(measure(scene, args)))
            print(rows[-1], flush=True)
    print()
    print(HEADER)
    print("\n".join(rows))
    if notes:
        print()
        print("\n".join(notes))


if __name__ == "__main__":
    main()
