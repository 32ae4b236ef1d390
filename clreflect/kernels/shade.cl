/* shade.cl: the shade stage, visibility buffer to linear RGB (paper 1, eq. 2-10).
 *
 * Consumes: vis_id     int    x total pixels (raster.cl), views' pixels row-major
 *           tris int4, pos_clip/pos_world/nrm_world float4 (vertex.cl), uvs float2 x num_verts
 *           objects float4 / object_flags int4 per object, views float4 / view_info int4 per view
 *           lights     float4 x (1 + 2 * num_lights): ambient rgb, then (position, colour) pairs
 *           tex_table int4 per texture, texels float4 (common/texture.h)
 *           env_texels float4 x 6 * env_size^2, the static cube map (env_size 0: none)
 *           cube_texels float4, the objects' rendered cube maps (read when reflect != 0)
 * Produces: out float4 x pixels of views [view_first, view_first + n): rgb linear,
 *           w = distance from the view's eye (world units; 1/far where nothing was hit);
 *           pixel p of a view goes to out[first pixel - out_offset + p]
 *           stats int[0..2]: sphere misses, box misses, depth-march escapes (fallbacks:
 *           the direction alone, or for depth the box proxy's lookup).
 * NDRange (width rounded up, height, n views). With reflect == 0 (cube faces) objects
 * get their lit colour only; with reflect != 0 reflective objects mix in their cube map.
 * Knobs: CLR_WG_SHADE (16), CLR_MAX_LIGHTS (16), CLR_MARCH_STEPS (32), CLR_MARCH_REFINE (4),
 *        CLR_CUBE_NEAREST (undefined: bilinear reflections).
 */
#include "common/layout.h"
#include "common/vecmath.h"
#include "common/texture.h"
#include "common/cubemap.h"

#ifndef CLR_WG_SHADE
#define CLR_WG_SHADE 16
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
/* The march covers this multiple of the distance to the box proxy's exit. */
#define CLR_MARCH_REACH 1.5f

/* Direction denominators below this are replaced, so no lookup relies on x/0 = inf. */
#define CLR_DIR_EPS 1e-6f

#define STAT_SPHERE_MISS 0
#define STAT_BOX_MISS 1
#define STAT_DEPTH_ESCAPE 2

static inline float4 sample_reflection(__global const float4 *restrict texels, int size, float4 d)
{
#ifdef CLR_CUBE_NEAREST
    return sample_cube_nearest(texels, size, d);
#else
    return sample_cube_bilinear(texels, size, d);
#endif
}

/* x^n for x in [0, 1]: square-and-multiply for whole n (exact to a few ulps, and several
 * times faster than pow() on PoCL), exp2(n log2 x) otherwise. */
#define CLR_POW_BITS 13
static inline float spec_pow(float x, float n)
{
    if (n == floor(n) && n < (float)(1 << CLR_POW_BITS)) {
        int e = (int)n;
        float result = 1.0f, square = x;
        for (int bit = 0; bit < CLR_POW_BITS; ++bit) {
            if ((e >> bit) == 0)
                break;
            result *= (e >> bit) & 1 ? square : 1.0f;
            square *= square;
        }
        return result;
    }
    return x > 0.0f ? exp2(n * log2(x)) : 0.0f;
}

/* Eq. 2-7 for one point: C_lit = max(emissive, C_a I_a + sum(C_d I_d max(N.L, 0) + specular)). */
static inline float4 lit_color(float4 p, float4 n, float4 v, float4 base, float4 emissive,
                               float4 specular, float shininess, int blinn,
                               __global const float4 *restrict lights, int num_lights)
{
    float4 sum = base * lights[0];
    for (int i = 0; i < CLR_MAX_LIGHTS; ++i) {
        if (i >= num_lights)
            break;
        float4 light_pos = lights[1 + 2 * i], light_color = lights[2 + 2 * i];
        float4 l = normalize3(light_pos - p);
        float ndl = dot3(n, l);
        if (ndl <= 0.0f)
            continue;
        float cos_spec;
        if (blinn) {
            cos_spec = dot3(n, normalize3(l + v));
        } else {
            /* R = (-V) - 2N((-V).N) mirrors the view vector; Phong compares it with L. */
            cos_spec = dot3(reflect3(-v, n), l);
        }
        float spec = spec_pow(max(cos_spec, 0.0f), shininess);
        sum += light_color * (base * ndl + specular * spec);
    }
    return (float4)(max(emissive.xyz, sum.xyz), 0.0f);
}

/* Exit distance along unit r from b inside the AABB [lo, hi]; for b outside the box it is
 * <= 0 unless the ray faces the box (only meaningful for b inside). */
