"""Scene model: frozen dataclasses, validated on construction.

Everything is right-handed, +Y up, world units arbitrary. Colours are linear RGB.
Arrays are documented with shape and dtype; they are copied to contiguous arrays
of that dtype on construction and marked read-only, so a Scene can be shared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Optional, Tuple

import numpy as np

if TYPE_CHECKING:  # scene.animation imports this module
    from .animation import Animation

Vec3 = Tuple[float, float, float]

SPECULAR_MODELS = ("phong", "blinn")
CULL_MODES = ("back", "none")
TEXTURE_FILTERS = ("bilinear", "nearest")
TEXTURE_WRAPS = ("repeat", "clamp")
REFLECTION_METHODS = ("classic", "paper", "sphere", "box", "depth", "traced", "hybrid")
# Methods whose reflector needs a cube map (traced follows rays alone).
CUBE_MAP_METHODS = ("classic", "paper", "sphere", "box", "depth", "hybrid")
QUALITY_MODES = ("fixed", "auto")
CUBE_FILTERS = ("bilinear", "nearest", "trilinear")
"""How reflections sample their cube maps (RenderSettings.cube_filter, Scene.cube_filter)."""
TEXTURE_MIP_FILTERS = ("bilinear", "trilinear", "anisotropic")
"""How textures are filtered over a pixel (RenderSettings.texture_filter, Scene.texture_filter):
each texture's own filter at full resolution, trilinearly in its mip chain, or with up to
TEXTURE_ANISO trilinear taps along the footprint's longer axis."""
TEXTURE_ANISO = 16
"""Most trilinear taps of texture_filter "anisotropic" (CLR_TEX_ANISO)."""
SAMPLE_COUNTS = (1, 4, 8)
"""Samples per main-view pixel (RenderSettings.samples, Scene.samples)."""


class SceneError(ValueError):
    """Bad scene input. The message names the file, field and value at fault."""


def _where(name: str) -> str:
    return f"{name}: " if name else ""


def check_vec3(value, name: str, *, finite: bool = True, nonneg: bool = False) -> Vec3:
    """Return `value` as a 3-tuple of floats, or raise SceneError naming `name`."""
    try:
        items = [float(v) for v in value]
    except (TypeError, ValueError):
        raise SceneError(f"{_where(name)}expected 3 numbers, got {value!r}") from None
    if len(items) != 3:
        raise SceneError(f"{_where(name)}expected 3 numbers, got {len(items)}: {value!r}")
    if finite and not all(math.isfinite(v) for v in items):
        raise SceneError(f"{_where(name)}values must be finite, got {value!r}")
    if nonneg and any(v < 0 for v in items):
        raise SceneError(f"{_where(name)}values must be >= 0, got {value!r}")
    return (items[0], items[1], items[2])


