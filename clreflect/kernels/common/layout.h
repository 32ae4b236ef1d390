/* layout.h: the records that cross stage and host/device boundaries.
 *
 * GENERATED from clreflect/host/contract.py (python -m clreflect.host.contract --write-header);
 * edit the contract, not this file. Every table is an array of float4 / int4 rows (never
 * structs, never 3-vectors); docs/contract.md describes every buffer.
 */
#ifndef CLR_LAYOUT_H
#define CLR_LAYOUT_H

/* Per object, float4 rows of `objects`. */
#define CLR_OBJ_WORLD_FROM_MODEL 0 /* rows 0..2: world_from_model (row-major 3x4 affine, world space) */
#define CLR_OBJ_NORMAL_FROM_MODEL 3 /* rows 3..5: inverse-transpose of the 3x3 part */
#define CLR_OBJ_COLOR 6            /* rgb = C_d = C_a, w = shininess n */
#define CLR_OBJ_EMISSIVE 7         /* rgb = C_emissive, w = reflectivity k */
#define CLR_OBJ_SPECULAR 8         /* rgb = C_s, w unused */
#define CLR_OBJ_PROBE 9            /* xyz = capture centre B' (world), w = h or sphere radius */
#define CLR_OBJ_BOX_MIN 10         /* xyz = box proxy minimum (world) */
#define CLR_OBJ_BOX_MAX 11         /* xyz = box proxy maximum (world) */
#define CLR_OBJ_BOUNDS_MIN 12      /* xyz = minimum of the object's world-space bounding box (widened by rounding) */
#define CLR_OBJ_BOUNDS_MAX 13      /* xyz = its maximum */
#define CLR_OBJ_ORIENTED_MIN 14    /* xyz = minimum of its box in q = N^T (world - translation), N = NORMAL_FROM_MODEL */
#define CLR_OBJ_ORIENTED_MAX 15    /* xyz = its maximum (an oriented box, widened by rounding) */
#define CLR_OBJ_ROWS 16

/* Per object, int4 rows of `object_flags`. */
#define CLR_OFL_SHADING 0          /* x = specular model, y = cull mode, z = color texture, w = emissive texture (-1: none) */
#define CLR_OFL_CUBE 1             /* x = cube-map index (-1: none), y = method, z = face size, w = first texel */
#define CLR_OFL_TRACE 2            /* x = 1 where no reflected ray can hit the object itself (convex), y, z, w unused */
#define CLR_OFL_ROWS 3

/* Per view, float4 rows of `views`. */
#define CLR_VIEW_CLIP_FROM_WORLD 0 /* rows 0..3 */
#define CLR_VIEW_VIEW_FROM_WORLD 4 /* rows 4..6: rigid 3x4, for the paper's view-space lookup */
#define CLR_VIEW_EYE 7             /* xyz = eye (world), w = 1/far */
#define CLR_VIEW_PROJ 8            /* x = clip_from_view[0][0], y = [1][1] (for pixel rays) */
#define CLR_VIEW_ROWS 9

/* Per view, int4 rows of `view_info`. */
#define CLR_VINFO_SIZE 0           /* x = width, y = height, z = excluded object (-1 none), w = first pixel */
#define CLR_VINFO_TILES 1          /* x = tiles across, y = tiles down, z = first tile, w = 0 (unused) */
#define CLR_VINFO_ROWS 2

/* object_flags SHADING.x */
#define CLR_SPECULAR_PHONG 0
#define CLR_SPECULAR_BLINN 1

/* object_flags SHADING.y */
#define CLR_CULL_BACK 0
#define CLR_CULL_NONE 1

/* object_flags CUBE.y */
#define CLR_METHOD_CLASSIC 0
#define CLR_METHOD_PAPER 1
#define CLR_METHOD_SPHERE 2
#define CLR_METHOD_BOX 3
#define CLR_METHOD_DEPTH 4
#define CLR_METHOD_TRACED 5
#define CLR_METHOD_HYBRID 6

/* tex_table w: flag bits */
#define CLR_TEX_NEAREST 1
#define CLR_TEX_CLAMP 2

/* reflect.cl: main-view pixels per run of a row that one work-item counts (a power of two) */
#define CLR_REFLECT_RUN 64

/* trace_flag: 0 none, TRACE_RAY traverse, TRACE_HINT + t: test cube-map texel t's triangle first */
#define CLR_TRACE_RAY 1
#define CLR_TRACE_HINT 2

/* Slots of the int buffer `counters`. */
#define CLR_COUNTER_APPENDED 0     /* appended_pieces, setup */

