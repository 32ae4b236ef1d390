/* stream.cl: the streaming form of the pipeline (RenderSettings(pipeline="stream")), every stage
 * a single-work-item kernel and the stages joined by channels (cl_intel_channels), so that a
 * launch's data flows vertex -> setup -> bin -> raster -> shade -> output without the
 * NDRange form's round trips through global memory between the stages. The formulas are the
 * NDRange stages' own (common/setup.h, raster.h, shade.h, srgb.h); images are bit-identical.
 *
 * One launch renders views [view_first, view_first + num_views) and their tiles
 * [tile_first, tile_first + num_tiles) (the host: the cube faces of every reflector, then the
 * main view, which reads their cube maps):
 *   vertex  (1 kernel)  world positions and normals, every launched view's clip positions
 *           (pos_world, nrm_world, pos_clip: shade reads them by index); then per view and
 *           triangle its clip-space corners, to setup unit (triangle's place & (S - 1))
 *   setup   (S = CLR_STREAM_SETUP_UNITS)  clip, project and snap each triangle: its pieces'
 *           records, then an end mark, to bin
 *   bin     (1)  the setup units in the triangles' order: stores every piece's record (rec_*,
 *           at most max_records) and appends it to the list of each tile its box overlaps
 *           (tile_tris, tile_capacity entries per tile; tile_count counts past it); then a
 *           token to every raster unit, after a fence on its global writes
 *   raster  (R = CLR_STREAM_RASTER_UNITS)  tile k of the launch on unit k & (R - 1): the tile's
 *           depths and ids on chip (common/raster.h), vis_id written, the tile's rows to shade
 *           unit k & (H - 1)
 *   shade   (H = CLR_STREAM_SHADE_UNITS)  tile rows in runs of CLR_SHADE_LANES pixels
 *           (common/shade.h): cube faces (reflect == 0) to out, float4 rgb + distance; the
 *           main view to rgb and distance, and each run to output
 *   output  (1)  the main view's runs in tile order: packed sRGB (common/srgb.h)
 * Every kernel counts its items into stream_counts (the CLR_SCOUNT_* slots, common/layout.h),
 * which the host reads to check capacities and the FPGA model (clreflect/fpga/model.py).
 * Units: 1, 2 or 4 per replicated stage (masks instead of modulo); each unit is its own kernel,
 * generated from one macro, with its own channels (no compute units: the emulator's compiler
 * does not take them). CLR_SHADE_LANES must not exceed the tile (the host checks).
 * Knobs: CLR_STREAM_SETUP_UNITS (1), CLR_STREAM_RASTER_UNITS (1), CLR_STREAM_SHADE_UNITS (1),
 *        CLR_STREAM_DEPTH_TRIS (256), CLR_STREAM_DEPTH_PIECES (256), CLR_STREAM_DEPTH_ROWS (64),
 *        CLR_STREAM_DEPTH_RUNS (64): FIFO depths of the four channel kinds, in messages (on the
 *        emulator, shallow FIFOs make the kernels' threads wait on each other: 4 / 8 / 16 / 8
 *        took 30 times longer);
 *        CLR_CHANNELS (the host defines it where the device has cl_intel_channels); and the
 *        knobs of the shared headers (CLR_TILE_LOG2, CLR_SHADE_LANES, CLR_VECTOR_WIDTH, ...).
 */
#include "common/layout.h"
#include "common/setup.h"
#include "common/raster.h"
#include "common/shade.h"
#include "common/srgb.h"

