"""`clreflect bench`: per-stage device times, throughput and roofline fractions of one scene.

Setup (programs, buffers, three warm-up frames) is separate from the timed body; the body
renders frames until they add up to at least `min_time` seconds and reports medians:
per-stage device time from the profiling events, end-to-end wall time per frame (render
plus read-back) separately. With the llvmpipe peer, frames alternate between the two
renderers in the same loop, so both see the same machine state.

The report is a plain dict with a stable schema (`SCHEMA_VERSION`, documented in
`REPORT_FIELDS`), written by `--json`; `format_report` prints it as tables.
"""

from __future__ import annotations

import dataclasses
import datetime
import os
import platform
import statistics
import time
from importlib import metadata

import numpy as np

from ..scene.model import SceneError, check_float, check_int
from . import counts
from .scenes import load_bench_scene

SCHEMA_VERSION = 3

# The report's top-level fields, the schema `--json` writes (version SCHEMA_VERSION).
REPORT_FIELDS = {
    "schema_version": "int, bumped when a field changes meaning or goes away",
    "date": "ISO 8601 UTC time of the run",
    "clreflect_version": "package version",
    "host": "python, machine, processor, cpu_count",
    "device": "platform, platform_version, device, device_version, driver_version, compute_units, ...",
    "settings": "every RenderSettings field",
    "build_options": "the OpenCL compiler options of the render programs",
    "scene": "name, source, width, height, num_verts, num_tris, num_views, probes, lights, tiles, bins, "
    "pixels (all views)",
    "frames": "warmup, timed, min_time_s, settle (untimed frames, one after each ceiling round)",
    "wall_ms": "median, min, max end-to-end frame time (render + read-back), per timed frame in 'all'",
    "device_ms": "median over frames of the summed stage device times",
    "stages": "list in pipeline order of {name, launches, total_ms, mean_ms, min_ms, max_ms, share, unit, "
    "units, per_s, texel_lookups, texel_lookups_per_s, bytes, ops, gbs, gops, ops_per_byte, "
    "bound, fraction (median stage time against the median ceilings), fraction_best (the "
    "stage's fastest frame against the fastest ceiling round)}",
    "ceilings": "bandwidth_gbs, gflops: medians of rounds sampled between the timed frames (statistic, samples; "
    "best: the fastest round), ... (clreflect.host.ceilings.CeilingProbe), or null with --no-roofline",
    "stats": "the last frame's image.stats (retries, fallbacks, clipped_pieces, tile_entries)",
    "profile": "the device profile the default knobs were fitted to (clreflect.host.fitted.DeviceProfile), "
    "its 'cpu_class' ('avx2', or 'sse stand-in on avx2' under CLREFLECT_CPU_CLASS) and the knobs it implies "
    "('fitted_knobs'), whether or not the run used them",
    "peer": "the llvmpipe peer, judged by its faster mode: renderer, gl_version, mode, wall_ms, ratio "
    "(clreflect / peer), psnr_db; 'modes': the same per mode ('atlas', 'native'); or null",
}


def _version() -> str:
    try:
        return metadata.version("clreflect")
    except metadata.PackageNotFoundError:
        return "unknown"


def _timed_loop(frames, warmup: int, min_time: float, min_frames: int, each_round=()) -> list:
    """Runs each callable of `frames` `warmup` times, then all in turn until each has
    `min_frames` timings and each one's timings add up to `min_time` s; the wall seconds.
    The `each_round` callables run once per timed round, untimed (e.g. ceiling samples)."""
    for _ in range(warmup):
        for frame in frames:
            frame()
    times = [[] for _ in frames]
    while any(len(t) < min_frames or sum(t) < min_time for t in times):
        for frame, t in zip(frames, times):
            start = time.perf_counter()
            frame()
            t.append(time.perf_counter() - start)
        for side in each_round:
            side()
    return times


def _fraction(bound: str, work: dict, seconds: float, ceilings: dict) -> float:
    """Achieved GB/s (bandwidth bound) or Gops/s (compute bound) over that ceiling."""
    if bound == "bandwidth":
        return work["bytes"] / seconds * 1e-9 / ceilings["bandwidth_gbs"]
    return work["ops"] / seconds * 1e-9 / ceilings["gflops"]


