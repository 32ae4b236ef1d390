"""Device ceilings for the roofline view: memory bandwidth (GB/s) and vector arithmetic (GFLOP/s).

Measured on the device at hand with `kernels/ceilings.cl` and profiling events, best of a few runs:

* bandwidth: the larger of a float16 copy kernel and clEnqueueCopyBuffer over a large
  buffer, counting bytes read plus bytes written;
* arithmetic: a float16 ``x = x * b + c`` kernel, 2 flops per lane per update, eight
  independent chains in registers, launched with an explicit local size and many more
  work-groups than compute units.

The kernel is not a render stage: the benchmark harness (`clreflect.bench`) calls this
through the host, which is the only code that talks to OpenCL.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from .program import kernels_dir

WG = 64
MADD_ITERS = 256
MADD_CHAINS = 8                                      # fixed in the kernel
FLOPS_PER_ITEM = 2 * 16 * MADD_ITERS * MADD_CHAINS   # a multiply and an add per lane per update


def _seconds(event) -> float:
    return (event.profile.end - event.profile.start) * 1e-9


def check_madd(queue, ctx, madd_kernel, iters: int = MADD_ITERS, a: float = 0.5, b: float = 0.999,
               c: float = 0.001) -> None:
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
        raise RuntimeError(f"madd_float16 returned {host[:4]}, expected {expected:.6g}: the arithmetic "
                           f"ceiling kernel did not do the {MADD_CHAINS} x {iters} updates it is timed for")


def measure_ceilings(device, copy_mib: int = 128, madd_groups: int = 512, repeats: int = 5) -> dict:
    """Measures this device's bandwidth and arithmetic ceilings.

    Parameters
    ----------
    device : clreflect.host.device.Device.
    copy_mib : size of each copy buffer in MiB (source and destination).
    madd_groups : work-groups of the arithmetic kernel (>= 16; many per compute unit).
    repeats : runs of each measurement; the best is kept.

    Returns
    -------
    dict with copy_kernel_gbs, copy_buffer_gbs, bandwidth_gbs (their maximum), gflops,
    copy_bytes, madd_flops and the kernel's parameters.
    """
    if madd_groups < 16:
        raise ValueError(f"madd_groups: need >= 16 work-groups, got {madd_groups}")
    ctx, queue = device.context, device.queue
    source = (kernels_dir() / "ceilings.cl").read_text()
    options = [f"-DCLR_WG_CEIL={WG}", f"-DCLR_MADD_ITERS={MADD_ITERS}"]
    program = cl.Program(ctx, source).build(options=["-cl-std=CL1.2"] + options)
    copy_kernel = cl.Kernel(program, "copy_float16")
    madd_kernel = cl.Kernel(program, "madd_float16")
    madd_kernel.set_scalar_arg_dtypes([None, np.float32, np.float32])

    nbytes = copy_mib << 20
    items = nbytes // 64
    src = cl.Buffer(ctx, cl.mem_flags.READ_WRITE, nbytes)
    dst = cl.Buffer(ctx, cl.mem_flags.READ_WRITE, nbytes)
    # Touch both buffers first so that page faults are not timed.
    cl.enqueue_fill_buffer(queue, src, np.float32(1.0), 0, nbytes)
    cl.enqueue_fill_buffer(queue, dst, np.float32(0.0), 0, nbytes)
    n_madd = madd_groups * WG
    data = cl.Buffer(ctx, cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR,
                     hostbuf=np.full(n_madd * 16, 0.5, np.float32))
    queue.finish()

    kernel_s, buffer_s, madd_s = [], [], []
    for _ in range(repeats + 1):   # the first round warms up (page mapping, kernel JIT)
        e1 = copy_kernel(queue, (items,), (WG,), src, dst)
        e2 = cl.enqueue_copy(queue, dst, src)
        e3 = madd_kernel(queue, (n_madd,), (WG,), data, 0.999, 0.001)
        e3.wait()
        kernel_s.append(_seconds(e1))
        buffer_s.append(_seconds(e2))
        madd_s.append(_seconds(e3))
    check_madd(queue, ctx, madd_kernel)
    moved = 2 * nbytes   # each byte read once and written once
    flops = FLOPS_PER_ITEM * n_madd
    copy_kernel_gbs = moved / min(kernel_s[1:]) * 1e-9
    copy_buffer_gbs = moved / min(buffer_s[1:]) * 1e-9
    return {
        "copy_kernel_gbs": copy_kernel_gbs,
        "copy_buffer_gbs": copy_buffer_gbs,
        "bandwidth_gbs": max(copy_kernel_gbs, copy_buffer_gbs),
        "gflops": flops / min(madd_s[1:]) * 1e-9,
        "copy_bytes": moved,
        "madd_flops": flops,
        "madd_work_groups": madd_groups,
        "local_size": WG,
    }
