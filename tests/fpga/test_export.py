"""`clreflect export-kernels`: the export is self-contained (the files and their config header
alone compile, with PoCL and strict clang), honours the chosen knobs, and renders the same
image as the package's kernels."""

import dataclasses
import re
import subprocess

import numpy as np
import pyopencl as cl
import pytest

from clreflect import Renderer
from clreflect.cli import main
from clreflect.fpga import export
from clreflect.host import contract
from clreflect.host.device import Device
from clreflect.host.pipeline import Pipeline
from clreflect.host.program import STAGE_FILES, build_options, device_options, kernels_dir
from clreflect.scene.model import SceneError
from clreflect.scenes.mirror import mirror_sphere
from clreflect.settings import RenderSettings
from tests.fpga.test_portability import CLANG, CLANG_BASE, CLANG_MODES, needs_clang
from tests.host.test_stream import BASE as STREAM_BASE
from tests.host.test_stream import EMULATOR_DEVICE
from tests.test_implementations import IMPLEMENTATIONS
from tests.test_implementations import LABELS as IMPLEMENTATION_LABELS

KNOBS = "tile_log2=3,bin_tiles_log2=1,shade_lanes=16,wg_raster=4,wg_shade=32,wg_bin=2,cube_filter=nearest,march_steps=8"
SETTINGS = RenderSettings(
    tile_log2=3,
    bin_tiles_log2=1,
    shade_lanes=16,
    wg_raster=4,
    wg_shade=32,
    wg_bin=2,
    cube_filter="nearest",
    march_steps=8,
)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export") / "kernels"
    export.export_kernels(folder, export.parse_settings(KNOBS))
    return folder


@pytest.fixture(scope="module")
def device():
    return Device()


def build_exported(device, folder, filename):
    """Builds an exported file with the include path only: no -D options."""
    program = cl.Program(device.context, (folder / filename).read_text())
    return program.build(options=["-cl-std=CL1.2", "-I", str(folder)])


def test01_export_writes_sources_headers_config_and_readme(exported):
    names = {p.relative_to(exported).as_posix() for p in exported.rglob("*") if p.is_file()}
    expected = set(STAGE_FILES.values()) | {f"common/{h.name}" for h in (kernels_dir() / "common").glob("*.h")}
    assert names == expected | {"clreflect_config.h", "README.md"}
    for filename in STAGE_FILES.values():
        text = (exported / filename).read_text()
        first_directive = next(line for line in text.splitlines() if line.startswith("#"))
        assert first_directive == '#include "clreflect_config.h"'
        assert text.replace('#include "clreflect_config.h"\n', "", 1) == (kernels_dir() / filename).read_text()


def test02_config_header_holds_every_chosen_macro(exported):
    header = (exported / "clreflect_config.h").read_text()
    for option in build_options(SETTINGS):
        if option.startswith("-D"):
            name, _, value = option[2:].partition("=")
            assert re.search(rf"^#define {name}{' ' + value if value else ''}$", header, re.M), option


def test03_exported_files_build_on_pocl_with_the_chosen_work_group_sizes(exported, device):
    for filename in STAGE_FILES.values():
        program = build_exported(device, exported, filename)
        entries = export.kernel_entries((exported / filename).read_text())
        assert entries, filename
        for name, macro in entries:  # CLR_WG_RASTER -> settings.wg_raster; a literal (scan_bins: 1) as is
            wg = cl.Kernel(program, name).get_work_group_info(
                cl.kernel_work_group_info.COMPILE_WORK_GROUP_SIZE, device.device
            )
            if macro == "CLR_WG_SCAN":  # common/scan.h: fixed, one work-group scans
                size = contract.WG_SCAN
            else:
                size = int(macro) if macro.isdigit() else getattr(SETTINGS, macro.removeprefix("CLR_").lower())
            assert list(wg) == [size, 1, 1], name


