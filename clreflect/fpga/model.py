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
  id rows, 8 * T^2 + 8 * T bytes for T = CLR_TILE; bin: the per-tile counters,
  4 * CLR_BIN_TILES^2; setup: two 8-vertex clip polygons and the edge arrays, 352; the
  other stages: none). ``bram_kib = sum(bram_s) / 1024``.
* Global traffic per frame: the bytes each stage reads and writes, from the buffer element
  sizes in `clreflect.host.pipeline` and the frame's counts (see `frame_bytes`);
  ``bandwidth_gbs = bytes_per_frame * fps / 1e9`` at the budget's frame rate (default 60).

A setting fits a budget when each given limit holds (``dsp <= dsp``, ``bram_kib <= bram_kib``,
``bandwidth_gbs <= bandwidth_gbs``); among the fitting settings the one with the lowest
measured frame time on the current device is chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..io.tables import option_items
from ..scene.model import SceneError
from ..settings import RenderSettings

STAGES = ("vertex", "setup", "bin", "raster", "shade", "output")

# Intel Arria 10 / Stratix 10 / Agilex DSP blocks have a hard fp32 multiply-add; AMD's
# DSP48 needs about three per fp32 multiply-add, so scale DSP numbers by ~3 for AMD parts.
DSP_PER_FMA = 1
DSP_PER_SPECIAL = 8   # a pipelined fp32 divide, sqrt, rsqrt, exp2 or log2 core (rough)
DSP_PER_IMUL32 = 2    # 32 x 32 -> low 32 bits on 27 x 27 multipliers
DSP_PER_IMUL64 = 4    # 32 x 32 -> 64-bit product (the raster/setup edge functions)
DEFAULT_FPS = 60.0


@dataclass(frozen=True)
class Ops:
    """Operation counts of one datapath copy (see the module docstring)."""

    fma: int = 0
    special: int = 0
    imul32: int = 0
    imul64: int = 0

    def dsp(self) -> int:
        return (self.fma * DSP_PER_FMA + self.special * DSP_PER_SPECIAL
                + self.imul32 * DSP_PER_IMUL32 + self.imul64 * DSP_PER_IMUL64)


# stage -> (ops per vector lane, ops once per work-item), read off the kernel sources.
STAGE_OPS = {
    # two affine points, the 4x4 clip product, the normal's 3x3 product and normalize
    "vertex": (Ops(fma=40, special=1, imul32=2), Ops()),
    # perspective divide, snap, 1/w plane, one clip-loop body; 64-bit edge constants
    "setup": (Ops(fma=32, special=3, imul32=4, imul64=6), Ops()),
    # bounding-box tests and shifts are logic; tile index and record base multiply
    "bin": (Ops(imul32=2), Ops()),
    # per lane: the depth start value and step, the lane offsets of three edges;
    # per tile and triangle: the 64-bit edge start values
    "raster": (Ops(fma=2, imul32=3), Ops(imul64=6)),
    # pixel ray, barycentrics, interpolation, two textures, one light, reflection
    # vector, one march step, a bilinear cube-map sample, the mix
    "shade": (Ops(fma=309, special=22, imul32=20), Ops()),
    # per channel: the log2 (6) and exp2 (5) polynomials, the scale by 1 / 2.4, the
    # exponent's conversion and the final multiply-add (the rest is logic)
    "output": (Ops(fma=14), Ops()),
}

SETUP_PRIVATE_BYTES = 2 * 8 * 16 + 96


def vector_width(settings: RenderSettings, stage: str) -> int:
    """The explicit vector width of one work-item of `stage`."""
    return {"raster": settings.tile, "shade": settings.shade_lanes, "output": 16}.get(stage, 1)


def private_bytes(settings: RenderSettings, stage: str) -> int:
    """Bytes of private arrays one work-item of `stage` holds on chip."""
    t = settings.tile
    return {"raster": 8 * t * t + 8 * t, "bin": 4 * settings.bin_tiles ** 2,
            "setup": SETUP_PRIVATE_BYTES}.get(stage, 0)


@dataclass(frozen=True)
class FrameCounts:
    """The counts of one frame that the traffic estimate needs.

    Attributes
    ----------
    num_verts, num_tris : scene vertices and triangles.
    num_views : main camera + 6 per cube map.
    pixels : pixels of all views; main_pixels : those of the main camera.
    num_tiles, num_bins : raster tiles and binning work-items over all views.
    tile_entries : tile-list entries the bin stage wrote (measured: `stats['tile_entries']`).
    clipped_pieces : extra records from clipping (measured: `stats['clipped_pieces']`).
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


RECORD_BYTES = 16 + 16 + 32 + 16 + 16   # rec_edge_a, rec_edge_b, rec_edge_c, rec_bbox, rec_depth
SHADE_PIXEL_READ = 4 + 16 + 3 * (16 + 16 + 16 + 8) + 4 * 16   # vis_id, tri, 3 vertices, 4 texel taps


def frame_bytes(c: FrameCounts) -> dict:
    """Global bytes read + written per frame, per stage.

    vertex: reads positions, normals (16 B) and object ids (4 B) per vertex, writes world
      position and normal (32 B) per vertex and a clip position (16 B) per vertex and view.
    setup: reads a triangle (16 B) and three clip positions (48 B) per triangle and view,
      writes a 96 B record per triangle and view and per clipped piece.
    bin: every bin reads the bounding box (16 B) of each of its view's records twice (count,
      then write) and the view tag (16 B) of every clipped piece twice, writes 4 B per
      tile-list entry and offset + count (8 B) per tile.
    raster: reads tile info, offset, count (24 B) per tile and per entry the index (4 B)
      and the record (96 B), writes the id (4 B) per pixel.
    shade: per pixel reads the id, triangle, three vertices (clip, world, normal, uv) and
      four texel taps (SHADE_PIXEL_READ bytes; every pixel counted as covered, an upper
      bound), writes 16 B.
    output: reads packed linear rgb (12 B) and writes sRGB (3 B) per main-view pixel.
    """
    bins_per_view = c.num_bins / max(c.num_views, 1)
    return {
        "vertex": c.num_verts * (16 + 16 + 4 + 32) + c.num_views * c.num_verts * 16,
        "setup": c.num_views * c.num_tris * (16 + 48) + (c.num_views * c.num_tris + c.clipped_pieces) * RECORD_BYTES,
        "bin": int(2 * bins_per_view * (c.num_views * c.num_tris * 16 + c.clipped_pieces * 32))
        + c.tile_entries * 4 + c.num_tiles * 8,
        "raster": c.num_tiles * 24 + c.tile_entries * (4 + RECORD_BYTES) + c.pixels * 4,
        "shade": c.pixels * (SHADE_PIXEL_READ + 16),
        "output": c.main_pixels * (12 + 3),
    }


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

    stages: dict   # stage -> StageEstimate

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
    traffic = frame_bytes(counts)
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
        return ((self.dsp is None or est.dsp <= self.dsp)
                and (self.bram_kib is None or est.bram_kib <= self.bram_kib)
                and (self.bandwidth_gbs is None or est.bandwidth_gbs(self.fps) <= self.bandwidth_gbs))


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
