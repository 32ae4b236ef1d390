"""An estimate of what a knob setting would need on an FPGA (paper 2: fit the architecture
to the device's capacity), and the choice of the fastest measured setting that fits a budget.

This is an ESTIMATE from counting operations and arrays in the kernel sources, not a
synthesis result: an offline compiler (Intel `aoc`, AMD `v++`) decides the real numbers,
which also include load/store units, control logic, block rounding and the board shell.
Use it to rank settings against a budget, not to promise a fit.

The model, per stage s (vertex, setup, bin, raster, shade, output):

* Lanes: ``lanes_s = width_s``, the explicit vector width of one work-item: ``CLR_TILE``
  for raster (one tile row), ``CLR_SHADE_LANES`` for shade, 16 for output (16 channels),
  else 1. An offline compiler builds one pipeline per kernel that starts one
  work-item per cycle; the sources carry no ``num_simd_work_items`` or
  ``num_compute_units``, which would multiply the DSP numbers by their value.
* DSP blocks: ``dsp_s = lanes_s * cost(per_lane_s) + cost(per_item_s)`` with
  ``cost(ops) = fma * DSP_PER_FMA + special * DSP_PER_SPECIAL + imul32 * DSP_PER_IMUL32
  + imul64 * DSP_PER_IMUL64``: one pipelined operator per operation in the source
  (loops pipelined, not unrolled, so a loop body counts once). The counts in `STAGE_OPS`
  were read off the kernels' per-item code at one light and the most expensive
  reflection method (depth march).
* On-chip memory: ``bram_s = wg_s * private_bytes_s``, assuming one work-group in flight
  per pipeline, every work-item holding its private arrays (raster: the tile's depth and
  id rows, 8 * T^2 + 8 * T bytes for T = CLR_TILE; bin: the per-tile counters of
  count_bins and of write_bins, 2 * 4 * CLR_BIN_TILES^2; setup: two 8-vertex clip polygons and the edge arrays, 352; the
  other stages: none). ``bram_kib = sum(bram_s) / 1024``.
* Global traffic per frame: the compulsory bytes each stage's kernels read and write, from
  the one traffic model that the benchmark reports too (`clreflect.host.contract.frame_traffic`,
  buffer element sizes from the contract) and the frame's counts; an FPGA without caches
  moves at least this. ``bandwidth_gbs = bytes_per_frame * fps / 1e9`` at the budget's frame
  rate (default 60).

A setting fits a budget when each given limit holds (``dsp <= dsp``, ``bram_kib <= bram_kib``,
``bandwidth_gbs <= bandwidth_gbs``); among the fitting settings the one with the lowest
measured frame time on the current device is chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..host.contract import STAGES, Sizes, frame_traffic
from ..io.tables import option_items
from ..scene.model import SceneError
from ..settings import RenderSettings

# Intel Arria 10 / Stratix 10 / Agilex DSP blocks have a hard fp32 multiply-add; AMD's
# DSP48 needs about three per fp32 multiply-add, so scale DSP numbers by ~3 for AMD parts.
DSP_PER_FMA = 1
DSP_PER_SPECIAL = 8  # a pipelined fp32 divide, sqrt, rsqrt, exp2 or log2 core (rough)
DSP_PER_IMUL32 = 2  # 32 x 32 -> low 32 bits on 27 x 27 multipliers
DSP_PER_IMUL64 = 4  # 32 x 32 -> 64-bit product (the raster/setup edge functions)
DEFAULT_FPS = 60.0


@dataclass(frozen=True)
class Ops:
    """Operation counts of one datapath copy (see the module docstring)."""

    fma: int = 0
    special: int = 0
    imul32: int = 0
    imul64: int = 0

    def dsp(self) -> int:
        return (
            self.fma * DSP_PER_FMA
            + self.special * DSP_PER_SPECIAL
            + self.imul32 * DSP_PER_IMUL32
            + self.imul64 * DSP_PER_IMUL64
        )


# stage -> (ops per vector lane, ops once per work-item), read off the kernel sources (a
# multiply followed by a dependent add counts as one fma; multiplies by powers of two are
# shifts, so logic).
STAGE_OPS = {
    # vertex.cl: the affine position (12) and normal (9) products, normalize3 (6 + rsqrt),
    # one body of the views loop (the 4x4 clip product, 16); object row and view offsets
    "vertex": (Ops(fma=43, special=1, imul32=2), Ops()),
    # setup.cl: the facing determinant (9), the 1/w plane (three cross products, their sum and
    # the scale by 1/det: 27; to pixels: 6), the pixel and guard-band scales (2 + 4 divides),
    # one clip-plane body with one polygon-clip body (14 + a divide), one projection body
    # (6 + a reciprocal), the snap (6); the area and one edge constant in 64 bits (4);
    # slot, appended-slot and clip-position offsets
    "setup": (Ops(fma=70, special=7, imul32=3, imul64=4), Ops()),
    # bin.cl's four kernels, each its own pipeline: box tests, shifts and the prefix sum are
    # logic; record and chunk offsets in bound_chunks (3), record, chunk and tile offsets in
    # count_bins and in write_bins (4 each)
    "bin": (Ops(imul32=11), Ops()),
    # raster.cl per lane: the 1/w start value and step (3), the lane offsets of three edges;
    # per tile and triangle: the 64-bit edge start values, the 1/w row start, the row base
    "raster": (Ops(fma=3, imul32=3), Ops(fma=1, imul32=1, imul64=6)),
    # shade.cl per lane, one body of each loop: the pixel column (2), barycentrics (3) and
    # the interpolated position, normal, uv and sum (26) with their reciprocal, two bilinear
    # textures (47), position, normal, eye vector and distance (25, 2 rsqrt), one light of
    # lit_color (39, an rsqrt and pow's exp2/log2), the depth march's reflection vector, box
    # exit, start, step and refinement (56, 10 divides/square roots), a bilinear cube-map
    # sample (24 and a divide) and the mix (6); texel and tap addresses. Per work-item: a
    # round's cross products and row terms (23), the row's NDC (2 divides) and one background
    # pixel's ray and environment sample (36, 3 specials); row, view, clip and object offsets
    "shade": (Ops(fma=230, special=17, imul32=11), Ops(fma=59, special=5, imul32=4)),
    # output.cl per channel: the mantissa's offset (1), the log2 (6) and exp2 (5) polynomials,
    # the exponent sum and scale by 1 / 2.4 (2), the fraction (1), the linear and power
    # branches' scales (2) and the rounding offset (1) (the rest is logic)
    "output": (Ops(fma=18), Ops()),
    # bvh.cl: the centroid and its quantization (9, the scale's 3 divides), a box union per
    # leaf slot (logic); key, slot and node offsets (4)
    "bvh": (Ops(fma=9, special=3, imul32=4), Ops()),
    # trace.cl, one body of the walk: two slab tests (12 each), one Woop triangle test (shear
    # 6, edges 6, distance 4, the divide); the per-ray frame (3 divides); node and slot offsets
    "trace": (Ops(fma=40, special=4, imul32=4), Ops()),
    # reflect.cl per lane: the hit's interpolation (24, an rsqrt), one light of lit_color (39,
    # an rsqrt and pow), two bilinear textures (47), the mirrored ray (12, an rsqrt); per
    # work-item the ray generation's barycentrics and normal (45, 2 specials)
    "reflect": (Ops(fma=122, special=5, imul32=6), Ops(fma=45, special=2, imul32=3)),
}

SETUP_PRIVATE_BYTES = 2 * 8 * 16 + 96


def vector_width(settings: RenderSettings, stage: str) -> int:
    """The explicit vector width of one work-item of `stage`."""
    return {"raster": settings.tile, "shade": settings.shade_lanes, "reflect": settings.shade_lanes, "output": 16}.get(
        stage, 1
    )


def private_bytes(settings: RenderSettings, stage: str) -> int:
    """Bytes of private arrays one work-item of `stage` holds on chip."""
    t = settings.tile
    return {
        "raster": 8 * t * t + 8 * t,
        "bin": 2 * 4 * settings.bin_tiles**2,
        "setup": SETUP_PRIVATE_BYTES,
        # the radix sort's local digit counts (a column per work-item), the traversal's stack
        # of nodes and distances
        "bvh": 4 * (1 << settings.radix_bits),
        "trace": 8 * settings.trace_stack,
    }.get(stage, 0)


# The counts of one frame that the traffic estimate needs: the contract's named sizes.
FrameCounts = Sizes


@dataclass(frozen=True)
class StageEstimate:
    """One stage's estimated FPGA needs."""

    lanes: int
    dsp: int
    bram_bytes: int
    bytes_per_frame: int