def _stage_rows(per_frame: list, work: dict, ceilings) -> list:
    """Per-stage rows: median device times over frames, throughput, roofline fractions."""
    names = list(per_frame[0])
    frame_total = statistics.median(sum(r["total_ms"] for r in f.values()) for f in per_frame) or 1e-9
    rows = []
    for name in names:
        totals = [f[name]["total_ms"] for f in per_frame if name in f]
        total = statistics.median(totals)
        launches = per_frame[-1][name]["launches"]
        w = work.get(name, {"unit": "", "units": 0, "bytes": 0, "ops": 0})
        seconds = total * 1e-3
        row = {
            "name": name,
            "launches": launches,
            "total_ms": total,
            "mean_ms": total / launches,
            "min_ms": min(f[name]["min_ms"] for f in per_frame if name in f),
            "max_ms": max(f[name]["max_ms"] for f in per_frame if name in f),
            "share": total / frame_total,
            "unit": w["unit"],
            "units": w["units"],
            "per_s": w["units"] / seconds if seconds > 0 else None,
            "texel_lookups": w.get("texel_lookups"),
            "texel_lookups_per_s": w["texel_lookups"] / seconds if "texel_lookups" in w and seconds > 0 else None,
            "bytes": w["bytes"],
            "ops": w["ops"],
            "gbs": w["bytes"] / seconds * 1e-9 if seconds > 0 else None,
            "gops": w["ops"] / seconds * 1e-9 if seconds > 0 else None,
            "ops_per_byte": w["ops"] / w["bytes"] if w["bytes"] else None,
            "bound": None,
            "fraction": None,
            "fraction_best": None,
        }
        if ceilings and seconds > 0 and w["bytes"]:
            ridge = ceilings["gflops"] / ceilings["bandwidth_gbs"]
            row["bound"] = "bandwidth" if row["ops_per_byte"] < ridge else "compute"
            row["fraction"] = _fraction(row["bound"], w, seconds, ceilings)
            # The same bound with the other consistent pairing: the stage's fastest frame
            # against the fastest ceiling round.
            best = ceilings.get("best", ceilings)
            best = {"bandwidth_gbs": max(best["copy_kernel_gbs"], best["copy_buffer_gbs"]), "gflops": best["gflops"]}
            row["fraction_best"] = _fraction(row["bound"], w, min(totals) * 1e-3, best)
        rows.append(row)
    return rows