#ifndef CLR_STREAM_SETUP_UNITS
#define CLR_STREAM_SETUP_UNITS 1
#endif
#ifndef CLR_STREAM_RASTER_UNITS
#define CLR_STREAM_RASTER_UNITS 1
#endif
#ifndef CLR_STREAM_SHADE_UNITS
#define CLR_STREAM_SHADE_UNITS 1
#endif
#ifndef CLR_STREAM_DEPTH_TRIS
#define CLR_STREAM_DEPTH_TRIS 256
#endif
#ifndef CLR_STREAM_DEPTH_PIECES
#define CLR_STREAM_DEPTH_PIECES 256
#endif
#ifndef CLR_STREAM_DEPTH_ROWS
#define CLR_STREAM_DEPTH_ROWS 64
#endif
#ifndef CLR_STREAM_DEPTH_RUNS
#define CLR_STREAM_DEPTH_RUNS 64
#endif

#define CLR_UNITS_OK(n) ((n) == 1 || (n) == 2 || (n) == 4)
#if !CLR_UNITS_OK(CLR_STREAM_SETUP_UNITS) || !CLR_UNITS_OK(CLR_STREAM_RASTER_UNITS) || \
    !CLR_UNITS_OK(CLR_STREAM_SHADE_UNITS)
#error "CLR_STREAM_*_UNITS must be 1, 2 or 4"
#endif
#if CLR_SHADE_LANES > CLR_TILE
#error "the streaming form needs CLR_SHADE_LANES <= CLR_TILE (a run lies in one tile row)"
#endif

/* A triangle of one view, vertex to setup: clip-space corners, (triangle, view, object, 0). */
typedef struct {
    float4 c0, c1, c2;
    int4 tri;
} stream_triangle;

/* Setup to bin: one piece's record (more = 1), or the end of a triangle's pieces (more = 0). */
typedef struct {
    piece_record rec;
    int more;
} stream_piece;

/* Shade to output: one run's linear rgb. */
typedef struct {
    lane_float r, g, b;
} stream_run;

#ifdef CLR_CHANNELS
#pragma OPENCL EXTENSION cl_intel_channels : enable
#define CLR_CHANNEL(type, name, count, fifo) channel type name[count] __attribute__((depth(fifo)))
#define CLR_READ(ch) read_channel_intel(ch)
#define CLR_WRITE(ch, value) write_channel_intel(ch, value)
#define CLR_FENCE() mem_fence(CLK_CHANNEL_MEM_FENCE | CLK_GLOBAL_MEM_FENCE)
#else
/* Without channels (the strict compile checks, compilers of other targets): the file still
 * type-checks, each channel a constant array whose reads give zeros and whose writes are
 * dropped. The host runs this form only where the device has cl_intel_channels. */
#define CLR_CHANNEL(type, name, count, fifo) __constant type name[count] = {}
#define CLR_READ(ch) (ch)
#define CLR_WRITE(ch, value) ((void)(ch), (void)(value))
#define CLR_FENCE() mem_fence(CLK_GLOBAL_MEM_FENCE)
#endif

CLR_CHANNEL(stream_triangle, triangle_fifo, CLR_STREAM_SETUP_UNITS, CLR_STREAM_DEPTH_TRIS);
CLR_CHANNEL(stream_piece, piece_fifo, CLR_STREAM_SETUP_UNITS, CLR_STREAM_DEPTH_PIECES);
CLR_CHANNEL(int, binned_fifo, CLR_STREAM_RASTER_UNITS, 1);
/* Raster unit r to shade unit h: row_fifo[r * H + h]. */
CLR_CHANNEL(row_int, row_fifo, CLR_STREAM_RASTER_UNITS * CLR_STREAM_SHADE_UNITS, CLR_STREAM_DEPTH_ROWS);
CLR_CHANNEL(stream_run, run_fifo, CLR_STREAM_SHADE_UNITS, CLR_STREAM_DEPTH_RUNS);

/* Channel indices must be constants where a channel is used: a unit picked at run time
 * selects among constant indices. */
static inline void send_triangle(int unit, stream_triangle t)
{
    switch (unit) {
#if CLR_STREAM_SETUP_UNITS > 1
    case 1: CLR_WRITE(triangle_fifo[1], t); break;
#endif
#if CLR_STREAM_SETUP_UNITS > 2
    case 2: CLR_WRITE(triangle_fifo[2], t); break;
    case 3: CLR_WRITE(triangle_fifo[3], t); break;
#endif
    default: CLR_WRITE(triangle_fifo[0], t); break;
    }
}

