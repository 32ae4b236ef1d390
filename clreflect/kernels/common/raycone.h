/* raycone.h: the footprint of a main-view pixel's reflected ray, as the full angle of a ray cone
 * (shade.cl with CLR_CUBE_TRILINEAR; the lookup level comes from it, common/cubemip.h).
 *
 * A mirror turns the cone of rays through one pixel (its angular size) and adds twice the turn
 * of the surface normal across the pixel. The normal's turn comes from the interpolated normal's
 * screen-space derivatives: within one triangle the unnormalized perspective-correct barycentrics
 * are linear in the pixel's NDC position (common/gradients.h), so the normal one pixel to the
 * right or below is the same sums stepped by one pixel's change, exact for any tessellation and
 * free of the neighbours' triangles.
 */
#ifndef CLR_RAYCONE_H
#define CLR_RAYCONE_H

#include "lanes.h"
#include "gradients.h"

/* Per lane: the reflected ray cone's full angle (radians) of the lanes showing a triangle.
 * ids: the lanes' triangles (-1 background); n_sum: their unnormalized interpolated world-space
 * normals (shade.cl's surface sums); clip: the view's clip-space vertices; width, height: the
 * view's pixels; proj_y: its clip_from_view[1][1], the cotangent of half the vertical field. */
static inline lane_float reflection_cone_lanes(lane_ints ids, lane_vec3 n_sum, __global const int4 *restrict tris,
                                               __global const float4 *restrict clip,
                                               __global const float4 *restrict nrm_world, int width, int height,
                                               float proj_y)
{
    /* One pixel right is 2 / width in NDC x, one pixel down -2 / height in NDC y. */
    lane_vec3 slope_x, slope_y;
    attribute_slopes_lanes(ids, tris, clip, nrm_world, 0, &slope_x, &slope_y);
    lane_vec3 dn_x = lv_scale(slope_x, 2.0f / (float)width), dn_y = lv_scale(slope_y, -2.0f / (float)height);
    /* The barycentrics' common scale (and sign, on back faces) cancels in the normalization. */
    lane_vec3 n = lv_normalize(n_sum);
    lane_vec3 turn_x = lv_sub(lv_normalize(lv_add(n_sum, dn_x)), n);
    lane_vec3 turn_y = lv_sub(lv_normalize(lv_add(n_sum, dn_y)), n);
    lane_float turn = lane_sqrt(CLR_MAX(lv_dot(turn_x, turn_x), lv_dot(turn_y, turn_y)));
    float pixel = 2.0f / ((float)height * proj_y);
    return (ids.v >= 0) ? pixel + 2.0f * turn : (lane_float)(0.0f);
}

#endif
