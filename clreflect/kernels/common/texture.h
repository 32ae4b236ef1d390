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
static inline lane_int wrap_lanes(lane_int i, int n, int clamp_mode)
{
    if (clamp_mode)
        return CLR_CLAMP(i, (lane_int)(0), (lane_int)(n - 1));
    lane_int wrapped = i < 0 ? i + n : i;
    return wrapped >= n ? wrapped - n : wrapped;
}

/* u - floor(u); 0 where |u| >= 2^23 (those floats are whole) or u is not a number, so
 * that lane_floor stays within int range. */
static inline lane_float lane_fract(lane_float u)
{
    lane_int small = lane_abs(u) < 8388608.0f;
    lane_float kept = small ? u : (lane_float)(0.0f);
    return kept - lane_floor(kept);
}

/* Per lane: texture `tex` (first texel, width, height, flags; one texture for all lanes)
 * sampled at (u, v). */
static inline lane_vec3 sample_texture_lanes(__global const float4 *restrict texels, int4 tex, lane_float u,
                                             lane_float v)
{
    int clamp_mode = (tex.w & CLR_TEX_CLAMP) != 0, nearest = (tex.w & CLR_TEX_NEAREST) != 0;
    /* Repeat: reduce uv to [0, 1) first, so that one wrap step suffices per index. */
    u = clamp_mode ? CLR_CLAMP(u, 0.0f, 1.0f) : lane_fract(u);
    v = clamp_mode ? CLR_CLAMP(v, 0.0f, 1.0f) : lane_fract(v);
    /* Nearest is bilinear without the half-texel shift and with zero weights. */
    float shift = nearest ? 0.0f : 0.5f;
    lane_float x = u * (float)tex.y - shift, y = (1.0f - v) * (float)tex.z - shift;
    lane_float fx0 = lane_floor(x), fy0 = lane_floor(y);
    lane_float fx = nearest ? (lane_float)(0.0f) : x - fx0, fy = nearest ? (lane_float)(0.0f) : y - fy0;
    lane_int ix = convert_lane_int(fx0), iy = convert_lane_int(fy0);
    lane_int x0 = wrap_lanes(ix, tex.y, clamp_mode), x1 = wrap_lanes(ix + 1, tex.y, clamp_mode);
    lane_int row0 = tex.x + wrap_lanes(iy, tex.z, clamp_mode) * tex.y,
             row1 = tex.x + wrap_lanes(iy + 1, tex.z, clamp_mode) * tex.y;
    lane_ints at00 = {row0 + x0}, at10 = {row0 + x1}, at01 = {row1 + x0}, at11 = {row1 + x1};
    lane_floats w00 = {(1.0f - fx) * (1.0f - fy)}, w10 = {fx * (1.0f - fy)}, w01 = {(1.0f - fx) * fy},
                w11 = {fx * fy};
    /* Each lane blends its four texels as float4, then the channels become lane vectors. */
    lane_floats r, g, b;
    for (int l = 0; l < CLR_SHADE_LANES; ++l) {
        float4 c = texels[at00.s[l]] * w00.s[l] + texels[at10.s[l]] * w10.s[l] +
                   texels[at01.s[l]] * w01.s[l] + texels[at11.s[l]] * w11.s[l];
        r.s[l] = c.x;
        g.s[l] = c.y;
        b.s[l] = c.z;
    }
    return lv(r.v, g.v, b.v);
}

#endif
