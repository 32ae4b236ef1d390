"""Shared fixtures: one Renderer per test session (programs build once), small meshes."""

import numpy as np
import pytest
import trimesh

from clreflect import Renderer
from clreflect.scene.model import Mesh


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


def mesh_from_trimesh(tm: trimesh.Trimesh, name: str = "mesh") -> Mesh:
    return Mesh(tm.vertices, tm.vertex_normals, np.zeros((len(tm.vertices), 2)), tm.faces, name)


def quad_mesh(corners, uvs=((0, 0), (1, 0), (1, 1), (0, 1)), name="quad") -> Mesh:
    """Two CCW triangles over four corners given counter-clockwise from the front."""
    corners = np.asarray(corners, float)
    n = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    n /= np.linalg.norm(n)
    return Mesh(corners, np.tile(n, (4, 1)), np.asarray(uvs, float), [[0, 1, 2], [0, 2, 3]], name)
