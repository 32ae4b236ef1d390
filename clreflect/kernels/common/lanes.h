/* lanes.h: explicit-vector "lanes" for per-pixel stages (PoCL does not vectorize across
 * work-items): one work-item handles CLR_SHADE_LANES neighbouring pixels as one vector.
 * Written with operators, not builtins (see ops.h): lane arrays are unions, not
 * vload/vstore on private arrays. */
#ifndef CLR_LANES_H
#define CLR_LANES_H

#include "ops.h"
#include "target.h"

#ifndef CLR_SHADE_LANES
#define CLR_SHADE_LANES 16
#endif

#define CLR_CAT_(a, b) a##b
#define CLR_CAT(a, b) CLR_CAT_(a, b)
typedef CLR_CAT(float, CLR_SHADE_LANES) lane_float;
typedef CLR_CAT(int, CLR_SHADE_LANES) lane_int;
#define convert_lane_float CLR_CAT(convert_float, CLR_SHADE_LANES)
#define convert_lane_int CLR_CAT(convert_int, CLR_SHADE_LANES)
#define as_lane_float CLR_CAT(as_float, CLR_SHADE_LANES)
#define as_lane_int CLR_CAT(as_int, CLR_SHADE_LANES)
#if CLR_SHADE_LANES == 4
#define LANE_INDEX (int4)(0, 1, 2, 3)
#elif CLR_SHADE_LANES == 8
#define LANE_INDEX (int8)(0, 1, 2, 3, 4, 5, 6, 7)
#elif CLR_SHADE_LANES == 16
#define LANE_INDEX (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)
#else
#error "CLR_SHADE_LANES must be 4, 8 or 16"
#endif

/* A lane vector and its lanes one by one (`.v` and `.s[l]` name the same bits). */
typedef union {
    lane_float v;
    float s[CLR_SHADE_LANES];
} lane_floats;
typedef union {
    lane_int v;
    int s[CLR_SHADE_LANES];
} lane_ints;

/* A 16-lane mask as two 8-lane halves: oclgrind 21.10 reports the halves of int16 .lo / .hi
 * as uninitialized values (int8 swizzles it reads correctly). */
#if CLR_SHADE_LANES == 16
typedef union {
    int16 v;
    int8 halves[2];
} lane_halves;
#endif

/* Every lane or-ed together, by halves. */
static inline int lanes_or(lane_int x)
{
#if CLR_SHADE_LANES == 16
    lane_halves m = {x};
    int8 m8 = m.halves[0] | m.halves[1];
    int4 m4 = m8.lo | m8.hi;
#elif CLR_SHADE_LANES == 8
    int4 m4 = x.lo | x.hi;
#else
    int4 m4 = x;
#endif
    int2 m2 = m4.lo | m4.hi;
    return m2.x | m2.y;
}

/* The smaller of the first and the last lane. */
static inline int lanes_ends_min(lane_int x)
{
#if CLR_SHADE_LANES == 16
    return CLR_MIN(x.s0, x.sf);
#elif CLR_SHADE_LANES == 8
    return CLR_MIN(x.s0, x.s7);
#else
    return CLR_MIN(x.s0, x.s3);
#endif
}

/* Lane l: element idx[l] & (CLR_SHADE_LANES - 1) of `table`: the target's permute where the
 * host enabled one at this width (common/target.h; at 16 lanes on AVX2 each half of the result
 * from both halves of the table, chosen by bit 3 of its indices), else a vector built from the
 * table's elements at lane indices (OpenCL's shuffle() is an out-of-line call on PoCL 3.0). */
