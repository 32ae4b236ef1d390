"""Generates the default scene's textures (128x128 sRGB PNGs) next to this file.

Run once with ``python -m clreflect.scenes.make_textures``; the PNGs are committed
as package data. A fixed seed keeps the output byte-for-byte reproducible.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

SIZE = 128
HERE = Path(__file__).resolve().parent


def _grain(rng: np.random.Generator, amplitude: float) -> np.ndarray:
    """(SIZE, SIZE, 1) float64 noise, quantised so the PNGs stay small."""
    return np.round(rng.normal(0.0, 1.0, (SIZE, SIZE, 1)) * 2) / 2 * amplitude


def brick(rng: np.random.Generator) -> np.ndarray:
    """Running-bond bricks 16x8 texels with 1-texel mortar: 8 across, 16 high.

    The walls are twice as wide as high, so bricks end up 4:1 on screen.
    """
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    row = y // 8
    shifted = (x + 8 * (row % 2)) % SIZE
    col = shifted // 16
    tone = rng.uniform(0.8, 1.1, (SIZE // 8, SIZE // 16 + 1))[row, col][..., None]
    img = np.array([0.62, 0.27, 0.18]) * tone + _grain(rng, 0.015)
    mortar = (y % 8 == 7) | (shifted % 16 == 15)
    img[mortar] = np.array([0.72, 0.70, 0.66]) + _grain(rng, 0.01)[mortar]
    return img


def checker(rng: np.random.Generator) -> np.ndarray:
    """An 8x8 checkerboard of 16-texel squares, warm light and dark."""
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    dark = ((x // 16 + y // 16) % 2 == 1)[..., None]
    img = np.where(dark, [0.20, 0.18, 0.17], [0.85, 0.82, 0.76])
    return img + _grain(rng, 0.012)


def tiles(rng: np.random.Generator) -> np.ndarray:
    """4x4 pale ceiling tiles of 32 texels separated by 2-texel grout."""
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    img = np.full((SIZE, SIZE, 3), [0.80, 0.81, 0.83]) + _grain(rng, 0.01)
    grout = (x % 32 < 2) | (y % 32 < 2)
    img[grout] = [0.45, 0.45, 0.47]
    return img


def crate(rng: np.random.Generator) -> np.ndarray:
    """Wooden planks in a frame with a diagonal brace, as on a shipping crate."""
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    plank = (y // 21) % 3
    base = np.array([[0.66, 0.46, 0.26], [0.60, 0.41, 0.22], [0.70, 0.50, 0.29]])[plank]
    streak = 0.04 * np.sin(x[..., None] * 0.35 + plank[..., None] * 2.0)
    img = base + streak + _grain(rng, 0.012)
    frame = (x < 12) | (x >= SIZE - 12) | (y < 12) | (y >= SIZE - 12) | (np.abs(x - y) < 8)
    img[frame] = np.array([0.48, 0.32, 0.16]) + _grain(rng, 0.01)[frame]
    img[(y % 21 == 0) & ~frame] *= 0.6
    return img


def panel(rng: np.random.Generator) -> np.ndarray:
    """An emissive ceiling light: 2x2 warm-white diffusers in a dark frame."""
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    img = np.full((SIZE, SIZE, 3), 0.06)
    cell_x, cell_y = x % 64, y % 64
    lit = (cell_x >= 6) & (cell_x < 58) & (cell_y >= 6) & (cell_y < 58)
    # Brightest in each diffuser's middle, falling off towards its edges.
    falloff = 1.0 - 0.25 * (np.abs(cell_x - 31.5) / 26) ** 2 - 0.25 * (np.abs(cell_y - 31.5) / 26) ** 2
    img[lit] = np.array([1.0, 0.95, 0.85]) * falloff[lit][:, None]
    return img


TEXTURES = {"brick.png": brick, "checker.png": checker, "tiles.png": tiles, "crate.png": crate, "panel.png": panel}


def main() -> None:
    rng = np.random.default_rng(20240601)
    for name, make in TEXTURES.items():
        pixels = np.clip(make(rng), 0.0, 1.0)
        Image.fromarray(np.round(pixels * 255).astype(np.uint8), "RGB").save(HERE / name, optimize=True)
        print(f"{name}: {(HERE / name).stat().st_size} bytes")


if __name__ == "__main__":
    main()
