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

/* Triangles a setup work-item takes as lane vectors (setup.cl): 1, 4, 8 or 16. */
#ifndef CLR_SETUP_LANES
#define CLR_SETUP_LANES 1
#endif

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

/* A bound of the float rounding of clearly_back's determinant, relative to the magnitude of
 * its terms (det_abs): each term takes at most 5 roundings of 2^-24 (two products, their
 * difference, a product, the sum of the three terms; a fused multiply-add only removes one),
 * so the error is at most 5 * 2^-24 / (1 - 5 * 2^-24) = 3.0e-7 of det_abs; this is 3.3 times
 * that. It was 1e-5 until docs/performance.md row 187: a bound 33 times looser kept most of a
 * fine mesh's back faces (triangles of a few pixels, whose det is a small difference of large
 * terms) off the early exit. */
#define CLR_DET_ROUNDING 1e-6f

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
 * are multiplied by w0 w1 w2 > 0; the determinant's terms in magnitude bound its rounding
 * (CLR_DET_ROUNDING).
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
    float area =
        (-det - CLR_DET_ROUNDING * det_abs) * (0.25f * (float)(CLR_SUBPIXELS * CLR_SUBPIXELS)) * width * height;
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


#if CLR_SETUP_LANES > 1
/* ---- The same maths for CLR_SETUP_LANES triangles at once (setup.cl setup_lanes) ----------
 * Each lane computes what the scalar functions above compute for its triangle, operation for
 * operation in the same order, so that the records are bit-identical
 * (tests/kernels/test_setup_lanes.py), with the branches as masks (comparisons of vectors give
 * -1 / 0, `mask ? b : a` selects per lane, common/ops.h). Triangles that need clipping are
 * only flagged: their lanes take the scalar path (triangle_polygon), clipping being rare. */
#if CLR_SETUP_LANES != 4 && CLR_SETUP_LANES != 8 && CLR_SETUP_LANES != 16
#error "CLR_SETUP_LANES must be 1, 4, 8 or 16"
#endif
#define CLR_SETUP_LANES_CAT_(a, b) a##b
#define CLR_SETUP_LANES_CAT(a, b) CLR_SETUP_LANES_CAT_(a, b)
typedef CLR_SETUP_LANES_CAT(float, CLR_SETUP_LANES) setup_float;
typedef CLR_SETUP_LANES_CAT(int, CLR_SETUP_LANES) setup_int;
typedef CLR_SETUP_LANES_CAT(long, CLR_SETUP_LANES) setup_long;
#define CLR_SETUP_LANES_CONVERT_INT_RTE CLR_SETUP_LANES_CAT(CLR_SETUP_LANES_CAT(convert_int, CLR_SETUP_LANES), _rte)
/* Lane values as arrays, for the lane-by-lane stores. */
typedef union {
    setup_int v;
    int s[CLR_SETUP_LANES];
} setup_ints;
typedef union {
    setup_long v;
    long s[CLR_SETUP_LANES];
} setup_longs;
typedef union {
    setup_float v;
    float s[CLR_SETUP_LANES];
} setup_floats;

/* A lane vector from field f of a[0 .. CLR_SETUP_LANES) (CLR_SETUP_LANES_FIELD) or from the elements
 * themselves (CLR_SETUP_LANES_OF): a vector literal, which compiles to inserts and shuffles. */
#if CLR_SETUP_LANES == 4
#define CLR_SETUP_LANES_FIELD(T, a, f) ((T)(a[0].f, a[1].f, a[2].f, a[3].f))
#define CLR_SETUP_LANES_OF(T, a) ((T)(a[0], a[1], a[2], a[3]))
#define CLR_SETUP_LANES_INDEX ((setup_int)(0, 1, 2, 3))
#elif CLR_SETUP_LANES == 8
#define CLR_SETUP_LANES_FIELD(T, a, f) ((T)(a[0].f, a[1].f, a[2].f, a[3].f, a[4].f, a[5].f, a[6].f, a[7].f))
#define CLR_SETUP_LANES_OF(T, a) ((T)(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]))
#define CLR_SETUP_LANES_INDEX ((setup_int)(0, 1, 2, 3, 4, 5, 6, 7))
#else
#define CLR_SETUP_LANES_FIELD(T, a, f)                                                                          \
    ((T)(a[0].f, a[1].f, a[2].f, a[3].f, a[4].f, a[5].f, a[6].f, a[7].f, a[8].f, a[9].f, a[10].f, a[11].f, \
         a[12].f, a[13].f, a[14].f, a[15].f))
