"""common/lanes.h's inline estimates against float64: lane_recip and lane_rsqrt, built with the
options the pipeline uses on this device (so that the AVX-512 paths run where clang targets it)."""

import warnings

import numpy as np
import pyopencl as cl
import pytest

from clreflect.host.program import device_options, kernels_dir

PROBE = """
#include "common/lanes.h"
__kernel void probe(__global const lane_float *x, __global lane_float *recip, __global lane_float *rsqrt)
{
    int i = get_global_id(0);
    recip[i] = lane_recip(x[i]);
    rsqrt[i] = lane_rsqrt(x[i]);
}
"""


@pytest.mark.parametrize("lanes", [4, 8, 16])
def test01_recip_and_rsqrt_within_float_precision(renderer, lanes):
    """At every lane width (each takes its own width of the target's estimate instructions)."""
    device = renderer.device
    with warnings.catch_warnings():  # 16 lanes on a CPU without AVX-512 warn of the ABI
        warnings.simplefilter("ignore", cl.CompilerWarning)
        program = cl.Program(device.context, PROBE).build(
            options=["-cl-std=CL1.2", f"-I{kernels_dir()}", f"-DCLR_SHADE_LANES={lanes}", *device_options(device)]
        )
    # Normal floats over 24 decades, and the values at the ends of the estimates' tables.
    x = (10.0 ** np.random.default_rng(1).uniform(-12, 12, 1 << 18)).astype(np.float32)
    x[:8] = [
        1.0,
        np.nextafter(np.float32(1), np.float32(2)),
        np.nextafter(np.float32(2), np.float32(1)),
        2.0,
        0.5,
        3.0,
        1e-30,
        1e30,
    ]
    flags = cl.mem_flags
    x_buf = cl.Buffer(device.context, flags.READ_ONLY | flags.COPY_HOST_PTR, hostbuf=x)
    recip_buf = cl.Buffer(device.context, flags.WRITE_ONLY, x.nbytes)
    rsqrt_buf = cl.Buffer(device.context, flags.WRITE_ONLY, x.nbytes)
    program.probe(device.queue, (len(x) // lanes,), (64,), x_buf, recip_buf, rsqrt_buf)
    recip, rsqrt = np.empty_like(x), np.empty_like(x)
    cl.enqueue_copy(device.queue, recip, recip_buf)
    cl.enqueue_copy(device.queue, rsqrt, rsqrt_buf)
    x64 = x.astype(np.float64)
    # One ulp of a float is 1.19e-7 relative at most; a missing Newton step would leave ~6e-5.
    assert np.abs(recip * x64 - 1).max() <= 1.3e-7
    assert np.abs(rsqrt * np.sqrt(x64) - 1).max() <= 1.3e-7


LOOKUP = """
#include "common/lanes.h"
__kernel void lookup(__global const lane_float *table, __global const lane_int *idx, __global lane_float *out)
{
    int i = get_global_id(0);
    out[i] = lanes_lookup(table[i], idx[i]);
}
"""


@pytest.mark.parametrize("target", ["device", "portable"])
@pytest.mark.parametrize("lanes", [4, 8, 16])
def test02_lanes_lookup_picks_the_masked_index(renderer, lanes, target):
    """lanes_lookup against NumPy indexing, with this device's options (the target's permutes
    where the host enables them, common/target.h) and without (the portable form): lane l gets
    element idx[l] & (lanes - 1) of its table, for indices beyond the lanes and negative ones."""
    device = renderer.device
    options = ["-cl-std=CL1.2", f"-I{kernels_dir()}", f"-DCLR_SHADE_LANES={lanes}"]
    if target == "device":
        options += device_options(device)
    with warnings.catch_warnings():  # 16 lanes on a CPU without AVX-512 warn of the ABI
        warnings.simplefilter("ignore", cl.CompilerWarning)
        program = cl.Program(device.context, LOOKUP).build(options=options)
    rng = np.random.default_rng(2)
    runs = 1 << 12
    table = rng.standard_normal((runs, lanes)).astype(np.float32)
    idx = rng.integers(-40, 40, (runs, lanes)).astype(np.int32)
    idx[0] = np.arange(lanes)[::-1]  # a whole reversal
    idx[1] = lanes  # every lane the first element, through the mask
    flags = cl.mem_flags
    table_buf = cl.Buffer(device.context, flags.READ_ONLY | flags.COPY_HOST_PTR, hostbuf=table)
    idx_buf = cl.Buffer(device.context, flags.READ_ONLY | flags.COPY_HOST_PTR, hostbuf=idx)
    out_buf = cl.Buffer(device.context, flags.WRITE_ONLY, table.nbytes)
    program.lookup(device.queue, (runs,), (64,), table_buf, idx_buf, out_buf)
    out = np.empty_like(table)
    cl.enqueue_copy(device.queue, out, out_buf)
    want = np.take_along_axis(table, idx & (lanes - 1), axis=1)
    assert np.array_equal(out, want)
