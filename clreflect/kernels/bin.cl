/* bin.cl: the binning stage, triangle records to per-tile triangle lists.
 *
 * Consumes: rec_bbox   int4 x (num_views * num_tris + max_extra) (setup.cl)
 *           rec_edge_b int4, same count; w = the record's view (read for appended pieces)
 *           bin_info   int4 x num_bins (view, first tile column, first tile row, 0);
 *                      a bin is CLR_BIN_TILES x CLR_BIN_TILES tiles of one view
 *           view_info  int4 x CLR_VINFO_ROWS per view
 *           counters   int[CLR_COUNTER_APPENDED] = appended pieces (setup.cl)
 * Produces: tile_offset, tile_count  int x num_tiles: the tile's slice of tile_tris
 *           tile_tris  int x pool_capacity: record indices, in record order within a tile,
 *                      the tiles' lists in bin order (the same layout whatever the schedule)
 *           bin_entries ulong x num_bins: the entries each bin needs
 *           bin_first  long x (num_bins + 1): each bin's first entry in tile_tris (an
 *                      exclusive prefix sum of bin_entries); bin_first[num_bins] = the
 *                      entries the frame needs, read by the host
 * Four launches: bound_chunks bounds each run of CLR_BIN_CHUNK records (chunk_bbox int4 x
 * num_views * chunks); count_bins (one work-item per bin) counts each tile's records over its
 * view's overlapping chunks; scan_bins (one work-item) sums the counts to bin_first in 64
 * bits; write_bins scans the records again and appends them, for the bins whose slice ends
 * within pool_capacity. The tiles of bins that do not fit get no triangles and the host,
 * seeing bin_first[num_bins] > pool_capacity, enlarges the pool and renders the frame again
 * (never a silent drop). No atomics, and no count that can pass 2^31 in 32 bits: a tile's
 * count is at most the record count, which the host keeps below 2^31; sums over tiles and
 * bins are 64-bit.
 * Knobs: CLR_WG_BIN (1), CLR_WG_BOUND (16: bound_chunks' work-group), CLR_TILE_LOG2 (4: 16-pixel
 *        tiles), CLR_BIN_TILES_LOG2 (4), CLR_BIN_CHUNK_LOG2 (6: 64-record chunks),
 *        CLR_PREFETCH_AHEAD (0: none; the host sets 8 on PoCL's CPU device, host/program.py).
 */
#include "common/layout.h"
#include "common/ops.h"

#ifndef CLR_WG_BIN
#define CLR_WG_BIN 1
#endif
/* bound_chunks has a work-item per chunk and view (thousands): larger groups than the bins'
 * spare PoCL's per-work-group cost. */
#ifndef CLR_WG_BOUND
#define CLR_WG_BOUND 16
#endif
#ifndef CLR_TILE_LOG2
#define CLR_TILE_LOG2 4
#endif
#ifndef CLR_BIN_TILES_LOG2
#define CLR_BIN_TILES_LOG2 4
#endif
#define CLR_BIN_TILES (1 << CLR_BIN_TILES_LOG2)
#ifndef CLR_BIN_CHUNK_LOG2
#define CLR_BIN_CHUNK_LOG2 6
#endif
#define CLR_BIN_CHUNK (1 << CLR_BIN_CHUNK_LOG2)
#ifndef CLR_MAX_VIEWPORT
#define CLR_MAX_VIEWPORT 8192
#endif
/* Nonzero: each append first prefetches, for writing, its tile list's next cache line (the
 * bin's lists grow side by side, and stores that miss hold up the store buffer). */
#ifndef CLR_PREFETCH_AHEAD
#define CLR_PREFETCH_AHEAD 0
#endif

/* Whether two inclusive pixel rectangles (x0, y0, x1, y1) overlap; empty ones never do. */
static inline int overlaps(int4 a, int4 b)
{
    return a.x <= b.z && a.z >= b.x && a.y <= b.w && a.w >= b.y;
}

