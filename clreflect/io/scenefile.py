"""Scene files: TOML in, a validated `Scene` out.

A scene file looks like::

    name = "room"
    ambient = [0.1, 0.1, 0.1]

    [camera]
    position = [0, 1.6, 4]
    target = [0, 1, 0]
    fov_y = 60            # degrees, full vertical
    width = 640
    height = 480

    [[lights]]
    position = [0, 3, 0]
    color = [1, 1, 1]

    [[objects]]
    primitive = "sphere"  # or mesh = "teapot.obj"
    radius = 0.5
    position = [0, 1, 0]
    color_texture = { path = "marble.png", filter = "bilinear" }
    reflectivity = 0.6
    reflection = { method = "box" }

    [environment]
    cross = "sky.png"

    [animation]           # optional: frames for `clreflect animate` (io/animation.py)
    frames = 120
    fps = 30
    camera = { orbit = { target = [0, 1, 0], radius = 4, height = 0.6 } }

A scene file may also `include` a glTF 2.0 file (.gltf, .glb: its meshes, materials, lights
and camera, see `clreflect.io.gltf`) and change what it brings::

    include = { path = "shop.glb", camera = "Camera.001", width = 800 }   # or include = "shop.glb"

    [overrides.Teapot]     # the included object (glTF node) named Teapot
    reflectivity = 0.7
    reflection = { method = "depth", cube_size = 256 }

A `[camera]` table replaces the included camera; `[[lights]]` and `[[objects]]` add to what
the glTF file brings. A scene without any light gets one white light at the camera.

Relative file names resolve against the scene file's folder. Every problem
raises one SceneError whose message starts with the scene file's path and names
the field and value, e.g. ``room.toml: objects[2].color: expected 3 numbers, got [1, 2]``.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import tomllib
from contextlib import contextmanager
from pathlib import Path

from ..scene.model import (
    CUBE_FILTERS,
    CULL_MODES,
    MAX_TEXTURE_TEXELS,
    REFLECTION_METHODS,
    SPECULAR_MODELS,
    TEXTURE_MIP_FILTERS,
    Camera,
    Light,
    Material,
    Object,
    Reflection,
    Scene,
    SceneError,
    check_int,
)
from ..scene.primitives import PRIMITIVES
from .animation import ANIMATION_KEYS, read_animation
from .gltf import GLTF_SUFFIXES, framing_camera, headlight, load_gltf, read_gltf
from .loaders import load_environment, load_mesh, load_texture
from .tables import Table, file_problem

TOP_KEYS = (
    "name",
    "ambient",
    "camera",
    "lights",
    "objects",
    "environment",
    "quality",
    "max_error",
    "cube_filter",
    "samples",
    "texture_filter",
    "include",
    "overrides",
    "max_texture_texels",
    "animation",
)
INCLUDE_KEYS = ("path", "camera", "width", "height")
CAMERA_KEYS = ("position", "target", "up", "fov_y", "width", "height", "near", "far")
LIGHT_KEYS = ("position", "color")
REFLECTION_KEYS = ("method", "cube_size", "radius", "box_min", "box_max", "distance")
MATERIAL_KEYS = (
    "color",
    "color_texture",
    "emissive",
    "emissive_texture",
    "specular",
    "shininess",
    "specular_model",
    "reflectivity",
    "cull",
)
OBJECT_KEYS = ("name", "mesh", "primitive", "position", "rotation", "scale", "reflection") + MATERIAL_KEYS
OVERRIDE_KEYS = MATERIAL_KEYS + ("reflection",)

# Each primitive's size fields with their type: "number", "integer", or n for
# "one number, or n numbers".
PRIMITIVE_FIELDS = {
    "sphere": {"radius": "number", "segments": "integer", "rings": "integer"},
    "box": {"size": 3},
    "plane": {"size": 2, "subdivisions": "integer"},
    "torus": {"major_radius": "number", "minor_radius": "number", "segments": "integer", "sides": "integer"},
}

ALL_PRIMITIVE_FIELDS = tuple(dict.fromkeys(k for f in PRIMITIVE_FIELDS.values() for k in f))

# A textured surface shows the texture's own colours unless `color` tints it.
TEXTURED_COLOR = (1.0, 1.0, 1.0)


@contextmanager
def _located(where: str, own: str = ""):
    """Re-raise a dataclass's SceneError at `where` in the file.

    Dataclasses name fields relative to themselves: `own` is the prefix they
    use ("camera", "light", an object's name, or "" for bare field names) and
    is replaced by `where`, e.g. "light.color: ..." -> "lights[1].color: ...".
    """
    try:
        yield
    except SceneError as e:
        message = str(e)
        if own and message.startswith(own) and message[len(own) : len(own) + 1] in (".", ":"):
            rest = message[len(own) :]
        else:
            rest = "." + message
        raise SceneError(where + rest if where else rest.lstrip(".:").lstrip()) from None


class _Reader:
    """Builds scene objects from parsed TOML, resolving files against `base_dir`."""

    def __init__(self, base_dir: Path):
        self.base_dir = base_dir
        self.meshes = {}
        self.textures = {}
        self.max_texels = MAX_TEXTURE_TEXELS

    def scene(self, data: dict, default_name: str) -> Scene:
        top = Table(data, "", TOP_KEYS)
        name = top.string("name", default_name)
        # Read first: every image is checked against it before it is decoded.
        with _located(""):
            self.max_texels = check_int(
                top.integer("max_texture_texels", MAX_TEXTURE_TEXELS), "max_texture_texels", lo=1, hi=1 << 40
            )
        ambient = top.numbers("ambient", 3, (0.0, 0.0, 0.0))
        included = self.include(top) if "include" in top else None
        if "overrides" in top and included is None:
            raise top.error("overrides", "changes included objects: give 'include' too")
        if included is not None and "camera" not in top:
            camera = included.camera
        else:
            camera = self.camera(top.table("camera", CAMERA_KEYS))
        lights = [self.light(Table(item, where, LIGHT_KEYS)) for where, item in top.tables("lights")]
        objects = [self.object(Table(item, where)) for where, item in top.tables("objects")]
        if included is not None:
            objects = self.overridden(top, included.objects) + objects
            lights = list(included.lights) + lights
            camera = camera or framing_camera(objects)
            lights = lights or [headlight(camera)]
        environment = None
        if "environment" in top:
            environment = load_environment(top.raw("environment"), self.base_dir, self.max_texels)
        quality = top.string("quality", "fixed")
        max_error = top.number("max_error", 0.04)
        cube_filter = top.choice("cube_filter", CUBE_FILTERS, None)
        samples = top.raw("samples", None)
        texture_filter = top.choice("texture_filter", TEXTURE_MIP_FILTERS, None)
        animation = None
        if "animation" in top:
            animation = read_animation(top.table("animation", ANIMATION_KEYS))
        with _located("", name):
            return Scene(
                camera=camera,
                objects=objects,
                lights=lights,
                ambient=ambient,
                environment=environment,
                name=name,
                quality=quality,
                max_error=max_error,
                cube_filter=cube_filter,
                samples=samples,
                texture_filter=texture_filter,
                max_texture_texels=self.max_texels,
                animation=animation,
            )

    def include(self, top: Table):
        """The `include`d glTF file's content (`clreflect.io.gltf.GltfContent`)."""
        spec = top.raw("include")
        t = Table({"path": spec} if isinstance(spec, str) else spec, "include", INCLUDE_KEYS)
        path = t.path("path", self.base_dir)
        if path.suffix.lower() not in GLTF_SUFFIXES:
            raise t.error("path", f"expected a .gltf or .glb file, got {path.name!r}")
        kwargs = {"camera": t.string("camera", None)}
        for key in ("width", "height"):
            kwargs[key] = t.integer(key, None)
        try:
            return read_gltf(path, **kwargs)
        except SceneError as e:
            raise t.error("path", str(e)) from None

    def overridden(self, top: Table, objects) -> list:
        """The included `objects` with `[overrides.NAME]` applied to the object named NAME."""
        table = top.table("overrides") if "overrides" in top else None
        if table is None:
            return list(objects)
        by_name = {o.name: i for i, o in enumerate(objects)}
        objects = list(objects)
        for name in table.data:
            if name not in by_name:
                raise table.error(name, f"no included object of that name (objects: {', '.join(by_name)})")
            t = table.table(name, OVERRIDE_KEYS)
            index = by_name[name]
            kwargs = {"material": self.material(t, objects[index].material)}
            if "reflection" in t:
                kwargs["reflection"] = self.reflection(t.table("reflection", REFLECTION_KEYS))
            with _located(t.where, name):
                objects[index] = dataclasses.replace(objects[index], **kwargs)
        return objects

    def camera(self, t: Table) -> Camera:
        kwargs = {"position": t.numbers("position", 3), "target": t.numbers("target", 3)}
        if "up" in t:
            kwargs["up"] = t.numbers("up", 3)
        for key in ("fov_y", "near", "far"):
            if key in t:
                kwargs[key] = t.number(key)
        for key in ("width", "height"):
            if key in t:
                kwargs[key] = t.integer(key)
        with _located("camera", "camera"):
            return Camera(**kwargs)

    def light(self, t: Table) -> Light:
        kwargs = {"position": t.numbers("position", 3)}
        if "color" in t:
            kwargs["color"] = t.numbers("color", 3)
        with _located(t.where, "light"):
            return Light(**kwargs)

    def object(self, t: Table) -> Object:
        t.check_keys(OBJECT_KEYS + ALL_PRIMITIVE_FIELDS)
        if ("mesh" in t) == ("primitive" in t):
            raise SceneError(
                f"{t.where}: give exactly one of 'mesh' (a file) or 'primitive' ({', '.join(map(repr, PRIMITIVES))})"
            )
        if "mesh" in t:
            kind, fields = None, ()
        else:
            kind = t.choice("primitive", PRIMITIVES)
            fields = tuple(PRIMITIVE_FIELDS[kind])
        for key in t.data:
            if key in ALL_PRIMITIVE_FIELDS and key not in fields:
                owner = f"primitive {kind!r}" if kind else "a mesh file"
                allowed = f" (its fields: {', '.join(fields)})" if fields else ""
                raise t.error(key, f"not a field of {owner}{allowed}")
        if kind is None:
            mesh = self.mesh(t)
            default_name = Path(t.string("mesh")).stem
        else:
            mesh = self.primitive(t, kind)
            default_name = kind
        name = t.string("name", default_name)
        material = self.material(t)
        reflection = Reflection()
        if "reflection" in t:
            reflection = self.reflection(t.table("reflection", REFLECTION_KEYS))
        kwargs = {"mesh": mesh, "material": material, "reflection": reflection, "name": name}
        for key in ("position", "rotation"):
            if key in t:
                kwargs[key] = t.numbers(key, 3)
        if "scale" in t:
            kwargs["scale"] = t.numbers("scale", 3, scalar=True)
        with _located(t.where, name):
            return Object(**kwargs)

    def mesh(self, t: Table):
        path = t.path("mesh", self.base_dir)
        key = os.path.realpath(path)
        if key not in self.meshes:
            try:
                self.meshes[key] = load_mesh(path)
            except SceneError as e:
                raise t.error("mesh", str(e)) from None
        return self.meshes[key]

    def primitive(self, t: Table, kind: str):
        kwargs = {}
        for key, kind_of_value in PRIMITIVE_FIELDS[kind].items():
            if key not in t:
                continue
            if kind_of_value == "integer":
                kwargs[key] = t.integer(key)
            elif kind_of_value == "number":
                kwargs[key] = t.number(key)
            else:
                kwargs[key] = t.numbers(key, kind_of_value, scalar=True)
        with _located(t.where):
            return PRIMITIVES[kind](**kwargs)

    def material(self, t: Table, base: Material | None = None) -> Material:
        """The material the table's keys give; with `base`, those keys replace its fields."""
        if "emissive" in t and "emissive_texture" in t:
            # The texture replaces the emissive colour, so giving both is a mistake.
            raise SceneError(f"{t.where}: give 'emissive' or 'emissive_texture', not both")
        kwargs = {}
        for key in ("color", "emissive", "specular"):
            if key in t:
                kwargs[key] = t.numbers(key, 3)
        for key in ("color_texture", "emissive_texture"):
            if key in t:
                kwargs[key] = load_texture(t.raw(key), self.base_dir, t.field(key), self.textures, self.max_texels)
        if "color_texture" in t and "color" not in t:
            kwargs["color"] = TEXTURED_COLOR
        for key in ("shininess", "reflectivity"):
            if key in t:
                kwargs[key] = t.number(key)
        if "specular_model" in t:
            kwargs["specular_model"] = t.choice("specular_model", SPECULAR_MODELS)
        if "cull" in t:
            kwargs["cull"] = t.choice("cull", CULL_MODES)
        if base is not None:
            # A colour or a texture given here replaces the included one, the other of the pair too.
            if "emissive" in t:
                kwargs.setdefault("emissive_texture", None)
            if "emissive_texture" in t:
                kwargs.setdefault("emissive", (0.0, 0.0, 0.0))
        with _located(t.where):
            return dataclasses.replace(base, **kwargs) if base is not None else Material(**kwargs)

    def reflection(self, t: Table) -> Reflection:
        kwargs = {}
        if "method" in t:
            kwargs["method"] = t.choice("method", REFLECTION_METHODS)
        if "cube_size" in t:
            kwargs["cube_size"] = t.integer("cube_size")
        for key in ("radius", "distance"):
            if key in t:
                kwargs[key] = t.number(key)
        for key in ("box_min", "box_max"):
            if key in t:
                kwargs[key] = t.numbers(key, 3)
        with _located(t.where, "reflection"):
            return Reflection(**kwargs)


def load_scene(path) -> Scene:
    """Read a TOML scene file, or a glTF 2.0 file (.gltf, .glb: `clreflect.io.gltf.load_gltf`).

    Parameters
    ----------
    path : str or Path. Relative file names inside resolve against its folder.

    Returns
    -------
    Scene, named by the file's `name` key or else the file's stem.

    Raises
    ------
    SceneError
        For any problem, with a message that starts with `path` and names the
        field and value at fault.
    """
    path = Path(path)
    problem = file_problem(path)
    if problem:
        raise SceneError(f"{path}: scene file {problem}")
    if path.suffix.lower() in GLTF_SUFFIXES:
        return load_gltf(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise SceneError(f"{path}: scene file not found") from None
    except OSError as e:
        raise SceneError(f"{path}: cannot read scene file: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise SceneError(f"{path}: not UTF-8 text (byte {e.start}): TOML files must be UTF-8") from None
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: invalid TOML: {e}") from None
    except RecursionError:
        # tomllib parses nested arrays and inline tables recursively.
        raise SceneError(
            f"{path}: invalid TOML: arrays or inline tables nested too deeply for the "
            f"parser (Python's recursion limit, {sys.getrecursionlimit()})"
        ) from None
    try:
        return _Reader(path.parent).scene(data, path.stem)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
