/* raster.h: the per-tile maths of the raster stage, shared by the NDRange stage (raster.cl),
 * the samples stage (samples.cl: the tile at each sample position) and the streaming form of
 * the pipeline: a CLR_TILE x CLR_TILE tile of depths (1/w) and triangle ids held as CLR_TILE
 * rows of CLR_TILE-wide vectors, one record's exact integer edge functions (fill rule folded
 * into C by setup), depth test and ties broken towards the lower triangle id (so the tile does
 * not depend on the order of its records), a tile's list of records, and the store of a row.
 * Knobs: CLR_TILE_LOG2 (4: 16-wide rows; 3: 8-wide), CLR_SUBPIXEL_BITS (common/fixed.h).
 */
#ifndef CLR_RASTER_H
#define CLR_RASTER_H

#include "fixed.h"
#include "ops.h"

#ifndef CLR_TILE_LOG2
#define CLR_TILE_LOG2 4
#endif
#define CLR_TILE (1 << CLR_TILE_LOG2)

#if CLR_TILE_LOG2 == 4
typedef int16 row_int;
typedef float16 row_float;
#define ROW_LANES (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)
#define ROW_LANES_FLOAT (float16)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f, 8.0f, 9.0f, 10.0f, 11.0f, 12.0f, 13.0f, 14.0f, 15.0f)
#elif CLR_TILE_LOG2 == 3
typedef int8 row_int;
typedef float8 row_float;
#define ROW_LANES (int8)(0, 1, 2, 3, 4, 5, 6, 7)
#define ROW_LANES_FLOAT (float8)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f)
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

/* A tile before its first record: nothing nearer than the far plane (depth inv_far), no id. */
static inline void clear_tile(row_float *depth, row_int *ids, float inv_far)
{
    for (int r = 0; r < CLR_TILE; ++r) {
        depth[r] = (row_float)(inv_far);
        ids[r] = (row_int)(-1);
    }
}

/* One record (edge coefficients ea, eb, *ec, box bb, depth plane dp; common/layout.h) into
 * the tile whose first pixel is (px0, py0). Edge values start at the tile origin in 64 bits,
 * are clamped to +-2^30 (the sign over the tile is unchanged, steps inside a tile stay below
 * 2^30) and then step in 32 bits. ec comes by pointer: a long4 is wider than SSE's vectors. */
static inline void raster_record(row_float *depth, row_int *ids, int4 ea, int4 eb, const long4 *ec, int4 bb,
                                 float4 dp, int px0, int py0)
{
    row_int lanes = ROW_LANES;
    /* A literal, not a conversion: the builtin is a call, and a 16-wide row wider than AVX2's
     * vectors would cross it through memory. */
    row_float lanes_f = ROW_LANES_FLOAT;
    int r0 = CLR_MAX(bb.y - py0, 0), r1 = CLR_MIN(bb.w - py0, CLR_TILE - 1);
    int y = py0 + r0;
    row_int e0 = edge_at(ec->x, ea.x, eb.x, px0, y) + lanes * (ea.x * CLR_SUBPIXELS);
    row_int e1 = edge_at(ec->y, ea.y, eb.y, px0, y) + lanes * (ea.y * CLR_SUBPIXELS);
    row_int e2 = edge_at(ec->z, ea.z, eb.z, px0, y) + lanes * (ea.z * CLR_SUBPIXELS);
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

/* The tile whose first pixel is (px0, py0) from nothing (depth inv_far), then its `count`
 * records listed at list[first ...], sampled d subpixels from the pixel centres (a sample's offset, x
 * right, y down; (0, 0): the centres): the edge functions and 1/w moved to the sample, so that
 * the top-left rule and watertightness hold per sample. */
static inline void raster_tile(row_float *depth, row_int *ids, float inv_far, __global const int *restrict list,
                               int first, int count, __global const int4 *restrict rec_edge_a,
                               __global const int4 *restrict rec_edge_b, __global const long4 *restrict rec_edge_c,
                               __global const int4 *restrict rec_bbox, __global const float4 *restrict rec_depth,
                               int px0, int py0, int2 d)
{
    clear_tile(depth, ids, inv_far);
    float dx = (float)d.x / (float)CLR_SUBPIXELS, dy = (float)d.y / (float)CLR_SUBPIXELS;
    for (int k = 0; k < count; ++k) {
        int rec = list[first + k];
        int4 ea = rec_edge_a[rec], eb = rec_edge_b[rec];
        long4 ec = rec_edge_c[rec];
        float4 dp = rec_depth[rec];
        if (d.x != 0 || d.y != 0) {
            ec.x += (long)ea.x * d.x + (long)eb.x * d.y;
            ec.y += (long)ea.y * d.x + (long)eb.y * d.y;
            ec.z += (long)ea.z * d.x + (long)eb.z * d.y;
            dp.z += dp.x * dx + dp.y * dy;
        }
        raster_record(depth, ids, ea, eb, &ec, rec_bbox[rec], dp, px0, py0);
    }
}

/* Row *ids of a tile to dst[base ...], its first `cols` pixels: a whole row at a
 * vector-aligned pixel (view widths and offsets that are multiples of the tile) as one store,
 * others pixel by pixel. The row comes by pointer: a row vector wider than the hardware's
 * passed by value would change the call's ABI (and go through memory) where not inlined. */
static inline void store_tile_row(__global int *restrict dst, int base, const row_int *ids, int cols)
{
    if (cols == CLR_TILE && (base & (CLR_TILE - 1)) == 0) {
        *(__global row_int *)(dst + base) = *ids;
    } else {
        row_ints row = {*ids};
        for (int i = 0; i < CLR_TILE; ++i) {
            if (i >= cols)
                break;
            dst[base + i] = row.s[i];
        }
    }
}

#endif