/* Slots of the int buffer `stats`. */
#define CLR_STAT_SPHERE_MISS 0     /* sphere_misses, shade */
#define CLR_STAT_BOX_MISS 1        /* box_misses, shade */
#define CLR_STAT_DEPTH_ESCAPE 2    /* depth_escapes, shade */
#define CLR_STAT_TRACED 3          /* traced_pixels, reflect */
#define CLR_STAT_TRACE_CANDIDATES 4 /* trace_candidates, shade */
#define CLR_STAT_HINTED 5          /* hinted_pixels, reflect */

/* Slots of the int buffer `stream_counts`. */
#define CLR_SCOUNT_VERTICES 0      /* vertices, stream_vertex */
#define CLR_SCOUNT_TRIANGLES 1     /* triangles, stream_vertex */
#define CLR_SCOUNT_SETUP_TRIANGLES 2 /* setup_triangles_0, stream_setup */
#define CLR_SCOUNT_SETUP_TRIANGLES_1 3 /* setup_triangles_1, stream_setup */
#define CLR_SCOUNT_SETUP_TRIANGLES_2 4 /* setup_triangles_2, stream_setup */
#define CLR_SCOUNT_SETUP_TRIANGLES_3 5 /* setup_triangles_3, stream_setup */
#define CLR_SCOUNT_SETUP_PIECES 6  /* setup_pieces_0, stream_setup */
#define CLR_SCOUNT_SETUP_PIECES_1 7 /* setup_pieces_1, stream_setup */
#define CLR_SCOUNT_SETUP_PIECES_2 8 /* setup_pieces_2, stream_setup */
#define CLR_SCOUNT_SETUP_PIECES_3 9 /* setup_pieces_3, stream_setup */
#define CLR_SCOUNT_BIN_PIECES 10   /* bin_pieces, stream_bin */
#define CLR_SCOUNT_BIN_ENTRIES 11  /* bin_entries, stream_bin */
#define CLR_SCOUNT_BIN_MOST 12     /* bin_most, stream_bin */
#define CLR_SCOUNT_RASTER_TILES 13 /* raster_tiles_0, stream_raster */
#define CLR_SCOUNT_RASTER_TILES_1 14 /* raster_tiles_1, stream_raster */
#define CLR_SCOUNT_RASTER_TILES_2 15 /* raster_tiles_2, stream_raster */
#define CLR_SCOUNT_RASTER_TILES_3 16 /* raster_tiles_3, stream_raster */
#define CLR_SCOUNT_RASTER_RECORDS 17 /* raster_records_0, stream_raster */
#define CLR_SCOUNT_RASTER_RECORDS_1 18 /* raster_records_1, stream_raster */
#define CLR_SCOUNT_RASTER_RECORDS_2 19 /* raster_records_2, stream_raster */
#define CLR_SCOUNT_RASTER_RECORDS_3 20 /* raster_records_3, stream_raster */
#define CLR_SCOUNT_RASTER_ROWS 21  /* raster_rows_0, stream_raster */
#define CLR_SCOUNT_RASTER_ROWS_1 22 /* raster_rows_1, stream_raster */
#define CLR_SCOUNT_RASTER_ROWS_2 23 /* raster_rows_2, stream_raster */
#define CLR_SCOUNT_RASTER_ROWS_3 24 /* raster_rows_3, stream_raster */
#define CLR_SCOUNT_SHADE_ROWS 25   /* shade_rows_0, stream_shade */
#define CLR_SCOUNT_SHADE_ROWS_1 26 /* shade_rows_1, stream_shade */
#define CLR_SCOUNT_SHADE_ROWS_2 27 /* shade_rows_2, stream_shade */
#define CLR_SCOUNT_SHADE_ROWS_3 28 /* shade_rows_3, stream_shade */
#define CLR_SCOUNT_SHADE_RUNS 29   /* shade_runs_0, stream_shade */
#define CLR_SCOUNT_SHADE_RUNS_1 30 /* shade_runs_1, stream_shade */
#define CLR_SCOUNT_SHADE_RUNS_2 31 /* shade_runs_2, stream_shade */
#define CLR_SCOUNT_SHADE_RUNS_3 32 /* shade_runs_3, stream_shade */
#define CLR_SCOUNT_OUTPUT_RUNS 33  /* output_runs, stream_output */

/* Setup records (one triangle piece each), structure of arrays:
 *   rec_edge_a  int4   (A0, A1, A2, tri_id): edge functions' x coefficients, fixed point
 *   rec_edge_b  int4   (B0, B1, B2, view): edge functions' y coefficients
 *   rec_edge_c  long4  (C0, C1, C2, 0): values at pixel (0, 0)'s centre, fill-rule bias folded in
 *   rec_bbox    int4   (x0, y0, x1, y1) covered pixels, inclusive, clipped to the viewport; x0 > x1: an empty slot
 *   rec_depth   float4 (a, b, c, 0): 1/w at pixel (i, j)'s centre = a*i + b*j + c
 * An empty slot writes only rec_bbox.
 */

#endif
