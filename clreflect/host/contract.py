"""The host/device contract, declared once as data.

Everything that crosses between the host and the kernels, or between two stages, is
declared here and nowhere else: the tables' rows and fields, the named constants, every
buffer (element type, count formula, producer, consumers), the counter and statistics
slots, every kernel's name, file and argument list, the `-D` knobs with their defaults,
and the size limits. From it come

* `kernels/common/layout.h` (generated, checked in, plain C: `python -m
  clreflect.host.contract --write-header`; a test fails when it is stale),
* the pipeline's buffer plan (`frame_buffers`) and the stage wrappers' argument lists
  (`KERNELS`, bound by name),
* the one traffic model (`frame_traffic`) that both the bench's counts and the FPGA
  model's bandwidth use.

Pure Python (no pyopencl, no NumPy), so that the bench, the FPGA model and the tests read it
without a device. docs/contract.md explains it in prose.
"""

from __future__ import annotations

import argparse
import functools
import sys
from dataclasses import dataclass, fields
from pathlib import Path

# ----------------------------------------------------------------------------- limits

# Kernels index every buffer with 32-bit signed ints (OpenCL C `int`, as an FPGA datapath
# wants), and some indices run a little past a count before a bound stops them (the four
# record lanes and a chunk's end in bin.cl, look-ahead prefetches): every element count and
# every counter stays below this, 2^16 short of 2^31, so no int index can wrap.
INDEX_LIMIT = 2**31 - 2**16

# setup.cl clips a triangle to at most CLR_MAX_POLY = 8 vertices and fans it into at most 6
# pieces: the first keeps its slot, the other 5 are counted in counters[0] (a 32-bit atomic).
MAX_APPENDED_PER_TRIANGLE = 5

# Zero texels after the last texture: shade's texel runs (common/texture.h) load 16 texels
# from a multiple of 4 at or below a tap, so they may reach 15 texels past the last one.
TEXEL_RUN_SPARE = 16


class SizeLimitError(ValueError):
    """A buffer or counter whose element count would pass `INDEX_LIMIT`."""

    def __init__(self, name: str, count: int, itemsize: int):
        self.name, self.count, self.itemsize = name, int(count), int(itemsize)
        super().__init__(
            f"buffer {name!r} needs {self.count} elements ({self.count * self.itemsize} bytes), "
            f"past the {INDEX_LIMIT} that the kernels' 32-bit indices address"
        )


def check_count(name: str, count: int, itemsize: int) -> int:
    """`count` (Python int: no wrap), or SizeLimitError when a 32-bit index could not reach it."""
    count = int(count)
    if count < 0 or count > INDEX_LIMIT:
        raise SizeLimitError(name, count, itemsize)
    return count


def grown_capacity(needed: int, headroom: float, spare: int, limit: int = INDEX_LIMIT) -> int:
    """A capacity for `needed` entries with headroom (needed * headroom + spare), at most
    `limit` (callers check that `needed` itself fits)."""
    return min(int(needed * headroom) + spare, limit)


# ----------------------------------------------------------------------------- tables


@dataclass(frozen=True)
class Row:
    """Rows [index, index + span) of a per-item block of a table."""

    name: str
    index: int
    meaning: str
    span: int = 1


@dataclass(frozen=True)
class Table:
    """A buffer of float4 / int4 rows, `rows` of them per `per` (never structs, never 3-vectors)."""

    buffer: str
    prefix: str
    per: str
    rows: tuple

    @property
    def num_rows(self) -> int:
        return max(r.index + r.span for r in self.rows)


TABLES = (
    Table(
        "objects",
        "OBJ",
        "object",
        (
            Row("WORLD_FROM_MODEL", 0, "rows 0..2: world_from_model (row-major 3x4 affine, world space)", 3),
            Row("NORMAL_FROM_MODEL", 3, "rows 3..5: inverse-transpose of the 3x3 part", 3),
            Row("COLOR", 6, "rgb = C_d = C_a, w = shininess n"),
            Row("EMISSIVE", 7, "rgb = C_emissive, w = reflectivity k"),
            Row("SPECULAR", 8, "rgb = C_s, w unused"),
            Row("PROBE", 9, "xyz = capture centre B' (world), w = h or sphere radius"),
            Row("BOX_MIN", 10, "xyz = box proxy minimum (world)"),
            Row("BOX_MAX", 11, "xyz = box proxy maximum (world)"),
            Row("BOUNDS_MIN", 12, "xyz = minimum of the object's world-space bounding box (widened by rounding)"),
            Row("BOUNDS_MAX", 13, "xyz = its maximum"),
            Row("ORIENTED_MIN", 14, "xyz = minimum of its box in q = N^T (world - translation), N = NORMAL_FROM_MODEL"),
            Row("ORIENTED_MAX", 15, "xyz = its maximum (an oriented box, widened by rounding)"),
        ),
    ),
    Table(
        "object_flags",
        "OFL",
        "object",
        (
            Row("SHADING", 0, "x = specular model, y = cull mode, z = color texture, w = emissive texture (-1: none)"),
            Row("CUBE", 1, "x = cube-map index (-1: none), y = method, z = face size, w = first texel"),
            Row("TRACE", 2, "x = 1 where no reflected ray can hit the object itself (convex), y, z, w unused"),
        ),
    ),
    Table(
        "views",
        "VIEW",
        "view",
        (
            Row("CLIP_FROM_WORLD", 0, "rows 0..3", 4),
            Row("VIEW_FROM_WORLD", 4, "rows 4..6: rigid 3x4, for the paper's view-space lookup", 3),
            Row("EYE", 7, "xyz = eye (world), w = 1/far"),
            Row("PROJ", 8, "x = clip_from_view[0][0], y = [1][1] (for pixel rays)"),
        ),
    ),
    Table(
        "view_info",
        "VINFO",
        "view",
        (
            Row("SIZE", 0, "x = width, y = height, z = excluded object (-1 none), w = first pixel"),
            Row("TILES", 1, "x = tiles across, y = tiles down, z = first tile, w = 0 (unused)"),
        ),
    ),
)
TABLE = {t.buffer: t for t in TABLES}


def rows(buffer: str, *names: str) -> tuple:
    """The indices of rows `names` of table `buffer` ("ROWS": rows per item)."""
    table = TABLE[buffer]
    index = {r.name: r.index for r in table.rows}
    return tuple(table.num_rows if n == "ROWS" else index[n] for n in names)


# Named values stored in table fields: (group comment, ((name, value), ...)).
CONSTANTS = (
    ("object_flags SHADING.x", (("SPECULAR_PHONG", 0), ("SPECULAR_BLINN", 1))),
    ("object_flags SHADING.y", (("CULL_BACK", 0), ("CULL_NONE", 1))),
    (
        "object_flags CUBE.y",
        (
            ("METHOD_CLASSIC", 0),
            ("METHOD_PAPER", 1),
            ("METHOD_SPHERE", 2),
            ("METHOD_BOX", 3),
            ("METHOD_DEPTH", 4),
            ("METHOD_TRACED", 5),
            ("METHOD_HYBRID", 6),
        ),
    ),
    ("tex_table w: flag bits", (("TEX_NEAREST", 1), ("TEX_CLAMP", 2))),
    (
        "reflect.cl: main-view pixels per run of a row that one work-item counts (a power of two)",
        (("REFLECT_RUN", 64),),
    ),
    (
        "trace_flag: 0 none, TRACE_RAY traverse, TRACE_HINT + t: test cube-map texel t's triangle first",
        (("TRACE_RAY", 1), ("TRACE_HINT", 2)),
    ),
)
CONSTANT = {name: value for _, group in CONSTANTS for name, value in group}
SPECULAR_MODEL = {"phong": CONSTANT["SPECULAR_PHONG"], "blinn": CONSTANT["SPECULAR_BLINN"]}
CULL_MODE = {"back": CONSTANT["CULL_BACK"], "none": CONSTANT["CULL_NONE"]}
METHOD = {
    m: CONSTANT[f"METHOD_{m.upper()}"] for m in ("classic", "paper", "sphere", "box", "depth", "traced", "hybrid")
}


@dataclass(frozen=True)
class Slot:
    """One int slot of a small shared buffer (counters, stats)."""

    name: str
    index: int
    macro: str
    producer: str
    meaning: str


