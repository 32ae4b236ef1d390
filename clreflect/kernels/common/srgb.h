/* srgb.h: the sRGB encoding (IEC 61966-2-1) of linear channels as 8-bit levels, shared by the
 * NDRange output stage (output.cl: 16 channels at a time, as 16 / CLR_VECTOR_WIDTH vectors)
 * and the streaming form of the pipeline (stream.cl: one vector at a time).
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

/* One statement for each of the first `count` (at most CLR_OUT_PARTS) channel vectors,
 * unrolled: the parts' chains run side by side, as one float16's halves do where the hardware
 * splits it (one native vector's chain alone leaves the multiply-add units waiting on its
 * latency: output 11.1 against 8.4 ms at 8 lanes, docs/performance.md rows 104 and 113). */
#define CLR_EACH_PART(count, statement)                                                                       \
    _Pragma("unroll") for (int k = 0; k < CLR_OUT_PARTS; ++k)                                                 \
    {                                                                                                         \
        if (k < (count)) {                                                                                    \
            statement;                                                                                        \
        }                                                                                                     \
    }

/* 255 x sRGB(c) for c in [0, 1], in operators only (pow, exp2, log2 and the conversions with
 * rounding modes are out-of-line calls on PoCL 3.0, a table is a gather per channel; on an
 * FPGA this is a short multiply-add pipeline): c^(1/2.4) = 2^(log2(c) / 2.4), with
 * log2(c) = exponent + log2(mantissa) and 2^y = 2^floor(y) * 2^frac(y), each from a
 * polynomial fitted on Chebyshev nodes: at most 1.5e-4 levels off in a float32 emulation over [0, 1];
 * tests/kernels/test_output.py checks the rounded levels. levels[k] for linear[k], for the
 * first `count` vectors (a constant at each call, at most CLR_OUT_PARTS). */
static inline void srgb_levels(const channels_float *linear, channels_float *levels, int count)
{
    channels_float c[CLR_OUT_PARTS], exponent[CLR_OUT_PARTS], t[CLR_OUT_PARTS], p[CLR_OUT_PARTS];
    channels_int bits[CLR_OUT_PARTS], whole[CLR_OUT_PARTS];
    CLR_EACH_PART(count, c[k] = CLR_CLAMP(linear[k], 0.0f, 1.0f));
    CLR_EACH_PART(count, bits[k] = as_channels_int(CLR_MAX(c[k], 0.0031308f)));
    CLR_EACH_PART(count, exponent[k] = convert_channels_float((bits[k] >> 23) - 127));
    CLR_EACH_PART(count, t[k] = as_channels_float((bits[k] & 0x007fffff) | 0x3f800000) - 1.0f);
    /* log2(1 + t) / t on [0, 1), degree 6: absolute error of log2 below 1.4e-6. */
    CLR_EACH_PART(count, p[k] = 2.049034627e-02f * t[k] + -9.606625002e-02f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + 2.155885335e-01f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + -3.392477737e-01f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + 4.777059310e-01f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + -7.211627342e-01f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + 1.442693257e+00f);
    /* y lies in [-3.5, 0]: floor by truncation, one down where that rounded up. */
    CLR_EACH_PART(count, p[k] = (exponent[k] + t[k] * p[k]) * (1.0f / 2.4f));
    CLR_EACH_PART(count, whole[k] = convert_channels_int(p[k]));
    CLR_EACH_PART(count, whole[k] = convert_channels_float(whole[k]) > p[k] ? whole[k] - 1 : whole[k]);
    CLR_EACH_PART(count, t[k] = p[k] - convert_channels_float(whole[k]));
    /* 2^f on [0, 1] (f in t), degree 5: relative error below 1.8e-7. */
    CLR_EACH_PART(count, p[k] = 1.895107291e-03f * t[k] + 8.946214666e-03f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + 5.586328266e-02f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + 2.401407701e-01f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + 6.931546200e-01f);
    CLR_EACH_PART(count, p[k] = p[k] * t[k] + 9.999998958e-01f);
    CLR_EACH_PART(count, p[k] = as_channels_float(as_channels_int(p[k]) + (whole[k] << 23)));
    CLR_EACH_PART(count, levels[k] = c[k] <= 0.0031308f ? (255.0f * 12.92f) * c[k] : (255.0f * 1.055f) * p[k] - 255.0f * 0.055f);
}

/* The 8-bit sRGB codes of the first `count` vectors of linear channels (a constant at each
 * call, at most CLR_OUT_PARTS). Levels lie in [0, 255.01], so adding one half and truncating
 * rounds to nearest (halves up) without the saturating conversions, which are calls on
 * PoCL 3.0. */
static inline void srgb_bytes_parts(const channels_float *linear, channels_uchar *bytes, int count)
{
    channels_float levels[CLR_OUT_PARTS];
    srgb_levels(linear, levels, count);
    CLR_EACH_PART(count, bytes[k] = convert_channels_uchar(convert_channels_int(levels[k] + 0.5f)));
}

/* The 8-bit sRGB codes of one vector of linear channels. */
static inline channels_uchar srgb_bytes(channels_float linear)
{
    channels_float one[CLR_OUT_PARTS];
    channels_uchar bytes[CLR_OUT_PARTS];
    one[0] = linear;
    srgb_bytes_parts(one, bytes, 1);
    return bytes[0];
}

#endif
