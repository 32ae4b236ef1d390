"""Exact, rasterizer-independent reference renderer: NumPy float64 plus trimesh ray queries.

This is the ground truth the OpenCL renderer is measured against. It ray-traces
the scene instead of rasterizing it, and follows the conventions the kernels
follow:

* Global triangle ids: the objects' faces concatenated in scene order.
* Hits: the nearest triangle along the ray, except that back faces of objects
  with ``cull == "back"`` are never hit (the rasterizer culls them) and a
  reflection ray never hits the object it leaves.
* Shading normal: barycentric interpolation of world-space vertex normals,
  normalized, flipped for back faces of ``cull == "none"`` objects. UV:
  barycentric interpolation of vertex uvs.
* Lighting: paper eq. 2-7 (`shade_points`); no attenuation, no shadows.
* Reflection (paper: C = (1 - k) C_lit + k C_reflected): one mirror bounce by
  default, traced exactly about the shading normal; the reflected colour is the
  hit object's C_lit seen from the reflection point, or the static environment
  (bilinear) where the ray escapes, or black without one; `max_bounces` follows
  mirrors in mirrors, `self_hits` lets a mirror reflect itself.
* Textures: `sample_texture`; cube maps: `cubemap_ref`.

Ray queries use trimesh's embree intersector when ``embreex`` is importable
and trimesh's pure-Python one otherwise (`RAY_BACKEND` says which). Either only
proposes the triangle; t and the barycentrics are recomputed in float64.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np
import trimesh
from trimesh.ray import ray_triangle

from ..scene.model import Light, Material, Object, Scene, Texture
from . import cubemap as cubemap_ref

try:
    from trimesh.ray import ray_pyembree
except ImportError:
    ray_pyembree = None

_INTERSECTORS = {"ray_triangle": ray_triangle.RayMeshIntersector}
if ray_pyembree is not None:
    _INTERSECTORS["embreex"] = ray_pyembree.RayMeshIntersector

RAY_BACKEND = "embreex" if "embreex" in _INTERSECTORS else "ray_triangle"
"""Name of the trimesh intersector `trace` uses: "embreex" or "ray_triangle"."""

# Rays per intersector call: bounds memory (the pure intersector builds
# candidate ray-triangle pairs, so it gets far smaller chunks).
_CHUNK = {"embreex": 1 << 18, "ray_triangle": 1 << 11}

# A ray steps past a rejected surface by this fraction of the scene's size,
# which is above the float32 error of embree's hit distances.
_STEP = 1e-6
# Reflection rays start this fraction of the scene's size off the surface.
_REFLECTION_OFFSET = 1e-4
# Most rejected surfaces (culled back faces, the excluded object) one ray may cross.
_MAX_LAYERS = 256


@dataclass(frozen=True, eq=False)
class Hits:
    """Nearest acceptable ray hits.

    Attributes
    ----------
    object_id : (n,) int32 index into scene.objects, -1 for a miss.
    tri_id : (n,) int32 global triangle id, -1 for a miss.
    t : (n,) float64 distance along the unit ray direction, inf for a miss.
    points : (n, 3) float64 world-space hit points, NaN for a miss.
    bary : (n, 3) float64 barycentric weights of the triangle's vertices 0, 1, 2
        (non-negative, summing to 1), NaN for a miss.
    """

    object_id: np.ndarray
    tri_id: np.ndarray
    t: np.ndarray
    points: np.ndarray
    bary: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """(n,) bool."""
        return self.object_id >= 0


@dataclass(frozen=True, eq=False)
class TruthImage:
    """Reference render of a scene, one value per pixel, row 0 at the top.

    Attributes
    ----------
    rgb : (H, W, 3) float64 linear RGB.
    object_id : (H, W) int32, -1 for background.
    tri_id : (H, W) int32 global triangle id, -1 for background.
    depth : (H, W) float64 view-space distance along -Z, inf for background.
    points : (H, W, 3) float64 world-space primary hit points, NaN for background.
    bary : (H, W, 3) float64 barycentrics of the primary hit, NaN for background.
    normals : (H, W, 3) float64 world-space unit shading normals (flipped towards
        the viewer on two-sided back faces), NaN for background.
    reflective : (H, W) bool, primary hit on an object with reflectivity > 0.
    samples : rays per pixel along each axis: ``rgb`` is the mean of samples x samples
        stratified rays (1: the pixel centre); the other per-pixel fields are the centre ray's.
    edges : (H, W) bool, pixels whose rays disagree on the surface they hit (`edge_pixels`);
        all False with one ray per pixel.
    """

    rgb: np.ndarray
    object_id: np.ndarray
    tri_id: np.ndarray
    depth: np.ndarray
    points: np.ndarray
    bary: np.ndarray
    normals: np.ndarray
    reflective: np.ndarray
    samples: int = 1
    edges: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class _Geometry:
    """All objects of a scene in world space, concatenated (float64).

    vertices : (V, 3) positions; normals : (V, 3) unit normals; uvs : (V, 2).
    faces : (F, 3) int64 indices into the concatenated vertices, F in global
        triangle id order. tri_object : (F,) int32 owning object.
    face_normals : (F, 3) unnormalized geometric normals cross(v1 - v0, v2 - v0),
        pointing to the front (counter-clockwise) side.
    cull_back, two_sided : (objects,) bool, from each material's cull mode.
    scale : the diagonal of the scene's bounding box.
    intersector : trimesh intersector over all triangles, face order kept.
    """

    vertices: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    tri_object: np.ndarray
    face_normals: np.ndarray
    cull_back: np.ndarray
    two_sided: np.ndarray
    scale: float
    intersector: object
    backend: str


@functools.lru_cache(maxsize=8)
def _geometry(objects: Tuple[Object, ...], backend: str) -> _Geometry:
    """World-space geometry and intersector of `objects` (cached: a scene is traced many times)."""
    vertices, normals, uvs, faces, tri_object = [], [], [], [], []
    base = 0
    for i, o in enumerate(objects):
        vertices.append(o.world_positions())
        normals.append(o.world_normals())
        uvs.append(o.mesh.uvs.astype(np.float64))
        faces.append(o.world_faces().astype(np.int64) + base)
        tri_object.append(np.full(o.mesh.num_tris, i, np.int32))
        base += len(o.mesh.positions)
    vertices = np.concatenate(vertices)
    faces = np.concatenate(faces)
    tri = vertices[faces]
    lo, hi = vertices.min(0), vertices.max(0)
    # process=False keeps vertex and face order, so trimesh face ids are global ids.
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
    return _Geometry(
        vertices=vertices,
        normals=np.concatenate(normals),
        uvs=np.concatenate(uvs),
        faces=faces,
        tri_object=np.concatenate(tri_object),
        face_normals=np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
        cull_back=np.array([o.material.cull == "back" for o in objects]),
        two_sided=np.array([o.material.cull == "none" for o in objects]),
        scale=float(max(np.linalg.norm(hi - lo), 1e-12)),
        intersector=_INTERSECTORS[backend](mesh),
        backend=backend,
    )


def _scene_geometry(scene: Scene) -> _Geometry:
    return _geometry(scene.objects, RAY_BACKEND)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _intersect_exact(geom: _Geometry, tri: np.ndarray, o: np.ndarray, d: np.ndarray):
    """Moller-Trumbore in float64 for ray k against triangle tri[k].

    Returns t (k,), bary (k, 3) clamped to the triangle (the intersector may
    report edge hits a rounding error outside), and ok (k,) False where the ray
    is parallel to the triangle's plane (t undefined).
    """
    v = geom.vertices[geom.faces[tri]]
    e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    p = np.cross(d, e2)
    det = _dot(e1, p)
    ok = np.abs(det) > 1e-12 * np.linalg.norm(geom.face_normals[tri], axis=1)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = o - v[:, 0]
    q = np.cross(s, e1)
    u, w = _dot(s, p) * inv, _dot(d, q) * inv
    t = np.where(ok, _dot(e2, q) * inv, np.nan)
    bary = np.clip(np.stack([1.0 - u - w, u, w], axis=1), 0.0, None)
    bary /= np.maximum(bary.sum(1, keepdims=True), 1e-300)
    return t, bary, ok


def _trace_chunk(geom: _Geometry, o: np.ndarray, d: np.ndarray, exclude: np.ndarray):
    """Nearest acceptable hit per ray: (tri (n,) int64, t (n,), bary (n, 3)).

    The intersector returns the nearest triangle from each ray's current start.
    Where that hit is unacceptable (a culled back face or the excluded object)
    the ray restarts just beyond it, until it hits something acceptable or escapes.
    """
    n = len(o)
    tri_out = np.full(n, -1, np.int64)
    t_out = np.full(n, np.inf)
    bary_out = np.full((n, 3), np.nan)
    start = np.zeros(n)  # restart distance along each ray
    last = np.full(n, -1, np.int64)
    step = np.full(n, _STEP * geom.scale)
    live = np.arange(n)
    for _ in range(_MAX_LAYERS):
        if not len(live):
            return tri_out, t_out, bary_out
        tri = np.asarray(geom.intersector.intersects_first(o[live] + start[live, None] * d[live], d[live]))
        live, tri = live[tri >= 0], tri[tri >= 0].astype(np.int64)
        t, bary, ok = _intersect_exact(geom, tri, o[live], d[live])
        # The same triangle again means the restart did not clear it (float32).
        stuck = tri == last[live]
        obj = geom.tri_object[tri]
        back = _dot(geom.face_normals[tri], d[live]) > 0
        accept = ok & (obj != exclude[live]) & ~(geom.cull_back[obj] & back)
        done = live[accept]
        tri_out[done], t_out[done], bary_out[done] = tri[accept], t[accept], bary[accept]
        reject = ~accept
        live, tri, t, stuck = live[reject], tri[reject], t[reject], stuck[reject] | ~ok[reject]
        step[live] = np.where(stuck, 2.0 * step[live], _STEP * geom.scale)
        start[live] = np.where(stuck, start[live], np.maximum(np.nan_to_num(t), start[live])) + step[live]
        last[live] = tri
    if len(live):
        raise RuntimeError(f"{len(live)} rays crossed more than {_MAX_LAYERS} culled or excluded surfaces")
    return tri_out, t_out, bary_out


def trace(scene: Scene, origins, dirs, exclude_object=None) -> Hits:
    """Nearest hit of each ray that the rasterizer would draw.

    Back faces (cross(v1 - v0, v2 - v0) . dir > 0) of cull="back" objects are
    passed through.

    Parameters
    ----------
    scene : the scene; its world-space geometry is cached per objects tuple.
    origins : (n, 3) float, world space.
    dirs : (n, 3) float, world space, non-zero (normalized here).
    exclude_object : None, an object index, or (n,) int per-ray object indices
        (-1 for none) that the ray must not hit.

    Returns
    -------
    Hits, with t measured along the normalized direction from the origin.
    """
    geom = _scene_geometry(scene)
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = _unit(np.asarray(dirs, dtype=np.float64).reshape(-1, 3))
    n = len(o)
    exclude = np.broadcast_to(np.asarray(-1 if exclude_object is None else exclude_object, np.int64), (n,))
    tri = np.full(n, -1, np.int64)
    t = np.full(n, np.inf)
    bary = np.full((n, 3), np.nan)
    chunk = _CHUNK[geom.backend]
    for a in range(0, n, chunk):
        sl = slice(a, a + chunk)
        tri[sl], t[sl], bary[sl] = _trace_chunk(geom, o[sl], d[sl], exclude[sl])
    hit = tri >= 0
    object_id = np.where(hit, geom.tri_object[np.maximum(tri, 0)], -1).astype(np.int32)
    points = np.where(hit[:, None], o + np.where(hit, t, 0.0)[:, None] * d, np.nan)
    return Hits(object_id=object_id, tri_id=tri.astype(np.int32), t=t, points=points, bary=bary)


def surface_at(scene: Scene, hits: Hits, dirs) -> Tuple[np.ndarray, np.ndarray]:
    """Shading normals and uvs at hits.

    Parameters
    ----------
    scene : the traced scene.
    hits : from `trace`.
    dirs : (n, 3) float, the traced ray directions (world space).

    Returns
    -------
    normals : (n, 3) float64 world-space unit shading normals, flipped where a
        cull="none" object is hit on its back face; NaN for misses.
    uvs : (n, 2) float64, NaN for misses.
    """
    geom = _scene_geometry(scene)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    n = len(d)
    normals = np.full((n, 3), np.nan)
    uvs = np.full((n, 2), np.nan)
    hit = hits.hit
    tri = hits.tri_id[hit].astype(np.int64)
    w = hits.bary[hit][:, :, None]
    vidx = geom.faces[tri]
    nrm = _unit((w * geom.normals[vidx]).sum(1))
    back = _dot(geom.face_normals[tri], d[hit]) > 0
    flip = geom.two_sided[geom.tri_object[tri]] & back
    nrm[flip] = -nrm[flip]
    normals[hit] = nrm
    uvs[hit] = (w * geom.uvs[vidx]).sum(1)
    return normals, uvs


def sample_texture(tex: Texture, uv) -> np.ndarray:
    """Sample a texture with its own filter and wrap mode.

    uv (0, 0) is the image's bottom-left corner; row 0 of `tex.texels` is the top.
    Texel centres sit at x = u * w - 0.5, y = (1 - v) * h - 0.5 integral. "nearest"
    takes texel (floor(u * w), floor((1 - v) * h)); "bilinear" blends the four
    texels around (x, y). Wrapping applies to each integer index: "repeat" takes
    it modulo the size, "clamp" clips it to the image.

    Parameters
    ----------
    tex : the texture.
    uv : (n, 2) float.

    Returns
    -------
    (n, 3) float64 linear RGB.
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    h, w = tex.texels.shape[:2]
    texels = tex.texels.astype(np.float64)

    def wrap(i: np.ndarray, size: int) -> np.ndarray:
        return np.mod(i, size) if tex.wrap == "repeat" else np.clip(i, 0, size - 1)

    if tex.filter == "nearest":
        col = np.floor(uv[:, 0] * w).astype(np.int64)
        row = np.floor((1.0 - uv[:, 1]) * h).astype(np.int64)
        return texels[wrap(row, h), wrap(col, w)]
    x = uv[:, 0] * w - 0.5
    y = (1.0 - uv[:, 1]) * h - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    c0, c1 = wrap(x0, w), wrap(x0 + 1, w)
    r0, r1 = wrap(y0, h), wrap(y0 + 1, h)
    return (
        (1 - fx) * (1 - fy) * texels[r0, c0]
        + fx * (1 - fy) * texels[r0, c1]
        + (1 - fx) * fy * texels[r1, c0]
        + fx * fy * texels[r1, c1]
    )


