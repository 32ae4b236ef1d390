"""The benchmark harness: its work counts, its report schema, the CLI (small sizes, no timings)."""

import json

import numpy as np
import pytest

from clreflect.bench import REPORT_FIELDS, SCHEMA_VERSION, format_report, run_bench
from clreflect.bench.counts import frame_counts, view_coverage
from clreflect.bench.harness import psnr
from clreflect.bench.scenes import BENCH_SCENES, load_bench_scene
from clreflect.cli import main
from clreflect.host.ceilings import measure_ceilings
from clreflect.scene.model import SceneError
from clreflect.scenes import mirror as mirror_scenes

STAGE_KEYS = {
    "name",
    "launches",
    "total_ms",
    "mean_ms",
    "min_ms",
    "max_ms",
    "share",
    "unit",
    "units",
    "per_s",
    "texel_lookups",
    "texel_lookups_per_s",
    "bytes",
    "ops",
    "gbs",
    "gops",
    "ops_per_byte",
    "bound",
    "fraction",
    "fraction_best",
}
SMALL_CEILINGS = dict(copy_mib=4, madd_groups=16, repeats=1)


def small_scene(method="box", cube=16):
    return mirror_scenes.mirror_sphere(cube, method, width=40, height=30)


@pytest.fixture(scope="module")
def ceilings(renderer):
    return measure_ceilings(renderer.device, **SMALL_CEILINGS)


