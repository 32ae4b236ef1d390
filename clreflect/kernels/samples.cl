/* samples.cl: the samples stage, multisample antialiasing of the main view (view 0) with
 * CLR_SAMPLES (4 or 8) samples per pixel; cube faces keep one sample.
 *
 * raster_samples consumes the main view's tile lists and records (bin.cl, setup.cl: with
 *   CLR_SAMPLES > 1 setup widens each record's box by a pixel, so that a triangle covering
 *   only samples off the pixel centres is binned), and produces vis_samples: the nearest
 *   triangle id (-1 empty) at each of a pixel's samples, sample-major (sample s of main-view
 *   pixel p at s * main_pixels + p). The sample positions are the standard Direct3D ones
 *   (in 1/16 pixel from the centre, y down), snapped to the CLR_SUBPIXEL_BITS grid; each
 *   sample is rasterized as the centre is, with the same exact edge functions moved to the
 *   sample, so the top-left rule and watertightness hold per sample.
 * resolve_samples consumes vis_id (the centres, raster.cl), vis_samples and shade's tables, and
 *   produces the resolved rgb of the main view's edge pixels (those with a sample on another
 *   triangle than the centre's; shade.cl's colour stays at the others): the mean over the
 *   pixel's samples of the colour of the triangle each sample shows, every distinct triangle
 *   of the pixel, the centre's too, shaded once at the mean of the sample positions it covers
 *   (centroid sampling, as OpenGL's `centroid` qualifier: a point inside the triangle, where
 *   the pixel centre may lie far outside it and its plane's attributes, extrapolated there,
 *   be far off: the normal at a curved mirror's rim), with its ray cone and uv footprint
 *   scaled to its part of the pixel. Runs without an edge pixel cost one read of their samples.
 * NDRange: raster_samples (main tiles rounded up to CLR_WG_RASTER); resolve_samples
 *   (width / CLR_SHADE_LANES rounded up, height).
 * Knobs: CLR_SAMPLES (1: the pixel centre alone; the pipeline runs this stage with 4 or 8),
 *   CLR_WG_RASTER, CLR_WG_SHADE, and those of common/raster.h and
 *   common/shade.h.
 */
#include "common/layout.h"
#include "common/raster.h"
#include "common/shade.h"

#ifndef CLR_WG_RASTER
#define CLR_WG_RASTER 8
#endif
#ifndef CLR_WG_SHADE
#define CLR_WG_SHADE 2
#endif
#ifndef CLR_SAMPLES
#define CLR_SAMPLES 1
#endif

/* Sample s's offset from the pixel centre in 1/16 pixel (x right, y down). */
static inline int2 sample_offset16(int s)
{
#if CLR_SAMPLES == 4
    switch (s) {
    case 0: return (int2)(-2, -6);
    case 1: return (int2)(6, -2);
    case 2: return (int2)(-6, 2);
    default: return (int2)(2, 6);
    }
#elif CLR_SAMPLES == 8
    switch (s) {
    case 0: return (int2)(1, -3);
    case 1: return (int2)(-1, 3);
    case 2: return (int2)(5, 1);
    case 3: return (int2)(-3, -5);
    case 4: return (int2)(-5, 5);
    case 5: return (int2)(-7, -1);
    case 6: return (int2)(3, 7);
    default: return (int2)(7, -7);
    }
#elif CLR_SAMPLES == 1
    return (int2)(0, 0);
#else
#error "CLR_SAMPLES must be 1, 4 or 8"
#endif
}

/* Sample s's offset from the pixel centre in subpixels, on the CLR_SUBPIXEL_BITS grid (x right,
 * y down; arithmetic shifts: floor on coarser grids): where the raster rule tests it. */
