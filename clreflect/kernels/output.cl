/* output.cl: the output stage, the main view's linear RGB to 8-bit sRGB.
 *
 * Consumes: rgb   float x 3 * num_pixels rounded up to 16 pixels, linear, packed (shade.cl;
 *                 the padding zeroed by the host)
 * Produces: srgb  uchar x the same count, sRGB-encoded (IEC 61966-2-1), packed
 * Packed arrays are what the host hands out, so it reads them without a copy. The encoding
 * is per channel, so a work-item takes 16 consecutive channels as one float16, whatever
 * pixels they belong to (PoCL vectorizes explicit vectors only). NDRange (num_chunks).
 * Knobs: CLR_WG_OUTPUT (64).
 */
#include "common/ops.h"

#ifndef CLR_WG_OUTPUT
#define CLR_WG_OUTPUT 64
#endif

/* 255 x sRGB(c) for c in [0, 1], in operators only (pow, exp2, log2 and the conversions with
 * rounding modes are out-of-line calls on PoCL 3.0, a table is a gather per channel; on an
 * FPGA this is a short multiply-add pipeline): c^(1/2.4) = 2^(log2(c) / 2.4), with
 * log2(c) = exponent + log2(mantissa) and 2^y = 2^floor(y) * 2^frac(y), each from a
 * polynomial fitted on Chebyshev nodes: at most 1.5e-4 levels off in a float32 emulation over [0, 1];
 * tests/kernels/test_output.py checks the rounded levels. */
static inline float16 srgb_levels(float16 linear)
{
    float16 c = CLR_CLAMP(linear, 0.0f, 1.0f);
    int16 bits = as_int16(CLR_MAX(c, 0.0031308f));
    float16 exponent = convert_float16((bits >> 23) - 127);
    float16 t = as_float16((bits & 0x007fffff) | 0x3f800000) - 1.0f;
    /* log2(1 + t) / t on [0, 1), degree 6: absolute error of log2 below 1.4e-6. */
    float16 p = 2.049034627e-02f * t + -9.606625002e-02f;
    p = p * t + 2.155885335e-01f;
    p = p * t + -3.392477737e-01f;
    p = p * t + 4.777059310e-01f;
    p = p * t + -7.211627342e-01f;
    p = p * t + 1.442693257e+00f;
    float16 y = (exponent + t * p) * (1.0f / 2.4f);
    /* y lies in [-3.5, 0]: floor by truncation, one down where that rounded up. */
    int16 whole = convert_int16(y);
    whole = convert_float16(whole) > y ? whole - 1 : whole;
    float16 f = y - convert_float16(whole);
    /* 2^f on [0, 1], degree 5: relative error below 1.8e-7. */
    float16 q = 1.895107291e-03f * f + 8.946214666e-03f;
    q = q * f + 5.586328266e-02f;
    q = q * f + 2.401407701e-01f;
    q = q * f + 6.931546200e-01f;
    q = q * f + 9.999998958e-01f;
    float16 power = as_float16(as_int16(q) + (whole << 23));
    return c <= 0.0031308f ? (255.0f * 12.92f) * c : (255.0f * 1.055f) * power - 255.0f * 0.055f;
}

/* Levels lie in [0, 255.01], so adding one half and truncating rounds to nearest (halves up)
 * without the saturating conversions, which are calls on PoCL 3.0. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_OUTPUT, 1, 1)))
void encode_output(__global const float16 *restrict rgb, __global uchar16 *restrict srgb, int num_chunks)
{
    int i = get_global_id(0);
    if (i >= num_chunks)
        return;
    srgb[i] = convert_uchar16(convert_int16(srgb_levels(rgb[i]) + 0.5f));
}
