"""The vertex stage's lane path (vertex_lanes 4, 8, 16: several vertices per work-item, each
view's clip transform as lane vectors) must write what the scalar path (vertex_lanes 1, one
vertex per work-item) writes, bit for bit: every world position and normal, every clip
position of every view, and no clip position of a reflector's vertices in its own cube faces.
Each object's vertex count is a multiple of no lane width, so runs of lanes straddle two
objects (the scalar fallback) and the last run ends past num_verts.

The scalar path itself is checked against float64 references through the images
(test_raster.py, test_pipeline.py); this test runs at the fitted width too. The renderers are
the session's (tests/conftest.py: KNOB_VARIANTS, whose images test_settings.py checks), so that
in a whole run this file builds no program of its own."""

import numpy as np
import pyopencl as cl
import pytest
import trimesh

from clreflect import Camera, Light, Material, Object, RenderSettings, Scene
from clreflect.scene.model import Mesh, Reflection
from tests.conftest import knob_variant, mesh_from_trimesh

SENTINEL = 12345.0


def triangles(rng, n, name):
    """n random triangles in front of the camera, 3 n vertices of their own."""
    positions = rng.uniform((-4, -3, -6), (4, 3, -1), (3 * n, 3))
    normals = rng.normal(size=(3 * n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return Mesh(positions, normals, np.zeros((3 * n, 2)), np.arange(3 * n).reshape(-1, 3), name)


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(20261217)
    ball = mesh_from_trimesh(trimesh.creation.icosphere(2), "ball")
    objects = (
        Object(triangles(rng, 37, "first"), Material(color=(0.7, 0.6, 0.5)), rotation=(10.0, 20.0, 30.0)),
        Object(
            ball,
            Material(color=(0.9, 0.9, 0.9), reflectivity=0.7),
            position=(0.5, 0.0, -3.0),
            reflection=Reflection(method="box", cube_size=16),
        ),
        Object(triangles(rng, 103, "last"), Material(color=(0.2, 0.5, 0.9)), scale=1.5),
    )
    camera = Camera((0, 0, 5), (0, 0, 0), width=64, height=48, fov_y=60, near=1.0)
    return Scene(camera, objects, (Light((0.0, 3.0, 4.0)),), ambient=(0.1, 0.1, 0.1))


def vertex_outputs(renderer, scene):
    """The image and the vertex stage's three outputs of `renderer` (clip slots it leaves
    unwritten keep a sentinel)."""
    renderer.render(scene)
    pipe = renderer.pipeline
    num_verts, num_views = sum(len(o.mesh.positions) for o in scene.objects), 7
    sentinel = np.full((num_views * num_verts, 4), SENTINEL, np.float32)
    cl.enqueue_copy(pipe.device.queue, pipe.buffers["pos_clip"], sentinel)
    image = renderer.render(scene)
    return image, {
        "pos_world": pipe._read("pos_world", (num_verts, 4), np.float32),
        "nrm_world": pipe._read("nrm_world", (num_verts, 4), np.float32),
        "pos_clip": pipe._read("pos_clip", (num_views, num_verts, 4), np.float32),
    }


@pytest.fixture(scope="module")
def scalar(scene, renderer_of):
    renderer = renderer_of(RenderSettings())
    assert renderer.settings.vertex_lanes == 1
    return vertex_outputs(renderer, scene)


def test01_no_object_fills_whole_lane_vectors(scene, scalar):
    counts = [len(o.mesh.positions) for o in scene.objects]
    assert all(c % 4 for c in counts) and sum(counts) % 4
    _, out = scalar
    unwritten = (out["pos_clip"] == SENTINEL).all(axis=2)
    ball = slice(counts[0], counts[0] + counts[1])
    assert unwritten[1:, ball].all() and not unwritten[0].any()
    assert unwritten.sum() == 6 * counts[1]


@pytest.mark.parametrize("lanes", [4, 8, 16])
def test02_lane_path_writes_the_scalar_bits(scene, scalar, renderer_of, lanes):
    image, out = vertex_outputs(renderer_of(knob_variant(vertex_lanes=lanes)), scene)
    want_image, want = scalar
    for name, values in want.items():
        assert np.array_equal(out[name].view(np.int32), values.view(np.int32)), name
    assert np.array_equal(image.rgb, want_image.rgb) and np.array_equal(image.tri_id, want_image.tri_id)