/* Adds one to the count (pass 0) or appends `rec` (pass 1) for every tile of the bin it overlaps. */
static inline void bin_record(int4 bb, int rec, int4 bin_px, int tx0, int ty0, int pass,
                              int *slots, __global int *restrict tile_tris)
{
    if (!overlaps(bb, bin_px))
        return;
    int lx0 = CLR_MAX(bb.x >> CLR_TILE_LOG2, tx0) - tx0;
    int lx1 = CLR_MIN(bb.z >> CLR_TILE_LOG2, tx0 + CLR_BIN_TILES - 1) - tx0;
    int ly0 = CLR_MAX(bb.y >> CLR_TILE_LOG2, ty0) - ty0;
    int ly1 = CLR_MIN(bb.w >> CLR_TILE_LOG2, ty0 + CLR_BIN_TILES - 1) - ty0;
    /* Loops from the first covered tile, bounded by the bin size (a fixed trip count for
     * pipelining compilers, while small triangles stop after a tile or two). */
    for (int dy = 0; dy < CLR_BIN_TILES; ++dy) {
        int ly = ly0 + dy;
        if (ly > ly1)
            break;
        for (int dx = 0; dx < CLR_BIN_TILES; ++dx) {
            int lx = lx0 + dx;
            if (lx > lx1)
                break;
            int k = (ly << CLR_BIN_TILES_LOG2) + lx;
            if (pass == 0) {
                slots[k] += 1;
            } else {
#if CLR_PREFETCH_AHEAD > 0
                __builtin_prefetch(tile_tris + slots[k] + 16, 1);
#endif
                tile_tris[slots[k]++] = rec;
            }
        }
    }
}

/* Four record boxes as one vector and one by one (a union: oclgrind 21.10 misreads the
 * halves of int16 .lo / .hi). */
typedef union {
    int16 v;
    int4 box[4];
} record_quad;

/* The joint bounding box of CLR_BIN_CHUNK consecutive records of one view (empty: x0 > x1). */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BOUND, 1, 1)))
void bound_chunks(__global const int4 *restrict rec_bbox, __global int4 *restrict chunk_bbox,
                  int num_tris, int num_chunks)
{
    int c = get_global_id(0), view = get_global_id(1);
    if (c >= num_chunks)
        return;
    int r0 = view * num_tris + (c << CLR_BIN_CHUNK_LOG2);
    int r1 = CLR_MIN(r0 + CLR_BIN_CHUNK, (view + 1) * num_tris);
    /* Running minimum of (x0, y0) and maximum of (x1, y1) as whole vector operations. Empty
     * records are (CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT, -1, -1) (setup.cl), which leave both
     * unchanged. */
    int4 lo = (int4)(CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT, -1, -1), hi = lo;
    if (CLR_BIN_CHUNK >= 4 && r1 - r0 == CLR_BIN_CHUNK && (r0 & 3) == 0) {
        /* A whole chunk of four or more records from a multiple of four (all but a view's
         * last chunk when num_tris is a multiple of four): four records per int16 load. */
        record_quad lo4 = {(int16)(CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT, -1, -1, CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT, -1,
                                   -1, CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT, -1, -1, CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT,
                                   -1, -1)};
        record_quad hi4 = lo4;
        __global const int16 *restrict quads = (__global const int16 *)(rec_bbox + r0);
        for (int k = 0; k < CLR_BIN_CHUNK / 4; ++k) {
            int16 q = quads[k];
            lo4.v = CLR_MIN(lo4.v, q);
            hi4.v = CLR_MAX(hi4.v, q);
        }
        lo = CLR_MIN(CLR_MIN(lo4.box[0], lo4.box[1]), CLR_MIN(lo4.box[2], lo4.box[3]));
        hi = CLR_MAX(CLR_MAX(hi4.box[0], hi4.box[1]), CLR_MAX(hi4.box[2], hi4.box[3]));
    } else {
        /* A view's last chunk, or chunks off a multiple of four: one record at a time. */
        for (int k = 0; k < CLR_BIN_CHUNK; ++k) {
            if (r0 + k >= r1)
                break;
            int4 b = rec_bbox[r0 + k];
            lo = CLR_MIN(lo, b);
            hi = CLR_MAX(hi, b);
        }
    }
    chunk_bbox[view * num_chunks + c] = (int4)(lo.x, lo.y, hi.z, hi.w);
}

