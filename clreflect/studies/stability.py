"""Where methods fail: parameter sweeps of every reflection method and of the rasterizer.

Each *sweep* moves one parameter of a scene from where a method is comfortable
towards where it breaks, and measures the error at every point against an exact
reference:

* reflection sweeps: the mirror error (`clreflect.reference.accuracy.mirror_error`, mean
  absolute linear-RGB difference over the mirror's pixels) of each lookup
  method against the ray-traced truth; the stated bound is `REFLECTION_BOUND`;
* rasterizer sweeps: pixels whose visible triangle differs from a float64
  ray cast through the pixel centre (away from edges and the near plane, where
  snapping decides), plus holes and double hits found by rendering every
  triangle alone; the stated bound is zero.

Every point also records non-finite pixels and the fallback counters of
``Image.stats``. `run` returns the table rows, `plot` draws the chart, and
`write_table` writes CSV or JSON (``clreflect bench stability``).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Sequence

import numpy as np
import trimesh

from ..reference.accuracy import FALLBACK_STATS, mirror_error
from ..scene import model as scene_mod
from ..scene import primitives
from ..scene.model import Camera, Material, Mesh, Object, Reflection, Scene
from ..scenes.mirror import floor_box, mirror_sphere, room, with_reflection

REFLECTION_METHODS = ("classic", "paper", "sphere", "box", "depth")

REFLECTION_BOUND = 0.05
"""Mirror MAE (linear RGB, peak 1) a method must stay under to count as working.
About a fifth of the classic lookup's typical error; the box and depth lookups at
128 texels stay under it wherever their proxy holds (README error table)."""

RASTER_BOUND = 0
"""Wrong pixels (visibility, holes, double hits) the rasterizer may produce: none."""

EDGE_PX = 0.1
"""Pixel centres nearer than this to a projected edge are decided by snapping (1/16 px)."""

CUBE_SIZE = 128
"""Cube-map face size of every reflection sweep but the cube-size sweep."""


@dataclass(frozen=True)
class Sweep:
    """One parameter moving towards a failure region.

    Attributes
    ----------
    name : short identifier, e.g. "flatness".
    label : the parameter's axis label.
    values : the parameter's values, comfortable first.
    build : reflection sweeps: ``build(value, method, width, height) -> Scene``;
        rasterizer sweeps: ``build(value, width, height) -> Scene``.
    kind : "reflection" or "raster".
    log_x : draw the parameter on a log axis.
    """

    name: str
    label: str
    values: tuple
    build: Callable[..., Scene]
    kind: str
    log_x: bool = False


# ---- reflection scenes --------------------------------------------------------------------


def _mirror(mesh: Mesh, method: str, cube_size: int = CUBE_SIZE, cull: str = "back", **placement) -> Object:
    material = Material(color=(0.0, 0.0, 0.0), reflectivity=1.0, cull=cull)
    return Object(mesh, material, reflection=Reflection(method=method, cube_size=cube_size), name="mirror", **placement)


def _camera(position, target, width: int, height: int) -> Camera:
    return Camera(position=position, target=target, fov_y=60.0, width=width, height=height, near=0.05, far=50.0)


def _room_scene(name: str, camera: Camera, *objects: Object) -> Scene:
    return Scene(camera=camera, objects=room() + objects, name=name)


def flatness_scene(thickness: float, method: str, width: int, height: int) -> Scene:
    """A mirror ellipsoid squashed along its facing axis to `thickness` of its width."""
    mesh = primitives.sphere(1.0, 96, 48)
    mirror = _mirror(
        mesh, method, position=(0.3, 1.6, -0.8), rotation=(0.0, 25.0, 0.0), scale=(1.2, 1.2, 1.2 * thickness)
    )
    return _room_scene(
        "flatness", _camera((-0.6, 2.0, 3.2), (0.3, 1.5, -0.8), width, height), floor_box((-1.3, 0.7, 0.3)), mirror
    )


def gap_scene(gap: float, method: str, width: int, height: int) -> Scene:
    """A mirror ball grown in the empty room until `gap` is left to floor and ceiling."""
    radius = 2.0 - gap
    mirror = _mirror(primitives.sphere(radius, 96, 48), method, position=(0.0, 2.0, -0.6))
    return _room_scene("environment_gap", _camera((0.3, 2.2, 3.6), (0.0, 2.0, -0.6), width, height), mirror)


def offcentre_scene(offset: float, method: str, width: int, height: int) -> Scene:
    """A 0.6 mirror ball moved `offset` from the room's centre towards the right wall."""
    mirror = _mirror(primitives.sphere(0.6, 64, 32), method, position=(offset, 2.0, -0.6))
    return _room_scene("off_centre", _camera((0.0, 2.2, 3.6), (offset, 2.0, -0.6), width, height), mirror)


