"""Device-fitted defaults: the knobs follow from what a device reports, by the documented rules."""

import dataclasses

import numpy as np
import pytest

from clreflect import DeviceError, Renderer, RenderSettings
from clreflect.host import fitted
from clreflect.host.device import Device
from clreflect.host.fitted import (
    DeviceProfile,
    fitted_knobs,
    fitted_settings,
    isa_of,
    narrowed_profile,
    target_options,
)
from clreflect.host.program import device_options
from clreflect.scene.model import SceneError
from clreflect.scenes import load_default_scene


def cpu(width, flags, l1d=32 * 1024, pocl=True):
    return DeviceProfile(
        name="cpu",
        platform="PoCL",
        is_cpu=True,
        is_pocl_cpu=pocl,
        native_float_width=width,
        preferred_float_width=width,
        native_int_width=width,
        compute_units=2,
        local_mem_bytes=1 << 19,
        global_cache_bytes=1 << 23,
        max_work_group_size=4096,
        isa=isa_of(flags, width) if pocl else "",
        cpu_flags=flags,
        l1d_bytes=l1d,
    )


AVX512 = cpu(16, ("sse2", "sse4_1", "avx", "avx2", "fma", "avx512f", "avx512vl"), l1d=48 * 1024)
AVX2 = cpu(8, ("sse2", "sse4_1", "avx", "avx2", "fma"))
SSE = cpu(4, ("sse2", "sse4_1"))


def test01_lanes_and_estimates_follow_the_vector_width_and_isa():
    assert [fitted_knobs(p)["shade_lanes"] for p in (AVX512, AVX2, SSE)] == [16, 8, 4]
    # Setup's lanes too, in groups that still cover 64 triangles.
    assert [fitted_knobs(p)["setup_lanes"] for p in (AVX512, AVX2, SSE)] == [16, 8, 4]
    assert [fitted_knobs(p)["wg_setup"] for p in (AVX512, AVX2, SSE)] == [4, 8, 16]
    # And the vertex stage's, in groups that still cover 64 vertices.
    assert [fitted_knobs(p)["vertex_lanes"] for p in (AVX512, AVX2, SSE)] == [16, 8, 4]
    assert [fitted_knobs(p)["wg_vertex"] for p in (AVX512, AVX2, SSE)] == [4, 8, 16]
    assert [p.isa for p in (AVX512, AVX2, SSE)] == ["avx512", "avx2", "sse"]
    assert "-DCLR_ESTIMATES=2" in target_options(AVX512)
    assert "-DCLR_ESTIMATES=1" in target_options(AVX2)
    assert "-DCLR_ESTIMATES=0" in target_options(SSE)
    assert [o for o in target_options(AVX2) if "VECTOR_WIDTH" in o] == ["-DCLR_VECTOR_WIDTH=8"]


def test02_shade_groups_fit_half_the_l1_data_cache():
    # 16 lanes x 512 B per work-item: two fit half of a 48 KiB L1 (the AVX-512 Xeon's tuned value).
    assert fitted_knobs(AVX512)["wg_shade"] == 2
    assert fitted_knobs(AVX2)["wg_shade"] == 4
    assert fitted_knobs(dataclasses.replace(AVX2, l1d_bytes=8 * 1024))["wg_shade"] == 1


def test03_isa_without_flags_comes_from_the_width():
    assert [isa_of((), w) for w in (16, 8, 4, 1)] == ["avx512", "avx2", "sse", "sse"]


def test04_other_devices_get_no_cpu_instructions_and_warp_sized_groups():
    gpu = dataclasses.replace(
        AVX2,
        name="gpu",
        is_cpu=False,
        is_pocl_cpu=False,
        native_float_width=1,
        native_int_width=1,
        max_work_group_size=1024,
        isa="",
        cpu_flags=(),
        l1d_bytes=0,
    )
    assert target_options(gpu) == ("-DCLR_VECTOR_WIDTH=4",)
    knobs = fitted_knobs(gpu)
    assert knobs["shade_lanes"] == 4 and knobs["wg_shade"] == 64 and knobs["tile_log2"] == 3
    assert knobs["setup_lanes"] == 1 and knobs["wg_setup"] == 64
    assert knobs["vertex_lanes"] == 1 and knobs["wg_vertex"] == 64


def test05_fitted_settings_are_valid_and_keep_the_rest():
    for profile in (AVX512, AVX2, SSE):
        s = fitted_settings(profile, RenderSettings(march_steps=7))
        assert s.march_steps == 7 and s.shade_lanes == fitted_knobs(profile)["shade_lanes"]


def test06_this_device_renders_with_its_fitted_settings(renderer):
    """A Renderer without settings (and no tuned store) uses the fitted knobs of its device."""
    profile = renderer.device.profile
    assert fitted_knobs(profile)["shade_lanes"] in (4, 8, 16)
    if profile.is_pocl_cpu:
        assert profile.isa in ("avx512", "avx2", "avx", "sse")
    text = fitted.format_profile(profile)
    assert "fitted: shade_lanes=" in text


def test07_renderer_defaults_to_the_fitted_knobs(monkeypatch, tmp_path):
    monkeypatch.setenv("CLREFLECT_TUNE_CACHE", str(tmp_path / "none.json"))
    r = Renderer()
    assert r.pipeline.settings == fitted_settings(r.device.profile)