def check_float(
    value, name: str, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False, hi_open: bool = False
) -> float:
    """Return `value` as a finite float inside the given interval, or raise SceneError."""
    if isinstance(value, bool):
        raise SceneError(f"{_where(name)}expected a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SceneError(f"{_where(name)}expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise SceneError(f"{_where(name)}must be finite, got {value!r}")
    if x < lo or x > hi or (lo_open and x == lo) or (hi_open and x == hi):
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        raise SceneError(f"{_where(name)}must be in {left}{lo}, {hi}{right}, got {value!r}")
    return x


def check_int(value, name: str, *, lo: int = 1, hi: int = 1 << 30) -> int:
    """Return `value` as an int in [lo, hi], or raise SceneError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise SceneError(f"{_where(name)}expected an integer, got {value!r}")
    if not lo <= int(value) <= hi:
        raise SceneError(f"{_where(name)}must be in [{lo}, {hi}], got {value!r}")
    return int(value)


def check_choice(value, name: str, choices) -> str:
    if value not in choices:
        raise SceneError(f"{_where(name)}must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


# Largest finite float32; values beyond it would become Inf on the device.
FLOAT32_MAX = float(np.finfo(np.float32).max)

# Setup's homogeneous determinant multiplies three clip coordinates (six such terms): they
# overflow float32 (3.4e38) from about 3.8e12, and frames lose triangles from there (measured:
# a sphere at 1e13 units loses half its pixels, at 1e15 all). The limit keeps a margin.
MAX_CLIP_COORDINATE = 1e12
# World positions are float32 and shading squares distances: they must stay well below 1.8e19.
MAX_WORLD_COORDINATE = 1e18
# Normals scale by 1 / scale per axis (normalized to a largest factor of 1): a factor below
# 1e-18 would leave squared lengths below float32's smallest normal number (1.2e-38).
MIN_AXIS_SCALE_RATIO = 1e-18
# Texels a scene's textures and environment may hold together (each costs 12 bytes on the host
# as Texture.texels, 16 more in the packed table and 16 in the device buffer, float4 RGBA).
MAX_TEXTURE_TEXELS = 1 << 26


def _numeric(array, name: str) -> np.ndarray:
    """`array` as a NumPy array of real numbers in its own dtype (no cast yet), or SceneError."""
    try:
        a = np.asarray(array)
    except (TypeError, ValueError) as exc:
        raise SceneError(f"{_where(name)}expected an array of numbers: {exc}") from None
    if a.dtype.kind == "O":
        try:
            a = a.astype(np.float64)
        except (TypeError, ValueError, OverflowError):
            raise SceneError(f"{_where(name)}expected an array of numbers, got {a.dtype} elements") from None
    if a.dtype.kind not in "iuf":
        raise SceneError(f"{_where(name)}expected an array of numbers, got {a.dtype} elements")
    return a


def _check_shape(a: np.ndarray, shape_tail, name: str) -> None:
    if a.ndim != 1 + len(shape_tail) or tuple(a.shape[1:]) != tuple(shape_tail):
        raise SceneError(f"{_where(name)}expected shape (n, {', '.join(map(str, shape_tail))}), got {a.shape}")


def check_floats(values, name: str) -> None:
    """Raise SceneError naming `name` if `values` holds NaN, Inf or a finite value beyond float32."""
    a = _numeric(values, name)
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise SceneError(f"{_where(name)}contains NaN or Inf")
    if a.size:
        big = float(a.flat[np.abs(a).argmax()])
        if abs(big) > FLOAT32_MAX:
            raise SceneError(f"{_where(name)}value {big:.6g} exceeds the float32 range (largest {FLOAT32_MAX:.6g})")


def _frozen_floats(array, shape_tail, name: str) -> np.ndarray:
    """A read-only contiguous float32 copy of `array`, checked in its own precision first:
    NaN or Inf, and finite values that float32 cannot hold, are refused by value."""
    a = _numeric(array, name)
    _check_shape(a, shape_tail, name)
    check_floats(a, name)
    out = np.ascontiguousarray(a, dtype=np.float32)
    out = out.copy() if out is array else out
    out.setflags(write=False)
    return out


def _frozen_indices(array, num_verts: int, name: str) -> np.ndarray:
    """Face indices as a read-only (m, 3) int32 array, checked on the original values (a
    float must be integral, every value in [0, num_verts)) before the cast, which would
    otherwise truncate 1.7 to 1 and wrap 2^32 + 1 to 1."""
    a = _numeric(array, name)
    _check_shape(a, (3,), name)
    if a.size:
        if a.dtype.kind == "f":
            bad = ~np.isfinite(a) | (a != np.floor(a))
            if bad.any():
                raise SceneError(f"{_where(name)}index {a[bad][0].item()!r} is not an integer")
        lo, hi = a.min(), a.max()
        if lo < 0 or hi >= num_verts:
            value = (lo if lo < 0 else hi).item()
            raise SceneError(f"{_where(name)}index {value!r} out of range [0, {num_verts})")
    out = np.ascontiguousarray(a, dtype=np.int32)
    out = out.copy() if out is array else out
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Mesh:
    """An indexed triangle mesh in model space.

    Attributes
    ----------
    positions : (n, 3) float32, model space.
    normals : (n, 3) float32, unit length, model space.
    uvs : (n, 2) float32, (0, 0) is the bottom-left of a texture image (trimesh convention).
    faces : (m, 3) int32, counter-clockwise seen from the front.
    name : where the mesh came from, used in messages.
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    name: str = "mesh"

    def __post_init__(self):
        pos = _frozen_floats(self.positions, (3,), f"{self.name}.positions")
        nrm = _frozen_floats(self.normals, (3,), f"{self.name}.normals")
        uvs = _frozen_floats(self.uvs, (2,), f"{self.name}.uvs")
        if not (len(nrm) == len(uvs) == len(pos)):
            raise SceneError(
                f"{self.name}: positions, normals and uvs differ in length ({len(pos)}, {len(nrm)}, {len(uvs)})"
            )
        faces = _frozen_indices(self.faces, len(pos), f"{self.name}.faces")
        if len(faces) == 0:
            raise SceneError(f"{self.name}: mesh has no faces")
        if len(faces) > MAX_TRIS:
            raise SceneError(f"{self.name}: {len(faces)} triangles, more than the limit of {MAX_TRIS}")
        # Single degenerate faces cover no pixel and are harmless; a mesh of nothing but
        # them is a mistake (points or lines exported as a mesh).
        p = pos.astype(np.float64)
        if not np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]]).any():
            raise SceneError(f"{self.name}: all {len(faces)} faces are degenerate (zero area)")
        for key, value in (("positions", pos), ("normals", nrm), ("uvs", uvs), ("faces", faces)):
            object.__setattr__(self, key, value)

    @property
    def num_tris(self) -> int:
        return len(self.faces)