static inline stream_piece receive_piece(int unit)
{
    switch (unit) {
#if CLR_STREAM_SETUP_UNITS > 1
    case 1: return CLR_READ(piece_fifo[1]);
#endif
#if CLR_STREAM_SETUP_UNITS > 2
    case 2: return CLR_READ(piece_fifo[2]);
    case 3: return CLR_READ(piece_fifo[3]);
#endif
    default: return CLR_READ(piece_fifo[0]);
    }
}

static inline void send_row(int raster_unit, int shade_unit, row_int ids)
{
    int base = raster_unit * CLR_STREAM_SHADE_UNITS;
    switch (shade_unit) {
#if CLR_STREAM_SHADE_UNITS > 1
    case 1: CLR_WRITE(row_fifo[base + 1], ids); break;
#endif
#if CLR_STREAM_SHADE_UNITS > 2
    case 2: CLR_WRITE(row_fifo[base + 2], ids); break;
    case 3: CLR_WRITE(row_fifo[base + 3], ids); break;
#endif
    default: CLR_WRITE(row_fifo[base], ids); break;
    }
}

static inline row_int receive_row(int raster_unit, int shade_unit)
{
    switch (raster_unit) {
#if CLR_STREAM_RASTER_UNITS > 1
    case 1: return CLR_READ(row_fifo[CLR_STREAM_SHADE_UNITS + shade_unit]);
#endif
#if CLR_STREAM_RASTER_UNITS > 2
    case 2: return CLR_READ(row_fifo[2 * CLR_STREAM_SHADE_UNITS + shade_unit]);
    case 3: return CLR_READ(row_fifo[3 * CLR_STREAM_SHADE_UNITS + shade_unit]);
#endif
    default: return CLR_READ(row_fifo[shade_unit]);
    }
}

static inline stream_run receive_run(int unit)
{
    switch (unit) {
#if CLR_STREAM_SHADE_UNITS > 1
    case 1: return CLR_READ(run_fifo[1]);
#endif
#if CLR_STREAM_SHADE_UNITS > 2
    case 2: return CLR_READ(run_fifo[2]);
    case 3: return CLR_READ(run_fifo[3]);
#endif
    default: return CLR_READ(run_fifo[0]);
    }
}

/* A model-space vertex to world space (w = 1), as vertex.cl transforms it. */
static inline float4 world_point(__global const float4 *restrict pos_model, __global const int *restrict vert_object,
                                 __global const float4 *restrict objects, int v)
{
    return affine_point(objects + vert_object[v] * CLR_OBJ_ROWS + CLR_OBJ_WORLD_FROM_MODEL, pos_model[v]);
}

