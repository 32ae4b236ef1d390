/* shade.h: the per-pixel maths of the shade stage (paper 1, eq. 2-10), shared by the NDRange
 * stage (shade.cl), the samples stage (samples.cl) and the streaming form of the pipeline: a
 * run of CLR_SHADE_LANES pixels of one view row, from their triangle ids to linear rgb and
 * the distance from the eye (shade_run_at; run_centres_x / run_centre_y give a run's pixel
 * centres). Only the shared tables are read here (vertices, materials, textures, cube maps);
 * where the ids come from (load_run_ids reads them from an id buffer) and where the colours go
 * is the caller's.
 * Knobs: CLR_SHADE_LANES (common/lanes.h), CLR_MAX_LIGHTS (16), CLR_MARCH_STEPS (32),
 *        CLR_MARCH_REFINE (4), CLR_HYBRID_MARCH_STEPS (16), CLR_HYBRID_MARCH_REFINE (2),
 *        CLR_CUBE_NEAREST (undefined: bilinear reflections),
 *        CLR_CUBE_TRILINEAR (defined: reflections filtered trilinearly in the cube maps' mip
 *        chains, at a level per pixel from the reflected ray cone: raycone.h, cubemip.h),
 *        CLR_TEX_TRILINEAR (defined: textures filtered in their mip chains, trilinearly or with
 *        CLR_TEX_ANISO taps, at a level per pixel from its uv footprint: texture.h),
 *        CLR_HYBRID_GAP (1.0f). lit_color is also what reflect.cl lights traced rays' hits with.
 */
#ifndef CLR_SHADE_H
#define CLR_SHADE_H

#include "layout.h"
#include "vecmath.h"
#include "lanes.h"
#include "texture.h"
#include "cubemap.h"
#ifdef CLR_CUBE_TRILINEAR
#include "cubemip.h"
#include "raycone.h"
#endif

#ifndef CLR_MAX_LIGHTS
#define CLR_MAX_LIGHTS 16
#endif
#ifndef CLR_MARCH_STEPS
#define CLR_MARCH_STEPS 32
#endif
#ifndef CLR_MARCH_REFINE
#define CLR_MARCH_REFINE 4
#endif
/* Hybrid's march only has to end on the right triangle (reflect.cl verifies it against the
 * ray), not on the surface: fewer steps and refinements than depth's. */
#ifndef CLR_HYBRID_MARCH_STEPS
#define CLR_HYBRID_MARCH_STEPS 16
#endif
#ifndef CLR_HYBRID_MARCH_REFINE
#define CLR_HYBRID_MARCH_REFINE 2
#endif
/* The hybrid method traces where a march's refined crossing leaves a gap wider than this many
 * march steps. */
#ifndef CLR_HYBRID_GAP
#define CLR_HYBRID_GAP 1.0f
#endif
/* The march covers this multiple of the distance to the box proxy's exit. */
#define CLR_MARCH_REACH 1.5f

/* Direction denominators below this are replaced, so no lookup relies on x/0 = inf. */
#define CLR_DIR_EPS 1e-6f

#ifndef CLR_CUBE_TRILINEAR
static inline lane_vec3 sample_reflection_lanes(__global const float4 *restrict texels, int size, lane_vec3 d)
{
#ifdef CLR_CUBE_NEAREST
    return sample_cube_nearest_lanes(texels, size, d);
#else
    return sample_cube_bilinear_lanes(texels, size, d);
#endif
}
#endif

/* x^n for x in [0, 1]: square-and-multiply for whole n (exact to a few ulps, and several
 * times faster than pow() on PoCL), else exp2(n log2 x). */
#define CLR_POW_BITS 13
static inline lane_float spec_pow(lane_float x, float n)
{
    if (n >= (float)(1 << CLR_POW_BITS) || n != floor_inline(n))
        return exp2(n * log2(CLR_MAX(x, 1e-30f)));
    lane_float result = (lane_float)(1.0f), square = x;
    for (int e = (int)n; e != 0; e >>= 1) {
        if (e & 1)
            result *= square;
        square *= square;
    }
    return result;
}

/* Light i's unit direction from p (*l) and N.L: the diffuse half of eq. 2-7's sum. */
static inline lane_float light_cosine(lane_vec3 p, lane_vec3 n, __global const float4 *restrict lights, int i,
                                      lane_vec3 *l)
{
    *l = lv_normalize(lv_sub(lv_splat(lights[1 + 2 * i]), p));
    return lv_dot(n, *l);
}

/* Eq. 2-7 per lane, for one material (specular colour C_s, shininess n, Blinn or Phong):
 * C_lit = max(emissive, C_a I_a + sum(C_d I_d max(N.L, 0) + specular)). */
