"""Reference cube-map lookup vectors of the five reflection methods, NumPy float64.

These restate `reflection_lookup_lanes` and `depth_lookup` of kernels/shade.cl
(docs/reflections.md) one formula per function, vectorized over points, for the tests:
what the kernel computes for a surface point B with shading normal N seen from
the eye E, given the probe's capture centre B' and proxies. All vectors are world space; a lookup
vector needs no normalization (the cube map is addressed by direction).

Notation: R̂ = reflect(-V, N) with V = (E - B)/|E - B| (the mirror direction), L = B - B'.

* classic (eq. 8-9): R from the view-space position and normal, then T = R V⁻¹;
  this is the world-space mirror direction R̂, exact only for an infinitely
  distant environment.
* paper (eq. 10, read as Brennan 2002): L + h R̂, h = the probe's distance.
* sphere: L + t R̂ with t the exit of the ray B + t R̂ from the sphere of radius r
  around B'; a miss (negative discriminant) falls back to R̂.
* box (Lagarde & Zanuttini 2012): L + t R̂ with t the ray's exit from the AABB;
  direction components below `DIR_EPS` in size are replaced by ±DIR_EPS (as in
  the kernel, which avoids x/0); a non-positive t (B beyond one of the exit
  planes, so outside the box) falls back to R̂. (B outside the box but facing
  it gets a positive t: the formula assumes the proxy contains B.)
* depth: marches B + t R̂ in `steps` equal steps from 0 to `MARCH_REACH` times the
  box exit (past it, so that geometry on the proxy itself is crossed despite the
  stored distances' texel quantization), comparing |L + t R̂| with the distance
  the cube map stored towards L + t R̂ (nearest texel); the first step from in
  front (gap < 0) to behind (gap >= 0) is refined `refine` times by the secant
  rule, keeping the bracket; the lookup is L + t R̂ at the bracket end with the smaller gap.
  No crossing falls back to the box lookup, or to R̂ where B is outside the box.
"""

from __future__ import annotations

from typing import Callable, Tuple

import numpy as np

from . import cubemap as cubemap_ref

DIR_EPS = 1e-6
"""Smallest direction component the box exit divides by (CLR_DIR_EPS in shade.cl)."""

MARCH_REACH = 1.5
"""The depth march covers this multiple of the box exit distance (CLR_MARCH_REACH)."""


def _rows(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).reshape(-1, 3)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def reflect(d, n) -> np.ndarray:
    """Mirror directions d - 2 (d . n) n.

    Parameters
    ----------
    d : (n, 3) float, incoming directions.
    n : (n, 3) float, unit normals.

    Returns
    -------
    (n, 3) float64.
    """
    d, n = _rows(d), _rows(n)
    return d - 2.0 * _dot(d, n)[:, None] * n


def mirror_direction(b, n, eye) -> np.ndarray:
    """R̂ = reflect(-V, N): the unit mirror direction at points b seen from `eye`.

    Parameters
    ----------
    b : (n, 3) float, world-space surface points.
    n : (n, 3) float, unit shading normals.
    eye : (3,) float, world-space eye.

    Returns
    -------
    (n, 3) float64, unit length.
    """
    b = _rows(b)
    return reflect(_unit(b - np.asarray(eye, np.float64)), n)


def classic_lookup(b, n, view_from_world) -> np.ndarray:
    """Eq. 8-9: R = P̂ - 2N(P̂ . N) in view space, then T = R V⁻¹ back to world space.

    Parameters
    ----------
    b : (n, 3) float, world-space surface points.
    n : (n, 3) float, world-space unit normals.
    view_from_world : (4, 4) float, the camera's rigid view matrix V.

    Returns
    -------
    (n, 3) float64 world-space lookup vectors (unit length).
    """
    v = np.asarray(view_from_world, np.float64)
    p_view = _rows(b) @ v[:3, :3].T + v[:3, 3]
    n_view = _rows(n) @ v[:3, :3].T
    r_view = reflect(_unit(p_view), n_view)
    # A row vector times the inverse rotation, i.e. V^T applied to the column R.
    return r_view @ v[:3, :3]


def paper_lookup(b, r, center, distance: float) -> np.ndarray:
    """Eq. 10 as implemented: (B - B') + h R̂.

    Parameters
    ----------
    b : (n, 3) float, world-space surface points.
    r : (n, 3) float, unit mirror directions.
    center : (3,) float, the capture centre B'.
    distance : h, the environment distance.

    Returns
    -------
    (n, 3) float64.
    """
    return _rows(b) - np.asarray(center, np.float64) + distance * _rows(r)


def sphere_lookup(b, r, center, radius: float) -> Tuple[np.ndarray, np.ndarray]:
    """Sphere proxy: L + t R̂, t = -b + sqrt(b² - (|L|² - r²)) with b = R̂ . L.

    Parameters
    ----------
    b : (n, 3) float, world-space surface points.
    r : (n, 3) float, unit mirror directions.
    center : (3,) float, the sphere's centre B'.
    radius : its radius.

    Returns
    -------
    lookup : (n, 3) float64, R̂ where the ray misses the sphere.
    hit : (n,) bool, False where the kernel counts a sphere miss.
    """
    r = _rows(r)
    lo = _rows(b) - np.asarray(center, np.float64)
    bl = _dot(r, lo)
    disc = bl * bl - (_dot(lo, lo) - radius * radius)
    hit = disc >= 0.0
    t = np.sqrt(np.where(hit, disc, 0.0)) - bl
    return np.where(hit[:, None], lo + t[:, None] * r, r), hit