__kernel __attribute__((reqd_work_group_size(1, 1, 1)))
void stream_vertex(__global const float4 *restrict pos_model,
                   __global const float4 *restrict nrm_model,
                   __global const int *restrict vert_object,
                   __global const float4 *restrict objects,
                   __global const float4 *restrict views,
                   __global const int4 *restrict tris,
                   __global float4 *restrict pos_world,
                   __global float4 *restrict nrm_world,
                   __global float4 *restrict pos_clip,
                   __global int *restrict stream_counts,
                   int num_verts, int num_tris, int view_first, int num_views)
{
    for (int v = 0; v < num_verts; ++v) {
        __global const float4 *restrict obj = objects + vert_object[v] * CLR_OBJ_ROWS;
        float4 p = affine_point(obj + CLR_OBJ_WORLD_FROM_MODEL, pos_model[v]);
        pos_world[v] = p;
        nrm_world[v] = normalize3(linear_dir(obj + CLR_OBJ_NORMAL_FROM_MODEL, nrm_model[v]));
        for (int k = 0; k < num_views; ++k) {
            int view = view_first + k;
            pos_clip[view * num_verts + v] =
                clip_from_world_point(views + view * CLR_VIEW_ROWS + CLR_VIEW_CLIP_FROM_WORLD, p);
        }
    }
    /* The corners again from model space (the same functions, so the same bits), streamed
     * instead of read back from global memory. */
    int place = 0;
    for (int k = 0; k < num_views; ++k) {
        int view = view_first + k;
        __global const float4 *restrict clip_rows = views + view * CLR_VIEW_ROWS + CLR_VIEW_CLIP_FROM_WORLD;
        for (int tri = 0; tri < num_tris; ++tri) {
            int4 t = tris[tri];
            stream_triangle out;
            out.c0 = clip_from_world_point(clip_rows, world_point(pos_model, vert_object, objects, t.x));
            out.c1 = clip_from_world_point(clip_rows, world_point(pos_model, vert_object, objects, t.y));
            out.c2 = clip_from_world_point(clip_rows, world_point(pos_model, vert_object, objects, t.z));
            out.tri = (int4)(tri, view, t.w, 0);
            send_triangle(place & (CLR_STREAM_SETUP_UNITS - 1), out);
            ++place;
        }
    }
    stream_counts[CLR_SCOUNT_VERTICES] = num_verts;
    stream_counts[CLR_SCOUNT_TRIANGLES] = place;
}

/* Setup unit `unit`: the triangles at places unit, unit + S, ... of the launch. */
static inline void setup_unit(int unit, __global const int4 *restrict object_flags,
                              __global const int4 *restrict view_info, __global int *restrict stream_counts,
                              int num_tris, int num_views)
{
    int triangles = 0, pieces = 0;
    for (int place = unit; place < num_views * num_tris; place += CLR_STREAM_SETUP_UNITS) {
        stream_triangle in = CLR_READ(triangle_fifo[unit]);
        int tri = in.tri.x, view = in.tri.y, object = in.tri.z;
        int4 size = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
        int cull_back = object_flags[object * CLR_OFL_ROWS + CLR_OFL_SHADING].y == CLR_CULL_BACK;
        float2 screen[CLR_MAX_POLY];
        float4 depth_plane;
        int n = triangle_polygon(in.c0, in.c1, in.c2, object, size, cull_back, screen, &depth_plane);
        stream_piece out;
        out.more = 1;
        for (int i = 1; i + 1 < CLR_MAX_POLY; ++i) {
            if (i + 1 >= n)
                break;
            if (make_piece(screen[0], screen[i], screen[i + 1], size.x, size.y, cull_back, tri, view, depth_plane,
                           &out.rec)) {
                CLR_WRITE(piece_fifo[unit], out);
                ++pieces;
            }
        }
        out.more = 0;
        CLR_WRITE(piece_fifo[unit], out);
        ++triangles;
    }
    stream_counts[CLR_SCOUNT_SETUP_TRIANGLES + unit] = triangles;
    stream_counts[CLR_SCOUNT_SETUP_PIECES + unit] = pieces;
}

#define CLR_SETUP_UNIT(u)                                                                                     \
    __kernel __attribute__((reqd_work_group_size(1, 1, 1)))                                                   \
    void stream_setup_##u(__global const int4 *restrict object_flags, __global const int4 *restrict view_info, \
                          __global int *restrict stream_counts, int num_tris, int num_views)                  \
    {                                                                                                         \
        setup_unit(u, object_flags, view_info, stream_counts, num_tris, num_views);                           \
    }
CLR_SETUP_UNIT(0)
#if CLR_STREAM_SETUP_UNITS > 1
CLR_SETUP_UNIT(1)
#endif
#if CLR_STREAM_SETUP_UNITS > 2
CLR_SETUP_UNIT(2)
CLR_SETUP_UNIT(3)
#endif