def proxy_scene(scale: float, method: str, width: int, height: int) -> Scene:
    """A 0.8 mirror ball with its proxies given explicitly at `scale` times the room.

    Below scale ~0.4 the ball sticks out of the box proxy and below ~0.35 out of
    the sphere proxy, so lookups fall back (counted in the stats).
    """
    mirror = _mirror(primitives.sphere(0.8, 64, 32), method, position=(0.5, 1.8, -0.5))
    scene = _room_scene("proxy_scale", _camera((-0.6, 2.2, 3.2), (0.5, 1.8, -0.5), width, height), mirror)
    centre, half = np.array([0.0, 2.0, 0.0]), scale * np.array([4.0, 2.0, 4.0])
    return with_reflection(
        scene, box_min=tuple(centre - half), box_max=tuple(centre + half), radius=3.0 * scale, distance=3.0 * scale
    )


def grazing_scene(n_dot_v: float, method: str, width: int, height: int) -> Scene:
    """A flat two-sided 2.4 mirror seen from 3 units at the angle whose cosine is `n_dot_v`."""
    angle = math.acos(n_dot_v)
    centre = np.array([0.0, 2.0, -1.5])
    eye = centre + 3.0 * np.array([math.sin(angle), 0.05, math.cos(angle)])
    mirror = _mirror(
        primitives.plane((2.4, 2.4)), method, cull="none", position=tuple(centre), rotation=(90.0, 0.0, 0.0)
    )
    return _room_scene(
        "grazing", _camera(tuple(eye), tuple(centre), width, height), floor_box((2.2, 0.6, -0.4), size=1.2), mirror
    )


def off_proxy_scene(distance: float, method: str, width: int, height: int) -> Scene:
    """A 0.8 mirror ball and a 1.2 crate standing `distance` in front of the left wall."""
    mirror = _mirror(primitives.sphere(0.8, 64, 32), method, position=(0.6, 1.5, -0.6))
    crate = floor_box((-4.0 + 0.6 + distance, 0.6, 0.4), size=1.2, rotation=(0.0, 0.0, 0.0))
    return _room_scene("off_proxy", _camera((-0.6, 2.0, 3.2), (0.4, 1.3, -0.4), width, height), crate, mirror)


def cube_scene(size: int, method: str, width: int, height: int) -> Scene:
    """`clreflect.scenes.mirror.mirror_sphere` at cube-map face size `size`."""
    return mirror_sphere(int(size), method, width=width, height=height)


# ---- rasterizer scenes --------------------------------------------------------------------


def _mesh(positions, faces, name: str) -> Mesh:
    positions = np.asarray(positions, np.float64)
    return Mesh(positions, np.tile((0.0, 0.0, 1.0), (len(positions), 1)), np.zeros((len(positions), 2)), faces, name)


def _box_mesh(inward: bool = False) -> Mesh:
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    faces = np.asarray(box.faces)
    return _mesh(box.vertices, faces[:, ::-1] if inward else faces, "box")


def _raster_camera(width: int, height: int, **kwargs) -> Camera:
    return Camera(
        **{
            "position": (0.0, 0.0, 0.0),
            "target": (0.0, 0.0, -1.0),
            "fov_y": 60.0,
            "width": width,
            "height": height,
            "near": 0.05,
            "far": 1e4,
            **kwargs,
        }
    )


def triangle_size_scene(pixels: float, width: int, height: int) -> Scene:
    """A closed box whose front face, 1 unit from the eye and facing it, is `pixels` wide.

    It is turned about the view axis only, so the front face stays at distance 1
    and its corners reach `pixels` / 2 off the centre (beyond the guard band for
    the largest sizes).
    """
    cam = _raster_camera(width, height, far=1e9)
    # A unit of width at distance 1 spans height / (2 tan 30 deg) pixels.
    size = pixels * 2.0 * math.tan(math.radians(30.0)) / height
    box = Object(
        _box_mesh(),
        position=(0.02 * size, 0.03 * size, -1.0 - 0.5 * size),
        rotation=(0.0, 0.0, 17.0),
        scale=size,
        name="box",
    )
    return Scene(camera=cam, objects=(box,), name="triangle_size")


