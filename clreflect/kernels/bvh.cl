/* bvh.cl: the BVH build stage, world-space triangles to a bounding-volume hierarchy.
 *
 * Consumes: tris         int4   x num_tris (i0, i1, i2, object)
 *           pos_world    float4 x num_verts, world space (vertex.cl)
 *           object_flags int4   x CLR_OFL_ROWS per object (SHADING.y: the cull mode)
 *           bvh_bounds   float4 x 2: (lo, hi) of every world-space vertex, from the host
 * Produces: bvh_keys     uint   x num_keys: 30-bit Morton codes of the centroids, sorted;
 *                        0xffffffff for the padding past num_tris
 *           bvh_values   int    x num_keys: the triangle of each key (-1: padding)
 *           bvh_tri_v    float4 x 3 * num_keys: the sorted triangles' world-space vertices,
 *                        slot s at [3 s, 3 s + 2]; [3 s].w = 1 where back faces are culled,
 *                        [3 s + 1].w = 1 for a triangle, 0 for padding
 *           bvh_tri_id   int    x num_keys: each slot's triangle (-1: padding)
 *           bvh_lo, bvh_hi float4 x 2 * num_leaves: node boxes of an implicit complete
 *                        binary tree, root at 1, children of n at 2n and 2n + 1, leaf l at
 *                        num_leaves + l holding slots [CLR_BVH_LEAF l, CLR_BVH_LEAF (l + 1));
 *                        an empty box has lo > hi (finite: +-CLR_BVH_FAR)
 * num_keys is a power of two >= num_tris and >= CLR_SORT_BLOCK; num_leaves = num_keys /
 * CLR_BVH_LEAF. Launches, in order: morton_codes (a work-item per key); sort_blocks (a group
 * per CLR_SORT_BLOCK keys, the first log2(CLR_SORT_BLOCK) stages of a bitonic sort in local
 * memory); then for each wider stage k: sort_global(k, j) for every j >= CLR_SORT_BLOCK and
 * sort_local(k) for the rest; bvh_leaves (a work-item per leaf); bvh_level once per level
 * below the leaves, bottom up. No atomics; every loop bounded by a macro.
 * Knobs: CLR_WG_BVH (64), CLR_SORT_BLOCK (256: keys sorted per group in local memory),
 *        CLR_BVH_LEAF (4: triangles per leaf).
 */
#include "common/layout.h"
#include "common/ops.h"
#include "common/vecmath.h"

#ifndef CLR_WG_BVH
#define CLR_WG_BVH 64
#endif
#ifndef CLR_SORT_BLOCK
#define CLR_SORT_BLOCK 256
#endif
#ifndef CLR_BVH_LEAF
#define CLR_BVH_LEAF 4
#endif
/* The sort kernels' groups: a work-item per pair of a block's keys. */
#define CLR_WG_SORT (CLR_SORT_BLOCK / 2)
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

/* One key per triangle: the Morton code of its centroid in the scene's box (world space),
 * quantized to 1024 steps per axis. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void morton_codes(__global const int4 *restrict tris,
                  __global const float4 *restrict pos_world,
                  __global const float4 *restrict bvh_bounds,
                  __global uint *restrict bvh_keys,
                  __global int *restrict bvh_values,
                  int num_tris, int num_keys)
{
    int i = get_global_id(0);
    if (i >= num_keys)
        return;
    if (i >= num_tris) {
        bvh_keys[i] = 0xffffffffu;
        bvh_values[i] = -1;
        return;
    }
    int4 t = tris[i];
    float4 lo = bvh_bounds[0], hi = bvh_bounds[1];
    float4 extent = hi - lo;
    float4 scale = (float4)(extent.x > 0.0f ? 1023.0f / extent.x : 0.0f, extent.y > 0.0f ? 1023.0f / extent.y : 0.0f,
                            extent.z > 0.0f ? 1023.0f / extent.z : 0.0f, 0.0f);
    float4 c = (pos_world[t.x] + pos_world[t.y] + pos_world[t.z]) * (1.0f / 3.0f);
    float4 q = (c - lo) * scale;
    q = CLR_CLAMP(q, (float4)(0.0f), (float4)(1023.0f));
    bvh_keys[i] = (spread_bits((uint)q.x) << 2) | (spread_bits((uint)q.y) << 1) | spread_bits((uint)q.z);
    bvh_values[i] = i;
}

/* Compare-exchange of local pairs (a, a + j), ascending where the global key index has bit k
 * clear (the bitonic network's direction for stage k). */
static inline void exchange_local(__local uint *keys, __local int *values, int a, int j, int ascending)
{
    uint ka = keys[a], kb = keys[a + j];
    if ((ka > kb) == ascending) {
        int va = values[a];
        keys[a] = kb;
        keys[a + j] = ka;
        values[a] = values[a + j];
        values[a + j] = va;
    }
}

/* Local pair index p of distance j: its lower element. */
#define CLR_PAIR_LOW(p, j) (2 * (p) - ((p) & ((j) - 1)))

