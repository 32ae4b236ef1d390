/* output.cl: the output stage, the shaded frame to packed linear RGB, 8-bit sRGB and distance.
 *
 * Consumes: frame    float4 x num_pixels rounded up to 4: linear rgb, w = distance (shade.cl)
 *           srgb_table float x (CLR_SRGB_TABLE + 1): 255 x sRGB((i / CLR_SRGB_TABLE)^2)
 * Produces: rgb      float x 3 * num_pixels (rounded up to 4 pixels), linear, packed rgbrgb...
 *           srgb     uchar x 3 * the same, sRGB-encoded (IEC 61966-2-1), packed
 *           distance float x the same pixel count, eye to surface (world units)
 * Packed outputs are what the host hands out, so it reads them without a copy.
 * One work-item converts four pixels as float4 vectors (PoCL vectorizes explicit vectors only).
 * NDRange (num_pixels / 4 rounded up).
 * Knobs: CLR_WG_OUTPUT (64), CLR_SRGB_TABLE (1024).
 */
#include "common/ops.h"

#ifndef CLR_WG_OUTPUT
#define CLR_WG_OUTPUT 64
#endif
/* Intervals of the sRGB table (the host uploads CLR_SRGB_TABLE + 1 entries). */
#ifndef CLR_SRGB_TABLE
#define CLR_SRGB_TABLE 1024
#endif

/* 255 x sRGB(c) from a table over s = sqrt(c), linearly interpolated: in sqrt space the
 * curve is smooth enough for errors below 2e-4 levels, even near black where it is
 * steepest (the exp2/log2 form costs twice as much on PoCL; on an FPGA the table is a ROM).
 * Clamps are operators, not builtins (PoCL 3.0 calls those out of line, common/ops.h). */
static inline float4 srgb_encode(__global const float *restrict table, float4 linear)
{
    float4 s = sqrt(CLR_CLAMP(linear, 0.0f, 1.0f)) * (float)CLR_SRGB_TABLE;
    int4 k = convert_int4(s);
    k = CLR_CLAMP(k, (int4)(0), (int4)(CLR_SRGB_TABLE - 1));
    float4 f = s - convert_float4(k);
    float4 lo = (float4)(table[k.x], table[k.y], table[k.z], table[k.w]);
    float4 hi = (float4)(table[k.x + 1], table[k.y + 1], table[k.z + 1], table[k.w + 1]);
    return lo + (hi - lo) * f;
}

/* Every pointer is to whole vectors: four pixels are 3 float4 of rgb, 3 uchar4 of sRGB
 * and one float4 of distances (vload / vstore would be out-of-line calls on PoCL 3.0). */
__kernel __attribute__((reqd_work_group_size(CLR_WG_OUTPUT, 1, 1)))
void encode_output(__global const float4 *restrict frame, __global const float *restrict srgb_table,
                   __global float4 *restrict rgb, __global uchar4 *restrict srgb,
                   __global float4 *restrict distance, int num_quads)
{
    int i = get_global_id(0);
    if (i >= num_quads)
        return;
    float4 p0 = frame[4 * i], p1 = frame[4 * i + 1], p2 = frame[4 * i + 2], p3 = frame[4 * i + 3];
    float4 e0 = srgb_encode(srgb_table, p0), e1 = srgb_encode(srgb_table, p1),
           e2 = srgb_encode(srgb_table, p2), e3 = srgb_encode(srgb_table, p3);
    /* rgba x 4 -> rgb x 4 as three 4-wide stores; the w channels are the distances. */
    rgb[3 * i] = (float4)(p0.x, p0.y, p0.z, p1.x);
    rgb[3 * i + 1] = (float4)(p1.y, p1.z, p2.x, p2.y);
    rgb[3 * i + 2] = (float4)(p2.z, p3.x, p3.y, p3.z);
    srgb[3 * i] = convert_uchar4_sat_rte((float4)(e0.x, e0.y, e0.z, e1.x));
    srgb[3 * i + 1] = convert_uchar4_sat_rte((float4)(e1.y, e1.z, e2.x, e2.y));
    srgb[3 * i + 2] = convert_uchar4_sat_rte((float4)(e2.z, e3.x, e3.y, e3.z));
    distance[i] = (float4)(p0.w, p1.w, p2.w, p3.w);
}