def guard_band_scene(pixels: float, width: int, height: int) -> Scene:
    """A quad with one corner in view and three `pixels` outside it; the shared diagonal crosses the view."""
    cam = _raster_camera(width, height)
    unit = 2.0 * math.tan(math.radians(30.0)) / height  # world units per pixel at distance 1
    d = pixels * unit
    corners = [
        (-0.2 * width * unit, -0.1 * height * unit, -1.0),
        (d, -0.7 * d, -1.0),
        (1.3 * d, 0.9 * d, -1.0),
        (-0.6 * d, 1.1 * d, -1.0),
    ]
    quad = Object(_mesh(corners, [[0, 1, 2], [0, 2, 3]], "quad"), name="quad")
    return Scene(camera=cam, objects=(quad,), name="guard_band")


def near_plane_scene(past_wall: float, width: int, height: int) -> Scene:
    """An inward-facing 2-unit room; the camera at `past_wall` units inside its +Z wall
    (negative: outside), so that wall crosses the near plane and lies behind the eye."""
    cam = _raster_camera(width, height, position=(0.13, 0.21, 1.0 - past_wall), target=(0.1, 0.15, -past_wall))
    walls = Object(_box_mesh(inward=True), scale=2.0, rotation=(0.0, 3.0, 0.0), name="room")
    return Scene(camera=cam, objects=(walls,), name="near_plane")


@contextmanager
def limits_lifted():
    """Lets `Scene` accept geometry beyond `scene.MAX_NEAR_CLIP_RANGE`, to measure why it is there."""
    saved = scene_mod.MAX_NEAR_CLIP_RANGE
    scene_mod.MAX_NEAR_CLIP_RANGE = math.inf
    try:
        yield
    finally:
        scene_mod.MAX_NEAR_CLIP_RANGE = saved


def coordinate_range_scene(ratio: float, width: int, height: int) -> Scene:
    """A two-triangle floor one unit below the eye whose near-clipped corners lie `ratio` x near away.

    Beyond `scene.MAX_NEAR_CLIP_RANGE` a Scene refuses this geometry; the sweep
    builds it with `limits_lifted` to show what the rasterizer would do.
    """
    near = 0.05
    cam = _raster_camera(
        width, height, position=(0.3, 1.0, 0.2), target=(0.3, 0.6, -2.0), near=near, far=10.0 * ratio * near
    )
    e = ratio * near / math.sqrt(2.0)
    floor = _mesh([(-e, 0, -e), (e, 0, -e), (e, 0, e), (-e, 0, e)], [[0, 3, 2], [0, 2, 1]], "floor")
    with limits_lifted():
        return Scene(camera=cam, objects=(Object(floor, name="floor"),), name="coordinate_range")


REFLECTION_SWEEPS = (
    Sweep(
        "flatness",
        "thickness / width (sphere -> slab)",
        (1.0, 0.5, 0.25, 0.1, 0.03),
        flatness_scene,
        "reflection",
        log_x=True,
    ),
    Sweep(
        "environment_gap",
        "gap to the walls (units)",
        (1.75, 1.5, 1.0, 0.5, 0.2, 0.05),
        gap_scene,
        "reflection",
        log_x=True,
    ),
    Sweep("off_centre", "offset from the room centre", (0.0, 1.0, 2.0, 2.8, 3.3), offcentre_scene, "reflection"),
    Sweep(
        "proxy_scale", "proxy size / room size", (1.0, 0.7, 0.5, 0.35, 0.2, 0.1), proxy_scene, "reflection", log_x=True
    ),
    Sweep(
        "grazing", "N.V at the mirror centre", (1.0, 0.7, 0.4, 0.2, 0.1, 0.05), grazing_scene, "reflection", log_x=True
    ),
    Sweep("off_proxy", "crate distance from the wall", (0.0, 0.8, 1.6, 2.4, 2.7), off_proxy_scene, "reflection"),
    Sweep("cube_size", "cube face size (texels)", (256, 128, 64, 32, 16), cube_scene, "reflection", log_x=True),
)
"""The reflection sweeps, each run for every method in `REFLECTION_METHODS`."""

