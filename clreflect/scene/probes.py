"""Reflection probes: where each reflective object's cube map is captured, and its proxies.

Everything here is world space and plain NumPy, shared by the renderer and the benchmarks.
The environment of a reflective object is every other object in the scene.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from .model import CUBE_MAP_METHODS, Scene

# GL cube-map faces 0..5 = +X, -X, +Y, -Y, +Z, -Z: each face's axis and the up vector GL
# applications render it with (world space).
FACE_AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
FACE_UPS = np.array([[0, -1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0], [0, -1, 0]], float)

# Cube faces chosen from the reflector's screen size stay within these bounds.
MIN_AUTO_CUBE = 64
MAX_AUTO_CUBE = 512


@dataclass(frozen=True)
class Probe:
    """One reflective object's capture set-up.

    Attributes
    ----------
    object_index : index into scene.objects.
    center : (3,) float64, the capture centre B' (the object's bounding-box centre).
    cube_size : face edge in texels.
    method : lookup method name.
    box_min, box_max : (3,) float64, the box proxy.
    radius : sphere proxy radius.
    distance : h of the paper's correction.
    near, far : the cube-face cameras' clip planes.
    """

    object_index: int
    center: np.ndarray
    cube_size: int
    method: str
    box_min: np.ndarray
    box_max: np.ndarray
    radius: float
    distance: float
    near: float
    far: float


def environment_bounds(scene: Scene, object_index: int) -> Tuple[np.ndarray, np.ndarray]:
    """AABB of every object but `object_index` (the reflector itself), world space."""
    others = [o.world_positions() for i, o in enumerate(scene.objects) if i != object_index]
    if not others:
        lo, hi = scene.bounds()
        return lo - 1.0, hi + 1.0
    pts = np.concatenate(others)
    return pts.min(0), pts.max(0)


def mean_box_distance(center: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Mean distance from `center` to the box walls along the six axis directions."""
    d = np.concatenate([hi - center, center - lo])
    return float(np.mean(np.abs(d)))


def auto_cube_size(scene: Scene, center: np.ndarray, extent: float) -> int:
    """A face size whose texels are about as dense as the reflector's pixels on screen.

    A face spans 90 degrees; a reflector of radius `extent` at distance D covers about
    2 * extent / (D tan(fov/2)) * H/2 pixels, and a mirror shows the whole sphere of
    directions on that disc, so about that many texels per 90 degrees suffice.
    """
    cam = scene.camera
    dist = max(float(np.linalg.norm(np.subtract(cam.position, center))), 1e-6)
    pixels = extent / (dist * np.tan(np.radians(cam.fov_y) / 2.0)) * cam.height
    size = 1 << int(np.ceil(np.log2(max(pixels, 1.0))))
    return int(np.clip(size, MIN_AUTO_CUBE, MAX_AUTO_CUBE))


def plan_probes(scene: Scene) -> Tuple[Probe, ...]:
    """A Probe for every object with reflectivity > 0 whose method uses a cube map (all but
    "traced"), in scene order."""
    lo_all, hi_all = scene.bounds()
    diag = float(np.linalg.norm(hi_all - lo_all)) or 1.0
    probes = []
    for i, obj in enumerate(scene.objects):
        if not obj.is_reflective or obj.reflection.method not in CUBE_MAP_METHODS:
            continue
        pts = obj.world_positions()
        center = 0.5 * (pts.min(0) + pts.max(0))
        extent = 0.5 * float(np.max(pts.max(0) - pts.min(0)))
        refl = obj.reflection
        if refl.box_min is not None:
            box_min, box_max = np.asarray(refl.box_min, float), np.asarray(refl.box_max, float)
        else:
            box_min, box_max = environment_bounds(scene, i)
        fitted = mean_box_distance(center, box_min, box_max)
        probes.append(
            Probe(
                object_index=i,
                center=center,
                cube_size=refl.cube_size or auto_cube_size(scene, center, extent),
                method=refl.method,
                box_min=box_min,
                box_max=box_max,
                radius=refl.radius or fitted,
                distance=refl.distance or fitted,
                near=1e-3 * diag,
                far=4.0 * diag,
            )
        )
    return tuple(probes)


def cube_face_view_matrices(center) -> np.ndarray:
    """GL cube-face cameras at `center`: gluLookAt(center, center + axis, up) per face.

    Each is a proper rotation (det +1) looking down its face's axis with the GL up
    vectors (+X, -X: -Y; +Y: +Z; -Y: -Z; +Z, -Z: -Y) and a 90 degree field of view.
    A camera whose pixel row 0 is at the top (nx = 2(i + .5)/s - 1,
    ny = 1 - 2(j + .5)/s, view ray (nx, ny, -1)) sees texel [row s - 1 - j, col i]
    through pixel (i, j): up in these views is the direction of increasing t, so
    such an image must be stored bottom row first (as a GL framebuffer is) to
    give the [row = t * size] layout.

    Parameters
    ----------
    center : (3,) float, world space.

    Returns
    -------
    (6, 4, 4) float64 view_from_world matrices, view space looking down -Z.
    """
    c = np.asarray(center, dtype=np.float64).reshape(3)
    right = np.cross(FACE_AXES, FACE_UPS)
    up = np.cross(right, FACE_AXES)
    m = np.zeros((6, 4, 4))
    m[:, 0, :3], m[:, 1, :3], m[:, 2, :3] = right, up, -FACE_AXES
    m[:, :3, 3] = -np.einsum("fij,j->fi", m[:, :3, :3], c)
    m[:, 3, 3] = 1.0
    return m
