"""Procedural meshes: UV sphere, box, plane and torus.

All primitives are centred at the origin with +Y up. Front faces are
counter-clockwise seen from outside, so cross(v1 - v0, v2 - v0) points along the
outward normal. UVs follow `Mesh`: (0, 0) is the bottom-left of the image, and a
texture seen from outside, upright, is not mirrored.
"""

from __future__ import annotations

import numpy as np

from .model import Mesh, SceneError, check_float, check_int

# Generous caps: enough for any sensible tessellation, small enough that a typo
# cannot ask for gigabytes.
_MAX_SEGMENTS = 4096
_MAX_SUBDIVISIONS = 4096


def _sizes(value, count: int, name: str) -> tuple:
    """`value` (a number, or `count` numbers) as `count` positive finite floats."""
    if isinstance(value, (int, float, np.number)) and not isinstance(value, bool):
        value = (value,) * count
    try:
        items = list(value)
    except TypeError:
        raise SceneError(f"{name}: expected a number or {count} numbers, got {value!r}") from None
    if len(items) != count:
        raise SceneError(f"{name}: expected a number or {count} numbers, got {value!r}")
    return tuple(check_float(v, name, lo=0.0, lo_open=True) for v in items)


def _grid_faces(rows: int, cols: int, first: int = 0) -> np.ndarray:
    """Two CCW triangles per cell of a row-major vertex grid.

    Vertex (r, c) has index first + r * (cols + 1) + c; u grows with c and v
    with r, and u x v is the front side.

    Returns
    -------
    (2 * rows * cols, 3) int64.
    """
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = first + r * (cols + 1) + c
    b, d = a + 1, a + cols + 1
    quads = np.stack([a, b, d + 1, d], -1).reshape(-1, 4)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _around(u: np.ndarray) -> np.ndarray:
    """Unit directions in the XZ plane for u in [0, 1].

    u = 0 is -Z (the seam, at the back) and u = 0.5 is +Z; u grows towards +X
    at the front, i.e. rightwards for a viewer outside looking along -Z.

    Returns
    -------
    (..., 3) float64.
    """
    a = 2.0 * np.pi * np.asarray(u, dtype=np.float64)
    return np.stack([-np.sin(a), np.zeros_like(a), -np.cos(a)], -1)


def sphere(radius: float = 1.0, segments: int = 64, rings: int = 32) -> Mesh:
    """A UV sphere with smooth normals.

    u goes once around the Y axis, v from the south pole (0) to the north pole
    (1). Each pole is split into one vertex per segment, at the segment's
    middle u, so the polar caps are single non-degenerate triangles.

    Parameters
    ----------
    radius : float, > 0.
    segments : int, >= 3, divisions around Y.
    rings : int, >= 2, divisions from pole to pole.

    Returns
    -------
    Mesh with (rings - 1) * (segments + 1) + 2 * segments vertices and
    2 * segments * (rings - 1) triangles.
    """
    radius = check_float(radius, "radius", lo=0.0, lo_open=True)
    segments = check_int(segments, "segments", lo=3, hi=_MAX_SEGMENTS)
    rings = check_int(rings, "rings", lo=2, hi=_MAX_SEGMENTS)

    v = np.arange(1, rings) / rings
    u = np.arange(segments + 1) / segments
    lat = np.pi * v - np.pi / 2
    ring_dirs = np.cos(lat)[:, None, None] * _around(u)[None, :, :] + np.sin(lat)[:, None, None] * np.array(
        [0.0, 1.0, 0.0]
    )
    ring_uvs = np.stack(np.broadcast_arrays(u[None, :], v[:, None]), -1)

    pole_u = (np.arange(segments) + 0.5) / segments
    south, north = len(v) * (segments + 1), len(v) * (segments + 1) + segments
    dirs = np.concatenate(
        [ring_dirs.reshape(-1, 3), np.tile([0.0, -1.0, 0.0], (segments, 1)), np.tile([0.0, 1.0, 0.0], (segments, 1))]
    )
    uvs = np.concatenate(
        [ring_uvs.reshape(-1, 2), np.stack([pole_u, np.zeros(segments)], -1), np.stack([pole_u, np.ones(segments)], -1)]
    )

    j = np.arange(segments)
    top_row = (rings - 2) * (segments + 1)
    faces = np.concatenate(
        [
            np.stack([south + j, j + 1, j], -1),
            _grid_faces(rings - 2, segments),
            np.stack([top_row + j, top_row + j + 1, north + j], -1),
        ]
    )
    return Mesh(dirs * radius, dirs, uvs, faces, name="sphere")