@dataclass(frozen=True)
class Estimate:
    """A knob setting's estimated FPGA needs (see the module docstring for the formulas)."""

    stages: dict  # stage -> StageEstimate

    @property
    def dsp(self) -> int:
        return sum(s.dsp for s in self.stages.values())

    @property
    def bram_kib(self) -> float:
        return sum(s.bram_bytes for s in self.stages.values()) / 1024

    @property
    def bytes_per_frame(self) -> int:
        return sum(s.bytes_per_frame for s in self.stages.values())

    def bandwidth_gbs(self, fps: float = DEFAULT_FPS) -> float:
        return self.bytes_per_frame * fps / 1e9


def estimate(settings: RenderSettings, counts: FrameCounts) -> Estimate:
    """The estimated DSP blocks, on-chip bytes and global traffic of `settings` per stage."""
    traffic = frame_traffic(counts)
    stages = {}
    for stage in STAGES:
        width = vector_width(settings, stage)
        per_lane, per_item = STAGE_OPS[stage]
        stages[stage] = StageEstimate(
            lanes=width,
            dsp=width * per_lane.dsp() + per_item.dsp(),
            bram_bytes=getattr(settings, f"wg_{stage}") * private_bytes(settings, stage),
            bytes_per_frame=int(traffic[stage]),
        )
    return Estimate(stages)


