/* texture.h: 2D texture sampling from a float4 texel buffer (images are not portable),
 * one sample per lane.
 *
 * uv (0, 0) is the image's bottom-left (trimesh); texel rows run from the top. Bilinear
 * filtering interpolates between texel centres; wrapping applies per texel index. The
 * buffer ends with 16 spare texels (host/layout.py, TEXEL_RUN_SPARE) and starts aligned
 * (OpenCL aligns buffers to at least the largest vector type), so that runs of up to 16
 * texels from a multiple of 4 load as lane vectors.
 * Knobs: CLR_TEX_TRILINEAR (defined: sample_texture_trilinear_lanes, the textures' mip chains),
 *        CLR_TEX_ANISO (1: trilinear; more: anisotropic taps), CLR_MAX_TEX_LEVELS (27).
 */
#ifndef CLR_TEXTURE_H
#define CLR_TEXTURE_H

#include "layout.h"
#include "lanes.h"
#include "gradients.h"

/* The two texel indices ix and ix + 1 of a bilinear footprint (ix in [-1, n], as filtering
 * uv in [0, 1] gives) repeated or clamped into [0, n): the lower one follows from the upper
 * one, so that each needs one test. */
static inline void wrap_pair_lanes(lane_int ix, int n, int clamp_mode, lane_int *lower, lane_int *upper)
{
    if (clamp_mode) {
        *lower = CLR_CLAMP(ix, (lane_int)(0), (lane_int)(n - 1));
        *upper = CLR_CLAMP(ix + 1, (lane_int)(0), (lane_int)(n - 1));
        return;
    }
    lane_int next = ix + 1 >= n ? ix + (1 - n) : ix + 1;
    *upper = next;
    *lower = (next == 0 ? (lane_int)(n) : next) - 1;
}

/* u - floor(u); 0 where |u| >= 2^23 (those floats are whole) or u is not a number, so
 * that lane_floor stays within int range. */
static inline lane_float lane_fract(lane_float u)
{
    lane_int small = lane_abs(u) < 8388608.0f;
    lane_float kept = small ? u : (lane_float)(0.0f);
    return kept - lane_floor(kept);
}

/* A texel run: CLR_RUN_TEXELS consecutive texels as CLR_RUN_PARTS lane vectors per channel,
 * at least the span of the lanes' taps where a texture is magnified (lanes + 1 texels) plus
 * the run's alignment (up to 3 texels at 16 lanes, 1 at 8): one vector at 16 lanes (three quarters of the textured groups
 * on `standard` fit 16 texels), two below. */
#if CLR_SHADE_LANES == 16
#define CLR_RUN_PARTS 1
#else
#define CLR_RUN_PARTS 2
#endif
#define CLR_RUN_TEXELS (CLR_RUN_PARTS * CLR_SHADE_LANES)

/* The red, green and blue of CLR_SHADE_LANES consecutive texels from four lane-vector loads
 * (each CLR_SHADE_LANES / 4 texels; constant shuffles). */
static inline void texel_channels(__global const lane_float *restrict src, lane_float *red, lane_float *green,
                                  lane_float *blue)
{
    lane_float q0 = src[0], q1 = src[1], q2 = src[2], q3 = src[3];
#if CLR_SHADE_LANES == 16
    *red = (float16)(q0.s0, q0.s4, q0.s8, q0.sc, q1.s0, q1.s4, q1.s8, q1.sc, q2.s0, q2.s4, q2.s8, q2.sc, q3.s0,
                     q3.s4, q3.s8, q3.sc);
    *green = (float16)(q0.s1, q0.s5, q0.s9, q0.sd, q1.s1, q1.s5, q1.s9, q1.sd, q2.s1, q2.s5, q2.s9, q2.sd, q3.s1,
                       q3.s5, q3.s9, q3.sd);
    *blue = (float16)(q0.s2, q0.s6, q0.sa, q0.se, q1.s2, q1.s6, q1.sa, q1.se, q2.s2, q2.s6, q2.sa, q2.se, q3.s2,
                      q3.s6, q3.sa, q3.se);
#elif CLR_SHADE_LANES == 8
    *red = (float8)(q0.s0, q0.s4, q1.s0, q1.s4, q2.s0, q2.s4, q3.s0, q3.s4);
    *green = (float8)(q0.s1, q0.s5, q1.s1, q1.s5, q2.s1, q2.s5, q3.s1, q3.s5);
    *blue = (float8)(q0.s2, q0.s6, q1.s2, q1.s6, q2.s2, q2.s6, q3.s2, q3.s6);
#else
    *red = (float4)(q0.x, q1.x, q2.x, q3.x);
    *green = (float4)(q0.y, q1.y, q2.y, q3.y);
    *blue = (float4)(q0.z, q1.z, q2.z, q3.z);
#endif
}