def box(size=(1.0, 1.0, 1.0)) -> Mesh:
    """An axis-aligned box centred at the origin with flat faces.

    Each face has its own 4 vertices (24 in all) with the face normal and UVs
    0..1 across the face, upright for the side faces; the top face has -Z up
    and the bottom face +Z up in texture space.

    Parameters
    ----------
    size : float or (3,) floats, edge lengths along X, Y, Z, each > 0.

    Returns
    -------
    Mesh with 24 vertices and 12 triangles.
    """
    half = np.asarray(_sizes(size, 3, "size")) / 2.0
    x, y, z = np.eye(3)
    # (normal, texture right, texture up) per face; right x up == normal.
    frames = [(x, -z, y), (-x, z, y), (y, x, -z), (-y, x, z), (z, x, y), (-z, -x, y)]
    corner_uvs = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    positions, normals, uvs, faces = [], [], [], []
    for k, (n, right, up) in enumerate(frames):
        for s, t in corner_uvs:
            positions.append((n + (2 * s - 1) * right + (2 * t - 1) * up) * half)
            normals.append(n)
            uvs.append((s, t))
        faces += [(4 * k, 4 * k + 1, 4 * k + 2), (4 * k, 4 * k + 2, 4 * k + 3)]
    return Mesh(np.array(positions), np.array(normals), np.array(uvs), np.array(faces), name="box")


def plane(size=(1.0, 1.0), subdivisions: int = 1) -> Mesh:
    """A flat rectangle in the XZ plane, centred at the origin, facing +Y.

    u grows with +X and v with -Z, so seen from above with -Z up the texture
    is upright and unmirrored.

    Parameters
    ----------
    size : float or (2,) floats, extent along X and Z, each > 0.
    subdivisions : int, >= 1, cells along each side.

    Returns
    -------
    Mesh with (subdivisions + 1) ** 2 vertices and 2 * subdivisions ** 2 triangles.
    """
    sx, sz = _sizes(size, 2, "size")
    n = check_int(subdivisions, "subdivisions", lo=1, hi=_MAX_SUBDIVISIONS)
    t = np.linspace(0.0, 1.0, n + 1)
    v, u = np.meshgrid(t, t, indexing="ij")
    positions = np.stack([(u - 0.5) * sx, np.zeros_like(u), (0.5 - v) * sz], -1).reshape(-1, 3)
    normals = np.tile([0.0, 1.0, 0.0], (len(positions), 1))
    uvs = np.stack([u, v], -1).reshape(-1, 2)
    return Mesh(positions, normals, uvs, _grid_faces(n, n), name="plane")


def torus(major_radius: float = 1.0, minor_radius: float = 0.25, segments: int = 64, sides: int = 32) -> Mesh:
    """A ring torus around the Y axis with smooth normals.

    u goes once around Y (seam at -Z), v once around the tube starting at the
    outer equator and rising towards +Y.

    Parameters
    ----------
    major_radius : float, > 0, distance from the Y axis to the tube's centre.
    minor_radius : float, in (0, major_radius), the tube's radius.
    segments : int, >= 3, divisions around Y.
    sides : int, >= 3, divisions around the tube.

    Returns
    -------
    Mesh with (segments + 1) * (sides + 1) vertices and 2 * segments * sides triangles.
    """
    major = check_float(major_radius, "major_radius", lo=0.0, lo_open=True)
    minor = check_float(minor_radius, "minor_radius", lo=0.0, lo_open=True)
    if minor >= major:
        # A horn or spindle torus passes through its own axis and is not a closed surface.
        raise SceneError(f"minor_radius: must be less than major_radius {major}, got {minor_radius!r}")
    segments = check_int(segments, "segments", lo=3, hi=_MAX_SEGMENTS)
    sides = check_int(sides, "sides", lo=3, hi=_MAX_SEGMENTS)

    v, u = np.meshgrid(np.arange(sides + 1) / sides, np.arange(segments + 1) / segments, indexing="ij")
    out = _around(u)
    b = 2.0 * np.pi * v
    normals = np.cos(b)[..., None] * out + np.sin(b)[..., None] * np.array([0.0, 1.0, 0.0])
    positions = major * out + minor * normals
    uvs = np.stack([u, v], -1)
    return Mesh(
        positions.reshape(-1, 3), normals.reshape(-1, 3), uvs.reshape(-1, 2), _grid_faces(sides, segments), name="torus"
    )


PRIMITIVES = {"sphere": sphere, "box": box, "plane": plane, "torus": torus}
"""Primitive constructors by the name a scene file uses."""
