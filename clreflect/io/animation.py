"""The `[animation]` table of a scene file, read into a `clreflect.scene.animation.Animation`.

::

    [animation]
    frames = 120                # frames 0 .. 119
    fps = 30

    [animation.camera]          # either an orbit ...
    orbit = { target = [0, 1, 0], radius = 4, height = 0.6, turns = 1, start_angle = 0 }
    # ... or keyframes (position / target / fov_y; every key gives the same fields)
    # interpolation = "catmull-rom"     # or "linear" (the default)
    # keys = [{ frame = 0, position = [0, 1.6, 4], target = [0, 1, 0] },
    #         { frame = 119, position = [3, 1.6, 0], target = [0, 1, 0] }]

    [[animation.objects]]       # keyframed transforms of the object named `name`
    name = "crate"
    interpolation = "linear"
    keys = [{ frame = 0, rotation = [0, 0, 0] }, { frame = 119, rotation = [0, 360, 0] }]

Errors name the field, e.g. ``animation.camera.keys: a path needs at least two keyframes, got 1``.
"""

from __future__ import annotations

from ..scene.animation import CAMERA_FIELDS, INTERPOLATIONS, OBJECT_FIELDS, Animation, Key, Keyframes, Orbit
from ..scene.model import SceneError
from .tables import Table

ANIMATION_KEYS = ("frames", "fps", "camera", "objects")
CAMERA_PATH_KEYS = ("orbit", "keys", "interpolation")
ORBIT_KEYS = ("target", "radius", "height", "turns", "start_angle")
OBJECT_PATH_KEYS = ("name", "keys", "interpolation")


def _relocated(where: str, exc: SceneError) -> SceneError:
    """A model error ("field: message") placed at `where` in the file."""
    return SceneError(f"{where}.{exc}" if where else str(exc))


def _keyframes(t: Table, fields: tuple) -> Keyframes:
    """A path from a table with `keys` (array of tables) and an optional `interpolation`."""
    interpolation = t.choice("interpolation", INTERPOLATIONS, "linear")
    if "keys" not in t:
        raise SceneError(f"{t.where}: missing required key 'keys'")
    keys = []
    for where, item in t.tables("keys"):
        k = Table(item, where, ("frame",) + fields)
        kwargs = {"frame": k.integer("frame")}
        for name in fields:
            if name == "fov_y" and name in k:
                kwargs[name] = k.number(name)
            elif name == "scale" and name in k:
                kwargs[name] = k.numbers(name, 3, scalar=True)
            elif name in k:
                kwargs[name] = k.numbers(name, 3)
        try:
            keys.append(Key(**kwargs))
        except SceneError as exc:
            raise _relocated(where, exc) from None
    try:
        return Keyframes(tuple(keys), interpolation)
    except SceneError as exc:
        raise _relocated(t.where, exc) from None


def _camera_path(t: Table):
    if ("orbit" in t) == ("keys" in t):
        raise SceneError(f"{t.where}: give exactly one of 'orbit' (a table) or 'keys' (keyframes)")
    if "orbit" in t:
        if "interpolation" in t:
            raise t.error("interpolation", "an orbit has no interpolation (it is a closed-form circle)")
        o = t.table("orbit", ORBIT_KEYS)
        kwargs = {}
        if "target" in o:
            kwargs["target"] = o.numbers("target", 3)
        for key in ("radius", "height", "turns", "start_angle"):
            if key in o:
                kwargs[key] = o.number(key)
        try:
            return Orbit(**kwargs)
        except SceneError as exc:
            message = str(exc).removeprefix("orbit.")
            raise _relocated(o.where, SceneError(message)) from None
    return _keyframes(t, CAMERA_FIELDS)


def read_animation(t: Table) -> Animation:
    """The Animation of an `[animation]` table (keys checked against ANIMATION_KEYS)."""
    frames = t.integer("frames")
    fps = t.number("fps", 30.0)
    camera = _camera_path(t.table("camera", CAMERA_PATH_KEYS)) if "camera" in t else None
    objects = {}
    for where, item in t.tables("objects"):
        o = Table(item, where, OBJECT_PATH_KEYS)
        name = o.string("name")
        if name in objects:
            raise o.error("name", f"object {name!r} is animated twice")
        objects[name] = _keyframes(o, OBJECT_FIELDS)
    try:
        return Animation(frames=frames, fps=fps, camera=camera, objects=objects)
    except SceneError as exc:
        message = str(exc).removeprefix("animation.")
        raise _relocated(t.where, SceneError(message)) from None
