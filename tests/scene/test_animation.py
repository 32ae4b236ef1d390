"""The animation model against closed forms in float64: the orbit's eye positions, linear
keys against np.interp, Catmull-Rom against the uniform spline's matrix form; what stays
the same object between frames; the checks on bad paths."""

import dataclasses
import math

import numpy as np
import pytest

from clreflect.scene import primitives
from clreflect.scene.animation import Animation, Key, Keyframes, Orbit, scene_at
from clreflect.scene.model import Camera, Light, Material, Object, Scene, SceneError


def small_scene(**kwargs) -> Scene:
    ball = Object(primitives.sphere(0.5, 16, 8), Material(reflectivity=0.5), position=(0, 0.5, 0), name="ball")
    crate = Object(primitives.box(0.4), Material(color=(0.8, 0.2, 0.2)), position=(1.2, 0.2, 0), name="crate")
    floor = Object(primitives.plane((6, 6)), name="floor")
    return Scene(
        camera=Camera(position=(0, 1, 4), target=(0, 0.5, 0), width=32, height=24),
        objects=(floor, ball, crate),
        lights=(Light((0, 3, 2)),),
        **kwargs,
    )


def test_orbit_positions_match_the_closed_form():
    target = np.array([0.3, 0.5, -0.2])
    orbit = Orbit(target=tuple(target), radius=2.5, height=0.7, turns=1.5, start_angle=30.0)
    frames = 24
    for f in range(frames):
        angle = math.radians(30.0) + 2 * math.pi * 1.5 * f / frames
        expected = target + [2.5 * math.sin(angle), 0.7, 2.5 * math.cos(angle)]
        got = orbit.at(f, frames)
        np.testing.assert_allclose(got["position"], expected, rtol=0, atol=1e-12)
        assert got["target"] == tuple(target)
        # The eye stays on the circle of the radius, `height` above the target.
        offset = np.subtract(got["position"], target)
        assert math.hypot(offset[0], offset[2]) == pytest.approx(2.5, abs=1e-12)


def test_orbit_camera_looks_at_its_target():
    scene = small_scene(animation=Animation(frames=8, camera=Orbit(target=(0, 0.5, 0), radius=3, height=1)))
    for f in range(8):
        cam = scene_at(scene, scene.animation, f).camera
        forward = -cam.world_from_view[:3, 2]
        to_target = np.subtract(cam.target, cam.position)
        np.testing.assert_allclose(forward, to_target / np.linalg.norm(to_target), atol=1e-12)
        assert (cam.width, cam.height, cam.fov_y) == (32, 24, 60.0)


def test_linear_keys_match_np_interp():
    keys = (
        Key(0, position=(0, 1, 4), fov_y=60),
        Key(5, position=(2, 1, 3), fov_y=40),
        Key(12, position=(2, 3, -1), fov_y=50),
    )
    path = Keyframes(keys)
    frames = [k.frame for k in keys]
    for f in np.linspace(-2, 14, 33):
        got = path.at(f)
        for axis in range(3):
            assert got["position"][axis] == pytest.approx(
                np.interp(f, frames, [k.position[axis] for k in keys]), abs=1e-12
            )
        assert got["fov_y"] == pytest.approx(np.interp(f, frames, [k.fov_y for k in keys]), abs=1e-12)


def catmull_rom(p0, p1, p2, p3, s):
    """The uniform Catmull-Rom segment from p1 to p2 (matrix form, tension 1/2)."""
    p0, p1, p2, p3 = map(np.asarray, (p0, p1, p2, p3))
    return 0.5 * (
        2 * p1 + (-p0 + p2) * s + (2 * p0 - 5 * p1 + 4 * p2 - p3) * s**2 + (-p0 + 3 * p1 - 3 * p2 + p3) * s**3
    )


