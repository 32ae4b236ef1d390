"""Program building: -D options from one function, the cache, and prebuilt binaries."""

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clreflect import Renderer, RenderSettings
from clreflect.host import fitted
from clreflect.host.device import Device
from clreflect.host.program import (
    STAGE_FILES,
    BuildError,
    build_logs,
    build_options,
    device_options,
    included_files,
    kernels_dir,
    save_binaries,
    stage_logs,
)
from clreflect.scenes import load_default_scene
from tests.fpga.test_portability import CLANG, needs_clang
from tests.host.test_fitted import AVX2, AVX512, SSE, cpu

RENDER_FROM_BINARIES = """
import sys
import numpy as np
from clreflect import Renderer
from tests.host.test_program import small_default_scene
np.save(sys.argv[2], Renderer(binaries=sys.argv[1]).render(small_default_scene()).rgb)
"""


def small_default_scene():
    scene = load_default_scene()
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=80, height=60))


def test01_build_options_carry_every_knob():
    opts = build_options(RenderSettings(tile_log2=3, wg_shade=32, fast_math=True, cube_filter="nearest"))
    assert opts[0] == "-cl-std=CL1.2"
    assert "-DCLR_TILE_LOG2=3" in opts and "-DCLR_WG_SHADE=32" in opts
    assert "-cl-fast-relaxed-math" in opts and "-DCLR_CUBE_NEAREST" in opts
    assert build_options(RenderSettings()) != opts


def test02_programs_are_cached_per_device_and_options(renderer):
    count = len(renderer.device.programs)
    Renderer(device=renderer.device)
    assert len(renderer.device.programs) == count


