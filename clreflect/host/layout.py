"""A Scene packed into the device tables that host/contract.py declares (and
kernels/common/layout.h, generated from it, names for the kernels).

Nothing here touches OpenCL; `pipeline.py` uploads what `pack_scene` returns.
"""

from __future__ import annotations

import dataclasses
import weakref
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from ..scene.model import Scene, Texture, perspective
from ..scene.probes import Probe, cube_face_view_matrices, plan_probes
from ..settings import RenderSettings
from . import contract

(
    OBJ_WORLD_FROM_MODEL,
    OBJ_NORMAL_FROM_MODEL,
    OBJ_COLOR,
    OBJ_EMISSIVE,
    OBJ_SPECULAR,
    OBJ_PROBE,
    OBJ_BOX_MIN,
    OBJ_BOX_MAX,
    OBJ_BOUNDS_MIN,
    OBJ_BOUNDS_MAX,
    OBJ_ORIENTED_MIN,
    OBJ_ORIENTED_MAX,
    OBJ_ROWS,
) = contract.rows(
    "objects",
    "WORLD_FROM_MODEL",
    "NORMAL_FROM_MODEL",
    "COLOR",
    "EMISSIVE",
    "SPECULAR",
    "PROBE",
    "BOX_MIN",
    "BOX_MAX",
    "BOUNDS_MIN",
    "BOUNDS_MAX",
    "ORIENTED_MIN",
    "ORIENTED_MAX",
    "ROWS",
)
OFL_SHADING, OFL_CUBE, OFL_TRACE, OFL_ROWS = contract.rows("object_flags", "SHADING", "CUBE", "TRACE", "ROWS")
VIEW_CLIP_FROM_WORLD, VIEW_VIEW_FROM_WORLD, VIEW_EYE, VIEW_PROJ, VIEW_ROWS = contract.rows(
    "views", "CLIP_FROM_WORLD", "VIEW_FROM_WORLD", "EYE", "PROJ", "ROWS"
)
VINFO_SIZE, VINFO_TILES, VINFO_ROWS = contract.rows("view_info", "SIZE", "TILES", "ROWS")
TEX_NEAREST, TEX_CLAMP = contract.CONSTANT["TEX_NEAREST"], contract.CONSTANT["TEX_CLAMP"]
SPECULAR_MODEL, CULL_MODE, METHOD = contract.SPECULAR_MODEL, contract.CULL_MODE, contract.METHOD
TEXEL_RUN_SPARE = contract.TEXEL_RUN_SPARE


@dataclass(frozen=True)
class View:
    """One rendered view: the main camera (view 0) or one cube face."""

    clip_from_world: np.ndarray  # (4, 4) float64
    view_from_world: np.ndarray  # (4, 4) float64, rigid
    width: int
    height: int
    far: float
    excluded_object: int  # -1: none


