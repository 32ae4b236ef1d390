/* gradients.h: how vertex attributes interpolated over the lanes' triangles change across the
 * screen, exact within a triangle: for the reflected ray cones (raycone.h, the normals) and the
 * textures' uv footprints (texture.h, the uvs).
 *
 * Within a triangle the unnormalized perspective-correct barycentrics are linear in the pixel's
 * NDC position, b_k = nx e_k.x + ny e_k.y + e_k.z with e_k = c_k+1 x c_k+2 over the clip-space
 * (x, y, w) (common/shade.h's triangle rounds), so an attribute's unnormalized sum
 * A = sum_k a_k b_k changes by sum_k a_k e_k.x per unit of nx and by sum_k a_k e_k.y per unit
 * of ny: the attribute at a neighbouring pixel follows without that pixel's triangle.
 */
#ifndef CLR_GRADIENTS_H
#define CLR_GRADIENTS_H

#include "lanes.h"

/* Per lane, for the lanes showing a triangle (zero on the background, id -1): sum_k a_k e_k.x
 * (slope_x) and sum_k a_k e_k.y (slope_y) over its corners' attributes a_k: the world-space
 * normals' xyz where `normals` is not 0, else (u, v, 1) from `uvs` (1: the barycentrics' own
 * sum). One round per distinct triangle under the lanes; clip: the view's clip positions. */
static inline void attribute_slopes_lanes(lane_ints ids, __global const int4 *restrict tris,
                                          __global const float4 *restrict clip,
                                          __global const float4 *restrict normals,
                                          __global const float2 *restrict uvs, lane_vec3 *slope_x,
                                          lane_vec3 *slope_y)
{
    lane_float zero = (lane_float)(0.0f);
    lane_vec3 sx = lv(zero, zero, zero), sy = sx;
    lane_int todo = ids.v >= 0;
    __global const float *restrict uv_flat = (__global const float *)uvs;
    for (int round = 0; round < CLR_SHADE_LANES; ++round) {
        if (!lanes_any(todo))
            break;
        int id = ids.s[lanes_first(todo)];
        lane_int mine = todo & (ids.v == id);
        todo &= ~mine;
        int4 t = tris[id];
        float4 c0 = clip[t.x], c1 = clip[t.y], c2 = clip[t.z];
        float4 a0, a1, a2;
        if (normals) {
            a0 = normals[t.x];
            a1 = normals[t.y];
            a2 = normals[t.z];
        } else {
            a0 = (float4)(uv_flat[2 * t.x], uv_flat[2 * t.x + 1], 1.0f, 0.0f);
            a1 = (float4)(uv_flat[2 * t.y], uv_flat[2 * t.y + 1], 1.0f, 0.0f);
            a2 = (float4)(uv_flat[2 * t.z], uv_flat[2 * t.z + 1], 1.0f, 0.0f);
        }
        /* The x and y coefficients of e_0, e_1, e_2. */
        float e0x = c1.y * c2.w - c1.w * c2.y, e0y = c1.w * c2.x - c1.x * c2.w;
        float e1x = c2.y * c0.w - c2.w * c0.y, e1y = c2.w * c0.x - c2.x * c0.w;
        float e2x = c0.y * c1.w - c0.w * c1.y, e2y = c0.w * c1.x - c0.x * c1.w;
        float4 gx = a0 * e0x + a1 * e1x + a2 * e2x;
        float4 gy = a0 * e0y + a1 * e1y + a2 * e2y;
        sx = lv(mine ? (lane_float)(gx.x) : sx.x, mine ? (lane_float)(gx.y) : sx.y, mine ? (lane_float)(gx.z) : sx.z);
        sy = lv(mine ? (lane_float)(gy.x) : sy.x, mine ? (lane_float)(gy.y) : sy.y, mine ? (lane_float)(gy.z) : sy.z);
    }
    *slope_x = sx;
    *slope_y = sy;
}

#endif
