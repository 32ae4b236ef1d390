/* shade.cl: the shade stage, visibility buffer to linear RGB (paper 1, eq. 2-10).
 *
 * Consumes: vis_id     int    x total pixels (raster.cl), views' pixels row-major
 *           tris int4, pos_clip/pos_world/nrm_world float4 (vertex.cl), uvs float2 x num_verts
 *           objects float4 / object_flags int4 per object, views float4 / view_info int4 per view
 *           lights     float4 x (1 + 2 * num_lights): ambient rgb, then (position, colour) pairs
 *           tex_table int4 per texture, texels float4 (common/texture.h)
 *           tex_mips float4, the textures' mip chains (host; read with CLR_TEX_TRILINEAR)
 *           env_texels float4 x 6 * env_size^2, the static cube map (env_size 0: none)
 *           cube_texels float4, the objects' rendered cube maps (read when reflect != 0)
 *           cube_mips float4, their mip chains (cubemip.cl; read when reflect != 0 with
 *           CLR_CUBE_TRILINEAR)
 * Produces: reflect == 0 (cube faces): out float4 x pixels of views [view_first, view_first + n):
 *           rgb linear, w = distance from the view's eye (world units; 1/far where nothing
 *           was hit); pixel p of a view goes to out[first pixel - out_offset + p]
 *           reflect != 0 (the main view, view 0): rgb float x 3 per pixel, linear, packed,
 *           and distance float per pixel, the arrays the host hands out (out is not touched)
 *           stats int[0..2]: sphere misses, box misses, depth-march escapes (fallbacks:
 *           the direction alone, or for depth the box proxy's lookup).
 *           trace_flag int x main-view pixels of traced and hybrid reflectors (shade leaves
 *           them their C_lit; reflect.cl traces them): CLR_TRACE_RAY, or for a hybrid pixel
 *           the march answered, CLR_TRACE_HINT + the cube-map texel where it stopped
 * NDRange (width / CLR_SHADE_LANES rounded up, height, n views). With reflect == 0 (cube faces) objects
 * get their lit colour only; with reflect != 0 (the main view) reflective objects mix in their cube map.
 * colors == 0 (a hybrid reflector's cube faces, whose colours nothing reads): rgb 0, the distance alone.
 * Knobs: CLR_WG_SHADE (2), CLR_SHADE_LANES (16: 4, 8 or 16 pixels per work-item), CLR_MAX_LIGHTS (16),
 *        CLR_MARCH_STEPS (32), CLR_MARCH_REFINE (4), CLR_HYBRID_MARCH_STEPS (16), CLR_HYBRID_MARCH_REFINE (2),
 *        CLR_CUBE_NEAREST (undefined: bilinear reflections), CLR_CUBE_TRILINEAR (defined:
 *        reflections filtered in the cube maps' mip chains, common/shade.h), CLR_TEX_TRILINEAR
 *        (defined: textures filtered in their mip chains, common/texture.h),
 *        CLR_PREFETCH_AHEAD, CLR_ESTIMATES (common/target.h: CPU-only instructions the host
 *        sets from the device's profile, host/fitted.py).
 * The entry runs five phases, each a function of its own: load the lanes' triangle ids, the
 * triangle rounds (barycentrics and the attributes they weight), the object rounds (materials,
 * textures, lighting, reflections), the background lanes, and the stores.
 */
#include "common/shade.h"

/* Small groups: PoCL gives each work-item of a group its own copy of the lane arrays (about
 * 6 KB), so that 8 work-items fill the 48 KB L1 data cache. */
#ifndef CLR_WG_SHADE
#define CLR_WG_SHADE 2
#endif

/* Three lane vectors of packed rgb: lane l's channels at s[3 l], s[3 l + 1], s[3 l + 2]. */
typedef union {
    lane_float v[3];
    float s[3 * CLR_SHADE_LANES];
} lane_rgb;

/* Prefetches of the run CLR_PREFETCH_AHEAD work-items on (further along the row, or on the
 * next rows, kept within the view): its triangle ids for reading (the run's vis_id load was
 * shade's hottest), its output lines for writing (stores that miss hold up the store buffer). */
CLR_PHASE void prefetch_ahead(__global const int *restrict vis_id, __global float4 *restrict out,
                              __global float *restrict rgb, __global float *restrict distance, int4 size, run_place at,
                              int out_offset, int reflect)
{
#if CLR_PREFETCH_AHEAD > 0
    int last_run = size.w + size.x * size.y - CLR_SHADE_LANES;
    int ahead = CLR_MAX(CLR_MIN(at.row + at.x0 + CLR_PREFETCH_AHEAD * CLR_SHADE_LANES, last_run), size.w);
    CLR_PREFETCH_READ(vis_id + ahead);
    if (reflect) {
        /* The run's packed rgb (3 floats a pixel): its first, 17th and last float's lines. */
        CLR_PREFETCH_WRITE(rgb + 3 * ahead);
        CLR_PREFETCH_WRITE(rgb + 3 * ahead + CLR_MIN(16, 3 * CLR_SHADE_LANES - 1));
        CLR_PREFETCH_WRITE(rgb + 3 * ahead + 3 * CLR_SHADE_LANES - 1);
        CLR_PREFETCH_WRITE(distance + ahead);
    } else {
        /* Four float4 pixels a cache line (written out: as a loop, shade is 10 % slower). */
        __global float4 *restrict px = out + ahead - out_offset;
        CLR_PREFETCH_WRITE(px);
#if CLR_SHADE_LANES >= 8
        CLR_PREFETCH_WRITE(px + 4);
#endif
#if CLR_SHADE_LANES == 16
        CLR_PREFETCH_WRITE(px + 8);
        CLR_PREFETCH_WRITE(px + 12);
#endif
    }
#endif
}

