/* cubemip.cl: the mip stage, one level of a reflector's cube-map mip chain (common/cubemip.h).
 *
 * Consumes: cube_texels float4 (shade.cl, the cube faces): level 0 of every reflector's cube map
 *           cube_mips   float4: the level above `level` of the same reflector (for level >= 2)
 * Produces: cube_mips   float4: level `level` of the reflector whose cube map starts at
 *           first_texel (face size `size` at level 0), each texel the mean of the 2 x 2 texels of
 *           the same face one level up: rgb and the stored distance alike. The host launches the
 *           levels in order, 1 to cube_mip_levels(size) - 1, each after the last.
 * NDRange (level size rounded up to CLR_WG_MIP, level size, 6 faces).
 * Knobs: CLR_WG_MIP (16), CLR_MAX_CUBE_LEVELS (common/cubemip.h).
 */
#include "common/layout.h"
#include "common/vecmath.h"
#include "common/cubemip.h"

#ifndef CLR_WG_MIP
#define CLR_WG_MIP 16
#endif

__kernel __attribute__((reqd_work_group_size(CLR_WG_MIP, 1, 1)))
void build_cube_mip(__global const float4 *restrict cube_texels,
                    __global float4 *restrict cube_mips,
                    int first_texel, int size, int level)
{
    int col = get_global_id(0), row = get_global_id(1), face = get_global_id(2);
    int dst_size = size >> level;
    if (col >= dst_size)
        return;
    int src_size = 2 * dst_size;
    /* Stored rows 2 row and 2 row + 1 above are face rows 2 r' + 1 and 2 r', whichever way the
     * face is stored: the box is the same. */
    int src_first = (face * src_size + 2 * row) * src_size + 2 * col;
    float4 sum;
    if (level == 1) {
        __global const float4 *restrict src = cube_texels + first_texel + src_first;
        sum = (src[0] + src[1]) + (src[src_size] + src[src_size + 1]);
    } else {
        __global const float4 *restrict src = cube_mips + first_texel + cube_mip_offset(size, level - 1) + src_first;
        sum = (src[0] + src[1]) + (src[src_size] + src[src_size + 1]);
    }
    cube_mips[first_texel + cube_mip_offset(size, level) + (face * dst_size + row) * dst_size + col] = sum * 0.25f;
}