@dataclass(frozen=True, eq=False)
class PackedScene:
    """The device tables of one scene (shapes in comments; counts from `scene`)."""

    pos_model: np.ndarray  # (num_verts, 4) float32
    nrm_model: np.ndarray  # (num_verts, 4) float32
    uvs: np.ndarray  # (num_verts, 2) float32
    vert_object: np.ndarray  # (num_verts,) int32
    tris: np.ndarray  # (num_tris, 4) int32: i0, i1, i2, object
    objects: np.ndarray  # (num_objects * OBJ_ROWS, 4) float32
    object_flags: np.ndarray  # (num_objects * OFL_ROWS, 4) int32
    lights: np.ndarray  # (1 + 2 * num_lights, 4) float32
    tex_table: np.ndarray  # (num_textures, 4) int32 (at least one row)
    textures: Tuple[Texture, ...]  # in tex_table order; their texels go up by `write_texels`
    env_texels: np.ndarray  # (6 * env_size^2, 4) float32, stored as rendered (bottom row first)
    env_size: int
    views: Tuple[View, ...]
    probes: Tuple[Probe, ...]
    bvh_bounds: np.ndarray  # (2, 4) float32: lo, hi of the world-space vertices
    traced_objects: Tuple[int, ...]  # reflectors with method "traced" or "hybrid"
    ray_offset: float  # reflected rays start this far off the surface (world units)
    bvh_skipped: Tuple[int, int] = (0, 0)  # (first, count): triangles the BVH leaves out

    @property
    def traces(self) -> bool:
        """Whether frames of this scene trace rays (a BVH is built)."""
        return bool(self.traced_objects)

    @property
    def bvh_tris(self) -> int:
        """Triangles the BVH holds: all but `bvh_skipped`."""
        return self.num_tris - self.bvh_skipped[1]

    @property
    def num_objects(self) -> int:
        return len(self.objects) // OBJ_ROWS

    @property
    def num_verts(self) -> int:
        return len(self.pos_model)

    @property
    def num_tris(self) -> int:
        return len(self.tris)

    @property
    def num_texels(self) -> int:
        """Texels of the textures (the device table adds TEXEL_RUN_SPARE zero rows)."""
        return sum(t.num_texels for t in self.textures)

    @property
    def texels(self) -> np.ndarray:
        """The whole device texel table, (num_texels + TEXEL_RUN_SPARE, 4) float32, built on
        demand (for checks; the pipeline writes it into the mapped buffer instead)."""
        table = np.empty((self.num_texels + TEXEL_RUN_SPARE, 4), np.float32)
        write_texels(self, table)
        return table

    @property
    def tex_mips(self) -> np.ndarray:
        """The device table of the textures' mip chains (texture_filter "trilinear" or "anisotropic"), laid out
        as `texels`, built on demand (for checks; the pipeline writes it into the mapped buffer)."""
        table = np.empty((self.num_texels + TEXEL_RUN_SPARE, 4), np.float32)
        write_tex_mips(self, table)
        return table

    def texture_memory(self) -> dict:
        """Texture and environment memory: texels, and bytes on the device (float4 rows) and
        on the host (the scene's Texture and Environment arrays, float32 RGB)."""
        env = len(self.env_texels) if self.env_size else 0
        host = sum(t.texels.nbytes for t in self.textures) + 12 * env
        return {
            "texture_texels": self.num_texels + env,
            "texture_device_bytes": 16 * (self.num_texels + TEXEL_RUN_SPARE) + 16 * env,
            "texture_host_bytes": host,
        }


def main_view(cam) -> View:
    """View 0, the camera's."""
    return View(cam.clip_from_world, cam.view_from_world, cam.width, cam.height, cam.far, -1)


def same_cube_faces(a: PackedScene, b: PackedScene) -> bool:
    """Whether the cube faces of packed scenes `a` and `b` show the same images: the same
    tables (geometry, transforms, materials, textures, lights, environment) and cube-face
    cameras. The main camera (view 0) may differ."""
    if a is b:
        return True
    if a.env_size != b.env_size or len(a.views) != len(b.views):
        return False
    for va, vb in zip(a.views[1:], b.views[1:]):
        if (
            (va.width, va.height, va.far, va.excluded_object) != (vb.width, vb.height, vb.far, vb.excluded_object)
            or not np.array_equal(va.clip_from_world, vb.clip_from_world)
            or not np.array_equal(va.view_from_world, vb.view_from_world)
        ):
            return False
    if len(a.textures) != len(b.textures) or not all(
        ta is tb or np.array_equal(ta.texels, tb.texels) for ta, tb in zip(a.textures, b.textures)
    ):
        return False
    return all(
        getattr(a, name) is getattr(b, name) or np.array_equal(getattr(a, name), getattr(b, name))
        for name in contract.WHOLE_SCENE_BUFFERS
    )


def cube_face_views(probe: Probe, object_index: int) -> Tuple[View, ...]:
    """The six 90-degree GL cube-face cameras of a probe, the reflector left out."""
    clip_from_view = perspective(90.0, 1.0, probe.near, probe.far)
    return tuple(
        View(clip_from_view @ m, m, probe.cube_size, probe.cube_size, probe.far, object_index)
        for m in cube_face_view_matrices(probe.center)
    )


def cube_to_device(faces: np.ndarray) -> np.ndarray:
    """(6, s, s, 3) faces in [face, row = t * s, col] layout to the device's float4 rows."""
    f = np.asarray(faces, np.float32)[:, ::-1]
    out = np.zeros(f.shape[:3] + (4,), np.float32)
    out[..., :3] = f
    return out.reshape(-1, 4)


def cube_from_device(texels: np.ndarray, size: int) -> np.ndarray:
    """Inverse of `cube_to_device`, keeping all four channels: (6, s, s, 4)."""
    return np.asarray(texels).reshape(6, size, size, 4)[:, ::-1]


