/* setup.cl: the triangle setup stage, clip space to fixed-point screen-space records.
 *
 * Consumes: tris      int4   x num_tris (i0, i1, i2, object), counter-clockwise front
 *           pos_clip  float4 x num_views * num_verts (vertex.cl)
 *           object_flags int4 x CLR_OFL_ROWS per object; view_info int4 x CLR_VINFO_ROWS per view
 * Produces: records (common/layout.h) rec_edge_a/b/c, rec_bbox, rec_depth:
 *           slot view * num_tris + tri holds the triangle's first piece (empty: only the
 *           bbox (CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT, -1, -1) is written; an empty appended
 *           slot also rec_edge_b's view tag);
 *           further pieces, from clipping, are appended after num_views * num_tris slots,
 *           counted in counters[CLR_COUNTER_APPENDED] (also past max_extra); at most max_extra
 *           are written (the host retries).
 * Culls the excluded object of each view and triangles wholly outside the frustum; clips
 * to the near plane and the guard band before the divide (Sutherland-Hodgman in clip
 * space), then snaps to fixed point once and culls back faces (object cull mode) by the
 * sign of the snapped area, the same integers the coverage test uses: a sliver that snapping
 * turns around is drawn or culled as it is rasterized, so a closed mesh stays watertight.
 * Back faces that need no clipping and whose area no snapping can turn around are culled
 * earlier, in clip space before the divide (common/setup.h clearly_back): the same records.
 * NDRange (num_tris rounded up, num_views).
 * Knobs: CLR_WG_SETUP (64), CLR_SUBPIXEL_BITS (4), CLR_GUARD_BAND (8192),
 *        CLR_PREFETCH_AHEAD (common/target.h; the host sets it on PoCL's CPU device, host/fitted.py).
 */
#include "common/layout.h"
#include "common/setup.h"
#include "common/target.h"

#ifndef CLR_WG_SETUP
#define CLR_WG_SETUP 64
#endif

/* CLR_PREFETCH_AHEAD (common/target.h): cache lines ahead (four 16-byte records each) of the
 * record slot that every work-item writes, rec_bbox (empty slots write only that), that each
 * work-item prefetches for writing: stores that miss in cache would hold up the store buffer. */

/* An empty slot: a bbox no bin overlaps. The box is the identity of bin.cl's running min of
 * (x0, y0) and max of (x1, y1), so chunk bounds need no test for empty records. A triangle's
 * own slot needs nothing else (its view is its slot's), so most empty slots write 16 bytes. */
static inline void write_empty(__global int4 *restrict rec_bbox, int slot)
{
    rec_bbox[slot] = (int4)(CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT, -1, -1);
}

/* An empty appended slot also carries its view, which bin.cl reads for appended slots. */
static inline void write_empty_appended(__global int4 *restrict rec_bbox, __global int4 *restrict rec_edge_b,
                                        int slot, int view)
{
    write_empty(rec_bbox, slot);
    rec_edge_b[slot] = (int4)(0, 0, 0, view);
}

/* Writes one fixed-point triangle piece; returns 0 if it snapped to zero area or, with
 * cull_back, to a back face (make_piece). */
static inline int write_piece(float2 s0, float2 s1, float2 s2, int width, int height, int cull_back,
                              int tri, int view, float4 depth_plane, int slot,
                              __global int4 *restrict rec_edge_a, __global int4 *restrict rec_edge_b,
                              __global long4 *restrict rec_edge_c, __global int4 *restrict rec_bbox,
                              __global float4 *restrict rec_depth)
{
    piece_record rec;
    if (!make_piece(s0, s1, s2, width, height, cull_back, tri, view, depth_plane, &rec))
        return 0;
    rec_edge_a[slot] = rec.edge_a;
    rec_edge_b[slot] = rec.edge_b;
    rec_edge_c[slot] = rec.edge_c;
    rec_bbox[slot] = rec.bbox;
    rec_depth[slot] = rec.depth;
    return 1;
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_SETUP, 1, 1)))
void setup_triangles(__global const int4 *restrict tris,
                     __global const float4 *restrict pos_clip,
                     __global const int4 *restrict object_flags,
                     __global const int4 *restrict view_info,
                     __global int4 *restrict rec_edge_a,
                     __global int4 *restrict rec_edge_b,
                     __global long4 *restrict rec_edge_c,
                     __global int4 *restrict rec_bbox,
                     __global float4 *restrict rec_depth,
                     __global int *restrict counters,
                     int num_tris, int num_verts, int max_extra)
{
    int tri = get_global_id(0);
    int view = get_global_id(1);
    if (tri >= num_tris)
        return;
    int slot = view * num_tris + tri;
#if CLR_PREFETCH_AHEAD > 0
    int ahead = view * num_tris + CLR_MIN(tri + 4 * CLR_PREFETCH_AHEAD, num_tris - 1);
    CLR_PREFETCH_WRITE(rec_bbox + ahead);
#endif
    int4 t = tris[tri];
    int4 size = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
    /* The view's excluded object (a reflector in its own cube faces) before its corners are
     * read: most of a mirror ball's slots end here. */
    if (t.w == size.z) {
        write_empty(rec_bbox, slot);
        return;
    }
    int cull_back = object_flags[t.w * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_BACK;
    __global const float4 *restrict clip = pos_clip + view * num_verts;
    float4 c0 = clip[t.x], c1 = clip[t.y], c2 = clip[t.z];

    /* The first piece keeps the slot, the rest append. */
    float2 screen[CLR_MAX_POLY];
    float4 depth_plane;
    int n = triangle_polygon(c0, c1, c2, t.w, size, cull_back, screen, &depth_plane);
    if (n == 0) {
        write_empty(rec_bbox, slot);
        return;
    }

    int written = 0;
    int extra_base = get_global_size(1) * num_tris;
    for (int i = 1; i + 1 < CLR_MAX_POLY; ++i) {
        if (i + 1 >= n)
            break;
        if (written == 0) {
            written = write_piece(screen[0], screen[i], screen[i + 1], size.x, size.y, cull_back, tri, view,
                                  depth_plane, slot, rec_edge_a, rec_edge_b, rec_edge_c, rec_bbox,
                                  rec_depth);
        } else if (piece_drawn(screen[0], screen[i], screen[i + 1], cull_back)) {
            /* Only pieces that will be drawn take an appended slot. */
            int extra = atomic_inc(counters + CLR_COUNTER_APPENDED);
            if (extra < max_extra &&
                !write_piece(screen[0], screen[i], screen[i + 1], size.x, size.y, cull_back, tri, view,
                             depth_plane, extra_base + extra, rec_edge_a, rec_edge_b, rec_edge_c,
                             rec_bbox, rec_depth))
                write_empty_appended(rec_bbox, rec_edge_b, extra_base + extra, view);
        }
    }
    if (written == 0)
        write_empty(rec_bbox, slot);
}
