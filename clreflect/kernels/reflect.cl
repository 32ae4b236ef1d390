/* reflect.cl: the traced-reflection stage, mirror pixels to reflected rays and their colours.
 *
 * Consumes: vis_id, tris, pos_clip (view 0's, the first num_verts), pos_world, nrm_world, uvs,
 *           objects, object_flags, views, view_info, lights, tex_table, texels, env_texels (as
 *           shade.cl); trace_flag int x main-view pixels (shade.cl: the pixels to trace);
 *           ray_hit float4 / ray_hit_id int x traced rays (trace.cl)
 *           vis_id from cube_first_pixel on: the cube faces' triangle ids, which a hybrid
 *           pixel's hint (trace_flag - CLR_TRACE_HINT, a texel of its cube map) points into
 * Produces: ray_counts int x runs of CLR_REFLECT_RUN main-view pixels along rows: each run's
 *           pixels to trace; ray_offsets int x runs + 1: their prefix sums, then the total
 *           ray_origin, ray_dir float4, ray_pixel int, trace_accum float4 x traced rays: the
 *           rays to trace as a dense list in pixel order (world space; origin.w = the weight
 *           the ray's colour carries into its pixel, 0: done; dir.w = 1 where the first hit
 *           is already in ray_hit / ray_hit_id), the main-view pixel of each, and the rgb
 *           gathered along it (w = the reflectivity k of the pixel's own surface)
 *           ray_hit, ray_hit_id of the rays whose hinted triangle their first bounce hits
 *           rgb float x 3 per main-view pixel: C = (1 - k) C_lit + k C_traced where traced
 *           stats[CLR_STAT_TRACED]: the rays the traversal takes (shade.cl counts the
 *           candidates), stats[CLR_STAT_HINTED]: those answered by their hint instead
 * Five kernels. count_rays (NDRange (runs per row rounded up, height)): the pixels of each run
 * that shade.cl flagged in trace_flag (every pixel of a traced reflector, those of a hybrid one
 * its cube map cannot answer). scan_rays (one work-group, common/scan.h): the runs' first ray
 * slots, and the total into stats. reflect_rays (as count_rays): per flagged pixel (the flag
 * cleared for the next frame), the surface point, shading normal and view vector rebuilt from
 * the visibility buffer as shade.cl builds them, and the mirrored ray leaving it ray_offset off
 * the surface on the eye's side, written at its run's next slot: the traced rays are dense, so
 * that the traversal and the hits' shading launch over them alone (the host reads the total).
 * A hybrid pixel's flag names the cube-map texel its march stopped at: the triangle the cube
 * faces show there is tested against the ray with trace.cl's watertight test, and where the ray
 * hits it and enters no other object's box before (hint_unobstructed), that is the ray's first
 * hit (ray_dir.w = 1: the traversal passes it over), bit for bit what the traversal finds.
 * shade_hits (a work-item per CLR_SHADE_LANES rays), once per bounce after trace.cl: each hit
 * lit with common/shade.h's lit_color (C_lit of the hit surface, seen from the reflection point:
 * V = -dir), weighted into trace_accum; a hit on a reflective surface adds (1 - k) of it and,
 * unless last_bounce, continues as the mirrored ray with weight times k; a miss adds the static
 * environment along the ray (black without one). composite_rays (a work-item per ray): the
 * gathered colour mixed into its pixel's rgb before output.
 * Knobs: CLR_WG_REFLECT (4), CLR_HINT_OBJECTS (64), CLR_SHADE_LANES (common/lanes.h), CLR_MAX_LIGHTS
 *        (common/shade.h), CLR_WG_SCAN and CLR_SCAN_RUN (common/scan.h).
 */
#include "common/layout.h"
#include "common/vecmath.h"
#include "common/lanes.h"
#include "common/texture.h"
#include "common/cubemap.h"
#include "common/scan.h"
#include "common/shade.h"
#include "common/raytri.h"

#ifndef CLR_WG_REFLECT
#define CLR_WG_REFLECT 4
#endif
/* Hints are tested in scenes of at most this many objects (each hinted ray meets every
 * object's box); beyond, a hybrid pixel's ray is traversed. */
#ifndef CLR_HINT_OBJECTS
#define CLR_HINT_OBJECTS 64
#endif
/* An object box the ray enters within this share of its length before the hinted hit does
 * not count: the hit object's own box (widened by rounding) and surfaces touching it. */
#define CLR_HINT_SLACK 1e-3f

