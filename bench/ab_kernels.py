"""Side-by-side A/B of two kernel trees (or settings) in one process, frames alternating.

    python bench/ab_kernels.py SCENE FRAMES NAME=[dir:PATH,][opts:old|none,][class:CLASS,][KNOB:VALUE,...] ...

Each variant is a kernels folder (default: this tree's), device options ('old' = what the
tree before the device profile passed on PoCL's CPU device: -DCLR_PREFETCH_AHEAD=8; 'fitted'
= host/fitted.target_options), a CPU class to stand in for ('class:sse': the knobs and target
options fitted to host/fitted.narrowed_profile of the device's profile, as CLREFLECT_CPU_CLASS
gives them) and knob overrides. Prints per-variant medians of the device
frame, of shade and of output, of every stage, and the largest image difference against the first variant.
"""

import dataclasses
import statistics
import sys

import numpy as np

from clreflect.bench.scenes import load_bench_scene
from clreflect.host import fitted, program
from clreflect.host.device import Device
from clreflect.host.pipeline import Pipeline


def variant(device, spec):
    name, _, rest = spec.partition("=")
    folder, opts, knobs, profile = None, "fitted", {}, device.profile
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition(":")
        if key == "dir":
            folder = value
        elif key == "opts":
            opts = value
        elif key == "class":
            profile = fitted.narrowed_profile(device.profile, value)
        else:
            knobs[key] = int(value)
    settings = dataclasses.replace(fitted.fitted_settings(profile), **knobs)
    options = {
        "old": ("-DCLR_PREFETCH_AHEAD=8", f"-DCLR_AB_TREE={abs(hash(folder)) % 997}"),
        "fitted": fitted.target_options(profile) + (f"-DCLR_AB_TREE={abs(hash(folder)) % 997}",),
        "none": (f"-DCLR_AB_TREE={abs(hash(folder)) % 997}",),
    }[opts]
    saved = program.kernels_dir, program.device_options
    try:
        if folder:
            from pathlib import Path

            program.kernels_dir = lambda: Path(folder)
        program.device_options = lambda d: options
        pipe = Pipeline(device, settings)
    finally:
        program.kernels_dir, program.device_options = saved
    return name, pipe


def main():
    scene_name, frames = sys.argv[1], int(sys.argv[2])
    device = Device()
    _, _, scene = load_bench_scene(scene_name)
    variants = [variant(device, s) for s in sys.argv[3:]]
    times = {n: [] for n, _ in variants}
    shade = {n: [] for n, _ in variants}
    output = {n: [] for n, _ in variants}
    stages = {n: {} for n, _ in variants}
    images = {}
    for n, p in variants:
        for _ in range(3):
            f = p.render(scene)
        images[n] = f.rgb.copy()
    for k in range(frames):
        order = variants if k % 2 == 0 else variants[::-1]
        for n, p in order:
            f = p.render(scene)
            st = f.stage_times
            times[n].append(sum(r["total_ms"] for r in st.values()))
            shade[n].append(st["shade"]["total_ms"])
            output[n].append(st["output"]["total_ms"])
            for stage, row in st.items():
                stages[n].setdefault(stage, []).append(row["total_ms"])
    ref = variants[0][0]
    for n, _ in variants:
        diff = float(np.abs(images[n] - images[ref]).max())
        print(
            f"{n:>12}: device {statistics.median(times[n]):7.2f} ms  shade {statistics.median(shade[n]):7.2f} ms  "
            f"(min {min(shade[n]):.2f})  output {statistics.median(output[n]):6.2f} ms  max |rgb - {ref}| {diff:.3g}"
        )
        print(" " * 14 + "  ".join(f"{stage} {statistics.median(v):.2f}" for stage, v in stages[n].items()))


if __name__ == "__main__":
    main()
