"""Hard input: meshes with degenerate, non-manifold and unreferenced parts, NaN in files,
truncated images, unsupported devices, atomic output, and a fuzz test of scene files that
accepts only a clear SceneError or a correct render."""

import dataclasses
import random
import re

import numpy as np
import pytest
from PIL import Image as PILImage

from clreflect import Camera, Object, Scene, cli
from clreflect import image as image_mod
from clreflect.host.device import DeviceError
from clreflect.image import Image
from clreflect.io.loaders import load_mesh, load_texture
from clreflect.io.scenefile import load_scene
from clreflect.render import Renderer
from clreflect.scene.model import Mesh, SceneError

QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
CAMERA = Camera((0.5, 0.5, 3), (0.5, 0.5, 0), width=32, height=24, fov_y=40)


def obj(tmp_path, text, name="m.obj"):
    path = tmp_path / name
    path.write_text(text)
    return path


def coverage(renderer, mesh):
    return renderer.render(Scene(CAMERA, (Object(mesh),))).tri_id >= 0


def test01_degenerate_faces_cover_nothing_and_an_all_degenerate_mesh_is_refused(renderer, tmp_path):
    good = load_mesh(obj(tmp_path, QUAD + "f 1 2 3\nf 1 3 4\n", "good.obj"))
    # Two extra faces: a repeated vertex and three collinear points.
    mixed = load_mesh(obj(tmp_path, QUAD + "v 2 0 0\nf 1 2 3\nf 1 3 4\nf 1 1 2\nf 1 2 5\n", "mixed.obj"))
    assert mixed.num_tris == 4
    assert (coverage(renderer, mixed) == coverage(renderer, good)).all()
    path = obj(tmp_path, QUAD + "f 1 1 2\nf 1 2 2\n", "flat.obj")
    with pytest.raises(SceneError, match=f"^{re.escape(str(path))}: all 2 faces are degenerate \\(zero area\\)$"):
        load_mesh(path)


def test02_non_manifold_and_unreferenced_vertices_render(renderer, tmp_path):
    # Three triangles share the edge 1-3 (a fin), and vertices 6 and 7 are used by no face.
    text = QUAD + "v 0.5 0.5 -1\nv 9 9 9\nv -9 -9 -9\nf 1 2 3\nf 1 3 4\nf 1 3 5\n"
    mesh = load_mesh(obj(tmp_path, text))
    assert len(mesh.positions) == 5 and np.isfinite(mesh.normals).all()  # trimesh drops unused ones
    image = renderer.render(Scene(CAMERA, (Object(mesh),)))
    assert np.isfinite(image.rgb).all() and (image.tri_id >= 0).sum() > 50
    # Built in code, unreferenced vertices stay and change nothing.
    extra = Mesh(
        np.r_[mesh.positions, [[9, 9, 9], [-9, -9, -9]]],
        np.r_[mesh.normals, [[0, 0, 1]] * 2],
        np.zeros((7, 2)),
        mesh.faces,
        "extra",
    )
    again = renderer.render(Scene(CAMERA, (Object(extra),)))
    assert (again.tri_id == image.tri_id).all()


