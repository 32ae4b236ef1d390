/* cubemap.h: cube-map lookup by hand from a float4 buffer (OpenCL has no cube images).
 *
 * A cube map of face size s is 6 * s * s float4 texels, faces in GL order
 * +X, -X, +Y, -Y, +Z, -Z, addressed by the GL cube-map table (face +X has sc = -z,
 * tc = -y, ...), each face stored bottom row (t = 1) first, as rendered. Bilinear fetches that fall off a face
 * are taken from the neighbouring face, so there are no seams at face edges.
 */
#ifndef CLR_CUBEMAP_H
#define CLR_CUBEMAP_H

#include "vecmath.h"
#include "lanes.h"

/* Major-axis face selection (ties: X before Y before Z); returns the face, sets (s, t) in [0, 1]. */
static inline int cube_face_st(float4 d, float *s, float *t)
{
    float ax = CLR_ABS(d.x), ay = CLR_ABS(d.y), az = CLR_ABS(d.z);
    int face;
    float sc, tc, ma;
    if (ax >= ay && ax >= az) {
        face = d.x >= 0.0f ? 0 : 1;
        sc = d.x >= 0.0f ? -d.z : d.z;
        tc = -d.y;
        ma = ax;
    } else if (ay >= az) {
        face = d.y >= 0.0f ? 2 : 3;
        sc = d.x;
        tc = d.y >= 0.0f ? d.z : -d.z;
        ma = ay;
    } else {
        face = d.z >= 0.0f ? 4 : 5;
        sc = d.z >= 0.0f ? d.x : -d.x;
        tc = -d.y;
        ma = az;
    }
    float inv = ma > 1e-30f ? 0.5f / ma : 0.0f;
    *s = sc * inv + 0.5f;
    *t = tc * inv + 0.5f;
    return face;
}

/* The direction through face coordinates (sc, tc) in [-1, 1] (inverse of the table). */
static inline float4 cube_face_dir(int face, float sc, float tc)
{
    switch (face) {
    case 0: return (float4)(1.0f, -tc, -sc, 0.0f);
    case 1: return (float4)(-1.0f, -tc, sc, 0.0f);
    case 2: return (float4)(sc, 1.0f, tc, 0.0f);
    case 3: return (float4)(sc, -1.0f, -tc, 0.0f);
    case 4: return (float4)(sc, -tc, 1.0f, 0.0f);
    default: return (float4)(-sc, -tc, -1.0f, 0.0f);
    }
}

/* Faces are stored as the raster stage renders them with the GL cube-face cameras:
 * pixel row 0 at the top of the view, which is face row t = size - 1. */
static inline int cube_texel_index(int face, int col, int row, int size)
{
    return (face * size + size - 1 - CLR_CLAMP(row, 0, size - 1)) * size + CLR_CLAMP(col, 0, size - 1);
}

/* Texel (col, row) of `face`, which may lie one texel off the face: then the texel of the
 * neighbouring face nearest to that texel centre's direction. */
static inline int cube_texel_across(int face, int col, int row, int size)
{
    if (col >= 0 && col < size && row >= 0 && row < size)
        return cube_texel_index(face, col, row, size);
    float inv = 2.0f / (float)size;
    float4 d = cube_face_dir(face, ((float)col + 0.5f) * inv - 1.0f, ((float)row + 0.5f) * inv - 1.0f);
    float s, t;
    int f = cube_face_st(d, &s, &t);
    return cube_texel_index(f, (int)floor_inline(s * (float)size), (int)floor_inline(t * (float)size), size);
}


static inline float4 sample_cube_bilinear(__global const float4 *restrict texels, int size, float4 d)
{
    float s, t;
    int face = cube_face_st(d, &s, &t);
    float x = s * (float)size - 0.5f, y = t * (float)size - 0.5f;
    float fx0 = floor_inline(x), fy0 = floor_inline(y);
    float fx = x - fx0, fy = y - fy0;
    int x0 = (int)fx0, y0 = (int)fy0;
    float4 c00 = texels[cube_texel_across(face, x0, y0, size)];
    float4 c10 = texels[cube_texel_across(face, x0 + 1, y0, size)];
    float4 c01 = texels[cube_texel_across(face, x0, y0 + 1, size)];
    float4 c11 = texels[cube_texel_across(face, x0 + 1, y0 + 1, size)];
    /* A tap off two edges at once lies beyond a cube corner: the average of the other
     * three taps (the GL specification's recommendation), so corners are seamless too. */
    int off_x0 = x0 < 0, off_x1 = x0 + 1 >= size, off_y0 = y0 < 0, off_y1 = y0 + 1 >= size;
    if (off_x0 && off_y0)
        c00 = (c10 + c01 + c11) / 3.0f;
    else if (off_x1 && off_y0)
        c10 = (c00 + c01 + c11) / 3.0f;
    else if (off_x0 && off_y1)
        c01 = (c00 + c10 + c11) / 3.0f;
    else if (off_x1 && off_y1)
        c11 = (c00 + c10 + c01) / 3.0f;
    return (c00 * (1.0f - fx) + c10 * fx) * (1.0f - fy) + (c01 * (1.0f - fx) + c11 * fx) * fy;
}

