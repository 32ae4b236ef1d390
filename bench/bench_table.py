"""The README's performance table: one row per scene for this machine's CPU class.

Usage: .venv/bin/python bench/bench_table.py [SCENE ...] [--min-time S] [--device NAME]
(default scenes: standard heavy; --min-time 4). Runs `clreflect bench` with both llvmpipe peer
modes on each scene (frames alternating in one process) and prints Markdown rows: CPU class
(the device profile's ISA and vector width), device string, date, clreflect's frame (wall ms,
median), both peers' frames, the ratio against the faster peer, and its image agreement.
Also writes bench_table_<scene>.json (the full reports).
"""

import argparse
import json

from clreflect.bench import run_bench

HEADER = (
    "| CPU class | device | date (UTC) | scene | clreflect ms | peer atlas ms | peer native ms | "
    "ratio (vs faster) | PSNR vs faster |\n|---|---|---|---|---|---|---|---|---|"
)


def row(report: dict) -> str:
    prof, peer = report["profile"], report["peer"]
    modes = peer["modes"]
    cpu = f"{prof['isa'] or 'device'} x{prof['native_float_width']}, {prof['compute_units']} CU"
    return (
        f"| {cpu} | {report['device']['device']} ({report['device']['platform_version'].split('  ')[0]}) | "
        f"{report['date'][:16].replace('T', ' ')} | `{report['scene']['name']}` | "
        f"{report['wall_ms']['median']:.1f} | {modes['atlas']['wall_ms']['median']:.1f} | "
        f"{modes['native']['wall_ms']['median']:.1f} | {peer['ratio']:.2f} ({peer['mode']}) | "
        f"{peer['psnr_db']:.1f} dB |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", default=["standard", "heavy"])
    parser.add_argument("--min-time", type=float, default=4.0)
    parser.add_argument("--device")
    args = parser.parse_args()
    rows = []
    for scene in args.scenes:
        report = run_bench(scene, device=args.device, min_time=args.min_time, peer=True)
        with open(f"bench_table_{scene.replace('/', '_')}.json", "w") as f:
            json.dump(report, f, indent=1)
        rows.append(row(report))
        print(rows[-1], flush=True)
    print()
    print(HEADER)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
