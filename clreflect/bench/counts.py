"""The harness's work model: what each stage of one frame must process, move and compute.

Counted from the frame's plan, not from the kernels' code, so that the numbers measure
how well an implementation does the work the frame needs (a roofline's rule). The model:

* **work units** (the throughput column): vertex — vertex transforms, one per vertex per
  view; setup and bin — triangles, one per triangle per view plus clipped pieces; raster —
  tiles; shade — pixels of every view it shades (the main view and all cube faces);
  output — main-view pixels. Shade also reports *texel lookups*: texture taps (4 per
  bilinear, 1 per nearest sample) on covered pixels, plus cube-map taps on reflective
  main-view pixels (4 per bilinear lookup; the depth method adds one nearest tap per
  march step and per refinement).
* **bytes** are compulsory traffic, from the one traffic model that the FPGA estimate uses
  too (`clreflect.host.contract.frame_traffic`): every element a kernel launch reads or
  writes, counted once per launch (what a perfect cache would move). Setup's records count
  whole (96 B) only for pieces that cover pixels; an empty slot is its box and view tag
  (32 B). Bin's four kernels each count what they touch; raster reads at most each record
  once and every tile-list entry once; shade reads the whole vertex tables, the textures
  and (main view) the cube maps once per launch.
* **ops** are arithmetic operations of the algorithm, floating-point and integer alike
  (one multiply-add is two), per unit as listed in `OPS`; integer edge tests count as
  ops because on a CPU they use the same vector lanes as the flops of the ceiling.

A stage's roofline bound is bandwidth when its ops per byte fall below the device's
ridge point (GFLOP/s over GB/s), else arithmetic; its fraction is achieved / ceiling.
"""

from __future__ import annotations

import numpy as np

from ..host import contract, layout

# Ops per work unit, from the formulas each stage evaluates (float4 dot = 7, 3x4 affine = 21).
OPS = {
    "vertex_world": 45,  # per vertex: affine position (21), normal 3x3 (15), normalize (9)
    "vertex_clip": 28,  # per vertex and view: a 4x4 clip transform
    "setup": 90,  # per triangle-view: outcodes, divide and snap, 3 edges, bbox, 1/w plane
    "bin_record": 12,  # per record: bbox to tile range (shifts, clamps, compares)
    "bin_entry": 2,  # per tile-list entry: count, then append
    "raster_entry": 30,  # per tile-list entry: edge start values at the tile origin
    "raster_pixel": 12,  # per entry and tile pixel: 3 edge steps + signs, 1/w plane, depth test
    "shade_ray": 20,  # per pixel: centre to world-space ray
    "shade_surface": 130,  # per covered pixel: barycentrics, interpolation, normalizations
    "shade_light": 50,  # per covered pixel and light: L, N.L, reflection, pow, accumulate
    "texture_bilinear": 45,  # per bilinear 2D texture sample (addresses, wrap, 3 lerps)
    "texture_nearest": 10,
    "cube_bilinear": 80,  # face selection, cross-face taps, 3 lerps
    "cube_nearest": 25,
    "reflect_mix": 20,  # R = reflect(-V, N) and the (1 - k) C_lit + k C_refl mix
    # per pixel, 3 channels of output.cl's srgb_levels: clamp (3), exponent and mantissa
    # bits (6), the log2 polynomial (12) and scale (3), floor (5), the exp2 polynomial (10)
    # and power (4), the final select and multiply-add (5), rounding (2): 50 per channel
    "output_pixel": 150,
    # BVH build, per key: the Morton code (centroid, quantize, spread bits: 40), 12 per key and
    # radix pass (its digit counted twice, its place looked up, key and value moved), the leaf
    # gather and bounds (30)
    "bvh_key": 70,
    "bvh_radix_pass": 12,
    # traversal, per traced ray: the Woop frame (30) and about 2 log2(leaves) box tests (25 each)
    # and 4 leaves' triangle tests (40 each); reflect: a ray made (60) and a hit lit (the
    # surface as shade's, without its raster part)
    "trace_setup": 30,
    "trace_box": 25,
    "trace_triangle": 40,
    "reflect_ray": 60,
}
LOOKUP_OPS = {"classic": 40, "paper": 8, "sphere": 20, "box": 25, "depth": 25, "hybrid": 25}


