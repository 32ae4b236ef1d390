/* output.cl: the output stage, linear RGB to 8-bit sRGB.
 *
 * Consumes: rgb   float4 x num_pixels rounded up to 4, linear, w ignored
 * Produces: srgb  uchar4 x the same count, sRGB-encoded (IEC 61966-2-1), alpha 255
 * One work-item encodes four pixels as one float16 (PoCL vectorizes explicit vectors only).
 * NDRange (num_pixels / 4 rounded up).
 * Knobs: CLR_WG_OUTPUT (64).
 */
#ifndef CLR_WG_OUTPUT
#define CLR_WG_OUTPUT 64
#endif

static inline float16 srgb_encode(float16 linear)
{
    float16 c = clamp(linear, 0.0f, 1.0f);
    /* c^(1/2.4) as exp2(log2(c) / 2.4): pow() is several times slower on PoCL; the
     * argument stays positive so no infinity appears (the curve is unused below 0.0031308). */
    float16 curve = 1.055f * exp2(log2(max(c, 1e-6f)) * (1.0f / 2.4f)) - 0.055f;
    return select(curve, 12.92f * c, isless(c, (float16)(0.0031308f)));
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_OUTPUT, 1, 1)))
void encode_srgb(__global const float *restrict rgb, __global uchar *restrict srgb, int num_quads)
{
    int i = get_global_id(0);
    if (i >= num_quads)
        return;
    float16 e = srgb_encode(vload16(i, rgb));
    /* Alpha (every fourth channel) is opaque. */
    e = select(e, (float16)(1.0f), (int16)(0, 0, 0, -1, 0, 0, 0, -1, 0, 0, 0, -1, 0, 0, 0, -1));
    vstore16(convert_uchar16_sat_rte(e * 255.0f), i, srgb);
}