def _texture_table(textures) -> np.ndarray:
    """(num_textures, 4) int32 rows (first texel, width, height, flags); one zero row if none."""
    table, first = [], 0
    for tex in textures:
        h, w, _ = tex.texels.shape
        flags = (TEX_NEAREST if tex.filter == "nearest" else 0) | (TEX_CLAMP if tex.wrap == "clamp" else 0)
        table.append((first, w, h, flags))
        first += h * w
    # tex_table holds first texels as int32, shade indexes texels with ints.
    contract.check_count("texels", first + TEXEL_RUN_SPARE, 16)
    return np.asarray(table, np.int32) if table else np.zeros((1, 4), np.int32)


def write_texels(packed: PackedScene, table: np.ndarray) -> None:
    """Fills `table`, (num_texels + TEXEL_RUN_SPARE, 4) float32 (the mapped device buffer), with
    the device texel table: rgb0 rows in tex_table order, then the spare zero rows. Written in
    place, so that the table never exists a second time on the host (16 bytes per texel)."""
    row = 0
    for tex in packed.textures:
        flat = tex.texels.reshape(-1, 3)
        table[row : row + len(flat), :3] = flat
        table[row : row + len(flat), 3] = 0.0
        row += len(flat)
    table[row:] = 0.0


def _box_weights(n_src: int, n_dst: int) -> np.ndarray:
    """(n_dst, n_src) float64 weights of a box downsampling: destination texel i averages the
    source texels over [i, i + 1) * n_src / n_dst, each weighted by its overlap (2 per texel
    where n_src = 2 n_dst; fractional at the ends where n_src is odd)."""
    scale = n_src / n_dst
    lo = np.arange(n_dst)[:, None] * scale
    j = np.arange(n_src)[None, :]
    overlap = np.clip(np.minimum(j + 1, lo + scale) - np.maximum(j, lo), 0.0, None)
    return overlap / scale


# Each texture's mip chain (levels 1..), computed once per Texture (their texels are read-only).
_MIP_CHAINS: "weakref.WeakKeyDictionary[Texture, tuple]" = weakref.WeakKeyDictionary()


