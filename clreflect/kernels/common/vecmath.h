/* vecmath.h: scalar and 3-vector helpers on float4 (w ignored), so nothing 3-wide touches
 * memory. Products are written out: PoCL 3.0 calls the dot(), cross(), floor() and rsqrt()
 * builtins out of line (see ops.h). */
#ifndef CLR_VECMATH_H
#define CLR_VECMATH_H

/* floor(x) for |x| < 2^31 (callers keep their arguments there), inline: floor() is an
 * out-of-line call on PoCL 3.0. */
static inline float floor_inline(float x)
{
    float whole = (float)(int)x;
    return whole > x ? whole - 1.0f : whole;
}

/* 1 / sqrt(x) for normal x > 0, inline as lane_rsqrt (lanes.h): the bit-level first guess and
 * three Newton steps, float precision. */
static inline float rsqrt_inline(float x)
{
    float y = as_float(0x5f375a86 - (as_int(x) >> 1));
    float half_x = 0.5f * x;
    y = y * (1.5f - half_x * y * y);
    y = y * (1.5f - half_x * y * y);
    return y * (1.5f - half_x * y * y);
}

static inline float dot3(float4 a, float4 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

static inline float4 cross3(float4 a, float4 b)
{
    return (float4)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x, 0.0f);
}

/* Unit vector; a zero vector stays zero instead of becoming NaN. */
static inline float4 normalize3(float4 a)
{
    float len2 = dot3(a, a);
    float inv = len2 > 1e-30f ? rsqrt_inline(len2) : 0.0f;
    return (float4)(a.x * inv, a.y * inv, a.z * inv, 0.0f);
}

/* Row-major 3x4 affine (three float4 rows) applied to a point. */
static inline float4 affine_point(__global const float4 *restrict rows, float4 p)
{
    return (float4)(dot3(rows[0], p) + rows[0].w, dot3(rows[1], p) + rows[1].w, dot3(rows[2], p) + rows[2].w, 1.0f);
}

/* The 3x3 part of three float4 rows applied to a direction. */
static inline float4 linear_dir(__global const float4 *restrict rows, float4 d)
{
    return (float4)(dot3(rows[0], d), dot3(rows[1], d), dot3(rows[2], d), 0.0f);
}

/* A world-space point (w = 1) to clip space by a view's four clip_from_world rows. */
static inline float4 clip_from_world_point(__global const float4 *restrict clip_rows, float4 p_world)
{
    return (float4)(dot3(clip_rows[0], p_world) + clip_rows[0].w, dot3(clip_rows[1], p_world) + clip_rows[1].w,
                    dot3(clip_rows[2], p_world) + clip_rows[2].w, dot3(clip_rows[3], p_world) + clip_rows[3].w);
}

#endif