/* Phase 5: the cube faces' float4 pixels (rgb, distance), or the main view's packed rgb and
 * distances; whole aligned runs as vector stores (scalar stores to lines not yet in the cache
 * fill the store buffer), others lane by lane. */
CLR_PHASE void store_pixels(run_place at, lane_floats c_r, lane_floats c_g, lane_floats c_b, lane_floats dist,
                            __global float4 *restrict out, int out_offset, __global float *restrict rgb,
                            __global float *restrict distance, int reflect)
{
    int first = at.row + at.x0, whole = at.num_lanes == CLR_SHADE_LANES;
    if (!reflect && whole && ((first - out_offset) & 3) == 0) {
        /* Lanes interleaved by constant shuffles (cube launch 2-9 % faster than float4 stores
         * assembled lane by lane). */
        lanes_store_rgbw((__global lane_float *)(out + first - out_offset), c_r.v, c_g.v, c_b.v, dist.v);
    } else if (!reflect) {
        for (int l = 0; l < CLR_SHADE_LANES; ++l) {
            if (l >= at.num_lanes)
                break;
            out[first + l - out_offset] = (float4)(c_r.s[l], c_g.s[l], c_b.s[l], dist.s[l]);
        }
    } else if (whole && (first & (CLR_SHADE_LANES - 1)) == 0) {
        lane_rgb packed;
        for (int l = 0; l < CLR_SHADE_LANES; ++l) {
            packed.s[3 * l] = c_r.s[l];
            packed.s[3 * l + 1] = c_g.s[l];
            packed.s[3 * l + 2] = c_b.s[l];
        }
        __global lane_float *restrict rgb_run = (__global lane_float *)(rgb + 3 * first);
        rgb_run[0] = packed.v[0];
        rgb_run[1] = packed.v[1];
        rgb_run[2] = packed.v[2];
        *(__global lane_float *)(distance + first) = dist.v;
    } else {
        for (int l = 0; l < CLR_SHADE_LANES; ++l) {
            if (l >= at.num_lanes)
                break;
            rgb[3 * (first + l)] = c_r.s[l];
            rgb[3 * (first + l) + 1] = c_g.s[l];
            rgb[3 * (first + l) + 2] = c_b.s[l];
            distance[first + l] = dist.s[l];
        }
    }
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
                  __global const float4 *restrict tex_mips,
                  __global const float4 *restrict env_texels,
                  __global const float4 *restrict cube_texels,
                  __global const float4 *restrict cube_mips,
                  __global float4 *restrict out,
                  __global float *restrict rgb,
                  __global float *restrict distance,
                  __global int *restrict stats,
                  __global int *restrict trace_flag,
                  int num_verts, int num_lights, int env_size, int view_first, int out_offset,
                  int reflect, int colors)
{
    run_place at;
    at.x0 = get_global_id(0) * CLR_SHADE_LANES;
    at.y = get_global_id(1);
    int view = view_first + get_global_id(2);
    int4 size = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
    if (at.x0 >= size.x)
        return;
    at.row = size.w + at.y * size.x;
    at.num_lanes = CLR_MIN(CLR_SHADE_LANES, size.x - at.x0);
    prefetch_ahead(vis_id, out, rgb, distance, size, at, out_offset, reflect);
    lane_ints ids = load_run_ids(vis_id, 0, at);
    lane_floats c_r, c_g, c_b, dist;
    lane_ints traced = {(lane_int)(0)};
    shade_run_at(ids, at, size, run_centres_x(at, size), (lane_float)(run_centre_y(at, size)), (lane_float)(1.0f),
                 views + view * CLR_VIEW_ROWS, tris, pos_clip + view * num_verts, pos_world, nrm_world, uvs, objects,
                 object_flags, lights, num_lights, tex_table, texels, tex_mips, env_texels, env_size, cube_texels,
                 cube_mips, stats, reflect, colors, &traced, &c_r, &c_g, &c_b, &dist);
    /* The pixels reflect.cl traces (the main view only: cube faces reflect nothing). */
    if (lanes_any(traced.v != 0)) {
        for (int l = 0; l < CLR_SHADE_LANES; ++l) {
            if (traced.s[l])
                trace_flag[at.row + at.x0 + l] = traced.s[l];
        }
    }
    store_pixels(at, c_r, c_g, c_b, dist, out, out_offset, rgb, distance, reflect);
}
