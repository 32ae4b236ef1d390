"""Tests for clreflect.io.scenefile and the built-in default scene."""

import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from clreflect.io.scenefile import load_scene
from clreflect.scene.model import MAX_LIGHTS, Reflection, SceneError
from clreflect.scenes import default_scene_path, load_default_scene

CAMERA = """\
[camera]
position = [0, 1, 5]
target = [0, 0, 0]
"""
LIGHT = """\
[[lights]]
position = [0, 5, 0]
"""
CUBE_OBJ = """\
v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
"""


def scene_text(top="", camera="", light="", obj='primitive = "sphere"', tail=""):
    """A small valid scene with extra lines in each section."""
    return f"{top}\n{CAMERA}{camera}\n\n{LIGHT}{light}\n\n[[objects]]\n{obj}\n\n{tail}\n"


@pytest.fixture
def folder(tmp_path):
    """A scene folder with a texture, a mesh and assets the error cases refer to."""
    Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(tmp_path / "wood.png")
    Image.fromarray(np.full((4, 8, 3), 0, np.uint8)).save(tmp_path / "wide.png")
    (tmp_path / "tetra.obj").write_text(CUBE_OBJ)
    (tmp_path / "empty.obj").write_text("v 0 0 0\nv 1 0 0\n")
    return tmp_path


def write(folder, text, name="room.toml"):
    path = folder / name
    path.write_text(text)
    return path


def expect_error(path, pattern):
    """Load `path` and check the one SceneError starts with the file and matches `pattern`."""
    with pytest.raises(SceneError, match=f"^{re.escape(str(path))}: {pattern}") as info:
        load_scene(path)
    return str(info.value)


# ---- good scenes -------------------------------------------------------------------


def test_minimal_scene(folder):
    scene = load_scene(write(folder, scene_text()))
    assert scene.name == "room"
    assert scene.camera.position == (0, 1, 5) and scene.camera.width == 640
    assert scene.lights[0].color == (1, 1, 1)
    assert scene.ambient == (0, 0, 0)
    (obj,) = scene.objects
    assert obj.name == "sphere" and obj.reflection == Reflection()
    assert scene.environment is None


def test_every_field_is_read(folder):
    text = scene_text(
        top='name = "full"\nambient = [0.1, 0.2, 0.3]',
        camera="up = [0, 0, 1]\nfov_y = 45\nwidth = 320\nheight = 200\nnear = 0.5\nfar = 90",
        light="color = [2, 1, 0.5]",
        obj="""\
primitive = "torus"
name = "ring"
major_radius = 2.0
minor_radius = 0.5
segments = 12
sides = 6
position = [1, 2, 3]
rotation = [10, 20, 30]
scale = [1, 2, -1]
color = [0.5, 0.25, 1]
color_texture = { path = "wood.png", filter = "nearest", wrap = "clamp", color_space = "linear" }
emissive = [0.1, 0, 0]
specular = [0.3, 0.3, 0.3]
shininess = 12.5
specular_model = "blinn"
reflectivity = 0.25
cull = "none"
reflection = { method = "depth", cube_size = 128, radius = 3, box_min = [-1, -1, -1], box_max = [1, 1, 1], distance = 2.5 }
""",
    )
    scene = load_scene(write(folder, text))
    cam = scene.camera
    assert scene.name == "full" and scene.ambient == (0.1, 0.2, 0.3)
    assert (cam.up, cam.fov_y, cam.width, cam.height, cam.near, cam.far) == ((0, 0, 1), 45, 320, 200, 0.5, 90)
    assert scene.lights[0].color == (2, 1, 0.5)
    obj = scene.objects[0]
    assert (obj.name, obj.position, obj.rotation, obj.scale) == ("ring", (1, 2, 3), (10, 20, 30), (1, 2, -1))
    assert obj.mesh.num_tris == 2 * 12 * 6
    m = obj.material
    assert (m.color, m.emissive, m.specular, m.shininess) == ((0.5, 0.25, 1), (0.1, 0, 0), (0.3, 0.3, 0.3), 12.5)
    assert (m.specular_model, m.reflectivity, m.cull) == ("blinn", 0.25, "none")
    assert (m.color_texture.filter, m.color_texture.wrap) == ("nearest", "clamp")
    np.testing.assert_allclose(m.color_texture.texels, 200 / 255, rtol=1e-6)
    assert obj.reflection == Reflection("depth", 128, 3.0, (-1, -1, -1), (1, 1, 1), 2.5)


