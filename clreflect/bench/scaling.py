"""`clreflect bench scaling`: animation frames per second for 1, 2, ... workers on this machine.

Each worker count renders the same frames of an orbit around a scene: 1 worker in this
process with PoCL's default threads, N workers as an embedded Dask LocalCluster whose
workers each give PoCL cores / N threads. Every worker builds its Renderer and renders a
frame before the clock starts (compiling is not scaling); then the frames are rendered as
`clreflect.animate` renders them (runs of frames as tasks, the images sent back) `rounds`
times per count, the counts in turn, and the median wall time is kept.
"""

from __future__ import annotations

import dataclasses
import math
import platform
import statistics
import time

from ..animate import _frames_unordered
from ..distributed import Engine, available_cores, worker_renderer
from ..scene.animation import Animation, Orbit, scene_at


def orbit_of(scene, frames: int):
    """`scene` with its own animation, or else an orbit of `frames` frames around its camera's
    target at the camera's distance and height."""
    if scene.animation is not None:
        return scene
    cam = scene.camera
    dx, dy, dz = (p - t for p, t in zip(cam.position, cam.target, strict=True))
    orbit = Orbit(
        target=cam.target, radius=math.hypot(dx, dz) or 1.0, height=dy, start_angle=math.degrees(math.atan2(dx, dz))
    )
    return dataclasses.replace(scene, animation=Animation(frames=frames, camera=orbit))


def cpu_description() -> dict:
    """The CPU model and its widest vector ISA (what PoCL compiles kernels for)."""
    model, flags = platform.processor() or "unknown", set()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name":
                    model = value.strip()
                elif key.strip() == "flags":
                    flags = set(value.split())
                    break
    except OSError:
        pass
    isa = next(
        (name for name, flag in (("AVX-512", "avx512f"), ("AVX2", "avx2"), ("AVX", "avx")) if flag in flags), "unknown"
    )
    return {"model": model, "isa": isa, "cores": available_cores()}


def _warm(device, settings, scene):
    """Builds this worker's Renderer and renders one frame (run on every worker)."""
    worker_renderer(device, settings).render(scene_at(scene, scene.animation, 0))


def measure(scene, worker_counts=(1, 2), *, rounds: int = 3, device=None, settings=None) -> list:
    """Rows {workers, pocl_threads, frames, seconds, fps} per worker count: the median of
    `rounds`, the counts' runs taken in turn within each round so that a change in the
    machine's load affects every count alike."""
    from contextlib import ExitStack

    frames = list(range(scene.animation.frames))
    with ExitStack() as stack:
        engines = [stack.enter_context(Engine(count, device=device, settings=settings)) for count in worker_counts]
        for engine in engines:
            if engine.is_local:
                _warm(device, settings, scene)
            else:
                engine.client.run(_warm, device, settings, scene)
        times = [[] for _ in engines]
        for _ in range(rounds):
            for engine, runs in zip(engines, times, strict=True):
                start = time.perf_counter()
                for _ in _frames_unordered(scene, frames, engine):
                    pass
                runs.append(time.perf_counter() - start)
        rows = []
        for count, engine, runs in zip(worker_counts, engines, times, strict=True):
            seconds = statistics.median(runs)
            rows.append(
                {
                    "workers": count,
                    "pocl_threads": engine.pocl_threads or available_cores(),
                    "frames": len(frames),
                    "seconds": seconds,
                    "fps": len(frames) / seconds,
                }
            )
    return rows


def format_rows(rows: list, scene, cpu: dict) -> str:
    cam = scene.camera
    lines = [
        f"{scene.name}: {scene.animation.frames} frames of {cam.width}x{cam.height}, "
        f"{scene.num_tris} triangles on {cpu['model']} ({cpu['isa']}, {cpu['cores']} cores)",
        f"{'workers':>7} {'PoCL threads each':>17} {'s':>7} {'frames/s':>8} {'speed-up':>8}",
    ]
    base = rows[0]["fps"] if rows else 1.0
    for r in rows:
        lines.append(
            f"{r['workers']:>7} {r['pocl_threads']:>17} {r['seconds']:>7.2f} {r['fps']:>8.2f} {r['fps'] / base:>7.2f}x"
        )
    return "\n".join(lines)