/* One channel of a texel run, its parts as lane vectors. */
typedef struct {
    lane_float part[CLR_RUN_PARTS];
} run_channel;

/* The red, green and blue of the first `parts` run parts (CLR_SHADE_LANES texels each) from
 * `first` (aligned to a lane vector); the other parts are left unset. */
static inline void texel_run(__global const float4 *restrict first, int parts, run_channel *red,
                             run_channel *green, run_channel *blue)
{
    __global const lane_float *restrict src = (__global const lane_float *)first;
    for (int k = 0; k < CLR_RUN_PARTS; ++k)
        if (k < parts)
            texel_channels(src + 4 * k, &red->part[k], &green->part[k], &blue->part[k]);
}

/* Lane l: texel idx[l] (in [0, parts * CLR_SHADE_LANES)) of a run channel. */
static inline lane_float run_lookup(run_channel run, int parts, lane_int idx)
{
#if CLR_RUN_PARTS == 1
    return lanes_lookup(run.part[0], idx);
#else
    lane_float low = lanes_lookup(run.part[0], idx);
    if (parts == 1)
        return low;
    lane_float high = lanes_lookup(run.part[1], idx);
    return (idx & CLR_SHADE_LANES) != 0 ? high : low;
#endif
}

/* Per lane: texture `tex` (first texel, width, height, flags; one texture for all lanes)
 * sampled at (u, v). */
