/* vertex.cl: the vertex stage, model space to world and clip space for every view.
 *
 * Consumes: pos_model   float4 x num_verts, model space, w unused
 *           nrm_model   float4 x num_verts, model space, unit, w unused
 *           vert_object int    x num_verts, index into `objects`
 *           objects     float4 x CLR_OBJ_ROWS per object (common/layout.h)
 *           views       float4 x CLR_VIEW_ROWS per view
 *           view_info   int4 x CLR_VINFO_ROWS per view (CLR_VINFO_SIZE.z: the excluded object)
 * Produces: pos_world   float4 x num_verts, world space, w = 1
 *           nrm_world   float4 x num_verts, world space, unit, w = 0
 *           pos_clip    float4 x num_views * num_verts, clip space, view-major; the vertices
 *                       of a view's excluded object (a reflector in its own cube faces) are
 *                       not written there: no later stage reads them (setup skips the
 *                       object's triangles, so no pixel of the view shows them)
 * NDRange (num_verts / CLR_VERTEX_LANES rounded up); each work-item transforms
 * CLR_VERTEX_LANES consecutive vertices for every view that shows their object. PoCL does not
 * vectorize across work-items and this stage is its work-item loop at 7 views: with lanes, a
 * run of vertices of one object takes each view's clip rows once and its clip transform as
 * lane vectors (the same products and sums per vertex as the scalar path, so the same bits);
 * a run that mixes objects or ends past num_verts takes the scalar path vertex by vertex.
 * Knobs: CLR_WG_VERTEX (64) work-group size, CLR_VERTEX_LANES (1: one vertex per work-item,
 * or 4, 8, 16), CLR_MAX_VIEWS (1 + 6 * 64).
 */
#include "common/layout.h"
#include "common/vecmath.h"

#ifndef CLR_WG_VERTEX
#define CLR_WG_VERTEX 64
#endif
#ifndef CLR_VERTEX_LANES
#define CLR_VERTEX_LANES 1
#endif
#ifndef CLR_MAX_VIEWS
#define CLR_MAX_VIEWS (1 + 6 * 64)
#endif

/* Vertex v to world space, and to clip space in every view that shows its object: the scalar
 * path (and the reference of the lane path). */
static inline void transform_vertex(int v, __global const float4 *restrict pos_model,
                                    __global const float4 *restrict nrm_model, __global const int *restrict vert_object,
                                    __global const float4 *restrict objects, __global const float4 *restrict views,
                                    __global const int4 *restrict view_info, __global float4 *restrict pos_world,
                                    __global float4 *restrict nrm_world, __global float4 *restrict pos_clip,
                                    int num_verts, int num_views)
{
    int object = vert_object[v];
    __global const float4 *restrict obj = objects + object * CLR_OBJ_ROWS;
    float4 p = affine_point(obj + CLR_OBJ_WORLD_FROM_MODEL, pos_model[v]);
    pos_world[v] = p;
    nrm_world[v] = normalize3(linear_dir(obj + CLR_OBJ_NORMAL_FROM_MODEL, nrm_model[v]));
    /* The world position once, then the clip position in every view that shows the object
     * (on `heavy` the mirror ball's vertices in its six cube faces were six sevenths of the
     * clip positions written). */
    for (int view = 0; view < CLR_MAX_VIEWS; ++view) {
        if (view >= num_views)
            break;
        if (view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE].z == object)
            continue;
        pos_clip[view * num_verts + v] =
            clip_from_world_point(views + view * CLR_VIEW_ROWS + CLR_VIEW_CLIP_FROM_WORLD, p);
    }
}

