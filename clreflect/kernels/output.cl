/* output.cl: the output stage, linear RGB to 8-bit sRGB.
 *
 * Consumes: rgb   float4 x num_pixels, linear, w ignored
 * Produces: srgb  uchar4 x num_pixels, sRGB-encoded (IEC 61966-2-1), alpha 255
 * Knobs: CLR_WG_OUTPUT (64).
 */
#ifndef CLR_WG_OUTPUT
#define CLR_WG_OUTPUT 64
#endif

static inline float srgb_encode(float linear)
{
    float c = clamp(linear, 0.0f, 1.0f);
    return c <= 0.0031308f ? 12.92f * c : 1.055f * pow(c, 1.0f / 2.4f) - 0.055f;
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_OUTPUT, 1, 1)))
void encode_srgb(__global const float4 *restrict rgb, __global uchar4 *restrict srgb, int num_pixels)
{
    int i = get_global_id(0);
    if (i >= num_pixels)
        return;
    float4 c = rgb[i];
    float4 e = (float4)(srgb_encode(c.x), srgb_encode(c.y), srgb_encode(c.z), 1.0f);
    srgb[i] = convert_uchar4_sat_rte(e * 255.0f);
}