@pytest.mark.parametrize(
    "obj, tris",
    [
        ('primitive = "sphere"\nradius = 2\nsegments = 8\nrings = 4', 2 * 8 * 3),
        ('primitive = "box"\nsize = 2', 12),
        ('primitive = "box"\nsize = [1, 2, 3]', 12),
        ('primitive = "plane"\nsize = [1, 2]\nsubdivisions = 3', 18),
        ('primitive = "plane"\nsize = 4', 2),
        ('mesh = "tetra.obj"\nscale = 2', 4),
    ],
)
def test_primitives_and_meshes(folder, obj, tris):
    scene = load_scene(write(folder, scene_text(obj=obj)))
    assert scene.objects[0].mesh.num_tris == tris


def test_color_texture_defaults_color_to_white(folder):
    textured = load_scene(write(folder, scene_text(obj='primitive = "box"\ncolor_texture = "wood.png"')))
    assert textured.objects[0].material.color == (1, 1, 1)
    tinted = load_scene(
        write(folder, scene_text(obj='primitive = "box"\ncolor_texture = "wood.png"\ncolor = [1, 0, 0]'))
    )
    assert tinted.objects[0].material.color == (1, 0, 0)
    plain = load_scene(write(folder, scene_text(obj='primitive = "box"')))
    assert plain.objects[0].material.color == (0.8, 0.8, 0.8)


def test_emissive_texture_is_read(folder):
    scene = load_scene(write(folder, scene_text(obj='primitive = "plane"\nemissive_texture = "wood.png"')))
    assert scene.objects[0].material.emissive_texture.texels.shape == (4, 4, 3)


def test_relative_paths_resolve_against_the_scene_folder(folder, monkeypatch):
    scenes = folder / "scenes"
    (scenes / "assets").mkdir(parents=True)
    (scenes / "assets" / "tetra.obj").write_text(CUBE_OBJ)
    Image.fromarray(np.zeros((2, 2, 3), np.uint8)).save(scenes / "assets" / "t.png")
    Image.fromarray(np.zeros((6, 8, 3), np.uint8)).save(scenes / "sky.png")
    text = scene_text(
        obj='mesh = "assets/tetra.obj"\ncolor_texture = "assets/t.png"', tail='[environment]\ncross = "sky.png"'
    )
    write(scenes, text)
    elsewhere = folder / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    scene = load_scene(Path("..") / "scenes" / "room.toml")
    assert scene.objects[0].mesh.num_tris == 4
    assert Path(scene.objects[0].material.color_texture.name).resolve() == (scenes / "assets" / "t.png")
    assert scene.environment.faces.shape == (6, 2, 2, 3)


def test_absolute_paths_are_kept(folder, tmp_path_factory):
    other = tmp_path_factory.mktemp("other")
    (other / "abs.obj").write_text(CUBE_OBJ)
    scene = load_scene(write(folder, scene_text(obj=f'mesh = "{(other / "abs.obj").as_posix()}"')))
    assert scene.objects[0].mesh.name == str(other / "abs.obj")


def test_files_used_twice_are_loaded_once(folder):
    obj = 'mesh = "tetra.obj"\ncolor_texture = "wood.png"\n\n[[objects]]\nmesh = "./tetra.obj"\ncolor_texture = "wood.png"'
    a, b = load_scene(write(folder, scene_text(obj=obj))).objects
    assert a.mesh is b.mesh and a.material.color_texture is b.material.color_texture


def test_environment_faces(folder):
    for k in range(6):
        Image.fromarray(np.full((2, 2, 3), 40 * k, np.uint8)).save(folder / f"f{k}.png")
    faces = ", ".join(f'"f{k}.png"' for k in range(6))
    scene = load_scene(write(folder, scene_text(tail=f'[environment]\nfaces = [{faces}]\ncolor_space = "linear"')))
    np.testing.assert_allclose(scene.environment.faces[:, 0, 0, 0], np.arange(6) * 40 / 255, rtol=1e-6)


# ---- errors ----------------------------------------------------------------------------

