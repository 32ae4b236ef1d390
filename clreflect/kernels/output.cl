/* output.cl: the output stage, the main view's linear RGB to 8-bit sRGB.
 *
 * Consumes: rgb      float x 3 * num_pixels rounded up to 4 pixels, linear, packed (shade.cl;
 *                    the padding zeroed by the host)
 *           srgb_table float2 x CLR_SRGB_TABLE: v_i = 255 x sRGB((i / CLR_SRGB_TABLE)^2) and
 *                      the step v_(i+1) - v_i, so that a lookup is one load
 * Produces: srgb     uchar x 3 * the same, sRGB-encoded (IEC 61966-2-1), packed
 * Packed arrays are what the host hands out, so it reads them without a copy.
 * One work-item converts four pixels, twelve channels, as three float4 vectors (PoCL
 * vectorizes explicit vectors only). NDRange (num_pixels / 4 rounded up).
 * Knobs: CLR_WG_OUTPUT (64), CLR_SRGB_TABLE (1024).
 */
#include "common/ops.h"

#ifndef CLR_WG_OUTPUT
#define CLR_WG_OUTPUT 64
#endif
/* Intervals of the sRGB table (the host uploads CLR_SRGB_TABLE rows). */
#ifndef CLR_SRGB_TABLE
#define CLR_SRGB_TABLE 1024
#endif

/* 255 x sRGB(c) from a table over s = sqrt(c), linearly interpolated: in sqrt space the
 * curve is smooth enough for errors below 2e-4 levels, even near black where it is
 * steepest (the exp2/log2 form costs twice as much on PoCL; on an FPGA the table is a ROM).
 * Clamps are operators, not builtins (PoCL 3.0 calls those out of line, common/ops.h). */
static inline float4 srgb_encode(__global const float2 *restrict table, float4 linear)
{
    float4 s = sqrt(CLR_CLAMP(linear, 0.0f, 1.0f)) * (float)CLR_SRGB_TABLE;
    int4 k = convert_int4(s);
    k = CLR_CLAMP(k, (int4)(0), (int4)(CLR_SRGB_TABLE - 1));
    float4 f = s - convert_float4(k);
    float2 e0 = table[k.x], e1 = table[k.y], e2 = table[k.z], e3 = table[k.w];
    return (float4)(e0.x, e1.x, e2.x, e3.x) + (float4)(e0.y, e1.y, e2.y, e3.y) * f;
}

/* The pixel pointers are to whole vectors: four pixels are 3 float4 of rgb and 3 uchar4 of sRGB
 * (vload / vstore would be out-of-line calls on PoCL 3.0). */
__kernel __attribute__((reqd_work_group_size(CLR_WG_OUTPUT, 1, 1)))
void encode_output(__global const float4 *restrict rgb, __global const float2 *restrict srgb_table,
                   __global uchar4 *restrict srgb, int num_quads)
{
    int i = get_global_id(0);
    if (i >= num_quads)
        return;
    for (int k = 0; k < 3; ++k)
        srgb[3 * i + k] = convert_uchar4_sat_rte(srgb_encode(srgb_table, rgb[3 * i + k]));
}
