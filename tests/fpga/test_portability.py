"""The kernels keep to the FPGA-portable OpenCL C subset (docs/design.md).

Two independent checks per kernel file:
  * clreflect.fpga.lint, for the rules a compiler does not check;
  * a strict clang syntax check (OpenCL C 1.2, SPIR target, -Wall -Werror) in two modes:
    "default" (clang's SPIR extensions, fp64 included) and "fpga" (every extension off
    except the 32-bit atomics, as on an FPGA board: no fp64, no 64-bit atomics, no fp16;
    64-bit integers stay, OpenCL C 1.2 full profile has them).
Broken fixtures in tests/data/broken_kernels/ prove that each check can fail, and that it
names file:line. The clang tests skip when clang is missing (CI installs it:
.ci/install-system); CLREFLECT_CLANG names another clang binary.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from clreflect.fpga import lint as kernel_lint
from clreflect.fpga.lint import Finding, lint_source

ROOT = Path(__file__).resolve().parents[2]
KERNELS = ROOT / "clreflect" / "kernels"
BROKEN = Path(__file__).resolve().parents[1] / "data" / "broken_kernels"

KERNEL_FILES = sorted(KERNELS.glob("*.cl"))
HEADER_FILES = sorted((KERNELS / "common").glob("*.h"))
BROKEN_FILES = sorted(BROKEN.glob("*.cl"))

CLANG = os.environ.get("CLREFLECT_CLANG") or shutil.which("clang")
needs_clang = pytest.mark.skipif(CLANG is None, reason="clang not installed (CI installs it with .ci/install-system)")

CLANG_BASE = [
    "-x",
    "cl",
    "-cl-std=CL1.2",
    "-target",
    "spir",
    "-Xclang",
    "-finclude-default-header",
    "-Wall",
    "-Werror",
    "-fsyntax-only",
]
FPGA_EXTENSIONS = [
    "cl_khr_global_int32_base_atomics",
    "cl_khr_global_int32_extended_atomics",
    "cl_khr_local_int32_base_atomics",
    "cl_khr_local_int32_extended_atomics",
]
CLANG_MODES = {
    "default": [],
    "fpga": ["-Xclang", "-cl-ext=-all," + ",".join("+" + e for e in FPGA_EXTENSIONS)],
}


def _macro_variants(stream: bool = False) -> dict:
    """-D sets to compile with: the files' own defaults, the product's default settings, the
    other side of every compile-time switch (from the one place that makes options), and
    what PoCL's CPU device adds (`device_options`). For the streaming form (`stream`), whose
    settings keep the lanes within a tile, the alternative tile comes with 8 lanes, and the
    replicated stages at their most units."""
    from clreflect.host.fitted import PREFETCH_AHEAD
    from clreflect.host.program import build_options
    from clreflect.scene.model import SceneError
    from clreflect.settings import RenderSettings

    def options(settings):
        return [o for o in build_options(settings) if o != "-cl-std=CL1.2"]

    alt = RenderSettings(shade_lanes=8) if stream else RenderSettings()
    # one at a time: skip what settings no longer accept
    for field, value in {**ALT_SETTINGS, **(STREAM_ALT_SETTINGS if stream else {})}.items():
        try:
            alt = dataclasses.replace(alt, **{field: value})
        except (SceneError, TypeError):
            pass
    return {
        "file-defaults": [],
        "settings": options(RenderSettings()),
        "alt-settings": options(alt),
        "trilinear": options(RenderSettings(cube_filter="trilinear", texture_filter="trilinear")),
        "msaa-4": options(RenderSettings(samples=4)),
        "msaa-8-trilinear": options(
            RenderSettings(samples=8, cube_filter="trilinear", texture_filter="anisotropic", shade_lanes=8)
        ),
        "pocl-cpu-device": options(RenderSettings()) + [f"-DCLR_PREFETCH_AHEAD={PREFETCH_AHEAD}"],
        "avx2-widths": options(RenderSettings(shade_lanes=8, setup_lanes=8, wg_setup=8, vertex_lanes=8, wg_vertex=8))
        + ["-DCLR_VECTOR_WIDTH=8"],
        "sse-widths": options(
            RenderSettings(shade_lanes=4, setup_lanes=4, wg_setup=16, vertex_lanes=4, wg_vertex=16, tile_log2=3)
        )
        + ["-DCLR_VECTOR_WIDTH=4"],
    }


# the other side of every compile-time switch, and extreme sizes
ALT_SETTINGS = dict(
    tile_log2=3,
    bin_tiles_log2=0,
    subpixel_bits=2,
    wg_raster=1,
    wg_shade=64,
    setup_lanes=16,
    vertex_lanes=16,
    march_steps=1,
    march_refine=0,
    cube_filter="nearest",
    fast_math=True,
)


# The streaming form's units at their most, shallow FIFOs.
STREAM_ALT_SETTINGS = dict(
    stream_setup_units=4, stream_raster_units=4, stream_shade_units=4, stream_depth_tris=1, stream_depth_rows=1
)


def run_clang(path: Path, mode: str, extra=()) -> subprocess.CompletedProcess:
    cmd = [CLANG, *CLANG_BASE, *CLANG_MODES[mode], *extra, "-I", str(KERNELS), str(path)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


def markers(path: Path) -> dict:
    """{'LINT': {line: {rules}}, 'CLANG': {line: {modes}}} from the fixture's marker comments."""
    found = {"LINT": {}, "CLANG": {}}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        m = re.search(r"LINT:\s*([\w-]+)", line)
        if m:
            found["LINT"].setdefault(number, set()).add(m.group(1))
        m = re.search(r"CLANG:\s*((?:default|fpga)(?:\s+(?:default|fpga))*)", line)
        if m:
            found["CLANG"].setdefault(number, set()).update(m.group(1).split())
    return found


