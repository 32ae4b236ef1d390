"""NumPy float64 restatement of the textures' trilinear filtering (texture_filter "trilinear",
kernels/common/texture.h), written independently of the host's mip builder: each level's texels
are box means over their areas from a summed-area table, and the lookup is bilinear per level
with the texture's own wrap, blended between the two levels around the pixel's level."""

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