@dataclass(frozen=True)
class Budget:
    """FPGA resource limits; None leaves a resource unconstrained."""

    dsp: int | None = None
    bram_kib: float | None = None
    bandwidth_gbs: float | None = None
    fps: float = DEFAULT_FPS

    def fits(self, est: Estimate) -> bool:
        return (
            (self.dsp is None or est.dsp <= self.dsp)
            and (self.bram_kib is None or est.bram_kib <= self.bram_kib)
            and (self.bandwidth_gbs is None or est.bandwidth_gbs(self.fps) <= self.bandwidth_gbs)
        )


BUDGET_KEYS = {"dsp": int, "bram_kib": float, "bandwidth_gbs": float, "fps": float}


def parse_budget(text: str) -> Budget:
    """'dsp=1500,bram_kib=4096,bandwidth_gbs=19.2[,fps=60]' to a Budget.

    Raises SceneError naming the bad item, key or value.
    """
    values = {}
    for key, raw in option_items(text, "--budget", BUDGET_KEYS):
        try:
            value = BUDGET_KEYS[key](raw)
        except ValueError:
            value = None
        if value is None or not math.isfinite(value) or value <= 0:
            kind = "a positive integer" if BUDGET_KEYS[key] is int else "a positive number"
            raise SceneError(f"--budget: {key}={raw!r} is not {kind}")
        values[key] = value
    return Budget(**values)


@dataclass
class Candidate:
    """A measured setting with its estimate: one row of the tune table (`is_default`: the
    settings fitted to the device, which render where nothing is tuned)."""

    settings: RenderSettings
    knobs: dict
    median_ms: float
    stage_ms: dict
    estimate: Estimate
    fits: bool = True
    is_default: bool = False


def choose(candidates: list, budget: Budget):
    """Marks each candidate's `fits` and returns the fastest fitting one (None if none fits)."""
    for c in candidates:
        c.fits = budget.fits(c.estimate)
    fitting = [c for c in candidates if c.fits]
    return min(fitting, key=lambda c: c.median_ms) if fitting else None