@needs_clang
@pytest.mark.parametrize("mode", sorted(CLANG_MODES))
@pytest.mark.parametrize("filename", sorted(STAGE_FILES.values()))
def test04_exported_files_pass_strict_clang_alone(exported, filename, mode):
    cmd = [CLANG, *CLANG_BASE, *CLANG_MODES[mode], "-I", str(exported), str(exported / filename)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize("where", ["pip-pocl", "intel-fpga-emulator"])
def test05_exported_programs_render_the_same_image(exported, device, where):
    """Programs built from the export with the include path only (as an offline compiler
    would, e.g. `aoc -march=emulator -I DIR`), placed in the device's program cache under the
    key the pipeline looks up, render what the package's kernels render on pip's PoCL with the
    same settings; on PoCL and, where installed, on Intel's FPGA emulator."""
    if where != "pip-pocl" and where not in IMPLEMENTATION_LABELS:
        pytest.skip(f"{where} not present: {IMPLEMENTATIONS[where]}")
    scene = mirror_sphere(cube_size=16, width=48, height=36)
    reference = Renderer(device, settings=SETTINGS).render(scene)
    fresh = Device(IMPLEMENTATION_LABELS.get(where))
    for stage, filename in STAGE_FILES.items():
        fresh.programs[(stage, build_options(SETTINGS) + device_options(fresh))] = build_exported(
            fresh, exported, filename
        )
    exported_keys = set(fresh.programs)
    frame = Pipeline(fresh, SETTINGS).render(scene)
    assert set(fresh.programs) == exported_keys  # the pipeline built nothing from the package's files
    assert np.array_equal(frame.tri_id, reference.tri_id)
    assert np.array_equal(frame.rgb, reference.rgb)


def test06_readme_documents_files_macros_and_consumes_produces(exported):
    text = (exported / "README.md").read_text()
    for stage, filename in STAGE_FILES.items():
        source = (kernels_dir() / filename).read_text()
        assert f"### {stage}: `{filename}`" in text
        for line in export.header_comment(source).splitlines():
            if line.startswith(("Consumes:", "Produces:")):
                assert line in text
        for name, _ in export.kernel_entries(source):
            assert f"`{name}`" in text
    for name in export.MACRO_DOC:
        assert f"`{name}`" in text
    assert "Intel FPGA SDK for OpenCL" in text and "Vitis" in text


def test07_fast_math_is_a_compiler_flag_in_header_and_readme(tmp_path):
    export.export_kernels(tmp_path, RenderSettings(fast_math=True))
    assert "-cl-fast-relaxed-math" in (tmp_path / "clreflect_config.h").read_text()
    assert "-cl-fast-relaxed-math" in (tmp_path / "README.md").read_text()


def test08_macro_docs_and_host_fields_match_build_options():
    """Guards: every macro build_options can emit is documented, and exactly the host fields
    leave the kernel options unchanged."""
    macros = set(export.config_macros(RenderSettings())[0])
    for cube_filter in ("nearest", "trilinear"):
        macros |= set(export.config_macros(RenderSettings(cube_filter=cube_filter))[0])
    macros |= set(export.config_macros(RenderSettings(texture_filter="anisotropic"))[0])
    assert macros == set(export.MACRO_DOC)
    base = RenderSettings()
    changed = {
        "tile_log2": 3,
        "bin_tiles_log2": 1,
        "bin_chunk_log2": 3,
        "subpixel_bits": 2,
        "shade_lanes": 4,
        "setup_lanes": 4,
        "vertex_lanes": 4,
        "wg_vertex": 8,
        "wg_setup": 8,
        "wg_bound": 4,
        "wg_bin": 8,
        "wg_raster": 4,
        "wg_shade": 4,
        "wg_output": 4,
        "wg_mip": 4,
        "samples": 4,
        "march_steps": 2,
        "march_refine": 1,
        "hybrid_march_steps": 8,
        "hybrid_march_refine": 1,
        "cube_filter": "nearest",
        "texture_filter": "trilinear",
        "fast_math": True,
        "initial_pool": 7,
        "initial_extra": 7,
        "reuse_cube_maps": True,
        "max_bounces": 3,
        "keep_bvh": True,
        "wg_bvh": 8,
        "radix_bits": 3,
        "radix_run": 4,
        "bvh_leaf": 2,
        "wg_trace": 8,
        "trace_stack": 24,
        "wg_reflect": 8,
        "pipeline": "stream",
        "stream_setup_units": 2,
        "stream_raster_units": 2,
        "stream_shade_units": 2,
        "stream_depth_tris": 2,
        "stream_depth_pieces": 2,
        "stream_depth_rows": 2,
        "stream_depth_runs": 2,
    }
    assert set(changed) == {f.name for f in dataclasses.fields(RenderSettings)}
    for name, value in changed.items():
        same = build_options(dataclasses.replace(base, **{name: value})) == build_options(base)
        assert same == (name in export.HOST_FIELDS), name


@pytest.mark.parametrize(
    "text, message",
    [
        ("tile_log2=9", "settings.tile_log2"),
        ("tile=3", "unknown key 'tile'"),
        ("initial_pool=5", "host setting"),
        ("wg_raster=four", "wg_raster='four' is not an integer"),
        ("fast_math=maybe", "fast_math='maybe' is not true or false"),
        ("tile_log2=3,tile_log2=4", "given twice"),
        ("tile_log2", "'tile_log2' is not key=value"),
    ],
)
def test09_bad_settings_are_one_clear_error(text, message):
    with pytest.raises(SceneError, match=re.escape(message)):
        export.parse_settings(text)


def test10_cli_exports_and_reports_bad_settings_writing_nothing(tmp_path, capsys):
    assert main(["export-kernels", str(tmp_path / "good"), "--settings", KNOBS]) == 0
    assert (tmp_path / "good" / "clreflect_config.h").read_text() == export.config_header(SETTINGS)
    assert main(["export-kernels", str(tmp_path / "out"), "--settings", "wg_shade=3"]) == 2
    assert "wg_shade" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# tests/host/test_stream.py's NDRange settings in the stream form, some stream knobs changed.
STREAM_SETTINGS = dataclasses.replace(STREAM_BASE, pipeline="stream", stream_shade_units=2, stream_depth_rows=32)


def test11_stream_export_is_one_program_with_channels_and_aoc_commands(tmp_path):
    folder = tmp_path / "stream"
    paths = export.export_kernels(folder, STREAM_SETTINGS, "stream")
    names = {p.relative_to(folder).as_posix() for p in paths}
    assert names == {"stream.cl", "clreflect_config.h", "README.md"} | {
        f"common/{h.name}" for h in (kernels_dir() / "common").glob("*.h")
    }
    header = (folder / "clreflect_config.h").read_text()
    assert re.search(r"^#define CLR_CHANNELS$", header, re.M)
    assert re.search(r"^#define CLR_STREAM_SHADE_UNITS 2$", header, re.M)
    assert re.search(r"^#define CLR_STREAM_DEPTH_ROWS 32$", header, re.M)
    notes = (folder / "README.md").read_text()
    assert "aoc -march=emulator -I . -cl-std=CL1.2 stream.cl" in notes
    assert "aoc -board=<board> -I . -cl-std=CL1.2 stream.cl -o stream.aocx" in notes
    assert "`stream_vertex`" in notes and "`stream_output`" in notes


@pytest.mark.skipif(
    "intel-fpga-emulator" not in IMPLEMENTATION_LABELS, reason=IMPLEMENTATIONS["intel-fpga-emulator"] + " not present"
)
def test12_stream_export_builds_alone_on_the_emulator_and_renders_the_same_image(tmp_path):
    """Built with the include path only (as `aoc -march=emulator -I DIR stream.cl`), in the cache
    slot the stream pipeline looks up: the NDRange pipeline's image, bit for bit."""
    from clreflect.host.program import stream_options
    from clreflect.host.stream import StreamPipeline

    folder = tmp_path / "stream"
    export.export_kernels(folder, STREAM_SETTINGS, "stream")
    scene = mirror_sphere(cube_size=16, width=48, height=36)
    # tests/host/test_stream.py's device and NDRange settings (the same knobs but the stream
    # form's, which no NDRange kernel reads): its program is built once for both files.
    emulator = EMULATOR_DEVICE
    reference = Pipeline(emulator, STREAM_BASE).render(scene)
    key = ("stream", build_options(STREAM_SETTINGS) + device_options(emulator) + stream_options(emulator))
    emulator.programs[key] = build_exported(emulator, folder, "stream.cl")
    frame = StreamPipeline(emulator, STREAM_SETTINGS).render(scene)
    assert np.array_equal(frame.tri_id, reference.tri_id)
    assert np.array_equal(frame.rgb, reference.rgb)
    assert np.array_equal(frame.srgb, reference.srgb)


def test13_cli_exports_the_stream_form(tmp_path):
    from clreflect.cli import main

    assert (
        main(["export-kernels", "-q", "--pipeline", "stream", str(tmp_path / "s"), "--settings", "shade_lanes=8"]) == 0
    )
    assert (tmp_path / "s" / "stream.cl").is_file() and not (tmp_path / "s" / "shade.cl").exists()
