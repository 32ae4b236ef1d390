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
        # the sort's local key and value block, the traversal's stack of nodes and distances
        "bvh": 8 * settings.sort_block // 2,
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
    """A measured setting with its estimate: one row of the tune table."""

    settings: RenderSettings
    knobs: dict
    median_ms: float
    stage_ms: dict
    estimate: Estimate
    fits: bool = True


def choose(candidates: list, budget: Budget):
    """Marks each candidate's `fits` and returns the fastest fitting one (None if none fits)."""
    for c in candidates:
        c.fits = budget.fits(c.estimate)
    fitting = [c for c in candidates if c.fits]
    return min(fitting, key=lambda c: c.median_ms) if fitting else None