# ----------------------------------------------------------------------------- the streaming form
#
# The streaming form (kernels/stream.cl) as an FPGA would build it: every kernel a pipelined
# loop that starts one item per cycle (initiation interval II = 1), its replicated stages
# (setup, raster, shade) `units` copies side by side, the channels FIFOs of M20K blocks.
# Per stage:
#
# * DSPs: units * (lanes * per-lane ops + per-item ops), the NDRange kernels' `STAGE_OPS`
#   (the formulas are the same functions, common/*.h); vertex adds the triangle loop that
#   transforms its three corners again (3 * (12 + 16) multiply-adds); output converts
#   OUTPUT_CHANNELS channels a cycle.
# * On-chip memory, in M20K blocks (20 Kbit, 512 words of 40 bits): each FIFO of its output
#   channel, ceil(bits / 40) * ceil(depth / 512) blocks, one FIFO per unit pair; raster's
#   tile of depths and ids (8 * T^2 bytes) per unit; setup's clip polygons per unit; and the
#   cube buffers: every reflector's six faces (6 * s^2 float4) kept on chip for the main
#   view's lookups where the budget holds them (else they stay in global memory and their
#   reads count as traffic).
# * Cycles per frame: the items its loop starts (below), divided by its units; the frame takes
#   the bottleneck stage's cycles, fps = fmax / cycles. Items: vertex, every vertex for every
#   launched view plus every triangle of every view; setup, every triangle of every view and
#   every piece it sends; bin, every message it reads (pieces and end marks) and every
#   tile-list entry; raster, every row of every record it rasterizes (at most the tile; the
#   model takes the tile, an upper bound) and every tile row it sends; shade, every run of
#   lanes pixels; output, every channel of the main view in OUTPUT_CHANNELS a cycle.
#
# The emulator runs the kernels and counts their items and messages (stream_counts), which
# tests/fpga/test_stream_model.py compares with `stream_work`; it cannot check the clock,
# the II, the DSPs or the M20Ks: only an offline compile (aoc) reports those.

# The streaming form's stages: it has no tracer (bvh, trace, reflect run in the NDRange form only).
STREAM_STAGES = ("vertex", "setup", "bin", "raster", "shade", "output")
M20K_BITS, M20K_WIDTH, M20K_DEPTH = 20480, 40, 512
OUTPUT_CHANNELS = 16
# Channel message payloads in bytes (stream.cl): a triangle (three float4 corners, an int4),
# a piece (a record and its flag), a tile row of ids, a run's rgb.
TRIANGLE_BYTES = 3 * 16 + 16
PIECE_BYTES = 16 + 16 + 32 + 16 + 16 + 4
# vertex.cl's per-vertex ops plus the triangle loop's three corners (affine 12 + clip 16 each).
STREAM_VERTEX_OPS = Ops(fma=43 + 3 * 28, special=1, imul32=2 + 3)
UNITS = (1, 2, 4)


def fifo_m20k(message_bytes: int, depth: int) -> int:
    """M20K blocks of one FIFO of `depth` messages of `message_bytes` (512 x 40-bit words)."""
    return math.ceil(8 * message_bytes / M20K_WIDTH) * math.ceil(depth / M20K_DEPTH)


def stream_units(settings: RenderSettings) -> dict:
    """Each stage's copies side by side."""
    return {
        "vertex": 1,
        "setup": settings.stream_setup_units,
        "bin": 1,
        "raster": settings.stream_raster_units,
        "shade": settings.stream_shade_units,
        "output": 1,
    }