/* At most this many pieces per triangle (common/setup.h: a fan of CLR_MAX_POLY vertices). */
#define CLR_MAX_PIECES (CLR_MAX_POLY - 2)

__kernel __attribute__((reqd_work_group_size(1, 1, 1)))
void stream_bin(__global const int4 *restrict view_info,
                __global int4 *restrict rec_edge_a,
                __global int4 *restrict rec_edge_b,
                __global long4 *restrict rec_edge_c,
                __global int4 *restrict rec_bbox,
                __global float4 *restrict rec_depth,
                __global int *restrict tile_count,
                __global int *restrict tile_tris,
                __global int *restrict stream_counts,
                int num_tris, int num_views, int tile_first, int num_tiles, int max_records, int tile_capacity)
{
    for (int k = 0; k < num_tiles; ++k)
        tile_count[k] = 0;
    int pieces = 0, entries = 0, most = 0;
    for (int place = 0; place < num_views * num_tris; ++place) {
        int unit = place & (CLR_STREAM_SETUP_UNITS - 1);
        for (int p = 0; p <= CLR_MAX_PIECES; ++p) {
            stream_piece in = receive_piece(unit);
            if (!in.more)
                break;
            int rec = pieces++;
            if (rec >= max_records)
                continue;
            rec_edge_a[rec] = in.rec.edge_a;
            rec_edge_b[rec] = in.rec.edge_b;
            rec_edge_c[rec] = in.rec.edge_c;
            rec_bbox[rec] = in.rec.bbox;
            rec_depth[rec] = in.rec.depth;
            /* The tiles under the box, in the piece's view (first tile and tiles across:
             * view_info's CLR_VINFO_TILES row). */
            int4 tiles = view_info[in.rec.edge_b.w * CLR_VINFO_ROWS + CLR_VINFO_TILES];
            int4 box = in.rec.bbox >> CLR_TILE_LOG2;
            for (int ty = box.y; ty <= box.w; ++ty) {
                for (int tx = box.x; tx <= box.z; ++tx) {
                    int k = tiles.z + ty * tiles.x + tx - tile_first;
                    int count = tile_count[k];
                    if (count < tile_capacity)
                        tile_tris[k * tile_capacity + count] = rec;
                    tile_count[k] = count + 1;
                    most = CLR_MAX(most, count + 1);
                    ++entries;
                }
            }
        }
    }
    stream_counts[CLR_SCOUNT_BIN_PIECES] = pieces;
    stream_counts[CLR_SCOUNT_BIN_ENTRIES] = entries;
    stream_counts[CLR_SCOUNT_BIN_MOST] = most;
    /* Raster reads the lists and records only after this kernel's writes. */
    CLR_FENCE();
#pragma unroll
    for (int r = 0; r < CLR_STREAM_RASTER_UNITS; ++r)
        CLR_WRITE(binned_fifo[r], pieces);
}

