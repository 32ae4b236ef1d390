"""One thin wrapper per kernel file: fetches its cl.Kernels once and only enqueues.

Each wrapper's `name` is the stage name, the `.cl` file's stem and the profiling label.
Arguments are bound by name: a launch passes the buffers (by buffer name) and its scalars,
and `contract.kernel_args` puts them in the kernel's declared order (host/contract.py).
Wrappers never allocate and never wait; the pipeline owns buffers, order and events.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from . import contract

# OpenCL C scalar argument types to NumPy's.
SCALAR_DTYPES = {"int": np.int32, "float": np.float32}


class Launcher:
    """One kernel with its scalar argument types set from the contract."""

    def __init__(self, program: cl.Program, kernel_name: str):
        self.name = kernel_name
        self.kernel = cl.Kernel(program, kernel_name)
        self.kernel.set_scalar_arg_dtypes(
            [SCALAR_DTYPES[a.ctype] if a.scalar else None for a in contract.contract_kernel(kernel_name).args]
        )

    def __call__(self, queue, global_size, local_size, bindings: dict, wait_for=()):
        """Enqueues over `global_size` (its first dimension rounded up to `local_size`'s)."""
        global_size = (contract.round_up(global_size[0], local_size[0]),) + tuple(global_size[1:])
        return self.kernel(
            queue, global_size, local_size, *contract.kernel_args(self.name, bindings), wait_for=list(wait_for)
        )


class Stage:
    """Base: the stage's main kernel and its required work-group size."""

    name = ""
    kernel_name = ""

    def __init__(self, program: cl.Program, local_size: int):
        self.launch = Launcher(program, self.kernel_name)
        self.local_size = local_size

    def _enqueue(self, queue, global_size, bindings: dict, wait_for):
        local_size = (self.local_size,) + (1,) * (len(global_size) - 1)
        return self.launch(queue, global_size, local_size, bindings, wait_for)


class VertexStage(Stage):
    """Model space to world space and to every view's clip space (pos_world, nrm_world,
    pos_clip), vertex_lanes vertices per work-item."""

    name, kernel_name = "vertex", "transform_vertices"

    def __init__(self, program: cl.Program, local_size: int, lanes: int):
        super().__init__(program, local_size)
        self.lanes = lanes

    def enqueue(self, queue, b, num_verts, num_views, wait_for=()):
        # Each work-item takes `lanes` consecutive vertices (vertex_lanes).
        items = -(-num_verts // self.lanes)
        return self._enqueue(queue, (items,), dict(b, num_verts=num_verts, num_views=num_views), wait_for)


class SetupStage(Stage):
    """Clip-space triangles to culled, clipped, fixed-point records (the rec_* buffers,
    num_views * num_tris + max_extra of them) and the appended-piece counter.

    One work-group per row of setup_groups (layout.setup_groups, runs of wg_setup *
    setup_lanes triangles: each work-item takes setup_lanes of them): the first `num_groups`
    rows are launched (all, or view 0's alone).
    """

    name, kernel_name = "setup", "setup_triangles"

    def enqueue(self, queue, b, num_groups, num_tris, num_verts, num_views, max_extra, wait_for=()):
        args = dict(b, num_tris=num_tris, num_verts=num_verts, num_views=num_views, max_extra=max_extra)
        return self._enqueue(queue, (num_groups * self.local_size,), args, wait_for)


class BinStage(Stage):
    """Records to per-tile lists: tile_offset, tile_count (num_tiles,) and tile_tris (pool) int32.

    Four launches (bin.cl): bound_chunks (chunk_bbox, each run of 2**chunk_log2 records
    bounded), count_bins (tile_count, bin_entries), scan_bins (bin_first, the 64-bit prefix
    sum; bin_first[num_bins] = the entries needed) and write_bins.
    """

    name, kernel_name = "bin", "write_bins"

    def __init__(self, program: cl.Program, local_size: int, bound_local_size: int, chunk_log2: int):
        super().__init__(program, local_size)
        self.bound = Launcher(program, "bound_chunks")
        self.count = Launcher(program, "count_bins")
        self.scan = Launcher(program, "scan_bins")
        self.bound_local_size = bound_local_size
        self.chunk_log2 = chunk_log2

    def num_chunks(self, num_tris: int) -> int:
        return -(-num_tris >> self.chunk_log2)

    def enqueue(self, queue, b, num_bins, num_tris, num_views, max_extra, pool_capacity, wait_for=()):
        """Four launches, chained; returns their events in order."""
        num_chunks = self.num_chunks(num_tris)
        args = dict(
            b,
            num_bins=num_bins,
            num_tris=num_tris,
            num_views=num_views,
            max_extra=max_extra,
            pool_capacity=pool_capacity,
            num_chunks=num_chunks,
        )
        bound = self.bound(queue, (num_chunks, num_views), (self.bound_local_size, 1), args, wait_for)
        count = self.count(queue, (num_bins,), (self.local_size,), args, [bound])
        scan = self.scan(queue, (1,), (1,), args, [count])
        write = self._enqueue(queue, (num_bins,), args, [scan])
        return bound, count, scan, write


class RasterStage(Stage):
    """Tile lists to the visibility buffer vis_id (int32, the nearest triangle), one per pixel."""

    name, kernel_name = "raster", "raster_tiles"

    def enqueue(self, queue, b, num_tiles, wait_for=()):
        return self._enqueue(queue, (num_tiles,), dict(b, num_tiles=num_tiles), wait_for)


class ShadeStage(Stage):
    """Visibility buffer to linear RGB + distance for a run of same-purpose views, `lanes`
    neighbouring pixels per work-item.

    Cube faces (reflect False) write float4 pixels to cube_texels (with colors False the
    distance alone: a hybrid reflector's faces); the main view (reflect True) writes rgb
    (float32 x 3) and distance (float32) per pixel, packed. Both count in stats; the main view
    reads the cube maps (cube_texels).
    """

    name, kernel_name = "shade", "shade_pixels"

    def __init__(self, program: cl.Program, local_size: int, lanes: int):
        super().__init__(program, local_size)
        self.lanes = lanes

    def enqueue(
        self,
        queue,
        b,
        width,
        height,
        view_first,
        num_views,
        out_offset,
        reflect,
        num_verts,
        num_lights,
        env_size,
        colors=True,
        wait_for=(),
    ):
        # Neither launch reads what it writes: the cube faces read env_texels in place of the
        # cube maps and their mip chains, and the main view's float4 output (not written) is a
        # one-element stand-in.
        cube_in, out = (b["cube_texels"], b["unused_out"]) if reflect else (b["env_texels"], b["cube_texels"])
        args = dict(
            b,
            cube_texels=cube_in,
            cube_mips=b["cube_mips"] if reflect else b["env_texels"],
            out=out,
            num_verts=num_verts,
            num_lights=num_lights,
            env_size=env_size,
            view_first=view_first,
            out_offset=out_offset,
            reflect=int(reflect),
            colors=int(colors),
        )
        return self._enqueue(queue, (-(-width // self.lanes), height, num_views), args, wait_for)


class SamplesStage(Stage):
    """Multisampling of the main view (samples.cl): raster_samples writes each main-view
    pixel's sample ids (vis_samples); resolve_samples shades the other triangles of the pixels
    whose samples disagree with their centre, once per triangle, and averages into rgb."""

    name, kernel_name = "samples", "resolve_samples"

    def __init__(self, program: cl.Program, raster_local_size: int, shade_local_size: int, lanes: int):
        super().__init__(program, shade_local_size)
        self.raster = Launcher(program, "raster_samples")
        self.raster_local_size = raster_local_size
        self.lanes = lanes

    def enqueue_raster(self, queue, b, num_main_tiles, wait_for=()):
        """raster_samples over the main view's tiles (the plan's first `num_main_tiles`)."""
        return self.raster(
            queue, (num_main_tiles,), (self.raster_local_size,), dict(b, num_tiles=num_main_tiles), wait_for
        )

    def enqueue(self, queue, b, width, height, num_lights, env_size, wait_for=()):
        args = dict(b, num_lights=num_lights, env_size=env_size)
        return self._enqueue(queue, (-(-width // self.lanes), height), args, wait_for)


class CubeMipStage(Stage):
    """A rendered cube map (cube_texels) to its mip chain (cube_mips, common/cubemip.h): one
    launch per level, 2 x 2 texels of a face averaged into one, each level from the last."""

    name, kernel_name = "cubemip", "build_cube_mip"

    @staticmethod
    def levels(size: int) -> int:
        """The chain's levels for a face of `size` texels (level 0 included): halvings while even."""
        levels = 1
        while size > 1 and size % 2 == 0:
            size //= 2
            levels += 1
        return levels

    def enqueue(self, queue, b, first_texel, size, wait_for=()):
        """The levels 1.. of the cube map at `first_texel` of face `size`, chained; their events."""
        events, after = [], list(wait_for)
        for level in range(1, self.levels(size)):
            args = dict(b, first_texel=first_texel, size=size, level=level)
            ev = self._enqueue(queue, (size >> level, size >> level, 6), args, after)
            events.append(ev)
            after = [ev]
        return events


class OutputStage(Stage):
    """The main view's packed linear rgb (float32 x 3 per pixel) to packed srgb (uint8 x 3),
    16 channels per work-item; both buffers hold num_pixels rounded up to 16."""

    name, kernel_name = "output", "encode_output"

    def enqueue(self, queue, b, num_pixels, wait_for=()):
        num_chunks = 3 * -(-num_pixels // 16)
        return self._enqueue(queue, (num_chunks,), dict(b, num_chunks=num_chunks), wait_for)


class BvhStage(Stage):
    """World-space triangles (pos_world, tris) to the BVH: bvh_lo / bvh_hi node boxes (an
    implicit complete binary tree, 2 * num_leaves) and the leaf-ordered bvh_tri_v / bvh_tri_id.

    Launches (bvh.cl): morton_codes; an LSD radix sort of the num_tris keys, per pass
    radix_count, radix_scan and radix_scatter, bvh_keys / bvh_values and their _swap buffers
    trading places between passes (morton_codes writes to the pair the first pass reads, so
    that the last pass lands in bvh_keys / bvh_values); bvh_leaves; bvh_levels bottom up,
    each launch joining log2(local size) + 1 levels (the levels a work-group's nodes span).
    """

    name, kernel_name = "bvh", "bvh_leaves"

    def __init__(self, program: cl.Program, local_size: int, radix_bits: int, radix_run: int, leaf: int):
        super().__init__(program, local_size)
        self.morton = Launcher(program, "morton_codes")
        self.radix_count = Launcher(program, "radix_count")
        self.radix_scan = Launcher(program, "radix_scan")
        self.radix_scatter = Launcher(program, "radix_scatter")
        self.levels = Launcher(program, "bvh_levels")
        self.radix_bits, self.radix_block, self.leaf = radix_bits, local_size * radix_run, leaf

    def enqueue(self, queue, b, num_tris, num_keys, skipped=(0, 0), wait_for=()):
        """The build's launches over num_tris triangles, chained: all of tris but the range
        `skipped` (first, count); returns (kernel name, event) pairs in order."""
        wg = (self.local_size,)
        num_leaves = num_keys // self.leaf
        num_groups = -(-num_tris // self.radix_block)
        num_counts = (1 << self.radix_bits) * num_groups
        args = dict(b, num_tris=num_tris, num_keys=num_tris, num_leaves=num_leaves)
        args.update(first_skipped=skipped[0], num_skipped=skipped[1])
        args.update(num_groups=num_groups, num_counts=num_counts)
        shifts = contract.radix_shifts(self.radix_bits)
        pairs = [("bvh_keys", "bvh_values"), ("bvh_keys_swap", "bvh_values_swap")]
        # Pass p reads pairs[(len(shifts) - p) % 2]: the last one reads the swap pair.
        first = pairs[len(shifts) % 2]
        events = [
            (
                "morton_codes",
                self.morton(queue, (num_tris,), wg, dict(args, bvh_keys=b[first[0]], bvh_values=b[first[1]]), wait_for),
            )
        ]
        for p, shift in enumerate(shifts):
            src, dst = pairs[(len(shifts) - p) % 2], pairs[(len(shifts) - p + 1) % 2]
            bound = dict(args, shift=shift, bvh_keys=b[src[0]], bvh_values=b[src[1]])
            bound.update(bvh_keys_swap=b[dst[0]], bvh_values_swap=b[dst[1]])
            groups = (num_groups * self.local_size,)
            events.append(("radix_count", self.radix_count(queue, groups, wg, bound, [events[-1][1]])))
            scan = self.radix_scan(queue, (contract.WG_SCAN,), (contract.WG_SCAN,), bound, [events[-1][1]])
            events.append(("radix_scan", scan))
            events.append(("radix_scatter", self.radix_scatter(queue, groups, wg, bound, [events[-1][1]])))
        events.append(("bvh_leaves", self._enqueue(queue, (num_leaves,), args, [events[-1][1]])))
        level = num_leaves // 2
        while level >= 1:
            bound = dict(args, level_first=level)
            events.append(("bvh_levels", self.levels(queue, (level,), wg, bound, [events[-1][1]])))
            # A work-group of local_size nodes finished the levels up to its subtree's root.
            level //= 2 * self.local_size
        return events


class TraceStage(Stage):
    """Rays (ray_origin with its weight in w, ray_dir) to their nearest hits through the BVH:
    ray_hit (u, v, t, 0) and ray_hit_id, a ray per work-item."""

    name, kernel_name = "trace", "trace_nearest"

    def enqueue(self, queue, b, num_rays, num_leaves, wait_for=()):
        return self._enqueue(queue, (num_rays,), dict(b, num_rays=num_rays, num_leaves=num_leaves), wait_for)


class ReflectStage(Stage):
    """The main view's traced reflections (reflect.cl): count_rays and scan_rays place the
    pixels shade flagged in a dense ray list, reflect_rays makes their rays, shade_hits lights
    their hits after each trace (and continues mirrored rays), composite_rays mixes the gathered
    colours into rgb."""

    name, kernel_name = "reflect", "shade_hits"

    def __init__(self, program: cl.Program, local_size: int, lanes: int):
        super().__init__(program, local_size)
        self.count = Launcher(program, "count_rays")
        self.scan = Launcher(program, "scan_rays")
        self.rays = Launcher(program, "reflect_rays")
        self.composite = Launcher(program, "composite_rays")
        self.lanes = lanes

    @staticmethod
    def num_runs(width, height) -> int:
        return -(-width // contract.CONSTANT["REFLECT_RUN"]) * height

    def enqueue_rays(self, queue, b, width, height, ray_offset, cube_first_pixel, num_objects, wait_for=()):
        """count_rays, scan_rays and reflect_rays; returns their events. ray_offsets[num_runs]
        holds the rays' total once the last is done. `cube_first_pixel`: where the cube faces'
        ids start in vis_id (cube-map texel t's at cube_first_pixel + t)."""
        args = dict(
            b,
            ray_offset=ray_offset,
            cube_first_pixel=cube_first_pixel,
            num_objects=num_objects,
            num_runs=self.num_runs(width, height),
        )
        runs = (-(-width // contract.CONSTANT["REFLECT_RUN"]), height)
        wg = (self.local_size, 1)
        count = self.count(queue, runs, wg, args, wait_for)
        scan = self.scan(queue, (contract.WG_SCAN,), (contract.WG_SCAN,), args, [count])
        return [count, scan, self.rays(queue, runs, wg, args, [scan])]

    def enqueue_hits(self, queue, b, num_rays, num_lights, env_size, last_bounce, ray_offset, wait_for=()):
        args = dict(
            b,
            num_rays=num_rays,
            num_lights=num_lights,
            env_size=env_size,
            last_bounce=int(last_bounce),
            ray_offset=ray_offset,
        )
        return self._enqueue(queue, (-(-num_rays // self.lanes),), args, wait_for)

    def enqueue_composite(self, queue, b, num_rays, wait_for=()):
        return self.composite(queue, (num_rays,), (self.local_size,), dict(b, num_rays=num_rays), wait_for)


class StreamStages:
    """The streaming form's kernels (stream.cl), unit copies included, each launched as one
    work-item on a queue of its own: the kernels of a launch run at the same time and pass
    their data through channels, so none may wait for another to finish.

    `enqueue` starts one launch over views [view_first, view_first + num_views) and their
    tiles [tile_first, tile_first + num_tiles): the cube faces (reflect False: shade writes
    cube_texels) or the main view (reflect True: shade writes rgb and distance, and output
    srgb). Returns (kernel name, event) pairs.
    """

    name = "stream"

    def __init__(self, program: cl.Program, context, device, settings):
        units = {
            "stream_setup": settings.stream_setup_units,
            "stream_raster": settings.stream_raster_units,
            "stream_shade": settings.stream_shade_units,
        }
        self.kernels = {}
        for kernel in ("stream_vertex", "stream_setup", "stream_bin", "stream_raster", "stream_shade", "stream_output"):
            names = [contract.unit_kernel(kernel, u) for u in range(units[kernel])] if kernel in units else [kernel]
            self.kernels[kernel] = [Launcher(program, name) for name in names]
        profiling = cl.command_queue_properties.PROFILING_ENABLE
        self.queues = {
            launcher.name: cl.CommandQueue(context, device, properties=profiling)
            for launchers in self.kernels.values()
            for launcher in launchers
        }

    def enqueue(
        self,
        b,
        *,
        num_verts,
        num_tris,
        view_first,
        num_views,
        tile_first,
        num_tiles,
        max_records,
        tile_capacity,
        num_lights,
        env_size,
        out_offset,
        reflect,
        wait_for=(),
    ):
        cube_in, out = (b["cube_texels"], b["unused_out"]) if reflect else (b["env_texels"], b["cube_texels"])
        args = dict(
            b,
            cube_texels=cube_in,
            out=out,
            num_verts=num_verts,
            num_tris=num_tris,
            view_first=view_first,
            num_views=num_views,
            tile_first=tile_first,
            num_tiles=num_tiles,
            max_records=max_records,
            tile_capacity=tile_capacity,
            num_lights=num_lights,
            env_size=env_size,
            out_offset=out_offset,
            reflect=int(reflect),
        )
        events = []
        for kernel, launchers in self.kernels.items():
            if kernel == "stream_output" and not reflect:
                continue
            for launcher in launchers:
                event = launcher(self.queues[launcher.name], (1,), (1,), args, wait_for)
                events.append((kernel.removeprefix("stream_"), event))
        for queue in self.queues.values():
            queue.flush()
        return events
