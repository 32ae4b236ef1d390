"""`clreflect export-kernels`: the kernel sources, a config header and a README for an offline
(FPGA) compiler.

The export is self-contained: every exported `.cl` file includes `clreflect_config.h` first,
which defines the chosen knob values, so a compiler needs only ``-I DIR`` (and
``-cl-std=CL1.2``), no ``-D`` options. A ``-D`` given on the command line still wins, since
the header defines each macro only if it is undefined.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

from ..host.program import STAGE_FILES, STREAM_FILE, build_options, kernels_dir
from ..io.tables import option_items
from ..scene.model import SceneError
from ..settings import RenderSettings

CONFIG_HEADER = "clreflect_config.h"

# Host-side settings (buffer capacities, cube-map reuse, which form of the pipeline runs, the
# traced reflections' bounces and BVH reuse), not kernel macros.
HOST_FIELDS = ("initial_pool", "initial_extra", "reuse_cube_maps", "pipeline", "max_bounces", "keep_bvh")
PIPELINE_FILES = {"ndrange": tuple(STAGE_FILES.values()), "stream": (STREAM_FILE,)}

# What each macro that `build_options` sets means, for the header and the README.
MACRO_DOC = {
    "CLR_TILE_LOG2": "raster tile edge 2^n pixels (3 or 4); also the raster row vector width "
    "(bin.cl, raster.cl; the host's tile plan must use the same value)",
    "CLR_BIN_TILES_LOG2": "a binning work-item owns 2^n x 2^n tiles (bin.cl; the host's bin plan must match)",
    "CLR_BIN_CHUNK_LOG2": "binning skips runs of 2^n records by their joint bounding box (bin.cl; the host "
    "sizes chunk_bbox from it)",
    "CLR_SUBPIXEL_BITS": "fixed-point snapping precision, 2..4 bits (common/fixed.h: setup.cl, raster.cl)",
    "CLR_WG_VERTEX": "required work-group size of transform_vertices (vertex.cl)",
    "CLR_VERTEX_LANES": "vertices one vertex work-item transforms, clip positions as lane vectors: 1 (one at a "
    "time), 4, 8 or 16 (vertex.cl)",
    "CLR_WG_SETUP": "required work-group size of setup_triangles (setup.cl)",
    "CLR_SETUP_LANES": "triangles one setup work-item takes as lane vectors: 1 (one at a time), 4, 8 or 16 "
    "(common/setup.h: setup.cl; the host's setup groups cover CLR_WG_SETUP x this many triangles)",
    "CLR_WG_BOUND": "required work-group size of bound_chunks (bin.cl)",
    "CLR_WG_BIN": "required work-group size of count_bins and write_bins (bin.cl)",
    "CLR_WG_RASTER": "required work-group size of raster_tiles (raster.cl)",
    "CLR_WG_SHADE": "required work-group size of shade_pixels, along x (shade.cl)",
    "CLR_SHADE_LANES": "pixels of a row one shade work-item processes as one vector: 4, 8 or 16 (shade.cl)",
    "CLR_WG_OUTPUT": "required work-group size of encode_output (output.cl)",
    "CLR_WG_MIP": "required work-group size of build_cube_mip (cubemip.cl)",
    "CLR_SAMPLES": "samples per main-view pixel: 1, 4 or 8 (samples.cl, setup.cl)",
    "CLR_MARCH_STEPS": "linear steps of the `depth` reflection march (shade.cl)",
    "CLR_MARCH_REFINE": "secant refinements of the `depth` march (shade.cl)",
    "CLR_HYBRID_MARCH_STEPS": "linear steps of the `hybrid` march (shade.cl; its hits are verified by reflect.cl)",
    "CLR_HYBRID_MARCH_REFINE": "secant refinements of the `hybrid` march (shade.cl)",
    "CLR_CUBE_NEAREST": "defined: nearest-texel reflection lookups; undefined: bilinear (shade.cl)",
    "CLR_WG_BVH": "required work-group size of morton_codes, radix_count, radix_scatter, bvh_leaves and bvh_levels "
    "(bvh.cl)",
    "CLR_RADIX_BITS": "digit bits per radix-sort pass of the 30-bit Morton codes (bvh.cl)",
    "CLR_RADIX_RUN": "keys each work-item of a radix-sort group counts and scatters (bvh.cl)",
    "CLR_BVH_LEAF": "triangles per BVH leaf (bvh.cl, trace.cl; the host sizes the tree from it)",
    "CLR_WG_TRACE": "required work-group size of trace_nearest (trace.cl)",
    "CLR_TRACE_STACK": "traversal stack entries, at least the BVH's depth (trace.cl)",
    "CLR_WG_REFLECT": "required work-group size of count_rays, reflect_rays, shade_hits and composite_rays "
    "(reflect.cl)",
    "CLR_CUBE_TRILINEAR": "defined: trilinear reflection lookups in the cube maps' mip chains (shade.cl)",
    "CLR_TEX_TRILINEAR": "defined: trilinear texture lookups in the textures' mip chains (shade.cl)",
    "CLR_TEX_ANISO": "most trilinear taps along a pixel footprint's longer axis; 1: trilinear (shade.cl)",
    "CLR_STREAM_SETUP_UNITS": "setup units side by side, 1, 2 or 4 (stream.cl)",
    "CLR_STREAM_RASTER_UNITS": "raster units side by side, 1, 2 or 4 (stream.cl)",
    "CLR_STREAM_SHADE_UNITS": "shade units side by side, 1, 2 or 4 (stream.cl)",
    "CLR_STREAM_DEPTH_TRIS": "FIFO depth of the vertex -> setup channels, in triangles (stream.cl)",
    "CLR_STREAM_DEPTH_PIECES": "FIFO depth of the setup -> bin channels, in pieces (stream.cl)",
    "CLR_STREAM_DEPTH_ROWS": "FIFO depth of the raster -> shade channels, in tile rows (stream.cl)",
    "CLR_STREAM_DEPTH_RUNS": "FIFO depth of the shade -> output channels, in runs (stream.cl)",
}
# Defined in the streaming form's export only: aoc has Intel's channels.
CHANNELS_DOC = "defined: the kernels are joined by cl_intel_channels (stream.cl; aoc has them)"

TOOLCHAINS = """\
## Which FPGA toolchains still take OpenCL C kernels

