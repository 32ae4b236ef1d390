/* raycone.h: the footprint of a main-view pixel's reflected ray, as the full angle of a ray cone
 * (shade.cl with CLR_CUBE_TRILINEAR; the lookup level comes from it, common/cubemip.h).
 *
 * A mirror turns the cone of rays through one pixel (its angular size) and adds twice the turn
 * of the surface normal across the pixel. The normal's turn comes from the interpolated normal's
 * screen-space derivatives: within one triangle the unnormalized perspective-correct barycentrics
 * are linear in the pixel's NDC position (b_k = nx e_k.x + ny e_k.y + e_k.z, shade.cl's phase 2),
 * so the normal one pixel to the right or below is the same sums stepped by one pixel's change,
 * exact for any tessellation and free of the neighbours' triangles.
 */
#ifndef CLR_RAYCONE_H
#define CLR_RAYCONE_H

#include "lanes.h"

/* Per lane: the reflected ray cone's full angle (radians) of the lanes showing a triangle.
 * ids: the lanes' triangles (-1 background); n_sum: their unnormalized interpolated world-space
 * normals (shade.cl's surface sums); clip: the view's clip-space vertices; width, height: the
 * view's pixels; proj_y: its clip_from_view[1][1], the cotangent of half the vertical field. */
static inline lane_float reflection_cone_lanes(lane_ints ids, lane_vec3 n_sum, __global const int4 *restrict tris,
                                               __global const float4 *restrict clip,
                                               __global const float4 *restrict nrm_world, int width, int height,
                                               float proj_y)
{
    float step_x = 2.0f / (float)width, step_y = -2.0f / (float)height;
    lane_float zero = (lane_float)(0.0f);
    lane_vec3 dn_x = lv(zero, zero, zero), dn_y = dn_x;
    lane_int todo = ids.v >= 0;
    for (int round = 0; round < CLR_SHADE_LANES; ++round) {
        if (!lanes_any(todo))
            break;
        int id = ids.s[lanes_first(todo)];
        lane_int mine = todo & (ids.v == id);
        todo &= ~mine;
        int4 t = tris[id];
        float4 c0 = clip[t.x], c1 = clip[t.y], c2 = clip[t.z];
        float4 m0 = nrm_world[t.x], m1 = nrm_world[t.y], m2 = nrm_world[t.z];
        /* The x and y coefficients of (c_k+1 x c_k+2) over (x, y, w). */
        float e0x = c1.y * c2.w - c1.w * c2.y, e0y = c1.w * c2.x - c1.x * c2.w;
        float e1x = c2.y * c0.w - c2.w * c0.y, e1y = c2.w * c0.x - c2.x * c0.w;
        float e2x = c0.y * c1.w - c0.w * c1.y, e2y = c0.w * c1.x - c0.x * c1.w;
        float4 gx = (m0 * e0x + m1 * e1x + m2 * e2x) * step_x;
        float4 gy = (m0 * e0y + m1 * e1y + m2 * e2y) * step_y;
        dn_x = lv(mine ? (lane_float)(gx.x) : dn_x.x, mine ? (lane_float)(gx.y) : dn_x.y,
                  mine ? (lane_float)(gx.z) : dn_x.z);
        dn_y = lv(mine ? (lane_float)(gy.x) : dn_y.x, mine ? (lane_float)(gy.y) : dn_y.y,
                  mine ? (lane_float)(gy.z) : dn_y.z);
    }
    /* The barycentrics' common scale (and sign, on back faces) cancels in the normalization. */
    lane_vec3 n = lv_normalize(n_sum);
    lane_vec3 turn_x = lv_sub(lv_normalize(lv_add(n_sum, dn_x)), n);
    lane_vec3 turn_y = lv_sub(lv_normalize(lv_add(n_sum, dn_y)), n);
    lane_float turn = lane_sqrt(CLR_MAX(lv_dot(turn_x, turn_x), lv_dot(turn_y, turn_y)));
    float pixel = 2.0f / ((float)height * proj_y);
    return (ids.v >= 0) ? pixel + 2.0f * turn : zero;
}

#endif