static inline lane_vec3 lit_color(lane_vec3 p, lane_vec3 n, lane_vec3 v, lane_vec3 base, lane_vec3 emissive,
                                  float4 specular, float shininess, int blinn,
                                  __global const float4 *restrict lights, int num_lights)
{
    lane_vec3 sum = lv_mul(base, lv_splat(lights[0]));
    /* Matte materials (C_s = 0, walls and floors mostly) skip the specular power entirely. */
    int shiny = specular.x != 0.0f || specular.y != 0.0f || specular.z != 0.0f;
    if (!shiny) {
        /* The shiny loop below without its specular term, in a loop of its own: fewer vectors
         * live across its iterations. */
        for (int i = 0; i < CLR_MAX_LIGHTS; ++i) {
            if (i >= num_lights)
                break;
            lane_vec3 l;
            lane_float ndl = light_cosine(p, n, lights, i, &l);
            lane_vec3 term = lv_scale(base, ndl > 0.0f ? ndl : (lane_float)(0.0f));
            sum = lv_add(sum, lv_mul(lv_splat(lights[2 + 2 * i]), term));
        }
        return lv(CLR_MAX(emissive.x, sum.x), CLR_MAX(emissive.y, sum.y), CLR_MAX(emissive.z, sum.z));
    }
    /* Phong's R = (-V) - 2N((-V).N) mirrors the view vector to meet L (Blinn uses N.H). */
    lane_vec3 r = v;
    if (!blinn)
        r = lv_sub(lv_scale(n, 2.0f * lv_dot(n, v)), v);
    for (int i = 0; i < CLR_MAX_LIGHTS; ++i) {
        if (i >= num_lights)
            break;
        /* Only the side facing the light (N.L > 0) receives it, diffuse and specular. */
        lane_vec3 l;
        lane_float ndl = light_cosine(p, n, lights, i, &l);
        lane_int lit = ndl > 0.0f;
        lane_vec3 term = lv_scale(base, lit ? ndl : (lane_float)(0.0f));
        lane_float cos_spec = blinn ? lv_dot(n, lv_normalize(lv_add(l, v))) : lv_dot(r, l);
        lane_float spec = spec_pow(CLR_MAX(cos_spec, 0.0f), shininess);
        term = lv_add(term, lv_scale(lv_splat(specular), lit ? spec : (lane_float)(0.0f)));
        sum = lv_add(sum, lv_mul(lv_splat(lights[2 + 2 * i]), term));
    }
    return lv(CLR_MAX(emissive.x, sum.x), CLR_MAX(emissive.y, sum.y), CLR_MAX(emissive.z, sum.z));
}

/* Per lane, from world point p to the eye: the unit vector *v (0 where p is the eye) and the
 * distance (1 / eye.w, the far plane's reciprocal, where nothing was hit), both from one
 * reciprocal square root. */
static inline lane_float eye_distance_lanes(lane_vec3 p, float4 eye, lane_int hit, lane_vec3 *v)
{
    lane_vec3 to_eye = lv_sub(lv_splat(eye), p);
    lane_float eye_len2 = lv_dot(to_eye, to_eye);
    lane_float inv_eye_len = lane_rsqrt(CLR_MAX(eye_len2, 1e-30f));
    *v = lv_scale(to_eye, eye_len2 > 1e-30f ? inv_eye_len : (lane_float)(0.0f));
    return hit ? eye_len2 * inv_eye_len : (lane_float)(1.0f / eye.w);
}

/* Per component of r: |r| below CLR_DIR_EPS replaced by +-CLR_DIR_EPS. */
static inline lane_float dir_away_from_zero(lane_float r)
{
    return lane_abs(r) < CLR_DIR_EPS ? (r < 0.0f ? (lane_float)(-CLR_DIR_EPS) : (lane_float)(CLR_DIR_EPS)) : r;
}

/* Per lane: the exit distance along r from b inside the AABB [lo, hi] (world space); for b
 * outside the box it is <= 0 unless the ray faces the box. */
static inline lane_float box_exit_lanes(lane_vec3 b, lane_vec3 r, float4 lo, float4 hi)
{
    lane_vec3 rs = lv(dir_away_from_zero(r.x), dir_away_from_zero(r.y), dir_away_from_zero(r.z));
    lane_float tx = ((rs.x > 0.0f ? (lane_float)(hi.x) : (lane_float)(lo.x)) - b.x) * lane_recip(rs.x);
    lane_float ty = ((rs.y > 0.0f ? (lane_float)(hi.y) : (lane_float)(lo.y)) - b.y) * lane_recip(rs.y);
    lane_float tz = ((rs.z > 0.0f ? (lane_float)(hi.z) : (lane_float)(lo.z)) - b.z) * lane_recip(rs.z);
    return CLR_MIN(CLR_MIN(tx, ty), tz);
}

/* Per lane: |d| minus the distance stored in the cube map towards d (both from the capture
 * centre): < 0 in front of the environment. */
static inline lane_float march_gap_lanes(__global const float4 *restrict texels, int size, lane_vec3 d)
{
    return lane_sqrt(lv_dot(d, d)) - sample_cube_nearest_w_lanes(texels, size, d);
}

/* The depth method's cube-map lookup vector (docs/reflections.md) of the lanes in `mine`, all on one
 * object, for reflection direction r at world point b: march b + t r through the stored
 * distances to past the box proxy's exit (geometry on the box itself must be crossed despite
 * texel quantization), then refine each lane's first crossing with the secant method. The
 * lanes march together; lanes without a crossing take the box proxy's answer (or the
 * direction alone if b is outside the box) and are counted. Lanes outside `mine` get a
 * fixed direction. */