COUNTERS = (
    Slot(
        "appended_pieces",
        0,
        "COUNTER_APPENDED",
        "setup",
        "clipped pieces appended after the num_views * num_tris slots, counted also past max_extra "
        "(at most MAX_APPENDED_PER_TRIANGLE per triangle and view); the host grows max_extra from it",
    ),
)
STATS = (
    Slot("sphere_misses", 0, "STAT_SPHERE_MISS", "shade", "sphere-proxy lookups whose ray missed the sphere"),
    Slot("box_misses", 1, "STAT_BOX_MISS", "shade", "box-proxy lookups whose ray missed the box"),
    Slot(
        "depth_escapes",
        2,
        "STAT_DEPTH_ESCAPE",
        "shade",
        "depth marches that found no crossing (the box proxy's lookup is used)",
    ),
    Slot(
        "traced_pixels",
        3,
        "STAT_TRACED",
        "reflect",
        "main-view pixels whose reflected ray the traversal takes (every mirror pixel of a traced object, "
        "the pixels of a hybrid one whose march or hint gave no answer)",
    ),
    Slot(
        "trace_candidates",
        4,
        "STAT_TRACE_CANDIDATES",
        "shade",
        "main-view pixels of traced and hybrid reflectors (traced_pixels' share of them is traced_fraction)",
    ),
    Slot(
        "hinted_pixels",
        5,
        "STAT_HINTED",
        "reflect",
        "hybrid pixels whose reflected ray hits the triangle the cube faces show where the march stopped: "
        "answered by one ray-triangle test, without a traversal",
    ),
)
STAT_NAMES = tuple(s.name for s in STATS)

# The streaming form (kernels/stream.cl): its replicated stages have at most this many units.
STREAM_MAX_UNITS = 4


def _unit_slots(first: int, name: str, macro: str, producer: str, meaning: str) -> tuple:
    return tuple(
        Slot(f"{name}_{u}", first + u, f"{macro}" if u == 0 else f"{macro}_{u}", producer, f"unit {u}: {meaning}")
        for u in range(STREAM_MAX_UNITS)
    )


# What each kernel of one streaming launch did, counted by the kernel itself: the host checks
# the bin's capacities with them, the FPGA model's per-kernel work and channel traffic are
# tested against them (tests/fpga/test_stream_model.py).
STREAM_COUNTS = (
    Slot("vertices", 0, "SCOUNT_VERTICES", "stream_vertex", "vertices transformed"),
    Slot("triangles", 1, "SCOUNT_TRIANGLES", "stream_vertex", "triangles (one per view) sent to setup"),
    *_unit_slots(2, "setup_triangles", "SCOUNT_SETUP_TRIANGLES", "stream_setup", "triangles received"),
    *_unit_slots(6, "setup_pieces", "SCOUNT_SETUP_PIECES", "stream_setup", "pieces sent to bin"),
    Slot("bin_pieces", 10, "SCOUNT_BIN_PIECES", "stream_bin", "pieces received, also past max_records"),
    Slot("bin_entries", 11, "SCOUNT_BIN_ENTRIES", "stream_bin", "tile-list entries, also past tile_capacity"),
    Slot("bin_most", 12, "SCOUNT_BIN_MOST", "stream_bin", "the most entries of one tile"),
    *_unit_slots(13, "raster_tiles", "SCOUNT_RASTER_TILES", "stream_raster", "tiles rasterized"),
    *_unit_slots(17, "raster_records", "SCOUNT_RASTER_RECORDS", "stream_raster", "records rasterized"),
    *_unit_slots(21, "raster_rows", "SCOUNT_RASTER_ROWS", "stream_raster", "tile rows sent to shade"),
    *_unit_slots(25, "shade_rows", "SCOUNT_SHADE_ROWS", "stream_shade", "tile rows received"),
    *_unit_slots(29, "shade_runs", "SCOUNT_SHADE_RUNS", "stream_shade", "runs of CLR_SHADE_LANES pixels shaded"),
    Slot("output_runs", 33, "SCOUNT_OUTPUT_RUNS", "stream_output", "runs encoded to sRGB"),
)
STREAM_COUNT_NAMES = tuple(s.name for s in STREAM_COUNTS)


# ----------------------------------------------------------------------------- buffers

# Bytes of each element type a buffer may hold (OpenCL C names, as in the kernels).
ITEMSIZE = {
    "float4": 16,
    "int4": 16,
    "long4": 32,
    "float2": 8,
    "float": 4,
    "int": 4,
    "uint": 4,
    "uchar": 1,
    "ulong": 8,
    "long": 8,
}


@dataclass(frozen=True)
class Buffer:
    """A device buffer: `count` elements of `dtype` (a formula over `Sizes` fields)."""

    name: str
    dtype: str
    count: str
    producer: str
    consumers: tuple
    meaning: str

    @property
    def itemsize(self) -> int:
        return ITEMSIZE[self.dtype]

    def elements(self, sizes, names: dict | None = None) -> int:
        """The element count for `sizes` (`names`: its `formula_names()`, when the caller
        evaluates several buffers' counts)."""
        names = sizes.formula_names() if names is None else names
        return int(eval(_compiled_count(self.count), {"__builtins__": {}}, names))


@functools.lru_cache(maxsize=None)
def _compiled_count(count: str):
    """A buffer's count formula compiled once: every frame sizes its buffers, and compiling
    the formulas again each time cost the frame ~9 ms of host time before its first launch."""
    return compile(count, f"<count {count}>", "eval")


# One setup record is one piece of one triangle in one view, stored as five parallel arrays.
RECORD_FIELDS = ("rec_edge_a", "rec_edge_b", "rec_edge_c", "rec_bbox", "rec_depth")
# What an empty record slot gets (setup.cl write_empty): its box. An empty appended slot (a
# clipped piece that snaps to nothing, rare) also gets its view tag in rec_edge_b.
EMPTY_RECORD_FIELDS = ("rec_bbox",)

