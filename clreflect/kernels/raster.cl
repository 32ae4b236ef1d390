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
 *        CLR_PREFETCH_AHEAD (0: none; the host sets 8 on PoCL's CPU device, host/program.py).
 */
#include "common/layout.h"
#include "common/fixed.h"
#include "common/ops.h"

#ifndef CLR_WG_RASTER
#define CLR_WG_RASTER 8
#endif
#ifndef CLR_TILE_LOG2
#define CLR_TILE_LOG2 4
#endif
/* Tiles ahead whose vis_id rows each work-item prefetches for writing (clang's
 * __builtin_prefetch, a CPU's prefetchw): a tile's rows are a view width apart, one cache
 * line each, and stores that miss in cache would hold up the store buffer. */
#ifndef CLR_PREFETCH_AHEAD
#define CLR_PREFETCH_AHEAD 0
#endif
#define CLR_TILE (1 << CLR_TILE_LOG2)

#if CLR_TILE_LOG2 == 4
typedef int16 row_int;
typedef float16 row_float;
#define ROW_LANES (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)
#define convert_row_float convert_float16
#elif CLR_TILE_LOG2 == 3
typedef int8 row_int;
typedef float8 row_float;
#define ROW_LANES (int8)(0, 1, 2, 3, 4, 5, 6, 7)
#define convert_row_float convert_float8
#else
#error "CLR_TILE_LOG2 must be 3 or 4"
#endif

/* A tile row of ids and its pixels one by one (vstore would be an out-of-line call, ops.h),
 * for rows that cannot be stored whole. */
typedef union {
    row_int v;
    int s[CLR_TILE];
} row_ints;

#define CLR_EDGE_CLAMP (1L << 30)

/* Edge value at pixel (x, y)'s centre, clamped so that in-tile steps cannot overflow. */
static inline int edge_at(long c, int a, int b, int x, int y)
{
    long e = c + ((long)a * x + (long)b * y) * CLR_SUBPIXELS;
    return (int)CLR_CLAMP(e, -CLR_EDGE_CLAMP, CLR_EDGE_CLAMP);
}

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
        __builtin_prefetch(vis_id + next_size.w + CLR_MIN(next.z + r, next_size.y - 1) * next_size.x + next.y, 1);
#endif

    row_float depth[CLR_TILE];
    row_int ids[CLR_TILE];
    for (int r = 0; r < CLR_TILE; ++r) {
        depth[r] = (row_float)(inv_far);
        ids[r] = (row_int)(-1);
    }
    row_int lanes = ROW_LANES;
    row_float lanes_f = convert_row_float(lanes);
    int begin = tile_offset[t], count = tile_count[t];
    for (int k = 0; k < count; ++k) {
        int rec = tile_tris[begin + k];
        int4 ea = rec_edge_a[rec];
        int4 eb = rec_edge_b[rec];
        long4 ec = rec_edge_c[rec];
        int4 bb = rec_bbox[rec];
        float4 dp = rec_depth[rec];
        int r0 = CLR_MAX(bb.y - py0, 0), r1 = CLR_MIN(bb.w - py0, CLR_TILE - 1);
        int y = py0 + r0;
        row_int e0 = edge_at(ec.x, ea.x, eb.x, px0, y) + lanes * (ea.x * CLR_SUBPIXELS);
        row_int e1 = edge_at(ec.y, ea.y, eb.y, px0, y) + lanes * (ea.y * CLR_SUBPIXELS);
        row_int e2 = edge_at(ec.z, ea.z, eb.z, px0, y) + lanes * (ea.z * CLR_SUBPIXELS);
        row_float z = dp.x * ((float)px0 + lanes_f) + (dp.y * (float)y + dp.z);
        row_int id = (row_int)(ea.w);
        /* From the first covered row, bounded by the tile (small triangles cover a row or two). */
        for (int dr = 0; dr < CLR_TILE; ++dr) {
            int r = r0 + dr;
            if (r > r1)
                break;
            row_int inside = (e0 >= 0) & (e1 >= 0) & (e2 >= 0);
            row_int closer = (z > depth[r]) | ((z == depth[r]) & (id < ids[r]));
            row_int take = inside & closer;
            depth[r] = take ? z : depth[r];
            ids[r] = take ? id : ids[r];
            e0 += eb.x * CLR_SUBPIXELS;
            e1 += eb.y * CLR_SUBPIXELS;
            e2 += eb.z * CLR_SUBPIXELS;
            z += dp.y;
        }
    }

    int cols = CLR_MIN(CLR_TILE, size.x - px0);
    for (int r = 0; r < CLR_TILE; ++r) {
        int y = py0 + r;
        if (y >= size.y)
            break;
        int base = size.w + y * size.x + px0;
        if (cols == CLR_TILE && (base & (CLR_TILE - 1)) == 0) {
            /* A whole row at a vector-aligned pixel (view widths and offsets that are
             * multiples of the tile): one store each. */
            *(__global row_int *)(vis_id + base) = ids[r];
        } else {
            row_ints row_ids = {ids[r]};
            for (int i = 0; i < CLR_TILE; ++i) {
                if (i >= cols)
                    break;
                vis_id[base + i] = row_ids.s[i];
            }
        }
    }
}