def shade_points(points, normals, uvs, material: Material, lights: Sequence[Light], ambient, eye) -> np.ndarray:
    """Paper eq. 2-7: C_lit = max(emissive, base * ambient + sum over lights of (diffuse + specular)).

    base = material.color * color_texture(uv) (or material.color);
    diffuse = base * light.color * max(N.L, 0);
    specular, only where N.L > 0, = material.specular * light.color * s with
    s = max(R.L, 0)^shininess, R = 2N(N.V) - V ("phong"), or
    s = max(N.H, 0)^shininess, H = normalize(L + V) ("blinn");
    emissive = emissive_texture(uv), or material.emissive. No attenuation, no shadows.

    Parameters
    ----------
    points : (n, 3) float, world space.
    normals : (n, 3) float, world-space unit shading normals.
    uvs : (n, 2) float.
    material : the surface's material.
    lights : point lights (world space).
    ambient : (3,) float ambient light colour.
    eye : (3,) or (n, 3) float, world-space viewpoint(s) V points towards.

    Returns
    -------
    (n, 3) float64 linear RGB.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    nrm = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    base = np.broadcast_to(np.asarray(material.color, np.float64), p.shape)
    if material.color_texture is not None:
        base = base * sample_texture(material.color_texture, uvs)
    view = _unit(np.broadcast_to(np.asarray(eye, np.float64), p.shape) - p)
    lit = base * np.asarray(ambient, np.float64)
    spec_color = np.asarray(material.specular, np.float64)
    for light in lights:
        light_color = np.asarray(light.color, np.float64)
        to_light = _unit(np.asarray(light.position, np.float64) - p)
        ndl = _dot(nrm, to_light)
        if material.specular_model == "phong":
            reflected = 2.0 * nrm * _dot(nrm, view)[:, None] - view
            cos = _dot(reflected, to_light)
        else:
            cos = _dot(nrm, _unit(to_light + view))
        s = np.where(ndl > 0, np.maximum(cos, 0.0) ** material.shininess, 0.0)
        lit = lit + base * light_color * np.maximum(ndl, 0.0)[:, None] + spec_color * light_color * s[:, None]
    if material.emissive_texture is not None:
        emissive = sample_texture(material.emissive_texture, uvs)
    else:
        emissive = np.asarray(material.emissive, np.float64)
    return np.maximum(emissive, lit)


def shade_hits(scene: Scene, hits: Hits, dirs, eye) -> np.ndarray:
    """C_lit (`shade_points`) of every hit with its object's material.

    Parameters
    ----------
    scene : the traced scene (lights, ambient, materials).
    hits : from `trace`.
    dirs : (n, 3) float, the traced ray directions (world space).
    eye : (3,) or (n, 3) float, world-space viewpoint(s) for the specular term.

    Returns
    -------
    (n, 3) float64 linear RGB, 0 for misses.
    """
    normals, uvs = surface_at(scene, hits, dirs)
    eye = np.broadcast_to(np.asarray(eye, np.float64), normals.shape)
    out = np.zeros_like(normals)
    for oid in np.unique(hits.object_id[hits.hit]):
        rows = hits.object_id == oid
        out[rows] = shade_points(
            hits.points[rows],
            normals[rows],
            uvs[rows],
            scene.objects[oid].material,
            scene.lights,
            scene.ambient,
            eye[rows],
        )
    return out


def _background(scene: Scene, dirs: np.ndarray) -> np.ndarray:
    """(n, 3) float64: the environment along dirs, or black without one."""
    if scene.environment is None:
        return np.zeros((len(dirs), 3))
    return cubemap_ref.sample_cube(scene.environment.faces, dirs, "bilinear")


def _radiance(scene: Scene, dirs: np.ndarray, hits: Hits, eye, bounces: int, self_hits: bool = False) -> np.ndarray:
    """Final colour (n, 3) of rays `dirs` with their `hits`, seen from `eye`.

    A hit on a reflective object mixes C_lit with the colour along the mirror
    direction, itself computed with one bounce fewer; with no bounces left a hit
    is C_lit.
    """
    color = _background(scene, dirs)
    hit = hits.hit
    color[hit] = shade_hits(scene, hits, dirs, eye)[hit]
    if bounces <= 0:
        return color
    geom = _scene_geometry(scene)
    k = np.array([o.material.reflectivity for o in scene.objects])[np.maximum(hits.object_id, 0)]
    mirror = hit & (k > 0)
    if not mirror.any():
        return color
    normals, _ = surface_at(scene, hits, dirs)
    n, d, p = normals[mirror], dirs[mirror], hits.points[mirror]
    d_dot_n = _dot(d, n)
    reflected = d - 2.0 * n * d_dot_n[:, None]
    # Start on the side of the surface the incoming ray came from.
    side = np.where(d_dot_n > 0, -1.0, 1.0)
    origins = p + (_REFLECTION_OFFSET * geom.scale * side)[:, None] * n
    sub = trace(scene, origins, reflected, exclude_object=None if self_hits else hits.object_id[mirror])
    reflected_color = _radiance(scene, _unit(reflected), sub, p, bounces - 1, self_hits)
    km = k[mirror][:, None]
    color[mirror] = (1.0 - km) * color[mirror] + km * reflected_color
    return color


SAMPLE_SEED = 19
"""Seed of the jitter of `render_truth`'s stratified rays: every frame of a sequence, and every
run, uses the same sub-pixel positions, so a change between frames is the scene's own."""