def box_exit(b, r, box_min, box_max) -> np.ndarray:
    """Distance along unit r from b to the exit of the AABB.

    Non-positive when b lies beyond one of the exit planes (so outside the box);
    positive for any b inside the box, and also for some outside it.

    Parameters
    ----------
    b : (n, 3) float, points.
    r : (n, 3) float, unit directions.
    box_min, box_max : (3,) float, the box corners.

    Returns
    -------
    (n,) float64.
    """
    r = _rows(r)
    rs = np.where(np.abs(r) < DIR_EPS, np.copysign(DIR_EPS, r), r)
    plane = np.where(rs > 0.0, np.asarray(box_max, np.float64), np.asarray(box_min, np.float64))
    return ((plane - _rows(b)) / rs).min(axis=1)


def box_lookup(b, r, center, box_min, box_max) -> Tuple[np.ndarray, np.ndarray]:
    """Box proxy (Lagarde & Zanuttini): (B - B') + t R̂, t = `box_exit`.

    Parameters
    ----------
    b : (n, 3) float, world-space surface points.
    r : (n, 3) float, unit mirror directions.
    center : (3,) float, the capture centre B'.
    box_min, box_max : (3,) float, the proxy box.

    Returns
    -------
    lookup : (n, 3) float64, R̂ where t <= 0.
    hit : (n,) bool, False where the kernel counts a box miss.
    """
    b, r = _rows(b), _rows(r)
    t = box_exit(b, r, box_min, box_max)
    hit = t > 0.0
    return np.where(hit[:, None], b - np.asarray(center, np.float64) + t[:, None] * r, r), hit


def cube_distance(cube_map) -> Callable[[np.ndarray], np.ndarray]:
    """The distance a rendered cube map stored towards each direction (nearest texel).

    Parameters
    ----------
    cube_map : (6, s, s, 4) float, [face, row = t * s, col], w = distance from
        the capture centre (``Pipeline.read_cube_map``).

    Returns
    -------
    function (n, 3) directions -> (n,) float64 distances.
    """
    w = np.asarray(cube_map)[..., 3:4]
    return lambda d: cubemap_ref.sample_cube(w, d, "nearest")[:, 0]


def depth_lookup(
    b, r, center, box_min, box_max, distance: Callable[[np.ndarray], np.ndarray], steps: int = 32, refine: int = 4
) -> Tuple[np.ndarray, np.ndarray]:
    """Depth march through the stored distances to past the box exit, secant-refined.

    Parameters
    ----------
    b : (n, 3) float, world-space surface points.
    r : (n, 3) float, unit mirror directions.
    center : (3,) float, the capture centre B'.
    box_min, box_max : (3,) float, the proxy box that sets the march's reach.
    distance : stored distance towards directions (`cube_distance`).
    steps, refine : ``RenderSettings.march_steps`` and ``march_refine``.

    Returns
    -------
    lookup : (n, 3) float64; where the march found no crossing, `box_lookup`.
    hit : (n,) bool, False where the kernel counts a depth escape.
    """
    b, r = _rows(b), _rows(r)
    lo = b - np.asarray(center, np.float64)
    t_end = MARCH_REACH * np.maximum(box_exit(b, r, box_min, box_max), 0.0)

    def gap(t):
        d = lo + t[:, None] * r
        return np.linalg.norm(d, axis=1) - distance(d)

    n = len(b)
    found = np.zeros(n, bool)
    t_lo, g_lo, t_hi, g_hi = (np.zeros(n) for _ in range(4))
    t_prev, g_prev = np.zeros(n), gap(np.zeros(n))
    for k in range(1, steps + 1):
        t = t_end * k / steps
        g = gap(t)
        new = ~found & (g >= 0.0) & (g_prev < 0.0)
        t_lo[new], g_lo[new], t_hi[new], g_hi[new] = t_prev[new], g_prev[new], t[new], g[new]
        found |= new
        t_prev, g_prev = t, g
    for _ in range(refine):
        t_mid = t_lo + (t_hi - t_lo) * (g_lo / np.where(found, g_lo - g_hi, 1.0))
        g_mid = gap(t_mid)
        front = g_mid < 0.0
        t_lo, g_lo = np.where(front, t_mid, t_lo), np.where(front, g_mid, g_lo)
        t_hi, g_hi = np.where(front, t_hi, t_mid), np.where(front, g_hi, g_mid)
    fallback, _ = box_lookup(b, r, center, box_min, box_max)
    t_hit = np.where(np.abs(g_lo) < np.abs(g_hi), t_lo, t_hi)
    return np.where(found[:, None], lo + t_hit[:, None] * r, fallback), found