#define CLR_SETUP_LANES_OF(T, a) \
    ((T)(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13], a[14], a[15]))
#define CLR_SETUP_LANES_INDEX ((setup_int)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15))
#endif

/* 64-bit lanes: convert_long8 returns a long8, wider than an AVX2 register, which may not
 * cross a call (clang's ABI warning), so at 8 and 16 lanes ints are sign-extended two at a
 * time (a long2 fits every vector ISA) and the pairs joined, which clang multiplies as
 * 32 x 32 -> 64-bit products (each int paired with its sign word instead costs 43 % more,
 * docs/performance.md row 135). At 4 lanes a long4 literal of four scalar conversions, no call
 * (convert_long4 returns a long4, wider than SSE's registers): Oclgrind 21.10 crashes on long
 * vectors joined from long2 parts, and its runs (tests/oclgrind_render.py) check the lane path
 * at 4 lanes. -1 / 0 long masks are narrowed to their low words. Arguments must be plain
 * values. */
#if CLR_SETUP_LANES == 4
#define CLR_SETUP_LONG(x) ((long4)((long)(x).s0, (long)(x).s1, (long)(x).s2, (long)(x).s3))
#define CLR_SETUP_MASK(m) (as_int8(m).even)
#elif CLR_SETUP_LANES == 8
#define CLR_SETUP_LONG(x) \
    ((long8)(convert_long2((x).s01), convert_long2((x).s23), convert_long2((x).s45), convert_long2((x).s67)))
#define CLR_SETUP_MASK(m) (as_int16(m).even)
#else
#define CLR_SETUP_LONG(x)                                                                                 \
    ((long16)(convert_long2((x).s01), convert_long2((x).s23), convert_long2((x).s45), convert_long2((x).s67), \
              convert_long2((x).s89), convert_long2((x).sab), convert_long2((x).scd), convert_long2((x).sef)))
#define CLR_SETUP_MASK(m) ((int16)(as_int16((m).lo).even, as_int16((m).hi).even))
#endif

/* The lanes' clip-space corners c0..c2, by component. */
typedef struct {
    setup_float x0, y0, z0, w0, x1, y1, z1, w1, x2, y2, z2, w2;
} setup_lane_corners;

/* The lanes' records (piece_record's fields by component) and what becomes of each lane:
 * drawn (-1: the record is stored), to_clip (-1: the scalar path sets the triangle up); the
 * box is the empty slot's where the lane is not drawn. setup_lane_boxes_of fills what decides
 * the lanes (drawn, to_clip, the box) and keeps what the rest needs (the fast path's mask, the
 * determinant, the snapped corners, the orientation); setup_lane_edges_of then fills the edges
 * and the depth plane, which only a drawn lane stores. */
typedef struct {
    setup_int drawn, to_clip;
    setup_int x0, y0, x1, y1;
    setup_int a0, a1, a2, b0, b1, b2;
    setup_long c0, c1, c2;
    setup_float depth_a, depth_b, depth_c;
    setup_int fast, flip, vx0, vy0, vx1, vy1, vx2, vy2;
    setup_float det;
} setup_lane_records;

/* difference_bound per lane. */
static inline setup_float difference_bound_lanes(setup_float a, setup_float b)
{
    setup_float d = a - b;
    return CLR_ABS(d) + 1e-5f * (CLR_ABS(a) + CLR_ABS(b));
}

/* clearly_back per lane (-1 where it holds). */
static inline setup_int clearly_back_lanes(const setup_lane_corners *c, setup_float det, float width, float height)
{
    setup_float det_abs = CLR_ABS(c->x0) * (CLR_ABS(c->y1 * c->w2) + CLR_ABS(c->w1 * c->y2)) +
                         CLR_ABS(c->x1) * (CLR_ABS(c->y0 * c->w2) + CLR_ABS(c->w0 * c->y2)) +
                         CLR_ABS(c->x2) * (CLR_ABS(c->y0 * c->w1) + CLR_ABS(c->w0 * c->y1));
    setup_float w012 = c->w0 * c->w1 * c->w2;
    setup_float edge1 = width * difference_bound_lanes(c->x1 * c->w0, c->x0 * c->w1) +
                       height * difference_bound_lanes(c->y1 * c->w0, c->y0 * c->w1);
    setup_float edge2 = width * difference_bound_lanes(c->x2 * c->w0, c->x0 * c->w2) +
                       height * difference_bound_lanes(c->y2 * c->w0, c->y0 * c->w2);
    setup_float area =
        (-det - CLR_DET_ROUNDING * det_abs) * (0.25f * (float)(CLR_SUBPIXELS * CLR_SUBPIXELS)) * width * height;
    setup_float slack = 1.001f * ((float)CLR_SUBPIXELS * CLR_SNAP_SLACK * (c->w2 * edge1 + c->w1 * edge2) +
                                 8.0f * CLR_SNAP_SLACK * CLR_SNAP_SLACK * w012);
    return (w012 > 0.0f) & (area > slack);
}