@dataclass(frozen=True, eq=False)
class Texture:
    """An RGB image sampled by UV.

    Attributes
    ----------
    texels : (h, w, 3) float32, linear RGB, row 0 is the top of the image.
    filter : "bilinear" (between texel centres) or "nearest".
    wrap : "repeat" or "clamp".
    name : the image's path, used in messages.
    """

    texels: np.ndarray
    filter: str = "bilinear"
    wrap: str = "repeat"
    name: str = "texture"

    def __post_init__(self):
        shape = np.shape(self.texels)
        if len(shape) != 3 or shape[2] != 3 or shape[0] < 1 or shape[1] < 1:
            raise SceneError(f"{self.name}: expected an (h, w, 3) image, got shape {shape}")
        # Already float32 and contiguous (as the loaders make them): checked in place, no copy
        # unless the caller could still write to it.
        t = np.ascontiguousarray(self.texels, dtype=np.float32)
        if not np.isfinite(t).all():
            raise SceneError(f"{self.name}: texels contain NaN or Inf")
        if t is self.texels and (t.flags.writeable or t.base is not None):
            t = t.copy()
        t.setflags(write=False)
        object.__setattr__(self, "texels", t)
        check_choice(self.filter, f"{self.name}.filter", TEXTURE_FILTERS)
        check_choice(self.wrap, f"{self.name}.wrap", TEXTURE_WRAPS)

    @property
    def num_texels(self) -> int:
        return self.texels.shape[0] * self.texels.shape[1]


@dataclass(frozen=True)
class Material:
    """Paper 1 eq. 2-7 material: C_lit = max(emissive, ambient + diffuse + specular).

    `color` (C_a = C_d) is multiplied by `color_texture` where given; `emissive`
    is replaced by `emissive_texture` where given. `reflectivity` is k in
    C = (1 - k) C_lit + k C_reflected.
    """

    color: Vec3 = (0.8, 0.8, 0.8)
    color_texture: Optional[Texture] = None
    emissive: Vec3 = (0.0, 0.0, 0.0)
    emissive_texture: Optional[Texture] = None
    specular: Vec3 = (0.0, 0.0, 0.0)
    shininess: float = 32.0
    specular_model: str = "phong"
    reflectivity: float = 0.0
    cull: str = "back"

    def __post_init__(self):
        object.__setattr__(self, "color", check_vec3(self.color, "color", nonneg=True))
        object.__setattr__(self, "emissive", check_vec3(self.emissive, "emissive", nonneg=True))
        object.__setattr__(self, "specular", check_vec3(self.specular, "specular", nonneg=True))
        object.__setattr__(self, "shininess", check_float(self.shininess, "shininess", lo=0.0, hi=1e4))
        object.__setattr__(self, "reflectivity", check_float(self.reflectivity, "reflectivity", lo=0.0, hi=1.0))
        check_choice(self.specular_model, "specular_model", SPECULAR_MODELS)
        check_choice(self.cull, "cull", CULL_MODES)


