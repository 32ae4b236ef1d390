/* srgb.h: the sRGB encoding (IEC 61966-2-1) of linear channels as 8-bit levels, shared by the
 * NDRange output stage (output.cl) and the streaming form of the pipeline; CLR_VECTOR_WIDTH
 * channels at a time.
 * Knobs: CLR_VECTOR_WIDTH (4, 8 or 16; the host sets the device's native float width,
 *        host/fitted.py).
 */
#ifndef CLR_SRGB_H
#define CLR_SRGB_H

#include "ops.h"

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

/* The 8-bit sRGB codes of linear channels. Levels lie in [0, 255.01], so adding one half and
 * truncating rounds to nearest (halves up) without the saturating conversions, which are
 * calls on PoCL 3.0. */
static inline channels_uchar srgb_bytes(channels_float linear)
{
    return convert_channels_uchar(convert_channels_int(srgb_levels(linear) + 0.5f));
}

#endif