/* Whether one corner is inside all CLR_CLIP_PLANES (clip_plane_distance >= 0), per lane. */
static inline setup_int inside_clip_planes_lanes(setup_float x, setup_float y, setup_float z, setup_float w, float guard_x,
                                                float guard_y)
{
    return (z + w >= 0.0f) & (guard_x * w - x >= 0.0f) & (guard_x * w + x >= 0.0f) & (guard_y * w - y >= 0.0f) &
           (guard_y * w + y >= 0.0f);
}

/* make_piece's edge function from snapped vertex (ax, ay) to (bx, by), per lane. */
static inline void edge_lanes(setup_int ax, setup_int ay, setup_int bx, setup_int by, setup_int *a, setup_int *b,
                              setup_long *c)
{
    *a = ay - by;
    *b = bx - ax;
    /* Top-left rule: a pixel centre exactly on a right or bottom edge is outside (-1 + 1 = 0). */
    setup_int top_left = (*a > 0) | ((*a == 0) & (*b > 0));
    setup_int sum = *a + *b, bias = top_left + 1;
    *c = CLR_SETUP_LONG(ax) * CLR_SETUP_LONG(by) - CLR_SETUP_LONG(bx) * CLR_SETUP_LONG(ay) +
         (long)CLR_HALF_SUBPIXELS * CLR_SETUP_LONG(sum) - CLR_SETUP_LONG(bias);
}

/* triangle_polygon and make_piece up to the box, for the lanes of `valid` (-1) that need no
 * clipping, of objects `object` with cull_back (-1) per lane, in a view of size (size.x, size.y)
 * leaving out object size.z: which lanes' one piece is drawn (r->drawn) and its box, the lanes
 * that need clipping (r->to_clip, for triangle_polygon), and the empty box everywhere else.
 * Where no lane is drawn (a mesh's back faces, which snapping culls, are most lanes) the caller
 * needs nothing more: the edges and the depth plane are setup_lane_edges_of's, whose fields
 * this leaves unset where no lane is on the fast path. */