@dataclass(frozen=True)
class Reflection:
    """How a reflective object looks up its cube map (docs/reflections.md).

    Attributes
    ----------
    method : "classic" (eq. 8-9), "paper" (eq. 10), "sphere", "box", "depth" (cube-map
        lookups), "traced" (every reflected ray traced through a BVH) or "hybrid" (traced's
        image: the depth march names each ray's hit triangle, verified against the ray; rays
        it cannot verify are traversed).
    cube_size : face edge in texels; None lets the renderer choose from the scene.
    radius : sphere proxy radius (world units); None fits it to the environment.
    box_min, box_max : box proxy corners (world space); None fits the scene's bounds.
    distance : h of the paper's correction (world units); None uses the mean
        distance from the capture centre to the environment.
    """

    method: str = "box"
    cube_size: Optional[int] = None
    radius: Optional[float] = None
    box_min: Optional[Vec3] = None
    box_max: Optional[Vec3] = None
    distance: Optional[float] = None

    def __post_init__(self):
        check_choice(self.method, "reflection.method", REFLECTION_METHODS)
        if self.cube_size is not None:
            object.__setattr__(self, "cube_size", check_int(self.cube_size, "reflection.cube_size", lo=1, hi=4096))
        if self.radius is not None:
            object.__setattr__(self, "radius", check_float(self.radius, "reflection.radius", lo=0.0, lo_open=True))
        if self.distance is not None:
            object.__setattr__(
                self, "distance", check_float(self.distance, "reflection.distance", lo=0.0, lo_open=True)
            )
        if (self.box_min is None) != (self.box_max is None):
            raise SceneError("reflection: give both box_min and box_max, or neither")
        if self.box_min is not None:
            lo = check_vec3(self.box_min, "reflection.box_min")
            hi = check_vec3(self.box_max, "reflection.box_max")
            if not all(a < b for a, b in zip(lo, hi)):
                raise SceneError(f"reflection: box_min {lo} must be below box_max {hi} on every axis")
            object.__setattr__(self, "box_min", lo)
            object.__setattr__(self, "box_max", hi)