EDGE_DEGREES = 30.0
"""Turn of the geometric normal between two rays of one pixel that `edge_pixels` counts as a crease."""


def sample_offsets(width: int, height: int, samples: int) -> np.ndarray:
    """Sub-pixel positions of `samples` x `samples` stratified rays per pixel.

    Each pixel is cut into samples x samples equal cells and one ray goes through a point
    drawn uniformly in each cell (jittered stratification: no cell pattern that a regular
    grid, or an MSAA sample pattern, could share); one ray per pixel is the centre.

    Returns
    -------
    (H*W, samples**2, 2) float64 offsets (x right, y down) from the pixel's top-left corner,
    in pixels, in [0, 1).
    """
    if samples == 1:
        return np.full((width * height, 1, 2), 0.5)
    k = np.arange(samples * samples)
    cells = np.stack([k % samples, k // samples], -1)
    jitter = np.random.default_rng(SAMPLE_SEED).random((width * height, samples * samples, 2))
    return (cells[None] + jitter) / samples


def camera_rays(camera, pixel_xy: np.ndarray) -> np.ndarray:
    """World-space unit directions from the eye through image positions `pixel_xy` (n, 2):
    x from the left edge, y from the top edge, in pixels (pixel (i, j)'s centre is
    (i + 0.5, j + 0.5)), as `Camera.primary_rays` computes them for centres."""
    w, h = camera.width, camera.height
    nx = 2.0 * pixel_xy[:, 0] / w - 1.0
    ny = 1.0 - 2.0 * pixel_xy[:, 1] / h
    tan_half = np.tan(np.radians(camera.fov_y) / 2.0)
    d_view = np.stack([nx * tan_half * w / h, ny * tan_half, -np.ones_like(nx)], -1)
    d_world = d_view @ camera.world_from_view[:3, :3].T
    return d_world / np.linalg.norm(d_world, axis=1, keepdims=True)


def edge_pixels(scene: Scene, tri_ids: np.ndarray) -> np.ndarray:
    """Pixels whose rays hit different surfaces: different objects (or background and an
    object), or triangles of one object whose geometric normals differ by more than
    `EDGE_DEGREES` (a crease). The seams between the smooth facets of one surface are no
    edge: there the pixel's colour changes smoothly whichever triangle a ray hits.

    Parameters
    ----------
    scene : the traced scene.
    tri_ids : (n, S) int global triangle ids of each pixel's S rays, -1 for a miss.

    Returns
    -------
    (n,) bool.
    """
    geom = _scene_geometry(scene)
    hit = tri_ids >= 0
    objs = np.where(hit, geom.tri_object[np.maximum(tri_ids, 0)], -1)
    unit_normals = _unit(geom.face_normals)
    faces = unit_normals[np.maximum(tri_ids, 0)]
    cos = np.einsum("nsk,nk->ns", faces, faces[:, 0])
    crease = hit & hit[:, :1] & (cos < np.cos(np.radians(EDGE_DEGREES)))
    return np.any(objs != objs[:, :1], axis=1) | np.any(crease, axis=1)


def render_truth(scene: Scene, *, max_bounces: int = 1, samples: int = 1, self_hits: bool = False) -> TruthImage:
    """Ray-trace the reference image of `scene`, box-filtered over each pixel.

    Parameters
    ----------
    scene : the scene.
    max_bounces : mirror bounces followed; 1 matches the paper (a reflected
        surface shows its C_lit only), 0 shows C_lit everywhere. A reflection
        ray leaves the hit point P offset by 1e-4 x the scene's bounding-box
        diagonal along the shading normal, on the incoming ray's side, and the
        surface it hits is lit as seen from P.
    samples : 1 traces the pixel centres; N > 1 averages N x N stratified rays per
        pixel (`sample_offsets`): the box-filtered image a viewer's display integrates,
        what an antialiased or filtered frame converges to.
    self_hits : whether a reflection ray may hit the object it leaves (a concave mirror
        reflecting itself, as the `traced` and `hybrid` methods show it); False (the default)
        leaves the object out, as its cube map does.

    Returns
    -------
    TruthImage of scene.camera's size.
    """
    samples = int(samples)
    if samples < 1:
        raise ValueError(f"render_truth: samples must be at least 1, got {samples}")
    cam = scene.camera
    h, w = cam.height, cam.width
    eye = np.asarray(cam.position, np.float64)
    origins, dirs = cam.primary_rays()
    hits = trace(scene, origins, dirs)
    if samples == 1:
        rgb = _radiance(scene, dirs, hits, eye, max_bounces, self_hits)
        edges = np.zeros(h * w, bool)
    else:
        i, j = np.meshgrid(np.arange(w), np.arange(h))
        corner = np.stack([i.ravel(), j.ravel()], -1).astype(np.float64)
        xy = (corner[:, None, :] + sample_offsets(w, h, samples)).reshape(-1, 2)
        sample_dirs = camera_rays(cam, xy)
        sample_hits = trace(scene, np.broadcast_to(eye, sample_dirs.shape), sample_dirs)
        rgb = _radiance(scene, sample_dirs, sample_hits, eye, max_bounces, self_hits).reshape(h * w, -1, 3).mean(1)
        edges = edge_pixels(scene, sample_hits.tri_id.reshape(h * w, -1))
    view_z = cam.view_from_world[2]
    depth = np.where(hits.hit, -(np.nan_to_num(hits.points) @ view_z[:3] + view_z[3]), np.inf)
    normals, _ = surface_at(scene, hits, dirs)
    k = np.array([o.material.reflectivity for o in scene.objects])[np.maximum(hits.object_id, 0)]
    return TruthImage(
        rgb=rgb.reshape(h, w, 3),
        object_id=hits.object_id.reshape(h, w),
        tri_id=hits.tri_id.reshape(h, w),
        depth=depth.reshape(h, w),
        points=hits.points.reshape(h, w, 3),
        bary=hits.bary.reshape(h, w, 3),
        normals=normals.reshape(h, w, 3),
        reflective=(hits.hit & (k > 0)).reshape(h, w),
        samples=samples,
        edges=edges.reshape(h, w),
    )