static inline void setup_lane_boxes_of(const setup_lane_corners *c, setup_int object, setup_int cull_back,
                                       setup_int valid, int4 size, setup_lane_records *r)
{
    setup_float det = c->x0 * (c->y1 * c->w2 - c->w1 * c->y2) - c->x1 * (c->y0 * c->w2 - c->w0 * c->y2) +
                     c->x2 * (c->y0 * c->w1 - c->w0 * c->y1);
    /* frustum_outcode's six bits, each where it is set for all three corners. */
    setup_int out_all = ((c->x0 > c->w0) & (c->x1 > c->w1) & (c->x2 > c->w2)) |
                       ((c->x0 < -c->w0) & (c->x1 < -c->w1) & (c->x2 < -c->w2)) |
                       ((c->y0 > c->w0) & (c->y1 > c->w1) & (c->y2 > c->w2)) |
                       ((c->y0 < -c->w0) & (c->y1 < -c->w1) & (c->y2 < -c->w2)) |
                       ((c->z0 < -c->w0) & (c->z1 < -c->w1) & (c->z2 < -c->w2)) |
                       ((c->z0 > c->w0) & (c->z1 > c->w1) & (c->z2 > c->w2));
    setup_int kept = valid & (object != size.z) & ~out_all & (det != 0.0f);

    float guard_x = 1.0f + 2.0f * (float)CLR_GUARD_BAND / (float)size.x;
    float guard_y = 1.0f + 2.0f * (float)CLR_GUARD_BAND / (float)size.y;
    setup_int unclipped = inside_clip_planes_lanes(c->x0, c->y0, c->z0, c->w0, guard_x, guard_y) &
                         inside_clip_planes_lanes(c->x1, c->y1, c->z1, c->w1, guard_x, guard_y) &
                         inside_clip_planes_lanes(c->x2, c->y2, c->z2, c->w2, guard_x, guard_y);
    /* clearly_back needs det < 0 (its area bound is below -det): where no kept lane that culls back
     * faces has one (a mesh's front faces, a cube face's triangles off its frustum) it is skipped. */
    setup_int may_be_back = kept & cull_back & unclipped & (det < 0.0f);
    setup_int back = 0;
    if (any(may_be_back))
        back = cull_back & unclipped & clearly_back_lanes(c, det, (float)size.x, (float)size.y);
    setup_int fast = kept & unclipped & ~back;
    r->to_clip = kept & ~unclipped;
    r->fast = fast;
    if (!any(fast)) {
        /* Every lane culled (outside the frustum, clearly back) or left to the clipping path:
         * nothing to project or snap. */
        r->drawn = 0;
        r->x0 = CLR_MAX_VIEWPORT;
        r->y0 = CLR_MAX_VIEWPORT;
        r->x1 = -1;
        r->y1 = -1;
        return;
    }

    /* Lanes off the fast path project a harmless point: no lane converts an infinity or a NaN
     * to an integer. */
    setup_float x0 = fast ? c->x0 : 0.0f, y0 = fast ? c->y0 : 0.0f, w0 = fast ? c->w0 : 1.0f;
    setup_float x1 = fast ? c->x1 : 0.0f, y1 = fast ? c->y1 : 0.0f, w1 = fast ? c->w1 : 1.0f;
    setup_float x2 = fast ? c->x2 : 0.0f, y2 = fast ? c->y2 : 0.0f, w2 = fast ? c->w2 : 1.0f;
    float width = (float)size.x, height = (float)size.y;
    setup_float inv_w0 = 1.0f / w0, inv_w1 = 1.0f / w1, inv_w2 = 1.0f / w2;
    /* Project (triangle_polygon) and snap (snap). */
    setup_float sx0 = (x0 * inv_w0 * 0.5f + 0.5f) * width, sy0 = (0.5f - y0 * inv_w0 * 0.5f) * height;
    setup_float sx1 = (x1 * inv_w1 * 0.5f + 0.5f) * width, sy1 = (0.5f - y1 * inv_w1 * 0.5f) * height;
    setup_float sx2 = (x2 * inv_w2 * 0.5f + 0.5f) * width, sy2 = (0.5f - y2 * inv_w2 * 0.5f) * height;
    setup_int vx0 = CLR_SETUP_LANES_CONVERT_INT_RTE(sx0 * (float)CLR_SUBPIXELS);
    setup_int vy0 = CLR_SETUP_LANES_CONVERT_INT_RTE(sy0 * (float)CLR_SUBPIXELS);
    setup_int vx1 = CLR_SETUP_LANES_CONVERT_INT_RTE(sx1 * (float)CLR_SUBPIXELS);
    setup_int vy1 = CLR_SETUP_LANES_CONVERT_INT_RTE(sy1 * (float)CLR_SUBPIXELS);
    setup_int vx2 = CLR_SETUP_LANES_CONVERT_INT_RTE(sx2 * (float)CLR_SUBPIXELS);
    setup_int vy2 = CLR_SETUP_LANES_CONVERT_INT_RTE(sy2 * (float)CLR_SUBPIXELS);

    /* make_piece: the snapped area, the orientation, the edges, the box. */
    setup_int dx1 = vx1 - vx0, dy1 = vy1 - vy0, dx2 = vx2 - vx0, dy2 = vy2 - vy0;
    setup_long area = CLR_SETUP_LONG(dx1) * CLR_SETUP_LONG(dy2) - CLR_SETUP_LONG(dx2) * CLR_SETUP_LONG(dy1);
    setup_long area_nonzero_long = area != 0, area_positive_long = area > 0, flip_long = area < 0;
    setup_int area_nonzero = CLR_SETUP_MASK(area_nonzero_long);
    setup_int area_positive = CLR_SETUP_MASK(area_positive_long);
    r->flip = CLR_SETUP_MASK(flip_long);
    /* Pixels whose centre lies inside the snapped bounding box (one more each way with
     * multisampling, as in make_piece). */
    setup_int lo_x = CLR_MIN(CLR_MIN(vx0, vx1), vx2) - CLR_HALF_SUBPIXELS;
    setup_int lo_y = CLR_MIN(CLR_MIN(vy0, vy1), vy2) - CLR_HALF_SUBPIXELS;
    setup_int hi_x = CLR_MAX(CLR_MAX(vx0, vx1), vx2) - CLR_HALF_SUBPIXELS;
    setup_int hi_y = CLR_MAX(CLR_MAX(vy0, vy1), vy2) - CLR_HALF_SUBPIXELS;
#if CLR_SAMPLES > 1
    lo_x -= CLR_SUBPIXELS;
    lo_y -= CLR_SUBPIXELS;
    hi_x += CLR_SUBPIXELS;
    hi_y += CLR_SUBPIXELS;
#endif
    setup_int bx0 = -((-lo_x) >> CLR_SUBPIXEL_BITS), by0 = -((-lo_y) >> CLR_SUBPIXEL_BITS);
    setup_int bx1 = hi_x >> CLR_SUBPIXEL_BITS, by1 = hi_y >> CLR_SUBPIXEL_BITS;
    bx0 = CLR_MAX(bx0, 0);
    by0 = CLR_MAX(by0, 0);
    bx1 = CLR_MIN(bx1, size.x - 1);
    by1 = CLR_MIN(by1, size.y - 1);
    r->drawn = fast & area_nonzero & ~(cull_back & area_positive) & (bx0 <= bx1) & (by0 <= by1);
    r->x0 = r->drawn ? bx0 : CLR_MAX_VIEWPORT;
    r->y0 = r->drawn ? by0 : CLR_MAX_VIEWPORT;
    r->x1 = r->drawn ? bx1 : -1;
    r->y1 = r->drawn ? by1 : -1;
    r->det = det;
    r->vx0 = vx0;
    r->vy0 = vy0;
    r->vx1 = vx1;
    r->vy1 = vy1;
    r->vx2 = vx2;
    r->vy2 = vy2;
}

