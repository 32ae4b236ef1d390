"""Issue 20's cost targets, side by side in one process: each method's frames alternating.

    python bench/bench_hybrid.py [FRAMES] [--heavy] [--old KERNELS_DIR]

The mirror ball (`mirror_sphere`, 640 x 480, cube 256) rendered with `depth`, `hybrid` and
`traced` (the BVH rebuilt every frame), one Renderer per method on one device, the methods'
frames alternating (the order reversed every round); with --heavy also `heavy` (1920 x 1080,
cube 512) with `depth` and `hybrid`. Device time per frame is the sum of the stage times, wall
time the render call (read-back included). Prints per method the median device and wall time,
the median per-stage times, the shade launches' shortest and longest (the cube faces and the
main view), and the medians of the per-round ratios hybrid / traced and hybrid / depth, of
device and of wall time. With --old, the same methods rendered from a second kernels folder
too (e.g. main's kernels copied to a temp folder), alternating with the rest.
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import time
from pathlib import Path

from clreflect.bench.scenes import load_bench_scene
from clreflect.host import program
from clreflect.host.device import Device
from clreflect.render import Renderer
from clreflect.scenes.mirror import mirror_sphere, with_reflection


def _renderer(device, folder):
    """A Renderer whose programs come from kernels `folder` (None: this tree's)."""
    if folder is None:
        return Renderer(device=device)
    saved_dir, saved_opts = program.kernels_dir, program.device_options
    try:
        program.kernels_dir = lambda: Path(folder)
        # A distinct option string, so that PoCL's cache keeps the two trees' builds apart.
        program.device_options = lambda d: saved_opts(d) + (f"-DCLR_AB_TREE={abs(hash(folder)) % 997}",)
        renderer = Renderer(device=device)
        renderer.pipeline.tracing_stages()  # built while the folder is in place
        return renderer
    finally:
        program.kernels_dir, program.device_options = saved_dir, saved_opts


def main():
    args = sys.argv[1:]
    frames = int(args[0]) if args and args[0].isdigit() else 11
    old = args[args.index("--old") + 1] if "--old" in args else None
    device = Device()
    scenes = {m: mirror_sphere(256, m, width=640, height=480) for m in ("depth", "hybrid", "traced")}
    if "--heavy" in args:
        heavy = load_bench_scene("heavy")[2]
        for m in ("depth", "hybrid"):
            scenes[f"heavy_{m}"] = dataclasses.replace(with_reflection(heavy, method=m), name=f"heavy_{m}")
    trees = {"": None} if old is None else {"": None, "old_": old}
    variants = {}
    for prefix, folder in trees.items():
        for name, scene in scenes.items():
            variants[prefix + name] = (_renderer(device, folder), scene)
    for renderer, scene in variants.values():
        for _ in range(2):
            renderer.render(scene)
    device_ms = {n: [] for n in variants}
    wall_ms = {n: [] for n in variants}
    stages = {n: {} for n in variants}
    shade_launches = {n: [] for n in variants}
    names = list(variants)
    for k in range(frames):
        for n in names if k % 2 == 0 else names[::-1]:
            renderer, scene = variants[n]
            start = time.perf_counter()
            st = renderer.render(scene).stage_times
            wall_ms[n].append(1e3 * (time.perf_counter() - start))
            device_ms[n].append(sum(r["total_ms"] for r in st.values()))
            for stage, row in st.items():
                stages[n].setdefault(stage, []).append(row["total_ms"])
            shade_launches[n].append((st["shade"]["min_ms"], st["shade"]["max_ms"]))
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    print(f"{frames} frames per variant, alternating; load {' '.join(load)}")
    for n in names:
        med = {s: statistics.median(v) for s, v in stages[n].items()}
        faces = statistics.median(a for a, _ in shade_launches[n])
        main_view = statistics.median(b for _, b in shade_launches[n])
        top = ", ".join(f"{s} {v:.2f}" for s, v in sorted(med.items(), key=lambda kv: -kv[1]) if v >= 0.05)
        print(
            f"{n:<18} device {statistics.median(device_ms[n]):8.2f} ms, wall {statistics.median(wall_ms[n]):8.2f} ms "
            f"(shade launches {faces:.2f} / {main_view:.2f}; {top})"
        )
    for prefix in trees:
        for a, b in (("hybrid", "traced"), ("hybrid", "depth"), ("heavy_hybrid", "heavy_depth")):
            if prefix + a in device_ms and prefix + b in device_ms:
                for kind, ms in (("device", device_ms), ("wall", wall_ms)):
                    ratios = [x / y for x, y in zip(ms[prefix + a], ms[prefix + b])]
                    print(
                        f"{prefix + a} / {prefix + b} ({kind}): median of per-round ratios "
                        f"{statistics.median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f})"
                    )


if __name__ == "__main__":
    main()