Honestly: the two big FPGA vendors have moved away from OpenCL C kernels.

* **Intel / Altera.** The Intel FPGA SDK for OpenCL (the `aoc` offline compiler, `.cl` to
  `.aocx`) was deprecated with Quartus Prime Pro 22.3 and discontinued (product
  discontinuation notice PDN2219); the newest SDK release notes we found are for Quartus
  Prime Pro 22.4.
  Intel's replacement, the oneAPI toolkits, compiles SYCL (C++) for FPGAs, not OpenCL C
  kernels, and Intel's migration guide ("Migrating OpenCL FPGA Designs to SYCL") is the
  documented path. So these files build with `aoc` from Quartus Prime Pro 22.4 or earlier
  (with a board support package of that release), not with current tools.
* **AMD / Xilinx.** Vitis 2020.x documented kernels "written in C/C++, RTL, or OpenCL C"
  (UG1393, `v++ -c` on a `.cl` file with `__attribute__` optimizations). The current Vitis
  guides (UG1700/UG1701, 2024.2 and later) describe programmable-logic kernels in C/C++
  through the HLS compiler and RTL only; OpenCL remains a *host* API (XRT). We could not
  pin the exact release that dropped OpenCL C kernels: check your release's notes, and
  expect to use a 2020-2022 Vitis release or to port the kernels to HLS C++.
