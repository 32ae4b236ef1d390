"""Setup's lane path (setup_lanes 4, 8, 16: several triangles per work-item as lane vectors,
common/setup.h setup_lane_records_of) must write the records that the scalar path
(setup_lanes 1, one triangle per work-item, triangle_polygon and make_piece) writes, bit for
bit: every slot's box, and every drawn slot's edges, constants and depth plane. The scene mixes
in the same vectors what each lane can become: front and back faces, slivers within a
fraction of a subpixel of degenerate, degenerate triangles, triangles off screen or wholly
behind the eye (culled), triangles across the near plane or the guard band (clipped, through
the scalar path, some into appended pieces), a two-sided object beside culled ones, and a
mirror whose cube faces leave it out (setup's groups then start at its end, at no multiple of
the width). Each object's triangle count is prime, so no object fills whole vectors.

The scalar path itself is checked against float64 oracles (test_setup_culling.py,
test_raster.py, test_precision.py); these tests run at the fitted width too. The renderers are
the session's (tests/conftest.py: KNOB_VARIANTS, whose images test_settings.py checks; 8 lanes
of 8 work-items are the settings fitted to an AVX2 CPU), so that in a whole run this file
builds no program of its own there."""

import dataclasses

import numpy as np
import pytest
import trimesh

from clreflect import Camera, Light, Material, Object, RenderSettings, Scene
from clreflect.scene.model import Mesh, Reflection
from tests.conftest import knob_variant, mesh_from_trimesh

W, H = 96, 64


