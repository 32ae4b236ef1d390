"""RenderSettings: how to render, as opposed to what (the Scene).

Compile-time fields become `-D` macros in exactly one place,
`clreflect.host.program.build_options`, which is also the program-cache key.
Runtime fields are kernel arguments or host decisions.
"""

from __future__ import annotations

from dataclasses import dataclass

from .scene.model import CUBE_FILTERS, SAMPLE_COUNTS, TEXTURE_MIP_FILTERS, SceneError, check_choice, check_int

PIPELINES = ("ndrange", "stream")


@dataclass(frozen=True)
class RenderSettings:
    """Rendering knobs.

    Attributes
    ----------
    tile_log2 : raster tile edge is 2**tile_log2 pixels (3 or 4); also the raster vector width.
    bin_tiles_log2 : a binning work-item owns (2**bin_tiles_log2)^2 tiles.
    bin_chunk_log2 : binning skips runs of 2**bin_chunk_log2 records by their joint bounding box.
    subpixel_bits : fixed-point snapping precision of the rasterizer (2..4; with the 8192-pixel
        viewport and guard band, more bits could overflow the 32-bit in-tile edge steps).
    shade_lanes : pixels one shade work-item processes as one vector (4, 8 or 16).
    setup_lanes : triangles one setup work-item takes as lane vectors (4, 8 or 16), or 1: one
        triangle at a time, the scalar reference path (a setup work-group covers
        wg_setup * setup_lanes triangles; the records are the same at every width).
    vertex_lanes : vertices one vertex work-item transforms, their clip positions as lane
        vectors (4, 8 or 16), or 1: one vertex at a time, the scalar reference path (the same
        bits at every width).
    wg_vertex, wg_setup, wg_bound, wg_bin, wg_raster, wg_shade, wg_output, wg_mip : work-group
        sizes (wg_bound: binning's chunk bounds, a work-item per chunk and view; wg_mip: the
        cube maps' mip chains, cube_filter "trilinear").
    march_steps, march_refine : linear steps and secant refinements of the `depth` method.
    hybrid_march_steps, hybrid_march_refine : the same of the `hybrid` method, whose march only
        names the triangle a ray should hit (the hit is verified): 16 and 2 by default.
    cube_filter : reflection filtering: "bilinear", "nearest", or "trilinear" (each cube map
        gets a mip chain every frame, and each pixel looks up the level that its reflected
        ray cone covers, docs/reflections.md).
    samples : samples per pixel of the main view (1, 4 or 8): multisampling at the standard
        Direct3D positions, each distinct triangle of a pixel shaded once (samples.cl); cube
        faces keep one.
    texture_filter : "bilinear" (each texture's own filter, bilinear or nearest, at full
        resolution), "trilinear" (each texture gets a mip chain when the scene is uploaded,
        and each pixel samples the level its uv footprint covers) or "anisotropic" (up to 16
        trilinear taps along the footprint's longer axis); docs/reflections.md.
    fast_math : build with -cl-fast-relaxed-math.
    initial_pool : initial tile-list pool capacity in entries (grows on overflow).
    initial_extra : initial capacity for clipped triangle pieces (grows on overflow).
    max_bounces : mirror bounces a `traced` or `hybrid` reflector's rays follow (1..8; 2 by
        default: a mirror seen in a mirror shows its own reflection, the third mirror its C_lit).
    wg_bvh, radix_bits, radix_run, bvh_leaf : the BVH build's work-group size, the digit bits
        of each radix-sort pass (1..8; the 30-bit keys take ceil(30 / radix_bits) passes, each
        group counting 2^radix_bits x wg_bvh digits in local memory), the keys each work-item
        of a radix group takes (a power of two, 1..256), the triangles per leaf (1..16, a power
        of two).
    wg_trace, trace_stack : the traversal's work-group size and stack entries (the tree's depth
        must fit: 16..64).
    wg_reflect : work-group size of the reflected rays' generation, shading and compositing.
    keep_bvh : keep the last frame's BVH while the scene's geometry is the same (the same
        scene, or one that only moves the camera); off by default, so that every traced frame
        rebuilds it (what the benchmarks measure, and what an animated world needs).
    pipeline : "ndrange" (the stages as NDRange kernels that hand off through global memory)
        or "stream" (single-work-item kernels joined by channels, kernels/stream.cl; needs a
        device with cl_intel_channels, such as Intel's FPGA emulator; docs/fpga.md).
    stream_setup_units, stream_raster_units, stream_shade_units : the streaming form's copies
        of setup, raster and shade working side by side (1, 2 or 4 each).
    stream_depth_tris, stream_depth_pieces, stream_depth_rows, stream_depth_runs : the
        streaming form's FIFO depths, in messages, of its vertex -> setup, setup -> bin,
        raster -> shade and shade -> output channels.
    reuse_cube_maps : keep the last frame's cube maps while nothing they show has changed
        (geometry, transforms, materials, textures, lights, environment and the cube-face
        cameras, compared by content): a frame that only moves the main camera then renders
        and shades the main view alone. Off by default, so that every frame re-renders its six
        faces per reflector (what the benchmarks measure).
    """

    tile_log2: int = 4
    bin_tiles_log2: int = 4
    bin_chunk_log2: int = 6
    subpixel_bits: int = 4
    shade_lanes: int = 16
    setup_lanes: int = 1
    vertex_lanes: int = 1
    wg_vertex: int = 64
    wg_setup: int = 64
    wg_bound: int = 16
    wg_bin: int = 1
    wg_raster: int = 8
    wg_shade: int = 2
    wg_output: int = 64
    wg_mip: int = 16
    march_steps: int = 32
    march_refine: int = 4
    hybrid_march_steps: int = 16
    hybrid_march_refine: int = 2
    cube_filter: str = "bilinear"
    samples: int = 1
    texture_filter: str = "bilinear"
    fast_math: bool = False
    initial_pool: int = 1 << 16
    initial_extra: int = 1024
    reuse_cube_maps: bool = False
    max_bounces: int = 2
    keep_bvh: bool = False
    wg_bvh: int = 64
    radix_bits: int = 6
    radix_run: int = 16
    bvh_leaf: int = 4
    wg_trace: int = 64
    trace_stack: int = 32
    wg_reflect: int = 4
    pipeline: str = "ndrange"
    stream_setup_units: int = 1
    stream_raster_units: int = 1
    stream_shade_units: int = 1
    stream_depth_tris: int = 256
    stream_depth_pieces: int = 256
    stream_depth_rows: int = 64
    stream_depth_runs: int = 64

    def __post_init__(self):
        check_int(self.tile_log2, "settings.tile_log2", lo=3, hi=4)
        check_int(self.bin_tiles_log2, "settings.bin_tiles_log2", lo=0, hi=4)
        check_int(self.bin_chunk_log2, "settings.bin_chunk_log2", lo=0, hi=12)
        check_int(self.subpixel_bits, "settings.subpixel_bits", lo=2, hi=4)
        power_of_two = (
            "wg_vertex",
            "wg_setup",
            "wg_bound",
            "wg_bin",
            "wg_raster",
            "wg_shade",
            "wg_output",
            "wg_bvh",
            "wg_trace",
            "wg_reflect",
            "wg_mip",
        )
        for name in power_of_two:
            value = check_int(getattr(self, name), f"settings.{name}", lo=1, hi=1024)
            if value & (value - 1):
                raise SceneError(f"settings.{name}: must be a power of two, got {value}")
        if self.shade_lanes not in (4, 8, 16):
            raise SceneError(f"settings.shade_lanes: must be 4, 8 or 16, got {self.shade_lanes!r}")
        if self.setup_lanes not in (1, 4, 8, 16):
            raise SceneError(f"settings.setup_lanes: must be 1, 4, 8 or 16, got {self.setup_lanes!r}")
        if self.vertex_lanes not in (1, 4, 8, 16):
            raise SceneError(f"settings.vertex_lanes: must be 1, 4, 8 or 16, got {self.vertex_lanes!r}")
        check_int(self.march_steps, "settings.march_steps", lo=1, hi=1024)
        check_int(self.march_refine, "settings.march_refine", lo=0, hi=64)
        check_int(self.hybrid_march_steps, "settings.hybrid_march_steps", lo=1, hi=1024)
        check_int(self.hybrid_march_refine, "settings.hybrid_march_refine", lo=0, hi=64)
        check_choice(self.cube_filter, "settings.cube_filter", CUBE_FILTERS)
        check_choice(self.texture_filter, "settings.texture_filter", TEXTURE_MIP_FILTERS)
        if check_int(self.samples, "settings.samples", lo=1, hi=8) not in SAMPLE_COUNTS:
            raise SceneError(f"settings.samples: must be 1, 4 or 8, got {self.samples!r}")
        check_int(self.initial_pool, "settings.initial_pool", lo=1, hi=1 << 34)
        check_int(self.initial_extra, "settings.initial_extra", lo=1)
        check_int(self.max_bounces, "settings.max_bounces", lo=1, hi=8)
        check_int(self.radix_bits, "settings.radix_bits", lo=1, hi=8)
        for name, lo, hi in (("radix_run", 1, 256), ("bvh_leaf", 1, 16)):
            value = check_int(getattr(self, name), f"settings.{name}", lo=lo, hi=hi)
            if value & (value - 1):
                raise SceneError(f"settings.{name}: must be a power of two, got {value}")
        check_int(self.trace_stack, "settings.trace_stack", lo=16, hi=64)
        if not isinstance(self.keep_bvh, bool):
            raise SceneError(f"settings.keep_bvh: must be true or false, got {self.keep_bvh!r}")
        if not isinstance(self.reuse_cube_maps, bool):
            raise SceneError(f"settings.reuse_cube_maps: must be true or false, got {self.reuse_cube_maps!r}")
        check_choice(self.pipeline, "settings.pipeline", PIPELINES)
        for name in ("stream_setup_units", "stream_raster_units", "stream_shade_units"):
            if getattr(self, name) not in (1, 2, 4) or isinstance(getattr(self, name), bool):
                raise SceneError(f"settings.{name}: must be 1, 2 or 4, got {getattr(self, name)!r}")
        for name in ("stream_depth_tris", "stream_depth_pieces", "stream_depth_rows", "stream_depth_runs"):
            check_int(getattr(self, name), f"settings.{name}", lo=1, hi=1 << 16)
        if self.pipeline == "stream" and self.shade_lanes > self.tile:
            raise SceneError(
                f"settings.shade_lanes: the stream pipeline shades runs within a tile row, so at most "
                f"the tile's {self.tile} pixels, got {self.shade_lanes}"
            )
        # The streaming form has neither the mip stage nor the samples stage.
        if self.pipeline == "stream" and self.cube_filter == "trilinear":
            raise SceneError(
                'settings.cube_filter: "trilinear" needs the ndrange pipeline (no mip chains in the stream)'
            )
        if self.pipeline == "stream" and self.texture_filter != "bilinear":
            raise SceneError(
                f'settings.texture_filter: "{self.texture_filter}" needs the ndrange pipeline '
                "(no mip chains in the stream)"
            )
        if self.pipeline == "stream" and self.samples > 1:
            raise SceneError(
                f"settings.samples: {self.samples} needs the ndrange pipeline (the stream shades 1 sample)"
            )

    @property
    def tile(self) -> int:
        return 1 << self.tile_log2

    @property
    def bin_tiles(self) -> int:
        return 1 << self.bin_tiles_log2

    @classmethod
    def tuned(cls, device, scene=None) -> "RenderSettings":
        """What `clreflect tune` stored for `device` (for `scene`'s size class when given),
        else the defaults fitted to the device (`clreflect.host.fitted`). Stored tunings apply
        only when asked for, here or through `Renderer(settings="tuned")` and the CLI's
        `--tuned`."""
        from .fpga.tune import tuned_or_fitted

        return tuned_or_fitted(device, scene)