def texture_mip_chain(tex: Texture) -> tuple:
    """Levels 1.. of `tex`'s mip chain (texture_filter "trilinear" or "anisotropic", common/texture.h), each
    (h, w, 3) float32, rows from the top: each side halved and rounded down (at least 1) down to
    1 x 1, every texel the box-filtered mean of the level above over its area (2 x 2 texels on
    even sides)."""
    chain = _MIP_CHAINS.get(tex)
    if chain is None:
        levels, level = [], tex.texels.astype(np.float64)
        while max(level.shape[:2]) > 1:
            h, w = level.shape[:2]
            rows, cols = _box_weights(h, max(h // 2, 1)), _box_weights(w, max(w // 2, 1))
            # optimize: two matrix products, rows then columns (BLAS), instead of one loop over
            # all four indices, which took seconds for a 128 x 128 texture and minutes for 512.
            level = np.einsum("ij,jkc,lk->ilc", rows, level, cols, optimize=True)
            levels.append(level.astype(np.float32))
        chain = _MIP_CHAINS[tex] = tuple(levels)
    return chain


def write_tex_mips(packed: PackedScene, table: np.ndarray) -> None:
    """Fills `table`, (num_texels + TEXEL_RUN_SPARE, 4) float32 (the mapped tex_mips buffer),
    with every texture's levels 1.. from the texture's own first texel on, level after level (a
    chain is shorter than its texture's level 0, so each fits its own span); the rest is zero."""
    table[:] = 0.0
    for (first, _, _, _), tex in zip(packed.tex_table, packed.textures):
        row = int(first)
        for level in texture_mip_chain(tex):
            flat = level.reshape(-1, 3)
            table[row : row + len(flat), :3] = flat
            row += len(flat)


# Methods whose reflected rays are traced, and how far off the surface those rays start: this
# fraction of the scene's bounding-box diagonal, as the ray-traced truth does
# (clreflect.reference.truth), above float32's rounding of the hit point.
TRACED_METHODS = ("traced", "hybrid")
RAY_OFFSET = 1e-4


def _widened_box(points: np.ndarray) -> np.ndarray:
    """(2, 3) float32: the box of `points`, widened by 1e-5 of its size and reach so that
    float32 rounding of the same points stays inside. The objects table holds two per object:
    world space, and q = N^T (p - t) (N its normal_from_model, t its translation: its model
    axes, scaled alike, an oriented box the kernels get without another matrix). A hybrid
    pixel's hint is taken only where the ray enters no other object's boxes before it."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 1e-5 * (float(np.max(hi - lo)) + float(np.max(np.abs(points)))) + 1e-30
    return np.stack([lo - pad, hi + pad]).astype(np.float32)


def _untraceable_triangles(scene: Scene, flags: np.ndarray, tris_per_object) -> Tuple[int, int]:
    """(first, count): the triangles no ray of a frame can hit, which the BVH leaves out: those
    of the scene's only reflective object where it is a convex hybrid reflector (every ray
    leaves it, a convex one cannot meet itself again, as its cube map and its hints assume,
    and no hit is reflective, so no ray bounces back to it); else none."""
    reflective = [i for i, o in enumerate(scene.objects) if o.is_reflective]
    if len(reflective) != 1:
        return (0, 0)
    (k,) = reflective
    if scene.objects[k].reflection.method != "hybrid" or not flags[k, OFL_TRACE, 0]:
        return (0, 0)
    if tris_per_object[k] == sum(tris_per_object):
        return (0, 0)  # a tree needs a triangle; rays of a reflector alone hit nothing anyway
    return (int(sum(tris_per_object[:k])), int(tris_per_object[k]))


def is_convex(obj) -> bool:
    """Whether no reflected ray leaving `obj` can hit `obj` again: its surface (vertices merged
    where they coincide, as at uv seams) is one connected piece and convex at every shared
    edge (the far vertex of each neighbouring face lies behind the face's plane, within
    1e-6 of the object's size), world space. Open surfaces (a plane) qualify."""
    pts = obj.world_positions().astype(np.float64)
    scale = max(float(np.ptp(pts, axis=0).max()), 1e-12)
    _, merged = np.unique(np.round(pts / (1e-7 * scale)), axis=0, return_inverse=True)
    faces = merged.reshape(-1)[obj.world_faces()]
    v0 = pts[obj.world_faces()[:, 0]]
    e1 = pts[obj.world_faces()[:, 1]] - v0
    e2 = pts[obj.world_faces()[:, 2]] - v0
    normals = np.cross(e1, e2)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    # Each face's three edges (sorted vertex pairs) and the vertex opposite each.
    edges = np.sort(np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], 1), axis=2).reshape(-1, 2)
    opposite = faces[:, [2, 0, 1]].reshape(-1)
    owner = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, opposite, owner = edges[order], opposite[order], owner[order]
    shared = np.flatnonzero(np.all(edges[1:] == edges[:-1], axis=1))
    a, b = owner[shared], owner[shared + 1]
    corner = np.zeros((merged.max() + 1, 3))
    corner[merged.reshape(-1)] = pts
    tol = 1e-6 * scale
    for face, far in ((a, opposite[shared + 1]), (b, opposite[shared])):
        if (np.einsum("ij,ij->i", normals[face], corner[far] - v0[face]) > tol).any():
            return False
    # One piece: labels spread along shared edges (with pointer jumping) until they settle.
    label = np.arange(len(faces))
    for _ in range(4096):
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    return bool(np.all(label == label.min()))


