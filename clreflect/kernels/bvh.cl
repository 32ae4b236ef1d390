/* bvh.cl: the BVH build stage, world-space triangles to a bounding-volume hierarchy.
 *
 * Consumes: tris         int4   x the frame's triangles (i0, i1, i2, object), of which the
 *                        tree takes num_tris: all but [first_skipped, first_skipped + num_skipped)
 *           pos_world    float4 x num_verts, world space (vertex.cl)
 *           object_flags int4   x CLR_OFL_ROWS per object (SHADING.y: the cull mode)
 *           bvh_bounds   float4 x 2: (lo, hi) of every world-space vertex, from the host
 * Produces: bvh_keys     uint   x num_tris: 30-bit Morton codes of the centroids, sorted
 *           bvh_values   int    x num_tris: the triangle of each key
 *           bvh_keys_swap, bvh_values_swap (uint, int x num_tris): the radix passes' other half
 *           radix_counts int    x CLR_RADIX x num_groups, radix_offsets int x that + 1: one
 *                        pass's digit counts per block of keys and their prefix sums
 *           bvh_tri_v    float4 x 3 * num_keys: the sorted triangles' world-space vertices,
 *                        slot s at [3 s, 3 s + 2]; [3 s].w = 1 where back faces are culled,
 *                        [3 s + 1].w = 1 for a triangle, 0 for padding (written up to the
 *                        last leaf that holds a triangle; later leaves are empty boxes)
 *           bvh_tri_id   int    x num_keys: each slot's triangle (-1: padding; as bvh_tri_v)
 *           bvh_lo, bvh_hi float4 x 2 * num_leaves: node boxes of an implicit complete
 *                        binary tree, root at 1, children of n at 2n and 2n + 1, leaf l at
 *                        num_leaves + l holding slots [CLR_BVH_LEAF l, CLR_BVH_LEAF (l + 1));
 *                        an empty box has lo > hi (finite: +-CLR_BVH_FAR)
 * num_keys is a power of two >= num_tris and >= CLR_BVH_LEAF; num_leaves = num_keys /
 * CLR_BVH_LEAF. Launches, in order: morton_codes (a work-item per triangle); per radix pass
 * (shift = 0, CLR_RADIX_BITS, ... below the codes' 30 bits, least significant digit first):
 * radix_count (a group per CLR_RADIX_BLOCK keys, num_groups of them), radix_scan (one
 * group), radix_scatter (as radix_count), the host swapping bvh_keys / bvh_values with their
 * _swap buffers between passes so that the last pass lands in bvh_keys; bvh_leaves (a
 * work-item per leaf); bvh_levels bottom up, each launch a level's nodes and, within each
 * work-group of CLR_WG_BVH of them, their ancestors up to log2(CLR_WG_BVH) levels above (so
 * 4096 leaves take 2 launches, not 12: each launch costs more than its work). The sort is an
 * LSD radix sort, stable, so equal codes keep the triangles' order: per block, each work-item
 * counts its run of keys' digits in its own column of local memory; the scan turns the
 * blocks' counts into where each (digit, block) starts; the scatter writes each run's keys
 * from there in order. No atomics; every loop bounded by a macro.
 * Knobs: CLR_WG_BVH (64), CLR_RADIX_BITS (6: digit bits per pass), CLR_RADIX_RUN (16: keys
 *        per work-item of a radix group), CLR_BVH_LEAF (4: triangles per leaf), CLR_WG_SCAN
 *        and CLR_SCAN_RUN (common/scan.h).
 */
#include "common/layout.h"
#include "common/ops.h"
#include "common/scan.h"
#include "common/vecmath.h"

#ifndef CLR_WG_BVH
#define CLR_WG_BVH 64
#endif
#ifndef CLR_RADIX_BITS
#define CLR_RADIX_BITS 6
#endif
#ifndef CLR_RADIX_RUN
#define CLR_RADIX_RUN 16
#endif
#ifndef CLR_BVH_LEAF
#define CLR_BVH_LEAF 4
#endif
/* Digits per pass, keys per radix group, and the rows of digits each work-item of a group
 * reduces (more than one where CLR_RADIX > CLR_WG_BVH). */
#define CLR_RADIX (1 << CLR_RADIX_BITS)
#define CLR_RADIX_BLOCK (CLR_WG_BVH * CLR_RADIX_RUN)
#define CLR_RADIX_ROWS ((CLR_RADIX + CLR_WG_BVH - 1) / CLR_WG_BVH)
/* Empty boxes span [+FAR, -FAR]: finite, and far enough that the traversal's slab products
 * (1 / CLR_BVH_FAR at most per unit) stay finite too. */
#define CLR_BVH_FAR 1e18f

/* The 10 low bits of x spread to every third bit. */
static inline uint spread_bits(uint x)
{
    x = (x | (x << 16)) & 0x030000ffu;
    x = (x | (x << 8)) & 0x0300f00fu;
    x = (x | (x << 4)) & 0x030c30c3u;
    return (x | (x << 2)) & 0x09249249u;
}

