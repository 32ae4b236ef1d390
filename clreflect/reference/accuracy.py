"""Image accuracy: rendered frames against the exact ray-traced truth.

The error of a frame is measured over the truth's *reflective* pixels (primary
hit on an object with reflectivity > 0), less one pixel (3 x 3 erosion) along
every silhouette and every crease of the mirrors (`mirror_mask`): there the
rasterizer and the ray tracer may put a pixel on different surfaces, which is a
coverage difference, not a reflection error.
With reflectivity 1 a mirror pixel is the reflected colour only, so the error
is the lookup's error alone.

Against a box-filtered truth (``render_truth(scene, samples=N)``, the mean of N x N rays
per pixel) `image_error` grades what a viewer sees: every pixel, the edge pixels (where a
pixel's rays hit different surfaces: silhouettes and creases, which one sample per pixel
stair-steps) and the mirror pixels (where a minified reflection aliases).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Iterable, List

import numpy as np
from scipy import ndimage

from ..scene.model import Scene
from ..scene.probes import Probe
from . import cubemap as cubemap_ref
from . import truth as truth_mod

FALLBACK_STATS = ("sphere_misses", "box_misses", "depth_escapes")
"""The fallback counters of ``Image.stats`` (a lookup that fell back to R̂)."""

CREASE_DEGREES = 30.0
"""Normal change between neighbouring pixels that `mirror_mask` treats as a crease."""


def mirror_mask(truth: truth_mod.TruthImage, erode: int = 1) -> np.ndarray:
    """The truth's reflective pixels away from silhouettes and creases.

    Parameters
    ----------
    truth : the exact render.
    erode : pixels removed (in 3 x 3 steps) along each mirror silhouette and
        along each crease, where the shading normal turns by more than
        `CREASE_DEGREES` between neighbouring pixels (the edges of a mirror
        cube): there a pixel's reflection depends on which face covers it.

    Returns
    -------
    (H, W) bool.
    """
    mask = truth.reflective.copy()
    if erode <= 0:
        return mask
    step = np.ones((3, 3), bool)
    n = np.where(mask[..., None], truth.normals, 0.0)
    # The smallest cosine between a pixel's normal and those of its 8 neighbours
    # (pixels off the mirror, with zero normals, count as silhouette, not crease).
    padded = np.pad(n, ((1, 1), (1, 1), (0, 0)))
    h, w = mask.shape
    cos = np.ones((h, w))
    for dy in range(3):
        for dx in range(3):
            other = padded[dy : dy + h, dx : dx + w]
            on = np.any(other != 0.0, axis=-1)
            cos = np.where(on, np.minimum(cos, np.einsum("ijk,ijk->ij", n, other)), cos)
    crease = mask & (cos < np.cos(np.radians(CREASE_DEGREES)))
    mask = ndimage.binary_erosion(mask, structure=step, iterations=erode)
    if erode > 1:
        crease = ndimage.binary_dilation(crease, structure=step, iterations=erode - 1)
    return mask & ~crease


def _scores(diff: np.ndarray) -> dict:
    """MAE, PSNR (peak 1) and count of per-pixel RGB differences (n, 3)."""
    if len(diff) == 0:
        raise ValueError("no mirror pixels to measure (is a reflector in view?)")
    mse = float(np.mean(diff**2))
    psnr = float("inf") if mse == 0.0 else float(10.0 * np.log10(1.0 / mse))
    return dict(mae=float(np.mean(np.abs(diff))), psnr=psnr, pixels=len(diff))


def mirror_error(image_rgb, truth: truth_mod.TruthImage, erode: int = 1) -> dict:
    """Error of a rendered frame over the truth's mirror pixels.

    Parameters
    ----------
    image_rgb : (H, W, 3) float, linear RGB (``Image.rgb``).
    truth : the exact render of the same scene.
    erode : pixels removed along the mirror silhouettes (`mirror_mask`).

    Returns
    -------
    dict with ``mae`` (mean absolute difference over pixels and channels),
    ``psnr`` (dB, peak value 1, linear RGB) and ``pixels`` (pixels measured).
    """
    mask = mirror_mask(truth, erode)
    diff = np.asarray(image_rgb, np.float64)[mask] - truth.rgb[mask]
    return _scores(diff)


def image_error(image_rgb, truth: truth_mod.TruthImage, erode: int = 1) -> dict:
    """Error of a rendered frame against the truth (box-filtered: ``render_truth(samples=N)``)
    over three pixel sets, what a viewer sees rather than pixel centres alone.

    Parameters
    ----------
    image_rgb : (H, W, 3) float, linear RGB (``Image.rgb``).
    truth : the render of the same scene, with samples > 1 for the edge pixels.
    erode : as in `mirror_error`, for the mirror pixels.

    Returns
    -------
    dict of dicts like `mirror_error`'s: ``all`` (every pixel), ``edges`` (the truth's
    `edges`: pixels whose rays hit different surfaces, where a single sample per pixel
    stair-steps; absent when the truth has none, as with one ray per pixel) and ``mirror``
    (`mirror_mask`; absent when no reflector is in view).
    """
    diff = np.asarray(image_rgb, np.float64) - truth.rgb
    out = dict(all=_scores(diff.reshape(-1, 3)))
    if truth.edges is not None and truth.edges.any():
        out["edges"] = _scores(diff[truth.edges])
    mask = mirror_mask(truth, erode)
    if mask.any():
        out["mirror"] = _scores(diff[mask])
    return out


def orbit_cameras(camera, frames: int, degrees: float) -> list:
    """`frames` cameras orbiting `camera.target` about the world +Y axis, `degrees` apart,
    starting at `camera` (a slow pan around the subject, as a viewer moves)."""
    target = np.asarray(camera.target, np.float64)
    offset = np.asarray(camera.position, np.float64) - target
    out = []
    for k in range(frames):
        a = np.radians(degrees * k)
        c, s = np.cos(a), np.sin(a)
        rotated = np.array([c * offset[0] + s * offset[2], offset[1], -s * offset[0] + c * offset[2]])
        out.append(dataclasses.replace(camera, position=tuple(target + rotated)))
    return out


def orbit_truths(scene: Scene, frames: int = 6, degrees: float = 0.5, samples: int = 4) -> list:
    """The frames of a slow orbit around `scene`'s subject (`orbit_cameras`) with their
    box-filtered truths (`render_truth(samples=samples)`): [(scene, truth), ...]."""
    out = []
    for camera in orbit_cameras(scene.camera, frames, degrees):
        frame_scene = dataclasses.replace(scene, camera=camera)
        out.append((frame_scene, truth_mod.render_truth(frame_scene, samples=samples)))
    return out


def orbit_flicker(renderer, scene: Scene, truths: list | None = None) -> dict:
    """How much a reflection flickers as the camera orbits slowly: the frame-to-frame change of
    the mirror pixels, against the box-filtered truth's own change.

    Each consecutive pair of frames is compared over the pixels that are mirror pixels
    (`mirror_mask`) in both truths.

    Parameters
    ----------
    renderer : the `clreflect.Renderer` that renders the frames.
    scene : the first frame.
    truths : `orbit_truths(scene, ...)`, shared by the renderers compared; None: its defaults.

    Returns
    -------
    dict: ``rendered`` and ``truth`` (mean absolute change of a mirror pixel's linear RGB
    between consecutive frames) and ``excess``: the mean absolute difference of the two
    changes, the flicker that the scene's own motion does not explain (0 for a renderer that
    changes exactly as the truth does).
    """
    if truths is None:
        truths = orbit_truths(scene)
    rendered, truth_change, excess = [], [], []
    last = None
    for frame_scene, truth in truths:
        rgb = np.asarray(renderer.render(frame_scene).rgb, np.float64)
        if last is not None:
            mask = mirror_mask(truth) & mirror_mask(last[1])
            d_img, d_truth = rgb[mask] - last[0][mask], truth.rgb[mask] - last[1].rgb[mask]
            rendered.append(np.mean(np.abs(d_img)))
            truth_change.append(np.mean(np.abs(d_truth)))
            excess.append(np.mean(np.abs(d_img - d_truth)))
        last = (rgb, truth)
    return dict(rendered=float(np.mean(rendered)), truth=float(np.mean(truth_change)), excess=float(np.mean(excess)))


def exact_lookup_directions(scene: Scene, truth: truth_mod.TruthImage, probe: Probe) -> np.ndarray:
    """The ideal lookup vector of every pixel: from the capture centre to the reflected hit.

    The reflected ray of each pixel's primary hit is traced exactly (the reflector
    left out); a cube map captured at ``probe.center`` sees that hit along
    hit - center. Rays that escape the scene use their direction.

    Parameters
    ----------
    scene : the traced scene.
    truth : its exact render.
    probe : the reflector's probe (``Renderer.pipeline.packed.probes``).

    Returns
    -------
    (H, W, 3) float64 world-space lookup vectors, NaN off the reflector.
    """
    h, w = truth.reflective.shape
    out = np.full((h, w, 3), np.nan)
    rows = truth.object_id == probe.object_index
    p, n = truth.points[rows], truth.normals[rows]
    d = p - np.asarray(scene.camera.position, np.float64)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = d - 2.0 * n * np.einsum("ij,ij->i", d, n)[:, None]
    # The rays leave the surface point itself: they cannot hit the reflector,
    # which is excluded, so they need no offset off the surface.
    hits = truth_mod.trace(scene, p, r, exclude_object=probe.object_index)
    out[rows] = np.where(hits.hit[:, None], hits.points - probe.center, r)
    return out


def filtering_error(
    scene: Scene, truth: truth_mod.TruthImage, cube_map, probe: Probe, filter: str = "bilinear", erode: int = 1
) -> dict:
    """Error left with an exact lookup: the floor that no lookup method can beat.

    Samples the renderer's own cube map (`Pipeline.read_cube_map`) along the exact
    lookup vectors (`exact_lookup_directions`) with the reference sampler and
    compares with the truth over the mirror pixels. What remains is the cube
    map's resolution and filtering (and the rasterized faces' coverage at edges).

    Parameters
    ----------
    scene : the scene, with a single reflector.
    truth : its exact render.
    cube_map : (6, s, s, 4) or (6, s, s, 3) float, [face, row = t * s, col].
    probe : the reflector's probe.
    filter : "bilinear" or "nearest", as ``RenderSettings.cube_filter``.
    erode : as in `mirror_error`.

    Returns
    -------
    dict like `mirror_error`.
    """
    mask = mirror_mask(truth, erode) & (truth.object_id == probe.object_index)
    dirs = exact_lookup_directions(scene, truth, probe)[mask]
    ideal = cubemap_ref.sample_cube(np.asarray(cube_map)[..., :3], dirs, filter)
    return _scores(ideal - truth.rgb[mask])


def error_table(
    scene_fn: Callable[..., Scene],
    methods: Iterable[str],
    cube_sizes: Iterable[int],
    renderer,
    width: int = 160,
    height: int = 120,
) -> List[dict]:
    """Mirror error of every method at every cube size on one scene.

    The truth does not depend on the method or the cube size, so it is traced once.

    Parameters
    ----------
    scene_fn : ``scene_fn(cube_size, method, width=, height=) -> Scene``, e.g.
        `clreflect.scenes.mirror.flat_mirror`.
    methods : reflection method names.
    cube_sizes : cube-map face sizes.
    renderer : the `clreflect.Renderer` that renders every set-up.
    width, height : image size.

    Returns
    -------
    list of dict rows: scene, method, cube_size, mae, psnr, pixels and fallbacks
    (the frame's sphere misses + box misses + depth escapes), methods outermost.
    """
    methods, cube_sizes = list(methods), list(cube_sizes)
    truth = truth_mod.render_truth(scene_fn(cube_sizes[0], methods[0], width=width, height=height))
    rows = []
    for method in methods:
        for size in cube_sizes:
            scene = scene_fn(size, method, width=width, height=height)
            image = renderer.render(scene)
            rows.append(
                dict(
                    scene=scene.name,
                    method=method,
                    cube_size=size,
                    **mirror_error(image.rgb, truth),
                    fallbacks=sum(image.stats[k] for k in FALLBACK_STATS),
                )
            )
    return rows


def lookup_error(rows: List[dict], method: str, cube_size: int, key: str = "mae") -> float:
    """`key` of the row of `error_table` for (method, cube_size)."""
    for row in rows:
        if row["method"] == method and row["cube_size"] == cube_size:
            return row[key]
    raise KeyError(f"no row for method {method!r} at cube size {cube_size}")