/* Runs of CLR_REFLECT_RUN (layout.h) pixels in one main-view row: shifts, it being a power of two. */
#define CLR_RUNS_PER_ROW(width) (((width) + CLR_REFLECT_RUN - 1) / CLR_REFLECT_RUN)

/* The ray leaving surface point p with unit shading normal n, mirrored from the unit direction
 * `incoming`: its start is `offset` off the surface on the incoming ray's side. */
static inline void mirrored_ray(float4 p, float4 n, float4 incoming, float offset, float4 *origin, float4 *dir)
{
    float d_dot_n = dot3(incoming, n);
    float side = d_dot_n > 0.0f ? -offset : offset;
    *origin = (float4)(p.x + side * n.x, p.y + side * n.y, p.z + side * n.z, 0.0f);
    *dir = normalize3(incoming - n * (2.0f * d_dot_n));
}

/* Whether the world-space ray of frame f (direction dir) may take the hinted hit at t_hit as
 * its nearest: it enters no object's box before (the reflector's own excepted: hybrid traces
 * every pixel of a reflector that is not convex, so a convex one's rays cannot meet it again).
 * The march found the hit on a surface its capture centre sees; this makes sure that nothing
 * it stepped past (a crate's corner between two march steps) stands in the way. Each object's
 * world box is tested first; where the ray enters it, its oriented box decides (rotated
 * objects), in q = N^T (p - translation), N the object's NORMAL_FROM_MODEL rows: the map is
 * affine, so the ray keeps its parameter t there. */
