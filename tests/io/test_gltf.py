"""glTF 2.0 scenes: files written here with trimesh (plus the camera and KHR_lights_punctual
entries trimesh does not write), read back as Scenes and rendered against the TOML scene
they were exported from."""

import dataclasses
import json
import math

import numpy as np
import pytest
import trimesh
from PIL import Image as PILImage
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial

from clreflect import Renderer
from clreflect.io.gltf import MIN_REFLECTIVITY, load_gltf, phong_material, read_gltf
from clreflect.io.scenefile import load_scene
from clreflect.scene.model import SceneError

TEXTURE = np.array([[[200, 30, 30], [30, 200, 30]], [[30, 30, 200], [220, 220, 40]]], np.uint8)

# Materials the PBR rule maps exactly: metallic 0 and roughness 1 give color = base,
# specular 0, shininess 1, Blinn; base colours in 1/255 steps (trimesh keeps them as bytes).
SCENE = """
ambient = [0.05, 0.05, 0.05]
[camera]
position = [0.5, 1.5, 5]
target = [0, 0.3, 0]
fov_y = 50
width = 64
height = 48
[[lights]]
position = [2, 4, 3]
color = [0.9, 0.8, 0.7]
[[lights]]
position = [-3, 2, 1]
color = [0.3, 0.3, 0.4]
[[objects]]
name = "crate"
primitive = "box"
size = [1, 0.6, 0.8]
position = [-1, 0.3, 0]
rotation = [0, 30, 10]
scale = [1, 1.5, 1]
color_texture = "tex.png"
specular_model = "blinn"
shininess = 1
[[objects]]
name = "ball"
primitive = "sphere"
radius = 0.6
position = [0.8, 0.6, 0]
color = [0.2, 0.4, 0.6]
specular_model = "blinn"
shininess = 1
[[objects]]
name = "floor"
primitive = "plane"
size = [6, 6]
color = [0.6, 0.6, 0.6]
emissive = [0.1, 0.0, 0.05]
specular_model = "blinn"
shininess = 1
"""


def _k255(rgb):
    return [round(255 * c) / 255 for c in rgb]


def export_gltf(scene, path, light_intensity=1.0):
    """Writes `scene` as glTF with trimesh: one node per object (its world_from_model), PBR
    materials for metallic 0 / roughness 1; then adds the camera and the point lights."""
    graph = trimesh.Scene()
    for obj in scene.objects:
        m = obj.material
        texture = None
        if m.color_texture is not None:
            texture = PILImage.fromarray(TEXTURE)
        pbr = PBRMaterial(
            name=obj.name,
            baseColorFactor=list(m.color) + [1.0],
            metallicFactor=0.0,
            roughnessFactor=1.0,
            emissiveFactor=list(m.emissive),
            baseColorTexture=texture,
        )
        mesh = trimesh.Trimesh(
            obj.mesh.positions,
            obj.mesh.faces,
            vertex_normals=obj.mesh.normals,
            visual=TextureVisuals(uv=obj.mesh.uvs, material=pbr),
            process=False,
        )
        graph.add_geometry(mesh, node_name=obj.name, geom_name=f"{obj.name}_mesh", transform=obj.world_from_model)
    graph.export(str(path), include_normals=True)
    edit_json(path, lambda header: _add_camera_and_lights(header, scene, light_intensity))
    return path


def edit_json(path, edit):
    """Applies `edit` to the JSON of a .gltf file, or of a .glb file's JSON chunk."""
    if path.suffix == ".gltf":
        header = json.loads(path.read_text())
        edit(header)
        path.write_text(json.dumps(header))
        return
    data = path.read_bytes()
    length = int.from_bytes(data[12:16], "little")
    header = json.loads(data[20 : 20 + length])
    edit(header)
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 4)  # chunks are 4-byte aligned
    rest = data[20 + length :]
    path.write_bytes(
        data[:8]
        + (20 + len(text) + len(rest)).to_bytes(4, "little")
        + len(text).to_bytes(4, "little")
        + data[16:20]
        + text
        + rest
    )


