/* texture.h: 2D texture sampling from a float4 texel buffer (images are not portable).
 *
 * uv (0, 0) is the image's bottom-left (trimesh); texel rows run from the top. Bilinear
 * filtering interpolates between texel centres; wrapping applies per texel index.
 */
#ifndef CLR_TEXTURE_H
#define CLR_TEXTURE_H

#include "layout.h"

/* Wraps a texel index (as float, already floored) into [0, n). */
static inline int wrap_index(float i, int n, int clamp_mode)
{
    float m = clamp_mode ? clamp(i, 0.0f, (float)(n - 1)) : i - (float)n * floor(i / (float)n);
    return clamp((int)m, 0, n - 1);
}

static inline float4 texel_at(__global const float4 *restrict texels, int4 tex, int ix, int iy)
{
    return texels[tex.x + iy * tex.y + ix];
}

static inline float4 sample_texture(__global const float4 *restrict texels, int4 tex, float2 uv)
{
    int w = tex.y, h = tex.z, clamp_mode = (tex.w & CLR_TEX_CLAMP) != 0;
    float x = uv.x * (float)w, y = (1.0f - uv.y) * (float)h;
    if (tex.w & CLR_TEX_NEAREST)
        return texel_at(texels, tex, wrap_index(floor(x), w, clamp_mode),
                        wrap_index(floor(y), h, clamp_mode));
    x -= 0.5f;
    y -= 0.5f;
    float fx0 = floor(x), fy0 = floor(y);
    float fx = x - fx0, fy = y - fy0;
    int x0 = wrap_index(fx0, w, clamp_mode), x1 = wrap_index(fx0 + 1.0f, w, clamp_mode);
    int y0 = wrap_index(fy0, h, clamp_mode), y1 = wrap_index(fy0 + 1.0f, h, clamp_mode);
    float4 top = texel_at(texels, tex, x0, y0) * (1.0f - fx) + texel_at(texels, tex, x1, y0) * fx;
    float4 bottom = texel_at(texels, tex, x0, y1) * (1.0f - fx) + texel_at(texels, tex, x1, y1) * fx;
    return top * (1.0f - fy) + bottom * fy;
}

#endif
