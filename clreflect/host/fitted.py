"""Device-fitted defaults: what a device reports, and the knob values that follow from it.

`device_profile` reads what the OpenCL device reports (native and preferred vector widths,
compute units, local memory, global cache, extensions) and, for PoCL's CPU device, which
compiles the kernels for the host CPU, that CPU's instruction set and L1 data cache (Linux:
/proc/cpuinfo flags, /sys cache sizes). `fitted_settings` derives every knob's default from the
profile by the rules below; `target_options` the `-D` macros of kernels/common/target.h (the
CPU-only instructions). No rule is a measurement of one machine: each follows from a width or
size the device reports, so AVX-512, AVX2, SSE-only CPUs and non-CPU devices each get values
fitted to them. `clreflect tune` measures the knobs on the device to do better still.

The rules (docs/performance.md, "Device-fitted defaults", says why):

- shade_lanes: the native float vector width (4, 8 or 16; 4 below that): a lane vector is one
  register, so that nothing wider than the hardware's vectors crosses a function call.
- setup_lanes: on a CPU the native float vector width too (triangles set up as lane vectors:
  PoCL does not vectorize across work-items, so a work-item of one triangle runs scalar code
  and data-dependent branches); wg_setup then 64 / setup_lanes work-items, so that a group
  still covers 64 triangles. Non-CPU devices: 1 (their work-items are the lanes already).
- vertex_lanes: likewise, for the same reason: a run of vertices of one object transformed
  to each view's clip space as lane vectors; wg_vertex then 64 / vertex_lanes work-items (a
  group still covers 64 vertices). Non-CPU devices: 1.
- tile_log2: raster's tile rows are vectors of 2**tile_log2 ints: 16-wide where the native int
  width is at least 8 (AVX2's 16-wide rows are two registers without any call), else 8.
- wg_shade: a shade work-item keeps about 512 bytes of lane arrays per lane on the stack (PoCL
  gives every work-item of a group its own copy); the largest power of two of work-items whose
  copies fill at most half the L1 data cache, 1 to 8. Non-CPU devices: 64 (a warp or
  wavefront multiple), or their largest group if smaller.
- the streaming stages (vertex, setup, output: 64 vertices, triangles, pixels), chunk bounds (16), binning (1 bin per
  work-group) and raster (8 tiles): on a CPU every work-group is one task for PoCL's threads,
  which take them dynamically, so groups stay small enough that every launch has many more
  groups than compute units (a descheduled thread then delays only its current group, not a
  static share of the frame); non-CPU devices take 64 as for shade.
- prefetch distance (CPU only): 8 work-items ahead.
- estimates (PoCL CPU only): AVX-512F with VL -> 2, AVX -> 1, else 0 (common/target.h).
- private arrays per work-item (PoCL CPU only): CLR_PRIVATE_PER_ITEM 1, so that rarely taken
  lane functions stay calls (CLR_OUT_OF_LINE, common/target.h).

A stand-in class (`narrowed_profile`, `CLREFLECT_CPU_CLASS`): on PoCL's CPU device the profile
can be narrowed to a CPU class below the host CPU's own (sse on an AVX2 CPU), so that the rules
above, and the target macros, read that class's native widths, ISA and flags. PoCL still
compiles for the host CPU (it refuses -m options): a stand-in reproduces the narrower class's
kernel shapes (lane widths, group sizes, tile rows) and target macros, not its instruction
encodings, and every report of the profile says it is a stand-in.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import DeviceError
from ..scene.model import SceneError
from ..settings import RenderSettings

# Work-items ahead whose output lines (and shade's triangle ids) a CPU work-item prefetches:
# 4 to 16 measured alike (docs/performance.md, rows 68-70 and 94).
PREFETCH_AHEAD = 8
# Bytes of private lane arrays a shade work-item keeps per lane (PoCL 3.0's stack frame of the
# shade kernel: about 8 KB at 16 lanes, docs/performance.md row 46). Since row 178 the frame is
# 8 KB at 8 lanes too, but the group it sets on AVX2 (4) is still the fastest measured: 2 / 4 / 8
# work-items gave shade 1.04 / 1.00 / 0.99 (row 207), so the figure stays row 46's.
SHADE_STACK_PER_LANE = 512
# L1 data cache assumed where the CPU's is not readable.
DEFAULT_L1D_BYTES = 32 * 1024
CPU_INFO = Path("/proc/cpuinfo")
L1D_SIZE = Path("/sys/devices/system/cpu/cpu0/cache/index0/size")


@dataclass(frozen=True)
class DeviceProfile:
    """What a device reports that the kernels' shapes depend on.

    isa : for PoCL's CPU device the CPU's vector instruction set ("avx512", "avx2", "avx",
        "sse"), else "" (the device's compiler is not clang for this CPU); a stand-in's class.
    cpu_flags : the CPU flags the isa was read from (a subset: the vector extensions; a
        stand-in's: those of its class).
    l1d_bytes : the CPU's L1 data cache per core (0 for non-CPU devices).
    stand_in_on : "" for the device's own profile; for a stand-in (`narrowed_profile`) the ISA of
        the CPU the kernels still run on.
    """

    name: str
    platform: str
    is_cpu: bool
    is_pocl_cpu: bool
    native_float_width: int
    preferred_float_width: int
    native_int_width: int
    compute_units: int
    local_mem_bytes: int
    global_cache_bytes: int
    max_work_group_size: int
    isa: str
    cpu_flags: tuple
    l1d_bytes: int
    stand_in_on: str = ""

    @property
    def cpu_class(self) -> str:
        """The class the knobs are fitted to: the ISA ("avx2"), a stand-in's "sse stand-in on
        avx2", "" for devices that are not PoCL's CPU device."""
        return f"{self.isa} stand-in on {self.stand_in_on}" if self.stand_in_on else self.isa

    def describe(self) -> dict:
        return dataclasses.asdict(self) | {"cpu_flags": list(self.cpu_flags), "cpu_class": self.cpu_class}


VECTOR_FLAGS = ("sse2", "sse4_1", "sse4_2", "avx", "avx2", "fma", "f16c", "avx512f", "avx512vl", "avx512bw", "avx512dq")

# The CPU classes a profile can be narrowed to, narrowest first: (native float width, native
# int width, the vector flags the class has). AVX has 8-float vectors but no 256-bit integer
# instructions (those came with AVX2), so its native int width is 4.
CPU_CLASSES = {
    "sse": (4, 4, ("sse2", "sse4_1", "sse4_2")),
    "avx": (8, 4, ("sse2", "sse4_1", "sse4_2", "avx", "f16c")),
    "avx2": (8, 8, ("sse2", "sse4_1", "sse4_2", "avx", "avx2", "fma", "f16c")),
    "avx512": (16, 16, VECTOR_FLAGS),
}
# The environment variable that asks every Device of the process (and of Dask workers it
# starts) for a stand-in class (host/device.py).
CPU_CLASS_ENV = "CLREFLECT_CPU_CLASS"


def _cpu_flags() -> tuple:
    """The vector extensions among the host CPU's flags (Linux), or () where unreadable."""
    try:
        text = CPU_INFO.read_text()
    except OSError:
        return ()
    match = re.search(r"^flags\s*:\s*(.*)$", text, re.MULTILINE)
    flags = set(match.group(1).split()) if match else set()
    return tuple(f for f in VECTOR_FLAGS if f in flags)


def _l1d_bytes() -> int:
    """The host CPU's L1 data cache per core (Linux sysfs), else DEFAULT_L1D_BYTES."""
    try:
        text = L1D_SIZE.read_text().strip()
    except OSError:
        return DEFAULT_L1D_BYTES
    match = re.fullmatch(r"(\d+)\s*([KM]?)", text)
    if not match:
        return DEFAULT_L1D_BYTES
    return int(match.group(1)) * {"": 1, "K": 1024, "M": 1 << 20}[match.group(2)]


def isa_of(flags: tuple, native_float_width: int) -> str:
    """The vector instruction set from CPU flags; without flags, from the native width."""
    if flags:
        if "avx512f" in flags and "avx512vl" in flags:
            return "avx512"
        if "avx2" in flags:
            return "avx2"
        if "avx" in flags:
            return "avx"
        return "sse"
    return {16: "avx512", 8: "avx2"}.get(native_float_width, "sse")


def narrowed_profile(profile: DeviceProfile, cpu_class: str) -> DeviceProfile:
    """`profile` as a stand-in for the narrower CPU class `cpu_class` (a CPU_CLASSES key): its
    native and preferred widths at most the class's, the class's ISA and flags. The class of
    the CPU itself returns `profile` unchanged.

    Raises SceneError for an unknown class or one wider than the CPU's, DeviceError on a
    device other than PoCL's CPU device (the classes are the host CPU's).
    """
    what = f"{CPU_CLASS_ENV}={cpu_class!r}"
    if cpu_class not in CPU_CLASSES:
        raise SceneError(f"{what}: not a CPU class; one of {', '.join(CPU_CLASSES)}")
    if not profile.is_pocl_cpu:
        raise DeviceError(f"{what}: a stand-in class applies to PoCL's CPU device only, not {profile.name!r}")
    order = list(CPU_CLASSES)
    if order.index(cpu_class) > order.index(profile.isa):
        narrower = ", ".join(order[: order.index(profile.isa) + 1])
        raise SceneError(
            f"{what}: wider than this CPU, which has {profile.isa} ({' '.join(profile.cpu_flags) or 'flags unread'}); "
            f"a stand-in only narrows: one of {narrower}"
        )
    if cpu_class == profile.isa:
        return profile
    float_width, int_width, flags = CPU_CLASSES[cpu_class]
    return dataclasses.replace(
        profile,
        native_float_width=min(profile.native_float_width, float_width),
        preferred_float_width=min(profile.preferred_float_width, float_width),
        native_int_width=min(profile.native_int_width, int_width),
        isa=cpu_class,
        cpu_flags=tuple(f for f in profile.cpu_flags if f in flags),
        stand_in_on=profile.isa,
    )


def device_profile(device, cpu_class: str | None = None) -> DeviceProfile:
    """The profile of a clreflect `Device` (its OpenCL device's reports, and for PoCL's CPU
    device the host CPU's instruction set and L1 data cache); with `cpu_class`, narrowed to
    that class (`narrowed_profile`)."""
    import pyopencl as cl

    d = device.device
    is_cpu = bool(d.type & cl.device_type.CPU)
    pocl_cpu = device.is_pocl_cpu
    flags = _cpu_flags() if pocl_cpu else ()
    profile = DeviceProfile(
        name=d.name,
        platform=f"{d.platform.name} {d.platform.version}",
        is_cpu=is_cpu,
        is_pocl_cpu=pocl_cpu,
        native_float_width=int(d.native_vector_width_float),
        preferred_float_width=int(d.preferred_vector_width_float),
        native_int_width=int(d.native_vector_width_int),
        compute_units=int(d.max_compute_units),
        local_mem_bytes=int(d.local_mem_size),
        global_cache_bytes=int(d.global_mem_cache_size),
        max_work_group_size=int(d.max_work_group_size),
        isa=isa_of(flags, int(d.native_vector_width_float)) if pocl_cpu else "",
        cpu_flags=flags,
        l1d_bytes=_l1d_bytes() if is_cpu else 0,
    )
    return narrowed_profile(profile, cpu_class) if cpu_class else profile


def _lanes(width: int) -> int:
    """4, 8 or 16: the widest of those not above `width` (4 below 4)."""
    return max((w for w in (4, 8, 16) if w <= width), default=4)


def fitted_knobs(profile: DeviceProfile) -> dict:
    """Every image-neutral knob's value for `profile`, by the module's rules."""
    lanes = _lanes(profile.native_float_width)
    if profile.is_cpu:
        l1d = profile.l1d_bytes or DEFAULT_L1D_BYTES
        per_item = lanes * SHADE_STACK_PER_LANE
        wg_shade = 1
        while wg_shade < 8 and 2 * wg_shade * per_item <= l1d // 2:
            wg_shade *= 2
        groups = {
            "vertex_lanes": lanes,
            "wg_vertex": 64 // lanes,
            "setup_lanes": lanes,
            "wg_setup": 64 // lanes,
            "wg_bound": 16,
            "wg_bin": 1,
            "wg_raster": 8,
            "wg_shade": wg_shade,
            "wg_output": 64,
        }
    else:
        # A GPU's warp or wavefront is 32 or 64 work-items; 64 fills either (OpenCL reports the
        # multiple per kernel only), within the device's largest group.
        group = 1 << (min(64, profile.max_work_group_size).bit_length() - 1)
        groups = {
            "vertex_lanes": 1,
            "wg_vertex": group,
            "setup_lanes": 1,
            "wg_setup": group,
            "wg_bound": group,
            "wg_bin": 1,
            "wg_raster": group,
            "wg_shade": group,
            "wg_output": group,
        }
    return {"shade_lanes": lanes, "tile_log2": 4 if profile.native_int_width >= 8 else 3, **groups}


def fitted_settings(profile: DeviceProfile, base: RenderSettings | None = None) -> RenderSettings:
    """`base` (default: RenderSettings()) with every image-neutral knob fitted to `profile`."""
    return dataclasses.replace(base or RenderSettings(), **fitted_knobs(profile))


def target_options(profile: DeviceProfile) -> tuple:
    """The `-D` options of kernels/common/target.h and the device's vector width for
    `profile`: the CPU-only instructions on PoCL's CPU device only (a GPU's or FPGA's compiler
    need not know clang's builtins)."""
    options = [f"-DCLR_VECTOR_WIDTH={_lanes(profile.native_float_width)}"]
    if profile.is_pocl_cpu:
        estimates = {"avx512": 2, "avx2": 1, "avx": 1}.get(profile.isa, 0)
        options += [
            f"-DCLR_PREFETCH_AHEAD={PREFETCH_AHEAD}",
            f"-DCLR_ESTIMATES={estimates}",
            "-DCLR_PRIVATE_PER_ITEM=1",
        ]
    return tuple(options)


def format_profile(profile: DeviceProfile) -> str:
    """The profile and the knobs it implies, for `clreflect devices` and bench reports."""
    isa = f", ISA {profile.cpu_class} ({' '.join(profile.cpu_flags) or 'flags unread'})" if profile.isa else ""
    if profile.stand_in_on:
        isa += f" [the class's knobs and macros; kernels still compiled for the {profile.stand_in_on} CPU]"
    l1 = f", L1d {profile.l1d_bytes // 1024} KiB" if profile.l1d_bytes else ""
    knobs = " ".join(f"{k}={v}" for k, v in fitted_knobs(profile).items())
    return (
        f"  profile: native float x{profile.native_float_width} (preferred x{profile.preferred_float_width}), "
        f"int x{profile.native_int_width}, {profile.compute_units} compute units{isa}{l1}, "
        f"local {profile.local_mem_bytes // 1024} KiB, cache {profile.global_cache_bytes // 1024} KiB\n"
        f"  fitted: {knobs} | {' '.join(target_options(profile))}"
    )
