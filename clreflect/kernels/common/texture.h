/* texture.h: 2D texture sampling from a float4 texel buffer (images are not portable),
 * one sample per lane.
 *
 * uv (0, 0) is the image's bottom-left (trimesh); texel rows run from the top. Bilinear
 * filtering interpolates between texel centres; wrapping applies per texel index.
 */
#ifndef CLR_TEXTURE_H
#define CLR_TEXTURE_H

#include "layout.h"
#include "lanes.h"

/* Texel indices (which may be -1 or n after filtering) wrapped or clamped into [0, n). */
static inline lane_int wrap_lanes(lane_int i, lane_int n, lane_int clamp_mode)
{
    lane_int wrapped = select(i, i + n, i < 0);
    wrapped = select(wrapped, wrapped - n, wrapped >= n);
    return select(wrapped, clamp(i, (lane_int)(0), n - 1), clamp_mode);
}

/* Per lane: texture (first texel, width, height, flags) sampled at (u, v). */
static inline lane_vec3 sample_texture_lanes(__global const float4 *restrict texels, lane_int first,
                                             lane_int w, lane_int h, lane_int flags, lane_float u, lane_float v)
{
    lane_int clamp_mode = (flags & CLR_TEX_CLAMP) != 0, nearest = (flags & CLR_TEX_NEAREST) != 0;
    /* Repeat: reduce uv to [0, 1) first, so that one wrap step suffices per index. */
    u = select(u - floor(u), clamp(u, 0.0f, 1.0f), clamp_mode);
    v = select(v - floor(v), clamp(v, 0.0f, 1.0f), clamp_mode);
    /* Nearest is bilinear without the half-texel shift and with zero weights. */
    lane_float shift = select((lane_float)(0.5f), (lane_float)(0.0f), nearest);
    lane_float x = u * convert_lane_float(w) - shift, y = (1.0f - v) * convert_lane_float(h) - shift;
    lane_float fx0 = floor(x), fy0 = floor(y);
    lane_float fx = select(x - fx0, (lane_float)(0.0f), nearest), fy = select(y - fy0, (lane_float)(0.0f), nearest);
    lane_int ix = convert_lane_int(fx0), iy = convert_lane_int(fy0);
    lane_int x0 = wrap_lanes(ix, w, clamp_mode), x1 = wrap_lanes(ix + 1, w, clamp_mode);
    lane_int row0 = first + wrap_lanes(iy, h, clamp_mode) * w, row1 = first + wrap_lanes(iy + 1, h, clamp_mode) * w;
    int at[4][CLR_SHADE_LANES];
    vstore_lanes(row0 + x0, 0, at[0]);
    vstore_lanes(row0 + x1, 0, at[1]);
    vstore_lanes(row1 + x0, 0, at[2]);
    vstore_lanes(row1 + x1, 0, at[3]);
    float weight[4][CLR_SHADE_LANES];
    vstore_lanes((1.0f - fx) * (1.0f - fy), 0, weight[0]);
    vstore_lanes(fx * (1.0f - fy), 0, weight[1]);
    vstore_lanes((1.0f - fx) * fy, 0, weight[2]);
    vstore_lanes(fx * fy, 0, weight[3]);
    /* Each lane blends its four texels as float4, then the channels become lane vectors. */
    float out[3][CLR_SHADE_LANES];
    for (int l = 0; l < CLR_SHADE_LANES; ++l) {
        float4 c = texels[at[0][l]] * weight[0][l] + texels[at[1][l]] * weight[1][l] +
                   texels[at[2][l]] * weight[2][l] + texels[at[3][l]] * weight[3][l];
        out[0][l] = c.x;
        out[1][l] = c.y;
        out[2][l] = c.z;
    }
    return lv(vload_lanes(0, out[0]), vload_lanes(0, out[1]), vload_lanes(0, out[2]));
}

#endif