ERRORS = [
    # unknown keys, with suggestions, at every level
    (dict(top="cmaera = 1"), r"cmaera: unknown key \(did you mean 'camera'\?\)$"),
    (dict(camera="fovy = 40"), r"camera\.fovy: unknown key \(did you mean 'fov_y'\?\)$"),
    (dict(light="colour = [1, 1, 1]"), r"lights\[0\]\.colour: unknown key \(did you mean 'color'\?\)$"),
    (
        dict(obj='primitive = "sphere"\ncolr = [1, 1, 1]'),
        r"objects\[0\]\.colr: unknown key \(did you mean 'color'\?\)$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflection = { methd = "box" }'),
        r"objects\[0\]\.reflection\.methd: unknown key \(did you mean 'method'\?\)$",
    ),
    (
        dict(obj='primitive = "sphere"\ncolor_texture = { path = "wood.png", warp = "clamp" }'),
        r"objects\[0\]\.color_texture\.warp: unknown key \(did you mean 'wrap'\?\)$",
    ),
    (dict(tail='[environment]\ncros = "sky.png"'), r"environment\.cros: unknown key \(did you mean 'cross'\?\)$"),
    (
        dict(obj='primitive = "sphere"\nsize = 1'),
        r"objects\[0\]\.size: not a field of primitive 'sphere' \(its fields: radius, segments, rings\)$",
    ),
    (dict(obj='mesh = "tetra.obj"\nradius = 1'), r"objects\[0\]\.radius: not a field of a mesh file$"),
    # wrong types and shapes
    (dict(obj='primitive = "sphere"\ncolor = [1, 2]'), r"objects\[0\]\.color: expected 3 numbers, got \[1, 2\]$"),
    (dict(obj='primitive = "sphere"\ncolor = "red"'), r"objects\[0\]\.color: expected 3 numbers, got 'red'$"),
    (
        dict(obj='primitive = "sphere"\nposition = [0, "1", 0]'),
        r"objects\[0\]\.position: expected 3 numbers, got \[0, '1', 0\]$",
    ),
    (
        dict(obj='primitive = "sphere"\nscale = [1, 2]'),
        r"objects\[0\]\.scale: expected a number or 3 numbers, got \[1, 2\]$",
    ),
    (dict(obj='primitive = "sphere"\nradius = "big"'), r"objects\[0\]\.radius: expected a number, got 'big'$"),
    (dict(obj='primitive = "sphere"\nshininess = true'), r"objects\[0\]\.shininess: expected a number, got True$"),
    (dict(obj='primitive = "sphere"\nsegments = 8.5'), r"objects\[0\]\.segments: expected an integer, got 8\.5$"),
    (dict(obj='primitive = "sphere"\nname = 3'), r"objects\[0\]\.name: expected a string, got 3$"),
    (dict(camera="width = 640.0"), r"camera\.width: expected an integer, got 640\.0$"),
    (
        dict(obj='primitive = "sphere"\ncolor_texture = 3'),
        r"objects\[0\]\.color_texture: expected a file name or a table, got 3$",
    ),
    # NaN and Inf
    (
        dict(obj='primitive = "sphere"\nposition = [nan, 0, 0]'),
        r"objects\[0\]\.position: values must be finite, got \[nan, 0, 0\]$",
    ),
    (dict(camera="fov_y = inf"), r"camera\.fov_y: must be finite, got inf$"),
    (dict(obj='primitive = "sphere"\nradius = -inf'), r"objects\[0\]\.radius: must be finite, got -inf$"),
    (dict(top="ambient = [0, nan, 0]"), r"ambient: values must be finite, got \[0, nan, 0\]$"),
    # ranges
    (dict(camera="width = 0"), r"camera\.width: must be in \[1, 8192\], got 0$"),
    (dict(camera="height = -5"), r"camera\.height: must be in \[1, 8192\], got -5$"),
    (dict(camera="fov_y = 180"), r"camera\.fov_y: must be in \(0\.0, 180\.0\), got 180$"),
    (dict(camera="fov_y = 0"), r"camera\.fov_y: must be in \(0\.0, 180\.0\), got 0$"),
    (dict(camera="near = -1"), r"camera\.near: must be in \(0\.0, inf\], got -1$"),
    (dict(camera="near = 2\nfar = 1"), r"camera\.far: must be in \(2\.0, inf\], got 1$"),
    (dict(camera="up = [0, -1, -5]"), r"camera\.up: \(0\.0, -1\.0, -5\.0\) is parallel to the view direction$"),
    (dict(obj='primitive = "sphere"\nradius = 0'), r"objects\[0\]\.radius: must be in \(0\.0, inf\], got 0$"),
    (dict(obj='primitive = "sphere"\nradius = -1'), r"objects\[0\]\.radius: must be in \(0\.0, inf\], got -1$"),
    (dict(obj='primitive = "sphere"\nrings = 1'), r"objects\[0\]\.rings: must be in \[2, 4096\], got 1$"),
    (dict(obj='primitive = "box"\nsize = [1, 0, 1]'), r"objects\[0\]\.size: must be in \(0\.0, inf\], got 0$"),
    (dict(obj='primitive = "plane"\nsize = -2'), r"objects\[0\]\.size: must be in \(0\.0, inf\], got -2$"),
    (dict(obj='primitive = "plane"\nsubdivisions = 0'), r"objects\[0\]\.subdivisions: must be in \[1, 4096\], got 0$"),
    (
        dict(obj='primitive = "torus"\nmajor_radius = 1\nminor_radius = 2'),
        r"objects\[0\]\.minor_radius: must be less than major_radius 1\.0, got 2$",
    ),
    (
        dict(obj='primitive = "sphere"\nscale = 0'),
        r"objects\[0\]\.scale: must be non-zero on every axis, got \(0\.0, 0\.0, 0\.0\)$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflectivity = 1.5'),
        r"objects\[0\]\.reflectivity: must be in \[0\.0, 1\.0\], got 1\.5$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflectivity = -0.1'),
        r"objects\[0\]\.reflectivity: must be in \[0\.0, 1\.0\], got -0\.1$",
    ),
    (
        dict(obj='primitive = "sphere"\nshininess = -1'),
        r"objects\[0\]\.shininess: must be in \[0\.0, 10000\.0\], got -1$",
    ),
    (
        dict(obj='primitive = "sphere"\ncolor = [1, -1, 0]'),
        r"objects\[0\]\.color: values must be >= 0, got \[1, -1, 0\]$",
    ),
    (dict(light="color = [-1, 0, 0]"), r"lights\[0\]\.color: values must be >= 0, got \[-1, 0, 0\]$"),
    (dict(top="ambient = [-0.1, 0, 0]"), r"ambient: values must be >= 0, got \[-0\.1, 0, 0\]$"),
    # choices
    (
        dict(obj='primitive = "sphre"'),
        r"objects\[0\]\.primitive: must be one of 'sphere', 'box', 'plane', 'torus', got 'sphre' \(did you mean 'sphere'\?\)$",
    ),
    (
        dict(obj='primitive = "sphere"\nspecular_model = "blin"'),
        r"objects\[0\]\.specular_model: must be one of 'phong', 'blinn', got 'blin' \(did you mean 'blinn'\?\)$",
    ),
    (
        dict(obj='primitive = "sphere"\ncull = "front"'),
        r"objects\[0\]\.cull: must be one of 'back', 'none', got 'front'$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflection = { method = "bx" }'),
        r"objects\[0\]\.reflection\.method: must be one of .*got 'bx' \(did you mean 'box'\?\)$",
    ),
    # reflection
    (
        dict(obj='primitive = "sphere"\nreflection = { cube_size = 0 }'),
        r"objects\[0\]\.reflection\.cube_size: must be in \[1, 4096\], got 0$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflection = { cube_size = 64.5 }'),
        r"objects\[0\]\.reflection\.cube_size: expected an integer, got 64\.5$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflection = { cube_size = "big" }'),
        r"objects\[0\]\.reflection\.cube_size: expected an integer, got 'big'$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflection = { radius = 0 }'),
        r"objects\[0\]\.reflection\.radius: must be in \(0\.0, inf\], got 0$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflection = { distance = nan }'),
        r"objects\[0\]\.reflection\.distance: must be finite, got nan$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflection = { box_min = [0, 0, 0] }'),
        r"objects\[0\]\.reflection: give both box_min and box_max, or neither$",
    ),
    (
        dict(obj='primitive = "sphere"\nreflection = { box_min = [0, 0, 0], box_max = [1, 0, 1] }'),
        r"objects\[0\]\.reflection: box_min \(0\.0, 0\.0, 0\.0\) must be below box_max \(1\.0, 0\.0, 1\.0\) on every axis$",
    ),
    (dict(obj='primitive = "sphere"\nreflection = "box"'), r"objects\[0\]\.reflection: expected a table, got 'box'$"),
    # structure
    (
        dict(obj='primitive = "sphere"\nmesh = "tetra.obj"'),
        r"objects\[0\]: give exactly one of 'mesh' \(a file\) or 'primitive' \('sphere', 'box', 'plane', 'torus'\)$",
    ),
    (dict(obj='name = "nothing"'), r"objects\[0\]: give exactly one of 'mesh'"),
    (
        dict(obj='primitive = "plane"\nemissive = [1, 1, 1]\nemissive_texture = "wood.png"'),
        r"objects\[0\]: give 'emissive' or 'emissive_texture', not both$",
    ),
    (dict(tail='[environment]\ncross = "wide.png"'), r"environment\.cross: .*wide\.png is 8x4, expected a 4:3"),
    # files
    (dict(obj='mesh = "nothere.obj"'), r"objects\[0\]\.mesh: .*nothere\.obj: mesh file not found$"),
    (dict(obj='mesh = "empty.obj"'), r"objects\[0\]\.mesh: .*empty\.obj: mesh has no faces$"),
    (dict(obj='mesh = "wood.png"'), r"objects\[0\]\.mesh: .*wood\.png: cannot read mesh: "),
    (dict(obj='mesh = ""'), r"objects\[0\]\.mesh: expected a file name, got ''$"),
    (
        dict(obj='primitive = "box"\ncolor_texture = "nothere.png"'),
        r"objects\[0\]\.color_texture: image file not found: .*nothere\.png$",
    ),
    (
        dict(obj='primitive = "box"\nemissive_texture = { path = "tetra.obj" }'),
        r"objects\[0\]\.emissive_texture: cannot read image .*tetra\.obj",
    ),
]