def _runs(view_sizes, width: int) -> int:
    """Rows of `width`-pixel runs over every view (a run never crosses a view's right edge)."""
    return sum(h * -(-w // width) for w, h in view_sizes)


def stream_work(settings: RenderSettings, counts: FrameCounts, view_sizes, cube_launch: bool | None = None) -> dict:
    """stage -> {item name: count} for one frame of the streaming form: what the kernels'
    stream_counts report (summed over units and launches). `view_sizes`: (width, height) of
    each view, the main view first; `counts.live_records` the pieces, `counts.tile_entries`
    the tile-list entries (the NDRange pipeline's own numbers are the same)."""
    launches = 2 if (cube_launch if cube_launch is not None else counts.num_views > 1) else 1
    triangles = counts.num_views * counts.num_tris
    pieces = counts.live_records if counts.live_records is not None else triangles + (counts.clipped_pieces or 0)
    rows = _runs(view_sizes, settings.tile)
    main_runs = _runs(view_sizes[:1], settings.shade_lanes)
    return {
        "vertex": {"vertices": launches * counts.num_verts, "triangles": triangles},
        "setup": {"triangles": triangles, "pieces": pieces},
        "bin": {"pieces": pieces, "entries": counts.tile_entries},
        "raster": {"tiles": counts.num_tiles, "records": counts.tile_entries, "rows": rows},
        "shade": {"rows": rows, "runs": _runs(view_sizes, settings.shade_lanes)},
        "output": {"runs": main_runs},
    }


def stream_channel_messages(settings: RenderSettings, work: dict) -> dict:
    """channel -> (messages per frame, payload bytes per message): a triangle per view and
    triangle, a message per piece plus an end mark per triangle, a row of tile ids per tile
    row, a run's rgb per main-view run."""
    return {
        "vertex->setup": (work["vertex"]["triangles"], TRIANGLE_BYTES),
        "setup->bin": (work["setup"]["pieces"] + work["setup"]["triangles"], PIECE_BYTES),
        "raster->shade": (work["raster"]["rows"], 4 * settings.tile),
        "shade->output": (work["output"]["runs"], 3 * 4 * settings.shade_lanes),
    }


@dataclass(frozen=True)
class StreamStageEstimate:
    """One stage of the streaming form on an FPGA."""

    units: int
    lanes: int
    fifo_depth: int  # of the channel it writes (0: none)
    dsp: int
    m20k: int  # its FIFOs and its per-unit arrays
    cycles: int  # per frame, per unit, at II = 1


@dataclass(frozen=True)
class StreamEstimate:
    """The streaming form's estimated FPGA needs for one frame (see the comment above)."""

    stages: dict  # stage -> StreamStageEstimate
    cube_m20k: int  # the cube buffers, if kept on chip
    cube_bytes: int
    bytes_per_frame: int  # global traffic with the cube maps on chip
    channels: dict  # channel -> (messages, bytes per message)

    @property
    def dsp(self) -> int:
        return sum(s.dsp for s in self.stages.values())

    @property
    def m20k(self) -> int:
        return sum(s.m20k for s in self.stages.values())

    @property
    def bottleneck(self) -> str:
        return max(self.stages, key=lambda s: self.stages[s].cycles)

    @property
    def cycles(self) -> int:
        return self.stages[self.bottleneck].cycles

    def fps(self, fmax_mhz: float) -> float:
        return fmax_mhz * 1e6 / max(self.cycles, 1)


def estimate_stream(settings: RenderSettings, counts: FrameCounts, view_sizes) -> StreamEstimate:
    """The streaming form of `settings` for a frame of `counts` (views `view_sizes`, main first)."""
    work = stream_work(settings, counts, view_sizes)
    units = stream_units(settings)
    t, lanes = settings.tile, settings.shade_lanes
    channels = stream_channel_messages(settings, work)
    # stage -> (message bytes, FIFO depth, FIFOs) of the channel it writes
    fifos = {
        "vertex": (channels["vertex->setup"][1], settings.stream_depth_tris, units["setup"]),
        "setup": (channels["setup->bin"][1], settings.stream_depth_pieces, units["setup"]),
        "raster": (channels["raster->shade"][1], settings.stream_depth_rows, units["raster"] * units["shade"]),
        "shade": (channels["shade->output"][1], settings.stream_depth_runs, units["shade"]),
    }
    arrays = {"setup": SETUP_PRIVATE_BYTES, "raster": 8 * t * t}
    w = work
    items = {
        "vertex": counts.num_verts * counts.num_views + w["vertex"]["triangles"],
        "setup": w["setup"]["triangles"] + w["setup"]["pieces"],
        "bin": w["bin"]["pieces"] + w["setup"]["triangles"] + w["bin"]["entries"],
        "raster": w["raster"]["records"] * t + w["raster"]["rows"],
        "shade": w["shade"]["runs"],
        "output": -(-3 * counts.main_pixels // OUTPUT_CHANNELS),
    }
    stages = {}
    for stage in STREAM_STAGES:
        per_lane, per_item = STAGE_OPS[stage]
        width = {"raster": t, "shade": lanes, "output": OUTPUT_CHANNELS}.get(stage, 1)
        dsp = STREAM_VERTEX_OPS.dsp() if stage == "vertex" else width * per_lane.dsp() + per_item.dsp()
        message, depth, copies = fifos.get(stage, (0, 0, 0))
        m20k = copies * fifo_m20k(message, depth) + units[stage] * math.ceil(8 * arrays.get(stage, 0) / M20K_BITS)
        stages[stage] = StreamStageEstimate(
            units=units[stage],
            lanes=width,
            fifo_depth=depth,
            dsp=units[stage] * dsp,
            m20k=m20k,
            cycles=-(-items[stage] // units[stage]),
        )
    cube_bytes = 16 * sum(6 * s * s for s in counts.cube_sizes)
    # Global traffic: the NDRange form's compulsory bytes (an upper bound: the stream passes the
    # triangles, the tile rows and the main view's rgb on chip instead), less the cube maps'
    # reads, which `fits_device` adds back where the cube buffers do not fit on chip.
    traffic = frame_traffic(counts)
    return StreamEstimate(
        stages=stages,
        cube_m20k=math.ceil(8 * cube_bytes / M20K_BITS),
        cube_bytes=cube_bytes,
        bytes_per_frame=max(int(sum(traffic.values())) - cube_bytes, 0),
        channels=channels,
    )


@dataclass(frozen=True)
class DeviceBudget:
    """An FPGA's published resources, and the clock its kernels are assumed to reach."""

    name: str
    alms: int
    dsp: int
    m20k: int
    fmax_mhz: float  # an assumption, not a datasheet figure: aoc reports the real one
    bandwidth_gbs: float  # a typical board's external memory, not the chip's


# Published figures (Intel's device overviews): ALMs, variable-precision DSP blocks (hard
# fp32 multiply-add), M20K blocks. fmax and board bandwidth are typical values, to be replaced
# by a compile's report and the board's datasheet.
DEVICE_BUDGETS = {
    "arria10": DeviceBudget("Intel Arria 10 GX 1150", 427_200, 1_518, 2_713, 250.0, 34.1),
    "stratix10": DeviceBudget("Intel Stratix 10 GX 2800", 933_120, 5_760, 11_721, 400.0, 76.8),
}


def fits_device(est: StreamEstimate, budget: DeviceBudget, fps: float = DEFAULT_FPS) -> tuple:
    """(fits, cube maps on chip): the DSPs and M20Ks hold, with the cube buffers on chip where
    they fit, and the global traffic (with the cube maps' reads where they do not) at `fps`
    stays within the board's bandwidth."""
    if est.dsp > budget.dsp or est.m20k > budget.m20k:
        return False, False
    on_chip = est.m20k + est.cube_m20k <= budget.m20k
    traffic = est.bytes_per_frame + (0 if on_chip else est.cube_bytes)
    return traffic * fps / 1e9 <= budget.bandwidth_gbs, on_chip


def choose_stream_units(base: RenderSettings, counts: FrameCounts, view_sizes, budget: DeviceBudget) -> list:
    """Every replication of setup, raster and shade (1, 2 or 4 units each) at every shade width
    (4, 8 or 16 lanes, up to the tile; all image-neutral) with its estimate, fitting ones first,
    then fastest (fewest bottleneck cycles), then fewest DSPs: [(settings, estimate, fits,
    cube maps on chip)]; the first that fits is the choice."""
    import dataclasses
    import itertools

    rows = []
    lane_choices = [n for n in (4, 8, 16) if n <= base.tile]
    for lanes, s_units, r_units, h_units in itertools.product(lane_choices, UNITS, UNITS, UNITS):
        settings = dataclasses.replace(
            base,
            pipeline="stream",
            shade_lanes=lanes,
            stream_setup_units=s_units,
            stream_raster_units=r_units,
            stream_shade_units=h_units,
        )
        est = estimate_stream(settings, counts, view_sizes)
        rows.append((settings, est, *fits_device(est, budget)))
    rows.sort(key=lambda r: (not r[2], r[1].cycles, r[1].dsp))
    return rows