def pack_scene(scene: Scene) -> PackedScene:
    """Packs `scene` into device tables: geometry, materials, lights, textures, views."""
    probes = plan_probes(scene)
    probe_of = {p.object_index: k for k, p in enumerate(probes)}

    pos, nrm, uvs, vobj, tris = [], [], [], [], []
    base = 0
    for i, obj in enumerate(scene.objects):
        m = obj.mesh
        n = len(m.positions)
        pos.append(np.c_[m.positions, np.ones(n, np.float32)])
        nrm.append(np.c_[m.normals, np.zeros(n, np.float32)])
        uvs.append(m.uvs)
        vobj.append(np.full(n, i, np.int32))
        tris.append(np.c_[obj.world_faces() + base, np.full(len(m.faces), i, np.int32)])
        base += n

    textures, tex_index = [], {}

    def texture_slot(tex):
        if tex is None:
            return -1
        if id(tex) not in tex_index:
            tex_index[id(tex)] = len(textures)
            textures.append(tex)
        return tex_index[id(tex)]

    objects = np.zeros((len(scene.objects), OBJ_ROWS, 4), np.float32)
    flags = np.zeros((len(scene.objects), OFL_ROWS, 4), np.int32)
    cube_texel = 0
    for i, obj in enumerate(scene.objects):
        mat = obj.material
        world_from_model = obj.world_from_model
        objects[i, OBJ_WORLD_FROM_MODEL : OBJ_WORLD_FROM_MODEL + 3] = world_from_model[:3]
        objects[i, OBJ_NORMAL_FROM_MODEL : OBJ_NORMAL_FROM_MODEL + 3, :3] = obj.normal_from_model
        objects[i, OBJ_COLOR] = (*mat.color, mat.shininess)
        objects[i, OBJ_EMISSIVE] = (*mat.emissive, mat.reflectivity)
        objects[i, OBJ_SPECULAR, :3] = mat.specular
        objects[i, OBJ_BOUNDS_MIN : OBJ_BOUNDS_MAX + 1, :3] = _widened_box(obj.world_positions())
        objects[i, OBJ_ORIENTED_MIN : OBJ_ORIENTED_MAX + 1, :3] = _widened_box(
            (obj.world_positions() - obj.world_from_model[:3, 3]) @ obj.normal_from_model
        )
        flags[i, OFL_SHADING] = (
            SPECULAR_MODEL[mat.specular_model],
            CULL_MODE[mat.cull],
            texture_slot(mat.color_texture),
            texture_slot(mat.emissive_texture),
        )
        flags[i, OFL_CUBE] = (-1, METHOD[obj.reflection.method] if obj.is_reflective else 0, 0, 0)
        if obj.is_reflective and obj.reflection.method == "hybrid":
            flags[i, OFL_TRACE, 0] = int(is_convex(obj))
        if i in probe_of:
            p = probes[probe_of[i]]
            radius = p.radius if p.method == "sphere" else p.distance
            objects[i, OBJ_PROBE] = (*p.center, radius)
            objects[i, OBJ_BOX_MIN, :3] = p.box_min
            objects[i, OBJ_BOX_MAX, :3] = p.box_max
            flags[i, OFL_CUBE] = (probe_of[i], METHOD[p.method], p.cube_size, cube_texel)
            cube_texel += 6 * p.cube_size**2
    # OFL_CUBE holds first texels as int32, shade indexes cube_texels with ints.
    contract.check_count("cube_texels", cube_texel, 16)

    lights = np.zeros((1 + 2 * len(scene.lights), 4), np.float32)
    lights[0, :3] = scene.ambient
    for k, light in enumerate(scene.lights):
        lights[1 + 2 * k] = (*light.position, 1.0)
        lights[2 + 2 * k, :3] = light.color

    views = [main_view(scene.camera)]
    for p in probes:
        views.extend(cube_face_views(p, p.object_index))

    if scene.environment is not None:
        env_size = scene.environment.faces.shape[1]
        env_texels = cube_to_device(scene.environment.faces)
    else:
        env_size, env_texels = 0, np.zeros((1, 4), np.float32)

    traced = tuple(i for i, o in enumerate(scene.objects) if o.is_reflective and o.reflection.method in TRACED_METHODS)
    lo, hi = scene.bounds()
    return PackedScene(
        bvh_skipped=_untraceable_triangles(scene, flags, [len(t) for t in tris]),
        bvh_bounds=np.array([[*lo, 0.0], [*hi, 0.0]], np.float32),
        traced_objects=traced,
        ray_offset=float(RAY_OFFSET * max(np.linalg.norm(np.subtract(hi, lo)), 1e-12)),
        pos_model=np.concatenate(pos).astype(np.float32),
        nrm_model=np.concatenate(nrm).astype(np.float32),
        uvs=np.ascontiguousarray(np.concatenate(uvs), np.float32),
        vert_object=np.concatenate(vobj),
        tris=np.ascontiguousarray(np.concatenate(tris), np.int32),
        objects=objects.reshape(-1, 4),
        object_flags=flags.reshape(-1, 4),
        lights=lights,
        tex_table=_texture_table(textures),
        textures=tuple(textures),
        env_texels=env_texels,
        env_size=env_size,
        views=tuple(views),
        probes=probes,
    )