RASTER_SWEEPS = (
    Sweep(
        "triangle_size",
        "box face width (pixels)",
        (0.05, 0.5, 5.0, 50.0, 500.0, 5e3, 5e4, 5e5),
        triangle_size_scene,
        "raster",
        log_x=True,
    ),
    Sweep(
        "guard_band",
        "vertices off screen (pixels)",
        (10.0, 1e3, 8e3, 3e4, 1e5, 1e6, 1e7),
        guard_band_scene,
        "raster",
        log_x=True,
    ),
    Sweep(
        "near_plane",
        "eye past the wall (units)",
        (-3.0, -0.5, -0.06, -0.04, 0.0, 0.04, 0.06, 0.5, 1.0),
        near_plane_scene,
        "raster",
    ),
    Sweep(
        "coordinate_range",
        "near-clipped vertex distance / near",
        (1e2, 1e3, 1e4, 9e4, 1e6, 4e7, 2e8),
        coordinate_range_scene,
        "raster",
        log_x=True,
    ),
)
"""The rasterizer sweeps."""

SWEEPS = REFLECTION_SWEEPS + RASTER_SWEEPS


# ---- exact rasterizer reference ----------------------------------------------------------


def _scene_triangles(scene: Scene):
    """World-space (n, 3, 3) float64 triangles, their cull modes (n,) and global ids (n,)."""
    tris, cull = [], []
    for o in scene.objects:
        p = o.world_positions()
        tris.append(p[o.mesh.faces])
        cull += [o.material.cull] * o.mesh.num_tris
    return np.concatenate(tris), np.array(cull), np.arange(len(cull))