static inline lane_float lanes_lookup(lane_float table, lane_int idx)
{
#if CLR_SHADE_LANES == 16 && defined(CLR_PERMUTE16)
    return CLR_PERMUTE16(table, idx);
#elif CLR_SHADE_LANES == 16 && defined(CLR_PERMUTE8)
    float8 low = table.lo, high = table.hi;
    int8 idx_lo = idx.lo, idx_hi = idx.hi;
    float8 lo_low = CLR_PERMUTE8(low, idx_lo), lo_high = CLR_PERMUTE8(high, idx_lo);
    float8 hi_low = CLR_PERMUTE8(low, idx_hi), hi_high = CLR_PERMUTE8(high, idx_hi);
    lane_floats result;
    result.v.lo = (idx_lo & 8) != 0 ? lo_high : lo_low;
    result.v.hi = (idx_hi & 8) != 0 ? hi_high : hi_low;
    return result.v;
#elif CLR_SHADE_LANES == 8 && defined(CLR_PERMUTE8)
    return CLR_PERMUTE8(table, idx);
#elif CLR_SHADE_LANES == 4 && defined(CLR_PERMUTE4)
    return CLR_PERMUTE4(table, idx);
#else
    idx &= (lane_int)(CLR_SHADE_LANES - 1);
#if CLR_SHADE_LANES == 16
    return (float16)(table[idx.s0], table[idx.s1], table[idx.s2], table[idx.s3], table[idx.s4], table[idx.s5],
                     table[idx.s6], table[idx.s7], table[idx.s8], table[idx.s9], table[idx.sa], table[idx.sb],
                     table[idx.sc], table[idx.sd], table[idx.se], table[idx.sf]);
#elif CLR_SHADE_LANES == 8
    return (float8)(table[idx.s0], table[idx.s1], table[idx.s2], table[idx.s3], table[idx.s4], table[idx.s5],
                    table[idx.s6], table[idx.s7]);
#else
    return (float4)(table[idx.s0], table[idx.s1], table[idx.s2], table[idx.s3]);
#endif
#endif
}

/* Lane l's (r, g, b, w) as float4 number l from dst (aligned to a lane vector): four
 * stores of lane vectors, each CLR_SHADE_LANES / 4 pixels built by constant shuffles. */
static inline void lanes_store_rgbw(__global lane_float *restrict dst, lane_float r, lane_float g, lane_float b,
                                    lane_float w)
{
#if CLR_SHADE_LANES == 16
    dst[0] = (float16)(r.s0, g.s0, b.s0, w.s0, r.s1, g.s1, b.s1, w.s1,
                       r.s2, g.s2, b.s2, w.s2, r.s3, g.s3, b.s3, w.s3);
    dst[1] = (float16)(r.s4, g.s4, b.s4, w.s4, r.s5, g.s5, b.s5, w.s5,
                       r.s6, g.s6, b.s6, w.s6, r.s7, g.s7, b.s7, w.s7);
    dst[2] = (float16)(r.s8, g.s8, b.s8, w.s8, r.s9, g.s9, b.s9, w.s9,
                       r.sa, g.sa, b.sa, w.sa, r.sb, g.sb, b.sb, w.sb);
    dst[3] = (float16)(r.sc, g.sc, b.sc, w.sc, r.sd, g.sd, b.sd, w.sd,
                       r.se, g.se, b.se, w.se, r.sf, g.sf, b.sf, w.sf);
#elif CLR_SHADE_LANES == 8
    dst[0] = (float8)(r.s0, g.s0, b.s0, w.s0, r.s1, g.s1, b.s1, w.s1);
    dst[1] = (float8)(r.s2, g.s2, b.s2, w.s2, r.s3, g.s3, b.s3, w.s3);
    dst[2] = (float8)(r.s4, g.s4, b.s4, w.s4, r.s5, g.s5, b.s5, w.s5);
    dst[3] = (float8)(r.s6, g.s6, b.s6, w.s6, r.s7, g.s7, b.s7, w.s7);
#else
    dst[0] = (float4)(r.x, g.x, b.x, w.x);
    dst[1] = (float4)(r.y, g.y, b.y, w.y);
    dst[2] = (float4)(r.z, g.z, b.z, w.z);
    dst[3] = (float4)(r.w, g.w, b.w, w.w);
#endif
}

/* The x, y and z of CLR_SHADE_LANES float4 values (one per lane) as lane vectors, by constant
 * shuffles (through a union, each lane's three stores would wait to be reloaded as vectors). */