@dataclass(frozen=True, eq=False)
class FramePlan:
    """Where each view's pixels, tiles and bins live in the shared buffers."""

    views: np.ndarray  # (num_views * VIEW_ROWS, 4) float32
    view_info: np.ndarray  # (num_views * VINFO_ROWS, 4) int32
    tile_info: np.ndarray  # (num_tiles, 4) int32: view, first column, first row, 0
    bin_info: np.ndarray  # (num_bins, 4) int32: view, first tile column, first tile row, 0
    pixel_base: Tuple[int, ...]
    num_pixels: int


def setup_group_triangles(settings: RenderSettings) -> int:
    """Triangles per setup work-group: wg_setup work-items of setup_lanes triangles each."""
    return settings.wg_setup * settings.setup_lanes


def setup_groups(packed: PackedScene, group_size: int) -> np.ndarray:
    """Setup's work-groups: (num_groups, 4) int32 rows (view, first triangle, end triangle, 0),
    each at most `group_size` triangles of one view, view by view from view 0.

    They cover each view's triangles except those of its excluded object (a reflector in its
    own cube faces), so that no work-item is launched for an excluded (view, triangle) pair:
    each maximal run of included triangles is cut into groups of `group_size`.
    """
    tri_object = packed.tris[:, 3]
    index = np.arange(packed.num_tris + 1)
    rows = []
    for v, view in enumerate(packed.views):
        included = np.concatenate(([False], tri_object != view.excluded_object, [False]))
        edges = np.flatnonzero(np.diff(included.astype(np.int8)))
        for first, end in zip(index[edges[0::2]], index[edges[1::2]]):
            starts = np.arange(first, end, group_size)
            rows.append(
                np.stack([np.full_like(starts, v), starts, np.minimum(starts + group_size, end), 0 * starts], 1)
            )
    if not rows:
        return np.zeros((0, 4), np.int32)
    return np.concatenate(rows).astype(np.int32)


def clip_slots(packed: PackedScene) -> int:
    """The (view, vertex) pairs whose clip position the vertex stage writes: every view's
    vertices less its excluded object's."""
    objects, counts = np.unique(packed.vert_object, return_counts=True)
    per_object = dict(zip(objects.tolist(), counts.tolist()))
    return sum(packed.num_verts - per_object.get(view.excluded_object, 0) for view in packed.views)


def live_records(boxes: np.ndarray) -> int:
    """How many of the records with pixel rectangles `boxes` ((n, 4) int: x0, y0, x1, y1,
    inclusive) cover pixels; the others are empty slots (x0 > x1 or y0 > y1)."""
    return int(np.count_nonzero((boxes[:, 0] <= boxes[:, 2]) & (boxes[:, 1] <= boxes[:, 3])))


