"""The host/device contract: declared once (the generated header, every kernel signature and
knob, the buffer counts), and sizes at the 2^31 boundary that fail cleanly, never wrap."""

import dataclasses
import re
import subprocess

import numpy as np
import pytest
import trimesh

from clreflect import Camera, Material, Object, Reflection, Renderer, RenderSettings, Scene
from clreflect.fpga.lint import strip_comments
from clreflect.host import contract, layout
from clreflect.host.device import DeviceError
from clreflect.host.pipeline import Pipeline
from clreflect.host.program import build_options, kernels_dir
from tests.conftest import mesh_from_trimesh
from tests.fpga.test_portability import CLANG, CLANG_BASE, needs_clang

KERNELS = kernels_dir()


def test_counts_up_to_the_limit_pass_and_past_it_fail():
    assert contract.check_count("tile_tris", contract.INDEX_LIMIT, 4) == contract.INDEX_LIMIT
    # 2^31 entries wrapped the old signed pool counter negative; 2^31 - 1 is INT_MAX itself,
    # past which the kernels' look-ahead indices (r + 3, a chunk's end) would wrap.
    for count in (contract.INDEX_LIMIT + 1, 2**31 - 1, 2**31, 2**32 + 5, -1):
        with pytest.raises(contract.SizeLimitError, match=f"'tile_tris' needs {count} elements"):
            contract.check_count("tile_tris", count, 4)
    assert contract.INDEX_LIMIT + 2**16 == 2**31


def test_grown_capacity_stays_within_the_limit():
    assert contract.grown_capacity(1000, 1.25, 1024) == 2274
    near = contract.INDEX_LIMIT - 10
    assert contract.grown_capacity(near, 1.25, 1024) == contract.INDEX_LIMIT
    assert contract.grown_capacity(100, 1.25, 64, limit=120) == 120


def test_a_pool_need_past_2_31_is_a_clean_error_not_a_launch():
    """The 4100-triangle, 8192 x 8192 case needed more than 2^31 entries: the host refuses
    to size a pool the kernels' int indices cannot address."""
    pipeline = Pipeline(settings=RenderSettings())
    with pytest.raises(
        DeviceError,
        match=r"out of device memory: buffer 'tile_tris' needs 2147483648 elements "
        r"\(8589934592 bytes\)",
    ):
        pipeline._grow(0, 2**31)
    assert pipeline.pool_capacity == RenderSettings().initial_pool
    assert pipeline._grow(0, contract.INDEX_LIMIT - 5)
    assert pipeline.pool_capacity == contract.INDEX_LIMIT


def test_scene_tables_past_the_limit_fail_before_any_upload():
    """22 reflectors with 4096-texel cube faces: 2.2 G cube texels, past int indices."""
    ball = mesh_from_trimesh(trimesh.creation.icosphere(1), "ball")
    objs = tuple(
        Object(
            ball,
            Material(reflectivity=0.5),
            position=(3.0 * k, 0, -5),
            reflection=Reflection(method="box", cube_size=4096),
        )
        for k in range(22)
    )
    scene = Scene(Camera((0, 0, 3), (0, 0, -1), width=32, height=24), objs)
    renderer = Renderer()
    with pytest.raises(DeviceError, match="out of device memory: buffer 'cube_texels' needs 2214592512 elements"):
        renderer.render(scene)
    assert renderer.pipeline.buffers == {}


def test_setup_counter_bound_is_checked():
    """counters[0] may reach 5 pieces per triangle and view: checked like a buffer."""
    with pytest.raises(contract.SizeLimitError, match="'counters' needs"):
        contract.check_count("counters", contract.MAX_APPENDED_PER_TRIANGLE * (2**29), 4)
    assert np.int64(contract.MAX_APPENDED_PER_TRIANGLE) * (2**28) < contract.INDEX_LIMIT


# --------------------------------------------------------------------------- declared once


def test_checked_in_layout_header_is_generated_from_the_contract():
    assert contract.HEADER_PATH == KERNELS / "common" / "layout.h"
    assert contract.HEADER_PATH.read_text() == contract.header_text(), (
        "kernels/common/layout.h is stale: run python -m clreflect.host.contract --write-header"
    )
    assert contract.main(["--check"]) == 0


def test_header_check_fails_when_stale(tmp_path, monkeypatch):
    stale = tmp_path / "layout.h"
    stale.write_text(contract.header_text().replace("#define CLR_OBJ_ROWS 16", "#define CLR_OBJ_ROWS 17"))
    monkeypatch.setattr(contract, "HEADER_PATH", stale)
    assert contract.main(["--check"]) == 1


