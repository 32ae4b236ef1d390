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
 * NDRange (num_verts rounded up); each work-item transforms one vertex for every view that
 * shows its object.
 * Knobs: CLR_WG_VERTEX (64) work-group size along vertices, CLR_MAX_VIEWS (1 + 6 * 64).
 */
#include "common/layout.h"
#include "common/vecmath.h"

#ifndef CLR_WG_VERTEX
#define CLR_WG_VERTEX 64
#endif
#ifndef CLR_MAX_VIEWS
#define CLR_MAX_VIEWS (1 + 6 * 64)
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
    int v = get_global_id(0);
    if (v >= num_verts)
        return;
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
