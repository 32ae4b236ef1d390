/* texture.h: 2D texture sampling from a float4 texel buffer (images are not portable).
 *
 * uv (0, 0) is the image's bottom-left (trimesh); texel rows run from the top. Bilinear
 * filtering interpolates between texel centres; wrapping applies per texel index.
 */
#ifndef CLR_TEXTURE_H
#define CLR_TEXTURE_H

#include "layout.h"

static inline float4 texel_at(__global const float4 *restrict texels, int4 tex, int ix, int iy)
{
    return texels[tex.x + iy * tex.y + ix];
}

/* Texel index i (which may be -1 or n after filtering) wrapped or clamped into [0, n). */
static inline int wrap_index(int i, int n, int clamp_mode)
{
    if (clamp_mode)
        return clamp(i, 0, n - 1);
    return i < 0 ? n - 1 : (i >= n ? 0 : i);
}

static inline float4 sample_texture(__global const float4 *restrict texels, int4 tex, float2 uv)
{
    int w = tex.y, h = tex.z, clamp_mode = (tex.w & CLR_TEX_CLAMP) != 0;
    /* Repeat: reduce uv to [0, 1) first, so that one wrap step suffices per index. */
    float u = clamp_mode ? clamp(uv.x, 0.0f, 1.0f) : uv.x - floor(uv.x);
    float v = clamp_mode ? clamp(uv.y, 0.0f, 1.0f) : uv.y - floor(uv.y);
    float x = u * (float)w, y = (1.0f - v) * (float)h;
    if (tex.w & CLR_TEX_NEAREST)
        return texel_at(texels, tex, wrap_index((int)x, w, clamp_mode), wrap_index((int)y, h, clamp_mode));
    x -= 0.5f;
    y -= 0.5f;
    float fx0 = floor(x), fy0 = floor(y);
    float fx = x - fx0, fy = y - fy0;
    int x0 = wrap_index((int)fx0, w, clamp_mode), x1 = wrap_index((int)fx0 + 1, w, clamp_mode);
    int y0 = wrap_index((int)fy0, h, clamp_mode), y1 = wrap_index((int)fy0 + 1, h, clamp_mode);
    float4 top = texel_at(texels, tex, x0, y0) * (1.0f - fx) + texel_at(texels, tex, x1, y0) * fx;
    float4 bottom = texel_at(texels, tex, x0, y1) * (1.0f - fx) + texel_at(texels, tex, x1, y1) * fx;
    return top * (1.0f - fy) + bottom * fy;
}

#endif