static inline lane_vec3 depth_lookup_lanes(lane_vec3 b, lane_vec3 r, lane_int mine, int steps, int refine,
                                           __global const float4 *restrict obj,
                                           __global const float4 *restrict texels, int size,
                                           __global int *restrict stats, lane_int *unanswered)
{
    /* k / steps as k times a reciprocal: exact, as the division, for steps a power of two. */
    float inv_steps = 1.0f / (float)steps;
    lane_float zero = (lane_float)(0.0f), one = (lane_float)(1.0f);
    lane_float t_box = box_exit_lanes(b, r, obj[CLR_OBJ_BOX_MIN], obj[CLR_OBJ_BOX_MAX]);
    /* Other lanes march in place at (1, 0, 0), so that every tap stays finite. */
    lane_vec3 from_probe = lv_sub(b, lv_splat(obj[CLR_OBJ_PROBE]));
    from_probe = lv(mine ? from_probe.x : one, mine ? from_probe.y : zero, mine ? from_probe.z : zero);
    lane_vec3 ray = lv(mine ? r.x : zero, mine ? r.y : zero, mine ? r.z : zero);
    lane_float t_end = mine ? CLR_MARCH_REACH * CLR_MAX(t_box, 0.0f) : zero;
    lane_float t_prev = zero, g_prev = march_gap_lanes(texels, size, from_probe);
    lane_float t_lo = zero, g_lo = zero, t_hi = zero, g_hi = zero;
    lane_int found = ~mine;
    for (int k = 1; k <= steps; ++k) {
        if (lanes_all(found))
            break;
        lane_float t = t_end * ((float)k * inv_steps);
        lane_float g = march_gap_lanes(texels, size, lv_add(from_probe, lv_scale(ray, t)));
        lane_int crossing = ~found & (g >= 0.0f) & (g_prev < 0.0f);
        t_lo = crossing ? t_prev : t_lo;
        g_lo = crossing ? g_prev : g_lo;
        t_hi = crossing ? t : t_hi;
        g_hi = crossing ? g : g_hi;
        found |= crossing;
        t_prev = t;
        g_prev = g;
    }
    lane_int crossed = found & mine;
    if (lanes_any(crossed)) {
        for (int j = 0; j < refine; ++j) {
            lane_float t_mid = crossed ? t_lo + (t_hi - t_lo) * (g_lo / (g_lo - g_hi)) : zero;
            lane_float g_mid = march_gap_lanes(texels, size, lv_add(from_probe, lv_scale(ray, t_mid)));
            lane_int below = g_mid < 0.0f;
            t_lo = below ? t_mid : t_lo;
            g_lo = below ? g_mid : g_lo;
            t_hi = below ? t_hi : t_mid;
            g_hi = below ? g_hi : g_mid;
        }
    }
    lane_int escaped = mine & ~crossed;
    if (lanes_any(escaped))
        atomic_add(stats + CLR_STAT_DEPTH_ESCAPE, lanes_set(escaped));
    /* Regula falsi converges from one side only: keep the end nearer the surface. */
    lane_int lo_nearer = lane_abs(g_lo) < lane_abs(g_hi);
    lane_float t_hit = crossed ? (lo_nearer ? t_lo : t_hi) : t_box;
    /* A crossing whose gap stays wide is a jump in the stored distances (the ray passes behind
     * what B' sees), not a surface: there, as where the march escapes, the map has no answer. */
    lane_float gap = lane_abs(lo_nearer ? g_lo : g_hi);
    lane_int jump = crossed & (gap > CLR_HYBRID_GAP * (t_end * inv_steps));
    *unanswered = mine & (escaped | jump);
    lane_int along = crossed | (t_box > 0.0f);
    lane_vec3 d = lv_add(lv(along ? from_probe.x : zero, along ? from_probe.y : zero, along ? from_probe.z : zero),
                         lv_scale(ray, along ? t_hit : one));
    return lv(mine ? d.x : one, mine ? d.y : zero, mine ? d.z : zero);
}

/* The cube-map lookup vector (docs/reflections.md) of the lanes in `mine`, all on one object whose
 * method needs no march (classic, paper, sphere, box), for the view direction v and unit
 * normal n at world point b. Proxy misses fall back to the reflection direction R and are
 * counted; lanes outside `mine` get a fixed direction. */