def test01_counts_match_the_frame(renderer):
    scene = small_scene(cube=16)
    image = renderer.render(scene)
    pipe = renderer.pipeline
    p, plan, tile = pipe.packed, pipe.plan, pipe.settings.tile
    work = frame_counts(scene, pipe, image.stats, pipe.read_visibility())
    assert len(p.views) == 7
    # Vertex's and setup's work: every view's, less the mirror sphere's in its own six cube faces.
    sphere = [i for i, o in enumerate(scene.objects) if o.is_reflective]
    assert len(sphere) == 1
    sphere_tris = len(scene.objects[sphere[0]].mesh.faces)
    sphere_verts = len(scene.objects[sphere[0]].mesh.positions)
    assert work["vertex"]["units"] == p.num_verts * 7 - 6 * sphere_verts
    assert work["setup"]["units"] == p.num_tris * 7 - 6 * sphere_tris
    assert work["bin"]["units"] == p.num_tris * 7 + image.stats["clipped_pieces"]
    tiles = -(-40 // tile) * -(-30 // tile) + 6 * (-(-16 // tile)) ** 2
    assert work["raster"]["units"] == tiles == len(plan.tile_info)
    assert work["shade"]["units"] == 40 * 30 + 6 * 16 * 16 == plan.num_pixels
    assert work["output"]["units"] == 40 * 30
    assert work["output"]["bytes"] == 40 * 30 * (12 + 3)  # packed rgb in, sRGB out
    # Setup writes a 96-byte record per piece that covers pixels, 16 bytes (the box) per empty
    # slot: the count of each, independently, from the records' boxes.
    boxes = pipe.read_record_boxes(7 * p.num_tris + image.stats["clipped_pieces"])
    covers = (boxes[:, 0] <= boxes[:, 2]) & (boxes[:, 1] <= boxes[:, 3])
    live = int(covers.sum())
    assert 0 < live < len(boxes)
    # Independently of the boxes' test: every triangle the raster stage shows in the main view
    # (view 0's slots are the triangle indices) has a live record.
    assert covers[np.unique(image.tri_id[image.tri_id >= 0])].all()
    # Setup reads the triangles and the clip positions vertex wrote (none of the sphere's in its cube faces).
    reads = p.num_tris * 16 + (p.num_verts * 7 - 6 * sphere_verts) * 16
    written = work["setup"]["units"] + image.stats["clipped_pieces"]
    assert work["setup"]["bytes"] - reads >= 96 * live + 16 * (written - live)
    assert all(w["bytes"] > 0 and w["ops"] >= 0 for w in work.values())


def test02_coverage_and_texel_lookups(renderer):
    scene = small_scene(cube=16)
    image = renderer.render(scene)
    pipe = renderer.pipeline
    covered, empty = view_coverage(scene, pipe.packed, pipe.plan, pipe.read_visibility())
    for v, view in enumerate(pipe.packed.views):
        assert covered[v].sum() + empty[v] == view.width * view.height
    # The main view's coverage is the image's own triangle ids.
    obj_of = pipe.packed.tris[:, 3]
    ids = image.tri_id[image.tri_id >= 0]
    np.testing.assert_array_equal(covered[0], np.bincount(obj_of[ids], minlength=len(scene.objects)))
    # The reflector is left out of its own cube faces.
    mirror = pipe.packed.probes[0].object_index
    assert all(covered[v][mirror] == 0 for v in range(1, 7))
    # Mirror scene walls and crate are emissive-textured (4 bilinear taps), the mirror adds 4 cube taps.
    work = frame_counts(scene, pipe, image.stats, pipe.read_visibility())
    textured = sum(int(c.sum()) - (int(c[mirror]) if v == 0 else 0) for v, c in enumerate(covered))
    assert work["shade"]["texel_lookups"] == 4 * textured + 4 * int(covered[0][mirror])
    depth = small_scene("depth", 16)
    image = renderer.render(depth)
    s = pipe.settings
    work_d = frame_counts(depth, pipe, image.stats, pipe.read_visibility())
    march = s.march_steps + 1 + s.march_refine
    assert work_d["shade"]["texel_lookups"] - work["shade"]["texel_lookups"] == march * int(covered[0][mirror])


def test03_report_schema_is_stable(renderer, ceilings):
    report = run_bench(small_scene(), device=renderer.device, min_time=0.0, warmup=1, min_frames=2, roofline=ceilings)
    assert report["schema_version"] == SCHEMA_VERSION == 3
    assert set(report) == set(REPORT_FIELDS)
    assert [r["name"] for r in report["stages"]] == ["clear", "vertex", "setup", "bin", "raster", "shade", "output"]
    for row in report["stages"]:
        assert set(row) == STAGE_KEYS
    shade = next(r for r in report["stages"] if r["name"] == "shade")
    assert shade["launches"] == 2 and shade["unit"] == "pixels"
    assert shade["bound"] in ("bandwidth", "compute") and shade["fraction"] > 0
    assert report["frames"]["timed"] == len(report["wall_ms"]["all"]) >= 2
    assert abs(sum(r["share"] for r in report["stages"]) - 1.0) < 0.05
    assert set(report["settings"]) >= {"tile_log2", "wg_shade", "fast_math"}
    assert report["device"]["device"] and report["peer"] is None
    json.dumps(report)  # serializable as is
    text = format_report(report)
    assert "roofline" in text and "shade" in text and report["device"]["device"] in text


def test03b_ceilings_are_sampled_between_the_frames(renderer):
    """roofline=True samples the ceilings once per timed round; fractions use their medians
    (against median stage times) and the best round (against each stage's fastest frame)."""
    report = run_bench(small_scene(), device=renderer.device, min_time=0.0, warmup=1, min_frames=3)
    c = report["ceilings"]
    assert c["statistic"] == "median" and c["samples"] == report["frames"]["timed"] == 3
    # Each ceiling round is followed by an untimed frame, so that the next timed frame finds
    # the caches as frames rendered back to back leave them.
    assert report["frames"]["settle"] == 3 and len(report["wall_ms"]["all"]) == 3
    assert c["best"]["gflops"] >= c["gflops"] > 0
    assert max(c["best"]["copy_kernel_gbs"], c["best"]["copy_buffer_gbs"]) >= c["bandwidth_gbs"] > 0
    for row in report["stages"]:
        if row["name"] != "clear":
            assert row["fraction"] > 0 and row["fraction_best"] > 0, row


def test04_named_scenes():
    assert set(BENCH_SCENES) >= {"standard", "heavy", "mirror_sphere", "flat_mirror", "mirror_cube"}
    _, _, standard = load_bench_scene("standard")
    cam = standard.camera
    assert (cam.width, cam.height) == (1024, 768)
    ball = next(o for o in standard.objects if o.is_reflective)
    assert 19_000 <= ball.mesh.num_tris <= 21_000
    assert (ball.reflection.method, ball.reflection.cube_size) == ("box", 256)
    assert len(standard.lights) == 1
    _, _, heavy = load_bench_scene("heavy")
    assert (heavy.camera.width, heavy.camera.height) == (1920, 1080)
    assert 280_000 <= heavy.num_tris <= 320_000
    assert next(o for o in heavy.objects if o.is_reflective).reflection.cube_size == 512
    with pytest.raises(SceneError, match="expected one of"):
        load_bench_scene("nope")


def test05_ceilings_are_positive(ceilings):
    assert ceilings["bandwidth_gbs"] > 0 and ceilings["gflops"] > 0
    assert ceilings["madd_work_groups"] >= 16
    with pytest.raises(ValueError, match="16 work-groups"):
        measure_ceilings(None, madd_groups=4)


def test05b_arithmetic_ceiling_does_the_work_it_is_timed_for(renderer):
    """The ceiling's kernel result is checked against the float64 recurrence: a kernel that
    does fewer updates than the flop count credits fails the check."""
    import pyopencl as cl

    from clreflect.host import ceilings as ceil
    from clreflect.host.program import kernels_dir

    ctx, queue = renderer.device.context, renderer.device.queue
    source = (kernels_dir() / "ceilings.cl").read_text()
    for iters, ok in ((ceil.MADD_ITERS, True), (ceil.MADD_ITERS // 2, False)):
        program = cl.Program(ctx, source).build(options=["-cl-std=CL1.2", f"-DCLR_MADD_ITERS={iters}"])
        kernel = cl.Kernel(program, "madd_float16")
        kernel.set_scalar_arg_dtypes([None, np.float32, np.float32])
        if ok:
            ceil.check_madd(queue, ctx, kernel)
        else:
            with pytest.raises(RuntimeError, match="did not do the 8 x 256 updates"):
                ceil.check_madd(queue, ctx, kernel)


def test06_psnr():
    a = np.zeros((4, 4, 3), np.uint8)
    assert psnr(a, a) == float("inf")
    b = a.copy()
    b[0, 0, 0] = 255
    assert psnr(a, b) == pytest.approx(10 * np.log10(48))


SCENE = """
ambient = [0.1, 0.1, 0.1]
[camera]
position = [0, 0, 4]
target = [0, 0, 0]
width = 32
height = 24
[[lights]]
position = [2, 3, 4]
[[objects]]
primitive = "sphere"
radius = 1.0
reflectivity = 0.5
reflection = { method = "box", cube_size = 16 }
[[objects]]
primitive = "box"
size = [6, 6, 6]
cull = "none"
"""


def test07_cli_bench_json(tmp_path, capsys):
    path = tmp_path / "small.toml"
    path.write_text(SCENE)
    out = tmp_path / "report.json"
    assert (
        main(["bench", "--scene", str(path), "--min-time", "0", "--no-roofline", "--peer", "off", "--json", str(out)])
        == 0
    )
    text = capsys.readouterr().out
    assert "shade" in text and "wrote" in text
    report = json.loads(out.read_text())
    assert report["schema_version"] == SCHEMA_VERSION and report["scene"]["name"] == "small"
    assert report["ceilings"] is None


def test08_cli_bench_bad_input(tmp_path, capsys):
    assert main(["bench", "--scene", "nope", "--peer", "off"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope" in err
    assert main(["bench", "--scene", "standard", "--json", str(tmp_path / "no" / "r.json")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test08b_the_report_records_a_stand_in(stand_in):
    """A bench run on a stand-in class (CLREFLECT_CPU_CLASS) records its profile, knobs and
    target macros, and says in the JSON and the text that it is a stand-in."""
    report = run_bench(small_scene(), device=stand_in, min_time=0.0, warmup=1, min_frames=2, roofline=False)
    prof = report["profile"]
    assert prof["cpu_class"] == stand_in.stand_in and prof["cpu_class"].startswith("sse stand-in on ")
    assert prof["isa"] == "sse" and prof["stand_in_on"] and prof["native_float_width"] == 4
    assert prof["fitted_knobs"]["shade_lanes"] == report["settings"]["shade_lanes"] == 4
    assert "-DCLR_ESTIMATES=0" in report["build_options"]
    assert f"profile: {stand_in.stand_in}, native float x4" in format_report(report)


def test09_tracing_stages_have_their_own_roofline_rows(renderer, ceilings):
    """Issue 20 item 4: a frame that traces shows the BVH build, the traversal and the rays'
    passes as stages of their own, with throughput and roofline fractions."""
    from clreflect.host.layout import pack_scene

    for method in ("traced", "hybrid"):
        scene = small_scene(method)
        report = run_bench(scene, device=renderer.device, min_time=0.0, warmup=1, min_frames=2, roofline=ceilings)
        rows = {r["name"]: r for r in report["stages"]}
        assert {"bvh", "trace", "reflect"} <= set(rows), method
        # hybrid's lone convex reflector is left out of the tree: no ray can hit it.
        assert rows["bvh"]["unit"] == "keys" and rows["bvh"]["units"] == pack_scene(scene).bvh_tris
        assert (pack_scene(scene).bvh_tris < scene.num_tris) == (method == "hybrid")
        assert rows["trace"]["unit"] == rows["reflect"]["unit"] == "rays" and rows["trace"]["units"] > 0
        for name in ("bvh", "trace", "reflect"):
            row = rows[name]
            assert row["launches"] >= 1 and row["bytes"] > 0 and row["ops"] > 0, (method, row)
            assert row["bound"] in ("bandwidth", "compute") and row["fraction"] > 0, (method, row)
        text = format_report(report)
        assert all(f"\n{name} " in text for name in ("bvh", "trace", "reflect"))


def test10_tracing_traffic_grows_with_the_traced_rays(renderer):
    """A hybrid frame traces a few of the mirror's pixels: its ray launches touch what those
    rays reach, not the whole texture and vertex tables (which alone outweigh the flag passes)."""
    from clreflect.host import contract, layout

    renderer.render(small_scene("hybrid"))
    pipe = renderer.pipeline
    p, s = pipe.packed, pipe.settings
    main_pixels = p.views[0].width * p.views[0].height
    tables = p.num_texels * 16 + p.num_verts * (16 + 16 + 8) + p.num_tris * 16
    assert tables > 4 * main_pixels * 4  # the tables would dominate a model that counted them per launch

    def reflect_bytes(rays):
        return contract.frame_traffic(layout.frame_sizes(p, pipe.plan, s, traced_rays=rays))["reflect"]

    runs = -(-p.views[0].width // contract.CONSTANT["REFLECT_RUN"]) * p.views[0].height
    # No ray: the two passes over the pixels' flags, the run counts and offsets, the small tables.
    assert reflect_bytes(0) <= 2 * main_pixels * 4 + 4 * (runs + 1) * 4 + 16 * 1024
    # Each ray adds at most: its pixel's id and flag, its list entries (origin, direction,
    # pixel, accumulator), its surface's triangle and three corners (clip, world position,
    # normal); per bounce its ray read and rewritten, its hit and hit id, the accumulator read
    # and written, the hit's triangle and corners (position, normal, uv), two textures'
    # bilinear taps and the environment's; then the accumulator, pixel and rgb composited.
    surface = 4 + 4 + (16 + 16 + 4 + 16) + 16 + 3 * (16 + 16 + 16)
    bounce = 2 * 32 + 16 + 4 + 2 * 16 + 16 + 3 * (16 + 16 + 8) + 8 * 16 + 4 * 16
    per_ray = surface + s.max_bounces * bounce + 16 + 4 + 6 * 4
    assert 0 < reflect_bytes(10) - reflect_bytes(0) <= 10 * per_ray