# --------------------------------------------------------------------------- our kernels


@pytest.mark.parametrize("path", KERNEL_FILES + HEADER_FILES, ids=lambda p: p.relative_to(KERNELS).as_posix())
def test_kernel_file_passes_lint(path):
    findings = kernel_lint.lint_file(path)
    assert not findings, "kernel lint findings:\n" + "\n".join(map(str, findings))


def test_lint_covers_every_kernel_file():
    assert set(kernel_lint.kernel_files()) == set(KERNEL_FILES + HEADER_FILES)
    assert len(KERNEL_FILES) >= 6


@needs_clang
@pytest.mark.parametrize("mode", sorted(CLANG_MODES))
@pytest.mark.parametrize("path", KERNEL_FILES, ids=lambda p: p.name)
def test_kernel_file_compiles_strictly(path, mode):
    for variant, options in _macro_variants(path.name == "stream.cl").items():
        result = run_clang(path, mode, options)
        assert result.returncode == 0, (
            f"clang ({mode} mode, {variant} macros {' '.join(options)}) rejects {path.name}:\n{result.stderr}"
        )


# --------------------------------------------------------------------------- the checks can fail


def test_fixtures_exist():
    names = {p.name for p in BROKEN_FILES}
    assert {"double.cl", "float3_global.cl", "no_restrict.cl", "image.cl", "syntax_error.cl"} <= names
    for path in BROKEN_FILES:
        m = markers(path)
        assert m["LINT"] or m["CLANG"], f"{path.name} has no LINT:/CLANG: marker"


@pytest.mark.parametrize("path", BROKEN_FILES, ids=lambda p: p.name)
def test_broken_fixture_fails_lint_at_marked_lines(path):
    expected = markers(path)["LINT"]  # none for clang-only fixtures: the lint must still run
    findings = kernel_lint.lint_file(path)
    for line, rules in expected.items():
        for rule in rules:
            assert any(f.line == line and f.rule == rule for f in findings), (
                f"expected {path.name}:{line}: {rule}, got:\n" + "\n".join(map(str, findings))
            )
    for f in findings:
        assert str(f).startswith(f"{path}:{f.line}: {f.rule}: ")


@needs_clang
@pytest.mark.parametrize("mode", sorted(CLANG_MODES))
@pytest.mark.parametrize("path", BROKEN_FILES, ids=lambda p: p.name)
def test_broken_fixture_clang(path, mode):
    """Marked lines must make clang fail (naming file:line) in the marked modes; the other
    fixtures must compile, which shows that the lint is what catches them."""
    expected = {line for line, modes in markers(path)["CLANG"].items() if mode in modes}
    result = run_clang(path, mode)
    if not expected:
        assert result.returncode == 0, f"{path.name} unexpectedly fails clang in {mode} mode:\n{result.stderr}"
        return
    assert result.returncode != 0, f"clang in {mode} mode accepted {path.name}"
    error_lines = {int(n) for n in re.findall(rf"{re.escape(path.name)}:(\d+):\d+: error:", result.stderr)}
    assert expected <= error_lines, f"expected errors at lines {sorted(expected)}:\n{result.stderr}"