static inline void lanes_from_float4s(const float4 *c, lane_float *x, lane_float *y, lane_float *z)
{
#if CLR_SHADE_LANES == 16
    *x = (float16)(c[0].x, c[1].x, c[2].x, c[3].x, c[4].x, c[5].x, c[6].x, c[7].x, c[8].x, c[9].x, c[10].x,
                   c[11].x, c[12].x, c[13].x, c[14].x, c[15].x);
    *y = (float16)(c[0].y, c[1].y, c[2].y, c[3].y, c[4].y, c[5].y, c[6].y, c[7].y, c[8].y, c[9].y, c[10].y,
                   c[11].y, c[12].y, c[13].y, c[14].y, c[15].y);
    *z = (float16)(c[0].z, c[1].z, c[2].z, c[3].z, c[4].z, c[5].z, c[6].z, c[7].z, c[8].z, c[9].z, c[10].z,
                   c[11].z, c[12].z, c[13].z, c[14].z, c[15].z);
#elif CLR_SHADE_LANES == 8
    *x = (float8)(c[0].x, c[1].x, c[2].x, c[3].x, c[4].x, c[5].x, c[6].x, c[7].x);
    *y = (float8)(c[0].y, c[1].y, c[2].y, c[3].y, c[4].y, c[5].y, c[6].y, c[7].y);
    *z = (float8)(c[0].z, c[1].z, c[2].z, c[3].z, c[4].z, c[5].z, c[6].z, c[7].z);
#else
    *x = (float4)(c[0].x, c[1].x, c[2].x, c[3].x);
    *y = (float4)(c[0].y, c[1].y, c[2].y, c[3].y);
    *z = (float4)(c[0].z, c[1].z, c[2].z, c[3].z);
#endif
}

/* Whether any / every lane of a -1 / 0 mask is set (the sign bits of the lanes, or of their
 * complements, or-ed by halves). */
static inline int lanes_any(lane_int mask) { return lanes_or(mask) < 0; }
static inline int lanes_all(lane_int mask) { return lanes_or(~mask) >= 0; }

/* The lanes of a -1 / 0 mask as the bits of an int (lane l: bit l). */
static inline int lanes_bits(lane_int mask) { return lanes_or(mask & ((lane_int)(1) << LANE_INDEX)); }

/* The position of the lowest bit set in bits != 0, from the exponent of that bit as a float
 * (exact below 2^24). */
static inline int lowest_bit(int bits) { return (as_int((float)(bits & -bits)) >> 23) - 127; }

/* The lowest lane set in a -1 / 0 mask with some lane set. */
static inline int lanes_first(lane_int mask) { return lowest_bit(lanes_bits(mask)); }

/* Lane l: x's lane l - 1 (lane 0: x's lane 0). */
static inline lane_int lanes_shift_up(lane_int x)
{
#if CLR_SHADE_LANES == 16
    return (int16)(x.s0, x.s0, x.s1, x.s2, x.s3, x.s4, x.s5, x.s6, x.s7, x.s8, x.s9, x.sa, x.sb, x.sc, x.sd, x.se);
#elif CLR_SHADE_LANES == 8
    return (int8)(x.s0, x.s0, x.s1, x.s2, x.s3, x.s4, x.s5, x.s6);
#else
    return (int4)(x.s0, x.s0, x.s1, x.s2);
#endif
}

/* How many lanes of a -1 / 0 mask are set. */
static inline int lanes_set(lane_int mask)
{
#if CLR_SHADE_LANES == 16
    lane_halves m = {-mask};
    int8 m8 = m.halves[0] + m.halves[1];
    int4 m4 = m8.lo + m8.hi;
#elif CLR_SHADE_LANES == 8
    int8 m8 = -mask;
    int4 m4 = m8.lo + m8.hi;
#else
    int4 m4 = -mask;
#endif
    int2 m2 = m4.lo + m4.hi;
    return m2.x + m2.y;
}

static inline lane_float lane_abs(lane_float x) { return as_lane_float(as_lane_int(x) & 0x7fffffff); }

/* The target's floor instruction at this width, if the host enabled one (common/target.h). */
#if CLR_SHADE_LANES == 16 && defined(CLR_FLOOR16)
#define CLR_LANE_FLOOR CLR_FLOOR16
#elif CLR_SHADE_LANES == 8 && defined(CLR_FLOOR8)
#define CLR_LANE_FLOOR CLR_FLOOR8
#elif CLR_SHADE_LANES == 4 && defined(CLR_FLOOR4)
#define CLR_LANE_FLOOR CLR_FLOOR4
#endif

/* floor(x) for |x| < 2^31 (what fits an int; callers keep their arguments there): one rounding
 * instruction where the target has it, else truncation, corrected (exact either way, so the
 * lanes knob still leaves the image unchanged). */
