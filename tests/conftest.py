"""Shared fixtures: one Renderer per test session (programs build once), small meshes, and
the hypothesis profiles of the property tests that take the profile's example count:
"ci" (the default: few examples, derandomized, so CI stays short and repeatable) and "fuzz"
(CLREFLECT_HYPOTHESIS_PROFILE=fuzz; CLREFLECT_FUZZ_EXAMPLES examples per test, default 3400,
random seeds: the long local run)."""

import dataclasses
import os

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, settings

from clreflect import Renderer, RenderSettings
from clreflect.scene.model import Mesh

_QUIET = dict(
    deadline=None, database=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
settings.register_profile("ci", max_examples=20, derandomize=True, **_QUIET)
settings.register_profile("fuzz", max_examples=int(os.environ.get("CLREFLECT_FUZZ_EXAMPLES", "3400")), **_QUIET)
settings.load_profile(os.environ.get("CLREFLECT_HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session", autouse=True)
def isolated_tune_store(tmp_path_factory):
    """Tests never read or write the user's tuned settings (`clreflect tune`'s store)."""
    patch = pytest.MonkeyPatch()
    patch.setenv("CLREFLECT_TUNE_CACHE", str(tmp_path_factory.mktemp("tune") / "tuned.json"))
    yield
    patch.undo()


@pytest.fixture(scope="session")
def renderer():
    """The default device (CLREFLECT_DEVICE, else PoCL CPU) with default settings."""
    return Renderer()


@pytest.fixture(scope="session")
def renderer_of(renderer):
    """`renderer_of(settings)`: a Renderer on the session renderer's device with `settings`, one
    per distinct settings for the whole session. A cold build of the whole program costs
    seconds (docs/testing.md), so files that render with the same settings share one build
    (on the device's program cache, keyed by the options)."""
    made = {renderer.settings: renderer}

    def make(settings):
        if settings not in made:
            made[settings] = Renderer(renderer.device, settings)
        return made[settings]

    return make


@pytest.fixture(scope="session")
def stand_in(renderer):
    """The session device opened as an SSE-class stand-in (`Device(cpu_class="sse")`,
    host/fitted.py `narrowed_profile`): one Device for the session, so that the files that
    render on it share its build. Skipped where the default device is not PoCL's CPU device or
    its CPU is SSE-class already."""
    from clreflect.host.device import Device

    profile = renderer.device.profile
    if not profile.is_pocl_cpu or profile.isa == "sse":
        pytest.skip(f"no narrower class to stand in for on {renderer.device} ({profile.isa or 'not a PoCL CPU'})")
    return Device(cpu_class="sse")


@pytest.fixture(scope="session")
def renderer_with(renderer, renderer_of):
    """`renderer_with(**changes)`: `renderer_of` the session renderer's fitted settings but
    `changes`, for tests that need another filter or sample count."""
    return lambda **changes: renderer_of(dataclasses.replace(renderer.settings, **changes))


# Knobs that leave the image bit-identical, changed from RenderSettings() (scalar setup and
# vertex paths), each variant one build for the session through `renderer_of`: the image
# against the defaults' (tests/host/test_settings.py), the lane paths' buffers against the
# scalar path's (tests/kernels/test_setup_lanes.py, test_vertex_lanes.py: lanes 4, 8, 16 with
# a work-group of 16, 1 and 4 setup work-items), the tile size (tests/kernels/test_raster.py).
# Knobs that do not interact share a variant; every knob takes a value other than the
# defaults' in some variant.
KNOB_VARIANTS = (
    dict(
        tile_log2=3,
        bin_tiles_log2=2,
        bin_chunk_log2=0,
        shade_lanes=4,
        setup_lanes=4,
        wg_setup=16,
        vertex_lanes=4,
        wg_vertex=16,
    ),
    dict(
        bin_tiles_log2=1,
        bin_chunk_log2=1,
        shade_lanes=8,
        wg_shade=4,
        setup_lanes=8,
        wg_setup=1,
        vertex_lanes=8,
        wg_vertex=8,
    ),
    dict(
        bin_chunk_log2=10,
        shade_lanes=16,
        wg_shade=4,
        initial_pool=16,
        initial_extra=1,
        setup_lanes=16,
        wg_setup=4,
        vertex_lanes=16,
        wg_vertex=4,
    ),
    dict(wg_vertex=16, wg_setup=128, wg_bin=1, wg_raster=32, wg_shade=64, wg_output=16),
)


def knob_variant(**knobs) -> RenderSettings:
    """The one KNOB_VARIANTS entry holding these knobs, as RenderSettings."""
    (variant,) = [v for v in KNOB_VARIANTS if knobs.items() <= v.items()]
    return RenderSettings(**variant)


def mesh_from_trimesh(tm: trimesh.Trimesh, name: str = "mesh") -> Mesh:
    return Mesh(tm.vertices, tm.vertex_normals, np.zeros((len(tm.vertices), 2)), tm.faces, name)


def quad_mesh(corners, uvs=((0, 0), (1, 0), (1, 1), (0, 1)), name="quad") -> Mesh:
    """Two CCW triangles over four corners given counter-clockwise from the front."""
    corners = np.asarray(corners, float)
    n = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    n /= np.linalg.norm(n)
    return Mesh(corners, np.tile(n, (4, 1)), np.asarray(uvs, float), [[0, 1, 2], [0, 2, 3]], name)
