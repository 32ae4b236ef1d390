"""glTF 2.0 scenes (.gltf, .glb) to a `Scene`.

Meshes, node transforms and materials come through trimesh's scene graph; cameras and
`KHR_lights_punctual` lights, which trimesh does not keep (or keeps only partly), are read
from the file's JSON, with their nodes' world transforms. docs/scene-format.md states the
rules; in short:

- every mesh instance (node) becomes one Object named after its node, its world transform
  applied to the vertices (a glTF transform may shear, which position/rotation/scale cannot);
- PBR metallic-roughness maps to the Phong model with metallic m and roughness r, s = 1 - r,
  F0 = 0.04 (1 - m) + base m:
  color = base (1 - m s), specular = F0 s, shininess = 2 / r^4 - 2 (Blinn-Phong's exponent
  for GGX's alpha = r^2, within [1, 10^4]), specular_model = "blinn",
  reflectivity = m s^2 (0 below `MIN_REFLECTIVITY`); the base-colour texture multiplies
  `color`, emissiveFactor multiplies the emissive texture (or is the emissive colour);
  doubleSided turns culling off;
- point lights: color x intensity at the node's position, unattenuated; spot lights as
  point lights (the cone is not modelled); directional lights as a point light
  `DIRECTIONAL_DISTANCE` scene radii away against their direction;
- the camera: the first perspective camera in node order, or the node or camera named;
  none in the file frames the scene's bounding sphere from +Z. Width defaults to 640,
  height to width / aspectRatio (480 without one);
- a file without lights gets one white light at the camera, so that it is not black.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..scene.colors import srgb_to_linear
from ..scene.model import Camera, Light, Material, Mesh, Object, Scene, SceneError, Texture
from .loaders import mesh_part, read_scene_graph

GLTF_SUFFIXES = (".gltf", ".glb")
# Below this, a reflection is not worth six cube faces per frame: the object is not a reflector.
MIN_REFLECTIVITY = 0.05
# A directional light becomes a point light this many scene radii away (unattenuated, so the
# light's direction changes across the scene by at most ~1/DIRECTIONAL_DISTANCE radians).
DIRECTIONAL_DISTANCE = 1000.0
DEFAULT_WIDTH, DEFAULT_HEIGHT, DEFAULT_FOV_Y = 640, 480, 60.0
_GLB_MAGIC, _GLB_JSON = b"glTF", 0x4E4F534A


@dataclass(frozen=True)
class GltfContent:
    """What a glTF file holds, in clreflect's terms (see the module docstring).

    objects : tuple of Object, one per mesh instance, world space baked into the meshes.
    lights : tuple of Light from KHR_lights_punctual (maybe empty).
    camera : the chosen Camera, or None when the file has none.
    """

    objects: tuple
    lights: tuple
    camera: Camera | None


def phong_material(
    base_rgb,
    metallic: float,
    roughness: float,
    emissive_rgb=(0.0, 0.0, 0.0),
    color_texture: Texture | None = None,
    emissive_texture: Texture | None = None,
    double_sided: bool = False,
) -> Material:
    """The Phong material for glTF metallic-roughness values (the rule in the module docstring).

    Parameters
    ----------
    base_rgb : baseColorFactor's linear RGB.
    metallic, roughness : in [0, 1] (clamped, as the glTF specification says).
    emissive_rgb : emissiveFactor (used as the colour when there is no emissive texture).
    color_texture : the base-colour texture, which multiplies `color`.
    emissive_texture : the emissive texture, emissiveFactor already applied.
    double_sided : glTF doubleSided (no back-face culling).
    """
    m = min(max(float(metallic), 0.0), 1.0)
    r = min(max(float(roughness), 0.0), 1.0)
    smooth = 1.0 - r
    base = np.clip(np.asarray(base_rgb, dtype=np.float64)[:3], 0.0, None)
    f0 = 0.04 * (1.0 - m) + base * m
    shininess = min(max(2.0 / max(r, 1e-3) ** 4 - 2.0, 1.0), 1e4)
    reflectivity = m * smooth * smooth
    return Material(
        color=tuple(base * (1.0 - m * smooth)),
        color_texture=color_texture,
        emissive=(0.0, 0.0, 0.0) if emissive_texture is not None else tuple(emissive_rgb),
        emissive_texture=emissive_texture,
        specular=tuple(f0 * smooth),
        shininess=shininess,
        specular_model="blinn",
        reflectivity=reflectivity if reflectivity >= MIN_REFLECTIVITY else 0.0,
        cull="none" if double_sided else "back",
    )


def read_json(path: Path) -> dict:
    """The glTF JSON of a .gltf file, or of a .glb file's first chunk."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise SceneError(f"{path}: cannot read glTF file: {e.strerror or e}") from None
    if path.suffix.lower() == ".glb":
        if len(data) < 20 or data[:4] != _GLB_MAGIC:
            raise SceneError(f"{path}: not a binary glTF file (no 'glTF' header)")
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != _GLB_JSON or 20 + length > len(data):
            raise SceneError(f"{path}: binary glTF without a JSON chunk first")
        data = data[20 : 20 + length]
    try:
        header = json.loads(data)
    except (UnicodeDecodeError, ValueError) as e:
        raise SceneError(f"{path}: invalid glTF JSON: {e}") from None
    if not isinstance(header, dict) or not str(header.get("asset", {}).get("version", "")).startswith("2"):
        raise SceneError(f"{path}: not a glTF 2.0 file (asset.version must be 2.x)")
    return header


