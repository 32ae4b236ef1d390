"""Loaders from files to scene objects: meshes (trimesh), textures and cube maps (Pillow)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from ..scene.colors import srgb_to_linear
from ..scene.model import (
    MAX_TEXTURE_TEXELS,
    TEXTURE_FILTERS,
    TEXTURE_WRAPS,
    Environment,
    Mesh,
    SceneError,
    Texture,
    check_floats,
)
from .tables import Table, file_problem

COLOR_SPACES = ("srgb", "linear")
TEXTURE_KEYS = ("path", "color_space", "filter", "wrap")
ENVIRONMENT_KEYS = ("faces", "cross", "color_space")

# Cell (row, column) of each GL face, +X -X +Y -Y +Z -Z, in a 4x3 horizontal cross.
# The cross unfolds the cube as seen from inside in GL's own cube-map orientation,
# so every face is cut out as is, without rotation.
CROSS_CELLS = ((1, 2), (1, 0), (0, 1), (2, 1), (1, 1), (1, 3))


def smooth_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals, shared by all vertices at the same position.

    Vertices split only for UV seams (or never merged, as in STL) therefore get
    one continuous normal.

    Parameters
    ----------
    positions : (n, 3) float.
    faces : (m, 3) int, counter-clockwise seen from the front.

    Returns
    -------
    (n, 3) float64, unit length. A vertex whose faces cancel out keeps the sum
    over its own faces, and one used by no face (or only degenerate ones) gets +Z.
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    # The cross product's length is twice the triangle's area: the weight we want.
    face_n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    per_vertex = np.zeros_like(p)
    np.add.at(per_vertex, f.ravel(), np.repeat(face_n, 3, axis=0))
    # Adding 0.0 turns -0.0 into 0.0, which np.unique would otherwise tell apart.
    _, group = np.unique(p + 0.0, axis=0, return_inverse=True)
    group = group.reshape(-1)
    shared = np.zeros((group.max() + 1, 3))
    np.add.at(shared, group, per_vertex)
    normals = shared[group]
    # "Zero" is relative to the mesh's own triangles; all-degenerate gives tiny = 0.
    tiny = 1e-9 * np.linalg.norm(face_n, axis=1).max(initial=0.0)
    cancelled = np.linalg.norm(normals, axis=1) <= tiny
    normals[cancelled] = per_vertex[cancelled]
    normals[np.linalg.norm(normals, axis=1) <= tiny] = (0.0, 0.0, 1.0)
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def mesh_part(geom: trimesh.Trimesh, transform: np.ndarray, name: str = "mesh"):
    """One scene-graph instance as world-space float64 (positions, normals, uvs) and int64 faces.

    The file's own vertex normals are kept where it has them (zero ones mean "none here");
    the others are smooth area-weighted normals (`smooth_normals`). NaN, Inf and values beyond
    float32 are refused by value (SceneError naming `name`) before any arithmetic on them."""
    linear, offset = transform[:3, :3], transform[:3, 3]
    check_floats(geom.vertices, f"{name}.positions")
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is refused just below, by value
        positions = np.asarray(geom.vertices, dtype=np.float64) @ linear.T + offset
    check_floats(positions, f"{name}.positions")
    faces = np.asarray(geom.faces, dtype=np.int64)
    if np.linalg.det(linear) < 0:
        # A mirroring transform turns CCW faces clockwise (glTF 2.0 §3.7.4).
        faces = faces[:, ::-1]
    normals = None
    # With process=False trimesh keeps the file's normals in its cache and computes
    # them only on demand, so their presence there tells us the file had them.
    if "vertex_normals" in geom._cache:
        check_floats(geom.vertex_normals, f"{name}.normals")
        normals = np.asarray(geom.vertex_normals, dtype=np.float64) @ np.linalg.inv(linear)
    uv = getattr(geom.visual, "uv", None)
    if uv is None or len(uv) != len(positions):
        uv = np.zeros((len(positions), 2))
    check_floats(uv, f"{name}.uvs")
    if normals is None:
        normals = smooth_normals(positions, faces)
    else:
        length = np.linalg.norm(normals, axis=1)
        missing = length <= 1e-12
        normals = normals / np.maximum(length, 1e-30)[:, None]
        if missing.any():
            normals[missing] = smooth_normals(positions, faces)[missing]
    return positions, normals, np.asarray(uv, dtype=np.float64), faces


def read_scene_graph(path: Path, what: str = "mesh"):
    """The trimesh scene of a mesh or glTF file (not processed: vertices are not merged, so
    UV seams and hard edges survive); SceneError naming the file if it cannot be read."""
    problem = file_problem(path)
    if problem:
        raise SceneError(f"{path}: {what} file {problem}")
    try:
        # Files with Inf or huge numbers make trimesh's own arithmetic warn; mesh_part refuses them.
        with np.errstate(all="ignore"):
            return trimesh.load_scene(str(path), process=False)
    except ImportError:
        # trimesh guesses the encoding of text that is not UTF-8 with an optional module: for
        # the formats read here such bytes are garbage, not another encoding.
        raise SceneError(
            f"{path}: cannot read {what}: not a valid {path.suffix or 'mesh'} file "
            f"(neither UTF-8 text nor a binary layout trimesh reads)"
        ) from None
    # trimesh's parsers raise whatever their input provokes (ValueError, KeyError,
    # IndexError, struct.error, NotImplementedError for unknown formats, ...).
    except Exception as e:
        raise SceneError(f"{path}: cannot read {what}: {type(e).__name__}: {e}") from None


def load_mesh(path) -> Mesh:
    """Read a triangle mesh (OBJ, STL, PLY, glTF/GLB, ...) with trimesh.

    Vertices are not merged, so UV seams and hard edges survive. The file's own
    vertex normals are kept where it has them; otherwise smooth area-weighted
    normals are computed (see `smooth_normals`). Multi-part files are flattened
    with their scene-graph transforms applied.

    Parameters
    ----------
    path : str or Path.

    Returns
    -------
    Mesh named after `path`.

    Raises
    ------
    SceneError
        Naming the file, if it is missing, unreadable or has no triangles.
    """
    path = Path(path)
    loaded = read_scene_graph(path)
    parts = []
    for node in loaded.graph.nodes_geometry:
        transform, geom_name = loaded.graph[node]
        geom = loaded.geometry[geom_name]
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces):
            parts.append(mesh_part(geom, np.asarray(transform, dtype=np.float64), str(path)))
    if not parts:
        raise SceneError(f"{path}: mesh has no faces")

    positions, normals, uvs, faces = [], [], [], []
    first = 0
    for p, n, uv, f in parts:
        positions.append(p)
        normals.append(n)
        uvs.append(uv)
        faces.append(f + first)
        first += len(p)
    return Mesh(
        np.concatenate(positions), np.concatenate(normals), np.concatenate(uvs), np.concatenate(faces), name=str(path)
    )


# Decoded values of every 8-bit and 16-bit code (float64 math, stored float32), so that an
# image converts in one table lookup per channel, with no float64 copy of the whole image.
_LEVELS = {8: 256, 16: 65536}


def _decode(values: np.ndarray, color_space: str) -> np.ndarray:
    return srgb_to_linear(values) if color_space == "srgb" else values


def _code_table(bits: int, color_space: str) -> np.ndarray:
    codes = np.arange(_LEVELS[bits], dtype=np.float64) / (_LEVELS[bits] - 1)
    return _decode(codes, color_space).astype(np.float32)


def _read_image(path: Path, where: str, color_space: str, max_texels: int = MAX_TEXTURE_TEXELS) -> np.ndarray:
    """An image file as (h, w, 3) float32 linear RGB, row 0 at the top, decoded from
    `color_space` in one pass: 12 bytes per texel plus at most 4 of scratch. Images of more
    than `max_texels` texels are refused from their header, before their pixels are read."""
    problem = file_problem(path)
    if problem:
        raise SceneError(f"{where}: image file {problem}: {path}")
    try:
        # Pillow warns about damaged files it can still read (one more line on stderr); the
        # result is checked like any other, and oversized images are refused below.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with Image.open(path) as img:
                w, h = img.size
                if w * h > max_texels:
                    raise SceneError(
                        f"{where}: {path} is {w}x{h} = {w * h} texels, more than max_texture_texels = {max_texels}"
                    )
                img.load()
                if img.mode == "F":
                    grey = _decode_floats(np.asarray(img), color_space)
                elif img.mode.startswith("I"):
                    # 16-bit greyscale (PNG opens as "I;16" or, in older Pillow, "I").
                    codes = np.asarray(img)
                    if codes.min(initial=0) >= 0 and codes.max(initial=0) < _LEVELS[16]:
                        grey = _code_table(16, color_space)[codes]
                    else:
                        grey = _decode_floats(codes, color_space, 65535.0)
                elif img.mode in ("1", "L", "LA", "La"):
                    grey = _code_table(8, color_space)[np.asarray(img.convert("L"))]
                else:
                    return _code_table(8, color_space)[np.asarray(img.convert("RGB"))]
    except (OSError, ValueError, Image.DecompressionBombError) as e:
        raise SceneError(f"{where}: cannot read image {path}: {e}") from None
    rgb = np.empty(grey.shape + (3,), np.float32)
    rgb[...] = grey[..., None]
    return rgb


def _decode_floats(values: np.ndarray, color_space: str, scale: float = 1.0) -> np.ndarray:
    """Image values / `scale` decoded from `color_space` as float32, in float64 a block of
    rows at a time, so that no float64 copy of the whole image exists."""
    out = np.empty(values.shape, np.float32)
    rows = max(1, (1 << 20) // max(1, values.shape[1]))
    for r in range(0, values.shape[0], rows):
        out[r : r + rows] = _decode(values[r : r + rows].astype(np.float64) / scale, color_space)
    return out


def load_texture(spec, base_dir, name: str, cache: dict | None = None, max_texels: int = MAX_TEXTURE_TEXELS) -> Texture:
    """Read a texture described by a scene file.

    Parameters
    ----------
    spec : str or dict
        A file name, or a table ``{path, color_space = "srgb" | "linear",
        filter = "bilinear" | "nearest", wrap = "repeat" | "clamp"}``; a bare
        file name means srgb, bilinear, repeat.
    base_dir : str or Path, folder that relative paths resolve against.
    name : the field being read (e.g. "objects[2].color_texture"), for messages.
    cache : optional dict shared between calls, so a file used with the same
        settings by several fields is read once and yields one Texture.
    max_texels : images with more texels are refused before they are decoded.

    Returns
    -------
    Texture with (h, w, 3) float32 linear texels, row 0 the image's top row,
    named after the file.
    """
    if isinstance(spec, str):
        spec = {"path": spec}
    elif not isinstance(spec, dict):
        raise SceneError(f"{name}: expected a file name or a table, got {spec!r}")
    table = Table(spec, name, TEXTURE_KEYS)
    path = table.path("path", Path(base_dir))
    color_space = table.choice("color_space", COLOR_SPACES, "srgb")
    filter_ = table.choice("filter", TEXTURE_FILTERS, "bilinear")
    wrap = table.choice("wrap", TEXTURE_WRAPS, "repeat")
    key = (os.path.realpath(path), color_space, filter_, wrap)
    if cache is not None and key in cache:
        return cache[key]
    texels = _read_image(path, name, color_space, max_texels)
    texels.setflags(write=False)
    texture = Texture(texels, filter=filter_, wrap=wrap, name=str(path))
    if cache is not None:
        cache[key] = texture
    return texture


def load_environment(spec, base_dir, max_texels: int = MAX_TEXTURE_TEXELS) -> Environment:
    """Read a static cube map from a scene file's ``[environment]`` table.

    Parameters
    ----------
    spec : dict
        Either ``faces = [px, nx, py, ny, pz, nz]`` (six files in GL order
        +X, -X, +Y, -Y, +Z, -Z) or ``cross = file`` (a 4x3 horizontal cross:
        middle row -X, +Z, +X, -Z; +Y above and -Y below +Z), plus
        ``color_space = "srgb" | "linear"`` (default srgb). Face images are in
        GL cube-map orientation, i.e. as usually shipped for skyboxes.
    base_dir : str or Path, folder that relative paths resolve against.

    Returns
    -------
    Environment with (6, s, s, 3) float32 linear faces.
    """
    table = Table(spec, "environment", ENVIRONMENT_KEYS)
    if ("faces" in table) == ("cross" in table):
        raise SceneError("environment: give exactly one of 'faces' (six files) or 'cross' (one file)")
    color_space = table.choice("color_space", COLOR_SPACES, "srgb")
    base_dir = Path(base_dir)

    if "cross" in table:
        path = table.path("cross", base_dir)
        cross = _read_image(path, "environment.cross", color_space, max_texels)
        h, w = cross.shape[:2]
        s = w // 4
        if w != 4 * s or h != 3 * s or s == 0:
            raise SceneError(
                f"environment.cross: {path} is {w}x{h}, expected a 4:3 horizontal "
                "cross of square faces (width divisible by 4)"
            )
        faces = np.stack([cross[r * s : (r + 1) * s, c * s : (c + 1) * s] for r, c in CROSS_CELLS])
        return Environment(faces, name=str(path))

    names = table.raw("faces")
    if not (isinstance(names, list) and len(names) == 6 and all(isinstance(n, str) and n for n in names)):
        raise SceneError(f"environment.faces: expected 6 file names (+X, -X, +Y, -Y, +Z, -Z), got {names!r}")
    paths = [base_dir / n for n in names]
    images = [_read_image(p, f"environment.faces[{i}]", color_space, max_texels // 6) for i, p in enumerate(paths)]
    for i, (p, img) in enumerate(zip(paths, images)):
        h, w = img.shape[:2]
        if h != w:
            raise SceneError(f"environment.faces[{i}]: {p} is {w}x{h}, faces must be square")
        if img.shape != images[0].shape:
            raise SceneError(
                f"environment.faces[{i}]: {p} is {w}x{h}, but faces[0] is "
                f"{images[0].shape[1]}x{images[0].shape[0]}; all faces must be the same size"
            )
    return Environment(np.stack(images), name=", ".join(map(str, paths)))
