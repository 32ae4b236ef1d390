/* trace.cl: the traversal stage, rays to their nearest triangle hits through the BVH.
 *
 * Consumes: ray_origin float4 x num_rays: world-space origin, w = the ray's weight (<= 0: no ray)
 *           ray_dir    float4 x num_rays: world-space unit direction, w = 1 where the ray's hit
 *                      is already in ray_hit / ray_hit_id (else 0)
 *           bvh_lo, bvh_hi, bvh_tri_v, bvh_tri_id (bvh.cl): the hierarchy over num_leaves leaves
 * Produces: ray_hit    float4 x num_rays: (u, v, t, 0), the hit's barycentric weights of its
 *                      vertices 1 and 2 and its distance along the direction
 *           ray_hit_id int    x num_rays: the hit triangle, -1 for a miss or no ray
 * Hits are the nearest with t > 0 on live slots (v1.w = 1); back faces (cross(v1 - v0, v2 - v0) . dir > 0) of triangles
 * marked culled in bvh_tri_v are passed through. The ray-triangle test is common/raytri.h's
 * watertight one. A ray whose dir.w is not 0 (reflect.cl verified a hybrid pixel's hinted
 * triangle) is passed over.
 * The traversal walks the implicit tree from the root, nearer child first, the other pushed
 * on a stack of CLR_TRACE_STACK entries (the tree's depth, which the host checks against it),
 * at most CLR_TRACE_STEPS node visits (the host keeps 2 num_leaves below it, so no walk is
 * cut short).
 * NDRange (num_rays rounded up to CLR_WG_TRACE), a ray per work-item.
 * Knobs: CLR_WG_TRACE (64), CLR_TRACE_STACK (32), CLR_TRACE_STEPS (1 << 22), CLR_BVH_LEAF (4).
 */
#include "common/layout.h"
#include "common/raytri.h"

#ifndef CLR_WG_TRACE
#define CLR_WG_TRACE 64
#endif
#ifndef CLR_TRACE_STACK
#define CLR_TRACE_STACK 32
#endif
#ifndef CLR_TRACE_STEPS
#define CLR_TRACE_STEPS (1 << 22)
#endif
#ifndef CLR_BVH_LEAF
#define CLR_BVH_LEAF 4
#endif
__kernel __attribute__((reqd_work_group_size(CLR_WG_TRACE, 1, 1)))
void trace_nearest(__global const float4 *restrict ray_origin,
                   __global const float4 *restrict ray_dir,
                   __global const float4 *restrict bvh_lo,
                   __global const float4 *restrict bvh_hi,
                   __global const float4 *restrict bvh_tri_v,
                   __global const int *restrict bvh_tri_id,
                   __global float4 *restrict ray_hit,
                   __global int *restrict ray_hit_id,
                   int num_rays, int num_leaves)
{
    int i = get_global_id(0);
    if (i >= num_rays)
        return;
    float4 org = ray_origin[i];
    if (org.w <= 0.0f) {
        ray_hit_id[i] = -1;
        return;
    }
    float4 dir = ray_dir[i];
    if (dir.w != 0.0f)
        return;
    ray_frame f = frame_of(org, dir);
    float t_best = CLR_TRACE_FAR, u = 0.0f, v = 0.0f;
    int best_slot = -1;
    /* The deferred farther children and their entry distances, skipped once a nearer hit is found. */
    int stack[CLR_TRACE_STACK];
    float stack_t[CLR_TRACE_STACK];
    int depth = 0;
    int node = enter_box(f, bvh_lo[1], bvh_hi[1], t_best) >= 0.0f ? 1 : 0;
    for (int step = 0; step < CLR_TRACE_STEPS; ++step) {
        if (node == 0) {
            if (depth == 0)
                break;
            --depth;
            if (stack_t[depth] >= t_best)
                continue;
            node = stack[depth];
        }
        if (node >= num_leaves) {
            int first = (node - num_leaves) * CLR_BVH_LEAF;
            for (int s = first; s < first + CLR_BVH_LEAF; ++s) {
                if (hit_triangle(f, dir, bvh_tri_v[3 * s], bvh_tri_v[3 * s + 1], bvh_tri_v[3 * s + 2], &t_best, &u, &v))
                    best_slot = s;
            }
            node = 0;
            continue;
        }
        int left = 2 * node, right = left + 1;
        float t_left = enter_box(f, bvh_lo[left], bvh_hi[left], t_best);
        float t_right = enter_box(f, bvh_lo[right], bvh_hi[right], t_best);
        if (t_left >= 0.0f && t_right >= 0.0f) {
            int left_first = t_left <= t_right;
            stack[depth] = left_first ? right : left;
            stack_t[depth++] = left_first ? t_right : t_left;
            node = left_first ? left : right;
        } else {
            node = t_left >= 0.0f ? left : (t_right >= 0.0f ? right : 0);
        }
    }
    ray_hit[i] = (float4)(u, v, best_slot >= 0 ? t_best : 0.0f, 0.0f);
    ray_hit_id[i] = best_slot >= 0 ? bvh_tri_id[best_slot] : -1;
}