def rotation_matrix(rotation_deg: Vec3) -> np.ndarray:
    """(3, 3) float64 rotation about X, then Y, then Z (degrees): R = Rz @ Ry @ Rx."""
    ax, ay, az = np.radians(rotation_deg)
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class Object:
    """A mesh placed in the world with a material.

    world_from_model = translate(position) @ rotate(rotation) @ scale(scale).
    """

    mesh: Mesh
    material: Material = field(default_factory=Material)
    position: Vec3 = (0.0, 0.0, 0.0)
    rotation: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)
    reflection: Reflection = field(default_factory=Reflection)
    name: str = "object"

    def __post_init__(self):
        if not isinstance(self.mesh, Mesh):
            raise SceneError(f"{self.name}.mesh: expected a Mesh, got {type(self.mesh).__name__}")
        if not isinstance(self.material, Material):
            raise SceneError(f"{self.name}.material: expected a Material")
        object.__setattr__(self, "position", check_vec3(self.position, f"{self.name}.position"))
        object.__setattr__(self, "rotation", check_vec3(self.rotation, f"{self.name}.rotation"))
        scale = self.scale
        if isinstance(scale, (int, float)) and not isinstance(scale, bool):
            scale = (scale, scale, scale)
        scale = check_vec3(scale, f"{self.name}.scale")
        if any(s == 0 for s in scale):
            raise SceneError(f"{self.name}.scale: must be non-zero on every axis, got {scale}")
        object.__setattr__(self, "scale", scale)
        # The device transforms in float32: world positions must stay finite, and normals, which
        # scale by 1 / scale per axis before they are normalized, must keep a representable
        # squared length (see normal_from_model).
        world = self.mesh.positions.astype(np.float64) @ self.world_from_model[:3, :3].T + np.asarray(self.position)
        reach = float(np.abs(world).max())
        if reach > MAX_WORLD_COORDINATE:
            raise SceneError(
                f"{self.name}.scale: vertices reach {reach:.6g} world units from the origin, more "
                f"than the float32 limit of {MAX_WORLD_COORDINATE:g}; scale the object down"
            )
        ratio = min(map(abs, scale)) / max(map(abs, scale))
        if ratio < MIN_AXIS_SCALE_RATIO:
            raise SceneError(
                f"{self.name}.scale: axis scales {scale} differ by a factor of {1 / ratio:.6g}, more "
                f"than {1 / MIN_AXIS_SCALE_RATIO:g}: float32 normals would lose their length "
                f"(the normal matrix scales by 1 / scale); flatten the mesh itself instead"
            )

    @property
    def world_from_model(self) -> np.ndarray:
        """(4, 4) float64 affine transform."""
        m = np.eye(4)
        m[:3, :3] = rotation_matrix(self.rotation) * np.asarray(self.scale)[None, :]
        m[:3, 3] = self.position
        return m

    @property
    def mirrors(self) -> bool:
        """Whether the transform mirrors (negative determinant: an odd number of negative
        scales), which turns counter-clockwise faces clockwise."""
        return (sum(s < 0 for s in self.scale) % 2) == 1

    @property
    def normal_from_model(self) -> np.ndarray:
        """(3, 3) float64: the inverse transpose of the linear part, R diag(1 / scale), divided
        by its largest axis factor so that its entries lie in [-1, 1] (normals are normalized
        after the transform; a positive factor keeps their direction, also when mirrored)."""
        inv_scale = 1.0 / np.asarray(self.scale)
        return rotation_matrix(self.rotation) * (inv_scale / np.abs(inv_scale).max())[None, :]

    def world_faces(self) -> np.ndarray:
        """(m, 3) int32 faces, counter-clockwise from the front in world space: the mesh's
        own, with the winding reversed where the transform mirrors."""
        return self.mesh.faces[:, ::-1] if self.mirrors else self.mesh.faces

    def world_positions(self) -> np.ndarray:
        """(n, 3) float64 mesh positions in world space."""
        m = self.world_from_model
        return self.mesh.positions.astype(np.float64) @ m[:3, :3].T + m[:3, 3]

    def world_normals(self) -> np.ndarray:
        """(n, 3) float64 unit mesh normals in world space (inverse-transpose)."""
        n = self.mesh.normals.astype(np.float64) @ self.normal_from_model.T
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)

    @property
    def is_reflective(self) -> bool:
        return self.material.reflectivity > 0.0


@dataclass(frozen=True)
class Light:
    """A point light: I_d = I_s = color, unattenuated (paper eq. 2-3)."""

    position: Vec3
    color: Vec3 = (1.0, 1.0, 1.0)

    def __post_init__(self):
        object.__setattr__(self, "position", check_vec3(self.position, "light.position"))
        object.__setattr__(self, "color", check_vec3(self.color, "light.color", nonneg=True))


