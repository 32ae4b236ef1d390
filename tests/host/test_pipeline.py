"""The host pipeline: overflow retry, buffer reuse, device choice, API = CLI."""

import dataclasses

import numpy as np
import pytest
import trimesh

from clreflect import Camera, Light, Material, Object, Renderer, RenderSettings, Scene
from clreflect.host.device import Device, DeviceError
from tests.conftest import mesh_from_trimesh


def dense_scene():
    """Thousands of small triangles piled into a few tiles (an icosphere far away)."""
    ico = mesh_from_trimesh(trimesh.creation.icosphere(4), "ico")
    near = mesh_from_trimesh(trimesh.creation.icosphere(3), "ico")
    objs = (
        Object(ico, Material(color=(0.9, 0.4, 0.1)), position=(0, 0, -6), scale=0.6),
        Object(near, position=(1.2, 0.4, 0), scale=0.8),
    )
    return Scene(Camera((0, 0, 3), (0, 0, -1), width=64, height=48, fov_y=50), objs, (Light((2, 3, 4)),))


def test01_bin_overflow_retries_and_renders_identically():
    scene = dense_scene()
    big = Renderer(settings=RenderSettings(initial_pool=1 << 20)).render(scene)
    small_renderer = Renderer(settings=RenderSettings(initial_pool=64, initial_extra=1))
    small = small_renderer.render(scene)
    assert big.stats["retries"] == 0
    assert small.stats["retries"] >= 1, "the overflow path was not exercised"
    assert small.stats["tile_entries"] > 64
    assert np.array_equal(small.tri_id, big.tri_id)
    assert np.array_equal(small.rgb, big.rgb)
    # Grown once, the buffers stay grown: the next frame needs no retry.
    assert small_renderer.render(scene).stats["retries"] == 0


def test01b_first_frame_overflow_repeats_only_the_geometry(monkeypatch):
    """A scene of a new size is checked after binning: its overflow retry runs vertex, setup
    and bin again, not the pixel stages; a known or same-sized scene's frame is enqueued whole."""
    from clreflect.host import stages

    calls = {"setup": 0, "raster": 0}
    for cls, name in ((stages.SetupStage, "setup"), (stages.RasterStage, "raster")):
        original = cls.enqueue

        def counted(self, *args, _original=original, _name=name, **kwargs):
            calls[_name] += 1
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(cls, "enqueue", counted)
    renderer = Renderer(settings=RenderSettings(initial_pool=64))
    scene = dense_scene()
    image = renderer.render(scene)
    assert image.stats["retries"] == 1
    assert calls == {"setup": 2, "raster": 1}
    renderer.render(scene)
    assert calls == {"setup": 3, "raster": 2}
    # A new scene of the same size (an animation's next frame) is enqueued whole too.
    renderer.render(dataclasses.replace(scene, name="next frame"))
    assert calls == {"setup": 4, "raster": 3}


def test02_clipped_piece_overflow_retries():
    """A wall crossing the near plane and the guard band makes extra clipped pieces."""
    wall = mesh_from_trimesh(trimesh.creation.box((400.0, 400.0, 0.1)), "wall")
    scene = Scene(
        Camera((0, 0, 0.06), (0, 0, -1), width=40, height=30, near=0.05),
        (Object(wall, Material(cull="none"), rotation=(0, 80, 0)),),
        (Light((0, 0, 1)),),
    )
    a = Renderer(settings=RenderSettings(initial_extra=1)).render(scene)
    b = Renderer(settings=RenderSettings(initial_extra=4096)).render(scene)
    assert a.stats["clipped_pieces"] > 1 and a.stats["retries"] >= 1
    assert np.array_equal(a.tri_id, b.tri_id)
    assert (a.tri_id >= 0).mean() > 0.3


def test03_buffers_are_reused_across_frames(renderer):
    scene = dense_scene()
    renderer.render(scene)
    before = {name: buf.int_ptr for name, buf in renderer.pipeline.buffers.items()}
    for _ in range(3):
        renderer.render(scene)
    after = {name: buf.int_ptr for name, buf in renderer.pipeline.buffers.items()}
    assert before == after