static inline lane_vec3 sample_texture_lanes(__global const float4 *restrict texels, int4 tex, lane_float u,
                                             lane_float v)
{
    int clamp_mode = (tex.w & CLR_TEX_CLAMP) != 0, nearest = (tex.w & CLR_TEX_NEAREST) != 0;
    /* Nearest is bilinear without the half-texel shift and with zero weights. */
    float shift = nearest ? 0.0f : 0.5f;
    lane_float fx, fy;
    lane_int x0, x1, row0, row1;
    if (!clamp_mode && (tex.y & (tex.y - 1)) == 0 && (tex.z & (tex.z - 1)) == 0) {
        /* Repeat on power-of-two sizes: indices wrap by masking, so uv is not reduced first
         * and the texel loads wait on fewer steps (textured groups 6-7 % faster). Texel rows
         * from the top. */
        lane_float x = u * (float)tex.y - shift, y = v * (float)(-tex.z) + ((float)tex.z - shift);
        lane_int ix = lane_floor_int(x), iy = lane_floor_int(y);
        /* Clamped, so that weights stay bounded where |x| >= 2^31 made the index INT_MIN. */
        fx = nearest ? (lane_float)(0.0f) : CLR_CLAMP(x - convert_lane_float(ix), 0.0f, 1.0f);
        fy = nearest ? (lane_float)(0.0f) : CLR_CLAMP(y - convert_lane_float(iy), 0.0f, 1.0f);
        /* Rows start at multiples of the width: a shift by its exponent. */
        int width_log2 = (as_int((float)tex.y) >> 23) - 127;
        x0 = ix & (tex.y - 1);
        x1 = (ix + 1) & (tex.y - 1);
        row0 = tex.x + ((iy & (tex.z - 1)) << width_log2);
        row1 = tex.x + (((iy + 1) & (tex.z - 1)) << width_log2);
    } else {
        /* Repeat: uv reduced to [0, 1] first, so that one wrap step suffices per index. */
        u = clamp_mode ? CLR_CLAMP(u, 0.0f, 1.0f) : lane_fract(u);
        v = clamp_mode ? CLR_CLAMP(v, 0.0f, 1.0f) : lane_fract(v);
        lane_float x = u * (float)tex.y - shift, y = (1.0f - v) * (float)tex.z - shift;
        lane_float fx0 = lane_floor(x), fy0 = lane_floor(y);
        fx = nearest ? (lane_float)(0.0f) : x - fx0;
        fy = nearest ? (lane_float)(0.0f) : y - fy0;
        lane_int y0, y1;
        wrap_pair_lanes(convert_lane_int(fx0), tex.y, clamp_mode, &x0, &x1);
        wrap_pair_lanes(convert_lane_int(fy0), tex.z, clamp_mode, &y0, &y1);
        row0 = tex.x + y0 * tex.y;
        row1 = tex.x + y1 * tex.y;
    }
    lane_float w00 = (1.0f - fx) * (1.0f - fy), w10 = fx * (1.0f - fy), w01 = (1.0f - fx) * fy, w11 = fx * fy;
    /* Where every lane's taps lie in the same two texel rows and within one aligned run of
     * CLR_RUN_TEXELS texels in each (magnified textures, runs of pixels along texel rows:
     * three quarters of the textured groups on `standard` at 16 lanes), the two runs are loaded
     * once as vectors and each tap is a lane lookup in them (permutes instead of a load per
     * lane and tap); the blend is the per-lane one below, term for term, so the result is the
     * same bit for bit at every width. A run may reach up to 15 texels past the texture's
     * last texel: the buffer ends with 16 spare texels. The runs start at the end lanes' lower
     * column (u along a pixel row across a plane is monotonic; a group where it is not fails
     * the test and takes the per-lane path). */
    int r0 = row0.s0, r1 = row1.s0, col = lanes_ends_min(x0);
    /* Runs start at a lane vector's texels (4 at 16 lanes, 2 at 8, 1 at 4), the alignment of
     * its loads. */
    int run_a = (r0 + col) & ~(CLR_SHADE_LANES / 4 - 1), run_b = (r1 + col) & ~(CLR_SHADE_LANES / 4 - 1);
    /* Relative to lane 0's rows: where another lane's rows differ, the test below fails anyway. */
    lane_int i00 = x0 + (r0 - run_a), i10 = x1 + (r0 - run_a), i01 = x0 + (r1 - run_b), i11 = x1 + (r1 - run_b);
    lane_int taps = i00 | i10 | i01 | i11;
    if (lanes_or((taps & ~(CLR_RUN_TEXELS - 1)) | (row0 ^ r0) | (row1 ^ r1)) == 0) {
        /* Below 16 lanes a run has two parts; where every tap lies in the first, the second is
         * neither loaded nor looked up (half the shuffles and permutes). */
        int parts = CLR_RUN_PARTS == 1 || lanes_or(taps & ~(CLR_SHADE_LANES - 1)) == 0 ? 1 : CLR_RUN_PARTS;
        run_channel red_a, green_a, blue_a, red_b, green_b, blue_b;
        texel_run(texels + run_a, parts, &red_a, &green_a, &blue_a);
        texel_run(texels + run_b, parts, &red_b, &green_b, &blue_b);
        lane_vec3 c00 = lv(run_lookup(red_a, parts, i00), run_lookup(green_a, parts, i00),
                           run_lookup(blue_a, parts, i00));
        lane_vec3 c10 = lv(run_lookup(red_a, parts, i10), run_lookup(green_a, parts, i10),
                           run_lookup(blue_a, parts, i10));
        lane_vec3 c01 = lv(run_lookup(red_b, parts, i01), run_lookup(green_b, parts, i01),
                           run_lookup(blue_b, parts, i01));
        lane_vec3 c11 = lv(run_lookup(red_b, parts, i11), run_lookup(green_b, parts, i11),
                           run_lookup(blue_b, parts, i11));
        return lv(c00.x * w00 + c10.x * w10 + c01.x * w01 + c11.x * w11,
                  c00.y * w00 + c10.y * w10 + c01.y * w01 + c11.y * w11,
                  c00.z * w00 + c10.z * w10 + c01.z * w01 + c11.z * w11);
    }
    lane_ints at00 = {row0 + x0}, at10 = {row0 + x1}, at01 = {row1 + x0}, at11 = {row1 + x1};
    lane_floats ws00 = {w00}, ws10 = {w10}, ws01 = {w01}, ws11 = {w11};
    /* Each lane blends its four texels as float4, then the channels become lane vectors. */
    float4 c[CLR_SHADE_LANES];
    for (int l = 0; l < CLR_SHADE_LANES; ++l)
        c[l] = texels[at00.s[l]] * ws00.s[l] + texels[at10.s[l]] * ws10.s[l] + texels[at01.s[l]] * ws01.s[l] +
               texels[at11.s[l]] * ws11.s[l];
    lane_vec3 blended;
    lanes_from_float4s(c, &blended.x, &blended.y, &blended.z);
    return blended;
}