/* A bin's pixel rectangle, inclusive, inside the viewport, and its tiles across and down. */
static inline int4 bin_pixels(int4 bin, int4 size, int4 tiles, int *ntx, int *nty)
{
    int tx0 = bin.y, ty0 = bin.z;
    *ntx = CLR_MIN(CLR_BIN_TILES, tiles.x - tx0);
    *nty = CLR_MIN(CLR_BIN_TILES, tiles.y - ty0);
    return (int4)(tx0 << CLR_TILE_LOG2, ty0 << CLR_TILE_LOG2, CLR_MIN((tx0 + *ntx) << CLR_TILE_LOG2, size.x) - 1,
                  CLR_MIN((ty0 + *nty) << CLR_TILE_LOG2, size.y) - 1);
}

/* Counts (pass 0) or appends (pass 1) every record of `view` that overlaps the bin: the
 * view's own slots chunk by chunk, then the appended pieces tagged with the view. */
static inline void bin_records(__global const int4 *restrict rec_bbox, __global const int4 *restrict rec_edge_b,
                               __global const int4 *restrict chunk_bbox, int view, int4 bin_px, int tx0, int ty0,
                               int num_tris, int extra_base, int num_extra, int pass, int *slots,
                               __global int *restrict tile_tris)
{
    int first = view * num_tris;
    int num_chunks = (num_tris + CLR_BIN_CHUNK - 1) >> CLR_BIN_CHUNK_LOG2;
    /* Skip chunks of records whose joint bounding box misses the bin (meshes are
     * spatially coherent in index order, so most chunks are skipped). */
    for (int c = 0; c < num_chunks; ++c) {
        if (!overlaps(chunk_bbox[view * num_chunks + c], bin_px))
            continue;
        int r0 = first + (c << CLR_BIN_CHUNK_LOG2);
        int r1 = CLR_MIN(r0 + CLR_BIN_CHUNK, first + num_tris);
        for (int k = 0; k < CLR_BIN_CHUNK; k += 4) {
            int r = r0 + k;
            if (r >= r1)
                break;
            /* Four records' overlap tests as int4 operations and one branch: most records
             * of an overlapping chunk miss the bin (lanes past the chunk repeat its last). */
            int4 b0 = rec_bbox[r], b1 = rec_bbox[CLR_MIN(r + 1, r1 - 1)], b2 = rec_bbox[CLR_MIN(r + 2, r1 - 1)],
                 b3 = rec_bbox[CLR_MIN(r + 3, r1 - 1)];
            int4 hit = ((int4)(b0.x, b1.x, b2.x, b3.x) <= bin_px.z) & ((int4)(b0.z, b1.z, b2.z, b3.z) >= bin_px.x) &
                       ((int4)(b0.y, b1.y, b2.y, b3.y) <= bin_px.w) & ((int4)(b0.w, b1.w, b2.w, b3.w) >= bin_px.y);
            int2 any2 = hit.lo | hit.hi;
            if ((any2.x | any2.y) == 0)
                continue;
            if (hit.x)
                bin_record(b0, r, bin_px, tx0, ty0, pass, slots, tile_tris);
            if (hit.y && r + 1 < r1)
                bin_record(b1, r + 1, bin_px, tx0, ty0, pass, slots, tile_tris);
            if (hit.z && r + 2 < r1)
                bin_record(b2, r + 2, bin_px, tx0, ty0, pass, slots, tile_tris);
            if (hit.w && r + 3 < r1)
                bin_record(b3, r + 3, bin_px, tx0, ty0, pass, slots, tile_tris);
        }
    }
    for (int r = extra_base; r < extra_base + num_extra; ++r)
        if (rec_edge_b[r].w == view)
            bin_record(rec_bbox[r], r, bin_px, tx0, ty0, pass, slots, tile_tris);
}