static inline lane_vec3 reflection_lookup_lanes(int method, lane_vec3 b, lane_vec3 n, lane_vec3 v, lane_int mine,
                                                __global const float4 *restrict obj,
                                                __global const float4 *restrict view_rows,
                                                __global int *restrict stats)
{
    lane_float zero = (lane_float)(0.0f), one = (lane_float)(1.0f);
    lane_vec3 r = lv_sub(lv_scale(n, 2.0f * lv_dot(n, v)), v);
    float4 probe = obj[CLR_OBJ_PROBE];
    lane_vec3 from_probe = lv_sub(b, lv_splat(probe));
    lane_float t = zero;
    lane_int miss = (lane_int)(0);
    if (method == CLR_METHOD_CLASSIC) {
        /* Eq. 8-9 literally: R from the view-space position and normal, T = R V^-1. */
        lane_vec3 rows[3] = {lv_splat(view_rows[0]), lv_splat(view_rows[1]), lv_splat(view_rows[2])};
        lane_vec3 p_view = lv(lv_dot(rows[0], b) + view_rows[0].w, lv_dot(rows[1], b) + view_rows[1].w,
                              lv_dot(rows[2], b) + view_rows[2].w);
        lane_vec3 n_view = lv(lv_dot(rows[0], n), lv_dot(rows[1], n), lv_dot(rows[2], n));
        lane_vec3 e = lv_normalize(p_view);
        lane_vec3 r_view = lv_sub(e, lv_scale(n_view, 2.0f * lv_dot(e, n_view)));
        from_probe = lv_add(lv_add(lv_scale(rows[0], r_view.x), lv_scale(rows[1], r_view.y)),
                            lv_scale(rows[2], r_view.z));
    } else if (method == CLR_METHOD_PAPER) {
        /* Eq. 10 read as lookup = (B - B') + h R: the surface point's offset from the
         * capture centre plus the reflected ray carried to the environment distance h. */
        t = (lane_float)(probe.w);
    } else if (method == CLR_METHOD_SPHERE) {
        lane_float bl = lv_dot(r, from_probe);
        lane_float disc = bl * bl - (lv_dot(from_probe, from_probe) - probe.w * probe.w);
        miss = mine & (disc < 0.0f);
        t = lane_sqrt(CLR_MAX(disc, 0.0f)) - bl;
        if (lanes_any(miss))
            atomic_add(stats + CLR_STAT_SPHERE_MISS, lanes_set(miss));
    } else {
        t = box_exit_lanes(b, r, obj[CLR_OBJ_BOX_MIN], obj[CLR_OBJ_BOX_MAX]);
        miss = mine & (t <= 0.0f);
        if (lanes_any(miss))
            atomic_add(stats + CLR_STAT_BOX_MISS, lanes_set(miss));
    }
    /* lookup = from_probe + t R, or R alone where the proxy was missed. */
    from_probe = lv(miss ? zero : from_probe.x, miss ? zero : from_probe.y, miss ? zero : from_probe.z);
    lane_vec3 d = lv_add(from_probe, lv_scale(r, miss ? one : t));
    return lv(mine ? d.x : one, mine ? d.y : zero, mine ? d.z : zero);
}

/* The phases below are called once each, so that the compiler inlines them (a call would spill
 * every lane vector live across it); always_inline is not used: forced inlining of restrict
 * parameters emits alias-scope intrinsics that oclgrind cannot run. */
#define CLR_PHASE static inline

/* What the triangle rounds leave for the object rounds: per lane the unnormalized
 * barycentrics' sum and the world position, normal and uv they weight, the lane's object;
 * per group the first object, whether all lanes show it, and whether any shows the background. */
typedef struct {
    lane_vec3 p_sum, n_sum;
    lane_float b_sum, u_sum, v_sum;
    lane_ints objs;
    int obj_first, one_object, background;
#ifdef CLR_CUBE_TRILINEAR
    /* The main view's reflected ray cones (raycone.h), set after the triangle rounds. */
    lane_float cone;
#endif
#ifdef CLR_TEX_TRILINEAR
    /* The lanes' uv footprints (texture.h), set after the triangle rounds. */
    uv_gradients uv_grad;
#endif
} surface_sums;

/* Where this group's pixels and those of the run CLR_PREFETCH_AHEAD work-items on lie. */
typedef struct {
    int x0, y, row, num_lanes;
} run_place;

/* Phase 1: the triangle ids of run `at`'s lanes from src[offset + the run's first pixel] (-1
 * beyond the run); a whole run at a multiple of CLR_SHADE_LANES ints as one vector load
 * (lane-by-lane stores reloaded as a vector would wait for the store buffer). */
CLR_PHASE lane_ints load_run_ids(__global const int *restrict src, int offset, run_place at)
{
    lane_ints ids;
    if (at.num_lanes == CLR_SHADE_LANES && ((offset + at.row + at.x0) & (CLR_SHADE_LANES - 1)) == 0) {
        ids.v = *(__global const lane_int *)(src + offset + at.row + at.x0);
    } else {
        for (int l = 0; l < CLR_SHADE_LANES; ++l)
            ids.s[l] = l < at.num_lanes ? src[offset + at.row + at.x0 + l] : -1;
    }
    return ids;
}

/* One triangle round: triangle `id`'s corners, and in the lanes of `mine` its unnormalized
 * perspective-correct barycentrics at (nx, ny) and the attributes they weight, added to `sums`.
 * Called once (triangle_rounds' loop), so that it is inlined: a call kept the sums in memory and
 * the selects of an all-lanes `mine`. */
