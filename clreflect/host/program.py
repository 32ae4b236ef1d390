"""Program building: settings to -D options in one function, programs cached per device.

Each stage's `.cl` file compiles on its own (`-I` the kernels folder for common/); the
pipeline builds them together as one program (one compiler start instead of six), and a
program can also come from a prebuilt binary per stage, as an FPGA flow requires.
"""

from __future__ import annotations

import os
import re
import warnings
from importlib import resources
from pathlib import Path

import pyopencl as cl

from ..scene.model import TEXTURE_ANISO
from ..settings import RenderSettings
from .fitted import target_options

STAGE_FILES = {
    "vertex": "vertex.cl",
    "setup": "setup.cl",
    "bin": "bin.cl",
    "raster": "raster.cl",
    "shade": "shade.cl",
    "output": "output.cl",
    "bvh": "bvh.cl",
    "trace": "trace.cl",
    "reflect": "reflect.cl",
    "cubemip": "cubemip.cl",
    "samples": "samples.cl",
}
# The streaming form's one program (its kernels share channels, so they build together).
STREAM_FILE = "stream.cl"


# The compiler's output of each program built in this process, by source or binary path (the
# last build of each): empty where the build was silent. `clreflect -v` prints the non-empty ones.
build_logs: dict = {}


class BuildError(RuntimeError):
    """A kernel failed to build; the message carries the compiler's log."""


def kernels_dir() -> Path:
    """The folder holding the `.cl` stage files (package data)."""
    return Path(str(resources.files("clreflect") / "kernels"))


def build_options(settings: RenderSettings) -> tuple:
    """The complete compiler options for `settings`; also the program-cache key."""
    s = settings
    options = [
        "-cl-std=CL1.2",
        f"-DCLR_TILE_LOG2={s.tile_log2}",
        f"-DCLR_BIN_TILES_LOG2={s.bin_tiles_log2}",
        f"-DCLR_BIN_CHUNK_LOG2={s.bin_chunk_log2}",
        f"-DCLR_SUBPIXEL_BITS={s.subpixel_bits}",
        f"-DCLR_SHADE_LANES={s.shade_lanes}",
        f"-DCLR_WG_VERTEX={s.wg_vertex}",
        f"-DCLR_VERTEX_LANES={s.vertex_lanes}",
        f"-DCLR_WG_SETUP={s.wg_setup}",
        f"-DCLR_SETUP_LANES={s.setup_lanes}",
        f"-DCLR_WG_BOUND={s.wg_bound}",
        f"-DCLR_WG_BIN={s.wg_bin}",
        f"-DCLR_WG_RASTER={s.wg_raster}",
        f"-DCLR_WG_SHADE={s.wg_shade}",
        f"-DCLR_WG_OUTPUT={s.wg_output}",
        f"-DCLR_WG_MIP={s.wg_mip}",
        f"-DCLR_SAMPLES={s.samples}",
        f"-DCLR_MARCH_STEPS={s.march_steps}",
        f"-DCLR_MARCH_REFINE={s.march_refine}",
        f"-DCLR_HYBRID_MARCH_STEPS={s.hybrid_march_steps}",
        f"-DCLR_HYBRID_MARCH_REFINE={s.hybrid_march_refine}",
        f"-DCLR_WG_BVH={s.wg_bvh}",
        f"-DCLR_RADIX_BITS={s.radix_bits}",
        f"-DCLR_RADIX_RUN={s.radix_run}",
        f"-DCLR_BVH_LEAF={s.bvh_leaf}",
        f"-DCLR_WG_TRACE={s.wg_trace}",
        f"-DCLR_TRACE_STACK={s.trace_stack}",
        f"-DCLR_WG_REFLECT={s.wg_reflect}",
        f"-DCLR_STREAM_SETUP_UNITS={s.stream_setup_units}",
        f"-DCLR_STREAM_RASTER_UNITS={s.stream_raster_units}",
        f"-DCLR_STREAM_SHADE_UNITS={s.stream_shade_units}",
        f"-DCLR_STREAM_DEPTH_TRIS={s.stream_depth_tris}",
        f"-DCLR_STREAM_DEPTH_PIECES={s.stream_depth_pieces}",
        f"-DCLR_STREAM_DEPTH_ROWS={s.stream_depth_rows}",
        f"-DCLR_STREAM_DEPTH_RUNS={s.stream_depth_runs}",
    ]
    if s.cube_filter == "nearest":
        options.append("-DCLR_CUBE_NEAREST")
    elif s.cube_filter == "trilinear":
        options.append("-DCLR_CUBE_TRILINEAR")
    if s.texture_filter in ("trilinear", "anisotropic"):
        options.append("-DCLR_TEX_TRILINEAR")
    if s.texture_filter == "anisotropic":
        options.append(f"-DCLR_TEX_ANISO={TEXTURE_ANISO}")
    if s.fast_math:
        options.append("-cl-fast-relaxed-math")
    return tuple(options)


def device_options(device) -> tuple:
    """The options for what `device` is, beyond the settings: kernels/common/target.h's macros
    from the device's profile (host/fitted.py: the write prefetches and estimate instructions on
    PoCL's CPU device, the native vector width everywhere)."""
    return target_options(device.profile)