static inline float box_exit(float4 b, float4 r, float4 lo, float4 hi)
{
    float4 rs = (float4)(fabs(r.x) < CLR_DIR_EPS ? copysign(CLR_DIR_EPS, r.x) : r.x,
                         fabs(r.y) < CLR_DIR_EPS ? copysign(CLR_DIR_EPS, r.y) : r.y,
                         fabs(r.z) < CLR_DIR_EPS ? copysign(CLR_DIR_EPS, r.z) : r.z, 1.0f);
    float4 plane = select(lo, hi, isgreater(rs, (float4)(0.0f)));
    float4 t = (plane - b) / rs;
    return min(min(t.x, t.y), t.z);
}

/* Distance stored in the cube map towards d, minus |d|: < 0 in front of the environment. */
static inline float march_gap(__global const float4 *restrict texels, int size, float4 d)
{
    return sqrt(dot3(d, d)) - sample_cube_nearest(texels, size, d).w;
}

/* The cube-map lookup vector for reflection direction r at world point b (DESIGN §3). */
static inline float4 reflection_lookup(int method, float4 b, float4 n, float4 r,
                                       __global const float4 *restrict obj,
                                       __global const float4 *restrict view_rows,
                                       __global const float4 *restrict texels, int size,
                                       __global int *restrict stats)
{
    float4 probe = obj[CLR_OBJ_PROBE];
    float4 from_probe = (float4)(b.xyz - probe.xyz, 0.0f);
    float4 lo = obj[CLR_OBJ_BOX_MIN], hi = obj[CLR_OBJ_BOX_MAX];
    if (method == CLR_METHOD_CLASSIC) {
        /* Eq. 8-9 literally: R from the view-space position and normal, T = R V^-1. */
        float4 p_view = affine_point(view_rows, b);
        float4 n_view = linear_dir(view_rows, n);
        float4 r_view = reflect3(normalize3(p_view), n_view);
        return view_rows[0] * r_view.x + view_rows[1] * r_view.y + view_rows[2] * r_view.z;
    }
    if (method == CLR_METHOD_PAPER) {
        /* Eq. 10 read as lookup = (B - B') + h R: the surface point's offset from the
         * capture centre plus the reflected ray carried to the environment distance h. */
        return from_probe + r * probe.w;
    }
    if (method == CLR_METHOD_SPHERE) {
        float bl = dot3(r, from_probe);
        float disc = bl * bl - (dot3(from_probe, from_probe) - probe.w * probe.w);
        if (disc < 0.0f) {
            atomic_inc(stats + STAT_SPHERE_MISS);
            return r;
        }
        return from_probe + r * (sqrt(disc) - bl);
    }
    float t_box = box_exit(b, r, lo, hi);
    if (method == CLR_METHOD_BOX) {
        if (t_box <= 0.0f) {
            atomic_inc(stats + STAT_BOX_MISS);
            return r;
        }
        return from_probe + r * t_box;
    }
    /* Depth: march b + t r through the stored distances to past the box exit (geometry on
     * the box itself must be crossed despite texel quantization), then refine the first
     * crossing with the secant method. */
    float t_end = CLR_MARCH_REACH * max(t_box, 0.0f);
    float t_prev = 0.0f, g_prev = march_gap(texels, size, from_probe);
    for (int k = 1; k <= CLR_MARCH_STEPS; ++k) {
        float t = t_end * (float)k / (float)CLR_MARCH_STEPS;
        float g = march_gap(texels, size, from_probe + r * t);
        if (g >= 0.0f && g_prev < 0.0f) {
            float t_lo = t_prev, g_lo = g_prev, t_hi = t, g_hi = g;
            for (int j = 0; j < CLR_MARCH_REFINE; ++j) {
                float t_mid = t_lo + (t_hi - t_lo) * (g_lo / (g_lo - g_hi));
                float g_mid = march_gap(texels, size, from_probe + r * t_mid);
                if (g_mid < 0.0f) {
                    t_lo = t_mid;
                    g_lo = g_mid;
                } else {
                    t_hi = t_mid;
                    g_hi = g_mid;
                }
            }
            /* Regula falsi converges from one side only: keep the end nearer the surface. */
            return from_probe + r * (fabs(g_lo) < fabs(g_hi) ? t_lo : t_hi);
        }
        t_prev = t;
        g_prev = g;
    }
    /* No crossing: the box proxy's answer, or the direction alone if b is outside the box. */
    atomic_inc(stats + STAT_DEPTH_ESCAPE);
    return t_box > 0.0f ? from_probe + r * t_box : r;
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_SHADE, 1, 1)))
void shade_pixels(__global const int *restrict vis_id,
                  __global const int4 *restrict tris,
                  __global const float4 *restrict pos_clip,
                  __global const float4 *restrict pos_world,
                  __global const float4 *restrict nrm_world,
                  __global const float2 *restrict uvs,
                  __global const float4 *restrict objects,
                  __global const int4 *restrict object_flags,
                  __global const float4 *restrict views,
                  __global const int4 *restrict view_info,
                  __global const float4 *restrict lights,
                  __global const int4 *restrict tex_table,
                  __global const float4 *restrict texels,
                  __global const float4 *restrict env_texels,
                  __global const float4 *restrict cube_texels,
                  __global float4 *restrict out,
                  __global int *restrict stats,
                  int num_verts, int num_lights, int env_size, int view_first, int out_offset,
                  int reflect)
{
    int x = get_global_id(0), y = get_global_id(1), view = view_first + get_global_id(2);
    int4 size = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
    if (x >= size.x)
        return;
    int pixel = size.w + y * size.x + x;
    __global const float4 *restrict view_rows = views + view * CLR_VIEW_ROWS;
    float4 eye = view_rows[CLR_VIEW_EYE];
    float4 proj = view_rows[CLR_VIEW_PROJ];
    /* The pixel centre in NDC, and the ray through it in world space. */
    float nx = 2.0f * ((float)x + 0.5f) / (float)size.x - 1.0f;
    float ny = 1.0f - 2.0f * ((float)y + 0.5f) / (float)size.y;
    __global const float4 *restrict rot = view_rows + CLR_VIEW_VIEW_FROM_WORLD;
    float4 ray = normalize3(rot[0] * (nx / proj.x) + rot[1] * (ny / proj.y) - rot[2]);

    int id = vis_id[pixel];
    float4 color;
    float dist;
    if (id < 0) {
        color = env_size > 0 ? sample_cube_bilinear(env_texels, env_size, ray) : (float4)(0.0f);
        dist = 1.0f / eye.w;
    } else {
        int4 t = tris[id];
        /* Perspective-correct barycentrics from the clip-space vertices (Olano-Greer):
         * b_k ~ (c_k+1 x c_k+2) . (nx, ny, 1) with c = (x, y, w), exact for clipped pieces too. */
        __global const float4 *restrict clip = pos_clip + view * num_verts;
        float4 c0 = clip[t.x], c1 = clip[t.y], c2 = clip[t.z];
        float4 h0 = (float4)(c0.x, c0.y, c0.w, 0.0f), h1 = (float4)(c1.x, c1.y, c1.w, 0.0f),
               h2 = (float4)(c2.x, c2.y, c2.w, 0.0f);
        float4 q = (float4)(nx, ny, 1.0f, 0.0f);
        float4 u = (float4)(dot(cross(h1, h2), q), dot(cross(h2, h0), q), dot(cross(h0, h1), q), 0.0f);
        u /= u.x + u.y + u.z;
        float4 p0 = pos_world[t.x], p1 = pos_world[t.y], p2 = pos_world[t.z];
        float4 p = p0 * u.x + p1 * u.y + p2 * u.z;
        float4 n = normalize3(nrm_world[t.x] * u.x + nrm_world[t.y] * u.y + nrm_world[t.z] * u.z);
        float2 uv = uvs[t.x] * u.x + uvs[t.y] * u.y + uvs[t.z] * u.z;
        float4 v = normalize3(eye - p);

        __global const float4 *restrict obj = objects + t.w * CLR_OBJ_ROWS;
        int4 flags = object_flags[t.w * CLR_OFL_ROWS + CLR_OFL_SHADING];
        /* Two-sided objects light their back faces with the flipped normal. */
        if (flags.y == CLR_CULL_NONE && dot3(cross3(p1 - p0, p2 - p0), v) < 0.0f)
            n = -n;
        float4 base = obj[CLR_OBJ_COLOR];
        float shininess = base.w;
        if (flags.z >= 0)
            base *= sample_texture(texels, tex_table[flags.z], uv);
        float4 emissive = flags.w >= 0 ? sample_texture(texels, tex_table[flags.w], uv)
                                       : obj[CLR_OBJ_EMISSIVE];
        color = lit_color(p, n, v, base, emissive, obj[CLR_OBJ_SPECULAR], shininess,
                          flags.x == CLR_SPECULAR_BLINN, lights, num_lights);

        int4 cube = object_flags[t.w * CLR_OFL_ROWS + CLR_OFL_CUBE];
        if (reflect && cube.x >= 0) {
            float k = obj[CLR_OBJ_EMISSIVE].w;
            __global const float4 *restrict cube_map = cube_texels + cube.w;
            float4 r = reflect3(-v, n);
            float4 d = reflection_lookup(cube.y, p, n, r, obj, rot, cube_map, cube.z, stats);
            color = color * (1.0f - k) + sample_reflection(cube_map, cube.z, d) * k;
        }
        dist = sqrt(dot3(p - eye, p - eye));
    }
    out[pixel - out_offset] = (float4)(color.xyz, dist);
}
