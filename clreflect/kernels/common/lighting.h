/* lighting.h: paper 1's lighting (eq. 2-7) per lane, shared by every stage that shades a
 * surface point (shade.cl's pixels, reflect.cl's ray hits), so that a surface seen directly,
 * in a cube map or along a traced ray gets the same colour. World space throughout.
 * Knob: CLR_MAX_LIGHTS (16).
 */
#ifndef CLR_LIGHTING_H
#define CLR_LIGHTING_H

#include "lanes.h"
#include "vecmath.h"

#ifndef CLR_MAX_LIGHTS
#define CLR_MAX_LIGHTS 16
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

/* Eq. 2-7 per lane, for one material (specular colour C_s, shininess n, Blinn or Phong):
 * C_lit = max(emissive, C_a I_a + sum(C_d I_d max(N.L, 0) + specular)). */
static inline lane_vec3 lit_color(lane_vec3 p, lane_vec3 n, lane_vec3 v, lane_vec3 base, lane_vec3 emissive,
                                  float4 specular, float shininess, int blinn,
                                  __global const float4 *restrict lights, int num_lights)
{
    lane_vec3 sum = lv_mul(base, lv_splat(lights[0]));
    /* Matte materials (C_s = 0, walls and floors mostly) skip the specular power entirely. */
    int shiny = specular.x != 0.0f || specular.y != 0.0f || specular.z != 0.0f;
    /* Phong's R = (-V) - 2N((-V).N) mirrors the view vector to meet L, for shiny Phong
     * materials only (Blinn uses N.H). */
    lane_vec3 r = v;
    if (shiny && !blinn)
        r = lv_sub(lv_scale(n, 2.0f * lv_dot(n, v)), v);
    for (int i = 0; i < CLR_MAX_LIGHTS; ++i) {
        if (i >= num_lights)
            break;
        lane_vec3 light_color = lv_splat(lights[2 + 2 * i]);
        lane_vec3 l = lv_normalize(lv_sub(lv_splat(lights[1 + 2 * i]), p));
        /* Only the side facing the light (N.L > 0) receives it, diffuse and specular. */
        lane_float ndl = lv_dot(n, l);
        lane_int lit = ndl > 0.0f;
        lane_vec3 term = lv_scale(base, lit ? ndl : (lane_float)(0.0f));
        if (shiny) {
            lane_float cos_spec = blinn ? lv_dot(n, lv_normalize(lv_add(l, v))) : lv_dot(r, l);
            lane_float spec = spec_pow(CLR_MAX(cos_spec, 0.0f), shininess);
            term = lv_add(term, lv_scale(lv_splat(specular), lit ? spec : (lane_float)(0.0f)));
        }
        sum = lv_add(sum, lv_mul(light_color, term));
    }
    return lv(CLR_MAX(emissive.x, sum.x), CLR_MAX(emissive.y, sum.y), CLR_MAX(emissive.z, sum.z));
}

#endif