static inline void triangle_round(surface_sums *sums, int id, lane_int mine, lane_float nx, lane_float ny,
                                  __global const int4 *restrict tris, __global const float4 *restrict clip,
                                  __global const float4 *restrict pos_world, __global const float4 *restrict nrm_world,
                                  __global const float2 *restrict uvs)
{
    int4 t = tris[id];
    float4 c0 = clip[t.x], c1 = clip[t.y], c2 = clip[t.z];
    float4 w0 = pos_world[t.x], w1 = pos_world[t.y], w2 = pos_world[t.z];
    float4 m0 = nrm_world[t.x], m1 = nrm_world[t.y], m2 = nrm_world[t.z];
    /* The uvs as single floats, which the lane multiply-adds take straight from memory (a
     * float2 is loaded whole and each half then moved into the lanes by a shuffle). */
    __global const float *restrict uv_flat = (__global const float *)uvs;
    float u0 = uv_flat[2 * t.x], u1 = uv_flat[2 * t.y], u2 = uv_flat[2 * t.z];
    float v0 = uv_flat[2 * t.x + 1], v1 = uv_flat[2 * t.y + 1], v2 = uv_flat[2 * t.z + 1];
    /* (c_k+1 x c_k+2) over (x, y, w); its y and w parts fold with the row's ny. */
    float4 e0 = (float4)(c1.y * c2.w - c1.w * c2.y, c1.w * c2.x - c1.x * c2.w, c1.x * c2.y - c1.y * c2.x, 0.0f);
    float4 e1 = (float4)(c2.y * c0.w - c2.w * c0.y, c2.w * c0.x - c2.x * c0.w, c2.x * c0.y - c2.y * c0.x, 0.0f);
    float4 e2 = (float4)(c0.y * c1.w - c0.w * c1.y, c0.w * c1.x - c0.x * c1.w, c0.x * c1.y - c0.y * c1.x, 0.0f);
    lane_float b0 = nx * e0.x + (e0.y * ny + e0.z), b1 = nx * e1.x + (e1.y * ny + e1.z),
               b2 = nx * e2.x + (e2.y * ny + e2.z);
    lane_vec3 p = sums->p_sum, n = sums->n_sum;
    sums->p_sum = lv(mine ? b0 * w0.x + b1 * w1.x + b2 * w2.x : p.x,
                     mine ? b0 * w0.y + b1 * w1.y + b2 * w2.y : p.y,
                     mine ? b0 * w0.z + b1 * w1.z + b2 * w2.z : p.z);
    sums->n_sum = lv(mine ? b0 * m0.x + b1 * m1.x + b2 * m2.x : n.x,
                     mine ? b0 * m0.y + b1 * m1.y + b2 * m2.y : n.y,
                     mine ? b0 * m0.z + b1 * m1.z + b2 * m2.z : n.z);
    sums->u_sum = mine ? b0 * u0 + b1 * u1 + b2 * u2 : sums->u_sum;
    sums->v_sum = mine ? b0 * v0 + b1 * v1 + b2 * v2 : sums->v_sum;
    sums->b_sum = mine ? b0 + b1 + b2 : sums->b_sum;
    sums->objs.v = mine ? (lane_int)(t.w) : sums->objs.v;
    sums->obj_first = sums->obj_first < 0 ? t.w : sums->obj_first;
    sums->one_object &= t.w == sums->obj_first;
}

/* Phase 2: per distinct triangle under the lanes (one for large triangles, several at small
 * ones and edges) its corners loaded once, and in its lanes the perspective-correct
 * barycentrics from the clip-space vertices (Olano-Greer: b_k ~ (c_k+1 x c_k+2) . (nx, ny, 1)
 * with c = (x, y, w), exact for clipped pieces too), left unnormalized, and the attributes
 * they weight: world position and normal, uv. A run of background lanes (id -1) reads no
 * geometry: a cube face does not get its reflector's clip positions (vertex.cl skips a
 * view's excluded object), so any fixed triangle could be one whose corners this view never
 * wrote; those lanes take the group's first object and are masked later.
 * The rounds are the lanes after lane 0 where a run of one id starts: a row crosses a triangle
 * once, so the runs are its distinct triangles (one split by an occluder is taken twice, with
 * the same result). Rounds go from start to start without waiting on the previous round, so
 * that the rounds of small triangles overlap. The first round takes lane 0's triangle into
 * every lane, without waiting for the starts: each later run's round replaces its own lanes,
 * and background lanes keep the first triangle's sums, which nothing shown reads (their colour
 * is the background's, their distance 1/far, their texture taps and reflections are their own
 * lanes'). A group under one triangle (most) so takes one round and no further step. (nx, ny):
 * each lane's shading position in NDC (one ny for a row of pixel centres). */