@pytest.mark.parametrize("parts, pattern", ERRORS)
def test_errors_name_file_field_and_value(folder, parts, pattern):
    expect_error(write(folder, scene_text(**parts)), pattern)


def test_errors_in_the_second_object_say_which(folder):
    text = scene_text(obj='primitive = "box"\n\n[[objects]]\nprimitive = "sphere"\ncolor = [1, 2]')
    message = expect_error(write(folder, text), r"objects\[1\]\.color: expected 3 numbers, got \[1, 2\]$")
    assert message == f"{folder / 'room.toml'}: objects[1].color: expected 3 numbers, got [1, 2]"


def test_malformed_toml_reports_the_line(folder):
    path = write(folder, 'name = "x"\n[camera]\nposition = [0, 1,\ntarget = 3\n')
    expect_error(path, r"invalid TOML: .*\(at line \d+, column \d+\)$")
    path = write(folder, 'name = "x"\nname = "y"\n')
    expect_error(path, r"invalid TOML: .*\(at line 2, column \d+\)$")


def test_missing_sections_and_keys(folder):
    expect_error(
        write(folder, f"{LIGHT}\n[[objects]]\nprimitive = 'box'\n"), r"top level: missing required key 'camera'$"
    )
    expect_error(
        write(folder, "[camera]\ntarget = [0, 0, 0]\n[[objects]]\nprimitive = 'box'\n"),
        r"camera: missing required key 'position'$",
    )
    expect_error(write(folder, f"{CAMERA}\n{LIGHT}"), r"scene has no objects$")
    expect_error(write(folder, f"objects = [1]\n{CAMERA}"), r"objects\[0\]: expected a table, got 1$")
    expect_error(
        write(folder, scene_text(light="").replace("[[lights]]", "[lights]")),
        r"lights: expected an array of tables \(\[\[lights\]\]\), got a single table$",
    )