def run_bench(
    scene="standard",
    *,
    device=None,
    settings=None,
    min_time: float = 0.2,
    warmup: int = 3,
    min_frames: int = 3,
    roofline=True,
    peer: bool = False,
    each_round=(),
) -> dict:
    """Benchmarks one scene on one device; the report dict (schema in `REPORT_FIELDS`).

    Parameters
    ----------
    scene : a standard scene name (`scenes.BENCH_SCENES`), a .toml path, or a Scene.
    device : a Device, a device name substring, or None (the default device).
    settings : RenderSettings or None (not with reuse_cube_maps: the benchmark's scenes
        re-render every cube face each frame, and its work model counts them).
    min_time : the timed frames of each renderer add up to at least this many seconds.
    warmup : untimed frames first (program JIT, buffer planning, page faults).
    min_frames : at least this many timed frames each.
    roofline : True samples the device ceilings once per timed round, between the frames
        (their medians are compared with the stages' median times), each sample followed by
        an untimed frame, and reports each stage's fraction; a dict reuses ceilings already measured
        (`clreflect.host.ceilings.measure_ceilings`); False skips.
    peer : render the same scene with the llvmpipe peer (`clreflect.bench.peer`) alternating
        with clreflect; raises PeerUnavailable when no GL context can be made.
    each_round : callables run once after every timed round, untimed (bench/bench_table.py
        --busy starts or stops its busy process there, so that its rounds alternate).

    Returns
    -------
    dict, see `REPORT_FIELDS`.
    """
    from ..host.ceilings import CeilingProbe
    from ..host.fitted import fitted_knobs
    from ..host.program import build_options, device_options
    from ..render import Renderer

    check_float(min_time, "min_time", lo=0.0)
    check_int(warmup, "warmup", lo=0)
    check_int(min_frames, "min_frames", lo=1)
    if getattr(settings, "reuse_cube_maps", False):
        raise SceneError(
            "settings.reuse_cube_maps: the benchmark re-renders every cube face each frame; "
            "run it with reuse_cube_maps=False"
        )
    name, source, scene = load_bench_scene(scene)
    renderer = Renderer(device=device, settings=settings)
    pipeline = renderer.pipeline
    probe = CeilingProbe(pipeline.device) if roofline and not isinstance(roofline, dict) else None
    ceiling_samples = []

    gls = []
    if peer:
        from .peer import PEER_MODES, GLPeer

        for mode in PEER_MODES:
            gls.append(GLPeer(scene, ctx=gls[0].ctx if gls else None, mode=mode))
    stage_frames = []
    images = []

    def clreflect_frame():
        image = renderer.render(scene)
        stage_frames.append(image.stage_times)
        images[:] = [image]

    frames = [clreflect_frame] + [gl.render for gl in gls]
    settle = []

    def settle_frame():
        # A ceiling round copies 4 x copy_mib MiB, which leaves the caches and TLBs cold as
        # frames rendered back to back never find them (shade 4-10 % slower in the frame
        # after it): one untimed frame restores their steady state before the next round.
        renderer.render(scene)
        settle.append(1)

    side = [lambda: ceiling_samples.append(probe.sample()), settle_frame] if probe else []
    side += list(each_round)
    times = _timed_loop(frames, warmup, min_time, min_frames, side)
    if probe:
        ceilings = probe.summary(ceiling_samples)
    else:
        ceilings = roofline if isinstance(roofline, dict) else None
    timed = stage_frames[warmup:]
    image = images[0]
    work = counts.frame_counts(scene, pipeline, image.stats, pipeline.read_visibility())
    p, plan, cam = pipeline.packed, pipeline.plan, scene.camera
    wall = [t * 1e3 for t in times[0]]
    report = {
        "schema_version": SCHEMA_VERSION,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "clreflect_version": _version(),
        "host": {
            "python": platform.python_version(),
            "machine": platform.machine(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count() or 0,
        },
        "device": pipeline.device.describe(),
        "settings": dataclasses.asdict(pipeline.settings),
        "build_options": list(build_options(pipeline.settings) + device_options(pipeline.device)),
        "scene": {
            "name": name,
            "source": source,
            "width": cam.width,
            "height": cam.height,
            "num_verts": p.num_verts,
            "num_tris": p.num_tris,
            "num_views": len(p.views),
            "probes": [
                {"object": scene.objects[q.object_index].name, "method": q.method, "cube_size": q.cube_size}
                for q in p.probes
            ],
            "lights": len(scene.lights),
            "tiles": len(plan.tile_info),
            "bins": len(plan.bin_info),
            "pixels": plan.num_pixels,
        },
        "frames": {"warmup": warmup, "timed": len(wall), "min_time_s": min_time, "settle": len(settle)},
        "wall_ms": {"median": statistics.median(wall), "min": min(wall), "max": max(wall), "all": wall},
        "device_ms": {"median": statistics.median(sum(r["total_ms"] for r in f.values()) for f in timed)},
        "stages": _stage_rows(timed, work, ceilings),
        "ceilings": ceilings,
        "stats": dict(image.stats),
        "profile": {**pipeline.device.profile.describe(), "fitted_knobs": fitted_knobs(pipeline.device.profile)},
        "peer": None,
    }
    modes = {}
    for gl, peer_times in zip(gls, times[1:]):
        peer_wall = [t * 1e3 for t in peer_times]
        modes[gl.mode] = {
            **gl.describe(),
            "wall_ms": {
                "median": statistics.median(peer_wall),
                "min": min(peer_wall),
                "max": max(peer_wall),
                "all": peer_wall,
            },
            "ratio": report["wall_ms"]["median"] / statistics.median(peer_wall),
            "psnr_db": psnr(image.srgb, gl.last_srgb),
        }
    if modes:
        faster = min(modes.values(), key=lambda m: m["wall_ms"]["median"])
        report["peer"] = {**faster, "modes": modes}
    return report


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR in dB (peak 255) between two (H, W, 3) uint8 images; inf when identical."""
    if a.shape != b.shape:
        raise ValueError(f"psnr: image shapes differ, {a.shape} vs {b.shape}")
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0.0 else 10.0 * np.log10(255.0**2 / mse)


UNIT_LABELS = {
    "vertices": "vert/s",
    "triangles": "tri/s",
    "tiles": "tile/s",
    "pixels": "pix/s",
    "keys": "key/s",
    "rays": "ray/s",
}


def _si(value, unit: str) -> str:
    if value is None:
        return "-"
    for scale, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(value) >= scale:
            return f"{value / scale:.2f} {prefix}{unit}"
    return f"{value:.1f} {unit}"


def format_report(report: dict) -> str:
    """The report as readable text: header, per-stage table, roofline table, peer line."""
    d, sc = report["device"], report["scene"]
    probes = ", ".join(f"{q['object']}: {q['method']} {q['cube_size']}" for q in sc["probes"]) or "none"
    settle = ", each after an untimed one" if report["frames"]["settle"] else ""
    lines = [
        f"clreflect {report['clreflect_version']} bench, {report['date']}",
        f"device: {d['device']} | {d['platform']} {d['platform_version']} | driver {d['driver_version']} | "
        f"{d['compute_units']} compute units",
        f"scene: {sc['name']} ({sc['source']}), {sc['width']}x{sc['height']}, {sc['num_tris']} triangles, "
        f"{sc['num_verts']} vertices, {sc['num_views']} views, cube maps: {probes}",
        "settings: " + " ".join(f"{k}={v}" for k, v in report["settings"].items()),
        f"frames: {report['frames']['warmup']} warm-up, {report['frames']['timed']} timed "
        f"(>= {report['frames']['min_time_s']} s{settle}); wall {report['wall_ms']['median']:.2f} ms/frame median "
        f"(min {report['wall_ms']['min']:.2f}, max {report['wall_ms']['max']:.2f}); "
        f"device {report['device_ms']['median']:.2f} ms",
        "",
        f"{'stage':<7} {'launch':>6} {'total ms':>9} {'mean':>8} {'min':>8} {'max':>8} {'share':>6}  "
        f"{'throughput':>17}  {'texel lookups':>16}",
    ]
    for r in report["stages"]:
        lines.append(
            f"{r['name']:<7} {r['launches']:>6} {r['total_ms']:>9.3f} {r['mean_ms']:>8.3f} "
            f"{r['min_ms']:>8.3f} {r['max_ms']:>8.3f} {100 * r['share']:>5.1f}%  "
            f"{_si(r['per_s'], UNIT_LABELS[r['unit']]) if r['unit'] in UNIT_LABELS else '-':>17}  "
            f"{_si(r['texel_lookups_per_s'], 'tex/s'):>16}"
        )
    c = report["ceilings"]
    if c:
        best = c.get("best", c)
        lines += [
            "",
            f"roofline ({c.get('statistic', 'best')} of {c.get('samples', 1)} rounds between the frames; "
            f"best round {max(best['copy_kernel_gbs'], best['copy_buffer_gbs']):.1f} GB/s, "
            f"{best['gflops']:.1f} GFLOP/s): bandwidth {c['bandwidth_gbs']:.1f} GB/s "
            f"(copy kernel {c['copy_kernel_gbs']:.1f}, copy buffer {c['copy_buffer_gbs']:.1f}), "
            f"arithmetic {c['gflops']:.1f} GFLOP/s (float16 a*b+c), "
            f"ridge {c['gflops'] / c['bandwidth_gbs']:.2f} ops/byte",
            f"{'stage':<7} {'MB':>9} {'Mops':>9} {'ops/B':>7} {'GB/s':>7} {'Gops/s':>7} {'bound':>9} "
            f"{'of ceiling':>10} {'best/best':>9}",
        ]
        for r in report["stages"]:
            if r["name"] == "clear" or r["gbs"] is None:
                continue
            lines.append(
                f"{r['name']:<7} {r['bytes'] / 1e6:>9.2f} {r['ops'] / 1e6:>9.2f} {r['ops_per_byte']:>7.2f} "
                f"{r['gbs']:>7.2f} {r['gops']:>7.2f} {r['bound']:>9} {100 * r['fraction']:>9.1f}% "
                f"{100 * r['fraction_best']:>8.1f}%"
            )
    prof = report.get("profile")
    if prof:
        knobs = " ".join(f"{k}={v}" for k, v in prof["fitted_knobs"].items())
        cpu_class = prof.get("cpu_class", prof["isa"]) or "not a PoCL CPU"
        lines.insert(
            3,
            f"profile: {cpu_class}, native float x{prof['native_float_width']}, "
            f"{prof['compute_units']} compute units; fitted knobs: {knobs}",
        )
    peer = report["peer"]
    if peer:
        lines += ["", f"llvmpipe peer ({peer['renderer']}, {peer['gl_version']}):"]
        for mode, m in peer["modes"].items():
            lines.append(
                f"  {mode:<6} {m['wall_ms']['median']:8.2f} ms/frame median; clreflect / peer = "
                f"{m['ratio']:.2f}; images agree to {m['psnr_db']:.1f} dB PSNR (8-bit sRGB)"
            )
        lines.append(f"  judged against the faster ({peer['mode']}): clreflect / peer = {peer['ratio']:.2f}")
    return "\n".join(lines)