CLR_PHASE surface_sums triangle_rounds(lane_ints ids, lane_float nx, lane_float ny, __global const int4 *restrict tris,
                                       __global const float4 *restrict clip, __global const float4 *restrict pos_world,
                                       __global const float4 *restrict nrm_world, __global const float2 *restrict uvs)
{
    int starts = lanes_bits(ids.v != lanes_shift_up(ids.v)) & ~1;
    lane_float zero = (lane_float)(0.0f);
    surface_sums sums;
    sums.p_sum = lv(zero, zero, zero);
    sums.n_sum = sums.p_sum;
    sums.b_sum = zero;
    sums.u_sum = zero;
    sums.v_sum = zero;
    sums.objs.v = (lane_int)(0);
    sums.obj_first = -1;
    sums.one_object = 1;
    sums.background = 0;
    lane_int mine = (lane_int)(-1);
    int first = 0;
    for (int round = 0; round < CLR_SHADE_LANES; ++round) {
        int id = ids.s[first];
        if (id < 0) {
            sums.background = 1;
        } else {
            triangle_round(&sums, id, mine, nx, ny, tris, clip, pos_world, nrm_world, uvs);
        }
        if (starts == 0)
            break;
        first = lowest_bit(starts);
        starts &= starts - 1;
        mine = ids.v == ids.s[first];
    }
    if (sums.background) {
        sums.obj_first = CLR_MAX(sums.obj_first, 0);
        sums.objs.v = ids.v >= 0 ? sums.objs.v : (lane_int)(sums.obj_first);
    }
    return sums;
}

/* Phase 3: per distinct object under the lanes (mostly one, which needs no selects), with its
 * material as uniform values: C_lit from its material and textures (the colour texture
 * multiplies C_d, the emissive texture replaces C_emissive), for the main view mixed with its
 * cube map where it is reflective (paper section 3), selected into its lanes. Sets each lane's
 * distance from the eye (1/far where nothing was hit). */
