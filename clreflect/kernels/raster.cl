/* raster.cl: the raster stage, per-tile triangle lists to a visibility buffer.
 *
 * Consumes: tile_info  int4 x num_tiles (view, first pixel column, first pixel row, 0)
 *           tile_offset, tile_count, tile_tris (bin.cl); records (setup.cl)
 *           view_info  int4 x CLR_VINFO_ROWS per view; views float4 (w of CLR_VIEW_EYE = 1/far)
 * Produces: vis_id     int   x total pixels: the triangle id of the nearest piece (-1 where
 *           empty), each view's pixels row-major from its first pixel (view_info). The
 *           depths (1/w) stay in the work-item's tile: no later stage reads them (shade
 *           takes the distance from the interpolated world position).
 * One work-item rasterizes one CLR_TILE x CLR_TILE tile, a row at a time as a CLR_TILE-wide
 * vector: exact integer edge functions (fill rule folded into C by setup.cl), a 1/w
 * depth test with ties broken towards the lower triangle id (order-independent).
 * Edge values start at the tile origin in 64 bits, are clamped to +-2^30 (the sign over
 * the tile is unchanged, steps inside a tile stay below 2^30) and then step in 32 bits.
 * Knobs: CLR_WG_RASTER (8), CLR_TILE_LOG2 (4: 16-wide rows; 3: 8-wide), CLR_SUBPIXEL_BITS,
 *        CLR_PREFETCH_AHEAD (common/target.h; the host sets it on PoCL's CPU device, host/fitted.py).
 */
#include "common/layout.h"
#include "common/raster.h"
#include "common/target.h"

#ifndef CLR_WG_RASTER
#define CLR_WG_RASTER 8
#endif
/* CLR_PREFETCH_AHEAD (common/target.h): tiles ahead whose vis_id rows each work-item
 * prefetches for writing: a tile's rows are a view width apart, one cache line each, and
 * stores that miss in cache would hold up the store buffer. */

__kernel __attribute__((reqd_work_group_size(CLR_WG_RASTER, 1, 1)))
void raster_tiles(__global const int4 *restrict tile_info,
                  __global const int *restrict tile_offset,
                  __global const int *restrict tile_count,
                  __global const int *restrict tile_tris,
                  __global const int4 *restrict rec_edge_a,
                  __global const int4 *restrict rec_edge_b,
                  __global const long4 *restrict rec_edge_c,
                  __global const int4 *restrict rec_bbox,
                  __global const float4 *restrict rec_depth,
                  __global const int4 *restrict view_info,
                  __global const float4 *restrict views,
                  __global int *restrict vis_id,
                  int num_tiles)
{
    int t = get_global_id(0);
    if (t >= num_tiles)
        return;
    int4 info = tile_info[t];
    int view = info.x, px0 = info.y, py0 = info.z;
    int4 size = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
    float inv_far = views[view * CLR_VIEW_ROWS + CLR_VIEW_EYE].w;
#if CLR_PREFETCH_AHEAD > 0
    int4 next = tile_info[CLR_MIN(t + CLR_PREFETCH_AHEAD, num_tiles - 1)];
    int4 next_size = view_info[next.x * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
    for (int r = 0; r < CLR_TILE; ++r)
        CLR_PREFETCH_WRITE(vis_id + next_size.w + CLR_MIN(next.z + r, next_size.y - 1) * next_size.x + next.y);
#endif

    row_float depth[CLR_TILE];
    row_int ids[CLR_TILE];
    raster_tile(depth, ids, inv_far, tile_tris, tile_offset[t], tile_count[t], rec_edge_a, rec_edge_b, rec_edge_c,
                rec_bbox, rec_depth, px0, py0, (int2)(0, 0));
    int cols = CLR_MIN(CLR_TILE, size.x - px0);
    for (int r = 0; r < CLR_TILE; ++r) {
        int y = py0 + r;
        if (y >= size.y)
            break;
        store_tile_row(vis_id, size.w + y * size.x + px0, ids[r], cols);
    }
}