/* Raster unit `unit`: tiles unit, unit + R, ... of the launch. */
static inline void raster_unit(int unit, __global const int4 *restrict tile_info,
                               __global const int *restrict tile_count, __global const int *restrict tile_tris,
                               __global const int4 *restrict rec_edge_a, __global const int4 *restrict rec_edge_b,
                               __global const long4 *restrict rec_edge_c, __global const int4 *restrict rec_bbox,
                               __global const float4 *restrict rec_depth, __global const int4 *restrict view_info,
                               __global const float4 *restrict views, __global int *restrict vis_id,
                               __global int *restrict stream_counts, int tile_first, int num_tiles,
                               int tile_capacity)
{
    (void)CLR_READ(binned_fifo[unit]);
    CLR_FENCE();
    int tiles = 0, records = 0, rows = 0;
    for (int k = unit; k < num_tiles; k += CLR_STREAM_RASTER_UNITS) {
        int4 info = tile_info[tile_first + k];
        int view = info.x, px0 = info.y, py0 = info.z;
        int4 size = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
        row_float depth[CLR_TILE];
        row_int ids[CLR_TILE];
        int count = CLR_MIN(tile_count[k], tile_capacity);
        raster_tile(depth, ids, views[view * CLR_VIEW_ROWS + CLR_VIEW_EYE].w, tile_tris, k * tile_capacity, count,
                    rec_edge_a, rec_edge_b, rec_edge_c, rec_bbox, rec_depth, px0, py0, (int2)(0, 0));
        int cols = CLR_MIN(CLR_TILE, size.x - px0);
        for (int r = 0; r < CLR_TILE; ++r) {
            int y = py0 + r;
            if (y >= size.y)
                break;
            row_ints row = {ids[r]};
            int base = size.w + y * size.x + px0;
            for (int i = 0; i < CLR_TILE; ++i) {
                if (i >= cols)
                    break;
                vis_id[base + i] = row.s[i];
            }
            send_row(unit, k & (CLR_STREAM_SHADE_UNITS - 1), ids[r]);
            ++rows;
        }
        ++tiles;
        records += count;
    }
    stream_counts[CLR_SCOUNT_RASTER_TILES + unit] = tiles;
    stream_counts[CLR_SCOUNT_RASTER_RECORDS + unit] = records;
    stream_counts[CLR_SCOUNT_RASTER_ROWS + unit] = rows;
}

#define CLR_RASTER_UNIT(u)                                                                                          \
    __kernel __attribute__((reqd_work_group_size(1, 1, 1)))                                                         \
    void stream_raster_##u(__global const int4 *restrict tile_info, __global const int *restrict tile_count,         \
                           __global const int *restrict tile_tris, __global const int4 *restrict rec_edge_a,         \
                           __global const int4 *restrict rec_edge_b, __global const long4 *restrict rec_edge_c,      \
                           __global const int4 *restrict rec_bbox, __global const float4 *restrict rec_depth,        \
                           __global const int4 *restrict view_info, __global const float4 *restrict views,           \
                           __global int *restrict vis_id, __global int *restrict stream_counts, int tile_first,      \
                           int num_tiles, int tile_capacity)                                                         \
    {                                                                                                               \
        raster_unit(u, tile_info, tile_count, tile_tris, rec_edge_a, rec_edge_b, rec_edge_c, rec_bbox, rec_depth,   \
                    view_info, views, vis_id, stream_counts, tile_first, num_tiles, tile_capacity);                 \
    }
CLR_RASTER_UNIT(0)
#if CLR_STREAM_RASTER_UNITS > 1
CLR_RASTER_UNIT(1)
#endif
#if CLR_STREAM_RASTER_UNITS > 2
CLR_RASTER_UNIT(2)
CLR_RASTER_UNIT(3)
#endif

/* Shade unit `unit`: tiles unit, unit + H, ... of the launch, row by row from the raster
 * units, in runs of CLR_SHADE_LANES pixels at the NDRange form's run positions (columns a
 * multiple of the lanes). */
