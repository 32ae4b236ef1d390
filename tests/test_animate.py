"""clreflect.animate and `clreflect animate`: frames equal single renders of the
interpolated scene (from scratch, no state carried between frames), cube faces kept only
while the camera alone moves, resumable atomic frame writing, videos, and bad input."""

import copy

import numpy as np
import PIL.Image
import pytest

from clreflect import Renderer, RenderSettings, animate
from clreflect.animate import write_animation
from clreflect.cli import main
from clreflect.scene import primitives
from clreflect.scene.animation import Animation, Key, Keyframes, Orbit, scene_at
from clreflect.scene.model import Camera, Light, Material, Object, Reflection, Scene, SceneError

FRAMES = 4


def room(animation) -> Scene:
    mirror = Material(color=(0.2, 0.2, 0.2), reflectivity=0.7)
    ball = Object(
        primitives.sphere(0.5, 16, 8),
        mirror,
        position=(0, 0.5, 0),
        reflection=Reflection(method="box", cube_size=16),
        name="ball",
    )
    crate = Object(primitives.box(0.4), Material(color=(0.9, 0.2, 0.1)), position=(1.0, 0.2, 0.3), name="crate")
    floor = Object(primitives.plane((6, 6)), Material(color=(0.3, 0.5, 0.3)), name="floor")
    return Scene(
        camera=Camera(position=(0, 1, 4), target=(0, 0.5, 0), width=32, height=24),
        objects=(floor, ball, crate),
        lights=(Light((0, 3, 2)),),
        ambient=(0.1, 0.1, 0.1),
        name="room",
        animation=animation,
    )


ORBIT = Animation(frames=FRAMES, fps=8, camera=Orbit(target=(0, 0.5, 0), radius=3, height=0.8))
MOVING_CRATE = Animation(
    frames=FRAMES,
    fps=8,
    objects={
        "crate": Keyframes(
            (
                Key(0, position=(1.0, 0.2, 0.3), rotation=(0, 0, 0)),
                Key(FRAMES - 1, position=(-1.0, 0.2, 0.6), rotation=(0, 90, 0)),
            ),
            "catmull-rom",
        )
    },
)


def single_renders(scene, reference):
    """Each frame's interpolated scene, copied (no object shared with another frame) and
    rendered alone."""
    return [reference.render(copy.deepcopy(scene_at(scene, scene.animation, f))) for f in range(FRAMES)]


@pytest.fixture(scope="module")
def reference():
    return Renderer()


def test_orbit_frames_equal_single_renders_and_keep_cube_faces(reference):
    scene = room(ORBIT)
    images = list(animate(scene, renderer=Renderer(settings=RenderSettings(reuse_cube_maps=True))))
    expected = single_renders(scene, reference)
    assert len(images) == FRAMES
    for f, (image, single) in enumerate(zip(images, expected, strict=True)):
        np.testing.assert_array_equal(image.rgb, single.rgb, err_msg=f"frame {f}")
        assert image.stats["cube_maps_reused"] == (f > 0)
    assert not np.array_equal(images[0].rgb, images[1].rgb)


def test_moving_object_renders_its_reflection_again(reference):
    scene = room(MOVING_CRATE)
    images = list(animate(scene, renderer=Renderer(settings=RenderSettings(reuse_cube_maps=True))))
    expected = single_renders(scene, reference)
    for f, (image, single) in enumerate(zip(images, expected, strict=True)):
        np.testing.assert_array_equal(image.rgb, single.rgb, err_msg=f"frame {f}")
        assert not image.stats["cube_maps_reused"]
    # The mirror ball (image centre) shows the crate where it moved.
    centre = (slice(8, 16), slice(12, 20))
    assert not np.array_equal(images[0].rgb[centre], images[-1].rgb[centre])


