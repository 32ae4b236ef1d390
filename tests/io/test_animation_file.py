"""The [animation] table of scene files: what it reads into, and one clear line naming the
field for every mistake."""

import textwrap

import pytest

from clreflect.io.scenefile import load_scene
from clreflect.scene.animation import Keyframes, Orbit
from clreflect.scene.model import SceneError

BASE = """
name = "anim"
[camera]
position = [0, 1, 4]
target = [0, 0.5, 0]
width = 32
height = 24
[[lights]]
position = [0, 3, 2]
[[objects]]
name = "floor"
primitive = "plane"
size = [6, 6]
[[objects]]
name = "ball"
primitive = "sphere"
radius = 0.5
position = [0, 0.5, 0]
reflectivity = 0.5
"""


def write(tmp_path, animation: str):
    path = tmp_path / "scene.toml"
    path.write_text(BASE + textwrap.dedent(animation))
    return path


def test_orbit_and_object_keys_are_read(tmp_path):
    scene = load_scene(
        write(
            tmp_path,
            """
        [animation]
        frames = 24
        fps = 12
        camera = { orbit = { target = [0, 0.5, 0], radius = 3, height = 0.5, turns = 2 } }
        [[animation.objects]]
        name = "ball"
        interpolation = "catmull-rom"
        keys = [{ frame = 0, position = [0, 0.5, 0], scale = 1 }, { frame = 23, position = [0, 1.5, 0], scale = 2 }]
    """,
        )
    )
    a = scene.animation
    assert (a.frames, a.fps) == (24, 12.0)
    assert a.camera == Orbit(target=(0, 0.5, 0), radius=3, height=0.5, turns=2)
    path = a.objects["ball"]
    assert path.interpolation == "catmull-rom" and path.keys[1].scale == (2.0, 2.0, 2.0)


def test_camera_keys_as_an_array_of_tables(tmp_path):
    scene = load_scene(
        write(
            tmp_path,
            """
        [animation]
        frames = 10
        [animation.camera]
        [[animation.camera.keys]]
        frame = 0
        position = [0, 1, 4]
        fov_y = 60
        [[animation.camera.keys]]
        frame = 9
        position = [4, 1, 0]
        fov_y = 40
    """,
        )
    )
    cam = scene.animation.camera
    assert isinstance(cam, Keyframes) and cam.interpolation == "linear"
    assert [k.frame for k in cam.keys] == [0, 9] and cam.fields == ("position", "fov_y")


@pytest.mark.parametrize(
    "animation, message",
    [
        ("[animation]\nframes = 10\nfsp = 3\n", "animation.fsp: unknown key (did you mean 'fps'?)"),
        ("[animation]\nframes = 10\nfps = 0\n", "animation.fps: must be in (0.0, 1000.0], got 0"),
        ("[animation]\nframes = 10\nfps = -1\n", "animation.fps: must be in"),
        ("[animation]\nfps = 10\n", "missing required key 'frames'"),
        ("[animation]\nframes = 2.5\n", "animation.frames: expected an integer"),
        (
            "[animation]\nframes = 10\ncamera = { keys = [{ frame = 0, position = [0, 1, 4] }] }\n",
            "animation.camera.keys: a path needs at least two keyframes, got 1",
        ),
        (
            "[animation]\nframes = 10\ncamera = { keys = [{ frame = 0, positon = [0, 1, 4] }, { frame = 3 }] }\n",
            "animation.camera.keys[0].positon: unknown key (did you mean 'position'?)",
        ),
        ("[animation]\nframes = 10\ncamera = { orbit = { radius = 3 }, keys = [] }\n", "exactly one of 'orbit'"),
        ("[animation]\nframes = 10\ncamera = { orbit = { radius = -3 } }\n", "animation.camera.orbit.radius: must be"),
        (
            "[animation]\nframes = 10\ncamera = { orbit = { radius = 3, turn = 2 } }\n",
            "animation.camera.orbit.turn: unknown key (did you mean 'turns'?)",
        ),
        (
            '[animation]\nframes = 10\n[[animation.objects]]\nname = "bal"\n'
            "keys = [{ frame = 0, position = [0, 0, 0] }, { frame = 1, position = [1, 0, 0] }]\n",
            "animation.objects: no object named 'bal'",
        ),
        (
            '[animation]\nframes = 10\n[[animation.objects]]\nname = "ball"\n'
            "keys = [{ frame = 0, target = [0, 0, 0] }, { frame = 1, target = [1, 0, 0] }]\n",
            "animation.objects[0].keys[0].target: unknown key",
        ),
        (
            '[animation]\nframes = 10\n[[animation.objects]]\nname = "ball"\ninterpolation = "spline"\n'
            "keys = [{ frame = 0, position = [0, 0, 0] }, { frame = 1, position = [1, 0, 0] }]\n",
            "animation.objects[0].interpolation: must be one of 'linear', 'catmull-rom'",
        ),
        (
            "[animation]\nframes = 10\ncamera = { keys = [{ frame = 4, fov_y = 50 }, { frame = 2, fov_y = 40 }] }\n",
            "animation.camera.keys[1].frame: frames must increase",
        ),
    ],
)
def test_bad_animation_tables_name_the_field(tmp_path, animation, message):
    path = write(tmp_path, animation)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    text = str(info.value)
    assert text.startswith(str(path)) and message in text and "\n" not in text
