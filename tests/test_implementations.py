"""Every OpenCL implementation present renders the same images as pip's PoCL 3.0 (the
default device): Debian's PoCL 3.1 (`pocl-opencl-icd`, installed by .ci/install-system),
Intel's CPU runtime and Intel's FPGA emulator (`clreflect[intel]` + `clreflect setup-icd`,
which .ci/run does). Oclgrind has its own test (tests/test_oclgrind.py). Each implementation
absent here skips with the reason and the way to install it.

Scenes: `default` and `standard` at a small size, and the three mirror scenes (the box
proxy, and the depth march on the sphere), so that every kernel and reflection path runs.

Tolerance: the rasterizer is exact integer arithmetic, so triangle ids and the frame's
counts must be identical; colours may differ by libm rounding between compilers, at most
1e-4 per linear channel (measured 2026-12-17 on an AMD EPYC (AVX2): all bit-identical).
On an AVX-512 CPU they are not the same code: PoCL (clang for the host) takes shade's
AVX-512 reciprocal and reciprocal-square-root estimates (common/lanes.h), while Intel's
runtimes define no x86 ISA macro and take the portable paths. Emulating those estimates
here (14-bit truncated first guesses, the same Newton step) moved colours by at most
2.5e-5 and left ids and counts unchanged, within the tolerance.
"""

import dataclasses

import numpy as np
import pyopencl as cl
import pytest

from clreflect import Renderer
from clreflect.bench.scenes import load_bench_scene
from clreflect.host.device import Device, _bundled_pocl_version
from clreflect.scenes import mirror
from tests.host.test_stream import EMULATOR_DEVICE

TOLERANCE = 1e-4

IMPLEMENTATIONS = {
    "pocl-system": "a PoCL other than pip's (Debian's pocl-opencl-icd: .ci/install-system)",
    "intel-cpu": "Intel's CPU runtime (pip install 'clreflect[intel]' && clreflect setup-icd)",
    "intel-fpga-emulator": "Intel's FPGA emulator (pip install 'clreflect[intel]' && clreflect setup-icd)",
}


def kind_of(platform) -> str | None:
    """Which of IMPLEMENTATIONS `platform` is; None for pip's PoCL and anything else."""
    name, version = platform.name.lower(), platform.version
    if "portable computing language" in name:
        bundled = _bundled_pocl_version()
        return None if bundled and f"PoCL {bundled}" in version else "pocl-system"
    if "fpga emulation" in name:
        return "intel-fpga-emulator"
    if name == "intel(r) opencl":
        return "intel-cpu"
    return None


def present_labels() -> dict:
    """Implementation -> the 'platform version | device name' label of its first device."""
    labels = {}
    try:
        platforms = cl.get_platforms()
    except cl.Error:  # no platform at all: the other tests report that
        return labels
    for platform in platforms:
        kind, devices = kind_of(platform), platform.get_devices()
        if kind and devices and kind not in labels:
            labels[kind] = f"{platform.name} {platform.version} | {devices[0].name}"
    return labels


def small(scene, width=128, height=96):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))


SCENES = {
    "default": lambda: small(load_bench_scene("default")[2]),
    "standard": lambda: small(load_bench_scene("standard")[2]),
    "mirror_sphere_depth": lambda: mirror.mirror_sphere(cube_size=32, method="depth", width=128, height=96),
    "flat_mirror": lambda: mirror.flat_mirror(cube_size=32, width=128, height=96),
    "mirror_cube": lambda: mirror.mirror_cube(cube_size=32, width=128, height=96),
}

LABELS = present_labels()


@pytest.fixture(scope="module")
def reference_images():
    renderer = Renderer(Device())
    return {name: renderer.render(make()) for name, make in SCENES.items()}


@pytest.fixture(scope="module", params=list(IMPLEMENTATIONS))
def implementation(request):
    kind = request.param
    if kind not in LABELS:
        pytest.skip(f"{kind} not present: {IMPLEMENTATIONS[kind]}")
    # The emulator's device of tests/host/test_stream.py: its fitted program is built once for both files.
    device = EMULATOR_DEVICE if kind == "intel-fpga-emulator" else Device(LABELS[kind])
    return kind, Renderer(device)


def test_each_implementation_is_selectable_by_its_label():
    for label in LABELS.values():
        device = Device(label)
        assert f"{device.device.platform.name} {device.device.platform.version} | {device.device.name}" == label


@pytest.mark.parametrize("scene", list(SCENES))
def test_renders_the_same_image_as_pip_pocl(implementation, reference_images, scene):
    kind, renderer = implementation
    image, reference = renderer.render(SCENES[scene]()), reference_images[scene]
    assert np.array_equal(image.tri_id, reference.tri_id), kind
    assert np.abs(image.rgb - reference.rgb).max() <= TOLERANCE, kind
    assert image.stats == reference.stats, kind