@needs_clang
def test_layout_header_compiles_alone(tmp_path):
    """Plain C: the header alone, and a kernel that only includes it, pass strict clang."""
    source = tmp_path / "only_layout.cl"
    source.write_text(
        '#include "common/layout.h"\n'
        "__kernel __attribute__((reqd_work_group_size(1, 1, 1)))\n"
        "void rows(__global int *restrict out) { out[0] = CLR_OBJ_ROWS + CLR_STAT_DEPTH_ESCAPE; }\n"
    )
    result = subprocess.run(
        [CLANG, *CLANG_BASE, "-Werror", "-I", str(KERNELS), str(source)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr


def kernel_signatures() -> dict:
    """name -> (file stem, work-group size text, [parameter declarations]) of every __kernel; a
    kernel that a macro defines once per unit (`void name_##u(...)`, stream.cl) by its name
    without the unit, and whether it is such a one."""
    pattern = re.compile(
        r"__kernel\s+__attribute__\(\(reqd_work_group_size\(\s*(\w+)\s*,[^)]*\)\)\)\s*"
        r"void\s+(\w+?)(_##u)?\s*\(([^)]*)\)"
    )
    found = {}
    for path in sorted(KERNELS.glob("*.cl")):
        # Macro bodies read as code: their line continuations go.
        text = strip_comments(path.read_text()).replace("\\\n", "\n")
        assert text.count("__kernel") == len(pattern.findall(text)), f"{path.name}: a __kernel the test cannot parse"
        for wg, name, per_unit, params in pattern.findall(text):
            found[name] = (path.stem, wg, [" ".join(p.split()) for p in params.split(",")], bool(per_unit))
    return found


def test_every_kernel_signature_matches_the_contract():
    found = kernel_signatures()
    assert set(found) == set(contract.KERNEL), "kernels in the sources and in the contract differ"
    for name, (stem, wg, params, per_unit) in found.items():
        k = contract.KERNEL[name]
        assert (k.stage, k.work_group) == (stem, wg), name
        assert params == [a.signature() for a in k.args], name
        assert per_unit == bool(k.units), name


def test_replicated_kernels_have_a_copy_per_unit():
    """stream.cl instantiates each unit macro up to STREAM_MAX_UNITS copies, numbered from 0."""
    text = (KERNELS / "stream.cl").read_text()
    for k in contract.KERNELS:
        if k.units:
            macro = {
                "stream_setup": "CLR_SETUP_UNIT",
                "stream_raster": "CLR_RASTER_UNIT",
                "stream_shade": "CLR_SHADE_UNIT",
            }[k.name]
            copies = sorted(int(u) for u in re.findall(rf"^{macro}\((\d)\)$", text, re.M))
            assert copies == list(range(contract.STREAM_MAX_UNITS)), k.name
            assert contract.contract_kernel(contract.unit_kernel(k.name, 3)) is k
    with pytest.raises(KeyError):
        contract.contract_kernel("stream_setup_4")


def test_kernel_arguments_bind_by_name():
    bindings = {a.name: a.name.upper() for a in contract.KERNEL["scan_bins"].args}
    assert contract.kernel_args("scan_bins", dict(bindings, extra=1)) == ["BIN_ENTRIES", "BIN_FIRST", "NUM_BINS"]
    with pytest.raises(KeyError, match="scan_bins: no value bound to argument 'num_bins'"):
        contract.kernel_args("scan_bins", {"bin_entries": 1, "bin_first": 2})


def knob_defaults() -> dict:
    """name -> (default text, [files]) of every `#ifndef NAME / #define NAME value` knob."""
    found = {}
    for path in sorted(KERNELS.glob("*.cl")) + sorted((KERNELS / "common").glob("*.h")):
        text = strip_comments(path.read_text())
        for name, value in re.findall(r"#ifndef (CLR_\w+)\s*\n\s*#define \1 ([^\n]+)", text):
            entry = found.setdefault(name, (value.strip(), []))
            assert entry[0] == value.strip(), f"{name}: default {value.strip()} in {path.name}, {entry[0]} elsewhere"
            entry[1].append(path.relative_to(KERNELS).as_posix())
    return found


def test_every_knob_default_matches_the_contract_and_the_settings():
    from clreflect.host import ceilings
    from clreflect.scene import model as scene

    found = knob_defaults()
    assert set(found) == set(contract.KNOB), "knobs in the sources and in the contract differ"
    defaults = RenderSettings()
    for name, (value, files) in found.items():
        knob = contract.KNOB[name]
        assert (value, sorted(files)) == (knob.default, sorted(knob.files)), name
        if knob.setting:
            assert value == str(getattr(defaults, knob.setting)), f"{name} {value} vs settings.{knob.setting}"
    # The macros the settings set at build time are exactly the knobs with a setting.
    built = {o[2:].partition("=")[0]: o.partition("=")[2] for o in build_options(defaults) if o.startswith("-D")}
    assert set(built) == {k.name for k in contract.KNOBS if k.setting}
    assert all(built[k.name] == k.default for k in contract.KNOBS if k.setting)
    # Knobs the host does not set at build time agree with the host's limits.
    assert int(found["CLR_MAX_VIEWPORT"][0]) == scene.MAX_VIEWPORT
    assert int(found["CLR_MAX_LIGHTS"][0]) == scene.MAX_LIGHTS
    assert eval(found["CLR_MAX_VIEWS"][0]) == 1 + 6 * scene.MAX_REFLECTORS
    assert (int(found["CLR_WG_CEIL"][0]), int(found["CLR_MADD_ITERS"][0])) == (ceilings.WG, ceilings.MADD_ITERS)


def test_uploaded_tables_have_the_declared_counts():
    """Every scene and plan table that pack_scene / plan_frame build has the element count the
    contract's formula gives (a textured, environment-lit scene with a reflector)."""
    from tests.oclgrind_render import tiny_scene

    scene = tiny_scene(method="box", textured=True, env=True)
    packed = layout.pack_scene(scene)
    plan = layout.plan_frame(packed.views, RenderSettings())
    # With the textures' mip chains, whose table (tex_mips) is then uploaded too.
    sizes = layout.frame_sizes(packed, plan, RenderSettings(texture_filter="trilinear"))
    assert sizes.num_textures == 1 and sizes.env_texels > 0 and sizes.cube_sizes == (8,)
    tables = {
        **{name: getattr(packed, name) for name in contract.SCENE_BUFFERS},
        **{name: getattr(plan, name) for name in contract.PLAN_BUFFERS if name != "setup_groups"},
        "setup_groups": layout.setup_groups(packed, RenderSettings().wg_setup),
    }
    for name, array in tables.items():
        buf = contract.BUFFER[name]
        assert len(array) == buf.elements(sizes), name
        assert array.dtype.itemsize * (array.size // len(array)) == buf.itemsize, name


def test_frame_buffers_are_allocated_as_declared(renderer):
    from tests.oclgrind_render import tiny_scene

    renderer.render(tiny_scene(method="depth"))
    p = renderer.pipeline
    sizes = layout.frame_sizes(p.packed, p.plan, p.settings, max_extra=p.max_extra, pool_capacity=p.pool_capacity)
    for name, (itemsize, count) in contract.frame_buffers(sizes).items():
        assert p.buffers[name].size >= max(itemsize * count, 16), name


def test_record_bytes_and_stats_come_from_the_buffers():
    assert contract.RECORD_BYTES == 16 + 16 + 32 + 16 + 16
    assert contract.EMPTY_RECORD_BYTES == 16  # the box only (setup.cl write_empty)
    assert contract.STAT_NAMES == (
        "sphere_misses",
        "box_misses",
        "depth_escapes",
        "traced_pixels",
        "trace_candidates",
        "hinted_pixels",
    )
    producers = {"shade": KERNELS / "common" / "shade.h", "reflect": KERNELS / "reflect.cl"}
    for slot in contract.STATS:
        assert f"CLR_{slot.macro}" in producers[slot.producer].read_text(), slot.macro


def test_bench_and_fpga_model_use_one_traffic_model(renderer):
    """The bench's per-stage bytes and the FPGA estimate's are the same numbers for a frame."""
    from clreflect.bench.counts import frame_counts
    from clreflect.fpga import model as fpga_model
    from clreflect.fpga import tune
    from tests.oclgrind_render import tiny_scene

    scene = tiny_scene(method="box", textured=True, env=True)
    image = renderer.render(scene)
    pipe = renderer.pipeline
    work = frame_counts(scene, pipe, image.stats, pipe.read_visibility())
    est = fpga_model.estimate(pipe.settings, tune.frame_counts(pipe, image.stats))
    assert {stage: work[stage]["bytes"] for stage in contract.STAGES if stage in work} == {
        stage: est.stages[stage].bytes_per_frame for stage in contract.STAGES if est.stages[stage].bytes_per_frame
    }
    # Empty record slots cost their box and view tag, not a whole record.
    sizes = tune.frame_counts(pipe, image.stats)
    assert sizes.live_records < sizes.num_records
    full = contract.frame_traffic(dataclasses.replace(sizes, live_records=None))["setup"]
    # ... and the slots of a view's excluded object nothing.
    setup_written = sizes.setup_slots + sizes.clipped_pieces
    assert setup_written < sizes.num_records
    assert full - work["setup"]["bytes"] == (setup_written - sizes.live_records) * (96 - 16)