/* One key per triangle but the num_skipped from first_skipped on (the triangles no ray can
 * hit: a lone convex hybrid reflector's): the Morton code of its centroid in the scene's box
 * (world space), quantized to 1024 steps per axis: 30 bits (the host's MORTON_BITS). */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void morton_codes(__global const int4 *restrict tris,
                  __global const float4 *restrict pos_world,
                  __global const float4 *restrict bvh_bounds,
                  __global uint *restrict bvh_keys,
                  __global int *restrict bvh_values,
                  int num_tris, int first_skipped, int num_skipped)
{
    int i = get_global_id(0);
    if (i >= num_tris)
        return;
    int tri = i < first_skipped ? i : i + num_skipped;
    int4 t = tris[tri];
    float4 lo = bvh_bounds[0], hi = bvh_bounds[1];
    float4 extent = hi - lo;
    float4 scale = (float4)(extent.x > 0.0f ? 1023.0f / extent.x : 0.0f, extent.y > 0.0f ? 1023.0f / extent.y : 0.0f,
                            extent.z > 0.0f ? 1023.0f / extent.z : 0.0f, 0.0f);
    float4 c = (pos_world[t.x] + pos_world[t.y] + pos_world[t.z]) * (1.0f / 3.0f);
    float4 q = (c - lo) * scale;
    q = CLR_CLAMP(q, (float4)(0.0f), (float4)(1023.0f));
    bvh_keys[i] = (spread_bits((uint)q.x) << 2) | (spread_bits((uint)q.y) << 1) | spread_bits((uint)q.z);
    bvh_values[i] = tri;
}

/* The radix sort's digit of `key` in pass `shift` (its low bit). */
#define CLR_DIGIT(key, shift) (((key) >> (shift)) & (CLR_RADIX - 1))

/* counts[d CLR_WG_BVH + item]: how many of work-item `item`'s run of keys (CLR_RADIX_RUN
 * consecutive keys of its group's block, those below num_keys) have digit d. Each work-item
 * writes its own column only: no atomics. */
static inline void count_run(__global const uint *restrict keys, int first, int num_keys, int shift,
                             __local int *counts, int item)
{
    for (int d = 0; d < CLR_RADIX; ++d)
        counts[d * CLR_WG_BVH + item] = 0;
    for (int k = 0; k < CLR_RADIX_RUN; ++k) {
        int i = first + k;
        if (i < num_keys)
            ++counts[CLR_DIGIT(keys[i], shift) * CLR_WG_BVH + item];
    }
}

/* Pass `shift` of the radix sort, first half: per group, how many of its block's keys have
 * each digit, digit-major (radix_counts[d num_groups + group]) so that one scan of them gives
 * every (digit, group)'s first destination in key order. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void radix_count(__global const uint *restrict bvh_keys,
                 __global int *restrict radix_counts,
                 int num_keys, int shift, int num_groups)
{
    __local int counts[CLR_RADIX * CLR_WG_BVH];
    int item = get_local_id(0), group = get_group_id(0);
    count_run(bvh_keys, group * CLR_RADIX_BLOCK + item * CLR_RADIX_RUN, num_keys, shift, counts, item);
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int r = 0; r < CLR_RADIX_ROWS; ++r) {
        int d = r * CLR_WG_BVH + item;
        if (d < CLR_RADIX) {
            int total = 0;
            for (int j = 0; j < CLR_WG_BVH; ++j)
                total += counts[d * CLR_WG_BVH + j];
            radix_counts[d * num_groups + group] = total;
        }
    }
}

/* Between the halves of a pass: the counts' exclusive prefix sums (one work-group). */
__kernel __attribute__((reqd_work_group_size(CLR_WG_SCAN, 1, 1)))
void radix_scan(__global const int *restrict radix_counts, __global int *restrict radix_offsets, int num_counts)
{
    __local int sums[2 * CLR_WG_SCAN];
    scan_counts(radix_counts, radix_offsets, num_counts, sums);
}

/* Pass `shift`, second half: every key (and its value) to its place in bvh_keys_swap, stable:
 * keys of one digit keep their order, block by block, run by run, key by key. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void radix_scatter(__global const uint *restrict bvh_keys,
                   __global const int *restrict bvh_values,
                   __global const int *restrict radix_offsets,
                   __global uint *restrict bvh_keys_swap,
                   __global int *restrict bvh_values_swap,
                   int num_keys, int shift, int num_groups)
{
    __local int counts[CLR_RADIX * CLR_WG_BVH];
    int item = get_local_id(0), group = get_group_id(0);
    int first = group * CLR_RADIX_BLOCK + item * CLR_RADIX_RUN;
    count_run(bvh_keys, first, num_keys, shift, counts, item);
    barrier(CLK_LOCAL_MEM_FENCE);
    /* Each digit's row of run counts becomes the runs' first destinations. */
    for (int r = 0; r < CLR_RADIX_ROWS; ++r) {
        int d = r * CLR_WG_BVH + item;
        if (d < CLR_RADIX) {
            int next = radix_offsets[d * num_groups + group];
            for (int j = 0; j < CLR_WG_BVH; ++j) {
                int count = counts[d * CLR_WG_BVH + j];
                counts[d * CLR_WG_BVH + j] = next;
                next += count;
            }
        }
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int k = 0; k < CLR_RADIX_RUN; ++k) {
        int i = first + k;
        if (i < num_keys) {
            uint key = bvh_keys[i];
            int slot = CLR_DIGIT(key, shift) * CLR_WG_BVH + item;
            int to = counts[slot];
            counts[slot] = to + 1;
            bvh_keys_swap[to] = key;
            bvh_values_swap[to] = bvh_values[i];
        }
    }
}