def _add_camera_and_lights(header, scene, light_intensity):
    cam = scene.camera
    header["cameras"] = [
        {
            "type": "perspective",
            "name": "main",
            "perspective": {
                "yfov": math.radians(cam.fov_y),
                "aspectRatio": cam.width / cam.height,
                "znear": cam.near,
                "zfar": cam.far,
            },
        }
    ]
    nodes = header["nodes"]
    nodes.append({"name": "camera_node", "camera": 0, "matrix": list(np.asarray(cam.world_from_view).T.reshape(-1))})
    lights = []
    for i, light in enumerate(scene.lights):
        lights.append(
            {"type": "point", "color": [c / light_intensity for c in light.color], "intensity": light_intensity}
        )
        nodes.append(
            {
                "name": f"light{i}",
                "translation": list(light.position),
                "extensions": {"KHR_lights_punctual": {"light": i}},
            }
        )
    header["extensions"] = {"KHR_lights_punctual": {"lights": lights}}
    header["extensionsUsed"] = ["KHR_lights_punctual"]
    header["scenes"][0]["nodes"] += list(range(len(nodes) - 1 - len(lights), len(nodes)))


@pytest.fixture(scope="module")
def renderer():
    return Renderer()


@pytest.fixture()
def toml_scene(tmp_path):
    PILImage.fromarray(TEXTURE).save(tmp_path / "tex.png")
    text = SCENE.replace("color = [0.2, 0.4, 0.6]", f"color = {_k255([0.2, 0.4, 0.6])}").replace(
        "color = [0.6, 0.6, 0.6]", f"color = {_k255([0.6, 0.6, 0.6])}"
    )
    (tmp_path / "scene.toml").write_text(text)
    return load_scene(tmp_path / "scene.toml")


def _same_image(a, b):
    """The two renders agree but for float rounding along edges (the glTF's world-space vertices
    are transformed on the host in float64, the TOML's on the device in float32)."""
    diff = np.abs(a.rgb - b.rgb).max(axis=2)
    assert (diff > 2 / 255).mean() < 0.01, f"{(diff > 2 / 255).sum()} pixels differ"
    assert np.abs(a.rgb - b.rgb).mean() < 2e-3


def test01_exported_scene_renders_the_same_image(tmp_path, toml_scene, renderer):
    scene = load_gltf(export_gltf(toml_scene, tmp_path / "scene.gltf"), width=64)
    assert [o.name for o in scene.objects] == ["crate", "ball", "floor"]
    assert scene.camera.width == 64 and scene.camera.height == 48
    assert np.allclose(scene.camera.position, toml_scene.camera.position)
    assert np.allclose(scene.camera.world_from_view, toml_scene.camera.world_from_view)
    assert scene.ambient == (0.0, 0.0, 0.0)  # glTF has no ambient light; a scene file including it may set one
    assert np.allclose([light.position for light in scene.lights], [light.position for light in toml_scene.lights])
    assert np.allclose([light.color for light in scene.lights], [light.color for light in toml_scene.lights])
    for mine, theirs in zip(scene.objects, toml_scene.objects, strict=True):
        assert np.allclose(mine.world_positions(), theirs.world_positions(), atol=1e-5)
        assert np.allclose(mine.material.color, theirs.material.color)
        assert np.allclose(mine.material.emissive, theirs.material.emissive)
        assert mine.material.specular == (0.0, 0.0, 0.0) and mine.material.shininess == 1.0
    assert np.array_equal(
        scene.objects[0].material.color_texture.texels, toml_scene.objects[0].material.color_texture.texels
    )
    _same_image(renderer.render(dataclasses.replace(scene, ambient=toml_scene.ambient)), renderer.render(toml_scene))


def test02_glb_and_light_intensity(tmp_path, toml_scene, renderer):
    """A .glb (the camera and lights added to its JSON chunk) loads like the .gltf, and a
    light's colour is color x intensity."""
    glb = export_gltf(toml_scene, tmp_path / "scene.glb", light_intensity=4.0)
    scene = load_scene(glb)  # load_scene dispatches on the suffix
    assert scene.camera.width == 640 and scene.camera.height == 480
    assert np.allclose([light.color for light in scene.lights], [light.color for light in toml_scene.lights])
    small = dataclasses.replace(load_gltf(glb, width=64), ambient=toml_scene.ambient)
    _same_image(renderer.render(small), renderer.render(toml_scene))