def reference_visibility(scene: Scene) -> dict:
    """Exact float64 visibility of a scene's triangles through every pixel centre.

    A ray hits a triangle (Moeller-Trumbore, float64) if its view depth is in
    [near, far] and the triangle faces the eye or its object is two-sided.
    Meant for scenes of a few dozen triangles (it is O(pixels x triangles)).

    Parameters
    ----------
    scene : the scene.

    Returns
    -------
    dict with ``tri_id`` (H, W) int, nearest triangle or -1; ``ambiguous`` (H, W)
    bool, pixel centres within `EDGE_PX` of any projected edge, of the edge that
    near-plane clipping adds, or within 0.1 % of the near plane (snapping and
    clipping decide those); ``silhouette`` (H, W)
    bool, centres within `EDGE_PX` of an edge not shared by two front faces (the
    near-clipped edges included).
    """
    cam = scene.camera
    w, h = cam.width, cam.height
    origins, dirs = cam.primary_rays()
    eye = origins[0]
    forward = -cam.world_from_view[:3, 2]
    tris, cull, ids = _scene_triangles(scene)
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    normal = np.cross(e1, e2)
    pvec = np.cross(dirs[:, None, :], e2[None])  # (P, T, 3)
    det = np.einsum("ptk,tk->pt", pvec, e1)
    safe = np.where(det == 0.0, 1.0, det)
    tvec = eye - tris[:, 0]  # (T, 3)
    u = np.einsum("ptk,tk->pt", pvec, tvec) / safe
    qvec = np.cross(tvec, e1)  # (T, 3)
    v = np.einsum("pk,tk->pt", dirs, qvec) / safe
    t = np.einsum("tk,tk->t", qvec, e2)[None] / safe
    depth = t * (dirs @ forward)[:, None]
    facing = (np.einsum("pk,tk->pt", dirs, normal) < 0.0) | (cull == "none")[None]
    inside = (det != 0.0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    hit = inside & facing & (depth >= cam.near) & (depth <= cam.far)
    t_hit = np.where(hit, t, np.inf)
    nearest = np.argmin(t_hit, axis=1)
    tri_id = np.where(np.isfinite(t_hit.min(axis=1)), ids[nearest], -1)
    near_band = (inside & facing & (np.abs(depth - cam.near) <= 1e-3 * cam.near)).any(axis=1)

    # Edge lines in screen space from homogeneous clip coordinates: exact also for
    # vertices behind the eye. Distance in pixels from each centre to each line.
    clip = np.concatenate([tris, np.ones(tris.shape[:2] + (1,))], -1) @ cam.clip_from_world.T
    hom = clip[..., [0, 1, 3]]  # (T, 3, 3)
    front = np.linalg.det(hom) > 0.0
    jj, ii = np.divmod(np.arange(w * h), w)
    q = np.stack([2 * (ii + 0.5) / w - 1, 1 - 2 * (jj + 0.5) / h, np.ones(w * h)], -1)
    edge_count = {}
    for k in range(len(tris)):
        for a in range(3):
            key = tuple(sorted((tuple(tris[k, (a + 1) % 3]), tuple(tris[k, (a + 2) % 3]))))
            edge_count.setdefault(key, []).append((k, a))
    near_edge = np.zeros(w * h, bool)
    near_silhouette = np.zeros(w * h, bool)
    for uses in edge_count.values():
        k, a = uses[0]
        line = np.cross(hom[k, (a + 1) % 3], hom[k, (a + 2) % 3])
        grad = math.hypot(line[0] * 2 / w, line[1] * 2 / h)
        close = np.abs(q @ line) <= EDGE_PX * max(grad, 1e-300)
        near_edge |= close
        shared_front = len(uses) == 2 and all(front[kk] or cull[kk] == "none" for kk, _ in uses)
        if not shared_front:
            near_silhouette |= close
    # The edge that near-plane clipping adds: where the triangle's plane meets the near plane,
    # the line of NDC points whose 1/w, a plane over NDC (Olano-Greer: the corners' cross
    # products over the determinant), is 1/near. A depth band (near_band) alone misses it where
    # the plane passes closer to the eye than `near`: depth then changes so fast across the
    # screen that centres a fraction of a subpixel from the edge lie outside the band.
    for k in np.flatnonzero(
        ((clip[..., 2] + clip[..., 3]) < 0.0).any(1) & ((clip[..., 2] + clip[..., 3]) >= 0.0).any(1)
    ):
        h0, h1, h2 = hom[k]
        det_k = np.linalg.det(hom[k])
        if det_k == 0.0:
            continue
        line = (np.cross(h1, h2) + np.cross(h2, h0) + np.cross(h0, h1)) / det_k - (0.0, 0.0, 1.0 / cam.near)
        grad = math.hypot(line[0] * 2 / w, line[1] * 2 / h)
        close = np.abs(q @ line) <= EDGE_PX * max(grad, 1e-300)
        near_edge |= close
        near_silhouette |= close
    return dict(
        tri_id=tri_id.reshape(h, w),
        ambiguous=(near_edge | near_band).reshape(h, w),
        silhouette=(near_silhouette | near_band).reshape(h, w),
    )


def single_triangle_scene(scene: Scene, tri: int) -> Scene:
    """`scene` with only its global triangle `tri` (same object, transform and material)."""
    first = 0
    for o in scene.objects:
        if tri < first + o.mesh.num_tris:
            m = o.mesh
            one = Mesh(m.positions, m.normals, m.uvs, m.faces[tri - first][None], m.name)
            with limits_lifted():
                return dataclasses.replace(scene, objects=(dataclasses.replace(o, mesh=one),))
        first += o.mesh.num_tris
    raise IndexError(f"triangle {tri} out of range [0, {first})")


def raster_check(renderer, scene: Scene) -> dict:
    """Rendered visibility of a small scene against `reference_visibility`.

    Parameters
    ----------
    renderer : a `clreflect.Renderer`.
    scene : a scene of a few dozen triangles.

    Returns
    -------
    dict: ``wrong`` (pixels, away from edges, whose triangle differs from the
    reference), ``holes`` (covered by the reference, away from silhouettes, but
    by no triangle rendered alone), ``doubles`` (pixels covered by two or more
    triangles rendered alone; a scene's triangles must not overlap on screen),
    ``nonfinite`` (NaN or Inf values in rgb and distance), ``pixels`` (measured)
    and ``clipped_pieces``.
    """
    image = renderer.render(scene)
    ref = reference_visibility(scene)
    count = np.zeros(image.tri_id.shape, np.int32)
    for tri in range(scene.num_tris):
        alone = renderer.render(single_triangle_scene(scene, tri))
        count += alone.tri_id >= 0
    clear = ~ref["ambiguous"]
    ids = np.where(image.tri_id >= 0, image.tri_id, -1)
    return dict(
        wrong=int(((ids != ref["tri_id"]) & clear).sum()),
        holes=int(((count == 0) & (ref["tri_id"] >= 0) & ~ref["silhouette"]).sum()),
        doubles=int((count >= 2).sum()),
        nonfinite=int((~np.isfinite(image.rgb)).sum() + (~np.isfinite(image.distance)).sum()),
        pixels=int(clear.sum()),
        clipped_pieces=image.stats["clipped_pieces"],
    )


# ---- running ------------------------------------------------------------------------------


def reflection_point(
    sweep: Sweep, value, renderer, width: int = 160, height: int = 120, methods: Sequence[str] = REFLECTION_METHODS
) -> List[dict]:
    """The rows of every method at one `value` of a reflection sweep (see `run_reflection_sweep`)."""
    from ..reference.truth import render_truth

    rows = []
    truth = render_truth(sweep.build(value, methods[0], width, height))
    for method in methods:
        image = renderer.render(sweep.build(value, method, width, height))
        try:
            err = mirror_error(image.rgb, truth)
        except ValueError:  # the mirror is too small at this image size to measure
            err = dict(mae=math.nan, psnr=math.nan, pixels=0)
        nonfinite = int((~np.isfinite(image.rgb)).sum())
        rows.append(
            dict(
                sweep=sweep.name,
                kind=sweep.kind,
                parameter=sweep.label,
                value=value,
                method=method,
                error=err["mae"],
                psnr=err["psnr"],
                pixels=err["pixels"],
                nonfinite=nonfinite,
                fallbacks=sum(image.stats[k] for k in FALLBACK_STATS),
                within_bound=bool(not err["mae"] > REFLECTION_BOUND and nonfinite == 0),
            )
        )
    return rows


def run_reflection_sweep(
    sweep: Sweep,
    renderer,
    width: int = 160,
    height: int = 120,
    methods: Sequence[str] = REFLECTION_METHODS,
    progress=None,
) -> List[dict]:
    """Mirror error of every method at every point of a reflection sweep.

    Returns
    -------
    list of dict rows: sweep, parameter, value, method, error (MAE; NaN where
    the mirror has no measurable pixel at this size), psnr, pixels, nonfinite,
    fallbacks (sphere + box misses + depth escapes), within_bound (error not
    above `REFLECTION_BOUND` and no non-finite pixel). `progress`, a tqdm bar (or None), is
    advanced once per sweep value.
    """
    rows = []
    for value in sweep.values:
        rows += reflection_point(sweep, value, renderer, width, height, methods)
        if progress is not None:
            progress.update()
    return rows


def raster_point(sweep: Sweep, value, renderer, width: int = 64, height: int = 48) -> dict:
    """The row of one `value` of a rasterizer sweep (see `run_raster_sweep`)."""
    scene = sweep.build(value, width, height)
    check = raster_check(renderer, scene)
    error = check["wrong"] + check["holes"] + check["doubles"]
    refused = scene_mod.near_clip_reach(scene) > scene_mod.MAX_NEAR_CLIP_RANGE * scene.camera.near
    return dict(
        sweep=sweep.name,
        kind=sweep.kind,
        parameter=sweep.label,
        value=value,
        method="raster",
        error=error,
        **check,
        refused=bool(refused),
        within_bound=bool(error <= RASTER_BOUND and check["nonfinite"] == 0),
    )


def run_raster_sweep(sweep: Sweep, renderer, width: int = 64, height: int = 48, progress=None) -> List[dict]:
    """`raster_check` at every point of a rasterizer sweep.

    Returns
    -------
    list of dict rows: sweep, parameter, value, method ("raster"), error
    (wrong + holes + doubles pixels), the `raster_check` fields, refused (a
    Scene refuses this geometry unless built with `limits_lifted`) and within_bound.
    `progress`, a tqdm bar (or None), is advanced once per sweep value.
    """
    rows = []
    for value in sweep.values:
        rows.append(raster_point(sweep, value, renderer, width, height))
        if progress is not None:
            progress.update()
    return rows


def _point_task(renderer, shared, item) -> List[dict]:
    """The rows of one sweep value: item is (sweep, value, width, height)."""
    sweep, value, width, height = item
    if sweep.kind == "reflection":
        return reflection_point(sweep, value, renderer, width, height)
    return [raster_point(sweep, value, renderer, width, height)]


def run(
    renderer=None,
    width: int = 160,
    height: int = 120,
    sweeps: Sequence[Sweep] = SWEEPS,
    show_progress: bool = False,
    engine=None,
) -> List[dict]:
    """Every sweep's rows: reflection sweeps at `width` x `height`, rasterizer sweeps at 64 x 48.
    `show_progress` draws a progress bar on stderr, one step per sweep value.

    engine : a `clreflect.distributed.Engine` whose workers measure the sweep values as tasks
        (the rows are the same as in one process); None: `renderer` (default: a new one) here.
    """
    from tqdm import tqdm

    from ..distributed import in_process
    from ..render import Renderer

    if engine is None:
        engine = in_process(renderer if renderer is not None else Renderer())
    items = [
        (sweep, value, width, height) if sweep.kind == "reflection" else (sweep, value, 64, 48)
        for sweep in sweeps
        for value in sweep.values
    ]
    results = [None] * len(items)
    with tqdm(total=len(items), desc="stability", unit="point", disable=not show_progress) as bar:
        for i, rows in engine.map_unordered(_point_task, items):
            results[i] = rows
            bar.set_postfix_str(items[i][0].name)
            bar.update()
    return [row for rows in results for row in rows]


def breakpoints(rows: List[dict]) -> List[dict]:
    """Per sweep and method, the first value (in sweep order) whose error leaves the bound.

    Returns
    -------
    list of dict: sweep, method, holds_at_start (within the bound at the sweep's
    first, comfortable value), breaks_at (None if it never leaves the bound),
    first_error (the error at the first value), worst_error.
    """
    out = {}
    for row in rows:
        key = (row["sweep"], row["method"])
        entry = out.setdefault(
            key,
            dict(
                sweep=row["sweep"],
                method=row["method"],
                holds_at_start=row["within_bound"],
                breaks_at=None,
                first_error=row["error"],
                worst_error=row["error"],
            ),
        )
        entry["worst_error"] = max(entry["worst_error"], row["error"])
        if not row["within_bound"] and entry["breaks_at"] is None:
            entry["breaks_at"] = row["value"]
    return list(out.values())


def write_table(rows: List[dict], path) -> Path:
    """Writes the rows as CSV (``.csv``) or JSON (any other suffix); returns the path."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        keys = list(dict.fromkeys(k for row in rows for k in row))
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=keys)
            writer.writeheader()
            writer.writerows(rows)
    else:
        path.write_text(json.dumps(rows, indent=1))
    return path


def plot(rows: List[dict], path, dpi: int = 50) -> Path:
    """The stability chart: one panel per sweep, error against the parameter, the bound dashed,
    points outside it ringed in red.

    Parameters
    ----------
    rows : `run`'s rows.
    path : output .png.
    dpi : resolution (the default keeps the README's picture small).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    names = list(dict.fromkeys(row["sweep"] for row in rows))
    sweeps = {s.name: s for s in SWEEPS}
    cols = 4
    fig, axes = plt.subplots(
        math.ceil(len(names) / cols), cols, figsize=(16, 3.2 * math.ceil(len(names) / cols)), squeeze=False
    )
    for ax, name in zip(axes.ravel(), names):
        sweep = sweeps[name]
        mine = [r for r in rows if r["sweep"] == name]
        raster = sweep.kind == "raster"
        for method in dict.fromkeys(r["method"] for r in mine):
            pts = [r for r in mine if r["method"] == method]
            x = [r["value"] for r in pts]
            y = [r["error"] + (1 if raster else 0) for r in pts]
            ax.plot(x, y, marker="o", ms=4, label=method)
            refused = [(xi, yi) for xi, yi, r in zip(x, y, pts) if r.get("refused")]
            if refused:
                ax.scatter(*zip(*refused), s=120, marker="s", color="0.85", zorder=1, label="refused by Scene (limit)")
            bad = [(xi, yi) for xi, yi, r in zip(x, y, pts) if not r["within_bound"]]
            if bad:
                ax.scatter(*zip(*bad), s=70, facecolors="none", edgecolors="red", linewidths=1.5, zorder=3)
        ax.axhline(RASTER_BOUND + 1 if raster else REFLECTION_BOUND, color="k", ls="--", lw=1)
        ax.set_yscale("log")
        if sweep.log_x:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        if sweep.values[0] > sweep.values[-1]:
            ax.invert_xaxis()
        ax.set_title(name, fontsize=10)
        ax.set_xlabel(sweep.label, fontsize=8)
        ax.set_ylabel("1 + wrong pixels" if raster else "mirror MAE", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(names) :]:
        ax.axis("off")
    legend = {}
    for ax in axes.ravel():
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    fig.legend(list(legend.values()), list(legend.keys()), loc="lower right", fontsize=9, ncol=2)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
