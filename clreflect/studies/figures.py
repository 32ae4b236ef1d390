"""The paper's two reflection figures and the README's measured error table.

figure6: a flat mirror, uncorrected (classic, eq. 8-9) beside corrected (paper
eq. 10, box proxy) lookups. figure7: five spheres with reflectivity k = 0, 0.25,
0.5, 0.75, 1 in a lit room. Both are ~800 pixels wide PNGs with labels drawn in
Pillow's default font.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image as PILImage
from PIL import ImageDraw, ImageFont

from ..reference import accuracy
from ..reference.truth import render_truth
from ..scene.model import SceneError
from ..scenes import mirror as mirror_scenes

METHODS = ("classic", "paper", "sphere", "box", "depth")
CUBE_SIZES = (64, 128, 256, 512)

_FIGURE6_PANELS = (
    ("classic", "uncorrected: classic (eq. 8-9)"),
    ("paper", "corrected: paper (eq. 10)"),
    ("box", "corrected: box proxy"),
)
_LABEL_HEIGHT = 22
_GAP = 4
_BACKGROUND = (255, 255, 255)
_INK = (20, 20, 20)


def _font(size: int = 14):
    return ImageFont.load_default(size=size)


def _png_path(path) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise SceneError(f"{path}: a figure is written as .png, got {path.suffix or 'no suffix'!r}")
    if not path.parent.is_dir():
        raise SceneError(f"{path}: folder {str(path.parent)!r} does not exist")
    return path


def _renderer(renderer):
    from ..render import Renderer

    return renderer if renderer is not None else Renderer()


def figure6(path, *, cube_size: int = 256, renderer=None) -> Path:
    """Paper figure 6: a flat mirror with the uncorrected and two corrected lookups.

    Three 264 x 198 renders of `mirror_scenes.flat_mirror` side by side, each
    labelled with its method and its mirror MAE against the ray-traced truth.

    Parameters
    ----------
    path : output .png file.
    cube_size : cube-map face size of all three renders.
    renderer : a `clreflect.Renderer` to reuse; None creates one.

    Returns
    -------
    Path written.
    """
    path = _png_path(path)
    renderer = _renderer(renderer)
    w, h = 264, 198
    truth = render_truth(mirror_scenes.flat_mirror(cube_size, "box", width=w, height=h))
    canvas = PILImage.new("RGB", (3 * w + 2 * _GAP, h + 2 * _LABEL_HEIGHT), _BACKGROUND)
    draw = ImageDraw.Draw(canvas)
    for k, (method, label) in enumerate(_FIGURE6_PANELS):
        image = renderer.render(mirror_scenes.flat_mirror(cube_size, method, width=w, height=h))
        x = k * (w + _GAP)
        canvas.paste(PILImage.fromarray(image.srgb), (x, _LABEL_HEIGHT))
        draw.text((x + 4, 3), label, fill=_INK, font=_font())
        error = accuracy.mirror_error(image.rgb, truth)["mae"]
        draw.text(
            (x + 4, _LABEL_HEIGHT + h + 3), f"mirror MAE {error:.3f} (cube {cube_size})", fill=_INK, font=_font(12)
        )
    canvas.save(path)
    return path


def figure7(path, *, cube_size: int = 128, renderer=None) -> Path:
    """Paper figure 7: reflectivity k = 0, 0.25, 0.5, 0.75, 1 on five spheres in a lit room.

    An 800 x 400 render of `mirror_scenes.reflectivity_spheres` (box-proxy
    lookups) with each sphere's k written under it.

    Parameters
    ----------
    path : output .png file.
    cube_size : cube-map face size of each sphere's cube map.
    renderer : a `clreflect.Renderer` to reuse; None creates one.

    Returns
    -------
    Path written.
    """
    path = _png_path(path)
    renderer = _renderer(renderer)
    scene = mirror_scenes.reflectivity_spheres(cube_size, "box", width=800, height=400)
    image = renderer.render(scene)
    cam = scene.camera
    canvas = PILImage.new("RGB", (cam.width, cam.height + _LABEL_HEIGHT), _BACKGROUND)
    canvas.paste(PILImage.fromarray(image.srgb), (0, 0))
    draw = ImageDraw.Draw(canvas)
    font = _font()
    for obj in scene.objects:
        if not obj.name.startswith("sphere_k"):
            continue
        # The sphere's centre projected to pixels (NDC x -> column) places its label.
        clip = cam.clip_from_world @ np.append(obj.position, 1.0)
        col = (clip[0] / clip[3] + 1.0) / 2.0 * cam.width
        label = f"k = {obj.material.reflectivity:g}"
        width = draw.textlength(label, font=font)
        draw.text((col - width / 2, cam.height + 3), label, fill=_INK, font=font)
    canvas.save(path)
    return path


def error_table_markdown(
    *, renderer=None, methods=METHODS, cube_sizes=CUBE_SIZES, width: int = 160, height: int = 120
) -> str:
    """The measured mirror error of every method and cube size on the three mirror scenes.

    Parameters
    ----------
    renderer : a `clreflect.Renderer` to reuse; None creates one.
    methods : reflection methods (rows).
    cube_sizes : cube-map face sizes (columns).
    width, height : image size of the renders.

    Returns
    -------
    str: a Markdown paragraph saying what is measured and a table with one row
    per scene and method and "MAE / PSNR" cells, one column per cube size.
    """
    renderer = _renderer(renderer)
    lines = [
        f"Mirror error against the ray-traced truth at {width} x {height}: mean absolute "
        "difference (linear RGB) / PSNR (dB, peak 1) over the mirror's pixels, less one pixel "
        "along silhouettes and creases (`clreflect.reference.accuracy`). Each scene has a crate standing "
        "off the box proxy (the room).",
        "",
        "| scene | method | " + " | ".join(f"cube {s}" for s in cube_sizes) + " |",
        "|---|---|" + "---:|" * len(cube_sizes),
    ]
    for name, fn in mirror_scenes.MIRROR_SCENES.items():
        rows = accuracy.error_table(fn, methods, cube_sizes, renderer, width, height)
        for method in methods:
            cells = [
                f"{accuracy.lookup_error(rows, method, s):.4f} / {accuracy.lookup_error(rows, method, s, 'psnr'):.1f}"
                for s in cube_sizes
            ]
            lines.append(f"| {name} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