static inline void shade_unit(int unit, __global const int4 *restrict tile_info, __global const int4 *restrict tris,
                              __global const float4 *restrict pos_clip, __global const float4 *restrict pos_world,
                              __global const float4 *restrict nrm_world, __global const float2 *restrict uvs,
                              __global const float4 *restrict objects, __global const int4 *restrict object_flags,
                              __global const float4 *restrict views, __global const int4 *restrict view_info,
                              __global const float4 *restrict lights, __global const int4 *restrict tex_table,
                              __global const float4 *restrict texels, __global const float4 *restrict env_texels,
                              __global const float4 *restrict cube_texels, __global float4 *restrict out,
                              __global float *restrict rgb, __global float *restrict distance,
                              __global int *restrict stats, __global int *restrict stream_counts, int num_verts,
                              int num_lights, int env_size, int tile_first, int num_tiles, int out_offset,
                              int reflect)
{
    int rows = 0, runs = 0;
    for (int k = unit; k < num_tiles; k += CLR_STREAM_SHADE_UNITS) {
        int4 info = tile_info[tile_first + k];
        int view = info.x, px0 = info.y, py0 = info.z;
        int4 size = view_info[view * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
        for (int r = 0; r < CLR_TILE; ++r) {
            run_place at;
            at.y = py0 + r;
            if (at.y >= size.y)
                break;
            row_ints row = {receive_row(k & (CLR_STREAM_RASTER_UNITS - 1), unit)};
            ++rows;
            at.row = size.w + at.y * size.x;
            for (int run = 0; run < CLR_TILE / CLR_SHADE_LANES; ++run) {
                at.x0 = px0 + run * CLR_SHADE_LANES;
                if (at.x0 >= size.x)
                    break;
                at.num_lanes = CLR_MIN(CLR_SHADE_LANES, size.x - at.x0);
                lane_ints ids;
                for (int l = 0; l < CLR_SHADE_LANES; ++l)
                    ids.s[l] = l < at.num_lanes ? row.s[run * CLR_SHADE_LANES + l] : -1;
                lane_floats c_r, c_g, c_b, dist;
                /* No mip chains in the stream (RenderSettings refuses "trilinear" here): the
                 * textures and the cube maps stand in for them, never read. */
                /* The streaming form has no tracer: the host refuses traced and hybrid reflectors. */
                lane_ints traced = {(lane_int)(0)};
                shade_run_at(ids, at, size, run_centres_x(at, size), (lane_float)(run_centre_y(at, size)),
                             (lane_float)(1.0f), views + view * CLR_VIEW_ROWS, tris, pos_clip + view * num_verts,
                             pos_world, nrm_world, uvs, objects, object_flags, lights, num_lights, tex_table, texels,
                             texels, env_texels, env_size, cube_texels, cube_texels, stats, reflect, 1, &traced, &c_r,
                             &c_g, &c_b, &dist);
                int first = at.row + at.x0;
                for (int l = 0; l < CLR_SHADE_LANES; ++l) {
                    if (l >= at.num_lanes)
                        break;
                    if (reflect) {
                        rgb[3 * (first + l)] = c_r.s[l];
                        rgb[3 * (first + l) + 1] = c_g.s[l];
                        rgb[3 * (first + l) + 2] = c_b.s[l];
                        distance[first + l] = dist.s[l];
                    } else {
                        out[first + l - out_offset] = (float4)(c_r.s[l], c_g.s[l], c_b.s[l], dist.s[l]);
                    }
                }
                if (reflect) {
                    stream_run colours = {c_r.v, c_g.v, c_b.v};
                    CLR_WRITE(run_fifo[unit], colours);
                }
                ++runs;
            }
        }
    }
    stream_counts[CLR_SCOUNT_SHADE_ROWS + unit] = rows;
    stream_counts[CLR_SCOUNT_SHADE_RUNS + unit] = runs;
}

#define CLR_SHADE_UNIT(u)                                                                                        \
    __kernel __attribute__((reqd_work_group_size(1, 1, 1)))                                                      \
    void stream_shade_##u(__global const int4 *restrict tile_info, __global const int4 *restrict tris,            \
                          __global const float4 *restrict pos_clip, __global const float4 *restrict pos_world,    \
                          __global const float4 *restrict nrm_world, __global const float2 *restrict uvs,         \
                          __global const float4 *restrict objects, __global const int4 *restrict object_flags,    \
                          __global const float4 *restrict views, __global const int4 *restrict view_info,         \
                          __global const float4 *restrict lights, __global const int4 *restrict tex_table,        \
                          __global const float4 *restrict texels, __global const float4 *restrict env_texels,     \
                          __global const float4 *restrict cube_texels, __global float4 *restrict out,             \
                          __global float *restrict rgb, __global float *restrict distance,                        \
                          __global int *restrict stats, __global int *restrict stream_counts, int num_verts,      \
                          int num_lights, int env_size, int tile_first, int num_tiles, int out_offset,            \
                          int reflect)                                                                           \
    {                                                                                                            \
        shade_unit(u, tile_info, tris, pos_clip, pos_world, nrm_world, uvs, objects, object_flags, views,        \
                   view_info, lights, tex_table, texels, env_texels, cube_texels, out, rgb, distance, stats,     \
                   stream_counts, num_verts, num_lights, env_size, tile_first, num_tiles, out_offset, reflect); \
    }