def test03_render_from_prebuilt_binaries_in_a_fresh_process(renderer, tmp_path):
    paths = save_binaries(renderer.device, RenderSettings(), tmp_path / "bin")
    assert {p.name for p in paths} == {f"{stage}.bin" for stage in STAGE_FILES}
    assert {"vertex.bin", "shade.bin", "cubemip.bin", "samples.bin", "bvh.bin", "trace.bin", "reflect.bin"} <= {
        p.name for p in paths
    }
    out = tmp_path / "from_binary.npy"
    done = subprocess.run(
        [sys.executable, "-c", RENDER_FROM_BINARIES, str(tmp_path / "bin"), str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=Path(__file__).parents[2],
    )
    assert done.returncode == 0, done.stderr
    assert np.array_equal(np.load(out), renderer.render(small_default_scene()).rgb)


def test04_missing_binary_is_a_clear_error(tmp_path):
    with pytest.raises(BuildError, match="no prebuilt binary"):
        Renderer(binaries=tmp_path)


def test05_target_options_on_pocl_cpu_only_and_prefetches_change_no_pixel(renderer, monkeypatch):
    """PoCL's CPU device builds with the prefetches and its ISA's estimates (common/target.h),
    other devices with the vector width only; a build without the prefetches renders the same
    image, one without the estimates an image within 2e-5."""
    if not renderer.device.is_pocl_cpu:
        pytest.skip(f"the default device is not PoCL's CPU device: {renderer.device}")
    profile = renderer.device.profile
    options = device_options(renderer.device)
    assert f"-DCLR_PREFETCH_AHEAD={fitted.PREFETCH_AHEAD}" in options
    assert "-DCLR_PRIVATE_PER_ITEM=1" in options
    assert f"-DCLR_ESTIMATES={ {'avx512': 2, 'avx2': 1, 'avx': 1}.get(profile.isa, 0) }" in options
    scene = small_default_scene()
    settings = fitted.fitted_settings(profile)
    with_prefetches = Renderer(settings=settings).render(scene).rgb
    monkeypatch.setattr(fitted, "PREFETCH_AHEAD", 0)
    assert np.array_equal(Renderer(settings=settings).render(scene).rgb, with_prefetches)
    monkeypatch.setattr(Device, "is_pocl_cpu", property(lambda self: False))
    plain = Device()
    assert device_options(plain) == (f"-DCLR_VECTOR_WIDTH={settings.shade_lanes}",)
    assert np.abs(Renderer(device=plain, settings=settings).render(scene).rgb - with_prefetches).max() <= 2e-5


def test06_fitted_builds_are_silent_and_logs_kept(renderer):
    """At the device-fitted settings no stage's compiler says anything (no ABI warnings: no
    vector wider than the hardware's crosses a call); the logs are kept per source file, a
    warning in a common/*.h header under each stage that includes it (test07)."""
    settings = fitted.fitted_settings(renderer.device.profile)
    # The ray-tracing stages build on the first scene that traces: built here by hand.
    Renderer(settings=settings).pipeline.tracing_stages()
    # The stages only some settings run (the mip chains, multisampling), at the fitted knobs too.
    Renderer(settings=dataclasses.replace(settings, cube_filter="trilinear", samples=4))
    for stage, name in STAGE_FILES.items():
        key = str(kernels_dir() / name)
        assert key in build_logs, stage
        assert "warning" not in build_logs[key], (stage, build_logs[key][:400])


def test07_a_header_warning_is_in_the_log_of_every_stage_that_includes_it():
    """The compiler names a header's warning by the header's path alone (PoCL 3.0:
    `warning: .../common/srgb.h:92:2: ...`, and once per program): it counts for each stage
    whose file includes the header, directly or through another header, and for no other."""
    folder = kernels_dir()
    paths = [folder / name for name in STAGE_FILES.values()]
    log = f'warning: {folder / "common" / "fixed.h"}:10:2: "probe"\n1 warning generated.'
    logs = stage_logs(log, paths)
    including = {p.name for p in paths if "fixed.h" in {f.name for f in included_files(p)}}
    assert {"setup.cl", "raster.cl"} <= including  # through common/setup.h, common/raster.h
    assert {Path(k).name for k, v in logs.items() if v == log} == including
    assert not any(logs[str(folder / name)] for name in ("output.cl", "vertex.cl"))
    own = stage_logs(f"warning: {folder / 'bin.cl'}:3:1: probe", paths)
    assert [Path(k).name for k, v in own.items() if v] == ["bin.cl"]
    nameless = stage_logs("warning: probe without a location", paths)
    assert all(nameless.values())
    assert not any(stage_logs("", paths).values())


# Each CPU class's fitted profile (tests/host/test_fitted.py) and an -march of that class for
# clang's own x86-64 backend: PoCL compiles only for the CPU it runs on, clang for any.
AVX = cpu(8, ("sse2", "sse4_1", "avx"))
CPU_CLASSES = {
    "avx512": (AVX512, "skylake-avx512"),
    "avx2": (AVX2, "haswell"),
    "avx": (AVX, "sandybridge"),
    "sse": (SSE, "x86-64-v2"),
}


def abi_warnings(march: str, options, path: Path) -> list:
    """clang's -Wpsabi lines for `path` compiled for x86-64 `march` with `options`: a vector
    wider than the target's registers passed to or returned from a call."""
    command = [
        CLANG,
        "-x",
        "cl",
        "-target",
        "x86_64-unknown-linux-gnu",
        f"-march={march}",
        "-Xclang",
        "-finclude-default-header",
        f"-I{kernels_dir()}",
        *options,
        "-O0",
        "-emit-llvm",
        "-S",
        "-o",
        "/dev/null",
        str(path),
    ]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[:2000]
    return [line for line in done.stderr.splitlines() if "-Wpsabi" in line]


@needs_clang
@pytest.mark.parametrize("cpu_class", sorted(CPU_CLASSES))
def test08_every_kernel_at_each_cpu_class_fitted_knobs_keeps_the_abi(cpu_class):
    """Issue 15's 'nothing wider than the native vector crosses a function call', for the CPU
    classes this machine is not: every kernel file (the streaming form's too) compiled for
    that class at the knobs and target macros fitted to it has no ABI warning."""
    profile, march = CPU_CLASSES[cpu_class]
    options = build_options(fitted.fitted_settings(profile)) + fitted.target_options(profile)
    found = {p.name: abi_warnings(march, options, p) for p in sorted(kernels_dir().glob("*.cl"))}
    assert not any(found.values()), {name: lines[:2] for name, lines in found.items() if lines}


@needs_clang
def test09_the_abi_check_finds_a_vector_wider_than_the_class():
    """test08's compile does report the warning: shade's 16 lanes on an AVX2 target (a knob
    a user may choose, not the fitted one) pass float16 vectors to the texture sampler."""
    options = build_options(dataclasses.replace(fitted.fitted_settings(AVX2), shade_lanes=16))
    assert abi_warnings("haswell", options, kernels_dir() / "shade.cl")