/* make_piece's edges and triangle_polygon's depth plane for the lanes setup_lane_boxes_of left
 * in r (the corners c it was given), where some lane is drawn: meaningful where r->drawn,
 * harmless elsewhere. */
static inline void setup_lane_edges_of(const setup_lane_corners *c, int4 size, setup_lane_records *r)
{
    /* Oriented so that the inside is E >= 0 on every edge: v1 and v2 swapped where area < 0. */
    setup_int flip = r->flip;
    setup_int ux1 = flip ? r->vx2 : r->vx1, uy1 = flip ? r->vy2 : r->vy1;
    setup_int ux2 = flip ? r->vx1 : r->vx2, uy2 = flip ? r->vy1 : r->vy2;
    /* Edge k runs from vertex k+1 to k+2. */
    edge_lanes(ux1, uy1, ux2, uy2, &r->a0, &r->b0, &r->c0);
    edge_lanes(ux2, uy2, r->vx0, r->vy0, &r->a1, &r->b1, &r->c1);
    edge_lanes(r->vx0, r->vy0, ux1, uy1, &r->a2, &r->b2, &r->c2);

    /* The fast lanes' corners, as setup_lane_boxes_of projected them. */
    setup_int fast = r->fast;
    setup_float x0 = fast ? c->x0 : 0.0f, y0 = fast ? c->y0 : 0.0f, w0 = fast ? c->w0 : 1.0f;
    setup_float x1 = fast ? c->x1 : 0.0f, y1 = fast ? c->y1 : 0.0f, w1 = fast ? c->w1 : 1.0f;
    setup_float x2 = fast ? c->x2 : 0.0f, y2 = fast ? c->y2 : 0.0f, w2 = fast ? c->w2 : 1.0f;
    setup_float det = r->det;
    /* 1/w over the triangle as a plane in pixel coordinates (triangle_polygon): the columns'
     * cross products (x, y, w)_1 x (x, y, w)_2 + ... summed component by component, over det. */
    setup_float ex = ((y1 * w2 - w1 * y2) + (y2 * w0 - w2 * y0)) + (y0 * w1 - w0 * y1);
    setup_float ey = ((w1 * x2 - x1 * w2) + (w2 * x0 - x2 * w0)) + (w0 * x1 - x0 * w1);
    setup_float ez = ((x1 * y2 - y1 * x2) + (x2 * y0 - y2 * x0)) + (x0 * y1 - y0 * x1);
    ex = ex / det;
    ey = ey / det;
    ez = ez / det;
    float sx = 2.0f / (float)size.x, sy = 2.0f / (float)size.y;
    r->depth_a = ex * sx;
    r->depth_b = -ey * sy;
    r->depth_c = ex * (0.5f * sx - 1.0f) + ey * (1.0f - 0.5f * sy) + ez;
}
#endif

#endif
