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
#include "common/srgb.h"

#ifndef CLR_WG_OUTPUT
#define CLR_WG_OUTPUT 64
#endif

__kernel __attribute__((reqd_work_group_size(CLR_WG_OUTPUT, 1, 1)))
void encode_output(__global const float16 *restrict rgb, __global uchar16 *restrict srgb, int num_chunks)
{
    int i = get_global_id(0);
    if (i >= num_chunks)
        return;
    __global const channels_float *restrict from = (__global const channels_float *)(rgb + i);
    __global channels_uchar *restrict to = (__global channels_uchar *)(srgb + i);
    channels_float linear[CLR_OUT_PARTS];
    channels_uchar bytes[CLR_OUT_PARTS];
    CLR_EACH_PART(CLR_OUT_PARTS, linear[k] = from[k]);
    srgb_bytes_parts(linear, bytes, CLR_OUT_PARTS);
    CLR_EACH_PART(CLR_OUT_PARTS, to[k] = bytes[k]);
}
