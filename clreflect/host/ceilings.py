"""Device ceilings for the roofline view: memory bandwidth (GB/s) and vector arithmetic (GFLOP/s).

Measured on the device at hand with `kernels/ceilings.cl` and profiling events, in rounds
(`CeilingProbe.sample`) that the benchmark harness interleaves with its frames, so that on a
shared machine the ceilings and the stage times see the same load:

* bandwidth: the larger of a float16 copy kernel and clEnqueueCopyBuffer over a large
  buffer, counting bytes read plus bytes written;
* arithmetic: a float16 ``x = x * b + c`` kernel, 2 flops per lane per update, eight
  independent chains in registers, launched with an explicit local size and many more
  work-groups than compute units.

The kernel is not a render stage: the benchmark harness (`clreflect.bench`) calls this
through the host, which is the only code that talks to OpenCL.
"""

from __future__ import annotations

import statistics

import numpy as np
import pyopencl as cl

from .program import kernels_dir

WG = 64
MADD_ITERS = 256
MADD_CHAINS = 8  # fixed in the kernel
FLOPS_PER_ITEM = 2 * 16 * MADD_ITERS * MADD_CHAINS  # a multiply and an add per lane per update


def _seconds(event) -> float:
    return (event.profile.end - event.profile.start) * 1e-9


def check_madd(
    queue, ctx, madd_kernel, iters: int = MADD_ITERS, a: float = 0.5, b: float = 0.999, c: float = 0.001
) -> None:
    """Raises RuntimeError unless one work-group of the arithmetic kernel returns the float64
    recurrence's values after `iters` rounds, i.e. did every update it is credited with."""
    host = np.full(WG * 16, a, np.float32)
    buf = cl.Buffer(ctx, cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR, hostbuf=host)
    madd_kernel(queue, (WG,), (WG,), buf, b, c)
    cl.enqueue_copy(queue, host, buf)
    x = a + np.arange(MADD_CHAINS, dtype=np.float64)
    b64, c64 = float(np.float32(b)), float(np.float32(c))
    for _ in range(iters):
        x = x * b64 + c64
    expected = x.sum()
    if not np.allclose(host, expected, rtol=1e-4):
        raise RuntimeError(
            f"madd_float16 returned {host[:4]}, expected {expected:.6g}: the arithmetic "
            f"ceiling kernel did not do the {MADD_CHAINS} x {iters} updates it is timed for"
        )


class CeilingProbe:
    """The ceiling kernels built, checked and warmed up, with their buffers, so that the
    ceilings can be sampled between a benchmark's frames under the same machine load.

    Parameters
    ----------
    device : clreflect.host.device.Device.
    copy_mib : size of each copy buffer in MiB (source and destination).
    madd_groups : work-groups of the arithmetic kernel (>= 16; many per compute unit).
    """

    def __init__(self, device, copy_mib: int = 128, madd_groups: int = 512):
        if madd_groups < 16:
            raise ValueError(f"madd_groups: need >= 16 work-groups, got {madd_groups}")
        self.queue = device.queue
        ctx = device.context
        source = (kernels_dir() / "ceilings.cl").read_text()
        options = ["-cl-std=CL1.2", f"-DCLR_WG_CEIL={WG}", f"-DCLR_MADD_ITERS={MADD_ITERS}"]
        program = cl.Program(ctx, source).build(options=options)
        self.copy_kernel = cl.Kernel(program, "copy_float16")
        self.madd_kernel = cl.Kernel(program, "madd_float16")
        self.madd_kernel.set_scalar_arg_dtypes([None, np.float32, np.float32])
        check_madd(self.queue, ctx, self.madd_kernel)
        self.nbytes = copy_mib << 20
        self.src = cl.Buffer(ctx, cl.mem_flags.READ_WRITE, self.nbytes)
        self.dst = cl.Buffer(ctx, cl.mem_flags.READ_WRITE, self.nbytes)
        # Touch both buffers first so that page faults are not timed.
        cl.enqueue_fill_buffer(self.queue, self.src, np.float32(1.0), 0, self.nbytes)
        cl.enqueue_fill_buffer(self.queue, self.dst, np.float32(0.0), 0, self.nbytes)
        self.madd_groups = madd_groups
        self.n_madd = madd_groups * WG
        self.data = cl.Buffer(
            ctx,
            cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR,
            hostbuf=np.full(self.n_madd * 16, 0.5, np.float32),
        )
        self.queue.finish()
        self.sample()  # warm-up: page mapping, the kernels' first launch

    def sample(self) -> dict:
        """One timed round: {copy_kernel_gbs, copy_buffer_gbs, gflops}."""
        q = self.queue
        e1 = self.copy_kernel(q, (self.nbytes // 64,), (WG,), self.src, self.dst)
        e2 = cl.enqueue_copy(q, self.dst, self.src)
        e3 = self.madd_kernel(q, (self.n_madd,), (WG,), self.data, 0.999, 0.001)
        e3.wait()
        moved = 2 * self.nbytes  # each byte read once and written once
        return {
            "copy_kernel_gbs": moved / _seconds(e1) * 1e-9,
            "copy_buffer_gbs": moved / _seconds(e2) * 1e-9,
            "gflops": FLOPS_PER_ITEM * self.n_madd / _seconds(e3) * 1e-9,
        }

    def summary(self, samples: list, statistic: str = "median") -> dict:
        """The ceilings from `samples` (dicts of `sample`): per measure their median (the
        statistic the harness's stage times use) or best; bandwidth_gbs is the better copy."""
        pick = statistics.median if statistic == "median" else max
        out = {key: pick([x[key] for x in samples]) for key in ("copy_kernel_gbs", "copy_buffer_gbs", "gflops")}
        out["bandwidth_gbs"] = max(out["copy_kernel_gbs"], out["copy_buffer_gbs"])
        out["best"] = {key: max(x[key] for x in samples) for key in ("copy_kernel_gbs", "copy_buffer_gbs", "gflops")}
        out.update(
            statistic=statistic,
            samples=len(samples),
            copy_bytes=2 * self.nbytes,
            madd_flops=FLOPS_PER_ITEM * self.n_madd,
            madd_work_groups=self.madd_groups,
            local_size=WG,
        )
        return out


def measure_ceilings(device, copy_mib: int = 128, madd_groups: int = 512, repeats: int = 5) -> dict:
    """Measures this device's bandwidth and arithmetic ceilings now: the best of `repeats`
    rounds (`CeilingProbe`); the benchmark harness instead samples them between its frames.

    Returns
    -------
    dict with copy_kernel_gbs, copy_buffer_gbs, bandwidth_gbs (their maximum), gflops, best,
    statistic, samples, copy_bytes, madd_flops and the kernel's parameters.
    """
    probe = CeilingProbe(device, copy_mib, madd_groups)
    return probe.summary([probe.sample() for _ in range(repeats)], "best")