#if CLR_VERTEX_LANES != 1
#if CLR_VERTEX_LANES != 4 && CLR_VERTEX_LANES != 8 && CLR_VERTEX_LANES != 16
#error "CLR_VERTEX_LANES must be 1, 4, 8 or 16"
#endif
#define CLR_VERTEX_CAT_(a, b) a##b
#define CLR_VERTEX_CAT(a, b) CLR_VERTEX_CAT_(a, b)
typedef CLR_VERTEX_CAT(float, CLR_VERTEX_LANES) vertex_lane;
/* A lane vector and its lanes one by one (`.v` and `.s[l]` name the same bits). */
typedef union {
    vertex_lane v;
    float s[CLR_VERTEX_LANES];
} vertex_lanes;
#endif

__kernel __attribute__((reqd_work_group_size(CLR_WG_VERTEX, 1, 1)))
void transform_vertices(__global const float4 *restrict pos_model,
                        __global const float4 *restrict nrm_model,
                        __global const int *restrict vert_object,
                        __global const float4 *restrict objects,
                        __global const float4 *restrict views,
                        __global const int4 *restrict view_info,
                        __global float4 *restrict pos_world,
                        __global float4 *restrict nrm_world,
                        __global float4 *restrict pos_clip,
                        int num_verts, int num_views)
{
#if CLR_VERTEX_LANES == 1
    int v = get_global_id(0);
    if (v < num_verts)
        transform_vertex(v, pos_model, nrm_model, vert_object, objects, views, view_info, pos_world, nrm_world,
                         pos_clip, num_verts, num_views);
#else
    int first = get_global_id(0) * CLR_VERTEX_LANES;
    if (first >= num_verts)
        return;
    int object = vert_object[first];
    int one_object = first + CLR_VERTEX_LANES <= num_verts;
    for (int l = 1; l < CLR_VERTEX_LANES && one_object; ++l)
        one_object = vert_object[first + l] == object;
    if (!one_object) {
        for (int v = first; v < first + CLR_VERTEX_LANES && v < num_verts; ++v)
            transform_vertex(v, pos_model, nrm_model, vert_object, objects, views, view_info, pos_world, nrm_world,
                             pos_clip, num_verts, num_views);
        return;
    }
    /* World space as in transform_vertex, lane by lane; x, y, z of the world positions as
     * lane vectors. */
    __global const float4 *restrict obj = objects + object * CLR_OBJ_ROWS;
    vertex_lanes x, y, z;
    for (int l = 0; l < CLR_VERTEX_LANES; ++l) {
        float4 p = affine_point(obj + CLR_OBJ_WORLD_FROM_MODEL, pos_model[first + l]);
        pos_world[first + l] = p;
        nrm_world[first + l] = normalize3(linear_dir(obj + CLR_OBJ_NORMAL_FROM_MODEL, nrm_model[first + l]));
        x.s[l] = p.x;
        y.s[l] = p.y;
        z.s[l] = p.z;
    }
    for (int view = 0; view < CLR_MAX_VIEWS; ++view) {
        if (view >= num_views)
            break;
        if (view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE].z == object)
            continue;
        /* clip_from_world_point's products and sums, lanes wide; then whole float4s in
         * vertex order. */
        __global const float4 *restrict rows = views + view * CLR_VIEW_ROWS + CLR_VIEW_CLIP_FROM_WORLD;
        float4 r0 = rows[0], r1 = rows[1], r2 = rows[2], r3 = rows[3];
        vertex_lanes cx, cy, cz, cw;
        cx.v = r0.x * x.v + r0.y * y.v + r0.z * z.v + r0.w;
        cy.v = r1.x * x.v + r1.y * y.v + r1.z * z.v + r1.w;
        cz.v = r2.x * x.v + r2.y * y.v + r2.z * z.v + r2.w;
        cw.v = r3.x * x.v + r3.y * y.v + r3.z * z.v + r3.w;
        __global float4 *restrict out = pos_clip + view * num_verts + first;
        for (int l = 0; l < CLR_VERTEX_LANES; ++l)
            out[l] = (float4)(cx.s[l], cy.s[l], cz.s[l], cw.s[l]);
    }
#endif
}