/* Pass 0: each tile's entry count (tile_count) and the bin's total (bin_entries, 64-bit). */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BIN, 1, 1)))
void count_bins(__global const int4 *restrict rec_bbox,
                __global const int4 *restrict rec_edge_b,
                __global const int4 *restrict chunk_bbox,
                __global const int4 *restrict bin_info,
                __global const int4 *restrict view_info,
                __global const int *restrict counters,
                __global int *restrict tile_count,
                __global ulong *restrict bin_entries,
                int num_bins, int num_tris, int num_views, int max_extra)
{
    int b = get_global_id(0);
    if (b >= num_bins)
        return;
    int4 bin = bin_info[b];
    int view = bin.x, tx0 = bin.y, ty0 = bin.z, ntx, nty;
    int4 tiles = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_TILES];
    int4 bin_px = bin_pixels(bin, view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE], tiles, &ntx, &nty);
    int slots[CLR_BIN_TILES * CLR_BIN_TILES];
    for (int k = 0; k < CLR_BIN_TILES * CLR_BIN_TILES; ++k)
        slots[k] = 0;
    bin_records(rec_bbox, rec_edge_b, chunk_bbox, view, bin_px, tx0, ty0, num_tris, num_views * num_tris,
                CLR_MIN(counters[CLR_COUNTER_APPENDED], max_extra), 0, slots, 0);
    /* Records clipped to the viewport cover only the bin's tiles inside it. */
    ulong total = 0;
    for (int k = 0; k < CLR_BIN_TILES * CLR_BIN_TILES; ++k) {
        int lx = k & (CLR_BIN_TILES - 1), ly = k >> CLR_BIN_TILES_LOG2;
        if (lx < ntx && ly < nty)
            tile_count[tiles.z + (ty0 + ly) * tiles.x + tx0 + lx] = slots[k];
        total += (ulong)slots[k];
    }
    bin_entries[b] = total;
}

/* The bins' first entries as a prefix sum in bin order, in 64 bits (at most num_bins x
 * CLR_BIN_TILES^2 x 2^31 entries: no wrap). One work-item: a few thousand bins at most. */
__kernel __attribute__((reqd_work_group_size(1, 1, 1)))
void scan_bins(__global const ulong *restrict bin_entries, __global long *restrict bin_first, int num_bins)
{
    if (get_global_id(0) != 0)
        return;
    long sum = 0;
    for (int b = 0; b < num_bins; ++b) {
        bin_first[b] = sum;
        sum += (long)bin_entries[b];
    }
    bin_first[num_bins] = sum;
}

/* Pass 1: the tiles' offsets and lists, for a bin whose slice ends within the pool; the
 * tiles of a bin that does not fit get no entries (and no offset past the pool). */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BIN, 1, 1)))
void write_bins(__global const int4 *restrict rec_bbox,
                __global const int4 *restrict rec_edge_b,
                __global const int4 *restrict chunk_bbox,
                __global const int4 *restrict bin_info,
                __global const int4 *restrict view_info,
                __global const int *restrict counters,
                __global const long *restrict bin_first,
                __global int *restrict tile_offset,
                __global int *restrict tile_count,
                __global int *restrict tile_tris,
                int num_bins, int num_tris, int num_views, int max_extra, int pool_capacity)
{
    int b = get_global_id(0);
    if (b >= num_bins)
        return;
    int4 bin = bin_info[b];
    int view = bin.x, tx0 = bin.y, ty0 = bin.z, ntx, nty;
    int4 tiles = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_TILES];
    int4 bin_px = bin_pixels(bin, view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE], tiles, &ntx, &nty);
    /* pool_capacity < 2^31, so a fitting bin's offsets are ints. */
    int fits = bin_first[b + 1] <= (long)pool_capacity;
    int base = fits ? (int)bin_first[b] : 0;
    int slots[CLR_BIN_TILES * CLR_BIN_TILES];
    for (int k = 0; k < CLR_BIN_TILES * CLR_BIN_TILES; ++k) {
        int lx = k & (CLR_BIN_TILES - 1), ly = k >> CLR_BIN_TILES_LOG2;
        slots[k] = base;
        if (lx < ntx && ly < nty) {
            int tile = tiles.z + (ty0 + ly) * tiles.x + tx0 + lx;
            tile_offset[tile] = base;
            if (fits)
                base += tile_count[tile];
            else
                tile_count[tile] = 0;
        }
    }
    if (fits)
        bin_records(rec_bbox, rec_edge_b, chunk_bbox, view, bin_px, tx0, ty0, num_tris, num_views * num_tris,
                    CLR_MIN(counters[CLR_COUNTER_APPENDED], max_extra), 1, slots, tile_tris);
}