def _checked_build(program: cl.Program, device, options: list, what: str) -> cl.Program:
    """`program` built; the compiler's output is kept in `build_logs` (shown by the CLI's -v)
    instead of pyopencl's CompilerWarning, and carried by the BuildError of a failed build."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=cl.CompilerWarning)
        try:
            built = program.build(options=options)
        except cl.RuntimeError as exc:
            build_logs[what] = str(exc)
            raise BuildError(f"{what}: build failed with options {' '.join(options)}\n{exc}") from None
    build_logs[what] = built.get_build_info(device.device, cl.program_build_info.LOG).strip()
    return built


def _build_file(device, stage: str, options: tuple) -> cl.Program:
    """`stage`'s `.cl` file built on its own."""
    path = kernels_dir() / STAGE_FILES[stage]
    program = cl.Program(device.context, path.read_text())
    return _checked_build(program, device, list(options) + ["-I", str(kernels_dir())], str(path))


def _build_all_stages(device, options: tuple) -> cl.Program:
    """Every stage's file built as one program, each file included once.

    One build instead of six: a compiler front end such as PoCL's preprocesses every program
    with OpenCL C's builtin declarations (about 50 ms a program, also when its cache then holds
    the compiled code), so six programs spent most of a warm start there. The files still
    compile on their own (their macros and helpers do not collide). A failed build is redone
    file by file, so that the error names the file at fault. Each file's entry in `build_logs`
    holds the compiler's output where it concerns that file (`stage_logs`)."""
    folder = kernels_dir()
    paths = [folder / name for name in STAGE_FILES.values()]
    source = "".join(f'#include "{path.name}"\n' for path in paths)
    what = f"{folder}/{{{','.join(path.name for path in paths)}}}"
    try:
        built = _checked_build(cl.Program(device.context, source), device, list(options) + ["-I", str(folder)], what)
    except BuildError:
        for stage in STAGE_FILES:
            _build_file(device, stage, options)
        raise
    build_logs.update(stage_logs(build_logs.pop(what), paths))
    return built


def included_files(path: Path) -> list:
    """`path` and every file it includes (`#include "name"`, found beside the including file, as
    the compiler finds common/*.h), transitively."""
    found = [path]
    for current in found:
        for name in re.findall(r'^\s*#\s*include\s+"([^"]+)"', current.read_text(), re.M):
            included = Path(os.path.normpath(current.parent / name))
            if included.is_file() and included not in found:
                found.append(included)
    return found


def stage_logs(log: str, paths: list) -> dict:
    """The compiler's output of one program built from the files `paths`, by file: a file's entry
    is the output where it names that file or a header the file includes (the compiler reports a
    header's warning under the header's path alone, and once, as each header is included once
    per program), or names no file of the kernels folder at all; else empty."""
    names_a_kernel_file = any(str(path.parent) in log for path in paths)
    return {
        str(path): log if any(str(f) in log for f in included_files(path)) or not names_a_kernel_file else ""
        for path in paths
    }


def build_stage(device, stage: str, settings: RenderSettings) -> cl.Program:
    """The built program holding `stage`'s kernels for `settings` on `device`, cached on the
    device under (stage, options); a stage not found there is built with all the others as one
    program (`_build_all_stages`), which then serves every stage."""
    options = build_options(settings) + device_options(device)
    key = (stage, options)
    if key not in device.programs:
        built = _build_all_stages(device, options)
        for other in STAGE_FILES:
            device.programs.setdefault((other, options), built)
    return device.programs[key]


def stream_options(device) -> tuple:
    """-DCLR_CHANNELS where `device` has Intel's channels (stream.cl joins its kernels with
    them; without, it only type-checks)."""
    return ("-DCLR_CHANNELS",) if "cl_intel_channels" in device.device.extensions.split() else ()


def build_stream(device, settings: RenderSettings) -> cl.Program:
    """The built program of the streaming form (stream.cl, every kernel of it) for `settings`
    on `device`, cached on the device."""
    options = build_options(settings) + device_options(device) + stream_options(device)
    key = ("stream", options)
    if key not in device.programs:
        path = kernels_dir() / STREAM_FILE
        program = cl.Program(device.context, path.read_text())
        device.programs[key] = _checked_build(program, device, list(options) + ["-I", str(kernels_dir())], str(path))
    return device.programs[key]


def binary_path(folder, stage: str) -> Path:
    """Where `save_binaries` puts, and `load_stage_binary` finds, a stage's binary."""
    return Path(folder) / f"{stage}.bin"


def save_binaries(device, settings: RenderSettings, folder) -> list:
    """Builds every stage for `settings`, each file as its own program, and writes each device
    binary to `folder`.

    Returns the written paths. The binaries are valid only for this device and settings.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    options = build_options(settings) + device_options(device)
    paths = []
    for stage in STAGE_FILES:
        (binary,) = _build_file(device, stage, options).get_info(cl.program_info.BINARIES)
        path = binary_path(folder, stage)
        path.write_bytes(bytes(binary))
        paths.append(path)
    return paths


def load_stage_binary(device, stage: str, settings: RenderSettings, folder) -> cl.Program:
    """The program of `stage` from a prebuilt binary in `folder` (no source compile),
    as an FPGA flow requires; cached on the device like a source build."""
    path = binary_path(folder, stage)
    if not path.is_file():
        raise BuildError(f"{path}: no prebuilt binary for stage {stage!r}")
    program = cl.Program(device.context, [device.device], [path.read_bytes()])
    options = build_options(settings) + device_options(device)
    built = _checked_build(program, device, list(options), str(path))
    device.programs[(stage, options)] = built
    return built
