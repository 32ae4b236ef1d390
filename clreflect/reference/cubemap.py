"""Reference cube-map addressing and sampling in plain NumPy float64 (OpenGL conventions).

Faces are numbered 0..5 = +X, -X, +Y, -Y, +Z, -Z (GL_TEXTURE_CUBE_MAP_POSITIVE_X + i).
A direction selects the face of its major axis and face coordinates from the GL
specification's table (sc, tc, ma)::

    face   sc   tc   ma
    +X     -z   -y   x
    -X     +z   -y   x
    +Y     +x   +z   y
    -Y     +x   -z   y
    +Z     +x   -y   z
    -Z     -x   -y   z

    s = (sc / |ma| + 1) / 2,   t = (tc / |ma| + 1) / 2

Texel arrays are (6, size, size, 3) indexed [face, row, col] with row = t * size
and col = s * size: the layout of `scene.Environment.faces` and of the cube maps
the kernels build. Bilinear filtering is seam-free: a filter tap that falls off
its face is fetched from the neighbouring face, and one beyond a cube corner is
the average of the other three taps.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

# Per face f, in world space: the outward axis of the face and the unit vectors
# along which sc and tc grow, so that dir = |ma| * (AXIS + sc/|ma| * SC + tc/|ma| * TC).
_AXIS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
_SC = np.array([[0, 0, -1], [0, 0, 1], [1, 0, 0], [1, 0, 0], [1, 0, 0], [-1, 0, 0]], float)
_TC = np.array([[0, -1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0], [0, -1, 0]], float)


CUBE_FILTERS = ("bilinear", "nearest")
"""The filters `sample_cube` takes (trilinear lookups: `mip_chain` and `sample_cube_trilinear`)."""


def face_coords(dirs) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cube face and face coordinates of directions.

    Parameters
    ----------
    dirs : (n, 3) float, world space, non-zero (need not be unit length).

    Returns
    -------
    face : (n,) int64 in 0..5 (+X, -X, +Y, -Y, +Z, -Z). On ties the major axis is
        X before Y before Z.
    s, t : (n,) float64 in [0, 1].
    """
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    a = np.abs(d)
    axis = np.where((a[:, 0] >= a[:, 1]) & (a[:, 0] >= a[:, 2]), 0, np.where(a[:, 1] >= a[:, 2], 1, 2))
    rows = np.arange(len(d))
    face = 2 * axis + (d[rows, axis] < 0)
    ma = a[rows, axis]
    sc = np.einsum("ij,ij->i", d, _SC[face])
    tc = np.einsum("ij,ij->i", d, _TC[face])
    return face, (sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0


def face_directions(size: int) -> np.ndarray:
    """Unit directions through every texel centre.

    Parameters
    ----------
    size : face edge in texels.

    Returns
    -------
    (6, size, size, 3) float64, world space, indexed [face, row, col]; face_coords
    maps [f, j, i] back to face f, s = (i + 0.5) / size, t = (j + 0.5) / size.
    """
    c = 2.0 * (np.arange(size) + 0.5) / size - 1.0
    tc, sc = np.meshgrid(c, c, indexing="ij")
    d = (
        _AXIS[:, None, None, :]
        + sc[None, :, :, None] * _SC[:, None, None, :]
        + tc[None, :, :, None] * _TC[:, None, None, :]
    )
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _nearest_index(coord: np.ndarray, size: int) -> np.ndarray:
    """Texel index containing face coordinate `coord` in [0, 1]; 1.0 belongs to the last texel."""
    return np.clip(np.floor(coord * size).astype(np.int64), 0, size - 1)


def _fetch(faces: np.ndarray, face: np.ndarray, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Texels at integer (col, row) of `face`, where col or row may be -1 or size.

    An index one step off the face names a texel centre beyond the face's edge,
    on the face's plane; its direction is looked up (nearest) on the face it
    actually points into, which gives the neighbouring face's edge texel. (With
    both col and row off, the result is some texel near the corner; the caller
    replaces it.)
    """
    size = faces.shape[1]
    off = (col < 0) | (col >= size) | (row < 0) | (row >= size)
    face, col, row = face.copy(), col.copy(), row.copy()
    if off.any():
        f = face[off]
        sc = 2.0 * (col[off] + 0.5) / size - 1.0
        tc = 2.0 * (row[off] + 0.5) / size - 1.0
        d = _AXIS[f] + sc[:, None] * _SC[f] + tc[:, None] * _TC[f]
        face[off], s, t = face_coords(d)
        col[off], row[off] = _nearest_index(s, size), _nearest_index(t, size)
    return faces[face, row, col].astype(np.float64)


def sample_cube(faces, dirs, filter: str = "bilinear") -> np.ndarray:
    """Sample a cube map along directions.

    Parameters
    ----------
    faces : (6, size, size, 3) float texels, [face, row = t * size, col = s * size].
    dirs : (n, 3) float, world space, non-zero.
    filter : "bilinear" (between texel centres, seam-free across faces) or "nearest".

    Returns
    -------
    (n, 3) float64.
    """
    faces = np.asarray(faces)
    if faces.ndim != 4 or faces.shape[0] != 6 or faces.shape[1] != faces.shape[2]:
        raise ValueError(f"expected cube faces of shape (6, s, s, c), got {faces.shape}")
    if filter not in CUBE_FILTERS:
        raise ValueError(f"filter must be one of {CUBE_FILTERS}, got {filter!r}")
    size = faces.shape[1]
    face, s, t = face_coords(dirs)
    if filter == "nearest":
        return faces[face, _nearest_index(t, size), _nearest_index(s, size)].astype(np.float64)
    # Continuous texel coordinates with texel centres at integers.
    x, y = s * size - 0.5, t * size - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    cols, rows = (x0, x0 + 1), (y0, y0 + 1)
    taps = np.stack([np.stack([_fetch(faces, face, c, r) for c in cols]) for r in rows])  # [dy, dx, n, 3]
    col_off = np.stack([(c < 0) | (c >= size) for c in cols])
    row_off = np.stack([(r < 0) | (r >= size) for r in rows])
    # A tap off both edges lies beyond a cube corner, where only three texels
    # meet: it takes the average of the footprint's other three taps (the GL
    # spec's recommended rule for seamless filtering).
    corner = row_off[:, None] & col_off[None, :]
    taps = np.where(corner[..., None], (taps.sum((0, 1)) - taps) / 3.0, taps)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    wx, wy = np.stack([1 - fx, fx]), np.stack([1 - fy, fy])
    return (wy[:, None] * wx[None, :] * taps).sum((0, 1))


def mip_chain(faces) -> list:
    """The mip chain of a cube map, as the mip stage builds it (kernels/common/cubemip.h).

    Parameters
    ----------
    faces : (6, size, size, c) float texels.

    Returns
    -------
    list of (6, s, s, c) float64 arrays, level 0 (`faces`) first: each next level the mean of
    the 2 x 2 texels of the same face, while the size is even (down to 1 texel).
    """
    level = np.asarray(faces, np.float64)
    chain = [level]
    while level.shape[1] > 1 and level.shape[1] % 2 == 0:
        level = 0.25 * (level[:, 0::2, 0::2] + level[:, 1::2, 0::2] + level[:, 0::2, 1::2] + level[:, 1::2, 1::2])
        chain.append(level)
    return chain


def cube_lod(size: int, levels: int, dirs, cone) -> np.ndarray:
    """The lookup level of a ray cone of full angle `cone` (radians) along `dirs` in a chain of
    `levels` levels whose level 0 has faces of `size` texels: log2 of the cone's width in
    level-0 texels over two (the bilinear taps of that level then span the cone), a texel
    spanning (2 / size) (ma / |d|)^1.5 radians towards d; clamped to [0, levels - 1].

    Returns
    -------
    (n,) float64.
    """
    d = np.asarray(dirs, np.float64).reshape(-1, 3)
    ma = np.abs(d).max(axis=1)
    ratio = np.linalg.norm(d, axis=1) / ma
    lod = np.log2(np.maximum(np.asarray(cone, np.float64), 1e-30) * size / 4.0) + 1.5 * np.log2(ratio)
    return np.clip(lod, 0.0, levels - 1)


def sample_cube_trilinear(chain, dirs, lod) -> np.ndarray:
    """Sample a mip chain (`mip_chain`) along directions at fractional levels: the seam-free
    bilinear lookup in the two levels around each level, blended linearly.

    Parameters
    ----------
    chain : list of (6, s, s, c) levels, level 0 first.
    dirs : (n, 3) float, world space, non-zero.
    lod : (n,) float levels, clamped to the chain.

    Returns
    -------
    (n, c) float64.
    """
    dirs = np.asarray(dirs, np.float64).reshape(-1, 3)
    lod = np.clip(np.asarray(lod, np.float64), 0.0, len(chain) - 1)
    out = np.zeros((len(dirs), chain[0].shape[-1]))
    for level, faces in enumerate(chain):
        weight = np.maximum(1.0 - np.abs(lod - level), 0.0)
        used = weight > 0
        if used.any():
            out[used] += weight[used, None] * sample_cube(faces, dirs[used], "bilinear")
    return out