BUFFERS = (
    # Scene tables, uploaded by the host once per scene.
    Buffer("pos_model", "float4", "num_verts", "host", ("vertex",), "model-space positions, w unused"),
    Buffer("nrm_model", "float4", "num_verts", "host", ("vertex",), "model-space unit normals, w unused"),
    Buffer("uvs", "float2", "num_verts", "host", ("shade",), "texture coordinates, (0, 0) bottom-left"),
    Buffer("vert_object", "int", "num_verts", "host", ("vertex",), "each vertex's object"),
    Buffer("tris", "int4", "num_tris", "host", ("setup", "shade"), "(i0, i1, i2, object), counter-clockwise front"),
    Buffer("objects", "float4", "num_objects * OBJ_ROWS", "host", ("vertex", "shade"), "table `objects`"),
    Buffer("object_flags", "int4", "num_objects * OFL_ROWS", "host", ("setup", "shade"), "table `object_flags`"),
    Buffer(
        "lights",
        "float4",
        "1 + 2 * num_lights",
        "host",
        ("shade",),
        "row 0: ambient rgb; then per light (position, w = 1) and (colour, w unused)",
    ),
    Buffer(
        "tex_table",
        "int4",
        "max(num_textures, 1)",
        "host",
        ("shade",),
        "per texture (first texel, width, height, TEX_* flags)",
    ),
    Buffer(
        "texels",
        "float4",
        "num_texels + TEXEL_RUN_SPARE",
        "host",
        ("shade",),
        "every texture's linear rgb texels, rows from the top, then TEXEL_RUN_SPARE zero texels",
    ),
    Buffer(
        "tex_mips",
        "float4",
        "max(num_tex_mip_texels, 1)",
        "host",
        ("shade", "samples"),
        "levels 1.. of each texture's mip chain (texture_filter trilinear), from its texels first texel on, "
        "then TEXEL_RUN_SPARE zero texels",
    ),
    Buffer(
        "env_texels",
        "float4",
        "max(env_texels, 1)",
        "host",
        ("shade",),
        "the static environment cube map, 6 faces of env_size^2, bottom row first",
    ),
    # Frame plan, uploaded by the host once per scene size (views also on a camera move).
    Buffer("views", "float4", "num_views * VIEW_ROWS", "host", ("vertex", "raster", "shade"), "table `views`"),
    Buffer(
        "view_info",
        "int4",
        "num_views * VINFO_ROWS",
        "host",
        ("setup", "bin", "raster", "shade"),
        "table `view_info`",
    ),
    Buffer(
        "tile_info", "int4", "num_tiles", "host", ("raster",), "per tile (view, first pixel column, first pixel row, 0)"
    ),
    Buffer(
        "setup_groups",
        "int4",
        "max(num_setup_groups, 1)",
        "host",
        ("setup",),
        "per setup work-group (view, first triangle, end triangle, 0): a view's triangles without its"
        " excluded object, view by view",
    ),
    Buffer(
        "bin_info",
        "int4",
        "num_bins",
        "host",
        ("bin",),
        "per bin of BIN_TILES x BIN_TILES tiles of one view (view, first tile column, first tile row, 0)",
    ),
    # Per-frame buffers, written by the stages.
    Buffer("pos_world", "float4", "num_verts", "vertex", ("shade",), "world-space positions, w = 1"),
    Buffer("nrm_world", "float4", "num_verts", "vertex", ("shade",), "world-space unit normals, w = 0"),
    Buffer(
        "pos_clip", "float4", "num_views * num_verts", "vertex", ("setup", "shade"), "clip-space positions, view-major"
    ),
    Buffer(
        "rec_edge_a",
        "int4",
        "num_records",
        "setup",
        ("raster",),
        "(A0, A1, A2, tri_id): edge functions' x coefficients, fixed point",
    ),
    Buffer(
        "rec_edge_b",
        "int4",
        "num_records",
        "setup",
        ("bin", "raster"),
        "(B0, B1, B2, view): edge functions' y coefficients",
    ),
    Buffer(
        "rec_edge_c",
        "long4",
        "num_records",
        "setup",
        ("raster",),
        "(C0, C1, C2, 0): values at pixel (0, 0)'s centre, fill-rule bias folded in",
    ),
    Buffer(
        "rec_bbox",
        "int4",
        "num_records",
        "setup",
        ("bin", "raster"),
        "(x0, y0, x1, y1) covered pixels, inclusive, clipped to the viewport; x0 > x1: an empty slot",
    ),
    Buffer(
        "rec_depth",
        "float4",
        "num_records",
        "setup",
        ("raster",),
        "(a, b, c, 0): 1/w at pixel (i, j)'s centre = a*i + b*j + c",
    ),
    Buffer("counters", "int", "len(COUNTERS)", "setup", ("bin", "host"), "the COUNTER_* slots"),
    Buffer(
        "setup_empty",
        "int",
        "max(setup_work_items, 1)",
        "setup",
        ("setup",),
        "per setup work-item of the lane path (setup_lanes > 1): 1 where every slot it set up when last"
        " launched holds the empty box, so that its boxes are not stored again while they stay empty;"
        " 0 unknown (zeroed with the boxes)",
    ),
    Buffer(
        "chunk_bbox",
        "int4",
        "num_views * num_chunks",
        "bin",
        ("bin",),
        "joint bounding box of each run of BIN_CHUNK records of a view",
    ),
    Buffer("bin_entries", "ulong", "num_bins", "bin", ("bin",), "tile-list entries each bin needs"),
    Buffer(
        "bin_first",
        "long",
        "num_bins + 1",
        "bin",
        ("bin", "host"),
        "each bin's first entry (prefix sum of bin_entries); [num_bins] = the entries the frame needs",
    ),
    Buffer("tile_offset", "int", "num_tiles", "bin", ("raster",), "each tile's first entry in tile_tris"),
    Buffer("tile_count", "int", "num_tiles", "bin", ("raster",), "each tile's entries (0 where its bin did not fit)"),
    Buffer("tile_tris", "int", "pool_capacity", "bin", ("raster",), "record indices, the tiles' lists in bin order"),
    Buffer(
        "vis_id",
        "int",
        "num_pixels",
        "raster",
        ("shade", "host"),
        "per pixel of every view, row-major from the view's first pixel: nearest triangle, -1 empty",
    ),
    Buffer(
        "vis_samples",
        "int",
        "main_samples",
        "samples",
        ("samples",),
        "main view with samples > 1: nearest triangle at each sample, sample-major (s * main_pixels + p), -1 empty",
    ),
    Buffer("stats", "int", "len(STATS)", "shade", ("host",), "the STAT_* slots"),
    Buffer(
        "cube_texels",
        "float4",
        "num_cube_texels",
        "shade",
        ("shade", "host"),
        "the reflectors' cube maps: rgb linear, w = distance from the capture centre",
    ),
    Buffer(
        "cube_mips",
        "float4",
        "num_cube_mip_texels",
        "cubemip",
        ("cubemip", "shade", "host"),
        "levels 1.. of each cube map's mip chain (cube_filter trilinear), from its cube_texels first texel on",
    ),
    Buffer("unused_out", "float4", "1", "host", ("shade",), "the main view's stand-in for shade's float4 `out`"),
    Buffer(
        "rgb",
        "float",
        "3 * round_up(main_pixels, 16)",
        "shade",
        ("output", "host"),
        "main view linear rgb, packed (padding zeroed once by the host)",
    ),
    Buffer("distance", "float", "round_up(main_pixels, 4)", "shade", ("host",), "main view eye-to-surface distance"),
    Buffer("srgb", "uchar", "3 * round_up(main_pixels, 16)", "output", ("host",), "main view 8-bit sRGB, packed"),
    # Ray tracing (scenes with traced or hybrid reflectors; one element otherwise).
    Buffer("bvh_bounds", "float4", "2", "host", ("bvh",), "(lo, hi) of the world-space vertices, for Morton codes"),
    Buffer("bvh_keys", "uint", "max(sort_keys, 1)", "bvh", ("bvh",), "Morton codes of the triangles, sorted"),
    Buffer("bvh_values", "int", "max(sort_keys, 1)", "bvh", ("bvh",), "the triangle of each sorted key"),
    Buffer("bvh_keys_swap", "uint", "max(sort_keys, 1)", "bvh", ("bvh",), "the radix passes' other key buffer"),
    Buffer("bvh_values_swap", "int", "max(sort_keys, 1)", "bvh", ("bvh",), "the radix passes' other value buffer"),
    Buffer(
        "radix_counts",
        "int",
        "max(radix_digits * radix_groups, 1)",
        "bvh",
        ("bvh",),
        "one radix pass's key counts per digit and block of keys, digit-major",
    ),
    Buffer(
        "radix_offsets",
        "int",
        "radix_digits * radix_groups + 1",
        "bvh",
        ("bvh",),
        "radix_counts' exclusive prefix sums, then their total",
    ),
    Buffer(
        "bvh_tri_v",
        "float4",
        "3 * max(num_keys, 1)",
        "bvh",
        ("trace",),
        "the sorted triangles' world-space vertices, three per slot; w: 1 where back faces are culled, then 1 "
        "for a triangle (0: padding)",
    ),
    Buffer("bvh_tri_id", "int", "max(num_keys, 1)", "bvh", ("trace",), "each slot's triangle, -1 padding"),
    Buffer(
        "bvh_lo",
        "float4",
        "2 * max(num_leaves, 1)",
        "bvh",
        ("bvh", "trace"),
        "node box minima, implicit tree: root 1, children 2n and 2n + 1, leaves from num_leaves",
    ),
    Buffer("bvh_hi", "float4", "2 * max(num_leaves, 1)", "bvh", ("bvh", "trace"), "node box maxima"),
    Buffer(
        "ray_counts",
        "int",
        "max(ray_runs, 1)",
        "reflect",
        ("reflect",),
        "per run of REFLECT_RUN main-view pixels along a row: its pixels to trace",
    ),
    Buffer(
        "ray_offsets",
        "int",
        "ray_runs + 1",
        "reflect",
        ("reflect", "host"),
        "ray_counts' exclusive prefix sums (each run's first ray slot), then the rays' total",
    ),
    Buffer(
        "ray_origin",
        "float4",
        "max(num_rays, 1)",
        "reflect",
        ("trace", "reflect"),
        "per traced ray (a dense list, up to a ray per main-view pixel): world-space origin, w = its weight (0: done)",
    ),
    Buffer(
        "ray_dir",
        "float4",
        "max(num_rays, 1)",
        "reflect",
        ("trace", "reflect"),
        "unit world-space direction, w = 1 where ray_hit already holds the first hit (a verified hint)",
    ),
    Buffer("ray_pixel", "int", "max(num_rays, 1)", "reflect", ("reflect",), "the main-view pixel of each traced ray"),
    Buffer("ray_hit", "float4", "max(num_rays, 1)", "trace", ("reflect",), "(u, v, t, 0) of each ray's nearest hit"),
    Buffer("ray_hit_id", "int", "max(num_rays, 1)", "trace", ("reflect",), "each ray's hit triangle, -1 none"),
    Buffer(
        "trace_accum",
        "float4",
        "max(num_rays, 1)",
        "reflect",
        ("reflect",),
        "per traced ray: rgb gathered along it, w = its pixel's reflectivity",
    ),
    Buffer(
        "trace_flag",
        "int",
        "max(num_rays, 1)",
        "shade",
        ("reflect",),
        "per main-view pixel of a traced or hybrid reflector: TRACE_RAY, or TRACE_HINT + the cube-map texel "
        "where a hybrid pixel's march stopped (zeroed when read)",
    ),
    Buffer(
        "stream_counts",
        "int",
        "len(STREAM_COUNTS)",
        "stream",
        ("host",),
        "the SCOUNT_* slots: the streaming form's per-kernel item counts",
    ),
)
BUFFER = {b.name: b for b in BUFFERS}
RECORD_BYTES = sum(BUFFER[n].itemsize for n in RECORD_FIELDS)
EMPTY_RECORD_BYTES = sum(BUFFER[n].itemsize for n in EMPTY_RECORD_FIELDS)
SCENE_BUFFERS = (
    "pos_model",
    "nrm_model",
    "uvs",
    "vert_object",
    "tris",
    "objects",
    "object_flags",
    "lights",
    "tex_table",
    "texels",
    "tex_mips",
    "env_texels",
    "bvh_bounds",
)
# The scene tables uploaded whole; texels and their mip chains are written through a map
# (host/pipeline.py).
WHOLE_SCENE_BUFFERS = tuple(name for name in SCENE_BUFFERS if name not in ("texels", "tex_mips"))
PLAN_BUFFERS = ("views", "view_info", "setup_groups", "tile_info", "bin_info")
FRAME_BUFFERS = tuple(b.name for b in BUFFERS if b.name not in SCENE_BUFFERS + PLAN_BUFFERS)


