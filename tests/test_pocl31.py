"""A second PoCL beside pip's: Debian's PoCL 3.1 (`pocl-opencl-icd`, installed by
.ci/install-system) renders the same images as the PoCL 3.0 that `pyopencl[pocl]` brings.

pyopencl's bundled ICD loader reads /etc/OpenCL/vendors as well as its own ICD, so both
platforms appear, both named "Portable Computing Language"; each is picked explicitly by
its full 'platform version | device name' label. Skips when fewer than two PoCL CPU
platforms are visible.

Tolerance: the rasterizer is exact integer arithmetic, so triangle ids must be identical;
colours may differ by libm rounding between PoCL/LLVM versions, at most 1e-4 per channel
(measured: bit-identical).
"""

import dataclasses

import numpy as np
import pyopencl as cl
import pytest

from clreflect import Renderer
from clreflect.host.device import Device
from clreflect.scenes.mirror import mirror_sphere
from clreflect.scenes import load_default_scene


def pocl_cpu_labels() -> list:
    """The distinct 'platform version | device name' labels of the first CPU device of each
    PoCL platform (a loader pointed at pyopencl's ICD folder lists that ICD twice)."""
    labels = []
    try:
        platforms = cl.get_platforms()
    except cl.Error:  # no platform at all: the other tests report that
        return labels
    for platform in platforms:
        if "portable computing language" not in platform.name.lower():
            continue
        cpus = platform.get_devices(device_type=cl.device_type.CPU)
        label = f"{platform.name} {platform.version} | {cpus[0].name}" if cpus else None
        if label and label not in labels:
            labels.append(label)
    return labels


LABELS = pocl_cpu_labels()
pytestmark = pytest.mark.skipif(len(LABELS) < 2, reason="only one PoCL platform visible (CI installs Debian's "
                                                        "pocl-opencl-icd beside pip's PoCL: .ci/install-system)")


def small(scene, width=120, height=90):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))


def test01_each_pocl_is_selectable_by_its_label():
    for label in LABELS:
        device = Device(label)
        assert f"{device.device.platform.name} {device.device.platform.version} | {device.device.name}" == label


@pytest.mark.parametrize("make", [lambda: small(load_default_scene()),
                                  lambda: mirror_sphere(cube_size=32, method="depth", width=96, height=72)],
                         ids=["default", "mirror_sphere_depth"])
def test02_both_pocls_render_the_same_image(make):
    scene = make()
    images = [Renderer(Device(label)).render(scene) for label in LABELS]
    first = images[0]
    for label, image in zip(LABELS[1:], images[1:]):
        assert np.array_equal(image.tri_id, first.tri_id), label
        assert np.abs(image.rgb - first.rgb).max() <= 1e-4, label
        assert image.stats == first.stats, label