static inline int hint_unobstructed(ray_frame f, float4 dir, float t_hit, int reflector,
                                    __global const float4 *restrict objects, int num_objects)
{
    float t_before = t_hit * (1.0f - CLR_HINT_SLACK);
    for (int o = 0; o < num_objects; ++o) {
        __global const float4 *restrict rows = objects + o * CLR_OBJ_ROWS;
        if (o == reflector || enter_box(f, rows[CLR_OBJ_BOUNDS_MIN], rows[CLR_OBJ_BOUNDS_MAX], t_before) < 0.0f)
            continue;
        __global const float4 *restrict m = rows + CLR_OBJ_WORLD_FROM_MODEL;
        __global const float4 *restrict n = rows + CLR_OBJ_NORMAL_FROM_MODEL;
        float4 rel = f.org - (float4)(m[0].w, m[1].w, m[2].w, 0.0f);
        float4 q_org = n[0] * rel.x + n[1] * rel.y + n[2] * rel.z;
        float4 q_dir = n[0] * dir.x + n[1] * dir.y + n[2] * dir.z;
        if (enter_box(frame_of(q_org, q_dir), rows[CLR_OBJ_ORIENTED_MIN], rows[CLR_OBJ_ORIENTED_MAX], t_before) >= 0.0f)
            return 0;
    }
    return 1;
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_REFLECT, 1, 1)))
void count_rays(__global const int4 *restrict view_info,
                __global const int *restrict trace_flag,
                __global int *restrict ray_counts)
{
    int4 size = view_info[CLR_VINFO_SIZE];
    int run = get_global_id(0), y = get_global_id(1), runs = CLR_RUNS_PER_ROW(size.x);
    if (run >= runs)
        return;
    int count = 0;
    for (int l = 0; l < CLR_REFLECT_RUN; ++l) {
        int x = run * CLR_REFLECT_RUN + l;
        if (x >= size.x)
            break;
        count += trace_flag[size.w + y * size.x + x] != 0;
    }
    ray_counts[y * runs + run] = count;
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_SCAN, 1, 1)))
void scan_rays(__global const int *restrict ray_counts,
               __global int *restrict ray_offsets,
               __global int *restrict stats,
               int num_runs)
{
    __local int sums[2 * CLR_WG_SCAN];
    int total = scan_counts(ray_counts, ray_offsets, num_runs, sums);
    if (get_local_id(0) == 0)
        stats[CLR_STAT_TRACED] = total;
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_REFLECT, 1, 1)))
void reflect_rays(__global const int *restrict vis_id,
                  __global const int4 *restrict tris,
                  __global const float4 *restrict pos_clip,
                  __global const float4 *restrict pos_world,
                  __global const float4 *restrict nrm_world,
                  __global const float4 *restrict objects,
                  __global const int4 *restrict object_flags,
                  __global const float4 *restrict views,
                  __global const int4 *restrict view_info,
                  __global const int *restrict ray_offsets,
                  __global int *restrict trace_flag,
                  __global float4 *restrict ray_origin,
                  __global float4 *restrict ray_dir,
                  __global int *restrict ray_pixel,
                  __global float4 *restrict trace_accum,
                  __global float4 *restrict ray_hit,
                  __global int *restrict ray_hit_id,
                  __global int *restrict stats,
                  int cube_first_pixel, int num_objects, float ray_offset)
{
    int4 size = view_info[CLR_VINFO_SIZE];
    int run = get_global_id(0), y = get_global_id(1), runs = CLR_RUNS_PER_ROW(size.x);
    if (run >= runs)
        return;
    float4 eye = views[CLR_VIEW_EYE];
    /* Pixel centres in NDC, as shade.cl samples them. */
    float ny = 1.0f - 2.0f * ((float)y + 0.5f) / (float)size.y;
    /* A run without rays has no flags to clear either. */
    int slot = ray_offsets[y * runs + run];
    if (slot == ray_offsets[y * runs + run + 1])
        return;
    int hinted = 0;
    for (int l = 0; l < CLR_REFLECT_RUN; ++l) {
        int x = run * CLR_REFLECT_RUN + l;
        if (x >= size.x)
            break;
        int pixel = size.w + y * size.x + x;
        int flag = trace_flag[pixel];
        if (!flag)
            continue;
        trace_flag[pixel] = 0;
        /* The hint's id first: its load (the cube faces' ids, read along the reflections, so
         * often a cache miss) overlaps the ray's arithmetic. */
        int hint = flag >= CLR_TRACE_HINT && num_objects <= CLR_HINT_OBJECTS
                       ? vis_id[cube_first_pixel + flag - CLR_TRACE_HINT]
                       : -1;
        int4 t = tris[vis_id[pixel]];
        /* shade.cl's perspective-correct barycentrics: b_k ~ (c_k+1 x c_k+2) . (nx, ny, 1)
         * over clip-space (x, y, w); their sum is negative on a back face. */
        float nx = ((float)x + 0.5f) * (2.0f / (float)size.x) - 1.0f;
        float4 c0 = pos_clip[t.x], c1 = pos_clip[t.y], c2 = pos_clip[t.z];
        float b0 = nx * (c1.y * c2.w - c1.w * c2.y) + ny * (c1.w * c2.x - c1.x * c2.w) + (c1.x * c2.y - c1.y * c2.x);
        float b1 = nx * (c2.y * c0.w - c2.w * c0.y) + ny * (c2.w * c0.x - c2.x * c0.w) + (c2.x * c0.y - c2.y * c0.x);
        float b2 = nx * (c0.y * c1.w - c0.w * c1.y) + ny * (c0.w * c1.x - c0.x * c1.w) + (c0.x * c1.y - c0.y * c1.x);
        float b_sum = b0 + b1 + b2;
        float inv_sum = 1.0f / b_sum;
        float4 p = (pos_world[t.x] * b0 + pos_world[t.y] * b1 + pos_world[t.z] * b2) * inv_sum;
        float4 n = normalize3((nrm_world[t.x] * b0 + nrm_world[t.y] * b1 + nrm_world[t.z] * b2) * inv_sum);
        int two_sided = object_flags[t.w * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_NONE;
        n = two_sided && b_sum < 0.0f ? -n : n;
        float4 origin, dir;
        mirrored_ray(p, n, normalize3(p - eye), ray_offset, &origin, &dir);
        if (hint >= 0) {
            int4 h = tris[hint];
            float4 v0 = pos_world[h.x], v1 = pos_world[h.y], v2 = pos_world[h.z];
            /* The slot flags of bvh.cl's bvh_tri_v: back faces culled, a live triangle. */
            v0.w = object_flags[h.w * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_BACK ? 1.0f : 0.0f;
            v1.w = 1.0f;
            float t_hit = CLR_TRACE_FAR, u = 0.0f, v = 0.0f;
            ray_frame f = frame_of(origin, dir);
            if (hit_triangle(f, dir, v0, v1, v2, &t_hit, &u, &v) &&
                hint_unobstructed(f, dir, t_hit, t.w, objects, num_objects)) {
                ray_hit[slot] = (float4)(u, v, t_hit, 0.0f);
                ray_hit_id[slot] = hint;
                dir.w = 1.0f;
                ++hinted;
            }
        }
        float k = objects[t.w * CLR_OBJ_ROWS + CLR_OBJ_EMISSIVE].w;
        origin.w = k;
        ray_origin[slot] = origin;
        ray_dir[slot] = dir;
        ray_pixel[slot] = y * size.x + x;
        trace_accum[slot] = (float4)(0.0f, 0.0f, 0.0f, k);
        ++slot;
    }
    if (hinted) {
        atomic_sub(stats + CLR_STAT_TRACED, hinted);
        atomic_add(stats + CLR_STAT_HINTED, hinted);
    }
}

/* What shade_hits gathers per lane before lighting: the hit point, its shading normal (turned
 * towards the ray on two-sided back faces), its uv, the ray and the hit's object. */
typedef struct {
    lane_floats px, py, pz, nx, ny, nz, u, v, dx, dy, dz, weight;
    lane_ints obj, hit;
} ray_lanes;

static inline ray_lanes gather_hits(int first, int num_rays, __global const float4 *restrict ray_origin,
                                    __global const float4 *restrict ray_dir, __global const float4 *restrict ray_hit,
                                    __global const int *restrict ray_hit_id, __global const int4 *restrict tris,
                                    __global const float4 *restrict pos_world,
                                    __global const float4 *restrict nrm_world, __global const float2 *restrict uvs,
                                    __global const int4 *restrict object_flags)
{
    ray_lanes r;
    for (int l = 0; l < CLR_SHADE_LANES; ++l) {
        int i = first + l;
        float4 org = i < num_rays ? ray_origin[i] : (float4)(0.0f);
        float4 d = org.w > 0.0f ? ray_dir[i] : (float4)(0.0f, 0.0f, 1.0f, 0.0f);
        int id = org.w > 0.0f ? ray_hit_id[i] : -1;
        /* Lanes without a hit light a fixed finite point. */
        float4 p = (float4)(0.0f), n = (float4)(0.0f, 0.0f, 1.0f, 0.0f);
        float2 uv = (float2)(0.0f);
        int obj = 0;
        if (id >= 0) {
            int4 t = tris[id];
            float4 h = ray_hit[i];
            float b0 = 1.0f - h.x - h.y;
            float4 w0 = pos_world[t.x], w1 = pos_world[t.y], w2 = pos_world[t.z];
            p = w0 * b0 + w1 * h.x + w2 * h.y;
            n = normalize3(nrm_world[t.x] * b0 + nrm_world[t.y] * h.x + nrm_world[t.z] * h.y);
            uv = uvs[t.x] * b0 + uvs[t.y] * h.x + uvs[t.z] * h.y;
            int back = dot3(cross3(w1 - w0, w2 - w0), d) > 0.0f;
            n = back && object_flags[t.w * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_NONE ? -n : n;
            obj = t.w;
        }
        r.px.s[l] = p.x;
        r.py.s[l] = p.y;
        r.pz.s[l] = p.z;
        r.nx.s[l] = n.x;
        r.ny.s[l] = n.y;
        r.nz.s[l] = n.z;
        r.u.s[l] = uv.x;
        r.v.s[l] = uv.y;
        r.dx.s[l] = d.x;
        r.dy.s[l] = d.y;
        r.dz.s[l] = d.z;
        r.weight.s[l] = CLR_MAX(org.w, 0.0f);
        r.obj.s[l] = obj;
        r.hit.s[l] = id >= 0 ? -1 : 0;
    }
    return r;
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_REFLECT, 1, 1)))
void shade_hits(__global const float4 *restrict ray_hit,
                __global const int *restrict ray_hit_id,
                __global const int4 *restrict tris,
                __global const float4 *restrict pos_world,
                __global const float4 *restrict nrm_world,
                __global const float2 *restrict uvs,
                __global const float4 *restrict objects,
                __global const int4 *restrict object_flags,
                __global const float4 *restrict lights,
                __global const int4 *restrict tex_table,
                __global const float4 *restrict texels,
                __global const float4 *restrict env_texels,
                __global float4 *restrict ray_origin,
                __global float4 *restrict ray_dir,
                __global float4 *restrict trace_accum,
                int num_rays, int num_lights, int env_size, int last_bounce, float ray_offset)
{
    int first = get_global_id(0) * CLR_SHADE_LANES;
    if (first >= num_rays)
        return;
    ray_lanes r = gather_hits(first, num_rays, ray_origin, ray_dir, ray_hit, ray_hit_id, tris, pos_world, nrm_world,
                              uvs, object_flags);
    lane_vec3 p = lv(r.px.v, r.py.v, r.pz.v), n = lv(r.nx.v, r.ny.v, r.nz.v);
    lane_vec3 v = lv(-r.dx.v, -r.dy.v, -r.dz.v);
    lane_float zero = (lane_float)(0.0f);
    lane_vec3 color = lv(zero, zero, zero);
    lane_floats k = {zero};
    /* One round per distinct object among the hit lanes, its material uniform (as shade.cl's
     * object rounds); other lanes sample at the round's first lane. */
    lane_int todo = r.hit.v;
    for (int round = 0; round < CLR_SHADE_LANES; ++round) {
        if (!lanes_any(todo))
            break;
        int lead = lanes_first(todo);
        int obj = r.obj.s[lead];
        lane_int mine = todo & (r.obj.v == obj);
        todo &= ~mine;
        __global const float4 *restrict rows = objects + obj * CLR_OBJ_ROWS;
        int4 flags = object_flags[obj * CLR_OFL_ROWS + CLR_OFL_SHADING];
        float4 c = rows[CLR_OBJ_COLOR], e = rows[CLR_OBJ_EMISSIVE];
        lane_float tex_u = mine ? r.u.v : (lane_float)(r.u.s[lead]);
        lane_float tex_v = mine ? r.v.v : (lane_float)(r.v.s[lead]);
        lane_vec3 base = lv_splat(c), emissive = lv_splat(e);
        if (flags.z >= 0)
            base = lv_mul(base, sample_texture_lanes(texels, tex_table[flags.z], tex_u, tex_v));
        if (flags.w >= 0)
            emissive = sample_texture_lanes(texels, tex_table[flags.w], tex_u, tex_v);
        lane_vec3 lit = lit_color(p, n, v, base, emissive, rows[CLR_OBJ_SPECULAR], c.w,
                                  flags.x == CLR_SPECULAR_BLINN, lights, num_lights);
        color = lv(mine ? lit.x : color.x, mine ? lit.y : color.y, mine ? lit.z : color.z);
        k.v = mine ? (lane_float)(e.w) : k.v;
    }
    lane_floats c_r = {color.x}, c_g = {color.y}, c_b = {color.z};
    for (int l = 0; l < CLR_SHADE_LANES; ++l) {
        int i = first + l;
        float weight = r.weight.s[l];
        if (i >= num_rays || weight <= 0.0f)
            continue;
        float4 d = (float4)(r.dx.s[l], r.dy.s[l], r.dz.s[l], 0.0f);
        float4 seen = (float4)(c_r.s[l], c_g.s[l], c_b.s[l], 0.0f);
        float next_weight = 0.0f;
        float4 origin = (float4)(0.0f), dir = d;
        if (!r.hit.s[l]) {
            seen = env_size > 0 ? sample_cube_bilinear(env_texels, env_size, d) : (float4)(0.0f);
        } else if (k.s[l] > 0.0f && !last_bounce) {
            seen *= 1.0f - k.s[l];
            next_weight = weight * k.s[l];
            float4 hit_p = (float4)(r.px.s[l], r.py.s[l], r.pz.s[l], 0.0f);
            float4 hit_n = (float4)(r.nx.s[l], r.ny.s[l], r.nz.s[l], 0.0f);
            mirrored_ray(hit_p, hit_n, d, ray_offset, &origin, &dir);
        }
        float4 acc = trace_accum[i];
        trace_accum[i] = (float4)(acc.x + weight * seen.x, acc.y + weight * seen.y, acc.z + weight * seen.z, acc.w);
        origin.w = next_weight;
        ray_origin[i] = origin;
        ray_dir[i] = dir;
    }
}

__kernel __attribute__((reqd_work_group_size(CLR_WG_REFLECT, 1, 1)))
void composite_rays(__global const float4 *restrict trace_accum,
                    __global const int *restrict ray_pixel,
                    __global float *restrict rgb,
                    int num_rays)
{
    int i = get_global_id(0);
    if (i >= num_rays)
        return;
    float4 acc = trace_accum[i];
    if (acc.w <= 0.0f)
        return;
    float keep = 1.0f - acc.w;
    int pixel = ray_pixel[i];
    rgb[3 * pixel] = rgb[3 * pixel] * keep + acc.x;
    rgb[3 * pixel + 1] = rgb[3 * pixel + 1] * keep + acc.y;
    rgb[3 * pixel + 2] = rgb[3 * pixel + 2] * keep + acc.z;
}