def test_too_many_lights(folder):
    lights = "".join(LIGHT for _ in range(MAX_LIGHTS + 1))
    expect_error(
        write(folder, f"{CAMERA}\n{lights}\n[[objects]]\nprimitive = 'box'\n"),
        rf"lights: at most {MAX_LIGHTS} lights, got {MAX_LIGHTS + 1}$",
    )


def test_scene_file_itself_missing_or_unreadable(folder):
    expect_error(folder / "nothere.toml", "scene file not found$")
    expect_error(folder, "scene file is a directory, not a regular file$")
    (folder / "latin1.toml").write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    expect_error(folder / "latin1.toml", r"not UTF-8 text")


# ---- the default scene ----------------------------------------------------------


def test_default_scene_loads_as_described():
    scene = load_default_scene()
    assert default_scene_path().name == "default.toml" and default_scene_path().is_file()
    cam = scene.camera
    assert (cam.width, cam.height, cam.fov_y) == (640, 480, 60)
    assert scene.ambient == (0.1, 0.1, 0.1) and len(scene.lights) == 1
    by_name = {o.name: o for o in scene.objects}
    ball = by_name["mirror_ball"]
    assert ball.material.reflectivity == 0.6 and ball.reflection.method == "box"
    assert by_name["torus"].material.specular_model == "blinn"
    assert by_name["crate"].material.reflectivity == 0 and by_name["crate"].material.specular == (0, 0, 0)
    assert any(o.material.emissive_texture is not None for o in scene.objects)
    walls = [by_name[n] for n in ("wall_back", "wall_front", "wall_left", "wall_right")]
    assert all(w.material.color_texture is walls[0].material.color_texture for w in walls)


