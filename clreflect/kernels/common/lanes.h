/* lanes.h: explicit-vector "lanes" for per-pixel stages (PoCL does not vectorize across
 * work-items): one work-item handles CLR_SHADE_LANES neighbouring pixels as one vector. */
#ifndef CLR_LANES_H
#define CLR_LANES_H

#ifndef CLR_SHADE_LANES
#define CLR_SHADE_LANES 8
#endif

#define CLR_CAT_(a, b) a##b
#define CLR_CAT(a, b) CLR_CAT_(a, b)
typedef CLR_CAT(float, CLR_SHADE_LANES) lane_float;
typedef CLR_CAT(int, CLR_SHADE_LANES) lane_int;
#define vload_lanes CLR_CAT(vload, CLR_SHADE_LANES)
#define vstore_lanes CLR_CAT(vstore, CLR_SHADE_LANES)
#define convert_lane_float CLR_CAT(convert_float, CLR_SHADE_LANES)
#define convert_lane_int CLR_CAT(convert_int, CLR_SHADE_LANES)
#if CLR_SHADE_LANES == 4
#define LANE_INDEX (int4)(0, 1, 2, 3)
#elif CLR_SHADE_LANES == 8
#define LANE_INDEX (int8)(0, 1, 2, 3, 4, 5, 6, 7)
#elif CLR_SHADE_LANES == 16
#define LANE_INDEX (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)
#else
#error "CLR_SHADE_LANES must be 4, 8 or 16"
#endif

/* One world-space 3-vector per lane. */
typedef struct {
    lane_float x, y, z;
} lane_vec3;

static inline lane_vec3 lv(lane_float x, lane_float y, lane_float z)
{
    lane_vec3 r = {x, y, z};
    return r;
}
static inline lane_vec3 lv_add(lane_vec3 a, lane_vec3 b) { return lv(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline lane_vec3 lv_sub(lane_vec3 a, lane_vec3 b) { return lv(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline lane_vec3 lv_mul(lane_vec3 a, lane_vec3 b) { return lv(a.x * b.x, a.y * b.y, a.z * b.z); }
static inline lane_vec3 lv_scale(lane_vec3 a, lane_float s) { return lv(a.x * s, a.y * s, a.z * s); }
static inline lane_float lv_dot(lane_vec3 a, lane_vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline lane_vec3 lv_splat(float4 a) { return lv((lane_float)(a.x), (lane_float)(a.y), (lane_float)(a.z)); }

/* Unit vectors; zero vectors stay zero instead of becoming NaN. */
static inline lane_vec3 lv_normalize(lane_vec3 a)
{
    lane_float len2 = lv_dot(a, a);
    lane_float inv = select((lane_float)(0.0f), rsqrt(max(len2, 1e-30f)), isgreater(len2, (lane_float)(1e-30f)));
    return lv_scale(a, inv);
}

static inline lane_vec3 lv_cross(lane_vec3 a, lane_vec3 b)
{
    return lv(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

#endif