def test04_stage_times_name_every_stage(renderer):
    image = renderer.render(dense_scene())
    assert list(image.stage_times) == ["clear", "vertex", "setup", "bin", "raster", "shade", "output"]
    assert all(row["launches"] >= 1 and row["total_ms"] >= 0 for row in image.stage_times.values())


def test05_device_choice(monkeypatch):
    with pytest.raises(DeviceError, match="no OpenCL device matches"):
        Device("no such device anywhere")
    monkeypatch.setenv("CLREFLECT_DEVICE", "no such device anywhere")
    with pytest.raises(DeviceError, match="no such device anywhere"):
        Device()
    monkeypatch.delenv("CLREFLECT_DEVICE")
    assert "pocl" in Device().describe()["platform_version"].lower()


def test06_out_of_device_memory_is_a_clear_error():
    """A capacity the device cannot allocate names the buffer, before anything is enqueued."""
    limit = Device().device.max_mem_alloc_size
    huge = Renderer(settings=RenderSettings(initial_pool=limit // 4 + 1))  # 4-byte entries
    with pytest.raises(DeviceError, match="out of device memory: buffer 'tile_tris' needs"):
        huge.render(dense_scene())
    # The renderer stays usable once the request is sane again.
    assert Renderer().render(dense_scene()).stats["retries"] == 0


def mirror_room(camera_x=0.0, light=(0.0, 3.0, 1.0)):
    """A small room with a mirror sphere (a fixed cube size, so that moving the camera leaves
    the cube-face cameras alone)."""
    from clreflect.scene.model import Reflection

    box = mesh_from_trimesh(trimesh.creation.box((6.0, 4.0, 6.0)), "room")
    box = dataclasses.replace(box, faces=box.faces[:, ::-1].copy())  # seen from inside
    ball = mesh_from_trimesh(trimesh.creation.icosphere(3), "ball")
    crate = mesh_from_trimesh(trimesh.creation.box((0.6, 0.6, 0.6)), "crate")
    objs = (
        Object(box, Material(color=(0.7, 0.6, 0.5)), position=(0, 1.5, 0)),
        Object(crate, Material(color=(0.2, 0.5, 0.9)), position=(1.4, 0.3, -0.8)),
        Object(
            ball,
            Material(color=(0.9, 0.9, 0.9), reflectivity=0.7),
            position=(0, 0.6, 0),
            scale=0.6,
            reflection=Reflection(method="box", cube_size=32),
        ),
    )
    cam = Camera((camera_x, 1.2, 2.6), (0, 0.6, 0), width=80, height=60, fov_y=60)
    return Scene(cam, objs, (Light(light),), ambient=(0.1, 0.1, 0.1))


def shade_launches(image):
    return image.stage_times["shade"]["launches"]


def test07_cube_maps_are_reused_only_while_what_they_show_is_unchanged():
    """With reuse_cube_maps, a frame that moves only the camera renders the main view alone and
    matches a full render exactly; moving a light, or the default settings, re-render the faces."""
    reusing = Renderer(settings=RenderSettings(reuse_cube_maps=True))
    full = Renderer()
    first = reusing.render(mirror_room())
    assert not first.stats["cube_maps_reused"] and shade_launches(first) == 2

    again = reusing.render(mirror_room())  # a new, equal scene object
    assert again.stats["cube_maps_reused"] and shade_launches(again) == 1
    assert np.array_equal(again.rgb, first.rgb) and np.array_equal(again.tri_id, first.tri_id)

    moved = mirror_room(camera_x=0.8)
    image = reusing.render(moved)
    want = full.render(moved)
    assert image.stats["cube_maps_reused"]
    assert not np.array_equal(image.rgb, first.rgb), "the camera move must show"
    assert np.array_equal(image.rgb, want.rgb) and np.array_equal(image.tri_id, want.tri_id)

    lit = mirror_room(camera_x=0.8, light=(1.5, 3.0, 1.0))
    image = reusing.render(lit)
    assert not image.stats["cube_maps_reused"] and shade_launches(image) == 2
    assert np.array_equal(image.rgb, full.render(lit).rgb)

    assert not full.render(lit).stats["cube_maps_reused"], "reuse is off by default"


def test08_bench_refuses_reused_cube_maps():
    from clreflect.bench.harness import run_bench
    from clreflect.scene.model import SceneError

    with pytest.raises(SceneError, match="reuse_cube_maps"):
        run_bench(mirror_room(), settings=RenderSettings(reuse_cube_maps=True), roofline=False)


def test09_a_camera_move_uploads_only_the_views(monkeypatch):
    """A scene that differs from the last only in its camera (dataclasses.replace) keeps the
    packed tables: nothing is packed again, and the image equals a fresh renderer's; another
    light, or a reflector of automatic cube size whose size follows the camera, repacks."""
    from clreflect.host import layout

    renderer = Renderer()
    first = mirror_room()
    renderer.render(first)
    packs = []
    real_pack = layout.pack_scene
    monkeypatch.setattr(layout, "pack_scene", lambda scene: packs.append(scene) or real_pack(scene))
    moved = dataclasses.replace(first, camera=dataclasses.replace(first.camera, position=(0.9, 1.4, 2.4)))
    image = renderer.render(moved)
    assert packs == []
    want = Renderer().render(moved)
    assert np.array_equal(image.rgb, want.rgb) and np.array_equal(image.tri_id, want.tri_id)

    relit = dataclasses.replace(moved, lights=(Light((1.0, 3.0, 0.5)),))
    packs.clear()
    renderer.render(relit)
    assert packs == [relit]

    ball = relit.objects[2]
    big = dataclasses.replace(relit.camera, width=320, height=240)
    auto = dataclasses.replace(
        relit,
        camera=big,
        objects=relit.objects[:2]
        + (dataclasses.replace(ball, reflection=dataclasses.replace(ball.reflection, cube_size=None)),),
    )
    renderer.render(auto)
    near = dataclasses.replace(auto, camera=dataclasses.replace(big, position=(0.0, 0.9, 1.3)))
    packs.clear()
    image = renderer.render(near)
    assert packs == [near], "the automatic cube size grew as the camera came closer: repacked"
    assert renderer.pipeline.packed.probes[0].cube_size > 128
    assert np.array_equal(image.rgb, Renderer().render(near).rgb)


def test10_setup_works_on_no_excluded_object():
    """Setup launches no work-item for a reflector's triangles in its own cube faces: the
    (view, triangle) pairs it covers are every view's triangles less the excluded object's,
    counted here from the scene, and those slots' records stay empty boxes."""
    scene = mirror_room()
    renderer = Renderer()
    image = renderer.render(scene)
    tris_of = [len(o.mesh.faces) for o in scene.objects]
    num_tris = sum(tris_of)
    ball = 2
    num_views = 1 + 6
    included = num_tris + 6 * (num_tris - tris_of[ball])
    assert image.stats["setup_slots"] == included
    settings = renderer.pipeline.settings
    group = settings.wg_setup * settings.setup_lanes
    # At most two runs of included triangles per view, each padded to a whole work-group of
    # wg_setup work-items, setup_lanes triangles each.
    covered = image.stats["setup_lane_slots"]
    assert included <= covered < included + 2 * num_views * group
    boxes = renderer.pipeline.read_record_boxes(num_views * num_tris).reshape(num_views, num_tris, 4)
    first_ball = sum(tris_of[:ball])
    excluded = boxes[1:, first_ball : first_ball + tris_of[ball]]
    assert (excluded[..., 0] > excluded[..., 2]).all()
    shown = boxes[0, first_ball : first_ball + tris_of[ball]]
    assert (shown[:, 0] <= shown[:, 2]).any(), "the main view draws the ball"


def test11_a_new_exclusion_in_the_same_buffers_renders_as_a_fresh_renderer():
    """The record slots that setup leaves alone are emptied again when the excluded objects
    change while the buffers stay: the crate, shown in the ball's cube faces, becomes the
    reflector instead, and its own cube faces must not show its old records."""
    from clreflect.scene.model import Reflection

    first = mirror_room()
    box, crate, ball = first.objects
    swapped = dataclasses.replace(
        first,
        objects=(
            box,
            dataclasses.replace(
                crate,
                material=dataclasses.replace(crate.material, reflectivity=0.7),
                reflection=Reflection(method="box", cube_size=32),
            ),
            dataclasses.replace(ball, material=dataclasses.replace(ball.material, reflectivity=0.0), reflection=None),
        ),
    )
    renderer = Renderer()
    renderer.render(first)
    records = renderer.pipeline.buffers["rec_bbox"]
    image = renderer.render(swapped)
    assert renderer.pipeline.buffers["rec_bbox"] is records
    fresh = Renderer()
    want = fresh.render(swapped)
    assert np.array_equal(image.tri_id, want.tri_id) and np.array_equal(image.rgb, want.rgb)
    assert np.array_equal(renderer.pipeline.read_cube_map(0), fresh.pipeline.read_cube_map(0))


def test12_vertex_writes_no_clip_position_of_an_excluded_object():
    """The vertex stage writes no clip position of a reflector's vertices in its own cube faces
    (no later stage may read them): slots filled with a sentinel before a frame keep it there,
    every other slot is overwritten, and the frame is bit-identical to one without the sentinel."""
    import pyopencl as cl

    scene = mirror_room()
    renderer = Renderer()
    first = renderer.render(scene)
    pipe = renderer.pipeline
    verts_of = [len(o.mesh.positions) for o in scene.objects]
    num_verts, ball, num_views = sum(verts_of), 2, 7
    sentinel = np.full((num_views * num_verts, 4), 12345.0, np.float32)
    cl.enqueue_copy(pipe.device.queue, pipe.buffers["pos_clip"], sentinel)
    image = renderer.render(scene)
    clip = pipe._read("pos_clip", (num_views, num_verts, 4), np.float32)
    first_ball = sum(verts_of[:ball])
    is_ball = np.zeros(num_verts, bool)
    is_ball[first_ball : first_ball + verts_of[ball]] = True
    untouched = (clip == 12345.0).all(axis=2)
    assert untouched[1:, is_ball].all(), "a cube face got its own reflector's clip positions"
    assert not untouched[0].any() and not untouched[1:, ~is_ball].any()
    for name in ("rgb", "srgb", "distance", "tri_id"):
        assert np.array_equal(getattr(image, name), getattr(first, name)), name


def test13_the_bvh_leaves_out_only_triangles_no_ray_can_hit():
    """A lone convex hybrid reflector's rays all leave it and cannot meet it again (nor bounce:
    no other surface reflects), so the tree holds everything but its triangles; a traced
    reflector (its rays may hit itself), a second reflector (its rays may hit the first) or a
    concave one keeps every triangle in the tree. The cube faces' ids follow the main view
    in probe order, as their texels do (hybrid hints index them so)."""
    from clreflect.host.layout import OFL_CUBE, OFL_ROWS, pack_scene, plan_frame
    from clreflect.scenes.mirror import mirror_sphere
    from tests.reference.test_traced import concave_mirror, facing_mirrors

    scene = mirror_sphere(64, "hybrid")
    packed = pack_scene(scene)
    sizes = [len(o.mesh.faces) for o in scene.objects]
    k = next(i for i, o in enumerate(scene.objects) if o.is_reflective)
    assert packed.bvh_skipped == (sum(sizes[:k]), sizes[k])
    assert packed.bvh_tris == packed.num_tris - sizes[k]
    for other in (mirror_sphere(64, "traced"), concave_mirror("hybrid"), facing_mirrors("hybrid")):
        assert pack_scene(other).bvh_skipped == (0, 0)
    two = pack_scene(facing_mirrors("hybrid"))
    plan = plan_frame(two.views, RenderSettings())
    flags = two.object_flags.reshape(-1, OFL_ROWS, 4)
    for p, probe in enumerate(two.probes):
        first_texel = flags[probe.object_index, OFL_CUBE, 3]
        assert plan.pixel_base[1 + 6 * p] - plan.pixel_base[1] == first_texel