static inline void load_block(__global const uint *restrict bvh_keys, __global const int *restrict bvh_values,
                              __local uint *keys, __local int *values, int base, int p)
{
    keys[2 * p] = bvh_keys[base + 2 * p];
    keys[2 * p + 1] = bvh_keys[base + 2 * p + 1];
    values[2 * p] = bvh_values[base + 2 * p];
    values[2 * p + 1] = bvh_values[base + 2 * p + 1];
    barrier(CLK_LOCAL_MEM_FENCE);
}

static inline void store_block(__global uint *restrict bvh_keys, __global int *restrict bvh_values,
                               __local uint *keys, __local int *values, int base, int p)
{
    barrier(CLK_LOCAL_MEM_FENCE);
    bvh_keys[base + 2 * p] = keys[2 * p];
    bvh_keys[base + 2 * p + 1] = keys[2 * p + 1];
    bvh_values[base + 2 * p] = values[2 * p];
    bvh_values[base + 2 * p + 1] = values[2 * p + 1];
}

/* Stages 2 .. CLR_SORT_BLOCK of the bitonic sort, each group on its own block. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_SORT, 1, 1)))
void sort_blocks(__global uint *restrict bvh_keys, __global int *restrict bvh_values)
{
    __local uint keys[CLR_SORT_BLOCK];
    __local int values[CLR_SORT_BLOCK];
    int p = get_local_id(0), base = get_group_id(0) * CLR_SORT_BLOCK;
    load_block(bvh_keys, bvh_values, keys, values, base, p);
    for (int k = 2; k <= CLR_SORT_BLOCK; k <<= 1) {
        for (int j = k >> 1; j > 0; j >>= 1) {
            int a = CLR_PAIR_LOW(p, j);
            exchange_local(keys, values, a, j, ((base + a) & k) == 0);
            barrier(CLK_LOCAL_MEM_FENCE);
        }
    }
    store_block(bvh_keys, bvh_values, keys, values, base, p);
}

/* One step (k, j >= CLR_SORT_BLOCK) of stage k across blocks: a work-item per pair. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void sort_global(__global uint *restrict bvh_keys, __global int *restrict bvh_values, int k, int j)
{
    int p = get_global_id(0);
    int a = CLR_PAIR_LOW(p, j);
    uint ka = bvh_keys[a], kb = bvh_keys[a + j];
    if ((ka > kb) == ((a & k) == 0)) {
        int va = bvh_values[a];
        bvh_keys[a] = kb;
        bvh_keys[a + j] = ka;
        bvh_values[a] = bvh_values[a + j];
        bvh_values[a + j] = va;
    }
}

/* The steps j < CLR_SORT_BLOCK of stage k, each group on its own block. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_SORT, 1, 1)))
void sort_local(__global uint *restrict bvh_keys, __global int *restrict bvh_values, int k)
{
    __local uint keys[CLR_SORT_BLOCK];
    __local int values[CLR_SORT_BLOCK];
    int p = get_local_id(0), base = get_group_id(0) * CLR_SORT_BLOCK;
    load_block(bvh_keys, bvh_values, keys, values, base, p);
    for (int j = CLR_SORT_BLOCK >> 1; j > 0; j >>= 1) {
        int a = CLR_PAIR_LOW(p, j);
        exchange_local(keys, values, a, j, ((base + a) & k) == 0);
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    store_block(bvh_keys, bvh_values, keys, values, base, p);
}

/* Leaf l: its CLR_BVH_LEAF sorted triangles gathered into leaf order and bounded. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void bvh_leaves(__global const int4 *restrict tris,
                __global const float4 *restrict pos_world,
                __global const int4 *restrict object_flags,
                __global const int *restrict bvh_values,
                __global float4 *restrict bvh_tri_v,
                __global int *restrict bvh_tri_id,
                __global float4 *restrict bvh_lo,
                __global float4 *restrict bvh_hi,
                int num_leaves)
{
    int leaf = get_global_id(0);
    if (leaf >= num_leaves)
        return;
    float4 lo = (float4)(CLR_BVH_FAR), hi = (float4)(-CLR_BVH_FAR);
    for (int s = 0; s < CLR_BVH_LEAF; ++s) {
        int slot = leaf * CLR_BVH_LEAF + s;
        int id = bvh_values[slot];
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
    bvh_lo[num_leaves + leaf] = lo;
    bvh_hi[num_leaves + leaf] = hi;
}

/* Nodes [level_first, 2 level_first): each the union of its two children's boxes. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_BVH, 1, 1)))
void bvh_level(__global float4 *restrict bvh_lo, __global float4 *restrict bvh_hi, int level_first)
{
    int i = get_global_id(0);
    if (i >= level_first)
        return;
    int node = level_first + i;
    bvh_lo[node] = CLR_MIN(bvh_lo[2 * node], bvh_lo[2 * node + 1]);
    bvh_hi[node] = CLR_MAX(bvh_hi[2 * node], bvh_hi[2 * node + 1]);
}