CLR_PHASE lane_vec3 object_rounds(surface_sums *sums, lane_ints ids, lane_floats *dist,
                                  __global const float4 *restrict objects, __global const int4 *restrict object_flags,
                                  __global const float4 *restrict view_rows, __global const float4 *restrict lights,
                                  int num_lights, __global const int4 *restrict tex_table,
                                  __global const float4 *restrict texels, __global const float4 *restrict tex_mips,
                                  __global const float4 *restrict cube_texels,
                                  __global const float4 *restrict cube_mips, __global int *restrict stats, int reflect,
                                  lane_int *traced)
{
    __global const float4 *restrict rot = view_rows + CLR_VIEW_VIEW_FROM_WORLD;
    float4 eye = view_rows[CLR_VIEW_EYE];
    lane_int hit = ids.v >= 0;
    lane_float inv_sum = lane_recip(hit ? sums->b_sum : (lane_float)(1.0f));
    lane_float tex_u = sums->u_sum * inv_sum, tex_v = sums->v_sum * inv_sum;
    lane_floats tex_us = {tex_u}, tex_vs = {tex_v};
    /* Two-sided objects light their back faces (seen from the eye) with the flipped normal. The
     * barycentrics' sum is the clip-space determinant over w (w > 0 in the view): negative
     * exactly where setup would cull a back face. */
    lane_int back = sums->b_sum < 0.0f;
    int one_object = sums->one_object;
    lane_float zero = (lane_float)(0.0f), one = (lane_float)(1.0f);
    lane_vec3 color = lv(zero, zero, zero);
    lane_int todo_objects = (lane_int)(-1);
    int first_object = 0;
    for (int round = 0; round < CLR_SHADE_LANES; ++round) {
        int obj = one_object ? sums->obj_first : sums->objs.s[first_object];
        lane_int mine = one_object ? (lane_int)(-1) : todo_objects & (sums->objs.v == obj);
        todo_objects &= ~mine;
        __global const float4 *restrict rows = objects + obj * CLR_OBJ_ROWS;
        int4 flags = object_flags[obj * CLR_OFL_ROWS + CLR_OFL_SHADING];
        float4 c = rows[CLR_OBJ_COLOR], e = rows[CLR_OBJ_EMISSIVE];
        lane_vec3 base = lv_splat(c), emissive = lv_splat(e);
        /* Other objects' lanes sample at this object's first lane instead, so that a run of
         * this object's texels is not broken by uvs of another texture. */
        lane_float obj_u = tex_u, obj_v = tex_v;
        if (!one_object) {
            obj_u = mine ? tex_u : (lane_float)(tex_us.s[first_object]);
            obj_v = mine ? tex_v : (lane_float)(tex_vs.s[first_object]);
        }
#ifdef CLR_TEX_TRILINEAR
        lane_int textured = mine & hit;
        if (flags.z >= 0)
            base = lv_mul(base, sample_texture_trilinear_lanes(texels, tex_mips, tex_table[flags.z], obj_u, obj_v,
                                                               sums->uv_grad, textured));
        if (flags.w >= 0)
            emissive = sample_texture_trilinear_lanes(texels, tex_mips, tex_table[flags.w], obj_u, obj_v,
                                                      sums->uv_grad, textured);
#else
        if (flags.z >= 0)
            base = lv_mul(base, sample_texture_lanes(texels, tex_table[flags.z], obj_u, obj_v));
        if (flags.w >= 0)
            emissive = sample_texture_lanes(texels, tex_table[flags.w], obj_u, obj_v);
#endif
        /* Position, normal and the unit vector to the eye only after the texture calls, which
         * spill every vector live across them (redone per object where there are several). The
         * vector to the eye and the distance come from one reciprocal square root. */
        lane_vec3 p = lv_scale(sums->p_sum, inv_sum);
        lane_vec3 n = lv_normalize(lv_scale(sums->n_sum, inv_sum));
        lane_vec3 v;
        dist->v = eye_distance_lanes(p, eye, hit, &v);
        lane_vec3 n_obj = flags.y == CLR_CULL_NONE ? lv_scale(n, back ? -one : one) : n;
        lane_vec3 lit = lit_color(p, n_obj, v, base, emissive, rows[CLR_OBJ_SPECULAR], c.w,
                                  flags.x == CLR_SPECULAR_BLINN, lights, num_lights);
        int4 cube = object_flags[obj * CLR_OFL_ROWS + CLR_OFL_CUBE];
        if (reflect && cube.x >= 0) {
            lane_int shown = mine & hit;
            __global const float4 *restrict cube_map = cube_texels + cube.w;
            lane_int unanswered = (lane_int)(0);
            int hybrid = cube.y == CLR_METHOD_HYBRID;
            lane_vec3 d = cube.y == CLR_METHOD_DEPTH || hybrid
                              ? depth_lookup_lanes(p, lv_sub(lv_scale(n_obj, 2.0f * lv_dot(n_obj, v)), v), shown,
                                                   hybrid ? CLR_HYBRID_MARCH_STEPS : CLR_MARCH_STEPS,
                                                   hybrid ? CLR_HYBRID_MARCH_REFINE : CLR_MARCH_REFINE, rows,
                                                   cube_map, cube.z, stats, &unanswered)
                              : reflection_lookup_lanes(cube.y, p, n_obj, v, shown, rows, rot, stats);
            /* A hybrid reflector's rays may hit itself where it is not convex, which its own
             * cube map leaves out: then the march answers none of its lanes. */
            int convex = object_flags[obj * CLR_OFL_ROWS + CLR_OFL_TRACE].x;
            unanswered = hybrid ? (convex ? unanswered : shown) : (lane_int)(0);
            if (hybrid && traced) {
                /* Every shown lane goes to reflect.cl, which mixes in its colour (shade leaves
                 * C_lit alone): a lane the march answered names the texel it stopped at, whose
                 * triangle in the cube faces reflect.cl tests against the ray; the others are
                 * traversed. */
                lane_int hint = cube_nearest_index_lanes(cube.z, d) + (cube.w + CLR_TRACE_HINT);
                *traced = unanswered ? (lane_int)(CLR_TRACE_RAY) : (shown ? hint : *traced);
            } else {
                /* The depth method keeps its box-proxy fallback. Where nothing is traced (the
                 * samples stage's extra samples), hybrid's lanes the map cannot answer keep
                 * C_lit alone. */
#ifdef CLR_CUBE_TRILINEAR
                lane_vec3 c_refl =
                    sample_cube_trilinear_lanes(cube_map, cube_mips + cube.w, cube.z, d, sums->cone, shown);
#else
                lane_vec3 c_refl = sample_reflection_lanes(cube_map, cube.z, d);
#endif
                lane_float k = unanswered ? (lane_float)(0.0f) : (lane_float)(e.w);
                lit = lv(lit.x * (1.0f - k) + c_refl.x * k, lit.y * (1.0f - k) + c_refl.y * k,
                         lit.z * (1.0f - k) + c_refl.z * k);
            }
        }
        /* Traced and hybrid reflectors' pixels are counted; a traced one's all go to a ray. */
        if (traced && reflect && e.w > 0.0f && (cube.y == CLR_METHOD_TRACED || cube.y == CLR_METHOD_HYBRID)) {
            lane_int shown = mine & hit;
            if (lanes_any(shown))
                atomic_add(stats + CLR_STAT_TRACE_CANDIDATES, lanes_set(shown));
            if (cube.y == CLR_METHOD_TRACED)
                *traced = shown ? (lane_int)(CLR_TRACE_RAY) : *traced;
        }
        if (one_object)
            return lit;
        color = lv(mine ? lit.x : color.x, mine ? lit.y : color.y, mine ? lit.z : color.z);
        if (!lanes_any(todo_objects))
            break;
        first_object = lanes_first(todo_objects);
    }
    return color;
}

/* Phase 4, for the few groups that have such lanes: the static environment seen through each
 * background pixel (black without one), lane by lane. */
CLR_PHASE void background_lanes(lane_ints ids, lane_float nx, lane_float ny, int num_lanes,
                                __global const float4 *restrict view_rows, __global const float4 *restrict env_texels,
                                int env_size, lane_floats *c_r, lane_floats *c_g, lane_floats *c_b)
{
    __global const float4 *restrict rot = view_rows + CLR_VIEW_VIEW_FROM_WORLD;
    float4 proj = view_rows[CLR_VIEW_PROJ];
    lane_floats ndc_x = {nx}, ndc_y = {ny};
    for (int l = 0; l < CLR_SHADE_LANES; ++l) {
        if (l >= num_lanes)
            break;
        if (ids.s[l] >= 0)
            continue;
        float4 ray = normalize3(rot[0] * (ndc_x.s[l] / proj.x) + rot[1] * (ndc_y.s[l] / proj.y) - rot[2]);
        float4 c = env_size > 0 ? sample_cube_bilinear(env_texels, env_size, ray) : (float4)(0.0f);
        c_r->s[l] = c.x;
        c_g->s[l] = c.y;
        c_b->s[l] = c.z;
    }
}