def test03_nan_in_a_mesh_file_names_the_file(tmp_path):
    path = obj(tmp_path, "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError, match=f"^{re.escape(str(path))}.*(NaN|nan)"):
        load_mesh(path)


def test04_truncated_image_names_the_field_and_file(tmp_path):
    PILImage.fromarray(np.zeros((64, 64, 3), np.uint8) + 77).save(tmp_path / "t.png")
    data = (tmp_path / "t.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(SceneError, match=r"^objects\[0\]\.color_texture: cannot read image .*cut\.png"):
        load_texture("cut.png", tmp_path, "objects[0].color_texture")


def test05_unsupported_device_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(DeviceError, match=r"device 'no-such-fpga': no OpenCL device matches; available: "):
        Renderer(device="no-such-fpga")
    assert cli.main(["render", "-o", str(tmp_path / "x.png"), "--device", "no-such-fpga"]) == 3
    assert "no-such-fpga" in capsys.readouterr().err and not list(tmp_path.iterdir())


def test06_failed_save_leaves_nothing_behind(tmp_path, monkeypatch):
    image = Image(rgb=np.zeros((4, 4, 3), np.float32), srgb=np.zeros((4, 4, 3), np.uint8))
    (tmp_path / "old.png").write_bytes(b"previous image")

    def half_written(self, f, **kwargs):
        f.write(b"\x89PNG partial")
        raise OSError("disk full")

    monkeypatch.setattr(PILImage.Image, "save", half_written)
    for name in ("new.png", "old.png"):
        with pytest.raises(OSError, match="disk full"):
            image.save(tmp_path / name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.png"]
    assert (tmp_path / "old.png").read_bytes() == b"previous image"
    monkeypatch.setattr(image_mod.np, "save", lambda f, a: (f.write(b"NUMPY"), 1 / 0))
    with pytest.raises(ZeroDivisionError):
        image.save(tmp_path / "new.npy")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.png"]


def test06b_saved_files_get_the_usual_mode(tmp_path):
    """The atomic save's temporary file is owner-only; the saved image is not."""
    import os

    image = Image(rgb=np.zeros((4, 4, 3), np.float32), srgb=np.zeros((4, 4, 3), np.uint8))
    umask = os.umask(0o022)
    try:
        for name in ("a.png", "a.npy"):
            assert (image.save(tmp_path / name).stat().st_mode & 0o777) == 0o644
    finally:
        os.umask(umask)


# ---- fuzzing ---------------------------------------------------------------------------

SEED_SCENE = """\
name = "fuzz"
ambient = [0.1, 0.1, 0.1]

[camera]
position = [0, 1.5, 4]
target = [0, 0.5, 0]
fov_y = 60
width = 24
height = 16

[[lights]]
position = [0, 3, 2]
color = [1, 1, 1]

[[objects]]
primitive = "sphere"
radius = 0.7
segments = 12
rings = 6
position = [0, 0.7, 0]
reflectivity = 0.5
reflection = { method = "box", cube_size = 8 }

[[objects]]
mesh = "tri.obj"
color_texture = { path = "tex.png", filter = "nearest" }
scale = 2

[[objects]]
primitive = "plane"
size = [6, 6]
color = [0.5, 0.6, 0.7]
"""
TOKENS = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e309",
    "1.5",
    "4097",
    '"x"',
    "true",
    "[]",
    "[1, 2]",
    "{}",
    '"tri.obj"',
    '"tex.png"',
    '"nothere.png"',
    '"depth"',
    '"sphere"',
    "[0, 0, 0]",
    "-0.0",
]


def mutate(text: str, rng: random.Random) -> str:
    lines = text.splitlines()
    kind = rng.randrange(7)
    if kind == 0:  # replace a value
        i = rng.randrange(len(lines))
        if "=" in lines[i]:
            lines[i] = lines[i].split("=")[0] + "= " + rng.choice(TOKENS)
    elif kind == 1:  # replace one number
        numbers = list(re.finditer(r"-?\d+(\.\d+)?", text))
        if numbers:
            m = rng.choice(numbers)
            return text[: m.start()] + rng.choice(TOKENS) + text[m.end() :]
    elif kind == 2:  # misspell a key
        i = rng.randrange(len(lines))
        key = lines[i].split("=")[0].strip()
        if key and "=" in lines[i] and len(key) > 2:
            j = rng.randrange(len(key))
            lines[i] = key[:j] + key[j + 1 :] + " =" + lines[i].split("=", 1)[1]
    elif kind == 3:  # drop or duplicate a line
        i = rng.randrange(len(lines))
        lines[i : i + 1] = [] if rng.random() < 0.5 else [lines[i], lines[i]]
    elif kind == 4:  # random bytes somewhere
        i = rng.randrange(len(text))
        return text[:i] + "".join(chr(rng.randrange(32, 127)) for _ in range(rng.randrange(1, 5))) + text[i:]
    elif kind == 5:  # truncate
        return text[: rng.randrange(len(text))]
    else:  # swap two lines
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    return "\n".join(lines) + "\n"


def test07_fuzzed_scene_files_give_a_clear_error_or_a_correct_render(renderer, tmp_path):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    PILImage.fromarray(np.full((4, 4, 3), 120, np.uint8)).save(tmp_path / "tex.png")
    rng = random.Random(6)
    path = tmp_path / "fuzz.toml"
    outcomes = {"error": 0, "render": 0}
    for case in range(150):
        text = SEED_SCENE
        for _ in range(rng.randrange(1, 4)):
            text = mutate(text, rng)
        if case % 15 == 0:
            text = "".join(chr(rng.randrange(1, 256)) for _ in range(rng.randrange(200)))
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        try:
            scene = load_scene(path)
        except SceneError as exc:
            message = str(exc)
            assert message.startswith(f"{path}: ") and "\n" not in message.strip(), message
            outcomes["error"] += 1
            continue
        cam = scene.camera
        if cam.width * cam.height > 64 * 64:  # a fuzzed size; the render itself is what we test
            scene = dataclasses.replace(scene, camera=dataclasses.replace(cam, width=24, height=16))
        image = renderer.render(scene)
        assert np.isfinite(image.rgb).all() and image.rgb.min() >= 0
        outcomes["render"] += 1
    assert outcomes["error"] > 30 and outcomes["render"] > 10, outcomes


def test_too_many_reflectors_is_a_clear_error():
    import clreflect
    from clreflect.scene import primitives
    from clreflect.scene.model import MAX_REFLECTORS

    ball = primitives.sphere(0.1, 8, 4)
    mirrors = tuple(
        clreflect.Object(ball, clreflect.Material(reflectivity=0.5), position=(i, 0, 0))
        for i in range(MAX_REFLECTORS + 1)
    )
    with pytest.raises(clreflect.SceneError, match=f"at most {MAX_REFLECTORS} objects with reflectivity"):
        clreflect.Scene(clreflect.Camera(), mirrors)