def _taps(filter_name: str) -> int:
    return 1 if filter_name == "nearest" else 4


def view_coverage(scene, packed, plan, vis_id: np.ndarray) -> list:
    """Per view, the covered pixel count of each object.

    Parameters
    ----------
    scene : the Scene rendered.
    packed, plan : the pipeline's PackedScene and FramePlan.
    vis_id : (plan.num_pixels,) int32, the raster stage's triangle ids (-1 empty).

    Returns
    -------
    list of (num_objects,) int64 arrays, one per view, and the empty pixels per view as a
    second list.
    """
    covered, empty = [], []
    tri_object = packed.tris[:, 3]
    for v, view in enumerate(packed.views):
        ids = vis_id[plan.pixel_base[v] : plan.pixel_base[v] + view.width * view.height]
        hit = ids >= 0
        covered.append(np.bincount(tri_object[ids[hit]], minlength=len(scene.objects)))
        empty.append(int(np.count_nonzero(~hit)))
    return covered, empty


def _tracing_counts(pipeline, stats: dict) -> dict:
    """bvh (keys sorted), trace and reflect (reflected rays, each bounce's counted as the first
    bounce's: an upper bound) rows of a frame that traces."""
    p, s = pipeline.packed, pipeline.settings
    keys = contract.bvh_num_keys(p.bvh_tris, s.bvh_leaf)
    rays = int(stats.get("traced_pixels", 0)) * s.max_bounces
    # Hybrid's hinted rays skip the traversal; reflect makes and lights them, and tests each
    # hint's triangle and every object's box against it.
    hinted = int(stats.get("hinted_pixels", 0))
    hint_ops = OPS["trace_triangle"] + p.num_objects * OPS["trace_box"]
    depth = max(keys // s.bvh_leaf, 1).bit_length()
    per_ray = OPS["trace_setup"] + 2 * depth * OPS["trace_box"] + 4 * s.bvh_leaf * OPS["trace_triangle"]
    sort_ops = len(contract.radix_shifts(s.radix_bits)) * p.bvh_tris * OPS["bvh_radix_pass"]
    lit = OPS["shade_surface"] + (len(p.lights) // 2) * OPS["shade_light"]
    listed = rays + hinted
    return {
        "bvh": {"unit": "keys", "units": p.bvh_tris, "ops": p.bvh_tris * OPS["bvh_key"] + sort_ops},
        "trace": {"unit": "rays", "units": rays, "ops": rays * per_ray},
        "reflect": {
            "unit": "rays",
            "units": listed,
            "ops": listed * (OPS["reflect_ray"] + lit) + hinted * (OPS["trace_setup"] + hint_ops),
        },
    }


def frame_counts(scene, pipeline, stats: dict, vis_id: np.ndarray) -> dict:
    """Work units, bytes and ops of every stage of one frame (see the module docstring).

    Parameters
    ----------
    scene : the Scene rendered.
    pipeline : the Renderer's pipeline after rendering `scene` (packed, plan, buffers, settings).
    stats : the frame's `image.stats` (clipped_pieces, tile_entries).
    vis_id : (plan.num_pixels,) int32 visibility ids of that frame.

    Returns
    -------
    dict stage -> {unit, units, bytes, ops} (+ texel_lookups for shade).
    """
    p, plan, s = pipeline.packed, pipeline.plan, pipeline.settings
    nv, nt, nviews = p.num_verts, p.num_tris, len(p.views)
    pieces, entries = int(stats["clipped_pieces"]), int(stats["tile_entries"])
    records = nviews * nt + pieces
    # Setup writes a whole record only for a piece that covers pixels; an empty slot (culled,
    # clipped away or outside the view) gets its bounding box and view tag (setup.cl).
    live = layout.live_records(pipeline.read_record_boxes(records))
    traced = int(stats["traced_pixels"]) if "traced_pixels" in stats else None
    hinted = int(stats.get("hinted_pixels", 0))
    sizes = layout.frame_sizes(
        p,
        plan,
        s,
        tile_entries=entries,
        clipped_pieces=pieces,
        live_records=live,
        clip_slots=layout.clip_slots(p),
        traced_rays=traced,
        hinted_rays=hinted,
    )
    traffic = contract.frame_traffic(sizes)
    tiles = len(plan.tile_info)
    tile_px = s.tile * s.tile
    slots = len(contract.COUNTERS) + len(contract.STATS)
    cam = p.views[0]
    out = {
        "clear": {"unit": "counters", "units": slots, "bytes": 4 * slots, "ops": 0},
        # Vertex transforms every vertex into every view but its excluded object's (vertex.cl).
        "vertex": {
            "unit": "vertices",
            "units": sizes.clip_slots,
            "ops": nv * OPS["vertex_world"] + sizes.clip_slots * OPS["vertex_clip"],
        },
        # Setup works on every view's triangles but its excluded object's (layout.setup_groups).
        "setup": {
            "unit": "triangles",
            "units": sizes.setup_slots,
            "ops": (sizes.setup_slots + pieces) * OPS["setup"],
        },
        "bin": {"unit": "triangles", "units": records, "ops": records * OPS["bin_record"] + entries * OPS["bin_entry"]},
        "raster": {
            "unit": "tiles",
            "units": tiles,
            "ops": entries * (OPS["raster_entry"] + tile_px * OPS["raster_pixel"]),
        },
        "shade": _shade_counts(scene, pipeline, vis_id),
        "output": {
            "unit": "pixels",
            "units": cam.width * cam.height,
            "ops": cam.width * cam.height * OPS["output_pixel"],
        },
    }
    if pipeline.packed.traces:
        out.update(_tracing_counts(pipeline, stats))
    for stage in contract.STAGES:
        if stage in out:
            out[stage]["bytes"] = traffic[stage]
    return {
        name: {key: row[key] for key in ("unit", "units", "bytes", "ops", "texel_lookups") if key in row}
        for name, row in out.items()
    }


def _shade_counts(scene, pipeline, vis_id: np.ndarray) -> dict:
    """Shade's pixels, texel lookups and ops, summed over its launches (its bytes come from
    the traffic model)."""
    p, plan, s = pipeline.packed, pipeline.plan, pipeline.settings
    covered, empty = view_coverage(scene, p, plan, vis_id)
    num_lights = len(scene.lights)
    tex_taps = np.array(
        [
            (_taps(o.material.color_texture.filter) if o.material.color_texture else 0)
            + (_taps(o.material.emissive_texture.filter) if o.material.emissive_texture else 0)
            for o in scene.objects
        ]
    )
    tex_ops = np.array(
        [
            sum(
                OPS["texture_nearest" if t.filter == "nearest" else "texture_bilinear"]
                for t in (o.material.color_texture, o.material.emissive_texture)
                if t
            )
            for o in scene.objects
        ]
    )
    env_taps = 4 if p.env_size else 0
    cube_taps = 1 if s.cube_filter == "nearest" else 4
    cube_ops = OPS["cube_nearest" if s.cube_filter == "nearest" else "cube_bilinear"]
    probe_of = {probe.object_index: probe for probe in p.probes}

    # Launches as the pipeline issues them: one per probe (its six faces), then the main view.
    launches, first = [], 1
    for _ in p.probes:
        launches.append((list(range(first, first + 6)), False))
        first += 6
    launches.append(([0], True))

    pixels = lookups = ops = 0
    for views, reflect in launches:
        n_pix = sum(p.views[v].width * p.views[v].height for v in views)
        n_cov = sum(covered[v] for v in views)
        n_empty = sum(empty[v] for v in views)
        pixels += n_pix
        lookups += int(n_cov @ tex_taps) + n_empty * env_taps
        ops += n_pix * OPS["shade_ray"] + int(n_cov.sum()) * (OPS["shade_surface"] + num_lights * OPS["shade_light"])
        ops += int(n_cov @ tex_ops) + (n_empty * OPS["cube_bilinear"] if p.env_size else 0)
        if reflect:
            for index, probe in probe_of.items():
                n_refl = int(n_cov[index])
                march = {
                    "depth": s.march_steps + 1 + s.march_refine,
                    "hybrid": s.hybrid_march_steps + 1 + s.hybrid_march_refine,
                }.get(probe.method, 0)
                lookups += n_refl * (cube_taps + march)
                ops += n_refl * (
                    OPS["reflect_mix"] + LOOKUP_OPS[probe.method] + cube_ops + march * (OPS["cube_nearest"] + 8)
                )
    return {"unit": "pixels", "units": pixels, "ops": ops, "texel_lookups": lookups}