def test08_pocl_gets_two_threads_per_core_unless_told_otherwise():
    """host/device.py sets PoCL's thread count (two per core: a descheduled thread does not
    hold up a launch's end) before PoCL first runs, and keeps a count the user set; PoCL's CPU
    device reports the count it was given as its compute units."""
    import os
    import subprocess
    import sys

    from clreflect.distributed import POCL_THREAD_VARS, available_cores

    probe = (
        "import os; from clreflect.host.device import Device; d = Device(); "
        "print(os.environ['POCL_MAX_PTHREAD_COUNT'], d.profile.compute_units if d.is_pocl_cpu else -1)"
    )
    base = {k: v for k, v in os.environ.items() if k not in POCL_THREAD_VARS}
    for extra, want in (({}, 2 * available_cores()), ({"POCL_MAX_PTHREAD_COUNT": "3"}, 3)):
        out = subprocess.run([sys.executable, "-c", probe], env={**base, **extra}, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        threads, units = map(int, out.stdout.split()[-2:])
        assert threads == want
        assert units in (want, -1)


def test09_a_stand_in_profile_is_fitted_as_the_narrower_class():
    """CLREFLECT_CPU_CLASS narrows the profile the rules read: an AVX2 CPU as an SSE stand-in
    gets the SSE CPU's knobs and target macros, and says it is a stand-in."""
    as_sse = narrowed_profile(AVX2, "sse")
    assert fitted_knobs(as_sse) == fitted_knobs(SSE)
    assert fitted_knobs(as_sse)["shade_lanes"] == fitted_knobs(as_sse)["setup_lanes"] == 4
    assert fitted_knobs(as_sse)["tile_log2"] == 3 and fitted_knobs(AVX2)["tile_log2"] == 4
    assert target_options(as_sse) == target_options(SSE)
    assert (as_sse.native_float_width, as_sse.preferred_float_width, as_sse.native_int_width) == (4, 4, 4)
    assert as_sse.isa == "sse" and as_sse.cpu_flags == ("sse2", "sse4_1")
    assert as_sse.cpu_class == "sse stand-in on avx2" and as_sse.describe()["cpu_class"] == "sse stand-in on avx2"
    assert "ISA sse stand-in on avx2" in fitted.format_profile(as_sse)
    assert AVX2.cpu_class == "avx2" and AVX2.describe()["stand_in_on"] == ""
    # AVX-512 as AVX2: 8 lanes, the AVX estimates; the CPU's own cache still sizes wg_shade.
    as_avx2 = narrowed_profile(AVX512, "avx2")
    assert fitted_knobs(as_avx2) == fitted_knobs(dataclasses.replace(AVX2, l1d_bytes=48 * 1024))
    assert "-DCLR_ESTIMATES=1" in target_options(as_avx2)
    # The CPU's own class is its profile, not a stand-in.
    assert narrowed_profile(AVX2, "avx2") is AVX2


@pytest.mark.parametrize(
    "profile, cpu_class, error, message",
    [
        (AVX2, "avx512", SceneError, r"'avx512': wider than this CPU, which has avx2 \(sse2 .*\).* sse, avx, avx2$"),
        (SSE, "avx", SceneError, r"'avx': wider than this CPU, which has sse"),
        (AVX2, "neon", SceneError, r"'neon': not a CPU class; one of sse, avx, avx2, avx512"),
        (cpu(8, (), pocl=False), "sse", DeviceError, r"'sse': .*PoCL's CPU device only, not 'cpu'"),
    ],
)
def test10_an_unknown_or_wider_class_is_refused(profile, cpu_class, error, message):
    with pytest.raises(error, match=r"CLREFLECT_CPU_CLASS=" + message):
        narrowed_profile(profile, cpu_class)


def test11_the_device_takes_the_class_from_the_environment_and_checks_it_at_once(renderer, monkeypatch):
    profile = renderer.device.profile
    if not profile.is_pocl_cpu or profile.isa == "avx512":
        pytest.skip(f"needs PoCL's CPU device below AVX-512, got {profile.isa or 'not a PoCL CPU'}")
    monkeypatch.setenv(fitted.CPU_CLASS_ENV, "avx512")
    with pytest.raises(SceneError, match=f"'avx512': wider than this CPU, which has {profile.isa}"):
        Device()
    monkeypatch.setenv(fitted.CPU_CLASS_ENV, profile.isa)
    assert Device().profile == profile and Device().stand_in == ""


@pytest.fixture(scope="module")
def small_scene():
    s = load_default_scene()
    return dataclasses.replace(s, camera=dataclasses.replace(s.camera, width=100, height=76))


def test12_the_stand_in_renders_the_native_image(renderer, stand_in, small_scene):
    """An SSE stand-in renders with the SSE knobs and macros (4 lanes, no estimate
    instructions) the image of the CPU's own fitted settings: the same triangle per pixel, the
    colours within 2e-5 (the native build's estimates round differently, tests/host/test_program.py
    test05; the knobs alone leave the image bit-identical, tests/host/test_settings.py)."""
    standing = Renderer(stand_in)
    assert standing.settings == fitted_settings(stand_in.profile) and standing.settings.shade_lanes == 4
    assert {"-DCLR_VECTOR_WIDTH=4", "-DCLR_ESTIMATES=0"} <= set(device_options(stand_in))
    assert stand_in.stand_in == f"sse stand-in on {renderer.device.profile.isa}" and "stand-in" in repr(stand_in)
    image, native = standing.render(small_scene), renderer.render(small_scene)
    assert np.array_equal(image.tri_id, native.tri_id)
    assert np.abs(image.rgb - native.rgb).max() <= 2e-5