#ifdef CLR_TEX_TRILINEAR
/* Texture filtering in mip chains (RenderSettings.texture_filter "trilinear" or
 * "anisotropic"): a mip chain per texture and a level per pixel from the pixel's uv footprint.
 *
 * Level 0 is the texture in `texels`; levels 1, 2, ... (each side halved, rounded down, at
 * least 1, down to 1 x 1) lie in `tex_mips` from the texture's own first texel on, level after
 * level, rows from the top as at level 0: together they take less than the level-0 span, so
 * every texture's chain fits its own span. Each texel of a level is the box-filtered mean of
 * the level above over the texel's area (2 x 2 texels where a side is even, fractional weights
 * where it is odd), built once on the host when the scene is uploaded (host/layout.py). The
 * buffer ends with TEXEL_RUN_SPARE zero texels, as `texels` does, for the texel runs.
 */

/* Anisotropic filtering (texture_filter "anisotropic"): at most this many trilinear taps along
 * a pixel footprint's longer axis; 1: trilinear. */
#ifndef CLR_TEX_ANISO
#define CLR_TEX_ANISO 1
#endif

/* Levels of a texture side of 2^26 texels, the most one scene may hold (scene.model). */
#ifndef CLR_MAX_TEX_LEVELS
#define CLR_MAX_TEX_LEVELS 27
#endif

/* The texture row (first texel in tex_mips, width, height, flags) of level `level` >= 1 of
 * texture `tex`: the sides halve per level, rounded down, never below 1. */
static inline int4 texture_level(int4 tex, int level)
{
    int offset = tex.x, w = tex.y, h = tex.z;
    for (int l = 1; l < CLR_MAX_TEX_LEVELS; ++l) {
        if (l > level)
            break;
        if (l > 1)
            offset += w * h;
        w = CLR_MAX(w >> 1, 1);
        h = CLR_MAX(h >> 1, 1);
    }
    return (int4)(offset, w, h, tex.w);
}

/* How many levels a w x h texture's chain has, level 0 included: 1 + floor(log2(max(w, h))). */
static inline int texture_levels(int w, int h)
{
    int side = CLR_MAX(w, h), levels = 1;
    for (int l = 1; l < CLR_MAX_TEX_LEVELS; ++l) {
        if (side <= 1)
            break;
        side >>= 1;
        ++levels;
    }
    return levels;
}

/* Per lane: the texture coordinates' change one pixel right (du_dx, dv_dx) and one pixel down
 * (du_dy, dv_dy), in uv. */
typedef struct {
    lane_float du_dx, dv_dx, du_dy, dv_dy;
} uv_gradients;

/* The uv gradients of the lanes showing a triangle (zero on the background), from the same
 * homogeneous barycentrics as the shade stage's triangle rounds (common/shade.h): within a
 * triangle u = U.(nx, ny, 1) / B.(nx, ny, 1) with U = sum u_k e_k and B = sum e_k (e_k = c_k+1 x
 * c_k+2 over clip-space (x, y, w)), so du/dnx = (U.x - u B.x) / B.(nx, ny, 1) exactly, for any
 * tessellation and without the neighbouring pixels' triangles. u_sum, v_sum, b_sum: the rounds'
 * unnormalized sums; clip: the view's clip-space vertices; width, height: its pixels. */