* **PoCL** (which clreflect's tests run on) builds these files unchanged for CPUs, and has
  accelerator back ends of its own; Oclgrind simulates them with memory checks.

The subset (no images, no `double`, no 3-element vectors in memory, `restrict` on every
global pointer, loops bounded by macros, `reqd_work_group_size` on every kernel) follows
the Intel SDK's programming and best-practices guides of those last releases.
"""


def parse_settings(text: str) -> RenderSettings:
    """'tile_log2=3,wg_raster=4,cube_filter=nearest,fast_math=true' to RenderSettings.

    Raises SceneError naming the bad item, key or value; RenderSettings checks ranges.
    """
    fields = {f.name: f for f in dataclasses.fields(RenderSettings)}
    values = {}
    for key, raw in option_items(text, "--settings", fields, skip_empty=True):
        if key in HOST_FIELDS:
            raise SceneError(f"--settings: {key!r} is a host setting, not a kernel macro")
        default = fields[key].default
        if isinstance(default, bool):
            if raw.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise SceneError(f"--settings: {key}={raw!r} is not true or false")
            values[key] = raw.lower() in ("true", "1", "yes")
        elif isinstance(default, int):
            try:
                values[key] = int(raw)
            except ValueError:
                raise SceneError(f"--settings: {key}={raw!r} is not an integer") from None
        else:
            values[key] = raw
    return RenderSettings(**values)


def config_macros(settings: RenderSettings) -> tuple:
    """(macros, flags) of `settings`: {name: value or None (defined, no value)} from the -D
    options, and the other compiler options (e.g. -cl-std, -cl-fast-relaxed-math)."""
    macros, flags = {}, []
    for option in build_options(settings):
        if option.startswith("-D"):
            name, _, value = option[2:].partition("=")
            macros[name] = value or None
        else:
            flags.append(option)
    return macros, flags


def config_header(settings: RenderSettings, pipeline: str = "ndrange") -> str:
    """The text of clreflect_config.h for `settings` and the `pipeline` form exported."""
    macros, flags = config_macros(settings)
    lines = [
        "/* clreflect_config.h: the knob values these kernels were exported with.",
        " *",
        " * Included first by every exported .cl file. Each macro is defined only if the",
        " * command line has not defined it. Compiler options to pass as well:",
        f" *   {' '.join(flags)} -I <this folder>",
        " */",
        "#ifndef CLREFLECT_CONFIG_H",
        "#define CLREFLECT_CONFIG_H",
        "",
    ]
    for name, doc in MACRO_DOC.items():
        if name not in macros:
            lines.append(f"/* {name} not defined: {doc} */")
            continue
        value = macros[name]
        lines += [f"/* {doc} */", f"#ifndef {name}", f"#define {name}" + (f" {value}" if value else ""), "#endif"]
    if pipeline == "stream":
        lines += [f"/* {CHANNELS_DOC} */", "#ifndef CLR_CHANNELS", "#define CLR_CHANNELS", "#endif"]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def _with_config_include(source: str) -> str:
    """`source` with the config include before its first preprocessor line (after the
    leading comment, which stays first)."""
    lines = source.splitlines(keepends=True)
    first = next(i for i, line in enumerate(lines) if line.startswith("#"))
    return "".join(lines[:first] + [f'#include "{CONFIG_HEADER}"\n'] + lines[first:])


def header_comment(source: str) -> str:
    """The leading /* ... */ comment of a kernel file, without the comment markers."""
    match = re.match(r"\s*/\*(.*?)\*/", source, re.S)
    if not match:
        return ""
    return "\n".join(re.sub(r"^ ?\* ?", "", line) for line in match.group(1).strip("\n").splitlines()).strip()


def kernel_entries(source: str) -> list:
    """(kernel name, work-group-size macro) of every __kernel in `source`."""
    pattern = r"__kernel\s+__attribute__\(\(reqd_work_group_size\((\w+),[^)]*\)\)\)\s*void\s+(\w+)"
    return [(name, wg) for wg, name in re.findall(pattern, source)]


def file_defaults(folder: Path) -> dict:
    """Overridable macros of the sources (#ifndef NAME / #define NAME VALUE) -> (value, files)."""
    found = {}
    for path in sorted(folder.glob("*.cl")) + sorted((folder / "common").glob("*.h")):
        text = path.read_text()
        for name, value in re.findall(r"#ifndef (CLR_\w+)\s*\n#define \1 ([^\n]+)", text):
            entry = found.setdefault(name, (value.strip(), []))
            entry[1].append(path.relative_to(folder).as_posix())
    return found


STREAM_README = """\
# clreflect's streaming form for Intel's offline compiler

Exported by `clreflect export-kernels --pipeline stream`. `stream.cl` is the whole pipeline in
one program: vertex, setup, bin, raster, shade and output as single-work-item kernels joined by
channels (`cl_intel_channels`), setup, raster and shade replicated as the config header says
(each unit its own kernel, `stream_setup_0`, `stream_setup_1`, ...). `common/*.h` are the shared
headers (the same formulas as the NDRange stages); `{config}` fixes the knob values and defines
`CLR_CHANNELS`.

Emulation (Intel FPGA SDK for OpenCL, 20.x or earlier; the 2021+ "fast emulator" takes the
same file through the FPGA Emulation Platform, the device clreflect's tests run it on):

```
aoc -march=emulator -I . {flags} stream.cl -o stream_emulator.aocx
```

Hardware (a board support package installed; `aoc -list-boards` names the boards), with the
early area and fmax report first:

```
aoc -rtl -report -board=<board> -I . {flags} stream.cl
aoc -board=<board> -I . {flags} stream.cl -o stream.aocx
```

The report (`stream/reports/report.html`) gives what `clreflect.fpga.model` only estimates:
ALMs, DSPs, M20Ks, each loop's initiation interval and the clock. The host launches every
kernel at once, one work-item each on its own command queue, once for the cube faces of every
reflector (views 1.., their tiles; `reflect` 0) and once for the main view (view 0, `reflect` 1,
with `stream_output`); clreflect's host does it in `clreflect/host/stream.py`.
"""


def stream_readme(settings: RenderSettings, folder: Path) -> str:
    """The README.md of a streaming-form export in `folder` (the sources must already be there)."""
    macros, flags = config_macros(settings)
    source = (folder / STREAM_FILE).read_text()
    entries = ", ".join(f"`{k}`" for k, _ in kernel_entries(source))
    out = [STREAM_README.format(config=CONFIG_HEADER, flags=" ".join(flags)), "## Macros in the config header", ""]
    out += ["| macro | value | meaning |", "|---|---|---|"]
    for name, doc in MACRO_DOC.items():
        value = macros.get(name, "(undefined)")
        out.append(f"| `{name}` | {value if value is not None else '(defined)'} | {doc} |")
    out += [f"| `CLR_CHANNELS` | (defined) | {CHANNELS_DOC} |", "", "## stream.cl", ""]
    out += [f"Kernels outside the unit macros: {entries}.", "", "```", header_comment(source), "```", "", TOOLCHAINS]
    return "\n".join(out)


def readme(settings: RenderSettings, folder: Path) -> str:
    """The README.md of an export in `folder` (the sources must already be there)."""
    macros, flags = config_macros(settings)
    out = [
        "# clreflect kernels for offline OpenCL C compilers",
        "",
        "Exported by `clreflect export-kernels`. Every `.cl` file is one pipeline stage and",
        "compiles on its own; `common/*.h` are shared headers they include;",
        f"`{CONFIG_HEADER}` fixes the knob values (each `.cl` file includes it first).",
        "",
        "Compile each file separately with:",
        "",
        "```",
        f"{' '.join(flags)} -I <this folder>",
        "```",
        "",
        "for example `aoc -I . -cl-std=CL1.2 raster.cl` or, with clang's front end,",
        "`clang -x cl -cl-std=CL1.2 -target spir -Xclang -finclude-default-header -fsyntax-only -I . raster.cl`.",
        "",
        "The host runs the stages in this order each frame: "
        + " -> ".join(STAGE_FILES)
        + " (vertex, setup, bin and raster once over all views: the",
        "main camera and six faces per cube map; shade once per cube map and once for the main view).",
        "Buffer row layouts are in `common/layout.h`. A host must plan tiles and bins with the same",
        "`CLR_TILE_LOG2` and `CLR_BIN_TILES_LOG2` as these kernels (clreflect's host: "
        "`clreflect/host/layout.py`, `plan_frame`).",
        "",
        "## Macros in the config header",
        "",
        "| macro | value | meaning |",
        "|---|---|---|",
    ]
    for name, doc in MACRO_DOC.items():
        value = macros.get(name, "(undefined)")
        out.append(f"| `{name}` | {value if value is not None else '(defined)'} | {doc} |")
    others = {k: v for k, v in file_defaults(folder).items() if k not in MACRO_DOC}
    if others:
        out += [
            "",
            "Other macros keep the defaults written in the files (override with `-D` if needed):",
            "",
            "| macro | default | files |",
            "|---|---|---|",
        ]
        out += [f"| `{name}` | {value} | {', '.join(files)} |" for name, (value, files) in sorted(others.items())]
    out += [
        "",
        "## What each kernel consumes and produces",
        "",
        "From each file's header comment (element type x count, coordinate space, knobs).",
        "",
    ]
    for stage, filename in STAGE_FILES.items():
        source = (folder / filename).read_text()
        entries = ", ".join(f"`{k}` (work-group size `{wg}`)" for k, wg in kernel_entries(source))
        out += [f"### {stage}: `{filename}`", "", f"Kernels: {entries}.", "", "```", header_comment(source), "```", ""]
    out.append(TOOLCHAINS)
    return "\n".join(out)


def export_kernels(folder, settings: RenderSettings, pipeline: str = "ndrange") -> list:
    """Writes the sources of the `pipeline` form ("ndrange": one file per stage; "stream": the
    one streaming program), the common headers, the config header and README.md to `folder`.

    Returns the written paths. The folder is created if needed; files of earlier exports
    with the same names are replaced.
    """
    if pipeline not in PIPELINE_FILES:
        raise SceneError(f"--pipeline: must be one of {', '.join(PIPELINE_FILES)}, got {pipeline!r}")
    if not isinstance(settings, RenderSettings):
        raise SceneError(f"settings: expected RenderSettings, got {type(settings).__name__}")
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise SceneError(f"{folder}: exists and is not a folder")
    source_dir = kernels_dir()
    (folder / "common").mkdir(parents=True, exist_ok=True)
    written = []
    for filename in PIPELINE_FILES[pipeline]:
        path = folder / filename
        path.write_text(_with_config_include((source_dir / filename).read_text()))
        written.append(path)
    for header in sorted((source_dir / "common").glob("*.h")):
        path = folder / "common" / header.name
        shutil.copyfile(header, path)
        written.append(path)
    config = folder / CONFIG_HEADER
    config.write_text(config_header(settings, pipeline))
    written.append(config)
    notes = folder / "README.md"
    notes.write_text(stream_readme(settings, folder) if pipeline == "stream" else readme(settings, folder))
    written.append(notes)
    return written
