/* output.cl: the output stage, the shaded frame to packed linear RGB, 8-bit sRGB and distance.
 *
 * Consumes: frame    float4 x num_pixels rounded up to 4: linear rgb, w = distance (shade.cl)
 * Produces: rgb      float x 3 * num_pixels (rounded up to 4 pixels), linear, packed rgbrgb...
 *           srgb     uchar x 3 * the same, sRGB-encoded (IEC 61966-2-1), packed
 *           distance float x the same pixel count, eye to surface (world units)
 * Packed outputs are what the host hands out, so it reads them without a copy.
 * One work-item converts four pixels as float4 vectors (PoCL vectorizes explicit vectors only).
 * NDRange (num_pixels / 4 rounded up).
 * Knobs: CLR_WG_OUTPUT (64).
 */
#ifndef CLR_WG_OUTPUT
#define CLR_WG_OUTPUT 64
#endif

static inline float4 srgb_encode(float4 linear)
{
    float4 c = clamp(linear, 0.0f, 1.0f);
    /* c^(1/2.4) as exp2(log2(c) / 2.4): pow() is several times slower on PoCL; the
     * argument stays positive so no infinity appears (the curve is unused below 0.0031308). */
    float4 curve = 1.055f * exp2(log2(max(c, 1e-6f)) * (1.0f / 2.4f)) - 0.055f;
    return select(curve, 12.92f * c, isless(c, (float4)(0.0031308f)));
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_OUTPUT, 1, 1)))
void encode_output(__global const float *restrict frame, __global float *restrict rgb,
                   __global uchar *restrict srgb, __global float *restrict distance, int num_quads)
{
    int i = get_global_id(0);
    if (i >= num_quads)
        return;
    float4 p0 = vload4(4 * i, frame), p1 = vload4(4 * i + 1, frame), p2 = vload4(4 * i + 2, frame),
           p3 = vload4(4 * i + 3, frame);
    float4 e0 = srgb_encode(p0) * 255.0f, e1 = srgb_encode(p1) * 255.0f, e2 = srgb_encode(p2) * 255.0f,
           e3 = srgb_encode(p3) * 255.0f;
    /* rgba x 4 -> rgb x 4 as three 4-wide stores; the w channels are the distances. */
    vstore4((float4)(p0.x, p0.y, p0.z, p1.x), 0, rgb + 12 * i);
    vstore4((float4)(p1.y, p1.z, p2.x, p2.y), 0, rgb + 12 * i + 4);
    vstore4((float4)(p2.z, p3.x, p3.y, p3.z), 0, rgb + 12 * i + 8);
    vstore4(convert_uchar4_sat_rte((float4)(e0.x, e0.y, e0.z, e1.x)), 0, srgb + 12 * i);
    vstore4(convert_uchar4_sat_rte((float4)(e1.y, e1.z, e2.x, e2.y)), 0, srgb + 12 * i + 4);
    vstore4(convert_uchar4_sat_rte((float4)(e2.z, e3.x, e3.y, e3.z)), 0, srgb + 12 * i + 8);
    vstore4((float4)(p0.w, p1.w, p2.w, p3.w), i, distance);
}