static inline uv_gradients uv_gradients_lanes(lane_ints ids, lane_float u_sum, lane_float v_sum, lane_float b_sum,
                                              __global const int4 *restrict tris,
                                              __global const float4 *restrict clip,
                                              __global const float2 *restrict uvs, int width, int height)
{
    lane_float zero = (lane_float)(0.0f);
    lane_int hit = ids.v >= 0;
    /* Per unit of nx and of ny: U.x, V.x, B.x and U.y, V.y, B.y. */
    lane_vec3 slope_x, slope_y;
    attribute_slopes_lanes(ids, tris, clip, 0, uvs, &slope_x, &slope_y);
    lane_float ux = slope_x.x, vx = slope_x.y, bx = slope_x.z, uy = slope_y.x, vy = slope_y.y, by = slope_y.z;
    lane_float inv_sum = lane_recip(hit ? b_sum : (lane_float)(1.0f));
    lane_float u = u_sum * inv_sum, v = v_sum * inv_sum;
    /* A pixel is 2 / width in NDC x and -2 / height in NDC y (the sign drops out of the level). */
    lane_float sx = inv_sum * (2.0f / (float)width), sy = inv_sum * (2.0f / (float)height);
    uv_gradients g;
    g.du_dx = hit ? (ux - u * bx) * sx : zero;
    g.dv_dx = hit ? (vx - v * bx) * sx : zero;
    g.du_dy = hit ? (uy - u * by) * sy : zero;
    g.dv_dy = hit ? (vy - v * by) * sy : zero;
    return g;
}

/* Per lane: the level (fractional, in [0, levels - 1]) of a pixel whose steps right and down
 * span sqrt(rho2) level-0 texels at most. Its filter spreads as far as the box-filtered truth's
 * (a box of one pixel over the bilinear texture: variance rho^2 / 12 + 1 / 6 texel^2 per axis):
 * a bilinear lookup at level L is a tent of 2^L texels over texels that average 2^L, variance
 * (3 4^L - 1) / 12, so 4^L = 1 + rho^2 / 3 (log2(rho) - 0.79 once minified, where the usual
 * log2(rho) blurs twice as wide). Level 0 where the blend weight of level 1 would be below 1/256
 * (a texel over about 8 pixels), which an 8-bit image cannot show. */
static inline lane_float texture_lod_lanes(int4 tex, int levels, uv_gradients g)
{
    float w = (float)tex.y, h = (float)tex.z;
    lane_float ax = g.du_dx * w, ay = g.dv_dx * h, bx = g.du_dy * w, by = g.dv_dy * h;
    lane_float rho2 = CLR_MAX(ax * ax + ay * ay, bx * bx + by * by);
    lane_float lod = 0.5f * log2(1.0f + rho2 * (1.0f / 3.0f));
    lod = lod < (1.0f / 256.0f) ? (lane_float)(0.0f) : lod;
    return CLR_MIN(lod, (float)(levels - 1));
}

/* Per lane: bilinear lookups (sample_texture_lanes) of texture `tex` at (u, v) in the two levels
 * around each lane's level `lod` (in [0, levels - 1]), blended between them, for the lanes in
 * `used` (zero in the others). The levels run in turn, each a lane-vector lookup of the lanes
 * that weight it (mostly one or two). */