@needs_clang
def test_fpga_mode_keeps_64_bit_integers_and_32_bit_atomics_only(tmp_path):
    source = (
        "__kernel void k(__global long *restrict out, __global int *restrict c)\n"
        "{ long x = (long)c[0] << 40; out[0] = x; atomic_add(c, 1); }\n"
    )
    atomics64 = (
        "#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable\n"
        "__kernel void k(__global long *restrict out) { atom_add(out, 1L); }\n"
    )
    results = {}
    for name, text in (("long", source), ("atomics64", atomics64)):
        path = tmp_path / f"{name}.cl"
        path.write_text(text)
        results[name] = {mode: run_clang(path, mode).returncode for mode in CLANG_MODES}
    assert results["long"] == {"default": 0, "fpga": 0}
    assert results["atomics64"]["fpga"] != 0


# --------------------------------------------------------------------------- lint rules

SNIPPETS = {
    "double-literal": "__kernel __attribute__((reqd_work_group_size(1,1,1))) void k(__global float *restrict o)"
    " { o[0] = o[1] * 0.5; }",
    "fma": "__kernel __attribute__((reqd_work_group_size(1,1,1))) void k(__global float *restrict o)"
    " { o[0] = fma(o[1], 2.0f, 1.0f) + mad(o[1], 1.0f, 0.0f); }",
    "recursion": "static int f(int n) { return n ? f(n - 1) : 0; }",
    "function-pointer": "static void g(void) { void (*fp)(int) = 0; }",
    "goto": "static void g(void) { goto out; out: ; }",
    "printf": 'static void g(void) { printf("x"); }',
    "work-group-size": "__kernel void k(__global float *restrict o) { o[0] = 1.0f; }",
    "unbounded-loop": "static void g(int n) { while (n) n--; for (;;) { break; } }",
    "size_t-arg": "__kernel __attribute__((reqd_work_group_size(1,1,1))) void k(__global float *restrict o,"
    " size_t n) { o[0] = (float)n; }",
    "struct-arg": "typedef struct { float a; } P;\n__kernel __attribute__((reqd_work_group_size(1,1,1)))"
    " void k(__global float *restrict o, P p) { o[0] = p.a; }",
    "const-input": "__kernel __attribute__((reqd_work_group_size(1,1,1))) void k(__global float *restrict i,"
    " __global float *restrict o) { o[0] = i[0]; }",
    "vec3": "static float g(float4 a) { int3 b = (int3)(0); return a.x; }",
    "builtin": "static void g(__global float *restrict o) { __builtin_prefetch(o, 1); }",
}


def test_builtins_are_allowed_in_the_target_header_only():
    """The same builtin is no finding in common/target.h, the one header of target-only code."""
    assert "builtin" not in {f.rule for f in lint_source(SNIPPETS["builtin"], "kernels/common/target.h")}


@pytest.mark.parametrize("rule", sorted(SNIPPETS))
def test_lint_rule_fires(rule):
    findings = lint_source(SNIPPETS[rule], "snippet.cl")
    assert rule in {f.rule for f in findings}, findings


def test_lint_ignores_comments_strings_and_debug_printf_and_keeps_lines():
    text = (
        "/* double float3 goto while\n"
        "   image2d_t */ // fma( printf(\n"
        '#define MSG "double float3"\n'
        "#ifdef CLR_DEBUG\n"
        'static void dbg(int x) { printf("%d", x); }\n'
        "#endif\n"
        "static float h(float a) { return a * 0.5f + 1e-3f; }\n"
        "static int u(int a) { return a + 0x1F; }\n"
        "static void bad(void) { double d; }\n"
    )
    findings = lint_source(text, "x.cl")
    assert [(f.line, f.rule) for f in findings] == [(9, "double")]


def test_double_literal_in_a_macro_body():
    text = "#define HALF 0.5\n#if 1\n#endif\nstatic float f(float a) { return a * HALF; }\n"
    assert [(f.line, f.rule) for f in lint_source(text, "m.cl")] == [(1, "double-literal")]


def test_recursion_through_another_function():
    text = "static int a(int n);\nstatic int b(int n) { return a(n); }\nstatic int a(int n) { return b(n); }\n"
    assert {(f.line, f.rule) for f in lint_source(text, "r.cl")} == {(2, "recursion"), (3, "recursion")}


def test_cli_reports_file_line_and_exit_status(tmp_path):
    bad = BROKEN / "no_restrict.cl"
    cli = [sys.executable, "-m", "clreflect.fpga.lint"]
    result = subprocess.run(cli + [str(bad)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert f"{bad}:4: restrict: " in result.stdout
    clean = subprocess.run(cli, capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert clean.returncode == 0, clean.stdout + clean.stderr
    assert Finding("a.cl", 3, "goto", "m").__str__() == "a.cl:3: goto: m"