def test03_include_with_overrides_renders_the_toml_scene(tmp_path, toml_scene, renderer):
    """A scene file including the glTF, turning the ball into a sphere-proxy mirror and adding a
    light, renders what the same TOML scene renders."""
    export_gltf(toml_scene, tmp_path / "scene.gltf")
    mirror = 'reflectivity = 0.7\nreflection = { method = "sphere", cube_size = 32 }\n'
    extra_light = "[[lights]]\nposition = [0, 5, 0]\ncolor = [0.2, 0.2, 0.2]\n"
    (tmp_path / "mirror.toml").write_text(
        (tmp_path / "scene.toml").read_text().replace('name = "ball"\n', 'name = "ball"\n' + mirror) + extra_light
    )
    (tmp_path / "include.toml").write_text(
        'include = { path = "scene.gltf", width = 64 }\nambient = [0.05, 0.05, 0.05]\n'
        + extra_light
        + "[overrides.ball]\n"
        + mirror
        + '[overrides.floor]\ncull = "none"\nemissive = [0.1, 0.0, 0.05]\n'
    )
    included = load_scene(tmp_path / "include.toml")
    reference = load_scene(tmp_path / "mirror.toml")
    assert len(included.lights) == 3 and included.objects[1].material.reflectivity == 0.7
    assert included.objects[1].reflection.method == "sphere" and included.objects[2].material.cull == "none"
    _same_image(renderer.render(included), renderer.render(reference))


def _write_pbr(tmp_path, base, metallic, roughness, emissive=(0, 0, 0), double_sided=False, extra=None):
    pbr = PBRMaterial(
        baseColorFactor=list(base) + [1.0],
        metallicFactor=metallic,
        roughnessFactor=roughness,
        emissiveFactor=list(emissive),
        doubleSided=double_sided,
    )
    box = trimesh.creation.box()
    box.visual = TextureVisuals(uv=np.zeros((len(box.vertices), 2)), material=pbr)
    graph = trimesh.Scene()
    graph.add_geometry(box, node_name="thing", geom_name="thing_mesh")
    path = tmp_path / "pbr.gltf"
    graph.export(str(path))
    if extra:
        edit_json(path, extra)
    return path


@pytest.mark.parametrize(
    "base, metallic, roughness",
    [((1.0, 0.2, 0.2), 0.0, 0.5), ((0.8, 0.6, 0.2), 1.0, 0.1), ((0.4, 0.4, 0.4), 0.5, 0.0), ((1, 1, 1), 1.0, 1.0)],
)
def test04_pbr_to_phong_rule(tmp_path, base, metallic, roughness):
    """The documented rule, computed here from the formulas, on factors read back from a file."""
    base = np.array(_k255(base))
    material = read_gltf(_write_pbr(tmp_path, base, metallic, roughness, (0.1, 0.2, 0.3), True)).objects[0].material
    smooth = 1 - roughness
    f0 = 0.04 * (1 - metallic) + base * metallic
    assert np.allclose(material.color, base * (1 - metallic * smooth))
    assert np.allclose(material.specular, f0 * smooth)
    assert material.shininess == pytest.approx(min(max(2 / max(roughness, 1e-3) ** 4 - 2, 1), 1e4))
    expected_k = metallic * smooth**2
    assert material.reflectivity == pytest.approx(expected_k if expected_k >= MIN_REFLECTIVITY else 0.0)
    assert material.emissive == pytest.approx((0.1, 0.2, 0.3)) and material.cull == "none"
    assert material.specular_model == "blinn"
    assert phong_material(base, metallic, roughness, (0.1, 0.2, 0.3), double_sided=True) == material


