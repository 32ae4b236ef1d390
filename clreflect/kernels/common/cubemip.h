/* cubemip.h: a rendered cube map's mip chain (cubemip.cl builds it) and the trilinear lookup
 * into it (shade.cl with CLR_CUBE_TRILINEAR).
 *
 * Level 0 of a reflector's cube map is its rendered faces in cube_texels (common/cubemap.h's
 * layout); levels 1, 2, ... halve the face size while it is even, down to 1 texel, at most
 * CLR_MAX_CUBE_LEVELS levels in all. They lie in cube_mips from the same first texel as level 0
 * in cube_texels, level after level, each in level 0's layout (6 faces, bottom row first): the
 * levels past 0 take less than a third of level 0's texels, so the chain of every reflector fits
 * its own level-0 span. Each texel of a level is the mean of the 2 x 2 texels of the same face
 * above it, so a level never mixes faces; the bilinear taps at each level cross face edges as
 * at level 0, which keeps the filtered lookup free of seams.
 */
#ifndef CLR_CUBEMIP_H
#define CLR_CUBEMIP_H

#include "cubemap.h"

/* Levels of a face of 4096 texels, the largest cube size a scene may ask for. */
#ifndef CLR_MAX_CUBE_LEVELS
#define CLR_MAX_CUBE_LEVELS 13
#endif

/* How many levels the chain of a face of `size` texels has: halvings while the size is even. */
static inline int cube_mip_levels(int size)
{
    int levels = 1;
    for (int l = 1; l < CLR_MAX_CUBE_LEVELS; ++l) {
        if ((size & 1) || size <= 1)
            break;
        size >>= 1;
        ++levels;
    }
    return levels;
}

/* The first texel of level `level` (>= 1) in cube_mips, from the reflector's first texel. */
static inline int cube_mip_offset(int size, int level)
{
    int offset = 0;
    for (int l = 1; l < CLR_MAX_CUBE_LEVELS; ++l) {
        if (l >= level)
            break;
        int s = size >> l;
        offset += 6 * s * s;
    }
    return offset;
}

/* Per lane: the level (fractional, in [0, levels - 1]) for a ray cone of full angle `cone`
 * (radians) along lookup vector d (world space, from the capture centre). A texel of a face of
 * `size` spans 2 / size on the face plane at distance 1, an angle of about
 * (2 / size) (ma / |d|)^1.5 towards d (ma its major component: the geometric mean of the radial
 * and tangential shrinking towards a face's corners). The level's texels are half the cone's
 * width: a bilinear lookup blends two texels across, so it then spans the cone once, as the
 * pixel's box filter does (a texel as wide as the cone would blur twice as wide). */
static inline lane_float cube_lod_lanes(int size, int levels, lane_vec3 d, lane_float cone)
{
    lane_float ma = CLR_MAX(CLR_MAX(lane_abs(d.x), lane_abs(d.y)), lane_abs(d.z));
    lane_float len2 = lv_dot(d, d);
    lane_float ratio2 = len2 * lane_recip(CLR_MAX(ma * ma, 1e-30f));
    lane_float half_cone_texels = CLR_MAX(cone, 1e-30f) * (0.25f * (float)size);
    lane_float lod = log2(half_cone_texels) + 0.75f * log2(CLR_MAX(ratio2, 1.0f));
    return CLR_MIN(CLR_MAX(lod, 0.0f), (float)(levels - 1));
}

/* Per lane: the trilinear lookup towards d, bilinear (seam-free) in the two levels around each
 * lane's level and blended between them. base: level 0 of the cube map (cube_texels + first
 * texel); mips: its levels 1.. (cube_mips + the same first texel). The levels run in turn, each
 * a lane-vector bilinear lookup of the lanes that weight it (mostly one or two levels). */
static inline lane_vec3 sample_cube_trilinear_lanes(__global const float4 *restrict base,
                                                    __global const float4 *restrict mips, int size,
                                                    lane_vec3 d, lane_float cone, lane_int mine)
{
    int levels = cube_mip_levels(size);
    lane_float lod = cube_lod_lanes(size, levels, d, cone);
    lane_float zero = (lane_float)(0.0f);
    lane_vec3 sum = lv(zero, zero, zero);
    for (int l = 0; l < CLR_MAX_CUBE_LEVELS; ++l) {
        if (l >= levels)
            break;
        lane_float weight = CLR_MAX(1.0f - lane_abs(lod - (float)l), 0.0f);
        lane_int used = mine & (weight > 0.0f);
        if (!lanes_any(used))
            continue;
        __global const float4 *restrict texels = l == 0 ? base : mips + cube_mip_offset(size, l);
        lane_vec3 c = sample_cube_bilinear_lanes(texels, size >> l, d);
        sum = lv_add(sum, lv_scale(c, used ? weight : zero));
    }
    return sum;
}

#endif