@dataclass(frozen=True)
class Camera:
    """A pinhole camera. Pixel (i, j), row 0 at the top, is sampled at its centre:
    nx = 2(i + 0.5)/W - 1, ny = 1 - 2(j + 0.5)/H."""

    position: Vec3 = (0.0, 0.0, 5.0)
    target: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov_y: float = 60.0
    width: int = 640
    height: int = 480
    near: float = 0.05
    far: float = 1000.0

    def __post_init__(self):
        pos = check_vec3(self.position, "camera.position")
        tgt = check_vec3(self.target, "camera.target")
        up = check_vec3(self.up, "camera.up")
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "target", tgt)
        object.__setattr__(self, "up", up)
        object.__setattr__(
            self, "fov_y", check_float(self.fov_y, "camera.fov_y", lo=0.0, hi=180.0, lo_open=True, hi_open=True)
        )
        object.__setattr__(self, "width", check_int(self.width, "camera.width", lo=1, hi=MAX_VIEWPORT))
        object.__setattr__(self, "height", check_int(self.height, "camera.height", lo=1, hi=MAX_VIEWPORT))
        near = check_float(self.near, "camera.near", lo=0.0, lo_open=True)
        far = check_float(self.far, "camera.far", lo=near, lo_open=True)
        object.__setattr__(self, "near", near)
        object.__setattr__(self, "far", far)
        forward = np.subtract(tgt, pos)
        if np.linalg.norm(forward) < 1e-12:
            raise SceneError(f"camera: target {tgt} equals position {pos}")
        if np.linalg.norm(np.cross(forward, up)) < 1e-9 * np.linalg.norm(forward) * max(np.linalg.norm(up), 1e-30):
            raise SceneError(f"camera.up: {up} is parallel to the view direction")

    @property
    def world_from_view(self) -> np.ndarray:
        """(4, 4) float64: view space looks down -Z with +Y up (OpenGL)."""
        eye = np.asarray(self.position)
        f = np.subtract(self.target, eye)
        f /= np.linalg.norm(f)
        r = np.cross(f, self.up)
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, u, -f, eye
        return m

    @property
    def view_from_world(self) -> np.ndarray:
        return np.linalg.inv(self.world_from_view)

    @property
    def clip_from_view(self) -> np.ndarray:
        return perspective(self.fov_y, self.width / self.height, self.near, self.far)

    @property
    def clip_from_world(self) -> np.ndarray:
        return self.clip_from_view @ self.view_from_world

    def primary_rays(self) -> Tuple[np.ndarray, np.ndarray]:
        """Rays through every pixel centre, row-major from the top row.

        Returns
        -------
        origins : (H*W, 3) float64, world space (all the eye).
        directions : (H*W, 3) float64, world space, unit length.
        """
        w, h = self.width, self.height
        i, j = np.meshgrid(np.arange(w), np.arange(h))
        nx = 2.0 * (i + 0.5) / w - 1.0
        ny = 1.0 - 2.0 * (j + 0.5) / h
        tan_half = math.tan(math.radians(self.fov_y) / 2.0)
        d_view = np.stack([nx * tan_half * w / h, ny * tan_half, -np.ones_like(nx)], -1).reshape(-1, 3)
        d_world = d_view @ self.world_from_view[:3, :3].T
        d_world /= np.linalg.norm(d_world, axis=1, keepdims=True)
        return np.broadcast_to(np.asarray(self.position, float), d_world.shape).copy(), d_world


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) float64 OpenGL projection: view space (-Z forward) to clip space, z_ndc in [-1, 1]."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


# Largest image edge the fixed-point rasterizer supports (see kernels/common/fixed.h).
MAX_VIEWPORT = 8192


@dataclass(frozen=True, eq=False)
class Environment:
    """A static cube map seen where nothing was drawn.

    Attributes
    ----------
    faces : (6, s, s, 3) float32 linear RGB in GL face order +X, -X, +Y, -Y, +Z, -Z,
        each face's row 0 at the top as seen from inside the cube (GL cube-map
        orientation: face +X has s = -z, t = -y, ...).
    name : the source file(s), used in messages.
    """

    faces: np.ndarray
    name: str = "environment"

    def __post_init__(self):
        f = np.ascontiguousarray(self.faces, dtype=np.float32)
        if f.ndim != 4 or f.shape[0] != 6 or f.shape[1] != f.shape[2] or f.shape[3] != 3 or f.shape[1] < 1:
            raise SceneError(f"{self.name}: expected cube faces of shape (6, s, s, 3), got {f.shape}")
        if not np.isfinite(f).all():
            raise SceneError(f"{self.name}: faces contain NaN or Inf")
        f = f.copy() if f is self.faces else f
        f.setflags(write=False)
        object.__setattr__(self, "faces", f)


