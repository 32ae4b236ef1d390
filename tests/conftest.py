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

from clreflect import Renderer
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
def renderer_with(renderer):
    """`renderer_with(**changes)`: a Renderer on the session renderer's device with its fitted
    settings but `changes`, one per distinct settings for the whole session. A cold build of
    the whole program costs seconds (docs/testing.md), so tests that need another filter or
    sample count share this one instead of building their own (on the device's program cache,
    keyed by the options)."""
    made = {renderer.settings: renderer}

    def make(**changes):
        settings = dataclasses.replace(renderer.settings, **changes)
        if settings not in made:
            made[settings] = Renderer(renderer.device, settings)
        return made[settings]

    return make


def mesh_from_trimesh(tm: trimesh.Trimesh, name: str = "mesh") -> Mesh:
    return Mesh(tm.vertices, tm.vertex_normals, np.zeros((len(tm.vertices), 2)), tm.faces, name)


def quad_mesh(corners, uvs=((0, 0), (1, 0), (1, 1), (0, 1)), name="quad") -> Mesh:
    """Two CCW triangles over four corners given counter-clockwise from the front."""
    corners = np.asarray(corners, float)
    n = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    n /= np.linalg.norm(n)
    return Mesh(corners, np.tile(n, (4, 1)), np.asarray(uvs, float), [[0, 1, 2], [0, 2, 3]], name)
