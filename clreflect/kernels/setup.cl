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
 * earlier, in clip space before the divide (clearly_back): the same records, less work.
 * NDRange (num_tris rounded up, num_views).
 * Knobs: CLR_WG_SETUP (64), CLR_SUBPIXEL_BITS (4), CLR_GUARD_BAND (8192),
 *        CLR_PREFETCH_AHEAD (common/target.h; the host sets it on PoCL's CPU device, host/fitted.py).
 */
#include "common/layout.h"
#include "common/fixed.h"
#include "common/ops.h"
#include "common/vecmath.h"
#include "common/target.h"

#ifndef CLR_WG_SETUP
#define CLR_WG_SETUP 64
#endif

/* CLR_PREFETCH_AHEAD (common/target.h): cache lines ahead (four 16-byte records each) of the
 * record slot that every work-item writes, rec_bbox (empty slots write only that), that each
 * work-item prefetches for writing: stores that miss in cache would hold up the store buffer. */

/* Near plane (z >= -w) and four guard-band planes: a triangle has at most 3 + 5 vertices. */
#define CLR_CLIP_PLANES 5
#define CLR_MAX_POLY 8

/* Signed distance of a clip-space point to plane k; inside where >= 0. */
static inline float clip_plane_distance(float4 p, int k, float guard_x, float guard_y)
{
    switch (k) {
    case 0: return p.z + p.w;
    case 1: return guard_x * p.w - p.x;
    case 2: return guard_x * p.w + p.x;
    case 3: return guard_y * p.w - p.y;
    default: return guard_y * p.w + p.y;
    }
}

/* Clips poly[0..n) against plane k in place, returns the new vertex count. */
static inline int clip_polygon(float4 *poly, int n, int k, float guard_x, float guard_y)
{
    float4 out[CLR_MAX_POLY];
    int m = 0;
    for (int i = 0; i < CLR_MAX_POLY; ++i) {
        if (i >= n)
            break;
        float4 a = poly[i];
        float4 b = poly[i + 1 < n ? i + 1 : 0];
        float da = clip_plane_distance(a, k, guard_x, guard_y);
        float db = clip_plane_distance(b, k, guard_x, guard_y);
        if (da >= 0.0f && m < CLR_MAX_POLY)
            out[m++] = a;
        if ((da >= 0.0f) != (db >= 0.0f) && m < CLR_MAX_POLY) {
            /* Interpolate from the inside end: the neighbour sharing this edge walks it the
             * other way and must compute the bit-identical point (watertightness). */
            float4 inside = da >= 0.0f ? a : b, outside = da >= 0.0f ? b : a;
            float d_in = da >= 0.0f ? da : db, d_out = da >= 0.0f ? db : da;
            out[m++] = inside + (outside - inside) * (d_in / (d_in - d_out));
        }
    }
    for (int i = 0; i < CLR_MAX_POLY; ++i)
        if (i < m)
            poly[i] = out[i];
    return m;
}

/* Outcode bits: outside the view frustum sides, the near plane, the far plane. */
static inline int frustum_outcode(float4 p)
{
    return (p.x > p.w) | ((p.x < -p.w) << 1) | ((p.y > p.w) << 2) | ((p.y < -p.w) << 3) |
           ((p.z < -p.w) << 4) | ((p.z > p.w) << 5);
}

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

/* How far a snapped coordinate can lie from the exact screen position, in subpixels: half a
 * subpixel of rounding plus the float error of the projection (a few ulps of the largest
 * coordinate inside the guard band). */
#define CLR_SNAP_SLACK (0.5f + 8.0f * (float)((CLR_GUARD_BAND + CLR_MAX_VIEWPORT) * CLR_SUBPIXELS) / 16777216.0f)

/* An upper bound of |a - b| for two rounded float products a and b. */
static inline float difference_bound(float a, float b)
{
    float d = a - b;
    return CLR_ABS(d) + 1e-5f * (CLR_ABS(a) + CLR_ABS(b));
}

/* Whether a triangle that needs no clipping (every corner inside all CLR_CLIP_PLANES, w > 0)
 * is a back face by a margin that snapping cannot undo, decided in clip space before the
 * divide. Twice its exact screen area in subpixels is A = -(S/2)^2 W H det / (w0 w1 w2)
 * (S = CLR_SUBPIXELS, y down); moving each corner by up to CLR_SNAP_SLACK per axis changes it
 * by at most 2 slack (|e1|_1 + |e2|_1) + 8 slack^2 for the edges e_k = v_k - v_0, whose
 * screen lengths are (S/2)(W |x_k w_0 - x_0 w_k| + H |y_k w_0 - y_0 w_k|) / (w_0 w_k). Both sides
 * are multiplied by w0 w1 w2 > 0; the determinant's terms in magnitude bound its rounding.
 * Where this holds the snapped area is positive, so the exact test (write_piece) culls the
 * triangle too: the early exit changes no record. */
static inline int clearly_back(float4 c0, float4 c1, float4 c2, float det, float width, float height)
{
    float det_abs = CLR_ABS(c0.x) * (CLR_ABS(c1.y * c2.w) + CLR_ABS(c1.w * c2.y)) +
                    CLR_ABS(c1.x) * (CLR_ABS(c0.y * c2.w) + CLR_ABS(c0.w * c2.y)) +
                    CLR_ABS(c2.x) * (CLR_ABS(c0.y * c1.w) + CLR_ABS(c0.w * c1.y));
    float w012 = c0.w * c1.w * c2.w;
    float edge1 = width * difference_bound(c1.x * c0.w, c0.x * c1.w) +
                  height * difference_bound(c1.y * c0.w, c0.y * c1.w);
    float edge2 = width * difference_bound(c2.x * c0.w, c0.x * c2.w) +
                  height * difference_bound(c2.y * c0.w, c0.y * c2.w);
    float area = (-det - 1e-5f * det_abs) * (0.25f * (float)(CLR_SUBPIXELS * CLR_SUBPIXELS)) * width * height;
    float slack = 1.001f * ((float)CLR_SUBPIXELS * CLR_SNAP_SLACK * (c2.w * edge1 + c1.w * edge2) +
                            8.0f * CLR_SNAP_SLACK * CLR_SNAP_SLACK * w012);
    return w012 > 0.0f && area > slack;
}

/* Screen position snapped to the fixed-point grid. */
static inline int2 snap(float2 s)
{
    return convert_int2_rte(s * (float)CLR_SUBPIXELS);
}

/* Twice the signed area of a snapped triangle. Screen y points down: a triangle that is
 * counter-clockwise from the front has area < 0. */
static inline long snapped_area(int2 v0, int2 v1, int2 v2)
{
    return (long)(v1.x - v0.x) * (v2.y - v0.y) - (long)(v2.x - v0.x) * (v1.y - v0.y);
}

/* Whether a piece survives snapping: non-zero area, and front-facing where back faces are culled. */
static inline int piece_drawn(float2 s0, float2 s1, float2 s2, int cull_back)
{
    long area = snapped_area(snap(s0), snap(s1), snap(s2));
    return area != 0 && !(cull_back && area > 0);
}

/* Writes one fixed-point triangle piece; returns 0 if it snapped to zero area or, with
 * cull_back, to a back face. */
static inline int write_piece(float2 s0, float2 s1, float2 s2, int width, int height, int cull_back,
                              int tri, int view, float4 depth_plane, int slot,
                              __global int4 *restrict rec_edge_a, __global int4 *restrict rec_edge_b,
                              __global long4 *restrict rec_edge_c, __global int4 *restrict rec_bbox,
                              __global float4 *restrict rec_depth)
{
    int2 v0 = snap(s0), v1 = snap(s1), v2 = snap(s2);
    long area = snapped_area(v0, v1, v2);
    if (area == 0 || (cull_back && area > 0))
        return 0;
    if (area < 0) { /* orient so that the inside is E >= 0 on every edge */
        int2 t = v1;
        v1 = v2;
        v2 = t;
    }
    /* Edge k runs from vertex k+1 to k+2: E(p) = A px + B py + const, gradient into the inside. */
    int2 va[3] = {v1, v2, v0};
    int2 vb[3] = {v2, v0, v1};
    int a[3], b[3];
    long c[3];
    for (int k = 0; k < 3; ++k) {
        a[k] = va[k].y - vb[k].y;
        b[k] = vb[k].x - va[k].x;
        /* Top-left rule: a pixel centre exactly on a right or bottom edge is outside. */
        int top_left = a[k] > 0 || (a[k] == 0 && b[k] > 0);
        c[k] = (long)va[k].x * vb[k].y - (long)vb[k].x * va[k].y +
               (long)CLR_HALF_SUBPIXELS * (a[k] + b[k]) - (top_left ? 0 : 1);
    }
    /* Pixels whose centre (i + 1/2) lies inside the snapped bounding box. */
    int2 lo = CLR_MIN(CLR_MIN(v0, v1), v2) - CLR_HALF_SUBPIXELS;
    int2 hi = CLR_MAX(CLR_MAX(v0, v1), v2) - CLR_HALF_SUBPIXELS;
    int x0 = CLR_MAX(-((-lo.x) >> CLR_SUBPIXEL_BITS), 0);
    int y0 = CLR_MAX(-((-lo.y) >> CLR_SUBPIXEL_BITS), 0);
    int x1 = CLR_MIN(hi.x >> CLR_SUBPIXEL_BITS, width - 1);
    int y1 = CLR_MIN(hi.y >> CLR_SUBPIXEL_BITS, height - 1);
    if (x0 > x1 || y0 > y1)
        return 0;
    rec_edge_a[slot] = (int4)(a[0], a[1], a[2], tri);
    rec_edge_b[slot] = (int4)(b[0], b[1], b[2], view);
    rec_edge_c[slot] = (long4)(c[0], c[1], c[2], 0);
    rec_bbox[slot] = (int4)(x0, y0, x1, y1);
    rec_depth[slot] = depth_plane;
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

    /* The homogeneous determinant (valid even when a vertex is behind the eye) gives the depth
     * plane and the early back-face test; otherwise facing is decided after snapping
     * (write_piece). A triangle whose plane passes exactly through the eye projects to a line
     * and is skipped. */
    float det = c0.x * (c1.y * c2.w - c1.w * c2.y) - c1.x * (c0.y * c2.w - c0.w * c2.y) +
                c2.x * (c0.y * c1.w - c0.w * c1.y);
    int out_all = frustum_outcode(c0) & frustum_outcode(c1) & frustum_outcode(c2);
    if (out_all != 0 || det == 0.0f) {
        write_empty(rec_bbox, slot);
        return;
    }

    float guard_x = 1.0f + 2.0f * (float)CLR_GUARD_BAND / (float)size.x;
    float guard_y = 1.0f + 2.0f * (float)CLR_GUARD_BAND / (float)size.y;
    int unclipped = 1;
    for (int k = 0; k < CLR_CLIP_PLANES; ++k)
        unclipped &= clip_plane_distance(c0, k, guard_x, guard_y) >= 0.0f &&
                     clip_plane_distance(c1, k, guard_x, guard_y) >= 0.0f &&
                     clip_plane_distance(c2, k, guard_x, guard_y) >= 0.0f;
    /* Most back faces end here, before the divide and the snap. */
    if (cull_back && unclipped &&
        clearly_back(c0, c1, c2, det, (float)size.x, (float)size.y)) {
        write_empty(rec_bbox, slot);
        return;
    }

    float4 poly[CLR_MAX_POLY];
    poly[0] = c0;
    poly[1] = c1;
    poly[2] = c2;
    int n = 3;
    for (int k = 0; k < CLR_CLIP_PLANES; ++k) {
        float d0 = clip_plane_distance(c0, k, guard_x, guard_y);
        float d1 = clip_plane_distance(c1, k, guard_x, guard_y);
        float d2 = clip_plane_distance(c2, k, guard_x, guard_y);
        if ((d0 < 0.0f || d1 < 0.0f || d2 < 0.0f) && n >= 3)
            n = clip_polygon(poly, n, k, guard_x, guard_y);
    }

    /* Project and fan-triangulate; the first piece keeps the slot, the rest append. */
    float2 screen[CLR_MAX_POLY];
    for (int i = 0; i < CLR_MAX_POLY; ++i) {
        if (i >= n)
            break;
        float inv_w = 1.0f / poly[i].w;
        screen[i] = (float2)((poly[i].x * inv_w * 0.5f + 0.5f) * (float)size.x,
                             (0.5f - poly[i].y * inv_w * 0.5f) * (float)size.y);
    }
    /* 1/w over the whole triangle as a plane in pixel coordinates (Olano-Greer): with
     * columns c_k = (x, y, w)_k, 1/w at NDC (nx, ny) = ((c1xc2)+(c2xc0)+(c0xc1)).(nx, ny, 1)/det. */
    float4 h0 = (float4)(c0.x, c0.y, c0.w, 0.0f), h1 = (float4)(c1.x, c1.y, c1.w, 0.0f),
           h2 = (float4)(c2.x, c2.y, c2.w, 0.0f);
    float4 e = (cross3(h1, h2) + cross3(h2, h0) + cross3(h0, h1)) / det;
    float sx = 2.0f / (float)size.x, sy = 2.0f / (float)size.y;
    float4 depth_plane = (float4)(e.x * sx, -e.y * sy,
                                  e.x * (0.5f * sx - 1.0f) + e.y * (1.0f - 0.5f * sy) + e.z, 0.0f);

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
