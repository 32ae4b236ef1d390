"""The README's performance table: one row per scene for this machine's CPU class.

Usage: .venv/bin/python bench/bench_table.py [SCENE ...] [--min-time S] [--device NAME] [--busy]
(default scenes: standard heavy; --min-time 4). Runs `clreflect bench` with both llvmpipe peer
modes on each scene (frames alternating in one process) and prints Markdown rows: CPU class
(the device profile's ISA and vector width), device string, date, clreflect's frame (wall ms,
median), both peers' frames, the ratio against the faster peer, and its image agreement.
Also writes bench_table_<scene>.json (the full reports).

--busy: each scene is measured twice, back to back, first as above and then with one more
process spinning on the CPU beside the frames (`while True: pass`, started before the second
run's warm-up and stopped after it; its row's scene reads "+ 1 busy"). A line per scene then
gives each renderer's busy / quiet frame time, so that one sees whether clreflect's ratio
degrades more than the peers' when a core is taken away (bench_table_<scene>_busy.json).
"""

import argparse
import json
import multiprocessing

from clreflect.bench import run_bench

HEADER = (
    "| CPU class | device | date (UTC) | scene | clreflect ms | peer atlas ms | peer native ms | "
    "ratio (vs faster) | PSNR vs faster |\n|---|---|---|---|---|---|---|---|---|"
)


def row(report: dict, note: str = "") -> str:
    prof, peer = report["profile"], report["peer"]
    modes = peer["modes"]
    cpu = f"{prof['isa'] or 'device'} x{prof['native_float_width']}, {prof['compute_units']} CU"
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


def measure(scene: str, args, busy: bool) -> dict:
    """One bench run of `scene` with both peers; with `busy`, one spinning process beside it."""
    spinner = multiprocessing.get_context("spawn").Process(target=spin, daemon=True) if busy else None
    if spinner:
        spinner.start()
    try:
        report = run_bench(scene, device=args.device, min_time=args.min_time, peer=True)
    finally:
        if spinner:
            spinner.terminate()
            spinner.join()
    suffix = "_busy" if busy else ""
    with open(f"bench_table_{scene.replace('/', '_')}{suffix}.json", "w") as f:
        json.dump(report, f, indent=1)
    return report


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
    args = parser.parse_args()
    rows, notes = [], []
    for scene in args.scenes:
        report = measure(scene, args, busy=False)
        rows.append(row(report))
        print(rows[-1], flush=True)
        if args.busy:
            busy = measure(scene, args, busy=True)
            rows.append(row(busy, " + 1 busy"))
            notes.append(slowdowns(report, busy))
            print(rows[-1], flush=True)
            print(notes[-1], flush=True)
    print()
    print(HEADER)
    print("\n".join(rows))
    if notes:
        print()
        print("\n".join(notes))


if __name__ == "__main__":
    main()
