/* setup.cl: the triangle setup stage, clip space to fixed-point screen-space records.
 *
 * Consumes: tris      int4   x num_tris (i0, i1, i2, object), counter-clockwise front
 *           setup_groups int4 x one per work-group (view, first triangle, end triangle, 0):
 *                     runs of each view's triangles without its excluded object (host/layout.py)
 *           pos_clip  float4 x num_views * num_verts (vertex.cl)
 *           object_flags int4 x CLR_OFL_ROWS per object; view_info int4 x CLR_VINFO_ROWS per view
 * Produces: records (common/layout.h) rec_edge_a/b/c, rec_bbox, rec_depth:
 *           slot view * num_tris + tri holds the triangle's first piece (empty: only the
 *           bbox (CLR_MAX_VIEWPORT, CLR_MAX_VIEWPORT, -1, -1) is written; an empty appended
 *           slot also rec_edge_b's view tag); the slots of a view's excluded object are
 *           never written (the host fills every slot's box empty once per scene and buffer);
 *           further pieces, from clipping, are appended after num_views * num_tris slots,
 *           counted in counters[CLR_COUNTER_APPENDED] (also past max_extra); at most max_extra
 *           are written (the host retries).
 *           setup_empty int x one per work-item: read and written by the lane path alone
 *           (CLR_SETUP_LANES > 1), 1 where the work-item's slots hold the empty box, which it
 *           then does not store again while they stay empty (the host zeroes the flags with
 *           the boxes: 0 says only "not known").
 * The excluded object of each view gets no work-item (setup_groups); culls triangles wholly
 * outside the frustum; clips
 * to the near plane and the guard band before the divide (Sutherland-Hodgman in clip
 * space), then snaps to fixed point once and culls back faces (object cull mode) by the
 * sign of the snapped area, the same integers the coverage test uses: a sliver that snapping
 * turns around is drawn or culled as it is rasterized, so a closed mesh stays watertight.
 * Back faces that need no clipping and whose area no snapping can turn around are culled
 * earlier, in clip space before the divide (common/setup.h clearly_back): the same records.
 * NDRange (CLR_WG_SETUP x the rows of setup_groups launched): work-group g sets up its row's
 * triangles of its row's view (at most CLR_WG_SETUP * CLR_SETUP_LANES), each work-item
 * CLR_SETUP_LANES consecutive ones: 1 one at a time (setup_triangle), 4, 8 or 16 as lane
 * vectors (setup_lanes; the same records, common/setup.h).
 * Knobs: CLR_WG_SETUP (64), CLR_SETUP_LANES (1), CLR_SUBPIXEL_BITS (4), CLR_GUARD_BAND (8192),
 *        CLR_PREFETCH_AHEAD (common/target.h; the host sets it on PoCL's CPU device, host/fitted.py).
 */
#include "common/layout.h"
#include "common/setup.h"
#include "common/target.h"

#ifndef CLR_WG_SETUP
#define CLR_WG_SETUP 64
#endif

/* CLR_PREFETCH_AHEAD (common/target.h): cache lines ahead (four 16-byte records each) of the
 * record slots that every work-item writes, rec_bbox (empty slots write only that), that each
 * work-item prefetches for writing, one line per four of its slots: stores that miss in cache
 * would hold up the store buffer (further ahead measured alike, docs/performance.md row 135). */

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

/* One triangle at a time (CLR_SETUP_LANES 1, and the clipped lanes of the lane path): its
 * slot, and its further pieces appended. The scalar reference of setup_lanes. */
