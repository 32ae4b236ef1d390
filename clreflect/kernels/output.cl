/* output.cl: the output stage, the shaded frame to packed linear RGB, 8-bit sRGB and distance.
 *
 * Consumes: frame    float4 x num_pixels rounded up to 4: linear rgb, w = distance (shade.cl)
 * Produces: rgb      float x 3 * num_pixels (rounded up to 4 pixels), linear, packed rgbrgb...
 *           srgb     uchar x 3 * the same, sRGB-encoded (IEC 61966-2-1), packed
 *           distance float x the same pixel count, eye to surface (world units)
 * Packed outputs are what the host hands out, so it reads them without a copy.
 * One work-item converts four pixels as one float16 (PoCL vectorizes explicit vectors only).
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
void encode_output(__global const float *restrict frame, __global float *restrict rgb,
                   __global uchar *restrict srgb, __global float *restrict distance, int num_quads)
{
    int i = get_global_id(0);
    if (i >= num_quads)
        return;
    float16 px = vload16(i, frame);
    float encoded[16], linear[16];
    vstore16(srgb_encode(px) * 255.0f, 0, encoded);
    vstore16(px, 0, linear);
    /* rgba x 4 -> rgb x 4; the w channels are the distances. */
    for (int k = 0; k < 4; ++k) {
        for (int c = 0; c < 3; ++c) {
            rgb[12 * i + 3 * k + c] = linear[4 * k + c];
            srgb[12 * i + 3 * k + c] = convert_uchar_sat_rte(encoded[4 * k + c]);
        }
        distance[4 * i + k] = linear[4 * k + 3];
    }
}