@dataclass(frozen=True)
class Scene:
    """Everything `render` needs: one camera, objects, point lights, ambient light,
    and an optional static environment cube map.

    quality : "fixed" renders each reflector as its `reflection` says; "auto" lets the
        renderer choose method, cube size and sphere tessellation so that the mirrors'
        error against the ray-traced truth stays within `max_error` (mean absolute linear
        RGB) at the least cost (`clreflect.reference.quality.calibrate`, measured once per scene).
        When no set-up meets the budget, the most accurate one measured is rendered and
        `image.stats["auto"]` says so (`meets_budget` false; a warning is issued too).
    max_texture_texels : most texels the scene's distinct textures and environment faces may
        hold together (default `MAX_TEXTURE_TEXELS`, 2^26); the scene-file loader also refuses
        a single image beyond it before decoding it.
    animation : a `clreflect.scene.animation.Animation` (frames, camera path, keyframed
        objects) or None; `render` draws the scene as it is, `clreflect.animate` its frames.
    cube_filter : the reflections' cube-map filter ("bilinear", "nearest", "trilinear"), which
        replaces the renderer's `RenderSettings.cube_filter` for this scene; None keeps it.
    samples : samples per pixel (1, 4 or 8), which replaces `RenderSettings.samples` for this
        scene; None keeps it.
    texture_filter : "bilinear", "trilinear" or "anisotropic" (the textures' mip chains),
        which replaces `RenderSettings.texture_filter` for this scene; None keeps it.
    """

    camera: Camera
    objects: Tuple[Object, ...]
    lights: Tuple[Light, ...] = ()
    ambient: Vec3 = (0.0, 0.0, 0.0)
    environment: Optional[Environment] = None
    name: str = "scene"
    quality: str = "fixed"
    max_error: float = 0.04
    max_texture_texels: int = MAX_TEXTURE_TEXELS
    animation: Optional[Animation] = None
    cube_filter: Optional[str] = None
    samples: Optional[int] = None
    texture_filter: Optional[str] = None

    def __post_init__(self):
        check_choice(self.quality, "quality", QUALITY_MODES)
        if self.cube_filter is not None:
            check_choice(self.cube_filter, "cube_filter", CUBE_FILTERS)
        if self.texture_filter is not None:
            check_choice(self.texture_filter, "texture_filter", TEXTURE_MIP_FILTERS)
        if self.samples is not None:
            samples = check_int(self.samples, "samples", lo=1, hi=8)
            if samples not in SAMPLE_COUNTS:
                raise SceneError(f"samples: must be 1, 4 or 8, got {self.samples!r}")
            object.__setattr__(self, "samples", samples)
        object.__setattr__(
            self, "max_texture_texels", check_int(self.max_texture_texels, "max_texture_texels", lo=1, hi=1 << 40)
        )
        object.__setattr__(self, "max_error", check_float(self.max_error, "max_error", lo=0.0, hi=1.0, lo_open=True))
        if not isinstance(self.camera, Camera):
            raise SceneError(f"{self.name}.camera: expected a Camera")
        objects = tuple(self.objects)
        if not objects:
            raise SceneError(f"{self.name}: scene has no objects")
        for o in objects:
            if not isinstance(o, Object):
                raise SceneError(f"{self.name}.objects: expected Object, got {type(o).__name__}")
        lights = tuple(self.lights)
        if len(lights) > MAX_LIGHTS:
            raise SceneError(f"{self.name}.lights: at most {MAX_LIGHTS} lights, got {len(lights)}")
        object.__setattr__(self, "objects", objects)
        object.__setattr__(self, "lights", lights)
        object.__setattr__(self, "ambient", check_vec3(self.ambient, "ambient", nonneg=True))
        reflectors = sum(o.is_reflective for o in objects)
        if reflectors > MAX_REFLECTORS:
            raise SceneError(
                f"{self.name}.objects: at most {MAX_REFLECTORS} objects with reflectivity > 0 "
                f"(each renders a cube map), got {reflectors}"
            )
        if self.num_tris > MAX_TRIS:
            raise SceneError(f"{self.name}: {self.num_tris} triangles, more than the limit of {MAX_TRIS}")
        reach = near_clip_reach(self)
        if reach > MAX_NEAR_CLIP_RANGE * self.camera.near:
            raise SceneError(
                f"camera.near: triangles crossing the near plane reach {reach:.6g} units from the "
                f"eye, more than {MAX_NEAR_CLIP_RANGE:g} x near = "
                f"{MAX_NEAR_CLIP_RANGE * self.camera.near:.6g}; raise near to at least "
                f"{reach / MAX_NEAR_CLIP_RANGE:.6g} or split those triangles"
            )
        if self.animation is not None:
            from .animation import Animation

            if not isinstance(self.animation, Animation):
                raise SceneError(f"{self.name}.animation: expected an Animation, got {type(self.animation).__name__}")
            self.animation.check(self)

        reach, name = clip_coordinate_reach(self)
        if reach > MAX_CLIP_COORDINATE:
            raise SceneError(
                f"{name}: vertices reach {reach:.6g} units in the camera's clip space, more than the "
                f"float32 limit of {MAX_CLIP_COORDINATE:g} (setup multiplies three clip coordinates); "
                f"scale the scene down or bring the camera closer to it"
            )
        texels = texture_texels(self)
        if texels > self.max_texture_texels:
            raise SceneError(
                f"{self.name}: textures and environment hold {texels} texels, more than "
                f"max_texture_texels = {self.max_texture_texels}"
            )

    @property
    def num_tris(self) -> int:
        return sum(o.mesh.num_tris for o in self.objects)

    def bounds(self) -> Tuple[np.ndarray, np.ndarray]:
        """World-space AABB of all objects: ((3,), (3,)) float64."""
        pts = np.concatenate([o.world_positions() for o in self.objects])
        return pts.min(0), pts.max(0)