def test05_node_hierarchy_and_light_kinds(tmp_path):
    """Cameras and lights under transformed parents (TRS with a quaternion), spot and
    directional lights, no camera: framing camera."""
    half = math.sqrt(0.5)

    def add(header):
        header["cameras"] = [{"type": "perspective", "perspective": {"yfov": 1.0, "znear": 0.1}}]
        header["extensions"] = {
            "KHR_lights_punctual": {
                "lights": [{"type": "spot", "color": [1, 0.5, 0.25], "intensity": 2.0}, {"type": "directional"}]
            }
        }
        nodes = header["nodes"]
        # parent: moved to x = 10, turned 90 degrees about +Y (its -Z now points along -X)
        nodes.append(
            {
                "name": "rig",
                "translation": [10, 0, 0],
                "rotation": [0, half, 0, half],
                "children": [len(nodes) + 1, len(nodes) + 2, len(nodes) + 3],
            }
        )
        nodes.append({"name": "eye", "camera": 0, "translation": [0, 1, 2]})
        nodes.append({"name": "spot", "translation": [0, 0, 1], "extensions": {"KHR_lights_punctual": {"light": 0}}})
        nodes.append({"name": "sun", "extensions": {"KHR_lights_punctual": {"light": 1}}})
        header["scenes"][0]["nodes"].append(len(nodes) - 4)

    content = read_gltf(_write_pbr(tmp_path, (1, 1, 1), 0, 1, extra=add))
    cam = content.camera
    # The rig maps local (x, y, z) to (10 + z, y, -x): the eye at (0, 1, 2) sits at (12, 1, 0).
    assert np.allclose(cam.position, (12, 1, 0)) and np.allclose(cam.target, (11, 1, 0))
    assert cam.fov_y == pytest.approx(math.degrees(1.0)) and (cam.width, cam.height) == (640, 480)
    spot, sun = content.lights
    assert np.allclose(spot.position, (11, 0, 0)) and np.allclose(spot.color, (2, 1, 0.5))
    # The sun shines along the rig's -Z = -X, so it stands far out on +X of the box's centre.
    assert sun.position[0] > 100 and abs(sun.position[1]) < 1e-6 and abs(sun.position[2]) < 1e-6
    plain = load_gltf(_write_pbr(tmp_path, (1, 1, 1), 0, 1))
    assert plain.camera.position[2] > 0.5 and len(plain.lights) == 1  # framing camera, headlight
    assert np.allclose(plain.lights[0].position, plain.camera.position)


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "missing.glb: scene file not found"),
        (b"not a glb at all", "bad.glb: cannot read glTF file"),
    ],
)
def test06_unreadable_files_are_one_line(tmp_path, content, message):
    path = tmp_path / ("missing.glb" if content is None else "bad.glb")
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(SceneError, match=message) as info:
        load_scene(path)
    assert "\n" not in str(info.value)


def test07_bad_include_and_overrides_name_file_field_and_value(tmp_path):
    path = _write_pbr(tmp_path, (1, 1, 1), 0, 1)
    cases = [
        ('include = { path = "pbr.gltf", camera = "nope" }\n', "include.path: .*camera 'nope'"),
        ('include = "pbr.gltf"\n[overrides.ghost]\nreflectivity = 0.5\n', "overrides.ghost: no included object.*thing"),
        ('include = "pbr.gltf"\n[overrides.thing]\nreflectivity = 2\n', "overrides.thing.reflectivity"),
        ('include = "pbr.gltf"\n[overrides.thing]\nshiny = 2\n', "overrides.thing.shiny: unknown key"),
        ('include = "scene.toml"\n', "include.path: expected a .gltf or .glb file"),
        (
            "[overrides.thing]\nreflectivity = 0.5\n[camera]\nposition=[0,0,1]\ntarget=[0,0,0]\n",
            "overrides: changes included objects",
        ),
    ]
    for text, message in cases:
        scene_file = tmp_path / "bad.toml"
        scene_file.write_text(text)
        with pytest.raises(SceneError, match=message) as info:
            load_scene(scene_file)
        assert str(info.value).startswith(str(scene_file)) and "\n" not in str(info.value)
    assert path.exists()