def test_chosen_frames_in_order(reference):
    scene = room(ORBIT)
    images = list(animate(scene, frames=[3, 1], renderer=reference))
    expected = single_renders(scene, reference)
    np.testing.assert_array_equal(images[0].rgb, expected[3].rgb)
    np.testing.assert_array_equal(images[1].rgb, expected[1].rgb)
    with pytest.raises(SceneError, match="not a frame"):
        list(animate(scene, frames=[FRAMES]))
    with pytest.raises(SceneError, match="no animation"):
        list(animate(room(None)))


def frame_files(folder):
    return sorted(p.name for p in folder.iterdir())


def test_writing_is_resumable(reference, tmp_path):
    scene = room(ORBIT)
    from clreflect.distributed import in_process

    out = tmp_path / "frames"
    first = write_animation(scene, out, engine=in_process(reference), progress=False)
    assert (first["rendered"], first["skipped"]) == (FRAMES, 0)
    names = [f"frame_{f:05d}.png" for f in range(FRAMES)]
    assert frame_files(out) == ["animation.json"] + names
    before = {n: (out / n).read_bytes() for n in names}
    (out / names[2]).unlink()
    again = write_animation(scene, out, engine=in_process(reference), progress=False)
    assert (again["rendered"], again["skipped"]) == (1, FRAMES - 1)
    assert {n: (out / n).read_bytes() for n in names} == before
    expected = single_renders(scene, reference)
    for n, single in zip(names, expected, strict=True):
        np.testing.assert_array_equal(np.asarray(PIL.Image.open(out / n)), single.srgb)