def _local_matrix(node: dict) -> np.ndarray:
    """A node's (4, 4) float64 local transform: its matrix (column-major), else T R S."""
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    m = trimesh.transformations.quaternion_matrix((w, x, y, z))
    m[:3, :3] *= np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)[None, :]
    m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return m


def node_transforms(header: dict) -> list:
    """(node index, world transform) of every node of the default scene, depth first in file order."""
    nodes = header.get("nodes", [])
    scenes = header.get("scenes", [])
    roots = scenes[header.get("scene", 0)].get("nodes", []) if scenes else range(len(nodes))
    out, stack = [], [(i, np.eye(4)) for i in reversed(list(roots))]
    seen = set()
    while stack:
        index, parent = stack.pop()
        if index in seen:  # a node has one parent in valid files; do not loop on broken ones
            continue
        seen.add(index)
        world = parent @ _local_matrix(nodes[index])
        out.append((index, world))
        stack += [(c, world) for c in reversed(nodes[index].get("children", []))]
    return out


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / max(np.linalg.norm(v), 1e-30)


def _camera(
    path: Path, header: dict, placed: list, name: str | None, width: int | None, height: int | None, bounds
) -> Camera | None:
    nodes, cameras = header.get("nodes", []), header.get("cameras", [])
    found = []
    for index, world in placed:
        if "camera" in nodes[index]:
            cam = cameras[nodes[index]["camera"]]
            found.append((nodes[index].get("name"), cam.get("name"), cam, world))
    if name is not None:
        named = [f for f in found if name in f[:2]]
        if not named:
            names = ", ".join(repr(n) for f in found for n in f[:2] if n) or "none"
            raise SceneError(f"{path}: camera {name!r}: no camera or camera node of that name (names: {names})")
        found = named
        if found[0][2].get("type") != "perspective":
            raise SceneError(
                f"{path}: camera {name!r} is {found[0][2].get('type')!r}; only perspective cameras are supported"
            )
    found = [f for f in found if f[2].get("type") == "perspective"]
    if not found:
        return None
    _, _, cam, world = found[0]
    p = cam.get("perspective", {})
    aspect = p.get("aspectRatio")
    width = width or DEFAULT_WIDTH
    height = height or (max(1, round(width / aspect)) if aspect else DEFAULT_HEIGHT)
    position = world[:3, 3]
    far = p.get("zfar") or max(1000.0, 4.0 * float(np.linalg.norm(np.subtract(bounds, position), axis=1).max()))
    return Camera(
        position=tuple(position),
        target=tuple(position - _unit(world[:3, 2])),
        up=tuple(_unit(world[:3, 1])),
        fov_y=math.degrees(p.get("yfov", math.radians(DEFAULT_FOV_Y))),
        width=width,
        height=height,
        near=p.get("znear", 0.05),
        far=far,
    )


def framing_camera(objects, width: int | None = None, height: int | None = None) -> Camera:
    """A camera on +Z of the objects' bounding sphere, seeing all of it (60 degrees vertical)."""
    pts = np.concatenate([o.world_positions() for o in objects])
    lo, hi = pts.min(0), pts.max(0)
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-6)
    distance = radius / math.sin(math.radians(DEFAULT_FOV_Y) / 2)
    return Camera(
        position=tuple(centre + (0.0, 0.0, distance)),
        target=tuple(centre),
        fov_y=DEFAULT_FOV_Y,
        width=width or DEFAULT_WIDTH,
        height=height or DEFAULT_HEIGHT,
        near=0.01 * distance,
        far=4.0 * (distance + radius),
    )


def _lights(header: dict, placed: list, centre, radius: float) -> tuple:
    table = header.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    nodes, lights = header.get("nodes", []), []
    for index, world in placed:
        ref = nodes[index].get("extensions", {}).get("KHR_lights_punctual")
        if ref is None:
            continue
        light = table[ref["light"]]
        color = np.asarray(light.get("color", (1.0, 1.0, 1.0)), dtype=np.float64) * float(light.get("intensity", 1.0))
        if light.get("type") == "directional":
            position = np.asarray(centre) + _unit(world[:3, 2]) * DIRECTIONAL_DISTANCE * radius
        else:
            position = world[:3, 3]
        lights.append(Light(position=tuple(position), color=tuple(color)))
    return tuple(lights)