def test_catmull_rom_matches_the_uniform_spline_and_passes_through_keys():
    points = [(0, 0, 0), (1, 2, 0), (3, 2, 1), (4, 0, 2), (6, 1, 0)]
    keys = tuple(Key(4 * i, position=p) for i, p in enumerate(points))
    path = Keyframes(keys, "catmull-rom")
    for k in keys:
        np.testing.assert_allclose(path.at(k.frame)["position"], k.position, atol=1e-12)
    for seg in (1, 2):  # the inner segments, where all four control points exist
        for s in np.linspace(0, 1, 9):
            expected = catmull_rom(*points[seg - 1 : seg + 3], s)
            np.testing.assert_allclose(path.at(4 * seg + 4 * s)["position"], expected, atol=1e-12)


def test_catmull_rom_differs_from_linear_between_keys():
    keys = (Key(0, position=(0, 0, 0)), Key(10, position=(1, 2, 0)), Key(20, position=(3, 2, 1)))
    assert not np.allclose(Keyframes(keys, "catmull-rom").at(5)["position"], Keyframes(keys).at(5)["position"])


def test_camera_only_frames_keep_objects_lights_and_environment():
    scene = small_scene(animation=Animation(frames=4, camera=Orbit(radius=3)))
    frames = [scene_at(scene, scene.animation, f) for f in range(4)]
    for frame in frames:
        assert frame.objects is scene.objects and frame.lights is scene.lights
        assert frame.environment is scene.environment
    assert len({f.camera.position for f in frames}) == 4


def test_keyed_object_moves_and_the_others_stay():
    path = Keyframes(
        (Key(0, position=(0, 0.5, 0), rotation=(0, 0, 0)), Key(4, position=(0, 1.5, 0), rotation=(0, 90, 0)))
    )
    scene = small_scene(animation=Animation(frames=5, objects={"ball": path}))
    frame = scene_at(scene, scene.animation, 2)
    ball = frame.objects[1]
    assert ball.position == pytest.approx((0, 1.0, 0)) and ball.rotation == pytest.approx((0, 45, 0))
    assert ball.mesh is scene.objects[1].mesh and ball.material is scene.objects[1].material
    assert frame.objects[0] is scene.objects[0] and frame.objects[2] is scene.objects[2]
    assert frame.camera is scene.camera


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Keyframes((Key(0, position=(0, 0, 1)),)), "at least two keyframes, got 1"),
        (lambda: Keyframes((Key(3, position=(0, 0, 1)), Key(3, position=(1, 0, 1)))), "frames must increase"),
        (lambda: Keyframes((Key(0, position=(0, 0, 1)), Key(3, target=(1, 0, 1)))), "same fields"),
        (lambda: Keyframes((Key(0), Key(3))), "at least one value"),
        (lambda: Keyframes((Key(0, fov_y=50), Key(3, fov_y=40)), "cubic"), "interpolation"),
        (lambda: Animation(frames=10, fps=0), "animation.fps"),
        (lambda: Animation(frames=10, fps=-5), "animation.fps"),
        (lambda: Animation(frames=0), "animation.frames"),
        (
            lambda: Animation(frames=3, camera=Keyframes((Key(0, rotation=(0, 0, 0)), Key(2, rotation=(0, 9, 0))))),
            "not 'rotation'",
        ),
        (lambda: Orbit(radius=0), "orbit.radius"),
        (lambda: Key(0, fov_y=180), "fov_y"),
    ],
)
def test_bad_paths_raise_one_clear_error(make, message):
    with pytest.raises(SceneError, match=message):
        make()


def test_an_animated_name_must_name_one_object():
    path = Keyframes((Key(0, position=(0, 0, 0)), Key(1, position=(1, 0, 0))))
    with pytest.raises(SceneError, match="no object named 'bal'"):
        small_scene(animation=Animation(frames=2, objects={"bal": path}))
    scene = small_scene()
    twin = dataclasses.replace(scene, objects=scene.objects + (scene.objects[1],))
    with pytest.raises(SceneError, match="2 objects named 'ball'"):
        dataclasses.replace(twin, animation=Animation(frames=2, objects={"ball": path}))


def test_frame_outside_the_animation_is_refused():
    scene = small_scene(animation=Animation(frames=3, camera=Orbit(radius=3)))
    with pytest.raises(SceneError, match="frame"):
        scene_at(scene, scene.animation, 3)