def clip_coordinate_reach(scene: Scene) -> Tuple[float, str]:
    """The largest |x|, |y| or |w| of any vertex in the main camera's clip space, and the name of
    the object that has it; with a reflector, at least the scene's bounding-box diagonal (its
    cube faces look from inside the scene with a 90-degree frustum)."""
    clip_from_world = scene.camera.clip_from_world
    reach, name = 0.0, scene.name
    for o in scene.objects:
        rows = clip_from_world[[0, 1, 3]]  # x, y and w
        clip = o.world_positions() @ rows[:, :3].T + rows[:, 3]
        r = float(np.abs(clip).max())
        if r > reach:
            reach, name = r, o.name
    if any(o.is_reflective for o in scene.objects):
        lo, hi = scene.bounds()
        reach = max(reach, float(np.linalg.norm(hi - lo)))
    return reach, name


def texture_texels(scene: Scene) -> int:
    """Texels of the scene's distinct textures plus its environment's cube faces."""
    textures = {}
    for o in scene.objects:
        for tex in (o.material.color_texture, o.material.emissive_texture):
            if tex is not None:
                textures[id(tex)] = tex.num_texels
    env = 0 if scene.environment is None else scene.environment.faces.size // 3
    return sum(textures.values()) + env


def near_clip_reach(scene: Scene) -> float:
    """Largest distance from the eye of a vertex of a main-view triangle that crosses the near plane.

    Returns
    -------
    float, world units; 0.0 if no triangle crosses the near plane.
    """
    cam = scene.camera
    view_from_world = cam.view_from_world
    reach = 0.0
    for o in scene.objects:
        view = o.world_positions() @ view_from_world[:3, :3].T + view_from_world[:3, 3]
        depth = -view[o.mesh.faces, 2]  # (m, 3) along the view axis
        crossing = (depth.min(axis=1) < cam.near) & (depth.max(axis=1) >= cam.near)
        if crossing.any():
            reach = max(reach, float(np.linalg.norm(view[o.mesh.faces[crossing]], axis=-1).max()))
    return reach


# Most triangles per mesh and per scene. Setup writes one record per triangle and view
# (1 + 6 per reflector) into int32-indexed buffers of 96 bytes each; 2^21 triangles keep a
# frame with a few reflectors within a few GB and every index far from 2^31.
MAX_TRIS = 1 << 21

# Near-plane clipping runs in float32 clip space: the clipped vertex of a triangle whose far
# vertex lies at distance D carries an error of about D * 2^-24 in w, which must stay small
# against w = near. Measured (clreflect.studies.stability "coordinate_range" and the hypothesis tests):
# exact coverage up to D = 1e5 x near; single wrong pixels from 3e5 x near, whole missing
# pieces from 2e6 x near. Scenes beyond this limit are refused rather than rendered wrongly.
MAX_NEAR_CLIP_RANGE = 1e5

# Lights are a fixed-size table in the shading kernels (-D CLR_MAX_LIGHTS).
MAX_LIGHTS = 16
# Each reflector adds six cube-face views; vertex.cl loops over at most 1 + 6 * 64 views
# (-D CLR_MAX_VIEWS).
MAX_REFLECTORS = 64