def test_default_room_faces_inwards_and_encloses_everything():
    scene = load_default_scene()
    lo, hi = scene.bounds()
    np.testing.assert_allclose(lo, [-4, 0, -4], atol=1e-6)
    np.testing.assert_allclose(hi, [4, 4, 4], atol=1e-6)
    centre = (lo + hi) / 2
    room = [o for o in scene.objects if o.mesh.name == "plane"]
    assert len(room) >= 6
    for o in room:
        assert o.material.cull == "back"
        normals = o.world_normals()
        assert np.ptp(normals, axis=0).max() < 1e-6
        assert np.dot(normals[0], centre - np.asarray(o.position)) > 0, o.name
        # Front faces are CCW seen from the room: the winding agrees with the normal.
        p = o.world_positions()
        f = o.mesh.faces[0]
        assert np.dot(np.cross(p[f[1]] - p[f[0]], p[f[2]] - p[f[0]]), normals[0]) > 0, o.name
    assert np.all(np.abs(np.subtract(scene.camera.position, centre)) < hi - centre)
    for light in scene.lights:
        assert np.all((lo < light.position) & (light.position < hi))


def test_default_wall_textures_are_upright():
    # On each wall, texture v must grow with world height so bricks stand upright.
    scene = load_default_scene()
    for o in scene.objects:
        if o.name.startswith("wall_"):
            y = o.world_positions()[:, 1]
            assert np.corrcoef(y, o.mesh.uvs[:, 1])[0, 1] > 0.99, o.name


def test_default_scene_textures_are_small_pngs():
    pngs = sorted(default_scene_path().parent.glob("*.png"))
    assert len(pngs) >= 4
    for png in pngs:
        assert png.stat().st_size < 30_000, png.name


def test_cube_filter_is_read_and_checked(folder):
    assert load_scene(write(folder, scene_text())).cube_filter is None
    for name in ("bilinear", "nearest", "trilinear"):
        assert load_scene(write(folder, scene_text(top=f'cube_filter = "{name}"'))).cube_filter == name
    path = write(folder, scene_text(top='cube_filter = "mipmap"'))
    expect_error(path, r"cube_filter: must be one of 'bilinear', 'nearest', 'trilinear', got 'mipmap'")


def test_texture_filter_is_read_and_checked(folder):
    assert load_scene(write(folder, scene_text())).texture_filter is None
    for name in ("bilinear", "trilinear", "anisotropic"):
        assert load_scene(write(folder, scene_text(top=f'texture_filter = "{name}"'))).texture_filter == name
    path = write(folder, scene_text(top='texture_filter = "mipmap"'))
    expect_error(path, r"texture_filter: must be one of 'bilinear', 'trilinear', 'anisotropic', got 'mipmap'")


def test_samples_are_read_and_checked(folder):
    assert load_scene(write(folder, scene_text())).samples is None
    assert load_scene(write(folder, scene_text(top="samples = 8"))).samples == 8
    expect_error(write(folder, scene_text(top="samples = 2")), r"samples: must be 1, 4 or 8, got 2")
