"""Warm start and peak memory: the first frame of a fresh process, and `clreflect render`'s RSS.

Usage: .venv/bin/python bench/bench_startup.py [SCENE.toml ...] (default: standard and heavy)
Each scene runs in fresh processes: once to fill PoCL's kernel cache, then three timed runs
that report the seconds from the first `render()` call to its image (medians) and the peak
resident set size of `clreflect render` on it (from the operating system's accounting).
"""

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

SCENES = Path(__file__).resolve().parents[1] / "clreflect" / "scenes"
FIRST_FRAME = """
import sys, time
from clreflect import render
from clreflect.io.scenefile import load_scene
scene = load_scene(sys.argv[1])
start = time.perf_counter()
render(scene)
print(time.perf_counter() - start)
"""


def first_frame_seconds(scene: Path) -> float:
    done = subprocess.run([sys.executable, "-c", FIRST_FRAME, str(scene)], capture_output=True, text=True, check=True)
    return float(done.stdout.strip().splitlines()[-1])


def peak_rss_mib(scene: Path, out: Path) -> float:
    """Peak RSS of one `clreflect render` process, from its own rusage (wait4)."""
    child = subprocess.Popen(
        [sys.executable, "-m", "clreflect", "render", str(scene), "-o", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    _, status, usage = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise RuntimeError(f"clreflect render {scene} failed with exit code {child.returncode}")
    return usage.ru_maxrss / 1024


def main(argv) -> int:
    parser = argparse.ArgumentParser(description="Warm start and peak memory of clreflect's first frame.")
    parser.add_argument("scenes", nargs="*", type=Path, help="scene files (default: standard and heavy)")
    scenes = parser.parse_args(argv).scenes or [SCENES / "standard.toml", SCENES / "heavy.toml"]
    missing = [s for s in scenes if not s.is_file()]
    if missing:
        parser.error(f"no such scene file: {missing[0]}")
    for scene in scenes:
        first_frame_seconds(scene)  # fills the kernel cache
        times = [first_frame_seconds(scene) for _ in range(3)]
        rss = peak_rss_mib(scene, Path("/tmp") / f"{scene.stem}_startup.png")
        print(
            f"{scene.name}: first frame of a warm process {statistics.median(times):.2f} s "
            f"(median of 3); clreflect render peak RSS {rss:.0f} MiB"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
