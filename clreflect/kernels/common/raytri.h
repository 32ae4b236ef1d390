/* raytri.h: one ray against one box (the slab test) and against one triangle, watertight
 * (Woop, Benthin and Wald 2013: the triangle sheared into the ray's frame, edge functions compared with their signs): a ray
 * through a shared edge or vertex hits at least one of the triangles. Float only, with no
 * wider-precision retry for edge functions that round to exactly zero (such a ray may hit
 * both triangles, never neither). Shared by trace.cl (the traversal's leaves) and reflect.cl
 * (a hybrid pixel's hinted triangle and the object boxes it must not cross), so that both
 * give a ray the same hit bit for bit.
 * World space throughout.
 */
#ifndef CLR_RAYTRI_H
#define CLR_RAYTRI_H

#include "ops.h"
#include "vecmath.h"

/* Farther than any hit: the nearest-hit distance before the first hit. */
#define CLR_TRACE_FAR 1e30f
/* Direction components below this are replaced, so that no slab test divides by zero. */
#define CLR_TRACE_DIR_EPS 1e-18f
/* Per ray: the Woop frame (the axis of the direction's largest component last, the shear
 * that makes the direction that axis), the slab test's inverse direction and its signs. */
typedef struct {
    float4 org, inv_dir;
    int4 axes, negative;
    float sx, sy, sz;
} ray_frame;

static inline float component(float4 v, int k) { return k == 0 ? v.x : (k == 1 ? v.y : v.z); }

/* v's components in the order axes.x, axes.y, axes.z. */
static inline float4 permute(float4 v, int4 axes)
{
    return (float4)(component(v, axes.x), component(v, axes.y), component(v, axes.z), 0.0f);
}

static inline ray_frame frame_of(float4 org, float4 dir)
{
    ray_frame f;
    f.org = org;
    float4 safe = (float4)(CLR_ABS(dir.x) < CLR_TRACE_DIR_EPS ? CLR_TRACE_DIR_EPS : dir.x,
                           CLR_ABS(dir.y) < CLR_TRACE_DIR_EPS ? CLR_TRACE_DIR_EPS : dir.y,
                           CLR_ABS(dir.z) < CLR_TRACE_DIR_EPS ? CLR_TRACE_DIR_EPS : dir.z, 1.0f);
    f.inv_dir = (float4)(1.0f / safe.x, 1.0f / safe.y, 1.0f / safe.z, 0.0f);
    f.negative = safe < 0.0f;
    float ax = CLR_ABS(dir.x), ay = CLR_ABS(dir.y), az = CLR_ABS(dir.z);
    int kz = ax >= ay ? (ax >= az ? 0 : 2) : (ay >= az ? 1 : 2);
    int kx = kz == 2 ? 0 : kz + 1;
    int ky = kx == 2 ? 0 : kx + 1;
    float dz = component(dir, kz);
    /* Swapping x and y keeps the triangle's winding for a direction along -z. */
    if (dz < 0.0f) {
        int swap = kx;
        kx = ky;
        ky = swap;
    }
    f.axes = (int4)(kx, ky, kz, 3);
    f.sx = component(dir, kx) / dz;
    f.sy = component(dir, ky) / dz;
    f.sz = 1.0f / dz;
    return f;
}

/* Box exits are stretched by 1 + 2 gamma(3) (Ize 2013), so rounding of the slab distances
 * never drops a box a hit lies in. */
#define CLR_SLAB_STRETCH 1.00000036f

/* The box's entry distance along the ray if it is entered before t_max, else -1. The planes
 * are picked by the direction's signs, not sorted per axis, so that an empty box (lo > hi)
 * has its entry past its exit on every axis and is never entered. */
static inline float enter_box(ray_frame f, float4 lo, float4 hi, float t_max)
{
    float4 near = ((f.negative ? hi : lo) - f.org) * f.inv_dir;
    float4 far = ((f.negative ? lo : hi) - f.org) * f.inv_dir;
    float t_in = CLR_MAX(CLR_MAX(near.x, near.y), CLR_MAX(near.z, 0.0f));
    float t_out = CLR_MIN(CLR_MIN(far.x, far.y), far.z) * CLR_SLAB_STRETCH;
    return t_in <= t_out && t_in < t_max ? t_in : -1.0f;
}

/* Woop's test of triangle (v0, v1, v2) against the ray: whether it is hit at 0 < t < *t_best,
 * which then becomes the hit's t, with u, v its barycentric weights of v1 and v2. */
static inline int hit_triangle(ray_frame f, float4 dir, float4 v0, float4 v1, float4 v2, float *t_best, float *u,
                               float *v)
{
    /* Watertightness needs the edge functions rounded as written: a fused a*b - c*d of equal
     * products is not zero, so contraction would let edge and degenerate cases through. */
#pragma OPENCL FP_CONTRACT OFF
    if (v1.w == 0.0f || (v0.w != 0.0f && dot3(cross3(v1 - v0, v2 - v0), dir) > 0.0f))
        return 0;
    float4 a = permute(v0 - f.org, f.axes), b = permute(v1 - f.org, f.axes), c = permute(v2 - f.org, f.axes);
    float ax = a.x - f.sx * a.z, ay = a.y - f.sy * a.z;
    float bx = b.x - f.sx * b.z, by = b.y - f.sy * b.z;
    float cx = c.x - f.sx * c.z, cy = c.y - f.sy * c.z;
    float e0 = cx * by - cy * bx, e1 = ax * cy - ay * cx, e2 = bx * ay - by * ax;
    if ((e0 < 0.0f || e1 < 0.0f || e2 < 0.0f) && (e0 > 0.0f || e1 > 0.0f || e2 > 0.0f))
        return 0;
    float det = e0 + e1 + e2;
    if (det == 0.0f)
        return 0;
    float t_scaled = (e0 * a.z + e1 * b.z + e2 * c.z) * f.sz;
    /* t > 0 tested with det's sign folded in, before the division. */
    float t_pos = det < 0.0f ? -t_scaled : t_scaled;
    if (t_pos <= 0.0f)
        return 0;
    float inv_det = 1.0f / det;
    float t = t_scaled * inv_det;
    if (t >= *t_best)
        return 0;
    *t_best = t;
    *u = e1 * inv_det;
    *v = e2 * inv_det;
    return 1;
}

#endif