def soup(rng, n, name):
    """n triangles: a third random over a box around and behind the camera (large, many
    clipped or culled), a third small and on screen, a third slivers and degenerate."""
    big = rng.uniform((-12, -8, -14), (12, 8, 9), (n // 3, 3, 3))
    centres = rng.uniform((-5, -3, -6), (5, 3, 0), (n // 3, 1, 3))
    small = centres + rng.normal(scale=0.15, size=(n // 3, 3, 3))
    rest = n - 2 * (n // 3)
    a = rng.uniform((-5, -3, -6), (5, 3, 0), (rest, 3))
    b = a + rng.normal(scale=0.5, size=(rest, 3))
    # Apex on the edge's line (degenerate) or within 1e-4 of it (slivers).
    t = rng.uniform(0, 1, (rest, 1))
    offset = np.where(rng.random((rest, 1)) < 0.25, 0.0, rng.normal(scale=1e-4, size=(rest, 3)))
    c = a + t * (b - a) + offset
    tris = np.concatenate([big, small, np.stack([a, b, c], 1)])
    rng.shuffle(tris)
    positions = tris.reshape(-1, 3)
    normals = np.tile((0, 0, 1.0), (len(positions), 1))
    return Mesh(positions, normals, np.zeros((len(positions), 2)), np.arange(len(positions)).reshape(-1, 3), name)


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(20261217)
    ball = mesh_from_trimesh(trimesh.creation.icosphere(2), "ball")
    objects = (
        Object(soup(rng, 1009, "culled"), Material(color=(0.7, 0.6, 0.5))),
        Object(
            ball,
            Material(color=(0.9, 0.9, 0.9), reflectivity=0.7),
            position=(0.5, 0.0, -3.0),
            reflection=Reflection(method="box", cube_size=16),
        ),
        Object(soup(rng, 613, "two-sided"), Material(color=(0.2, 0.5, 0.9), cull="none")),
    )
    camera = Camera((0, 0, 5), (0, 0, 0), width=W, height=H, fov_y=60, near=1.0)
    return Scene(camera, objects, (Light((0.0, 3.0, 4.0)),), ambient=(0.1, 0.1, 0.1))


def drawn_records(records):
    """The slots' boxes, and the other four streams where a slot is drawn (zeros elsewhere)."""
    boxes = records["rec_bbox"]
    drawn = (boxes[:, 0] <= boxes[:, 2]) & (boxes[:, 1] <= boxes[:, 3])
    fields = [boxes] + [np.where(drawn[:, None], records[k], 0) for k in ("rec_edge_a", "rec_edge_b", "rec_edge_c")]
    depth = np.where(drawn[:, None], records["rec_depth"], 0).view(np.int32)  # bits, not values
    return drawn, np.concatenate([f.astype(np.int64) for f in fields] + [depth.astype(np.int64)], 1)


@pytest.fixture(scope="module")
def scalar(scene, renderer_of):
    renderer = renderer_of(RenderSettings())
    assert renderer.settings.setup_lanes == 1
    image = renderer.render(scene)
    return image, renderer.pipeline.read_records(), renderer.pipeline.packed


def lane_renderer(renderer_of, renderer_with, lanes, wg_setup):
    if (lanes, wg_setup) == (8, 8):
        return renderer_with(setup_lanes=8, wg_setup=8)
    return renderer_of(knob_variant(setup_lanes=lanes, wg_setup=wg_setup))


def test01_the_scene_puts_every_kind_of_lane_in_the_vectors(scalar):
    image, records, packed = scalar
    slots = len(packed.views) * packed.num_tris
    drawn, _ = drawn_records(records)
    assert len(packed.views) == 7 and packed.num_tris % 4
    assert 200 < drawn[:slots].sum() < slots // 2, "drawn and empty slots both"
    assert len(drawn) - slots > 20, "clipped triangles with appended pieces"
    assert image.stats["setup_slots"] < slots, "the mirror's cube faces leave it out"


@pytest.mark.parametrize("lanes,wg_setup", [(4, 16), (8, 8), (8, 1), (16, 4)])
def test02_lane_records_are_the_scalar_records(scene, scalar, renderer_of, renderer_with, lanes, wg_setup):
    """Every slot's record at `lanes` equals the scalar path's; the appended pieces (whose
    order follows the atomic counter) as a set. Fails, for example, with a lane's box taken
    from its neighbour or a mask that culls one lane of a vector too many."""
    ref_image, ref_records, packed = scalar
    renderer = lane_renderer(renderer_of, renderer_with, lanes, wg_setup)
    assert (renderer.settings.setup_lanes, renderer.settings.wg_setup) == (lanes, wg_setup)
    image = renderer.render(scene)
    records = renderer.pipeline.read_records()
    slots = len(packed.views) * packed.num_tris
    ref_drawn, ref_rows = drawn_records(ref_records)
    drawn, rows = drawn_records(records)
    assert len(rows) == len(ref_rows), "as many appended pieces"
    bad = np.flatnonzero((rows[:slots] != ref_rows[:slots]).any(1))
    assert bad.size == 0, f"{bad.size} slots differ, first (view, triangle): {divmod(int(bad[0]), packed.num_tris)}"
    assert np.array_equal(np.unique(rows[slots:], axis=0), np.unique(ref_rows[slots:], axis=0))
    assert np.array_equal(image.tri_id, ref_image.tri_id) and np.array_equal(image.rgb, ref_image.rgb)


def work_item_empties(pipeline, boxes, lanes, wg_setup):
    """Per setup work-item (in launch order): whether every slot it sets up holds the empty box."""
    empty = (boxes[:, 0] > boxes[:, 2]) | (boxes[:, 1] > boxes[:, 3])
    num_tris, out = pipeline.packed.num_tris, []
    for view, first, end, _ in pipeline._setup_groups:
        for item in range(wg_setup):
            lo = first + item * lanes
            out.append(bool(empty[view * num_tris + lo : view * num_tris + min(lo + lanes, end)].all()))
    return np.array(out)


def test03_runs_known_empty_are_rewritten_when_the_camera_or_objects_move(scene, renderer_of, renderer_with):
    """The lane path stores nothing for a work-item whose slots already hold empty boxes and stay
    empty (setup_empty). Frame after frame of one renderer, the camera orbiting and the objects
    moving, every slot must still be the scalar path's of the same frame: runs that were empty
    become drawn (the test checks that they occur) and must be written. Fails, for example, with
    the flag trusted without this frame's lanes being empty (16 slots differ in the third frame)."""
    lanes, wg_setup = 8, 8
    renderer = lane_renderer(renderer_of, renderer_with, lanes, wg_setup)
    reference = renderer_of(RenderSettings())
    camera, objects = scene.camera, scene.objects
    moved = tuple(
        dataclasses.replace(o, position=(o.position[0] - 0.8, o.position[1] + 0.3, o.position[2]), rotation=(0, 40, 10))
        for o in objects
    )
    frames = [
        scene,
        scene,
        dataclasses.replace(scene, camera=dataclasses.replace(camera, position=(4.0, 1.0, 3.0))),
        dataclasses.replace(scene, camera=dataclasses.replace(camera, position=(0.5, 0.5, -5.0))),
        dataclasses.replace(scene, objects=moved),
        scene,
    ]
    last, became_drawn, stayed_empty, flagged = None, 0, 0, 0
    for k, frame in enumerate(frames):
        renderer.render(frame)
        reference.render(frame)
        records, ref_records = renderer.pipeline.read_records(), reference.pipeline.read_records()
        slots = len(renderer.pipeline.packed.views) * renderer.pipeline.packed.num_tris
        (_, rows), (_, ref_rows) = drawn_records(records), drawn_records(ref_records)
        bad = np.flatnonzero((rows[:slots] != ref_rows[:slots]).any(1))
        assert bad.size == 0, f"frame {k}: {bad.size} slots differ, first {divmod(int(bad[0]), slots // 7)}"
        empties = work_item_empties(renderer.pipeline, records["rec_bbox"], lanes, wg_setup)
        flags = renderer.pipeline._read("setup_empty", len(empties), np.int32)
        # A flag may stay 0 where a clipped lane's pieces all snapped to nothing.
        assert not (flags.astype(bool) & ~empties).any(), f"frame {k}: a flagged work-item's slot is drawn"
        flagged += int(np.count_nonzero(flags))
        if last is not None:
            became_drawn += int(np.count_nonzero(last & ~empties))
            stayed_empty += int(np.count_nonzero(last & empties))
        last = empties
    assert became_drawn > 20 and stayed_empty > 100 and flagged > 100, (became_drawn, stayed_empty, flagged)
