/* output.cl: the output stage, the main view's linear RGB to 8-bit sRGB.
 *
 * Consumes: rgb   float x 3 * num_pixels rounded up to 16 pixels, linear, packed (shade.cl;
 *                 the padding zeroed by the host)
 * Produces: srgb  uchar x the same count, sRGB-encoded (IEC 61966-2-1), packed
 * Packed arrays are what the host hands out, so it reads them without a copy. The encoding
 * is per channel, so a work-item takes 16 consecutive channels, whatever pixels they belong
 * to, as 16 / CLR_VECTOR_WIDTH vectors of the device's native width (PoCL vectorizes explicit
 * vectors only; a wider vector would cross the conversion calls through memory).
 * NDRange (num_chunks).
 * Knobs: CLR_WG_OUTPUT (64), CLR_VECTOR_WIDTH (4, 8 or 16; the host sets the device's native
 *        float width, host/fitted.py).
 */
#include "common/ops.h"

#ifndef CLR_VECTOR_WIDTH
#define CLR_VECTOR_WIDTH 16
#endif
#define CLR_OUT_CAT_(a, b) a##b
#define CLR_OUT_CAT(a, b) CLR_OUT_CAT_(a, b)
typedef CLR_OUT_CAT(float, CLR_VECTOR_WIDTH) channels_float;
typedef CLR_OUT_CAT(int, CLR_VECTOR_WIDTH) channels_int;
typedef CLR_OUT_CAT(uchar, CLR_VECTOR_WIDTH) channels_uchar;
#define as_channels_float CLR_OUT_CAT(as_float, CLR_VECTOR_WIDTH)
#define as_channels_int CLR_OUT_CAT(as_int, CLR_VECTOR_WIDTH)
#define convert_channels_float CLR_OUT_CAT(convert_float, CLR_VECTOR_WIDTH)
#define convert_channels_int CLR_OUT_CAT(convert_int, CLR_VECTOR_WIDTH)
#define convert_channels_uchar CLR_OUT_CAT(convert_uchar, CLR_VECTOR_WIDTH)
#define CLR_OUT_PARTS (16 / CLR_VECTOR_WIDTH)

#ifndef CLR_WG_OUTPUT
#define CLR_WG_OUTPUT 64
#endif

/* 255 x sRGB(c) for c in [0, 1], in operators only (pow, exp2, log2 and the conversions with
 * rounding modes are out-of-line calls on PoCL 3.0, a table is a gather per channel; on an
 * FPGA this is a short multiply-add pipeline): c^(1/2.4) = 2^(log2(c) / 2.4), with
 * log2(c) = exponent + log2(mantissa) and 2^y = 2^floor(y) * 2^frac(y), each from a
 * polynomial fitted on Chebyshev nodes: at most 1.5e-4 levels off in a float32 emulation over [0, 1];
 * tests/kernels/test_output.py checks the rounded levels. */
static inline channels_float srgb_levels(channels_float linear)
{
    channels_float c = CLR_CLAMP(linear, 0.0f, 1.0f);
    channels_int bits = as_channels_int(CLR_MAX(c, 0.0031308f));
    channels_float exponent = convert_channels_float((bits >> 23) - 127);
    channels_float t = as_channels_float((bits & 0x007fffff) | 0x3f800000) - 1.0f;
    /* log2(1 + t) / t on [0, 1), degree 6: absolute error of log2 below 1.4e-6. */
    channels_float p = 2.049034627e-02f * t + -9.606625002e-02f;
    p = p * t + 2.155885335e-01f;
    p = p * t + -3.392477737e-01f;
    p = p * t + 4.777059310e-01f;
    p = p * t + -7.211627342e-01f;
    p = p * t + 1.442693257e+00f;
    channels_float y = (exponent + t * p) * (1.0f / 2.4f);
    /* y lies in [-3.5, 0]: floor by truncation, one down where that rounded up. */
    channels_int whole = convert_channels_int(y);
    whole = convert_channels_float(whole) > y ? whole - 1 : whole;
    channels_float f = y - convert_channels_float(whole);
    /* 2^f on [0, 1], degree 5: relative error below 1.8e-7. */
    channels_float q = 1.895107291e-03f * f + 8.946214666e-03f;
    q = q * f + 5.586328266e-02f;
    q = q * f + 2.401407701e-01f;
    q = q * f + 6.931546200e-01f;
    q = q * f + 9.999998958e-01f;
    channels_float power = as_channels_float(as_channels_int(q) + (whole << 23));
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
    __global const channels_float *restrict from = (__global const channels_float *)(rgb + i);
    __global channels_uchar *restrict to = (__global channels_uchar *)(srgb + i);
    /* Unrolled, so that the parts' polynomial chains interleave: as a loop of two parts at 8
     * lanes, each part waited on the last (output 14.2 -> 11.1 ms, docs/performance.md row 103). */
#pragma unroll
    for (int k = 0; k < CLR_OUT_PARTS; ++k)
        to[k] = convert_channels_uchar(convert_channels_int(srgb_levels(from[k]) + 0.5f));
}
