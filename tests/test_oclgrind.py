"""The whole pipeline under Oclgrind's memory, data-race and uninitialized-value checks.

tests/oclgrind_render.py renders a handful of tiny scenes (they reach every kernel and
every shade-stage branch) twice: under `oclgrind` on its simulated device, and on the
default PoCL device. Oclgrind must report nothing (invalid reads/writes, uninitialized
values, data races, API misuse, fatal errors) and the images must match PoCL's.

How it runs (see `oclgrind_command`): `oclgrind --check-api --data-races --uninitialized
--build-options -cl-opt-disable python tests/oclgrind_render.py OUT.npz --device Oclgrind`
with PYOPENCL_NO_CACHE=1. The `oclgrind` wrapper preloads its own OpenCL runtime, so
pyopencl sees exactly one platform, 'Oclgrind' (device 'Oclgrind Simulator'), which
clreflect's device spec 'Oclgrind' matches. `-cl-opt-disable`: Oclgrind 21.10 cannot run
the `llvm.experimental.noalias.scope.decl` intrinsic that LLVM's inliner emits for our
`restrict` parameters ("Undefined external function", jrprice/Oclgrind#223); unoptimized
builds do not inline. PYOPENCL_NO_CACHE: pyopencl's binary cache does not see the options
Oclgrind appends, so it would hand back an optimized build from an earlier run.

Skipped when oclgrind is not installed (CI installs it: .ci/install-system).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "oclgrind_render.py"
OCLGRIND = shutil.which("oclgrind")
TOLERANCE = 1e-3  # max abs difference on linear RGB
TIMEOUT_S = 240

pytestmark = pytest.mark.skipif(
    OCLGRIND is None, reason="oclgrind not installed (CI installs it with .ci/install-system)"
)

# pyopencl probes vendor-specific device queries (CL_DEVICE_COMPUTE_CAPABILITY_MAJOR_NV,
# 0x4000) when it creates a kernel; Oclgrind's --check-api reports each as an API error.
# They come from pyopencl, not from clreflect, and are the only messages tolerated.
BENIGN = [
    (
        "Oclgrind - OpenCL runtime error detected",
        ("Function: clGetDeviceInfo", "Error:    CL_INVALID_VALUE", "For argument 'param_name'"),
    )
]


def oclgrind_command(out: Path) -> list:
    return [
        OCLGRIND,
        "--check-api",
        "--data-races",
        "--uninitialized",
        "--build-options",
        "-cl-opt-disable",
        sys.executable,
        str(SCRIPT),
        str(out),
        "--device",
        "Oclgrind",
    ]


def _environment() -> dict:
    env = dict(os.environ, PYOPENCL_NO_CACHE="1")
    env.pop("CLREFLECT_DEVICE", None)
    return env


def oclgrind_messages(stderr: str) -> list:
    """Oclgrind's messages in `stderr`: (header, detail lines) per message. A message is a
    line at the margin followed by tab-indented detail lines, or a FATAL ERROR line."""
    messages, lines = [], stderr.splitlines()
    k = 0
    while k < len(lines):
        line = lines[k]
        details = []
        j = k + 1
        while j < len(lines) and lines[j].startswith("\t"):
            if lines[j].strip():
                details.append(lines[j].strip())
            j += 1
        if line.strip() and not line.startswith((" ", "\t")) and (details or "OCLGRIND FATAL" in line):
            messages.append((line.strip(), tuple(details)))
        k = max(j, k + 1)
    return messages


def _is_benign(message) -> bool:
    header, details = message
    return any(header == h and details == d for h, d in BENIGN)


def summarize(messages) -> str:
    """One line per distinct problem: count, message, kernel, source line."""
    counts = Counter()
    for header, details in messages:
        kernel = next((d for d in details if d.startswith(("Kernel:", "Function:", "When creating"))), "")
        where = next((d for d in details if d.startswith("At line")), "")
        index = details.index(where) if where else -1
        source = details[index + 1] if where and index + 1 < len(details) else ""
        counts[(header, kernel, where, source)] += 1
    return "\n".join(f"{n}x {h} | {k} | {w} {s}" for (h, k, w, s), n in counts.most_common())


@pytest.fixture(scope="module")
def oclgrind_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("oclgrind") / "oclgrind.npz"
    result = subprocess.run(
        oclgrind_command(out), capture_output=True, text=True, timeout=TIMEOUT_S, env=_environment(), cwd=HERE.parent
    )
    return result, out


@pytest.fixture(scope="module")
def reference_images(tmp_path_factory):
    out = tmp_path_factory.mktemp("pocl") / "pocl.npz"
    result = subprocess.run(
        [sys.executable, str(SCRIPT), str(out)],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        env=_environment(),
        cwd=HERE.parent,
    )
    assert result.returncode == 0, f"reference render failed:\n{result.stdout}\n{result.stderr[-4000:]}"
    return dict(np.load(out))


def test_message_parser():
    stderr = (
        "\nOclgrind - OpenCL runtime error detected\n\tFunction: clGetDeviceInfo\n"
        "\tError:    CL_INVALID_VALUE\n\tFor argument 'param_name'\n\n"
        "Invalid read of size 4 at global memory address 0x1000000000010\n\tKernel: k\n"
        "\tEntity: Global(3,0,0) Local(0,0,0) Group(3,0,0)\n\tAt line 3 (column 10) of input.cl:\n"
        '\t  b[0] = a[i + 1];\n\t\nTraceback (most recent call last):\n  File "x.py"\n'
    )
    messages = oclgrind_messages(stderr)
    assert len(messages) == 2 and _is_benign(messages[0]) and not _is_benign(messages[1])
    assert "Kernel: k | At line 3 (column 10) of input.cl: b[0] = a[i + 1];" in summarize(messages[1:])


def test_oclgrind_finds_the_oclgrind_device():
    probe = (
        "import pyopencl as cl; from clreflect.host.device import Device; "
        "print([p.name for p in cl.get_platforms()]); print(Device('Oclgrind'))"
    )
    result = subprocess.run(
        [OCLGRIND, sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, env=_environment()
    )
    assert result.returncode == 0, result.stderr[-4000:]
    assert "['Oclgrind']" in result.stdout and "Oclgrind Simulator" in result.stdout


def test_pipeline_runs_clean_under_oclgrind(oclgrind_run):
    result, out = oclgrind_run
    problems = [m for m in oclgrind_messages(result.stderr) if not _is_benign(m)]
    if problems:
        pytest.fail("oclgrind reports problems in the kernels:\n" + summarize(problems), pytrace=False)
    assert result.returncode == 0, f"render under oclgrind failed:\n{result.stdout}\n{result.stderr[-4000:]}"
    assert out.exists()


def _case_names():
    sys.path.insert(0, str(HERE))
    try:
        import oclgrind_render
    finally:
        sys.path.remove(str(HERE))
    return list(oclgrind_render.CASES)


@pytest.mark.parametrize("case", _case_names())
def test_oclgrind_image_matches_pocl(case, oclgrind_run, reference_images):
    result, out = oclgrind_run
    if result.returncode != 0 or not out.exists():
        pytest.fail(f"render under oclgrind failed:\n{result.stderr[-4000:]}")
    got = np.load(out)[case]
    want = reference_images[case]
    assert got.shape == want.shape and got.dtype == np.float32
    assert np.isfinite(got).all()
    assert want.std() > 0.01, f"{case}: the reference image is flat; the scene shows nothing"
    diff = np.abs(got - want)
    worst = np.unravel_index(np.argmax(diff), diff.shape)
    assert diff.max() <= TOLERANCE, (
        f"{case}: oclgrind differs from PoCL by {diff.max():.3g} at pixel {worst[:2]} "
        f"({(diff.max(axis=2) > TOLERANCE).sum()} pixels over {TOLERANCE})"
    )


def test_overflow_retry_under_oclgrind_matches_a_big_enough_pool(oclgrind_run):
    """The "overflow" case's first pass overflows the tile-list pool and the clipped-piece
    capacity (checked clean of invalid accesses above); its retry is bit-identical to the
    "depth" case, the same scene with capacities that fit."""
    result, out = oclgrind_run
    if result.returncode != 0 or not out.exists():
        pytest.fail(f"render under oclgrind failed:\n{result.stderr[-4000:]}")
    images = np.load(out)
    assert int(images["overflow.retries"]) >= 1, "the overflow path was not exercised"
    assert int(images["depth.retries"]) == 0
    assert np.array_equal(images["overflow"], images["depth"])
