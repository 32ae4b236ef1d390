"""A camera orbit over a static scene, with and without `reuse_cube_maps`, side by side.

Usage: .venv/bin/python bench/bench_orbit.py [SCENE] [FRAMES] (default: standard, 30)
Each frame moves the camera 0.02 rad around the vertical axis through the origin (a new Scene
by dataclasses.replace, so nothing but the view table is uploaded) and renders it with two
Renderers in turn: one re-rendering the cube faces every frame, one reusing them. Prints the
device, then per renderer the median wall and summed-stage (device) milliseconds per frame and
how many frames reused the cube maps.
"""

import dataclasses
import math
import statistics
import sys
import time

from clreflect import Renderer, RenderSettings
from clreflect.bench.scenes import load_bench_scene


def orbit(scene, k: int):
    cam = scene.camera
    a = 0.02 * k
    x, y, z = cam.position
    position = (x * math.cos(a) + z * math.sin(a), y, -x * math.sin(a) + z * math.cos(a))
    return dataclasses.replace(scene, camera=dataclasses.replace(cam, position=position))


def main(argv) -> None:
    name = argv[0] if argv else "standard"
    frames = int(argv[1]) if len(argv) > 1 else 30
    _, _, scene = load_bench_scene(name)
    renderers = {"every frame": Renderer(), "reused": Renderer(settings=RenderSettings(reuse_cube_maps=True))}
    d = renderers["reused"].pipeline.device.describe()
    print(f"device: {d['device']} | {d['platform_version']} | {d['compute_units']} compute units")
    for renderer in renderers.values():
        for k in range(3):
            renderer.render(orbit(scene, k))
    wall = {key: [] for key in renderers}
    device = {key: [] for key in renderers}
    reused = dict.fromkeys(renderers, 0)
    for k in range(3, 3 + frames):
        moved = orbit(scene, k)
        for key, renderer in renderers.items():
            start = time.perf_counter()
            image = renderer.render(moved)
            wall[key].append(1e3 * (time.perf_counter() - start))
            device[key].append(sum(row["total_ms"] for row in image.stage_times.values()))
            reused[key] += image.stats["cube_maps_reused"]
    print(f"scene: {name}, {frames} frames of an orbiting camera")
    for key in renderers:
        print(
            f"cube faces {key:>11}: wall {statistics.median(wall[key]):6.1f} ms, "
            f"device {statistics.median(device[key]):6.1f} ms, {reused[key]} frames reused them"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