def round_up(n: int, multiple: int) -> int:
    return -(-max(int(n), 1) // multiple) * multiple


@dataclass(frozen=True)
class Sizes:
    """The named sizes the buffer counts and the traffic model are written in.

    Attributes
    ----------
    num_verts, num_tris : scene vertices and triangles.
    num_views : main camera + 6 per cube map.
    pixels : pixels of all views; main_pixels : those of the main camera.
    num_tiles, num_bins : raster tiles and binning work-items over all views.
    tile_entries : tile-list entries the frame needed (`stats['tile_entries']`).
    clipped_pieces : clipped pieces appended (`stats['clipped_pieces']`).
    live_records : records that cover pixels (None: every record, an upper bound).
    num_objects, num_lights, num_textures, num_texels, env_texels, cube_sizes : the scene's
        tables (cube_sizes: each reflector's face size, in launch order).
    max_extra, pool_capacity : the pipeline's capacities (default: what the frame needed).
    chunk_log2 : RenderSettings.bin_chunk_log2.
    num_keys, num_rays : the BVH's key slots (a power of two) and the traced rays per bounce
        (0: the frame traces nothing); bvh_tris : the triangles the BVH holds (None: num_tris;
        fewer where a lone convex hybrid reflector's own are left out); bvh_leaf, radix_bits,
        max_bounces : the settings of those names; radix_block : keys per radix-sort work-group (wg_bvh x radix_run).
    ray_runs : runs of REFLECT_RUN main-view pixels along rows that reflect.cl counts (0: the
        frame traces nothing); traced_rays : the rays traversed (`stats['traced_pixels']`; None:
        one per main-view pixel, an upper bound); hinted_rays : hybrid's rays answered by
        their hint instead (`stats['hinted_pixels']`), which reflect makes and lights too.
    cube_mips : whether the cube maps get mip chains (RenderSettings.cube_filter "trilinear").
    tex_mips : whether the textures get mip chains (RenderSettings.texture_filter "trilinear").
    samples : samples per main-view pixel (RenderSettings.samples).
    num_setup_groups : rows of `setup_groups` (setup's work-groups over all views).
    setup_work_items : setup's work-items over all views (num_setup_groups x wg_setup).
    setup_slots : (view, triangle) pairs setup works on, every view's triangles less its
        excluded object's (None: every slot, an upper bound).
    clip_slots : (view, vertex) pairs whose clip position vertex writes, every view's vertices
        less its excluded object's (None: every view's every vertex, an upper bound).
    """

    num_verts: int
    num_tris: int
    num_views: int
    pixels: int
    main_pixels: int
    num_tiles: int
    num_bins: int
    tile_entries: int
    clipped_pieces: int
    live_records: int | None = None
    num_objects: int = 1
    num_lights: int = 1
    num_textures: int = 0
    num_texels: int = 0
    env_texels: int = 0
    cube_sizes: tuple = ()
    max_extra: int | None = None
    pool_capacity: int | None = None
    chunk_log2: int = 6
    num_keys: int = 0
    num_rays: int = 0
    bvh_tris: int | None = None
    bvh_leaf: int = 4
    radix_bits: int = 6
    radix_block: int = 1024
    max_bounces: int = 0
    ray_runs: int = 0
    traced_rays: int | None = None
    hinted_rays: int = 0

    @property
    def num_leaves(self) -> int:
        return self.num_keys // self.bvh_leaf

    @property
    def sort_keys(self) -> int:
        """Keys the radix sort orders: one per triangle of the BVH where the frame traces."""
        if not self.num_keys:
            return 0
        return self.num_tris if self.bvh_tris is None else self.bvh_tris

    @property
    def radix_digits(self) -> int:
        return 1 << self.radix_bits

    @property
    def radix_groups(self) -> int:
        return -(-self.sort_keys // self.radix_block)

    cube_mips: bool = False
    tex_mips: bool = False
    samples: int = 1
    num_setup_groups: int = 0
    setup_work_items: int = 0
    setup_slots: int | None = None
    clip_slots: int | None = None

    @property
    def num_records(self) -> int:
        extra = self.clipped_pieces if self.max_extra is None else self.max_extra
        return self.num_views * self.num_tris + extra

    @property
    def num_chunks(self) -> int:
        return -(-self.num_tris >> self.chunk_log2)

    @property
    def num_cube_texels(self) -> int:
        return sum(6 * s * s for s in self.cube_sizes)

    @property
    def num_cube_mip_texels(self) -> int:
        """cube_mips' texels: each chain lies in its cube map's own span (less than a third of it
        is used), so that it starts at the cube map's first texel (common/cubemip.h)."""
        return self.num_cube_texels if self.cube_mips else 0

    @property
    def cube_mip_texels_written(self) -> int:
        """Texels the mip chains' levels hold (what the mip stage writes)."""
        if not self.cube_mips:
            return 0
        total = 0
        for size in self.cube_sizes:
            while size > 1 and size % 2 == 0:
                size //= 2
                total += 6 * size * size
        return total

    @property
    def num_tex_mip_texels(self) -> int:
        """tex_mips' texels: each texture's chain lies in its own level-0 span (common/texture.h),
        then the spare texels of the texel runs."""
        return self.num_texels + TEXEL_RUN_SPARE if self.tex_mips and self.num_texels else 0

    def formula_names(self) -> dict:
        names = {f.name: getattr(self, f.name) for f in fields(self)}
        names.update(
            num_records=self.num_records,
            num_chunks=self.num_chunks,
            num_pixels=self.pixels,
            num_cube_texels=self.num_cube_texels,
            num_leaves=self.num_leaves,
            sort_keys=self.sort_keys,
            radix_digits=self.radix_digits,
            radix_groups=self.radix_groups,
            num_cube_mip_texels=self.num_cube_mip_texels,
            num_tex_mip_texels=self.num_tex_mip_texels,
            main_samples=self.main_pixels * self.samples if self.samples > 1 else 0,
            pool_capacity=self.tile_entries if self.pool_capacity is None else self.pool_capacity,
            TEXEL_RUN_SPARE=TEXEL_RUN_SPARE,
            COUNTERS=COUNTERS,
            STATS=STATS,
            STREAM_COUNTS=STREAM_COUNTS,
            round_up=round_up,
            max=max,
            len=len,
        )
        names.update({f"{t.prefix}_ROWS": t.num_rows for t in TABLES})
        return names


# trace.cl visits at most this many nodes per ray (CLR_TRACE_STEPS).
TRACE_STEPS = 1 << 22


def bvh_num_keys(num_tris: int, leaf: int) -> int:
    """Key slots of the BVH over `num_tris` triangles: a power of two, at least one leaf
    (bvh.cl pads the slots past the triangles)."""
    return max(1 << max(int(num_tris) - 1, 0).bit_length(), leaf)


# Bits of bvh.cl's Morton codes: the radix sort's passes cover them, CLR_RADIX_BITS a pass.
MORTON_BITS = 30
# common/scan.h: one work-group of WG_SCAN work-items, each scanning at most SCAN_RUN counts.
WG_SCAN = 256
SCAN_RUN = 4096


def radix_shifts(radix_bits: int) -> range:
    """The low bit of each radix pass's digit, least significant first."""
    return range(0, MORTON_BITS, radix_bits)


def check_scan(what: str, num_counts: int) -> None:
    """ValueError when common/scan.h could not scan `num_counts` counts in one work-group."""
    if num_counts > WG_SCAN * SCAN_RUN:
        raise ValueError(f"{what}: {num_counts} counts to scan, past the {WG_SCAN * SCAN_RUN} one scan takes")


def check_bvh(num_tris: int, settings) -> None:
    """ValueError naming the knob when the BVH over `num_tris` triangles could not be built or
    walked with `settings` (RenderSettings): the radix sort's counts past one scan, the tree's
    depth past the stack (CLR_TRACE_STACK), or its nodes past CLR_TRACE_STEPS."""
    s = settings
    num_leaves = bvh_num_keys(num_tris, s.bvh_leaf) // s.bvh_leaf
    radix_block = s.wg_bvh * s.radix_run
    check_scan("settings.radix_bits", (1 << s.radix_bits) * -(-int(num_tris) // radix_block))
    depth = num_leaves.bit_length() - 1
    if depth > s.trace_stack:
        raise ValueError(
            f"settings.trace_stack: a BVH over {num_tris} triangles is {depth} levels deep, past {s.trace_stack}"
        )
    if 2 * num_leaves > TRACE_STEPS:
        raise ValueError(f"BVH of {num_leaves} leaves: past the {TRACE_STEPS // 2} that CLR_TRACE_STEPS walks")


def frame_buffers(sizes: Sizes) -> dict:
    """The per-frame buffers as name -> (itemsize, element count), checked against
    `INDEX_LIMIT` (SizeLimitError names the first that is past it)."""
    # setup.cl counts every appended piece in counters[0], also past max_extra: the most
    # it can reach must stay within 32-bit ints too.
    check_count("counters", MAX_APPENDED_PER_TRIANGLE * sizes.num_views * sizes.num_tris, 4)
    out, names = {}, sizes.formula_names()
    for name in FRAME_BUFFERS:
        buf = BUFFER[name]
        out[name] = (buf.itemsize, check_count(name, buf.elements(sizes, names), buf.itemsize))
    return out


# ----------------------------------------------------------------------------- kernels


@dataclass(frozen=True)
class Arg:
    """One kernel argument: a `__global` buffer (`ctype` the element type, `const` for
    inputs) or an `int` scalar. `name` is the parameter's name in the kernel and, for a
    buffer, the name of the buffer bound to it unless the wrapper binds another (shade's
    `cube_texels` and `out`, see host/stages.py)."""

    name: str
    ctype: str
    const: bool = False
    scalar: bool = False

    def signature(self) -> str:
        if self.scalar:
            return f"{self.ctype} {self.name}"
        return f"__global {'const ' if self.const else ''}{self.ctype} *restrict {self.name}"


def _inputs(*names):
    return tuple(Arg(n, BUFFER[n].dtype, const=True) for n in names)


def _outputs(*names):
    return tuple(Arg(n, BUFFER[n].dtype) for n in names)


def _ints(*names):
    return tuple(Arg(n, "int", scalar=True) for n in names)


def _floats(*names):
    return tuple(Arg(n, "float", scalar=True) for n in names)


@dataclass(frozen=True)
class Kernel:
    """A `__kernel` of stage `stage` (file `<stage>.cl`), its work-group-size macro (or a
    literal) and its arguments in order; with `units`, the copies `<name>_<u>` that one
    macro of the source generates, one per unit (`unit_kernel`)."""

    name: str
    stage: str
    work_group: str
    args: tuple
    units: str = ""  # a knob: the source defines name_0 .. name_<units - 1> from one macro

    @property
    def scalar_names(self) -> tuple:
        return tuple(a.name for a in self.args if a.scalar)


KERNELS = (
    Kernel(
        "transform_vertices",
        "vertex",
        "CLR_WG_VERTEX",
        _inputs("pos_model", "nrm_model", "vert_object", "objects", "views", "view_info")
        + _outputs("pos_world", "nrm_world", "pos_clip")
        + _ints("num_verts", "num_views"),
    ),
    Kernel(
        "setup_triangles",
        "setup",
        "CLR_WG_SETUP",
        _inputs("tris", "setup_groups", "pos_clip", "object_flags", "view_info")
        + _outputs("rec_edge_a", "rec_edge_b", "rec_edge_c", "rec_bbox", "rec_depth", "counters", "setup_empty")
        + _ints("num_tris", "num_verts", "num_views", "max_extra"),
    ),
    Kernel(
        "bound_chunks",
        "bin",
        "CLR_WG_BOUND",
        _inputs("rec_bbox") + _outputs("chunk_bbox") + _ints("num_tris", "num_chunks"),
    ),
    Kernel(
        "count_bins",
        "bin",
        "CLR_WG_BIN",
        _inputs("rec_bbox", "rec_edge_b", "chunk_bbox", "bin_info", "view_info", "counters")
        + _outputs("tile_count", "bin_entries")
        + _ints("num_bins", "num_tris", "num_views", "max_extra"),
    ),
    Kernel("scan_bins", "bin", "1", _inputs("bin_entries") + _outputs("bin_first") + _ints("num_bins")),
    Kernel(
        "write_bins",
        "bin",
        "CLR_WG_BIN",
        _inputs("rec_bbox", "rec_edge_b", "chunk_bbox", "bin_info", "view_info", "counters", "bin_first")
        + _outputs("tile_offset", "tile_count", "tile_tris")
        + _ints("num_bins", "num_tris", "num_views", "max_extra", "pool_capacity"),
    ),
    Kernel(
        "raster_tiles",
        "raster",
        "CLR_WG_RASTER",
        _inputs(
            "tile_info",
            "tile_offset",
            "tile_count",
            "tile_tris",
            "rec_edge_a",
            "rec_edge_b",
            "rec_edge_c",
            "rec_bbox",
            "rec_depth",
            "view_info",
            "views",
        )
        + _outputs("vis_id")
        + _ints("num_tiles"),
    ),
    Kernel(
        "shade_pixels",
        "shade",
        "CLR_WG_SHADE",
        _inputs(
            "vis_id",
            "tris",
            "pos_clip",
            "pos_world",
            "nrm_world",
            "uvs",
            "objects",
            "object_flags",
            "views",
            "view_info",
            "lights",
            "tex_table",
            "texels",
            "tex_mips",
            "env_texels",
            "cube_texels",
            "cube_mips",
        )
        + (Arg("out", "float4"),)
        + _outputs("rgb", "distance", "stats", "trace_flag")
        + _ints("num_verts", "num_lights", "env_size", "view_first", "out_offset", "reflect", "colors"),
    ),
    Kernel(
        "raster_samples",
        "samples",
        "CLR_WG_RASTER",
        _inputs(
            "tile_info",
            "tile_offset",
            "tile_count",
            "tile_tris",
            "rec_edge_a",
            "rec_edge_b",
            "rec_edge_c",
            "rec_bbox",
            "rec_depth",
            "view_info",
            "views",
        )
        + _outputs("vis_samples")
        + _ints("num_tiles"),
    ),
    Kernel(
        "resolve_samples",
        "samples",
        "CLR_WG_SHADE",
        _inputs(
            "vis_id",
            "vis_samples",
            "tris",
            "pos_clip",
            "pos_world",
            "nrm_world",
            "uvs",
            "objects",
            "object_flags",
            "views",
            "view_info",
            "lights",
            "tex_table",
            "texels",
            "tex_mips",
            "env_texels",
            "cube_texels",
            "cube_mips",
        )
        + _outputs("rgb", "stats")
        + _ints("num_lights", "env_size"),
    ),
    Kernel(
        "build_cube_mip",
        "cubemip",
        "CLR_WG_MIP",
        _inputs("cube_texels") + (Arg("cube_mips", "float4"),) + _ints("first_texel", "size", "level"),
    ),
    Kernel(
        "encode_output",
        "output",
        "CLR_WG_OUTPUT",
        (Arg("rgb", "float16", const=True), Arg("srgb", "uchar16")) + _ints("num_chunks"),
    ),
    Kernel(
        "morton_codes",
        "bvh",
        "CLR_WG_BVH",
        _inputs("tris", "pos_world", "bvh_bounds")
        + _outputs("bvh_keys", "bvh_values")
        + _ints("num_tris", "first_skipped", "num_skipped"),
    ),
    Kernel(
        "radix_count",
        "bvh",
        "CLR_WG_BVH",
        _inputs("bvh_keys") + _outputs("radix_counts") + _ints("num_keys", "shift", "num_groups"),
    ),
    Kernel(
        "radix_scan",
        "bvh",
        "CLR_WG_SCAN",
        _inputs("radix_counts") + _outputs("radix_offsets") + _ints("num_counts"),
    ),
    Kernel(
        "radix_scatter",
        "bvh",
        "CLR_WG_BVH",
        _inputs("bvh_keys", "bvh_values", "radix_offsets")
        + _outputs("bvh_keys_swap", "bvh_values_swap")
        + _ints("num_keys", "shift", "num_groups"),
    ),
    Kernel(
        "bvh_leaves",
        "bvh",
        "CLR_WG_BVH",
        _inputs("tris", "pos_world", "object_flags", "bvh_values")
        + _outputs("bvh_tri_v", "bvh_tri_id", "bvh_lo", "bvh_hi")
        + _ints("num_tris", "num_leaves"),
    ),
    Kernel("bvh_levels", "bvh", "CLR_WG_BVH", _outputs("bvh_lo", "bvh_hi") + _ints("level_first")),
    Kernel(
        "trace_nearest",
        "trace",
        "CLR_WG_TRACE",
        _inputs("ray_origin", "ray_dir", "bvh_lo", "bvh_hi", "bvh_tri_v", "bvh_tri_id")
        + _outputs("ray_hit", "ray_hit_id")
        + _ints("num_rays", "num_leaves"),
    ),
    Kernel("count_rays", "reflect", "CLR_WG_REFLECT", _inputs("view_info", "trace_flag") + _outputs("ray_counts")),
    Kernel(
        "scan_rays",
        "reflect",
        "CLR_WG_SCAN",
        _inputs("ray_counts") + _outputs("ray_offsets", "stats") + _ints("num_runs"),
    ),
    Kernel(
        "reflect_rays",
        "reflect",
        "CLR_WG_REFLECT",
        _inputs(
            "vis_id",
            "tris",
            "pos_clip",
            "pos_world",
            "nrm_world",
            "objects",
            "object_flags",
            "views",
            "view_info",
            "ray_offsets",
        )
        + _outputs("trace_flag", "ray_origin", "ray_dir", "ray_pixel", "trace_accum", "ray_hit", "ray_hit_id", "stats")
        + _ints("cube_first_pixel", "num_objects")
        + _floats("ray_offset"),
    ),
    Kernel(
        "shade_hits",
        "reflect",
        "CLR_WG_REFLECT",
        _inputs(
            "ray_hit",
            "ray_hit_id",
            "tris",
            "pos_world",
            "nrm_world",
            "uvs",
            "objects",
            "object_flags",
            "lights",
            "tex_table",
            "texels",
            "env_texels",
        )
        + _outputs("ray_origin", "ray_dir", "trace_accum")
        + _ints("num_rays", "num_lights", "env_size", "last_bounce")
        + _floats("ray_offset"),
    ),
    Kernel(
        "composite_rays",
        "reflect",
        "CLR_WG_REFLECT",
        _inputs("trace_accum", "ray_pixel") + _outputs("rgb") + _ints("num_rays"),
    ),
    # The streaming form (stream.cl): single-work-item kernels joined by channels.
    Kernel(
        "stream_vertex",
        "stream",
        "1",
        _inputs("pos_model", "nrm_model", "vert_object", "objects", "views", "tris")
        + _outputs("pos_world", "nrm_world", "pos_clip", "stream_counts")
        + _ints("num_verts", "num_tris", "view_first", "num_views"),
    ),
    Kernel(
        "stream_setup",
        "stream",
        "1",
        _inputs("object_flags", "view_info") + _outputs("stream_counts") + _ints("num_tris", "num_views"),
        units="CLR_STREAM_SETUP_UNITS",
    ),
    Kernel(
        "stream_bin",
        "stream",
        "1",
        _inputs("view_info")
        + _outputs("rec_edge_a", "rec_edge_b", "rec_edge_c", "rec_bbox", "rec_depth", "tile_count", "tile_tris")
        + _outputs("stream_counts")
        + _ints("num_tris", "num_views", "tile_first", "num_tiles", "max_records", "tile_capacity"),
    ),
    Kernel(
        "stream_raster",
        "stream",
        "1",
        _inputs(
            "tile_info",
            "tile_count",
            "tile_tris",
            "rec_edge_a",
            "rec_edge_b",
            "rec_edge_c",
            "rec_bbox",
            "rec_depth",
            "view_info",
            "views",
        )
        + _outputs("vis_id", "stream_counts")
        + _ints("tile_first", "num_tiles", "tile_capacity"),
        units="CLR_STREAM_RASTER_UNITS",
    ),
    Kernel(
        "stream_shade",
        "stream",
        "1",
        _inputs(
            "tile_info",
            "tris",
            "pos_clip",
            "pos_world",
            "nrm_world",
            "uvs",
            "objects",
            "object_flags",
            "views",
            "view_info",
            "lights",
            "tex_table",
            "texels",
            "env_texels",
            "cube_texels",
        )
        + (Arg("out", "float4"),)
        + _outputs("rgb", "distance", "stats", "stream_counts")
        + _ints("num_verts", "num_lights", "env_size", "tile_first", "num_tiles", "out_offset", "reflect"),
        units="CLR_STREAM_SHADE_UNITS",
    ),
    Kernel(
        "stream_output",
        "stream",
        "1",
        _inputs("tile_info", "view_info") + _outputs("srgb", "stream_counts") + _ints("tile_first", "num_tiles"),
    ),
    # Not a stage: host/ceilings.py's measurements of the device's bandwidth and arithmetic.
    Kernel("copy_float16", "ceilings", "CLR_WG_CEIL", (Arg("src", "float16", const=True), Arg("dst", "float16"))),
    Kernel("madd_float16", "ceilings", "CLR_WG_CEIL", (Arg("data", "float16"),) + _floats("b", "c")),
)
KERNEL = {k.name: k for k in KERNELS}


def unit_kernel(name: str, unit: int) -> str:
    """The name of unit `unit`'s copy of a replicated kernel (`Kernel.units`)."""
    return f"{name}_{unit}"


def contract_kernel(name: str) -> Kernel:
    """The declared kernel of `name`, a unit's copy (`unit_kernel`) included."""
    if name in KERNEL:
        return KERNEL[name]
    base, _, unit = name.rpartition("_")
    if base in KERNEL and KERNEL[base].units and unit.isdigit() and int(unit) < STREAM_MAX_UNITS:
        return KERNEL[base]
    raise KeyError(name)


STAGES = ("vertex", "setup", "bin", "raster", "shade", "bvh", "trace", "reflect", "output")


def kernel_args(kernel: str, bindings: dict) -> list:
    """`kernel`'s arguments in declared order from `bindings` (argument name -> buffer or
    value); KeyError names a missing one."""
    out = []
    for arg in contract_kernel(kernel).args:
        if arg.name not in bindings:
            raise KeyError(f"{kernel}: no value bound to argument {arg.name!r}")
        out.append(bindings[arg.name])
    return out


# ----------------------------------------------------------------------------- knobs


@dataclass(frozen=True)
class Knob:
    """A `-D` macro the kernels read (`#ifndef NAME / #define NAME default`): `setting`
    names the RenderSettings field that sets it at build time (None: the default stands,
    or `host` says who sets it), `files` where it is read."""

    name: str
    default: str
    files: tuple
    setting: str | None = None
    host: str = ""


KNOBS = (
    Knob("CLR_WG_VERTEX", "64", ("vertex.cl",), "wg_vertex"),
    Knob("CLR_VERTEX_LANES", "1", ("vertex.cl",), "vertex_lanes"),
    Knob("CLR_MAX_VIEWS", "(1 + 6 * 64)", ("vertex.cl",), host="1 + 6 * scene.model.MAX_REFLECTORS"),
    Knob("CLR_WG_SETUP", "64", ("setup.cl",), "wg_setup"),
    Knob("CLR_SETUP_LANES", "1", ("common/setup.h",), "setup_lanes"),
    Knob("CLR_WG_BIN", "1", ("bin.cl",), "wg_bin"),
    Knob("CLR_WG_BOUND", "16", ("bin.cl",), "wg_bound"),
    Knob("CLR_TILE_LOG2", "4", ("bin.cl", "common/raster.h"), "tile_log2"),
    Knob("CLR_BIN_TILES_LOG2", "4", ("bin.cl",), "bin_tiles_log2"),
    Knob("CLR_BIN_CHUNK_LOG2", "6", ("bin.cl",), "bin_chunk_log2"),
    Knob("CLR_MAX_VIEWPORT", "8192", ("bin.cl", "common/fixed.h"), host="scene.model.MAX_VIEWPORT"),
    Knob("CLR_WG_RASTER", "8", ("raster.cl", "samples.cl"), "wg_raster"),
    Knob("CLR_SUBPIXEL_BITS", "4", ("common/fixed.h",), "subpixel_bits"),
    Knob("CLR_GUARD_BAND", "8192", ("common/fixed.h",), host="fixed; with CLR_MAX_VIEWPORT bounds the edge values"),
    Knob("CLR_WG_SHADE", "2", ("shade.cl", "samples.cl"), "wg_shade"),
    Knob("CLR_SHADE_LANES", "16", ("common/lanes.h",), "shade_lanes"),
    Knob("CLR_MAX_LIGHTS", "16", ("common/shade.h",), host="scene.model.MAX_LIGHTS"),
    Knob("CLR_MARCH_STEPS", "32", ("common/shade.h",), "march_steps"),
    Knob("CLR_MARCH_REFINE", "4", ("common/shade.h",), "march_refine"),
    Knob("CLR_HYBRID_MARCH_STEPS", "16", ("common/shade.h",), "hybrid_march_steps"),
    Knob("CLR_HYBRID_MARCH_REFINE", "2", ("common/shade.h",), "hybrid_march_refine"),
    Knob(
        "CLR_HINT_OBJECTS",
        "64",
        ("reflect.cl",),
        host="fixed: scenes of more objects traverse every hybrid ray (each hint meets every object's box)",
    ),
    Knob(
        "CLR_HYBRID_GAP",
        "1.0f",
        ("common/shade.h",),
        host="fixed: march steps of residual gap past which hybrid traces",
    ),
    Knob("CLR_WG_OUTPUT", "64", ("output.cl",), "wg_output"),
    Knob("CLR_WG_BVH", "64", ("bvh.cl",), "wg_bvh"),
    Knob("CLR_RADIX_BITS", "6", ("bvh.cl",), "radix_bits"),
    Knob("CLR_RADIX_RUN", "16", ("bvh.cl",), "radix_run"),
    Knob("CLR_WG_SCAN", str(WG_SCAN), ("common/scan.h",), host="fixed: one work-group scans a stage's counts"),
    Knob("CLR_SCAN_RUN", str(SCAN_RUN), ("common/scan.h",), host="fixed; check_scan keeps the counts within it"),
    Knob("CLR_BVH_LEAF", "4", ("bvh.cl", "trace.cl"), "bvh_leaf"),
    Knob("CLR_WG_TRACE", "64", ("trace.cl",), "wg_trace"),
    Knob("CLR_TRACE_STACK", "32", ("trace.cl",), "trace_stack"),
    Knob("CLR_TRACE_STEPS", "(1 << 22)", ("trace.cl",), host="fixed; the host keeps 2 * num_leaves below it"),
    Knob("CLR_WG_REFLECT", "4", ("reflect.cl",), "wg_reflect"),
    Knob("CLR_WG_MIP", "16", ("cubemip.cl",), "wg_mip"),
    Knob("CLR_SAMPLES", "1", ("samples.cl", "common/setup.h"), "samples"),
    Knob(
        "CLR_MAX_CUBE_LEVELS",
        "13",
        ("common/cubemip.h",),
        host="fixed: the levels of scene.model's largest cube size, 4096",
    ),
    Knob(
        "CLR_TEX_ANISO",
        "1",
        ("common/texture.h",),
        host='program.build_options: scene.model.TEXTURE_ANISO with texture_filter "anisotropic"',
    ),
    Knob(
        "CLR_MAX_TEX_LEVELS",
        "27",
        ("common/texture.h",),
        host="fixed: the levels of the longest texture side a scene may hold, 2^26 (scene.model.MAX_TEXTURE_TEXELS)",
    ),
    Knob(
        "CLR_PREFETCH_AHEAD",
        "0",
        ("bin.cl", "common/target.h"),
        host="fitted.target_options: PREFETCH_AHEAD on PoCL's CPU device",
    ),
    Knob(
        "CLR_ESTIMATES",
        "0",
        ("common/target.h",),
        host="fitted.target_options: 2 AVX-512, 1 AVX, else 0, on PoCL's CPU device",
    ),
    Knob(
        "CLR_PRIVATE_PER_ITEM",
        "0",
        ("common/target.h",),
        host="fitted.target_options: 1 on PoCL's CPU device (a private array per work-item of a group)",
    ),
    Knob("CLR_VECTOR_WIDTH", "16", ("common/srgb.h",), host="fitted.target_options: the native float width"),
    Knob("CLR_STREAM_SETUP_UNITS", "1", ("stream.cl",), "stream_setup_units"),
    Knob("CLR_STREAM_RASTER_UNITS", "1", ("stream.cl",), "stream_raster_units"),
    Knob("CLR_STREAM_SHADE_UNITS", "1", ("stream.cl",), "stream_shade_units"),
    Knob("CLR_STREAM_DEPTH_TRIS", "256", ("stream.cl",), "stream_depth_tris"),
    Knob("CLR_STREAM_DEPTH_PIECES", "256", ("stream.cl",), "stream_depth_pieces"),
    Knob("CLR_STREAM_DEPTH_ROWS", "64", ("stream.cl",), "stream_depth_rows"),
    Knob("CLR_STREAM_DEPTH_RUNS", "64", ("stream.cl",), "stream_depth_runs"),
    Knob("CLR_WG_CEIL", "64", ("ceilings.cl",), host="host/ceilings.py: WG"),
    Knob("CLR_MADD_ITERS", "256", ("ceilings.cl",), host="host/ceilings.py: MADD_ITERS"),
)
KNOB = {k.name: k for k in KNOBS}


# ----------------------------------------------------------------------------- traffic

F4 = ITEMSIZE["float4"]


def _shade_launches(s: Sizes) -> list:
    """(views, pixels, reflect) per shade launch, as the pipeline issues them: one per
    reflector (its six faces), then the main view."""
    out = [(6, 6 * size * size, False) for size in s.cube_sizes]
    out.append((1, s.main_pixels, True))
    return out


def frame_traffic(s: Sizes) -> dict:
    """Compulsory global bytes read + written per frame, per stage: every element a kernel
    launch touches, counted once per launch (what a perfect cache would move).

    Setup writes a whole record (RECORD_BYTES) only for a piece that covers pixels; an empty
    slot gets EMPTY_RECORD_BYTES (its box); the slots of a view's excluded object get nothing
    (`setup_slots`). Bin's kernels each read the records'
    boxes (and the appended pieces' view tags) once; raster reads at most every record once
    and every tile-list entry once; shade reads its launch's clip positions and the whole
    vertex, material, light and texture tables once per launch, the cube maps once in the
    main view's launch (and their mip chains with cube_filter "trilinear", the mip stage's
    traffic counted here too). Tables every work-item shares (objects, views, view_info,
    object_flags) count once per launch that reads them.
    """
    b = {name: buf.itemsize for name, buf in BUFFER.items()}
    rows = {t.buffer: t.num_rows for t in TABLES}
    objects = s.num_objects * (rows["objects"] * F4 + rows["object_flags"] * F4)
    views = s.num_views * (rows["views"] * F4 + rows["view_info"] * F4)
    records = s.num_views * s.num_tris + s.clipped_pieces
    live = records if s.live_records is None else min(s.live_records, records)
    slots = s.num_views * s.num_tris
    # The slots setup writes: its work-items' (no excluded object's) and the appended pieces.
    setup_written = (slots if s.setup_slots is None else s.setup_slots) + s.clipped_pieces
    # The clip positions vertex writes and setup reads: none of a view's excluded object.
    clip_written = s.num_views * s.num_verts if s.clip_slots is None else s.clip_slots
    box = b["rec_bbox"]
    # Every record's box and each appended piece's view tag, with the shared tables.
    record_scan = records * box + s.clipped_pieces * b["rec_edge_b"] + s.num_bins * b["bin_info"] + views + 4
    out = {
        "vertex": s.num_verts * (b["pos_model"] + b["nrm_model"] + b["vert_object"] + b["pos_world"] + b["nrm_world"])
        + clip_written * b["pos_clip"]
        + objects
        + views,
        "setup": s.num_tris * b["tris"]
        + clip_written * b["pos_clip"]
        + objects
        + views
        + s.num_setup_groups * b["setup_groups"]
        + min(live, setup_written) * RECORD_BYTES
        + max(setup_written - live, 0) * EMPTY_RECORD_BYTES
        + 4,
        "bin": slots * box
        + s.num_views * s.num_chunks * b["chunk_bbox"]  # bound_chunks
        + record_scan
        + s.num_views * s.num_chunks * b["chunk_bbox"]
        + s.num_tiles * b["tile_count"]
        + s.num_bins * b["bin_entries"]  # count_bins
        + s.num_bins * b["bin_entries"]
        + (s.num_bins + 1) * b["bin_first"]  # scan_bins
        + record_scan
        + s.num_views * s.num_chunks * b["chunk_bbox"]
        + (s.num_bins + 1) * b["bin_first"]
        + s.num_tiles * (b["tile_count"] + b["tile_offset"] + b["tile_count"])
        + s.tile_entries * b["tile_tris"],  # write_bins
        "raster": s.num_tiles * (b["tile_info"] + b["tile_offset"] + b["tile_count"])
        + s.tile_entries * b["tile_tris"]
        + min(s.tile_entries, records) * RECORD_BYTES
        + s.pixels * b["vis_id"]
        + views,
        "output": s.main_pixels * 3 * (b["rgb"] + b["srgb"]),
    }
    tables = (
        s.num_tris * b["tris"]
        + s.num_verts * (b["pos_world"] + b["nrm_world"] + b["uvs"])
        + (1 + 2 * s.num_lights) * b["lights"]
        + objects
        + views
        + max(s.num_textures, 1) * b["tex_table"]
        + s.num_texels * b["texels"]
        + s.num_tex_mip_texels * b["tex_mips"]
        + max(s.env_texels, 1) * b["env_texels"]
    )
    shade = 0
    for n_views, n_pixels, reflect in _shade_launches(s):
        # vis_id in; a float4 out per pixel (cube faces) or packed rgb + distance (as many bytes).
        shade += (
            n_pixels * (b["vis_id"] + F4) + n_views * s.num_verts * b["pos_clip"] + tables + len(STATS) * b["stats"]
        )
        if reflect:
            shade += s.num_cube_texels * b["cube_texels"] + s.cube_mip_texels_written * b["cube_mips"]
    # The mip chains (cubemip.cl, between the cube faces' launches and the main view's) count
    # with shade, whose cube maps they filter: each level reads the four texels of each of
    # its texels one level up and writes itself.
    mips = s.cube_mip_texels_written
    shade += 5 * mips * b["cube_mips"]
    out["shade"] = shade
    out.update(_tracing_traffic(s, b, objects + views, tables))
    return {stage: int(out[stage]) for stage in STAGES}


def _tracing_traffic(s: Sizes, b: dict, shared: int, tables: int) -> dict:
    """bvh, trace and reflect's compulsory bytes (zero where the frame traces nothing): the
    build's launches each read and write their keys, slots and boxes once; each bounce's
    traversal reads its rays and, at most once, the part of the tree its rays can reach; reflect
    reads the main view's trace flags and, per ray launch, its rays and hits and the part of the
    tables (geometry, textures) its rays can reach, at most what a shade launch reads. A hybrid
    frame traces a few per cent of the mirror's pixels: its launches touch that share of the
    tables, not all of them."""
    if not s.num_keys:
        return {"bvh": 0, "trace": 0, "reflect": 0}
    keys, leaves = s.num_keys, s.num_leaves
    traversed = s.num_rays if s.traced_rays is None else s.traced_rays
    # reflect makes and lights every listed ray; the traversal takes the hinted ones' origin and
    # direction only. A hint reads one cube-face id (its triangle and the object table are
    # tables reflect reads anyway).
    rays = min(traversed + s.hinted_rays, s.num_rays)
    key_bytes = b["bvh_keys"] + b["bvh_values"]
    # A radix pass: radix_count reads the keys, radix_scan its counts (writing offsets),
    # radix_scatter keys, values and offsets (writing keys and values).
    counts = s.radix_digits * s.radix_groups
    radix = s.sort_keys * (b["bvh_keys"] + 2 * key_bytes) + counts * (b["radix_counts"] + 2 * b["radix_offsets"])
    box_bytes = b["bvh_lo"] + b["bvh_hi"]
    slot_bytes = 3 * b["bvh_tri_v"] + b["bvh_tri_id"]
    geometry = s.num_tris * b["tris"] + s.num_verts * b["pos_world"]
    bvh = (
        geometry
        + 2 * b["bvh_bounds"]
        + s.sort_keys * key_bytes  # morton_codes
        + len(radix_shifts(s.radix_bits)) * radix  # the radix passes
        + geometry
        + shared
        + s.sort_keys * b["bvh_values"]
        + round_up(s.sort_keys, s.bvh_leaf) * slot_bytes
        + leaves * box_bytes  # bvh_leaves
        + 3 * leaves * box_bytes  # bvh_levels: children read, parents written (at most)
    )
    tree = 2 * leaves * box_bytes + keys * slot_bytes
    # A ray's walk: both children's boxes at about two nodes per level, and four leaves' slots
    # (as bench/counts.py counts its operations).
    ray_tree = 2 * max(leaves, 1).bit_length() * 2 * box_bytes + 4 * s.bvh_leaf * slot_bytes
    ray_bytes = b["ray_origin"] + b["ray_dir"]
    trace = s.max_bounces * (
        rays * ray_bytes + traversed * (b["ray_hit"] + b["ray_hit_id"]) + min(tree, traversed * ray_tree)
    )
    # count_rays and reflect_rays read every main-view pixel's flag, scan_rays the run counts;
    # the rest is per traced ray: reflect_rays rebuilds each ray's surface point from its
    # pixel's triangle and corners, shade_hits lights each hit from its triangle's corners and
    # two textures' bilinear taps (or the environment's, for a miss).
    runs = s.ray_runs * (2 * b["ray_counts"] + 2 * b["ray_offsets"])
    corners = b["pos_world"] + b["nrm_world"]
    surface = min(
        geometry + s.num_verts * (b["pos_clip"] + b["nrm_world"]),
        rays * (b["tris"] + 3 * (b["pos_clip"] + corners)),
    )
    every_hit = (1 + 2 * s.num_lights) * b["lights"] + max(s.num_textures, 1) * b["tex_table"] + shared
    hit = b["tris"] + 3 * (corners + b["uvs"]) + 8 * b["texels"] + 4 * b["env_texels"]
    reflect = (
        2 * s.num_rays * b["trace_flag"]
        + runs
        + rays * (b["vis_id"] + b["trace_flag"] + ray_bytes + b["ray_pixel"] + b["trace_accum"])
        + s.hinted_rays * (b["vis_id"] + b["ray_hit"] + b["ray_hit_id"])
        + surface
        + shared
        + s.max_bounces
        * (
            rays * (2 * ray_bytes + b["ray_hit"] + b["ray_hit_id"] + 2 * b["trace_accum"])
            + min(tables, every_hit + rays * hit)
        )
        + rays * (b["trace_accum"] + b["ray_pixel"] + 6 * b["rgb"])
    )
    return {"bvh": bvh, "trace": trace, "reflect": reflect}


# ----------------------------------------------------------------------------- layout.h

HEADER_PATH = Path(__file__).resolve().parent.parent / "kernels" / "common" / "layout.h"


def _define(name: str, value, comment: str = "", width: int = 34) -> str:
    text = f"#define CLR_{name} {value}"
    return f"{text:<{width}} /* {comment} */" if comment else text


def header_text() -> str:
    """kernels/common/layout.h, generated from this module."""
    out = [
        "/* layout.h: the records that cross stage and host/device boundaries.",
        " *",
        " * GENERATED from clreflect/host/contract.py (python -m clreflect.host.contract --write-header);",
        " * edit the contract, not this file. Every table is an array of float4 / int4 rows (never",
        " * structs, never 3-vectors); docs/contract.md describes every buffer.",
        " */",
        "#ifndef CLR_LAYOUT_H",
        "#define CLR_LAYOUT_H",
        "",
    ]
    for table in TABLES:
        kind = BUFFER[table.buffer].dtype
        out.append(f"/* Per {table.per}, {kind} rows of `{table.buffer}`. */")
        for row in table.rows:
            out.append(_define(f"{table.prefix}_{row.name}", row.index, row.meaning))
        out += [_define(f"{table.prefix}_ROWS", table.num_rows), ""]
    for comment, group in CONSTANTS:
        out.append(f"/* {comment} */")
        out += [_define(name, value) for name, value in group]
        out.append("")
    for title, slots in (("counters", COUNTERS), ("stats", STATS), ("stream_counts", STREAM_COUNTS)):
        out.append(f"/* Slots of the int buffer `{title}`. */")
        out += [_define(slot.macro, slot.index, f"{slot.name}, {slot.producer}") for slot in slots]
        out.append("")
    out += ["/* Setup records (one triangle piece each), structure of arrays:"]
    out += [f" *   {name:<11} {BUFFER[name].dtype:<6} {BUFFER[name].meaning}" for name in RECORD_FIELDS]
    out += [" * An empty slot writes only " + " and ".join(EMPTY_RECORD_FIELDS) + ".", " */", "", "#endif", ""]
    return "\n".join(out)


DOCS_PATH = Path(__file__).resolve().parents[2] / "docs" / "contract.md"
DOCS_BEGIN, DOCS_END = (
    "<!-- generated from clreflect/host/contract.py: begin -->",
    "<!-- generated from clreflect/host/contract.py: end -->",
)


def docs_tables() -> str:
    """The buffer, kernel and knob tables of docs/contract.md (Markdown)."""
    out = [
        DOCS_BEGIN,
        "",
        "### Buffers",
        "",
        "| buffer | element | count | producer | consumers | holds |",
        "|---|---|---|---|---|---|",
    ]
    out += [
        f"| `{b.name}` | {b.dtype} | `{b.count}` | {b.producer} | {', '.join(b.consumers)} | {b.meaning} |"
        for b in BUFFERS
    ]
    out += ["", "### Kernels", "", "| kernel | file | work-group | arguments, in order |", "|---|---|---|---|"]
    out += [
        f"| `{k.name}{'_<u>' if k.units else ''}` | {k.stage}.cl | `{k.work_group}` | "
        + ", ".join(f"{a.name} ({a.ctype})" if a.scalar else a.name for a in k.args)
        + " |"
        for k in KERNELS
    ]
    out += ["", "### Knobs", "", "| knob | default | read in | set by |", "|---|---|---|---|"]
    out += [
        f"| `{k.name}` | `{k.default}` | {', '.join(k.files)} | "
        f"{'RenderSettings.' + k.setting if k.setting else k.host} |"
        for k in KNOBS
    ]
    out += ["", DOCS_END]
    return "\n".join(out)


def docs_text(current: str) -> str:
    """`current` (docs/contract.md) with its generated section replaced by `docs_tables`."""
    head, _, rest = current.partition(DOCS_BEGIN)
    _, _, tail = rest.partition(DOCS_END)
    return head + docs_tables() + tail


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m clreflect.host.contract",
        description="Write or check kernels/common/layout.h and the tables of docs/contract.md from the contract.",
    )
    parser.add_argument(
        "--write-header", action="store_true", help="write kernels/common/layout.h and docs/contract.md's tables"
    )
    parser.add_argument("--check", action="store_true", help="exit 1 if either is stale")
    args = parser.parse_args(argv)
    header = header_text()
    docs = docs_text(DOCS_PATH.read_text()) if DOCS_PATH.is_file() else None
    if args.write_header:
        HEADER_PATH.write_text(header)
        print(f"wrote {HEADER_PATH}")
        if docs is not None:
            DOCS_PATH.write_text(docs)
            print(f"wrote {DOCS_PATH}")
        return 0
    if args.check:
        stale = [
            str(path)
            for path, text in ((HEADER_PATH, header), (DOCS_PATH, docs))
            if text is not None and path.read_text() != text
        ]
        print(f"stale, run --write-header: {', '.join(stale)}" if stale else "up to date")
        return 1 if stale else 0
    sys.stdout.write(header)
    return 0


if __name__ == "__main__":
    sys.exit(main())