def _texture(image, name: str, cache: dict, factor=None) -> Texture:
    """A Texture from trimesh's PIL image (sRGB-encoded, as glTF's colour textures are)."""
    key = (id(image), None if factor is None else tuple(factor))
    if key not in cache:
        texels = srgb_to_linear(np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0)
        if factor is not None:
            texels = texels * np.asarray(factor, dtype=np.float64)[None, None, :3]
        cache[key] = (image, Texture(texels, name=name))  # the image is kept so its id stays unique
    return cache[key][1]


def _material(geom, where: str, cache: dict) -> Material:
    pbr = getattr(geom.visual, "material", None)
    if not isinstance(pbr, trimesh.visual.material.PBRMaterial):
        return phong_material((1.0, 1.0, 1.0), 1.0, 1.0)  # glTF's default material
    base = (1.0, 1.0, 1.0) if pbr.baseColorFactor is None else np.asarray(pbr.baseColorFactor, np.float64)[:3] / 255.0
    emissive = (0.0, 0.0, 0.0) if pbr.emissiveFactor is None else tuple(np.asarray(pbr.emissiveFactor, np.float64)[:3])
    has_uv = getattr(geom.visual, "uv", None) is not None
    color_texture = emissive_texture = None
    if pbr.baseColorTexture is not None and has_uv:
        color_texture = _texture(pbr.baseColorTexture, f"{where}.baseColorTexture", cache)
    if pbr.emissiveTexture is not None and has_uv:
        emissive_texture = _texture(pbr.emissiveTexture, f"{where}.emissiveTexture", cache, emissive)
    return phong_material(
        base,
        1.0 if pbr.metallicFactor is None else pbr.metallicFactor,
        1.0 if pbr.roughnessFactor is None else pbr.roughnessFactor,
        emissive,
        color_texture,
        emissive_texture,
        bool(pbr.doubleSided),
    )


def read_gltf(path, camera: str | None = None, width: int | None = None, height: int | None = None) -> GltfContent:
    """The objects, lights and camera of a glTF 2.0 file (see the module docstring).

    Parameters
    ----------
    path : a .gltf (with its buffers and images beside it) or .glb file.
    camera : the name of the camera (or of its node) to use; None takes the first.
    width, height : the image size; None: 640, and 640 / the camera's aspect ratio (else 480).

    Raises
    ------
    SceneError
        Naming the file (and the camera or node) for anything unreadable or unsupported.
    """
    path = Path(path)
    if path.suffix.lower() not in GLTF_SUFFIXES:
        raise SceneError(f"{path}: a glTF scene must end in .gltf or .glb")
    loaded = read_scene_graph(path, "glTF file")
    header = read_json(path)
    try:
        placed = node_transforms(header)
    except (IndexError, KeyError, TypeError, ValueError) as e:
        raise SceneError(f"{path}: invalid node hierarchy: {type(e).__name__}: {e}") from None
    objects, textures = [], {}
    # Objects in the file's node order (trimesh's graph keeps its own), named nodes by name.
    order = {header["nodes"][index].get("name"): rank for rank, (index, _) in enumerate(placed)}
    for node in sorted(loaded.graph.nodes_geometry, key=lambda n: order.get(n, len(order))):
        transform, geom_name = loaded.graph[node]
        geom = loaded.geometry[geom_name]
        if not (isinstance(geom, trimesh.Trimesh) and len(geom.faces)):
            continue
        where = f"{path}: node {node!r}"
        positions, normals, uvs, faces = mesh_part(geom, np.asarray(transform, dtype=np.float64), where)
        mesh = Mesh(positions, normals, uvs, faces, name=f"{path.name}:{geom_name}")
        objects.append(Object(mesh=mesh, material=_material(geom, where, textures), name=str(node)))
    if not objects:
        raise SceneError(f"{path}: the glTF scene has no triangle meshes")
    pts = np.concatenate([o.world_positions() for o in objects])
    lo, hi = pts.min(0), pts.max(0)
    bounds = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    try:
        lights = _lights(header, placed, (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-6))
        cam = _camera(path, header, placed, camera, width, height, bounds)
    except (IndexError, KeyError, TypeError) as e:
        raise SceneError(f"{path}: invalid camera or KHR_lights_punctual entry: {type(e).__name__}: {e}") from None
    except SceneError as e:
        message = str(e)
        raise SceneError(message if message.startswith(str(path)) else f"{path}: {message}") from None
    return GltfContent(objects=tuple(objects), lights=lights, camera=cam)


def headlight(camera: Camera) -> Light:
    """A white light at the camera: what a scene with no light of its own is lit by."""
    return Light(position=camera.position)


def load_gltf(path, camera: str | None = None, width: int | None = None, height: int | None = None) -> Scene:
    """A glTF 2.0 file as a Scene, named after the file (see `read_gltf` and the module docstring)."""
    path = Path(path)
    content = read_gltf(path, camera, width, height)
    cam = content.camera or framing_camera(content.objects, width, height)
    lights = content.lights or (headlight(cam),)
    try:
        return Scene(camera=cam, objects=content.objects, lights=lights, name=path.stem)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