/* One run of lanes, pixels (at.x0 + l, at.y) of a view of size `size` whose rows are
 * view_rows and whose clip positions are clip, from their triangle ids to linear rgb and the
 * distance from the eye, each lane shaded at its own NDC position (nx, ny) for a part of its
 * pixel `footprint` pixels across (1: the whole pixel; the reflected ray cone and the uv
 * footprint scale with it): phases 2-4.
 * `traced` (zeroed by the caller) gets the trace_flag of the lanes whose reflection reflect.cl
 * traces (their colour is C_lit alone): CLR_TRACE_RAY for every pixel of a traced reflector
 * and those a hybrid one's cube map cannot answer, CLR_TRACE_HINT + the cube-map texel the
 * march stopped at for a hybrid one's others; 0 where the caller traces nothing (the samples
 * stage's extra samples), which then counts nothing either.
 * colors == 0 (a view whose colours nothing reads: the cube faces of a hybrid reflector, whose
 * march reads their distances and whose hints their ids): phase 2 and each lane's distance
 * from the eye alone, as object_rounds computes it (eye_distance_lanes); rgb 0. One function
 * for both, so that the triangle rounds have one call site and are inlined. */
CLR_PHASE void shade_run_at(lane_ints ids, run_place at, int4 size, lane_float nx, lane_float ny,
                            lane_float footprint, __global const float4 *restrict view_rows,
                            __global const int4 *restrict tris, __global const float4 *restrict clip,
                            __global const float4 *restrict pos_world, __global const float4 *restrict nrm_world,
                            __global const float2 *restrict uvs, __global const float4 *restrict objects,
                            __global const int4 *restrict object_flags, __global const float4 *restrict lights,
                            int num_lights, __global const int4 *restrict tex_table,
                            __global const float4 *restrict texels, __global const float4 *restrict tex_mips,
                            __global const float4 *restrict env_texels, int env_size,
                            __global const float4 *restrict cube_texels,
                            __global const float4 *restrict cube_mips, __global int *restrict stats, int reflect,
                            int colors, lane_ints *traced, lane_floats *c_r, lane_floats *c_g, lane_floats *c_b,
                            lane_floats *dist)
{
    surface_sums sums = triangle_rounds(ids, nx, ny, tris, clip, pos_world, nrm_world, uvs);
    if (!colors) {
        lane_int hit = ids.v >= 0;
        lane_float inv_sum = lane_recip(hit ? sums.b_sum : (lane_float)(1.0f));
        lane_vec3 v;
        dist->v = eye_distance_lanes(lv_scale(sums.p_sum, inv_sum), view_rows[CLR_VIEW_EYE], hit, &v);
        c_r->v = c_g->v = c_b->v = (lane_float)(0.0f);
        return;
    }
#ifdef CLR_CUBE_TRILINEAR
    sums.cone = reflect ? footprint * reflection_cone_lanes(ids, sums.n_sum, tris, clip, nrm_world, size.x,
                                                            size.y, view_rows[CLR_VIEW_PROJ].y)
                        : (lane_float)(0.0f);
#endif
#ifdef CLR_TEX_TRILINEAR
    sums.uv_grad = uv_gradients_lanes(ids, sums.u_sum, sums.v_sum, sums.b_sum, tris, clip, uvs, size.x, size.y);
    sums.uv_grad.du_dx *= footprint;
    sums.uv_grad.dv_dx *= footprint;
    sums.uv_grad.du_dy *= footprint;
    sums.uv_grad.dv_dy *= footprint;
#endif
    lane_vec3 color = object_rounds(&sums, ids, dist, objects, object_flags, view_rows, lights, num_lights, tex_table,
                                    texels, tex_mips, cube_texels, cube_mips, stats, reflect,
                                    traced ? &traced->v : 0);
    c_r->v = color.x;
    c_g->v = color.y;
    c_b->v = color.z;
    if (sums.background)
        background_lanes(ids, nx, ny, at.num_lanes, view_rows, env_texels, env_size, c_r, c_g, c_b);
}

/* Pixel centres in NDC (where shade.cl and stream.cl shade their runs): the column (exact as a
 * float, whatever the lanes knob) times the pixel width, a multiply-add instead of a division
 * per lane; one row. */
static inline lane_float run_centres_x(run_place at, int4 size)
{
    return (convert_lane_float(LANE_INDEX) + ((float)at.x0 + 0.5f)) * (2.0f / (float)size.x) - 1.0f;
}
static inline float run_centre_y(run_place at, int4 size)
{
    return 1.0f - 2.0f * ((float)at.y + 0.5f) / (float)size.y;
}

#endif