def test_an_interrupted_run_leaves_no_partial_frame_nor_video(reference, tmp_path, monkeypatch):
    from clreflect.distributed import in_process

    scene = room(ORBIT)
    out = tmp_path / "clip.gif"
    real_save = PIL.Image.Image.save
    calls = []

    def save_then_interrupt(self, fp, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            fp.write(b"\x89PNG half a frame")
            raise KeyboardInterrupt
        return real_save(self, fp, *args, **kwargs)

    monkeypatch.setattr(PIL.Image.Image, "save", save_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        write_animation(scene, out, engine=in_process(reference), progress=False)
    folder = tmp_path / "clip.gif.frames"
    assert frame_files(folder) == ["animation.json", "frame_00000.png", "frame_00001.png"]
    assert not out.exists()
    monkeypatch.setattr(PIL.Image.Image, "save", real_save)
    result = write_animation(scene, out, engine=in_process(reference), progress=False)
    assert (result["rendered"], result["skipped"]) == (FRAMES - 2, 2)
    gif = PIL.Image.open(out)
    assert gif.n_frames == FRAMES and gif.size == (32, 24)


def test_mp4_has_every_frame(reference, tmp_path):
    import imageio.v3 as iio

    from clreflect.distributed import in_process

    out = tmp_path / "clip.mp4"
    write_animation(room(ORBIT), out, engine=in_process(reference), progress=False)
    video = iio.imread(out)
    assert video.shape == (FRAMES, 24, 32, 3)
    single = single_renders(room(ORBIT), reference)
    # Lossy H.264: close to the frames, not equal.
    assert np.abs(video[1].astype(float) - single[1].srgb).mean() < 12


def test_exr_frames_hold_the_linear_image(reference, tmp_path):
    pytest.importorskip("OpenEXR")
    import OpenEXR

    from clreflect.distributed import in_process

    out = tmp_path / "frames"
    write_animation(room(ORBIT), out, engine=in_process(reference), frame_format="exr", progress=False)
    assert sorted(p.name for p in out.glob("frame_*.exr")) == [f"frame_{f:05d}.exr" for f in range(FRAMES)]
    with OpenEXR.File(str(out / "frame_00002.exr")) as f:
        channels = f.channels()
        rgb = np.stack([channels[c].pixels for c in "RGB"], -1) if "R" in channels else channels["RGB"].pixels
    single = single_renders(room(ORBIT), reference)[2]
    np.testing.assert_allclose(rgb.astype(np.float32), single.rgb, rtol=1e-3, atol=1e-3)  # half precision


def test_frames_of_another_scene_are_not_mixed_in(reference, tmp_path):
    from clreflect.distributed import in_process

    out = tmp_path / "frames"
    write_animation(room(ORBIT), out, engine=in_process(reference), progress=False)
    longer = room(Animation(frames=FRAMES + 1, camera=ORBIT.camera))
    with pytest.raises(SceneError, match="another scene or animation \\(frames differ\\)"):
        write_animation(longer, out, engine=in_process(reference), progress=False)


SCENE_FILE = """
name = "cli"
[camera]
position = [0, 1, 4]
target = [0, 0.5, 0]
width = 24
height = 16
[[objects]]
name = "ball"
primitive = "sphere"
radius = 0.5
segments = 12
rings = 6
[animation]
frames = 3
fps = 6
camera = { orbit = { target = [0, 0, 0], radius = 3, height = 0.5 } }
"""


def test_cli_writes_frames_and_resumes(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE_FILE)
    out = tmp_path / "out"
    assert main(["animate", str(scene), "-o", str(out), "--workers", "1"]) == 0
    assert "3 frames rendered (in-process (1 worker)), 0 already" in capsys.readouterr().out
    (out / "frame_00001.png").unlink()
    assert main(["animate", str(scene), "-o", str(out), "--workers", "1", "--format", "png"]) == 0
    assert "1 frames rendered" in capsys.readouterr().out
    assert len(list(out.glob("frame_*.png"))) == 3


@pytest.mark.parametrize(
    "edit, output, message",
    [
        (lambda s: s.replace("fps = 6", "fsp = 6"), "out", "animation.fsp: unknown key (did you mean 'fps'?)"),
        (lambda s: s.replace("fps = 6", "fps = 0"), "out", "animation.fps: must be in (0.0, 1000.0], got 0"),
        (lambda s: s.split("[animation]")[0], "out", "no [animation] table"),
        (
            lambda s: s.replace(
                "camera = { orbit = { target = [0, 0, 0], radius = 3, height = 0.5 } }",
                "camera = { keys = [{ frame = 0, fov_y = 40 }] }",
            ),
            "out",
            "animation.camera.keys: a path needs at least two keyframes, got 1",
        ),
        (lambda s: s, "clip.avi", "output must be a folder (of numbered frames) or end in .mp4 or .gif"),
        (lambda s: s, "missing/clip.gif", "does not exist"),
        (lambda s: s, "clip.mp4 --format npy", "a video is assembled from PNG frames"),
    ],
)
def test_cli_bad_input_one_line_nothing_written(tmp_path, capsys, edit, output, message):
    scene = tmp_path / "s.toml"
    scene.write_text(edit(SCENE_FILE))
    out, *rest = output.split()
    assert main(["animate", str(scene), "-o", str(tmp_path / out), "--workers", "1", *rest]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_cli_unreachable_scheduler_one_line_nothing_written(tmp_path, capsys, monkeypatch):
    import socket

    from clreflect import distributed

    monkeypatch.setattr(distributed, "CONNECT_TIMEOUT_S", 1)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE_FILE)
    code = main(["animate", str(scene), "-o", str(tmp_path / "clip.gif"), "--scheduler", f"tcp://127.0.0.1:{port}"])
    err = capsys.readouterr().err
    assert code == 3 and f"scheduler tcp://127.0.0.1:{port}: cannot connect" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    assert main(["animate", str(scene), "-o", str(tmp_path / "x"), "--scheduler", "tcp://a:1", "--workers", "2"]) == 2
    assert "not both" in capsys.readouterr().err


def test_frame_runs_cover_every_frame_once_in_order():
    from clreflect.animate import MAX_FRAMES_PER_TASK, frame_runs

    assert frame_runs([4, 5, 6], 1) == [(4,), (5,), (6,)]
    for count, workers in ((300, 2), (12, 2), (5, 8), (1000, 4)):
        numbers = list(range(count))
        runs = frame_runs(numbers, workers)
        assert [f for run in runs for f in run] == numbers
        assert max(map(len, runs)) <= MAX_FRAMES_PER_TASK
        assert len(runs) >= min(count, 4 * workers)