static inline lane_vec3 sample_texture_levels_lanes(__global const float4 *restrict texels,
                                                    __global const float4 *restrict tex_mips, int4 tex,
                                                    int levels, lane_float u, lane_float v, lane_float lod,
                                                    lane_int used)
{
    lane_float zero = (lane_float)(0.0f);
    lane_vec3 sum = lv(zero, zero, zero);
    for (int l = 0; l < CLR_MAX_TEX_LEVELS; ++l) {
        if (l >= levels)
            break;
        lane_float weight = CLR_MAX(1.0f - lane_abs(lod - (float)l), 0.0f);
        lane_int weighted = used & (weight > 0.0f);
        if (!lanes_any(weighted))
            continue;
        lane_vec3 c = l == 0 ? sample_texture_lanes(texels, tex, u, v)
                             : sample_texture_lanes(tex_mips, texture_level(tex, l), u, v);
        sum = lv_add(sum, lv_scale(c, weighted ? weight : zero));
    }
    return sum;
}

/* Per lane: texture `tex` sampled trilinearly at (u, v), for the lanes in `used` (the others'
 * results are not used). Nearest textures keep their nearest level-0 lookup; a group whose
 * lanes all want level 0 gets sample_texture_lanes' result bit for bit. */
static inline lane_vec3 sample_texture_trilinear_lanes(__global const float4 *restrict texels,
                                                       __global const float4 *restrict tex_mips, int4 tex,
                                                       lane_float u, lane_float v, uv_gradients g, lane_int used)
{
    if ((tex.w & CLR_TEX_NEAREST) != 0)
        return sample_texture_lanes(texels, tex, u, v);
    int levels = texture_levels(tex.y, tex.z);
    lane_float zero = (lane_float)(0.0f);
#if CLR_TEX_ANISO > 1
    /* Anisotropic: the footprint's longer axis (in texels) is covered by n taps, n its ratio to
     * the shorter rounded up (at most CLR_TEX_ANISO), each a trilinear lookup whose filter spans
     * the shorter axis or the taps' spacing, whichever is longer: n taps a spacing s apart, each
     * of variance s^2 / 12 + 1 / 6, spread as far as the truth's box of n s does. */
    float w = (float)tex.y, h = (float)tex.z;
    lane_float ax = g.du_dx * w, ay = g.dv_dx * h, bx = g.du_dy * w, by = g.dv_dy * h;
    lane_float la2 = ax * ax + ay * ay, lb2 = bx * bx + by * by;
    lane_int a_major = la2 >= lb2;
    lane_float major2 = a_major ? la2 : lb2, minor2 = a_major ? lb2 : la2;
    lane_float ratio = lane_sqrt(major2 * lane_recip(CLR_MAX(minor2, 1e-30f)));
    lane_float taps = CLR_MIN(CLR_MAX(ceil(ratio - 1e-3f), 1.0f), (float)CLR_TEX_ANISO);
    lane_float inv_taps = lane_recip(taps);
    lane_float du = (a_major ? g.du_dx : g.du_dy) * inv_taps, dv = (a_major ? g.dv_dx : g.dv_dy) * inv_taps;
    lane_float rho2 = CLR_MAX(minor2, major2 * inv_taps * inv_taps);
    lane_float lod = 0.5f * log2(1.0f + rho2 * (1.0f / 3.0f));
    lod = lod < (1.0f / 256.0f) ? zero : CLR_MIN(lod, (float)(levels - 1));
    lod = used ? lod : zero;
    taps = used ? taps : (lane_float)(1.0f);
    if (!lanes_any(lod > 0.0f))
        return sample_texture_lanes(texels, tex, u, v);
    lane_vec3 sum = lv(zero, zero, zero);
    for (int k = 0; k < CLR_TEX_ANISO; ++k) {
        lane_int tapped = used & ((float)k < taps);
        if (!lanes_any(tapped))
            break;
        lane_float at = ((float)k + 0.5f) - 0.5f * taps;
        lane_vec3 c = sample_texture_levels_lanes(texels, tex_mips, tex, levels, u + du * at, v + dv * at, lod, tapped);
        sum = lv_add(sum, lv_scale(c, tapped ? inv_taps : zero));
    }
    return sum;
#else
    lane_float lod = used ? texture_lod_lanes(tex, levels, g) : zero;
    if (!lanes_any(lod > 0.0f))
        return sample_texture_lanes(texels, tex, u, v);
    return sample_texture_levels_lanes(texels, tex_mips, tex, levels, u, v, lod, used);
#endif
}
#endif

#endif
