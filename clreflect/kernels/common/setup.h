/* setup.h: the per-triangle maths of triangle setup, shared by the NDRange stage (setup.cl)
 * and the streaming form of the pipeline: clipping in clip space, projection, snapping to the
 * fixed-point grid (common/fixed.h) and the records' edge functions, box and depth plane.
 * Nothing here touches memory: the callers store the records or send them on.
 */
#ifndef CLR_SETUP_H
#define CLR_SETUP_H

#include "fixed.h"
#include "ops.h"
#include "vecmath.h"

/* Samples per main-view pixel (samples.cl); 1: the pixel centre alone. */
#ifndef CLR_SAMPLES
#define CLR_SAMPLES 1
#endif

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
 * Where this holds the snapped area is positive, so the exact test (make_piece) culls the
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

/* One triangle piece as a record (the rec_* buffers' rows, common/layout.h). */
typedef struct {
    int4 edge_a, edge_b;
    long4 edge_c;
    int4 bbox;
    float4 depth;
} piece_record;

/* The fixed-point record of one triangle piece (screen positions s0..s2); returns 0 if it
 * snapped to zero area or, with cull_back, to a back face, or covers no pixel centre. */
static inline int make_piece(float2 s0, float2 s1, float2 s2, int width, int height, int cull_back, int tri,
                             int view, float4 depth_plane, piece_record *rec)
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
#if CLR_SAMPLES > 1
    /* Multisampling (samples.cl): a pixel's samples lie within half a pixel of its centre, so
     * the pixels one beyond the centres' box may hold covered samples. */
    lo -= CLR_SUBPIXELS;
    hi += CLR_SUBPIXELS;
#endif
    int x0 = CLR_MAX(-((-lo.x) >> CLR_SUBPIXEL_BITS), 0);
    int y0 = CLR_MAX(-((-lo.y) >> CLR_SUBPIXEL_BITS), 0);
    int x1 = CLR_MIN(hi.x >> CLR_SUBPIXEL_BITS, width - 1);
    int y1 = CLR_MIN(hi.y >> CLR_SUBPIXEL_BITS, height - 1);
    if (x0 > x1 || y0 > y1)
        return 0;
    rec->edge_a = (int4)(a[0], a[1], a[2], tri);
    rec->edge_b = (int4)(b[0], b[1], b[2], view);
    rec->edge_c = (long4)(c[0], c[1], c[2], 0);
    rec->bbox = (int4)(x0, y0, x1, y1);
    rec->depth = depth_plane;
    return 1;
}

/* Triangle setup up to its pieces, in clip space then screen space: the clip-space corners
 * c0..c2 of a triangle of `object`, for a view of size (size.x, size.y) that leaves out
 * object size.z, clipped to the near plane and the guard band and projected to screen[0..n),
 * with 1/w over the triangle as a plane in pixel coordinates. Returns n (the caller
 * fan-triangulates the polygon), or 0 where the triangle's slot stays empty: the view's
 * excluded object, wholly outside the frustum, a plane through the eye, or, with cull_back,
 * an unclipped back face that no snapping can turn around (clearly_back). A piece can still
 * come to nothing in make_piece (snapped to zero area or to a back face, or no pixel centre). */
static inline int triangle_polygon(float4 c0, float4 c1, float4 c2, int object, int4 size, int cull_back,
                                   float2 *screen, float4 *depth_plane)
{
    /* The homogeneous determinant (valid even when a vertex is behind the eye) gives the depth
     * plane and the early back-face test; otherwise facing is decided after snapping
     * (make_piece). A triangle whose plane passes exactly through the eye projects to a line
     * and is skipped. */
    float det = c0.x * (c1.y * c2.w - c1.w * c2.y) - c1.x * (c0.y * c2.w - c0.w * c2.y) +
                c2.x * (c0.y * c1.w - c0.w * c1.y);
    int out_all = frustum_outcode(c0) & frustum_outcode(c1) & frustum_outcode(c2);
    if (object == size.z || out_all != 0 || det == 0.0f)
        return 0;

    float guard_x = 1.0f + 2.0f * (float)CLR_GUARD_BAND / (float)size.x;
    float guard_y = 1.0f + 2.0f * (float)CLR_GUARD_BAND / (float)size.y;
    /* Every corner's distance to every plane, unrolled so that the plane's switch folds (as a
     * loop it compiled to an indirect jump per plane and corner, which the branch predictors
     * miss: docs/performance.md row 116). */
    float d0[CLR_CLIP_PLANES], d1[CLR_CLIP_PLANES], d2[CLR_CLIP_PLANES];
    int unclipped = 1;
#pragma unroll
    for (int k = 0; k < CLR_CLIP_PLANES; ++k) {
        d0[k] = clip_plane_distance(c0, k, guard_x, guard_y);
        d1[k] = clip_plane_distance(c1, k, guard_x, guard_y);
        d2[k] = clip_plane_distance(c2, k, guard_x, guard_y);
        unclipped &= (d0[k] >= 0.0f) & (d1[k] >= 0.0f) & (d2[k] >= 0.0f);
    }
    /* Most back faces end here, before the divide and the snap. */
    if (cull_back && unclipped && clearly_back(c0, c1, c2, det, (float)size.x, (float)size.y))
        return 0;

    float4 poly[CLR_MAX_POLY];
    poly[0] = c0;
    poly[1] = c1;
    poly[2] = c2;
    int n = 3;
    for (int k = 0; k < CLR_CLIP_PLANES; ++k)
        if ((d0[k] < 0.0f || d1[k] < 0.0f || d2[k] < 0.0f) && n >= 3)
            n = clip_polygon(poly, n, k, guard_x, guard_y);

    /* Project; the caller fan-triangulates screen[0..n). */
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
    *depth_plane = (float4)(e.x * sx, -e.y * sy,
                            e.x * (0.5f * sx - 1.0f) + e.y * (1.0f - 0.5f * sy) + e.z, 0.0f);
    return n;
}

#endif