def frame_sizes(
    packed: PackedScene,
    plan: FramePlan,
    settings: RenderSettings,
    *,
    tile_entries: int = 0,
    clipped_pieces: int = 0,
    live_records: int | None = None,
    max_extra: int | None = None,
    pool_capacity: int | None = None,
    groups: np.ndarray | None = None,
    clip_slots: int | None = None,
    traced_rays: int | None = None,
    hinted_rays: int = 0,
) -> contract.Sizes:
    """The named sizes of a frame of `packed` under `plan` (contract.Sizes): what the buffer
    counts and the traffic model are written in. The measured ones (tile entries, clipped
    pieces, live records, traced and hinted rays) and the capacities come from the caller; `groups` is
    setup's work-group table (`setup_groups`, computed when None); `clip_slots` the traffic
    model's count of clip positions written (`clip_slots()`; None: the upper bound, as the
    buffer counts, which do not depend on it, need nothing more)."""
    if groups is None:
        groups = setup_groups(packed, setup_group_triangles(settings))
    cam = packed.views[0]
    num_texels = packed.num_texels
    return contract.Sizes(
        num_verts=packed.num_verts,
        num_tris=packed.num_tris,
        num_views=len(packed.views),
        pixels=plan.num_pixels,
        main_pixels=cam.width * cam.height,
        num_tiles=len(plan.tile_info),
        num_bins=len(plan.bin_info),
        tile_entries=tile_entries,
        clipped_pieces=clipped_pieces,
        live_records=live_records,
        num_objects=packed.num_objects,
        num_lights=(len(packed.lights) - 1) // 2,
        num_textures=len(packed.tex_table) if num_texels else 0,
        num_texels=num_texels,
        env_texels=6 * packed.env_size**2,
        cube_sizes=tuple(p.cube_size for p in packed.probes),
        max_extra=max_extra,
        pool_capacity=pool_capacity,
        chunk_log2=settings.bin_chunk_log2,
        num_keys=contract.bvh_num_keys(packed.bvh_tris, settings.bvh_leaf) if packed.traces else 0,
        bvh_tris=packed.bvh_tris,
        num_rays=cam.width * cam.height if packed.traces else 0,
        ray_runs=-(-cam.width // contract.CONSTANT["REFLECT_RUN"]) * cam.height if packed.traces else 0,
        traced_rays=traced_rays,
        hinted_rays=hinted_rays,
        bvh_leaf=settings.bvh_leaf,
        radix_bits=settings.radix_bits,
        radix_block=settings.wg_bvh * settings.radix_run,
        max_bounces=settings.max_bounces if packed.traces else 0,
        cube_mips=settings.cube_filter == "trilinear",
        tex_mips=settings.texture_filter != "bilinear",
        samples=settings.samples,
        num_setup_groups=len(groups),
        setup_work_items=len(groups) * settings.wg_setup,
        setup_slots=int(np.sum(groups[:, 2] - groups[:, 1])),
        clip_slots=clip_slots,
    )


def _view_rows(view: View) -> np.ndarray:
    """A view's VIEW_ROWS float4 rows of the views table."""
    rows = np.zeros((VIEW_ROWS, 4), np.float32)
    rows[VIEW_CLIP_FROM_WORLD : VIEW_CLIP_FROM_WORLD + 4] = view.clip_from_world
    rows[VIEW_VIEW_FROM_WORLD : VIEW_VIEW_FROM_WORLD + 3] = view.view_from_world[:3]
    eye = np.linalg.inv(view.view_from_world)[:3, 3]
    rows[VIEW_EYE] = (*eye, 1.0 / view.far)
    proj = view.clip_from_world @ np.linalg.inv(view.view_from_world)
    rows[VIEW_PROJ, :2] = (proj[0, 0], proj[1, 1])
    return rows


def with_main_view(packed: PackedScene, plan: FramePlan, view: View) -> Tuple[PackedScene, FramePlan]:
    """`packed` and `plan` with view 0 replaced by `view` of the same size (a camera move):
    every other table is kept."""
    old = packed.views[0]
    if (view.width, view.height) != (old.width, old.height):
        raise ValueError("with_main_view: the new main view must keep the old one's size")
    rows = plan.views.copy()
    rows[:VIEW_ROWS] = _view_rows(view)
    return (dataclasses.replace(packed, views=(view,) + packed.views[1:]), dataclasses.replace(plan, views=rows))


def plan_frame(views: Tuple[View, ...], settings: RenderSettings) -> FramePlan:
    """Pixel, tile and bin layout for `views` (view 0 first, then cube faces)."""
    tile, bin_tiles = settings.tile, settings.bin_tiles
    view_rows = np.zeros((len(views), VIEW_ROWS, 4), np.float32)
    info = np.zeros((len(views), VINFO_ROWS, 4), np.int32)
    # view_info holds first pixels as int32, raster and shade index vis_id with ints: the
    # total is checked before any row is built.
    contract.check_count("vis_id", sum(view.width * view.height for view in views), 4)
    tiles, bins, pixel_base = [], [], []
    pixel = 0
    for v, view in enumerate(views):
        view_rows[v] = _view_rows(view)
        tiles_x, tiles_y = -(-view.width // tile), -(-view.height // tile)
        info[v, VINFO_SIZE] = (view.width, view.height, view.excluded_object, pixel)
        info[v, VINFO_TILES] = (tiles_x, tiles_y, len(tiles), 0)
        for ty in range(tiles_y):
            for tx in range(tiles_x):
                tiles.append((v, tx * tile, ty * tile, 0))
        for by in range(0, tiles_y, bin_tiles):
            for bx in range(0, tiles_x, bin_tiles):
                bins.append((v, bx, by, 0))
        pixel_base.append(pixel)
        pixel += view.width * view.height
    return FramePlan(
        view_rows.reshape(-1, 4),
        info.reshape(-1, 4),
        np.asarray(tiles, np.int32),
        np.asarray(bins, np.int32),
        tuple(pixel_base),
        pixel,
    )