static inline int2 sample_offset_subpixels(int s)
{
    return (sample_offset16(s) * CLR_SUBPIXELS) >> 4;
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_RASTER, 1, 1)))
void raster_samples(__global const int4 *restrict tile_info,
                    __global const int *restrict tile_offset,
                    __global const int *restrict tile_count,
                    __global const int *restrict tile_tris,
                    __global const int4 *restrict rec_edge_a,
                    __global const int4 *restrict rec_edge_b,
                    __global const long4 *restrict rec_edge_c,
                    __global const int4 *restrict rec_bbox,
                    __global const float4 *restrict rec_depth,
                    __global const int4 *restrict view_info,
                    __global const float4 *restrict views,
                    __global int *restrict vis_samples,
                    int num_tiles)
{
    int t = get_global_id(0);
    if (t >= num_tiles)
        return;
    int4 info = tile_info[t];
    int px0 = info.y, py0 = info.z;
    int4 size = view_info[CLR_VINFO_SIZE];
    int main_pixels = size.x * size.y;
    float inv_far = views[CLR_VIEW_EYE].w;
    int begin = tile_offset[t], count = tile_count[t];
    int cols = CLR_MIN(CLR_TILE, size.x - px0);
    for (int s = 0; s < CLR_SAMPLES; ++s) {
        int2 d = sample_offset_subpixels(s);
        row_float depth[CLR_TILE];
        row_int ids[CLR_TILE];
        raster_tile(depth, ids, inv_far, tile_tris, begin, count, rec_edge_a, rec_edge_b, rec_edge_c, rec_bbox,
                    rec_depth, px0, py0, d);
        for (int r = 0; r < CLR_TILE; ++r) {
            int y = py0 + r;
            if (y >= size.y)
                break;
            store_tile_row(vis_samples, s * main_pixels + y * size.x + px0, &ids[r], cols);
        }
    }
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_SHADE, 1, 1)))
void resolve_samples(__global const int *restrict vis_id,
                     __global const int *restrict vis_samples,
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
                     __global float *restrict rgb,
                     __global int *restrict stats,
                     int num_lights, int env_size)
{
    run_place at;
    at.x0 = get_global_id(0) * CLR_SHADE_LANES;
    at.y = get_global_id(1);
    int4 size = view_info[CLR_VINFO_SIZE];
    if (at.x0 >= size.x)
        return;
    at.row = at.y * size.x;
    at.num_lanes = CLR_MIN(CLR_SHADE_LANES, size.x - at.x0);
    int main_pixels = size.x * size.y;
    /* Every run reads its samples (few are edges): whole aligned runs as vector loads. */
    lane_ints centre = load_run_ids(vis_id, 0, at), samples[CLR_SAMPLES];
    lane_int todo = (lane_int)(0);
    for (int s = 0; s < CLR_SAMPLES; ++s) {
        samples[s] = load_run_ids(vis_samples, s * main_pixels, at);
        todo |= samples[s].v != centre.v;
    }
    if (!lanes_any(todo))
        return;
    /* Edge pixels (a sample shows another triangle than the centre) are resolved anew, the
     * centre's triangle as well: shade's colour is the centre's, at the centre. */
    lane_int edge = todo;
    lane_float centre_x = run_centres_x(at, size), centre_y = (lane_float)(run_centre_y(at, size));
    /* One subpixel in NDC, x right and y up. */
    float subpixel_x = 2.0f / (float)(size.x * CLR_SUBPIXELS), subpixel_y = -2.0f / (float)(size.y * CLR_SUBPIXELS);
    /* Each distinct triangle of an edge pixel is a job: the triangle, the centroid of the
     * samples showing it (in NDC), their share of the pixel and the pixel's lane. Per round,
     * each edge lane's first sample not yet accounted for names its next triangle; the jobs of a
     * round are packed lane after lane, so that neighbouring jobs mostly show one triangle, and
     * shaded CLR_SHADE_LANES at a time: a run with a few edge pixels costs one shading round. */
    lane_ints job_id[CLR_SAMPLES], job_lane[CLR_SAMPLES];
    lane_floats job_x[CLR_SAMPLES], job_y[CLR_SAMPLES], job_share[CLR_SAMPLES];
    int jobs = 0;
    lane_int pending[CLR_SAMPLES];
    for (int s = 0; s < CLR_SAMPLES; ++s)
        pending[s] = edge;
    for (int round = 0; round < CLR_SAMPLES; ++round) {
        if (!lanes_any(todo))
            break;
        lane_ints ids = centre;
        lane_int found = (lane_int)(0);
        for (int s = 0; s < CLR_SAMPLES; ++s) {
            lane_int take = pending[s] & ~found;
            ids.v = take ? samples[s].v : ids.v;
            found |= take;
        }
        /* The samples showing the round's triangle: their count and the sum of their offsets. */
        lane_float count = (lane_float)(0.0f), offset_x = count, offset_y = count;
        for (int s = 0; s < CLR_SAMPLES; ++s) {
            lane_int same = found & pending[s] & (samples[s].v == ids.v);
            int2 d = sample_offset_subpixels(s);
            count += same ? (lane_float)(1.0f) : (lane_float)(0.0f);
            offset_x += same ? (lane_float)((float)d.x) : (lane_float)(0.0f);
            offset_y += same ? (lane_float)((float)d.y) : (lane_float)(0.0f);
            pending[s] &= ~same;
        }
        todo = (lane_int)(0);
        for (int s = 0; s < CLR_SAMPLES; ++s)
            todo |= pending[s];
        /* The centroid of those samples: in the triangle, as the mean of points inside it. */
        lane_float per_sample = lane_recip(CLR_MAX(count, 1.0f));
        lane_floats x = {centre_x + offset_x * per_sample * subpixel_x};
        lane_floats y = {centre_y + offset_y * per_sample * subpixel_y};
        lane_floats share = {count * (1.0f / (float)CLR_SAMPLES)};
        lane_ints taken = {found};
        for (int l = 0; l < CLR_SHADE_LANES; ++l) {
            if (!taken.s[l])
                continue;
            int chunk = jobs / CLR_SHADE_LANES, lane = jobs % CLR_SHADE_LANES;
            job_id[chunk].s[lane] = ids.s[l];
            job_lane[chunk].s[lane] = l;
            job_x[chunk].s[lane] = x.s[l];
            job_y[chunk].s[lane] = y.s[l];
            job_share[chunk].s[lane] = share.s[l];
            ++jobs;
        }
    }
    /* The last chunk's spare lanes repeat its last job (the same triangle: no extra round in
     * the shading), weighted 0. */
    int chunks = (jobs + CLR_SHADE_LANES - 1) / CLR_SHADE_LANES;
    for (int j = jobs; j < chunks * CLR_SHADE_LANES; ++j) {
        int chunk = j / CLR_SHADE_LANES, lane = j % CLR_SHADE_LANES;
        int last_chunk = (jobs - 1) / CLR_SHADE_LANES, last_lane = (jobs - 1) % CLR_SHADE_LANES;
        job_id[chunk].s[lane] = job_id[last_chunk].s[last_lane];
        job_lane[chunk].s[lane] = job_lane[last_chunk].s[last_lane];
        job_x[chunk].s[lane] = job_x[last_chunk].s[last_lane];
        job_y[chunk].s[lane] = job_y[last_chunk].s[last_lane];
        job_share[chunk].s[lane] = 0.0f;
    }
    /* The jobs' lanes lie anywhere in the view: every lane is a job of its own. */
    run_place jobs_at = at;
    jobs_at.num_lanes = CLR_SHADE_LANES;
    lane_floats sum_r, sum_g, sum_b;
    sum_r.v = (lane_float)(0.0f);
    sum_g.v = sum_r.v;
    sum_b.v = sum_r.v;
    for (int chunk = 0; chunk < CLR_SAMPLES; ++chunk) {
        if (chunk >= chunks)
            break;
        lane_floats c_r, c_g, c_b, dist;
        shade_run_at(job_id[chunk], jobs_at, size, job_x[chunk].v, job_y[chunk].v, lane_sqrt(job_share[chunk].v),
                     views, tris, pos_clip, pos_world, nrm_world, uvs, objects, object_flags, lights, num_lights,
                     tex_table, texels, tex_mips, env_texels, env_size, cube_texels, cube_mips, stats, 1, 1, 0, &c_r,
                     &c_g, &c_b, &dist);
        for (int l = 0; l < CLR_SHADE_LANES; ++l) {
            int pixel = job_lane[chunk].s[l];
            float w = job_share[chunk].s[l];
            sum_r.s[pixel] += c_r.s[l] * w;
            sum_g.s[pixel] += c_g.s[l] * w;
            sum_b.s[pixel] += c_b.s[l] * w;
        }
    }
    lane_ints edges = {edge};
    for (int l = 0; l < CLR_SHADE_LANES; ++l) {
        if (l >= at.num_lanes)
            break;
        if (!edges.s[l])
            continue;
        int p = at.row + at.x0 + l;
        rgb[3 * p] = sum_r.s[l];
        rgb[3 * p + 1] = sum_g.s[l];
        rgb[3 * p + 2] = sum_b.s[l];
    }
}
