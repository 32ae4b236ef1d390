"""One thin wrapper per kernel file: fetches its cl.Kernel once and only enqueues.

Each wrapper's `name` is the stage name, the `.cl` file's stem and the profiling label.
Wrappers never allocate and never wait; the pipeline owns buffers, order and events.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

I32 = np.int32


def round_up(n: int, multiple: int) -> int:
    return -(-max(n, 1) // multiple) * multiple


class Stage:
    """Base: a kernel, its scalar argument types and its required work-group size."""

    name = ""
    kernel_name = ""
    scalar_types = ()

    def __init__(self, program: cl.Program, local_size: int):
        self.kernel = cl.Kernel(program, self.kernel_name)
        self.kernel.set_scalar_arg_dtypes(self.scalar_types)
        self.local_size = local_size

    def _enqueue(self, queue, global_size, args, wait_for):
        global_size = (round_up(global_size[0], self.local_size),) + tuple(global_size[1:])
        local_size = (self.local_size,) + (1,) * (len(global_size) - 1)
        return self.kernel(queue, global_size, local_size, *args, wait_for=list(wait_for))


class VertexStage(Stage):
    """Model space to world space and to every view's clip space.

    Consumes pos_model, nrm_model (num_verts, 4) float32, vert_object (num_verts,) int32,
    objects, views; produces pos_world, nrm_world (num_verts, 4) and pos_clip
    (num_views * num_verts, 4) float32.
    """

    name, kernel_name = "vertex", "transform_vertices"
    scalar_types = (None,) * 8 + (I32, I32)

    def enqueue(self, queue, b, num_verts, num_views, wait_for=()):
        return self._enqueue(queue, (num_verts,),
                             (b["pos_model"], b["nrm_model"], b["vert_object"], b["objects"], b["views"],
                              b["pos_world"], b["nrm_world"], b["pos_clip"], num_verts, num_views), wait_for)


class SetupStage(Stage):
    """Clip-space triangles to culled, clipped, fixed-point records.

    Consumes tris (num_tris, 4) int32 and pos_clip; produces the rec_* tables
    (num_views * num_tris + max_extra rows) and counters[0] (pieces appended).
    """

    name, kernel_name = "setup", "setup_triangles"
    scalar_types = (None,) * 10 + (I32, I32, I32)

    def enqueue(self, queue, b, num_tris, num_verts, num_views, max_extra, wait_for=()):
        return self._enqueue(queue, (num_tris, num_views),
                             (b["tris"], b["pos_clip"], b["object_flags"], b["view_info"], b["rec_edge_a"],
                              b["rec_edge_b"], b["rec_edge_c"], b["rec_bbox"], b["rec_depth"], b["counters"],
                              num_tris, num_verts, max_extra), wait_for)


class BinStage(Stage):
    """Records to per-tile lists: tile_offset, tile_count (num_tiles,) and tile_tris (pool) int32.

    Four launches (bin.cl): bound_chunks (chunk_bbox, num_views * num_chunks int4, each run of
    2**chunk_log2 records bounded), count_bins (tile_count, bin_entries), scan_bins (bin_first,
    the 64-bit prefix sum; bin_first[num_bins] = the entries needed) and write_bins.
    """

    name, kernel_name = "bin", "write_bins"
    scalar_types = (None,) * 10 + (I32,) * 5

    def __init__(self, program: cl.Program, local_size: int, bound_local_size: int, chunk_log2: int):
        super().__init__(program, local_size)
        self.bound = cl.Kernel(program, "bound_chunks")
        self.bound.set_scalar_arg_dtypes((None, None, I32, I32))
        self.count = cl.Kernel(program, "count_bins")
        self.count.set_scalar_arg_dtypes((None,) * 8 + (I32,) * 4)
        self.scan = cl.Kernel(program, "scan_bins")
        self.scan.set_scalar_arg_dtypes((None, None, I32))
        self.bound_local_size = bound_local_size
        self.chunk_log2 = chunk_log2

    def num_chunks(self, num_tris: int) -> int:
        return -(-num_tris >> self.chunk_log2)

    def enqueue(self, queue, b, num_bins, num_tris, num_views, max_extra, pool_capacity, wait_for=()):
        """Four launches, chained; returns their events in order."""
        num_chunks = self.num_chunks(num_tris)
        wg = self.bound_local_size
        bound = self.bound(queue, (round_up(num_chunks, wg), num_views), (wg, 1),
                           b["rec_bbox"], b["chunk_bbox"], num_tris, num_chunks, wait_for=list(wait_for))
        records = (b["rec_bbox"], b["rec_edge_b"], b["chunk_bbox"], b["bin_info"], b["view_info"], b["counters"])
        bins = (round_up(num_bins, self.local_size),)
        count = self.count(queue, bins, (self.local_size,), *records, b["tile_count"], b["bin_entries"],
                           num_bins, num_tris, num_views, max_extra, wait_for=[bound])
        scan = self.scan(queue, (1,), (1,), b["bin_entries"], b["bin_first"], num_bins, wait_for=[count])
        write = self._enqueue(queue, (num_bins,),
                              records + (b["bin_first"], b["tile_offset"], b["tile_count"], b["tile_tris"],
                                         num_bins, num_tris, num_views, max_extra, pool_capacity), [scan])
        return bound, count, scan, write


class RasterStage(Stage):
    """Tile lists to the visibility buffer vis_id (int32, the nearest triangle), one per pixel."""

    name, kernel_name = "raster", "raster_tiles"
    scalar_types = (None,) * 12 + (I32,)

    def enqueue(self, queue, b, num_tiles, wait_for=()):
        return self._enqueue(queue, (num_tiles,),
                             (b["tile_info"], b["tile_offset"], b["tile_count"], b["tile_tris"],
                              b["rec_edge_a"], b["rec_edge_b"], b["rec_edge_c"], b["rec_bbox"], b["rec_depth"],
                              b["view_info"], b["views"], b["vis_id"], num_tiles), wait_for)


class ShadeStage(Stage):
    """Visibility buffer to linear RGB + distance for a run of same-purpose views, `lanes`
    neighbouring pixels per work-item.

    Cube faces (reflect False) write float4 pixels to cube_texels; the main view (reflect
    True) writes rgb (float32 x 3) and distance (float32) per pixel, packed. Both write
    stats[0..2]; the main view reads the cube maps (cube_texels).
    """

    name, kernel_name = "shade", "shade_pixels"
    scalar_types = (None,) * 19 + (I32,) * 6

    def __init__(self, program: cl.Program, local_size: int, lanes: int):
        super().__init__(program, local_size)
        self.lanes = lanes

    def enqueue(self, queue, b, width, height, view_first, num_views, out_offset, reflect,
                num_verts, num_lights, env_size, wait_for=()):
        # Neither launch reads what it writes: the cube faces read env_texels in place of the
        # cube maps, and the main view's float4 output (not written) is a one-element stand-in.
        cube_in, out = (b["cube_texels"], b["unused_out"]) if reflect else (b["env_texels"], b["cube_texels"])
        return self._enqueue(queue, (-(-width // self.lanes), height, num_views),
                             (b["vis_id"], b["tris"], b["pos_clip"], b["pos_world"], b["nrm_world"], b["uvs"],
                              b["objects"], b["object_flags"], b["views"], b["view_info"], b["lights"],
                              b["tex_table"], b["texels"], b["env_texels"], cube_in, out, b["rgb"], b["distance"],
                              b["stats"], num_verts, num_lights, env_size, view_first, out_offset, int(reflect)),
                             wait_for)


class OutputStage(Stage):
    """The main view's packed linear rgb (float32 x 3 per pixel) to packed srgb (uint8 x 3),
    16 channels per work-item; both buffers hold num_pixels rounded up to 16."""

    name, kernel_name = "output", "encode_output"
    scalar_types = (None,) * 2 + (I32,)

    def enqueue(self, queue, b, num_pixels, wait_for=()):
        num_chunks = 3 * -(-num_pixels // 16)
        return self._enqueue(queue, (num_chunks,), (b["rgb"], b["srgb"], num_chunks), wait_for)