CLR_SHADE_UNIT(0)
#if CLR_STREAM_SHADE_UNITS > 1
CLR_SHADE_UNIT(1)
#endif
#if CLR_STREAM_SHADE_UNITS > 2
CLR_SHADE_UNIT(2)
CLR_SHADE_UNIT(3)
#endif

/* One run's channels, interleaved as the packed rgb buffer holds them (lane l's at 3 l, 3 l + 1,
 * 3 l + 2), in whole vectors of the output width. */
#define CLR_RUN_CHANNELS ((3 * CLR_SHADE_LANES + CLR_VECTOR_WIDTH - 1) & ~(CLR_VECTOR_WIDTH - 1))
typedef union {
    float s[CLR_RUN_CHANNELS];
    channels_float v[CLR_RUN_CHANNELS / CLR_VECTOR_WIDTH];
} run_channels;
typedef union {
    uchar s[CLR_RUN_CHANNELS];
    channels_uchar v[CLR_RUN_CHANNELS / CLR_VECTOR_WIDTH];
} run_bytes;

/* The main view's runs in tile order (tile k from shade unit k & (H - 1)), each as shade
 * sent it, to packed sRGB. */
__kernel __attribute__((reqd_work_group_size(1, 1, 1)))
void stream_output(__global const int4 *restrict tile_info,
                   __global const int4 *restrict view_info,
                   __global uchar *restrict srgb,
                   __global int *restrict stream_counts,
                   int tile_first, int num_tiles)
{
    int runs = 0;
    for (int k = 0; k < num_tiles; ++k) {
        int4 info = tile_info[tile_first + k];
        int px0 = info.y, py0 = info.z;
        int4 size = view_info[info.x * CLR_VINFO_ROWS + CLR_VINFO_SIZE];
        for (int r = 0; r < CLR_TILE; ++r) {
            int y = py0 + r;
            if (y >= size.y)
                break;
            for (int run = 0; run < CLR_TILE / CLR_SHADE_LANES; ++run) {
                int x0 = px0 + run * CLR_SHADE_LANES;
                if (x0 >= size.x)
                    break;
                stream_run in = receive_run(k & (CLR_STREAM_SHADE_UNITS - 1));
                lane_floats r_s = {in.r}, g_s = {in.g}, b_s = {in.b};
                run_channels linear;
                for (int c = 0; c < CLR_RUN_CHANNELS; ++c)
                    linear.s[c] = 0.0f;
                for (int l = 0; l < CLR_SHADE_LANES; ++l) {
                    linear.s[3 * l] = r_s.s[l];
                    linear.s[3 * l + 1] = g_s.s[l];
                    linear.s[3 * l + 2] = b_s.s[l];
                }
                run_bytes coded;
                for (int part = 0; part < CLR_RUN_CHANNELS / CLR_VECTOR_WIDTH; ++part)
                    coded.v[part] = srgb_bytes(linear.v[part]);
                int first = size.w + y * size.x + x0, num_lanes = CLR_MIN(CLR_SHADE_LANES, size.x - x0);
                for (int c = 0; c < 3 * CLR_SHADE_LANES; ++c) {
                    if (c >= 3 * num_lanes)
                        break;
                    srgb[3 * first + c] = coded.s[c];
                }
                ++runs;
            }
        }
    }
    stream_counts[CLR_SCOUNT_OUTPUT_RUNS] = runs;
}