static inline lane_float lane_floor(lane_float x)
{
#ifdef CLR_LANE_FLOOR
    return CLR_LANE_FLOOR(x);
#else
    lane_float whole = convert_lane_float(convert_lane_int(x));
    return whole > x ? whole - 1.0f : whole;
#endif
}

/* One world-space 3-vector per lane. */
typedef struct {
    lane_float x, y, z;
} lane_vec3;

static inline lane_vec3 lv(lane_float x, lane_float y, lane_float z)
{
    lane_vec3 r = {x, y, z};
    return r;
}
static inline lane_vec3 lv_add(lane_vec3 a, lane_vec3 b) { return lv(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline lane_vec3 lv_sub(lane_vec3 a, lane_vec3 b) { return lv(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline lane_vec3 lv_mul(lane_vec3 a, lane_vec3 b) { return lv(a.x * b.x, a.y * b.y, a.z * b.z); }
static inline lane_vec3 lv_scale(lane_vec3 a, lane_float s) { return lv(a.x * s, a.y * s, a.z * s); }
static inline lane_float lv_dot(lane_vec3 a, lane_vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline lane_vec3 lv_splat(float4 a) { return lv((lane_float)(a.x), (lane_float)(a.y), (lane_float)(a.z)); }

/* 1 / sqrt(x) for normal x > 0, inline (rsqrt() is an out-of-line call, ops.h), to float
 * precision (relative error at most 1.3e-7 either way, measured): from the target's estimate
 * where the host enabled one (common/target.h: AVX-512's 14-bit one and one Newton step, AVX's
 * 12-bit one and two), else the bit-level first guess (3.4e-2) and three steps (1.8e-3,
 * 4.7e-6, then float precision; two would show at a specular highlight). The estimate
 * shortens every normalization's dependency chain: shade 4-6 % faster on AVX-512. Every lane
 * width takes the same instruction, so that the lanes knob leaves the image unchanged. */
static inline lane_float lane_rsqrt(lane_float x)
{
    lane_float half_x = 0.5f * x;
#ifdef CLR_RSQRT_STEPS
    lane_float y = CLR_CAT(CLR_RSQRT_ESTIMATE, CLR_SHADE_LANES)(x);
#if CLR_RSQRT_STEPS == 2
    y = y * (1.5f - half_x * y * y);
#endif
#else
    lane_float y = as_lane_float(0x5f375a86 - (as_lane_int(x) >> 1));
    y = y * (1.5f - half_x * y * y);
    y = y * (1.5f - half_x * y * y);
#endif
    return y * (1.5f - half_x * y * y);
}

/* 1 / x for normal x: from the target's 14-bit estimate (AVX-512, common/target.h) and one
 * Newton step (relative error at most 1.2e-7, measured: tests/kernels/test_lanes.py), which
 * waits a third less than a division; elsewhere the division (AVX's 12-bit estimate would
 * need two steps, no shorter than a division). */
static inline lane_float lane_recip(lane_float x)
{
#ifdef CLR_RECIP_ESTIMATE16
    lane_float y = CLR_CAT(CLR_RECIP_ESTIMATE, CLR_SHADE_LANES)(x);
    return y * (2.0f - x * y);
#else
    return 1.0f / x;
#endif
}

/* floor(x) as an int for |x| < 2^31 (beyond, and for NaN, INT_MIN): one conversion rounding
 * down where the target has it at this width (common/target.h), else truncation, corrected. */
static inline lane_int lane_floor_int(lane_float x)
{
#if defined(CLR_FLOOR_INT16) && CLR_SHADE_LANES == 16
    return CLR_FLOOR_INT16(x);
#else
    return convert_lane_int(lane_floor(x));
#endif
}

/* sqrt(x) for x >= 0 as x / sqrt(x), inline (sqrt() is a call); 0 stays 0. */
static inline lane_float lane_sqrt(lane_float x) { return x * lane_rsqrt(CLR_MAX(x, 1e-30f)); }

/* Unit vectors; zero vectors stay zero instead of becoming NaN. */
static inline lane_vec3 lv_normalize(lane_vec3 a)
{
    lane_float len2 = lv_dot(a, a);
    lane_float inv = lane_rsqrt(CLR_MAX(len2, 1e-30f));
    return lv_scale(a, len2 > 1e-30f ? inv : (lane_float)(0.0f));
}

#endif