static inline void setup_triangle(int tri, int view, int4 size, __global const int4 *restrict tris,
                                  __global const float4 *restrict clip, __global const int4 *restrict object_flags,
                                  __global int4 *restrict rec_edge_a, __global int4 *restrict rec_edge_b,
                                  __global long4 *restrict rec_edge_c, __global int4 *restrict rec_bbox,
                                  __global float4 *restrict rec_depth, __global int *restrict counters,
                                  int num_tris, int extra_base, int max_extra)
{
    int slot = view * num_tris + tri;
    int4 t = tris[tri];
    int cull_back = object_flags[t.w * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_BACK;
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

#if CLR_SETUP_LANES > 1
/* Triangles first .. first + count - 1 (count <= CLR_SETUP_LANES) of one view as lane vectors
 * (common/setup.h setup_lane_boxes_of, then setup_lane_edges_of where a lane is drawn): every
 * decision a mask, every record computed for all lanes at once, then stored lane by lane; the
 * lanes that need clipping (rare: the near plane, the guard band) go through setup_triangle
 * afterwards. Lanes past count are not stored.
 * setup_empty[item] is 1 where this work-item's slots already hold the empty box (it found them
 * all empty when last launched, and only it writes them): while they stay empty (as a mesh's
 * back faces and a cube face's off-view triangles do frame after frame) it stores nothing. */
static inline void setup_lanes(int first, int count, int view, int4 size, __global const int4 *restrict tris,
                               __global const float4 *restrict clip, __global const int4 *restrict object_flags,
                               __global int4 *restrict rec_edge_a, __global int4 *restrict rec_edge_b,
                               __global long4 *restrict rec_edge_c, __global int4 *restrict rec_bbox,
                               __global float4 *restrict rec_depth, __global int *restrict counters,
                               __global int *restrict setup_empty, int item, int num_tris, int extra_base,
                               int max_extra)
{
    int known_empty = setup_empty[item];
    /* The lanes' triangles and corners, gathered (a lane past count repeats the last). */
    int4 t[CLR_SETUP_LANES];
    float4 q0[CLR_SETUP_LANES], q1[CLR_SETUP_LANES], q2[CLR_SETUP_LANES];
#pragma unroll
    for (int i = 0; i < CLR_SETUP_LANES; ++i) {
        t[i] = tris[first + CLR_MIN(i, count - 1)];
        q0[i] = clip[t[i].x];
        q1[i] = clip[t[i].y];
        q2[i] = clip[t[i].z];
    }
    setup_lane_corners c;
    c.x0 = CLR_SETUP_LANES_FIELD(setup_float, q0, x);
    c.y0 = CLR_SETUP_LANES_FIELD(setup_float, q0, y);
    c.z0 = CLR_SETUP_LANES_FIELD(setup_float, q0, z);
    c.w0 = CLR_SETUP_LANES_FIELD(setup_float, q0, w);
    c.x1 = CLR_SETUP_LANES_FIELD(setup_float, q1, x);
    c.y1 = CLR_SETUP_LANES_FIELD(setup_float, q1, y);
    c.z1 = CLR_SETUP_LANES_FIELD(setup_float, q1, z);
    c.w1 = CLR_SETUP_LANES_FIELD(setup_float, q1, w);
    c.x2 = CLR_SETUP_LANES_FIELD(setup_float, q2, x);
    c.y2 = CLR_SETUP_LANES_FIELD(setup_float, q2, y);
    c.z2 = CLR_SETUP_LANES_FIELD(setup_float, q2, z);
    c.w2 = CLR_SETUP_LANES_FIELD(setup_float, q2, w);
    setup_int object = CLR_SETUP_LANES_FIELD(setup_int, t, w);
    /* Each lane's object's cull mode: one load where the lanes share one object (most runs). */
    setup_int cull_back;
    if (all(object == (setup_int)(t[0].w))) {
        cull_back = (setup_int)(object_flags[t[0].w * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_BACK ? -1 : 0);
    } else {
        int cull[CLR_SETUP_LANES];
#pragma unroll
        for (int i = 0; i < CLR_SETUP_LANES; ++i)
            cull[i] = object_flags[t[i].w * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_BACK ? -1 : 0;
        cull_back = CLR_SETUP_LANES_OF(setup_int, cull);
    }

    setup_lane_records r;
    setup_lane_boxes_of(&c, object, cull_back, CLR_SETUP_LANES_INDEX < count, size, &r);
    /* No lane drawn or clipped: every slot gets the empty box, and nothing else is needed. */
    int all_empty = !any(r.drawn | r.to_clip);
    if (all_empty != known_empty)
        setup_empty[item] = all_empty;
    if (all_empty) {
        if (!known_empty) {
            int slot0 = view * num_tris + first;
            for (int i = 0; i < CLR_SETUP_LANES; ++i)
                if (i < count)
                    write_empty(rec_bbox, slot0 + i);
        }
        return;
    }
    if (any(r.drawn))
        setup_lane_edges_of(&c, size, &r);

    /* Stored lane by lane: every slot's box (empty where nothing is drawn), the other four
     * streams where a piece is. */
    setup_ints drawn, clipped, x0, y0, x1, y1, a0, a1, a2, b0, b1, b2;
    setup_longs c0, c1, c2;
    setup_floats da, db, dc;
    drawn.v = r.drawn;
    clipped.v = r.to_clip;
    x0.v = r.x0;
    y0.v = r.y0;
    x1.v = r.x1;
    y1.v = r.y1;
    a0.v = r.a0;
    a1.v = r.a1;
    a2.v = r.a2;
    b0.v = r.b0;
    b1.v = r.b1;
    b2.v = r.b2;
    c0.v = r.c0;
    c1.v = r.c1;
    c2.v = r.c2;
    da.v = r.depth_a;
    db.v = r.depth_b;
    dc.v = r.depth_c;
    int slot0 = view * num_tris + first;
    int any_clipped = 0;
#pragma unroll
    for (int i = 0; i < CLR_SETUP_LANES; ++i) {
        if (i < count) {
            rec_bbox[slot0 + i] = (int4)(x0.s[i], y0.s[i], x1.s[i], y1.s[i]);
            if (drawn.s[i]) {
                rec_edge_a[slot0 + i] = (int4)(a0.s[i], a1.s[i], a2.s[i], first + i);
                rec_edge_b[slot0 + i] = (int4)(b0.s[i], b1.s[i], b2.s[i], view);
                rec_edge_c[slot0 + i] = (long4)(c0.s[i], c1.s[i], c2.s[i], 0);
                rec_depth[slot0 + i] = (float4)(da.s[i], db.s[i], dc.s[i], 0.0f);
            }
            any_clipped |= clipped.s[i];
        }
    }
    if (any_clipped) {
        for (int i = 0; i < CLR_SETUP_LANES; ++i)
            if (i < count && clipped.s[i])
                setup_triangle(first + i, view, size, tris, clip, object_flags, rec_edge_a, rec_edge_b, rec_edge_c,
                               rec_bbox, rec_depth, counters, num_tris, extra_base, max_extra);
    }
}
#endif

__kernel __attribute__((reqd_work_group_size(CLR_WG_SETUP, 1, 1)))
void setup_triangles(__global const int4 *restrict tris,
                     __global const int4 *restrict setup_groups,
                     __global const float4 *restrict pos_clip,
                     __global const int4 *restrict object_flags,
                     __global const int4 *restrict view_info,
                     __global int4 *restrict rec_edge_a,
                     __global int4 *restrict rec_edge_b,
                     __global long4 *restrict rec_edge_c,
                     __global int4 *restrict rec_bbox,
                     __global float4 *restrict rec_depth,
                     __global int *restrict counters,
                     __global int *restrict setup_empty,
                     int num_tris, int num_verts, int num_views, int max_extra)
{
    int4 group = setup_groups[get_group_id(0)];
    int view = group.x;
    int first = group.y + get_local_id(0) * CLR_SETUP_LANES;
    if (first >= group.z)
        return;
#if CLR_PREFETCH_AHEAD > 0
    /* Each work-item's records, CLR_PREFETCH_AHEAD cache lines on: one prefetch per line (also
     * for work-items whose boxes are known empty: leaving those out measured alike, row 160). */
    for (int k = 0; k < CLR_SETUP_LANES; k += 4)
        CLR_PREFETCH_WRITE(rec_bbox + view * num_tris + CLR_MIN(first + k + 4 * CLR_PREFETCH_AHEAD, group.z - 1));
#endif
    int4 size = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
    __global const float4 *restrict clip = pos_clip + view * num_verts;
    int extra_base = num_views * num_tris;
#if CLR_SETUP_LANES > 1
    setup_lanes(first, CLR_MIN(CLR_SETUP_LANES, group.z - first), view, size, tris, clip, object_flags, rec_edge_a,
                rec_edge_b, rec_edge_c, rec_bbox, rec_depth, counters, setup_empty, (int)get_global_id(0), num_tris,
                extra_base, max_extra);
#else
    setup_triangle(first, view, size, tris, clip, object_flags, rec_edge_a, rec_edge_b, rec_edge_c, rec_bbox,
                   rec_depth, counters, num_tris, extra_base, max_extra);
#endif
}
