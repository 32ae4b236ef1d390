"""Animation: how a scene changes over numbered frames.

An `Animation` has a frame count, a frame rate, an optional camera path and keyframed
object transforms. `scene_at(scene, animation, frame)` is the scene of one frame: the
camera from its path, each animated object with its interpolated position, rotation and
scale (so that reflections of a moving object update), everything else the very same
Python objects as in `scene`. A frame that moves only the camera therefore keeps
`scene.objects`, `scene.lights` and `scene.environment` by identity, which is what the
pipeline needs to recognise a camera-only change (and, with
`RenderSettings.reuse_cube_maps`, to keep the cube faces).

Camera paths:

* `Orbit` — the eye circles `target` at `radius` in the horizontal plane, `height` above
  it, `turns` times over the animation, looking at `target`. At frame f of F the angle
  from +Z towards +X is ``start_angle + 360 * turns * f / F`` degrees, so a one-turn
  orbit loops without repeating its first frame.
* `Keyframes` — `Key`s at frame numbers giving position / target / fov_y, interpolated
  per frame (linear, or Catmull-Rom through every key); frames before the first key or
  after the last hold that key.

Object transforms are `Keyframes` whose keys give position / rotation / scale.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping, Optional, Tuple

import numpy as np

from .model import Camera, Object, Scene, SceneError, Vec3, check_choice, check_float, check_int, check_vec3

INTERPOLATIONS = ("linear", "catmull-rom")
CAMERA_FIELDS = ("position", "target", "fov_y")
OBJECT_FIELDS = ("position", "rotation", "scale")
MAX_FRAMES = 1_000_000


@dataclass(frozen=True)
class Key:
    """The values of some fields at one frame; fields left None are not keyed here.

    position, target : camera keys (world space); position, rotation (degrees, as
    `Object.rotation`), scale : object keys; fov_y : camera key (degrees).
    """

    frame: int
    position: Optional[Vec3] = None
    target: Optional[Vec3] = None
    fov_y: Optional[float] = None
    rotation: Optional[Vec3] = None
    scale: Optional[Vec3] = None

    def __post_init__(self):
        object.__setattr__(self, "frame", check_int(self.frame, "frame", lo=0, hi=MAX_FRAMES))
        for name in ("position", "target", "rotation"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, check_vec3(getattr(self, name), name))
        if self.scale is not None:
            scale = self.scale
            if isinstance(scale, (int, float)) and not isinstance(scale, bool):
                scale = (scale, scale, scale)
            object.__setattr__(self, "scale", check_vec3(scale, "scale"))
        if self.fov_y is not None:
            object.__setattr__(
                self, "fov_y", check_float(self.fov_y, "fov_y", lo=0.0, hi=180.0, lo_open=True, hi_open=True)
            )

    @property
    def fields(self) -> tuple:
        """The names of the fields this key gives, in declaration order."""
        return tuple(f for f in ("position", "target", "fov_y", "rotation", "scale") if getattr(self, f) is not None)


@dataclass(frozen=True)
class Keyframes:
    """A path through `keys` (at least two, frames strictly increasing, every key giving
    the same fields), interpolated "linear" or "catmull-rom"."""

    keys: Tuple[Key, ...]
    interpolation: str = "linear"

    def __post_init__(self):
        keys = tuple(self.keys)
        check_choice(self.interpolation, "interpolation", INTERPOLATIONS)
        if len(keys) < 2:
            raise SceneError(f"keys: a path needs at least two keyframes, got {len(keys)}")
        for i, key in enumerate(keys):
            if not isinstance(key, Key):
                raise SceneError(f"keys[{i}]: expected a Key, got {type(key).__name__}")
        for i in range(1, len(keys)):
            if keys[i].frame <= keys[i - 1].frame:
                raise SceneError(
                    f"keys[{i}].frame: frames must increase, got {keys[i].frame} after {keys[i - 1].frame}"
                )
        fields = keys[0].fields
        if not fields:
            raise SceneError("keys[0]: a key must give at least one value")
        for i, key in enumerate(keys):
            if key.fields != fields:
                raise SceneError(
                    f"keys[{i}]: gives {', '.join(key.fields) or 'nothing'}, but keys[0] gives "
                    f"{', '.join(fields)}: every key of a path gives the same fields"
                )
        object.__setattr__(self, "keys", keys)

    @property
    def fields(self) -> tuple:
        return self.keys[0].fields

    def at(self, frame: float) -> dict:
        """field -> interpolated value (tuples of floats, or a float for fov_y) at `frame`."""
        times = np.array([k.frame for k in self.keys], np.float64)
        out = {}
        for name in self.fields:
            values = np.array([np.atleast_1d(getattr(k, name)) for k in self.keys], np.float64)
            value = _interpolate(times, values, float(frame), self.interpolation)
            out[name] = float(value[0]) if name == "fov_y" else tuple(float(v) for v in value)
        return out


def _interpolate(times: np.ndarray, values: np.ndarray, t: float, interpolation: str) -> np.ndarray:
    """values (n, d) at increasing `times` (n,), evaluated at `t` (held outside the keys).

    Catmull-Rom is the cubic Hermite spline whose tangent at an inner key is the chord
    between its neighbours over their time span (at the end keys, the one-sided chord):
    it passes through every key, and for evenly spaced keys it is the uniform Catmull-Rom
    spline.
    """
    if t <= times[0]:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    i = int(np.searchsorted(times, t, side="right")) - 1
    t0, t1 = times[i], times[i + 1]
    span = t1 - t0
    s = (t - t0) / span
    p0, p1 = values[i], values[i + 1]
    if interpolation == "linear":
        return p0 + (p1 - p0) * s

    def tangent(k):
        lo, hi = max(k - 1, 0), min(k + 1, len(times) - 1)
        return (values[hi] - values[lo]) / (times[hi] - times[lo])

    m0, m1 = tangent(i) * span, tangent(i + 1) * span
    s2, s3 = s * s, s * s * s
    return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1


@dataclass(frozen=True)
class Orbit:
    """The eye circling `target` (see the module docstring); degrees for `start_angle`."""

    target: Vec3 = (0.0, 0.0, 0.0)
    radius: float = 5.0
    height: float = 0.0
    turns: float = 1.0
    start_angle: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "target", check_vec3(self.target, "orbit.target"))
        object.__setattr__(self, "radius", check_float(self.radius, "orbit.radius", lo=0.0, lo_open=True))
        object.__setattr__(self, "height", check_float(self.height, "orbit.height"))
        object.__setattr__(self, "turns", check_float(self.turns, "orbit.turns"))
        object.__setattr__(self, "start_angle", check_float(self.start_angle, "orbit.start_angle"))

    def at(self, frame: float, frames: int) -> dict:
        """{"position", "target"} at `frame` of an animation of `frames` frames."""
        angle = math.radians(self.start_angle + 360.0 * self.turns * frame / frames)
        x, y, z = self.target
        return {
            "position": (x + self.radius * math.sin(angle), y + self.height, z + self.radius * math.cos(angle)),
            "target": self.target,
        }


@dataclass(frozen=True, eq=False)
class Animation:
    """`frames` frames shown at `fps`; `camera` an Orbit, Keyframes (of position / target /
    fov_y) or None (the scene's camera throughout); `objects` maps an object's name to
    Keyframes of position / rotation / scale."""

    frames: int
    fps: float = 30.0
    camera: Orbit | Keyframes | None = None
    objects: Mapping[str, Keyframes] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "frames", check_int(self.frames, "animation.frames", lo=1, hi=MAX_FRAMES))
        object.__setattr__(self, "fps", check_float(self.fps, "animation.fps", lo=0.0, hi=1000.0, lo_open=True))
        if self.camera is not None and not isinstance(self.camera, (Orbit, Keyframes)):
            raise SceneError(f"animation.camera: expected an Orbit or Keyframes, got {type(self.camera).__name__}")
        if isinstance(self.camera, Keyframes):
            for name in self.camera.fields:
                if name not in CAMERA_FIELDS:
                    raise SceneError(f"animation.camera: a camera key gives {', '.join(CAMERA_FIELDS)}, not {name!r}")
        objects = dict(self.objects)
        for name, path in objects.items():
            if not isinstance(path, Keyframes):
                raise SceneError(f"animation.objects[{name!r}]: expected Keyframes, got {type(path).__name__}")
            for f in path.fields:
                if f not in OBJECT_FIELDS:
                    raise SceneError(
                        f"animation.objects[{name!r}]: an object key gives {', '.join(OBJECT_FIELDS)}, not {f!r}"
                    )
        object.__setattr__(self, "objects", objects)

    @property
    def moves_objects(self) -> bool:
        return bool(self.objects)

    def check(self, scene: Scene) -> None:
        """Raises SceneError unless every animated object name names exactly one object of `scene`."""
        names = [o.name for o in scene.objects]
        for name in self.objects:
            count = names.count(name)
            if count != 1:
                what = "no object" if count == 0 else f"{count} objects"
                raise SceneError(f"animation.objects: {what} named {name!r} in the scene (objects: {', '.join(names)})")

    def camera_at(self, camera: Camera, frame: int) -> Camera:
        """`camera` moved along the path at `frame` (the same object when there is no path)."""
        if self.camera is None:
            return camera
        values = self.camera.at(frame, self.frames) if isinstance(self.camera, Orbit) else self.camera.at(frame)
        return dataclasses.replace(camera, **values)


def scene_at(scene: Scene, animation: Animation, frame: int) -> Scene:
    """The scene of `frame` (0 .. animation.frames - 1); see the module docstring."""
    frame = check_int(frame, "frame", lo=0, hi=animation.frames - 1)
    animation.check(scene)
    camera = animation.camera_at(scene.camera, frame)
    if not animation.objects:
        return dataclasses.replace(scene, camera=camera) if camera is not scene.camera else scene
    objects = tuple(
        _moved(o, animation.objects[o.name], frame) if o.name in animation.objects else o for o in scene.objects
    )
    return dataclasses.replace(scene, camera=camera, objects=objects)


def _moved(obj: Object, path: Keyframes, frame: int) -> Object:
    return dataclasses.replace(obj, **path.at(frame))
