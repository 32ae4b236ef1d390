"""NumPy float64 restatement of the textures' filtering in their mip chains (texture_filter
"trilinear" and "anisotropic", kernels/common/texture.h), written independently of the host's
mip builder: each level's texels are box means over their areas from a summed-area table, and
the lookup is bilinear per level with the texture's own wrap, blended between the two levels
around the pixel's level (and, anisotropic, averaged over taps along the footprint)."""

from __future__ import annotations

import numpy as np

from ..scene.model import Texture
from .truth import sample_texture


def _box_mean_1d(table: np.ndarray, n_dst: int, axis: int) -> np.ndarray:
    """Box means along `axis` of an array of n_src texels into n_dst texels, each over
    [i, i + 1) * n_src / n_dst, from the cumulative sum interpolated at the texel bounds."""
    n_src = table.shape[axis]
    cum = np.concatenate([np.zeros_like(np.take(table, [0], axis)), np.cumsum(table, axis)], axis)
    edges = np.arange(n_dst + 1) * (n_src / n_dst)
    lo = np.floor(edges).astype(int)
    frac = edges - lo
    hi = np.minimum(lo + 1, n_src)
    shape = [1] * table.ndim
    shape[axis] = n_dst + 1
    frac = frac.reshape(shape)
    at = np.take(cum, lo, axis) * (1 - frac) + np.take(cum, hi, axis) * frac
    return np.diff(at, axis=axis) / (n_src / n_dst)


def mip_chain(tex: Texture) -> list:
    """Levels 0.. of `tex`'s chain as (h, w, 3) float64: sides halved, rounded down, at least 1,
    down to 1 x 1."""
    levels = [tex.texels.astype(np.float64)]
    while max(levels[-1].shape[:2]) > 1:
        h, w = levels[-1].shape[:2]
        rows = _box_mean_1d(levels[-1], max(h // 2, 1), 0)
        levels.append(_box_mean_1d(rows, max(w // 2, 1), 1))
    return levels


def texture_lod(rho2: np.ndarray, levels: int) -> np.ndarray:
    """The level for a footprint of rho2 squared level-0 texels (the larger of the pixel steps
    right and down): 4^L = 1 + rho^2 / 3 (the spread of a box-filtered pixel), 0 below 1/256,
    at most levels - 1."""
    lod = 0.5 * np.log2(1.0 + np.asarray(rho2, np.float64) / 3.0)
    return np.minimum(np.where(lod < 1.0 / 256.0, 0.0, lod), levels - 1)


def sample_trilinear(tex: Texture, uv: np.ndarray, lod: np.ndarray, chain: list | None = None) -> np.ndarray:
    """(n, 3) float64: `tex` at uv (n, 2), bilinear in levels floor(lod) and floor(lod) + 1 of
    its chain, blended by the fraction of lod."""
    chain = mip_chain(tex) if chain is None else chain
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    lod = np.asarray(lod, np.float64).reshape(-1)
    out = np.zeros((len(uv), 3))
    for k, level in enumerate(chain):
        weight = np.maximum(1.0 - np.abs(lod - k), 0.0)
        used = weight > 0
        if used.any():
            level_tex = Texture(level.astype(np.float32), filter=tex.filter, wrap=tex.wrap, name=tex.name)
            out[used] += weight[used, None] * sample_texture(level_tex, uv[used])
    return out


def sample_anisotropic(
    tex: Texture, uv: np.ndarray, grad_x: np.ndarray, grad_y: np.ndarray, max_taps: int, chain: list | None = None
) -> np.ndarray:
    """(n, 3) float64: `tex` at uv (n, 2) filtered anisotropically for a pixel whose steps right
    and down change uv by grad_x and grad_y (n, 2): n = ceil(longer / shorter) taps (at most
    `max_taps`) evenly spread along the longer step, each trilinear at the level of the longer of
    the shorter step and the taps' spacing, averaged. One tap is the trilinear lookup."""
    chain = mip_chain(tex) if chain is None else chain
    size = np.array([tex.texels.shape[1], tex.texels.shape[0]], np.float64)
    gx, gy = np.asarray(grad_x, np.float64), np.asarray(grad_y, np.float64)
    lx2, ly2 = ((gx * size) ** 2).sum(-1), ((gy * size) ** 2).sum(-1)
    x_major = lx2 >= ly2
    major2, minor2 = np.where(x_major, lx2, ly2), np.where(x_major, ly2, lx2)
    ratio = np.sqrt(major2 / np.maximum(minor2, 1e-30))
    taps = np.clip(np.ceil(ratio - 1e-3), 1, max_taps)
    step = np.where(x_major[:, None], gx, gy) / taps[:, None]
    lod = texture_lod(np.maximum(minor2, major2 / taps**2), len(chain))
    out = np.zeros((len(uv), 3))
    for k in range(int(taps.max())):
        on = k < taps
        at = (k + 0.5 - 0.5 * taps[on])[:, None]
        out[on] += sample_trilinear(tex, uv[on] + step[on] * at, lod[on], chain) / taps[on, None]
    return out
