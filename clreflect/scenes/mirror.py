"""Standard reflection test and benchmark scenes, built in code with procedural textures.

Every scene is a closed room x in [-4, 4], y in [0, 4], z in [-4, 4] of six
inward-facing planes. In the mirror scenes the walls are unlit (no lights, no
ambient light), so each shows exactly its *emissive texture*: a different pattern and hue per wall, with
a brightness ramp from left to right and a white arrow pointing up in its
upper-left quarter, so that a wrongly oriented, mirrored or displaced lookup is
visible. The mirror scenes add a box standing on the floor away from the walls
(emissive-textured, so off the box proxy) and one pure mirror (reflectivity 1),
whose pixels therefore show the reflected colour only.

The room is also the default box proxy of every reflector (the AABB of all other
objects, `probes.environment_bounds`): the walls lie on the proxy, the floor box
does not. All functions take the cube-map face size, the lookup method and the
image size, so the tests (160 x 120) and the benchmarks (1024 x 768) share them.
`reflectivity_spheres` (paper figure 7) lights the same room instead.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..scene import primitives
from ..scene.model import Camera, Light, Material, Object, Reflection, Scene, Texture

# Texels per world unit of the procedural textures. The patterns have sharp
# edges at 1-unit (or half-unit) spacing, so a lookup that lands a little off
# shows as an error; a 256 cube face sees a wall 4 units away at this same rate.
_TEXELS_PER_UNIT = 32

# (name, plane size, position, rotation, first colour, second colour, pattern) per wall.
# `primitives.plane` faces +Y; the rotations turn each plane inwards with its
# texture upright (v up) for a viewer inside the room.
_WALLS = (
    ("floor", (8.0, 8.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.90, 0.88, 0.82), (0.70, 0.12, 0.08), "checker"),
    ("ceiling", (8.0, 8.0), (0.0, 4.0, 0.0), (180.0, 0.0, 0.0), (0.95, 0.85, 0.20), (0.10, 0.20, 0.75), "checker"),
    ("wall_back", (8.0, 4.0), (0.0, 2.0, -4.0), (90.0, 0.0, 0.0), (0.15, 0.75, 0.20), (0.05, 0.20, 0.08), "vstripes"),
    ("wall_front", (8.0, 4.0), (0.0, 2.0, 4.0), (90.0, 180.0, 0.0), (0.85, 0.20, 0.75), (0.95, 0.90, 0.95), "hstripes"),
    ("wall_left", (8.0, 4.0), (-4.0, 2.0, 0.0), (90.0, 90.0, 0.0), (0.10, 0.75, 0.85), (0.95, 0.50, 0.10), "diagonal"),
    ("wall_right", (8.0, 4.0), (4.0, 2.0, 0.0), (90.0, -90.0, 0.0), (0.55, 0.25, 0.85), (0.90, 0.90, 0.60), "grid"),
)


def _pattern(kind: str, width: int, height: int) -> np.ndarray:
    """(height, width) bool mask of a pattern with 1-unit features, row 0 at the top."""
    y, x = np.mgrid[0:height, 0:width]
    cell = _TEXELS_PER_UNIT
    if kind == "checker":
        return (x // cell + y // cell) % 2 == 0
    if kind == "vstripes":
        return (x // (cell // 2)) % 2 == 0
    if kind == "hstripes":
        return (y // (cell // 2)) % 2 == 0
    if kind == "diagonal":
        return ((x + y) // (cell // 2)) % 2 == 0
    if kind == "grid":
        return (x % cell < cell // 4) | (y % cell < cell // 4)
    raise ValueError(f"unknown pattern {kind!r}")


def _arrow(width: int, height: int) -> np.ndarray:
    """(height, width) bool mask of an upward arrow in the upper-left quarter.

    An arrow is symmetric only about its own vertical axis, so its reflection
    shows whether up/down is preserved, and its place in the left half (plus the
    brightness ramp) shows whether left/right is.
    """
    y, x = np.mgrid[0:height, 0:width] / _TEXELS_PER_UNIT
    cx, top = width / _TEXELS_PER_UNIT * 0.25, 0.4
    head = (y >= top) & (y <= top + 0.8) & (np.abs(x - cx) <= 0.5 * (y - top))
    shaft = (y > top + 0.8) & (y <= top + 2.0) & (np.abs(x - cx) <= 0.15)
    return head | shaft


def wall_texture(size, first, second, pattern: str, name: str) -> Texture:
    """The emissive texture of one wall.

    Parameters
    ----------
    size : (width, height) of the wall in world units.
    first, second : (3,) linear RGB of the pattern's two colours.
    pattern : "checker", "vstripes", "hstripes", "diagonal" or "grid".
    name : texture name for messages.

    Returns
    -------
    Texture of (32 * height, 32 * width, 3) texels, bilinear, clamped at the
    edges so that the border does not blend with the opposite side.
    """
    w, h = int(size[0] * _TEXELS_PER_UNIT), int(size[1] * _TEXELS_PER_UNIT)
    mask = _pattern(pattern, w, h)[..., None]
    img = np.where(mask, np.asarray(first), np.asarray(second))
    img = img * np.linspace(0.55, 1.0, w)[None, :, None]
    img[_arrow(w, h)] = 1.0
    return Texture(img.astype(np.float32), filter="bilinear", wrap="clamp", name=name)


def crate_texture() -> Texture:
    """A 64 x 64 orange crate face: a dark frame, a diagonal brace and planks."""
    n = 64
    y, x = np.mgrid[0:n, 0:n]
    img = np.where(((y // 8) % 2 == 0)[..., None], [0.95, 0.55, 0.15], [0.80, 0.42, 0.10])
    frame = (x < 6) | (x >= n - 6) | (y < 6) | (y >= n - 6) | (np.abs(x - y) < 4)
    img[frame] = [0.25, 0.12, 0.05]
    return Texture(img.astype(np.float32), filter="bilinear", wrap="clamp", name="crate")


def room(*, lit: bool = False) -> tuple:
    """The six walls of the room.

    Parameters
    ----------
    lit : False: emissive, unlit walls (the mirror scenes). True: the same
        patterns as colour textures of diffuse walls, to be lit by the scene's lights.

    Returns
    -------
    tuple of six Objects: floor, ceiling, back (-Z), front (+Z), left (-X), right (+X).
    """
    walls = []
    for name, size, position, rotation, first, second, pattern in _WALLS:
        tex = wall_texture(size, first, second, pattern, f"{name}_texture")
        material = (
            Material(color=(1.0, 1.0, 1.0), color_texture=tex)
            if lit
            else Material(color=(0.0, 0.0, 0.0), emissive_texture=tex)
        )
        walls.append(Object(primitives.plane(size), material, position=position, rotation=rotation, name=name))
    return tuple(walls)


def floor_box(position, size: float = 1.4, rotation=(0.0, 20.0, 0.0)) -> Object:
    """An emissive crate standing on the floor, away from every wall (off the box proxy).

    Parameters
    ----------
    position : (3,) float, the crate's centre; y = size / 2 stands it on the floor.
    size : edge length.
    rotation : degrees about X, Y, Z.

    Returns
    -------
    Object named "crate".
    """
    material = Material(color=(0.0, 0.0, 0.0), emissive_texture=crate_texture())
    return Object(primitives.box(size), material, position=position, rotation=rotation, name="crate")


def _mirror_material(cull: str = "back") -> Material:
    return Material(color=(0.0, 0.0, 0.0), reflectivity=1.0, cull=cull)


def _camera(position, target, width: int, height: int) -> Camera:
    return Camera(position=position, target=target, fov_y=60.0, width=width, height=height, near=0.05, far=50.0)


def mirror_sphere(cube_size: int = 128, method: str = "box", width: int = 160, height: int = 120) -> Scene:
    """A mirror ball of radius 1 in the room, the crate beside it on the camera's side.

    Parameters
    ----------
    cube_size : cube-map face edge in texels.
    method : reflection method ("classic", "paper", "sphere", "box", "depth").
    width, height : image size in pixels.

    Returns
    -------
    Scene named "mirror_sphere".
    """
    ball = Object(
        primitives.sphere(1.0, 96, 48),
        _mirror_material(),
        position=(0.6, 1.4, -0.4),
        reflection=Reflection(method=method, cube_size=cube_size),
        name="mirror",
    )
    return Scene(
        camera=_camera((-0.6, 2.0, 3.2), (0.5, 1.3, -0.4), width, height),
        objects=room() + (floor_box((-1.3, 0.7, 0.3)), ball),
        name="mirror_sphere",
    )


def flat_mirror(cube_size: int = 128, method: str = "box", width: int = 160, height: int = 120) -> Scene:
    """A free-standing, framed 2.4 x 2.4 two-sided square mirror seen at an angle.

    The mirror is turned 30 degrees about Y; the camera stands to its left, so
    the mirror shows the right part of the room with the crate in front of the
    right wall.

    Parameters
    ----------
    cube_size : cube-map face edge in texels.
    method : reflection method.
    width, height : image size in pixels.

    Returns
    -------
    Scene named "flat_mirror".
    """
    position, rotation = (0.0, 1.6, -1.5), (90.0, 30.0, 0.0)
    mirror = Object(
        primitives.plane((2.4, 2.4)),
        _mirror_material(cull="none"),
        position=position,
        rotation=rotation,
        reflection=Reflection(method=method, cube_size=cube_size),
        name="mirror",
    )
    # A dark frame just behind the glass outlines the mirror; it lies behind the
    # mirror's plane, so no reflected ray can reach it.
    normal = np.array([np.sin(np.radians(30.0)), 0.0, np.cos(np.radians(30.0))])
    frame = Object(
        primitives.box((2.7, 0.05, 2.7)),
        Material(color=(0.0, 0.0, 0.0), emissive=(0.08, 0.07, 0.06)),
        position=tuple(np.add(position, -0.04 * normal)),
        rotation=rotation,
        name="frame",
    )
    return Scene(
        camera=_camera((-1.6, 1.8, 2.6), (0.2, 1.4, -1.5), width, height),
        objects=room() + (floor_box((2.4, 0.6, -0.2), size=1.2), frame, mirror),
        name="flat_mirror",
    )


def mirror_cube(cube_size: int = 128, method: str = "box", width: int = 160, height: int = 120) -> Scene:
    """A 1.6-unit mirror cube turned 35 degrees about Y, the crate on the floor to its left.

    The cube floats with its centre (the capture centre) above the crate's top,
    so the crate's top face, which the mirror shows, is also in the cube map.

    Parameters
    ----------
    cube_size : cube-map face edge in texels.
    method : reflection method.
    width, height : image size in pixels.

    Returns
    -------
    Scene named "mirror_cube".
    """
    cube = Object(
        primitives.box(1.6),
        _mirror_material(),
        position=(0.4, 1.6, -0.6),
        rotation=(0.0, 35.0, 0.0),
        reflection=Reflection(method=method, cube_size=cube_size),
        name="mirror",
    )
    return Scene(
        camera=_camera((-0.4, 2.6, 3.2), (0.3, 1.5, -0.6), width, height),
        objects=room() + (floor_box((-2.1, 0.7, 0.3)), cube),
        name="mirror_cube",
    )


def empty_box_room_cube(cube_size: int = 128, method: str = "box", width: int = 160, height: int = 120) -> Scene:
    """The mirror cube at the room's centre with nothing else in the room.

    The whole environment lies on the box proxy (the room's walls), so the box
    lookup is exact and only the cube map's resolution and filtering remain.

    Parameters
    ----------
    cube_size : cube-map face edge in texels.
    method : reflection method.
    width, height : image size in pixels.

    Returns
    -------
    Scene named "empty_box_room_cube".
    """
    cube = Object(
        primitives.box(1.6),
        _mirror_material(),
        position=(0.0, 2.0, 0.0),
        rotation=(0.0, 35.0, 0.0),
        reflection=Reflection(method=method, cube_size=cube_size),
        name="mirror",
    )
    return Scene(
        camera=_camera((-0.5, 2.9, 3.4), (0.0, 1.9, 0.0), width, height),
        objects=room() + (cube,),
        name="empty_box_room_cube",
    )


MIRROR_SCENES = {"mirror_sphere": mirror_sphere, "flat_mirror": flat_mirror, "mirror_cube": mirror_cube}
"""The three scenes of the error table, by name."""


def reflectivity_spheres(cube_size: int = 128, method: str = "box", width: int = 800, height: int = 400) -> Scene:
    """Paper 1 figure 7: five spheres with reflectivity 0, 0.25, 0.5, 0.75 and 1 in a lit room.

    The walls carry the room's patterns as colour textures lit by one point light
    and ambient light; the spheres are a diffuse and specular red, so the row
    goes from a plainly lit ball to a pure mirror.

    Parameters
    ----------
    cube_size : cube-map face edge in texels (one cube map per sphere).
    method : reflection method of all five spheres.
    width, height : image size in pixels.

    Returns
    -------
    Scene named "reflectivity_spheres".
    """
    spheres = []
    for i, k in enumerate((0.0, 0.25, 0.5, 0.75, 1.0)):
        material = Material(color=(0.75, 0.15, 0.12), specular=(0.6, 0.6, 0.6), shininess=48.0, reflectivity=k)
        spheres.append(
            Object(
                primitives.sphere(0.5, 64, 32),
                material,
                position=(-2.5 + 1.25 * i, 0.8, -1.4),
                reflection=Reflection(method=method, cube_size=cube_size),
                name=f"sphere_k{k:.2f}",
            )
        )
    camera = Camera(
        position=(0.0, 1.5, 3.6), target=(0.0, 0.85, -1.4), fov_y=37.0, width=width, height=height, near=0.05, far=50.0
    )
    return Scene(
        camera=camera,
        objects=room(lit=True) + tuple(spheres),
        lights=(Light((1.5, 3.6, 2.0), (0.85, 0.85, 0.8)),),
        ambient=(0.25, 0.25, 0.25),
        name="reflectivity_spheres",
    )


def with_reflection(scene: Scene, **fields) -> Scene:
    """`scene` with `fields` (of `Reflection`) replaced on every reflective object."""
    objects = tuple(
        dataclasses.replace(o, reflection=dataclasses.replace(o.reflection, **fields)) if o.is_reflective else o
        for o in scene.objects
    )
    return dataclasses.replace(scene, objects=objects)