/* Leaf l: its CLR_BVH_LEAF sorted triangles gathered into leaf order and bounded. Leaves past
 * the last triangle get their empty box only: no ray enters them, so their slots go unread. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void bvh_leaves(__global const int4 *restrict tris,
                __global const float4 *restrict pos_world,
                __global const int4 *restrict object_flags,
                __global const int *restrict bvh_values,
                __global float4 *restrict bvh_tri_v,
                __global int *restrict bvh_tri_id,
                __global float4 *restrict bvh_lo,
                __global float4 *restrict bvh_hi,
                int num_tris, int num_leaves)
{
    int leaf = get_global_id(0);
    if (leaf >= num_leaves)
        return;
    float4 lo = (float4)(CLR_BVH_FAR), hi = (float4)(-CLR_BVH_FAR);
    if (leaf * CLR_BVH_LEAF < num_tris) {
        for (int s = 0; s < CLR_BVH_LEAF; ++s) {
            int slot = leaf * CLR_BVH_LEAF + s;
            int id = slot < num_tris ? bvh_values[slot] : -1;
            bvh_tri_id[slot] = id;
            float4 v0 = (float4)(0.0f), v1 = v0, v2 = v0;
            if (id >= 0) {
                int4 t = tris[id];
                v0 = pos_world[t.x];
                v1 = pos_world[t.y];
                v2 = pos_world[t.z];
                lo = CLR_MIN(lo, CLR_MIN(v0, CLR_MIN(v1, v2)));
                hi = CLR_MAX(hi, CLR_MAX(v0, CLR_MAX(v1, v2)));
                v0.w = object_flags[t.w * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_BACK ? 1.0f : 0.0f;
                v1.w = 1.0f;
                v2.w = 0.0f;
            }
            bvh_tri_v[3 * slot] = v0;
            bvh_tri_v[3 * slot + 1] = v1;
            bvh_tri_v[3 * slot + 2] = v2;
        }
    }
    bvh_lo[num_leaves + leaf] = lo;
    bvh_hi[num_leaves + leaf] = hi;
}

/* Nodes [level_first, 2 level_first) (level_first a power of two), each the union of its two
 * children's boxes, and then, per work-group, the parents of its nodes, their parents, ... in
 * local memory, as long as the group has two nodes to join and the level exists: a work-group
 * of CLR_WG_BVH nodes finishes log2(CLR_WG_BVH) levels above them, and the host's next launch
 * starts at level_first / (2 CLR_WG_BVH). Node k of a level's first index f has its parent at
 * f / 2 + k / 2, so a group's nodes' ancestors stay the group's. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void bvh_levels(__global float4 *restrict bvh_lo, __global float4 *restrict bvh_hi, int level_first)
{
    __local float4 group_lo[CLR_WG_BVH], group_hi[CLR_WG_BVH];
    int item = get_local_id(0);
    /* This item's node's place in its level, and the group's first place. */
    int place = get_global_id(0), first_place = get_group_id(0) * CLR_WG_BVH;
    float4 lo = (float4)(CLR_BVH_FAR), hi = (float4)(-CLR_BVH_FAR);
    if (place < level_first) {
        int node = level_first + place;
        lo = CLR_MIN(bvh_lo[2 * node], bvh_lo[2 * node + 1]);
        hi = CLR_MAX(bvh_hi[2 * node], bvh_hi[2 * node + 1]);
        bvh_lo[node] = lo;
        bvh_hi[node] = hi;
    }
    group_lo[item] = lo;
    group_hi[item] = hi;
    int first = level_first;
    for (int width = CLR_WG_BVH / 2; width >= 1; width /= 2) {
        barrier(CLK_LOCAL_MEM_FENCE);
        first /= 2;
        first_place /= 2;
        if (item < width) {
            lo = CLR_MIN(group_lo[2 * item], group_lo[2 * item + 1]);
            hi = CLR_MAX(group_hi[2 * item], group_hi[2 * item + 1]);
        }
        barrier(CLK_LOCAL_MEM_FENCE);
        if (item < width) {
            group_lo[item] = lo;
            group_hi[item] = hi;
            if (first_place + item < first) {
                bvh_lo[first + first_place + item] = lo;
                bvh_hi[first + first_place + item] = hi;
            }
        }
    }
}