/* Per lane: `cube_face_st` as lane vectors (face, and s, t in [0, 1]). */
static inline lane_int cube_face_st_lanes(lane_vec3 d, lane_float *s, lane_float *t)
{
    lane_float ax = lane_abs(d.x), ay = lane_abs(d.y), az = lane_abs(d.z);
    lane_int on_x = (ax >= ay) & (ax >= az);
    lane_int on_y = ~on_x & (ay >= az);
    lane_int positive = on_x ? d.x >= 0.0f : on_y ? d.y >= 0.0f : d.z >= 0.0f;
    lane_float sc = on_x ? (positive ? -d.z : d.z) : on_y ? d.x : (positive ? d.x : -d.x);
    lane_float tc = on_y ? (positive ? d.z : -d.z) : -d.y;
    lane_float ma = on_x ? ax : on_y ? ay : az;
    lane_float inv = ma > 1e-30f ? 0.5f * lane_recip(CLR_MAX(ma, 1e-30f)) : (lane_float)(0.0f);
    *s = sc * inv + 0.5f;
    *t = tc * inv + 0.5f;
    return (on_x ? (lane_int)(0) : on_y ? (lane_int)(2) : (lane_int)(4)) + (positive ? (lane_int)(0) : (lane_int)(1));
}

/* Per lane: the index of the texel whose area direction d passes through (nearest filtering). */
static inline lane_int cube_nearest_index_lanes(int size, lane_vec3 d)
{
    lane_float s, t;
    lane_int face = cube_face_st_lanes(d, &s, &t);
    lane_int col = CLR_CLAMP(convert_lane_int(lane_floor(s * (float)size)), (lane_int)(0), (lane_int)(size - 1));
    lane_int row = CLR_CLAMP(convert_lane_int(lane_floor(t * (float)size)), (lane_int)(0), (lane_int)(size - 1));
    return (face * size + (size - 1) - row) * size + col;
}

/* Per lane: the w (stored distance) of the nearest texel towards d. */
static inline lane_float sample_cube_nearest_w_lanes(__global const float4 *restrict texels, int size, lane_vec3 d)
{
    lane_ints at = {cube_nearest_index_lanes(size, d)};
    lane_floats w;
    for (int l = 0; l < CLR_SHADE_LANES; ++l)
        w.s[l] = texels[at.s[l]].w;
    return w.v;
}

/* Per lane: the rgb of the nearest texel towards d. */
static inline lane_vec3 sample_cube_nearest_lanes(__global const float4 *restrict texels, int size, lane_vec3 d)
{
    lane_ints at = {cube_nearest_index_lanes(size, d)};
    lane_floats r, g, b;
    for (int l = 0; l < CLR_SHADE_LANES; ++l) {
        float4 c = texels[at.s[l]];
        r.s[l] = c.x;
        g.s[l] = c.y;
        b.s[l] = c.z;
    }
    return lv(r.v, g.v, b.v);
}

/* Per lane: the rgb of `sample_cube_bilinear`. Weights and texel addresses are lane
 * vectors; lanes whose taps leave their face (a texel-wide rim along each face's edges)
 * take the scalar path with its cross-face taps. Out of line on a CPU (common/target.h): in
 * shade.cl only reflective groups of the main view take it, and inlined its lane arrays grew
 * every work-item's frame (shade 0.91-0.95 x with it out of line, row 178). */
CLR_OUT_OF_LINE static inline lane_vec3 sample_cube_bilinear_lanes(__global const float4 *restrict texels, int size, lane_vec3 d)
{
    lane_float s, t;
    lane_int face = cube_face_st_lanes(d, &s, &t);
    lane_float x = s * (float)size - 0.5f, y = t * (float)size - 0.5f;
    lane_float fx0 = lane_floor(x), fy0 = lane_floor(y);
    lane_float fx = x - fx0, fy = y - fy0;
    lane_int x0 = convert_lane_int(fx0), y0 = convert_lane_int(fy0);
    lane_ints inside = {(x0 >= 0) & (x0 < size - 1) & (y0 >= 0) & (y0 < size - 1)};
    /* Faces are stored bottom row first: face row y0 + 1 is one stored row lower. */
    lane_ints at = {inside.v ? (face * size + (size - 1) - y0) * size + x0 : (lane_int)(0)};
    lane_floats w00 = {(1.0f - fx) * (1.0f - fy)}, w10 = {fx * (1.0f - fy)}, w01 = {(1.0f - fx) * fy},
                w11 = {fx * fy};
    lane_floats dx = {d.x}, dy = {d.y}, dz = {d.z};
    float4 c[CLR_SHADE_LANES];
    for (int l = 0; l < CLR_SHADE_LANES; ++l) {
        if (inside.s[l]) {
            /* Addressed from one pointer per lane: the row below is a fixed offset from it. */
            __global const float4 *restrict tap = texels + at.s[l];
            c[l] = tap[0] * w00.s[l] + tap[1] * w10.s[l] + tap[-size] * w01.s[l] + tap[1 - size] * w11.s[l];
        } else {
            c[l] = sample_cube_bilinear(texels, size, (float4)(dx.s[l], dy.s[l], dz.s[l], 0.0f));
        }
    }
    lane_vec3 blended;
    lanes_from_float4s(c, &blended.x, &blended.y, &blended.z);
    return blended;
}

#endif
