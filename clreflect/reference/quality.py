"""`quality = "auto"`: choose each reflector's method, cube size and tessellation from the scene.

"Model no more than a scene needs" (docs/design.md, "Accuracy"): given an error budget `max_error` (mean
absolute linear-RGB error over the mirror's pixels, as `clreflect.reference.accuracy.mirror_error`
measures it against the ray-traced truth), pick the cheapest set-up that meets it.

Two steps. A model (`choose`, `apply_auto_quality`) predicts each candidate's error and
cost from the scene's geometry alone; it is an upper envelope, safe but often dearer than
needed. `calibrate` — what `quality = "auto"` runs, once per scene — takes the model's
ranking and measures: candidates in increasing predicted cost are rendered and compared
with the truth until one meets the budget, the candidates that also meet it within twice
its predicted cost are timed, and the fastest wins. The model's features:

* ``screen`` — the reflector's size on screen in pixels (its bounding sphere's projected
  diameter). A cube face of ``s`` texels resolves the reflection about as well as the
  screen does when ``s >= screen`` (`probes.auto_cube_size`'s reasoning); the filtering
  error falls as ``screen / s``.
* ``off_proxy`` — the fraction of directions seen from the capture centre B' whose first
  hit is an object that does *not* lie on the box proxy (its bounding box is off every
  proxy wall), estimated by casting 2048 Fibonacci-sphere rays against the environment
  objects' bounding boxes. The box lookup is exact for what lies on the proxy and wrong
  for the rest; the depth march corrects the rest up to the cube map's resolution.

Predicted error for method m, face size s and a sphere of `segments` segments, for a
reflector of reflectivity k (the error scales with the reflected share):
``e = k (FLOOR[m] + OFF[m] off_proxy + RES[m] screen / s + TESS (24 / segments)^2.64)``
(`predict_error`). The constants are an *upper envelope* fitted (linear program: the
least over-prediction with no under-prediction) to `clreflect bench sweep` on the three
mirror scenes and `standard` at 160 x 120 and 320 x 240, so the budget is met on those
scenes at the price of some cost; the facet term is the sweep's own (error of 24-, 48-
and 96-segment spheres against a 96-segment truth). Tessellation candidates are even
segment counts from the coarsest whose polygonal silhouette stays within half a pixel,
r (1 - cos(pi / segments)) <= 0.5 px, up to the scene's own mesh; only smooth sphere
reflectors are re-tessellated. Cost (`predict_cost`, relative): shaded pixels of the
main view plus 6 s^2 cube texels, plus the depth march's extra cube taps on the mirror's
pixels, plus triangles x views.

`apply_auto_quality(scene, max_error)` returns the rewritten Scene (dataclasses.replace);
render that. If no candidate meets the budget, the most accurate one is used and
`AutoChoice.meets_budget` is False.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..scene import primitives
from ..scene.model import Scene, SceneError, check_float
from ..scene.probes import plan_probes

METHODS = ("classic", "paper", "sphere", "box", "depth", "hybrid", "traced")
CUBE_SIZES = (64, 128, 256, 512)
# Calibration of the error model (upper envelope of the sweep; see the module docstring).
# traced and hybrid are not fitted to a sweep: traced's floor is the textures' filtering (its
# measured MAE on the mirror scenes is below 1e-5; 5e-4 leaves room for magnified textures),
# hybrid takes traced's envelope: every one of its pixels is lit from a traced hit, the
# march's hint (verified against the ray and the other objects' boxes) or a traversal, so its
# images are traced's (MAE 5e-6 on the ball, 4e-7 on the cube, 5e-7 on the flat mirror at
# cube 256, as traced's); the cube map decides only how many rays the hint answers.
FLOOR = {
    "classic": 0.214,
    "paper": 0.152,
    "sphere": 0.185,
    "box": 0.0465,
    "depth": 0.0019,
    "hybrid": 0.0005,
    "traced": 0.0005,
}
OFF = {"classic": 0.924, "paper": 0.0, "sphere": 0.0, "box": 0.0, "depth": 0.0, "hybrid": 0.0, "traced": 0.0}
RES = {"classic": 0.0, "paper": 0.0028, "sphere": 0.0, "box": 0.022, "depth": 0.030, "hybrid": 0.0, "traced": 0.0}
TESS, TESS_EXPONENT, TESS_REF = 0.05, 2.64, 24
SEGMENT_STEPS = (12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384)
# Relative extra cost per mirror pixel of a lookup (the depth march's taps, in pixel units).
# traced: two bounces of traversal and hit shading per mirror pixel; hybrid: the march plus
# the tracer's per-pixel passes (ray generation with the hint's tests, hit shading,
# compositing): 0.42 x traced's frame on the ball, side by side.
LOOKUP_COST = {"classic": 0.0, "paper": 0.0, "sphere": 0.0, "box": 0.0, "depth": 1.5, "hybrid": 2.5, "traced": 6.0}
# The BVH build per triangle, for the methods that trace (heavy: ~0.8 shaded pixels' time).
BVH_COST = 1.0
TRACING_METHODS = ("hybrid", "traced")
TRIANGLE_COST = 0.05  # per triangle and view, in shaded-pixel units
MIN_SEGMENTS = 12
SILHOUETTE_PX = 0.5
_RAYS = 2048


@dataclass(frozen=True)
class AutoChoice:
    """What `choose` picked for one reflector, and why.

    Attributes
    ----------
    object_index : index into scene.objects.
    method, cube_size : the chosen lookup and face size.
    segments : sphere segments (rings = segments / 2), or None when not re-tessellated.
    screen : the reflector's on-screen diameter in pixels.
    off_proxy : fraction of directions from B' that hit off-proxy geometry.
    predicted_error, predicted_cost : the model's numbers for the choice.
    meets_budget : whether the error (measured if calibrated, else predicted) <= max_error.
    measured_error, measured_ms : `calibrate`'s mirror MAE against the truth and median
        device time per frame; None for the model alone.
    samples, texture_filter, cube_filter : the scene-wide image settings `calibrate` chose
        (`image_candidates`; the same in every reflector's choice), None where it kept the
        scene's; measured_edge_error : the edge-pixel MAE it measured with them.
    """

    object_index: int
    method: str
    cube_size: int
    segments: int | None
    screen: float
    off_proxy: float
    predicted_error: float
    predicted_cost: float
    meets_budget: bool
    measured_error: float | None = None
    measured_ms: float | None = None
    samples: int | None = None
    texture_filter: str | None = None
    cube_filter: str | None = None
    measured_edge_error: float | None = None


def screen_size(scene: Scene, center, radius: float) -> float:
    """Projected diameter in pixels of a sphere of `radius` at `center` (world space)."""
    cam = scene.camera
    dist = max(float(np.linalg.norm(np.subtract(cam.position, center))), radius * 1.001)
    return 2.0 * radius / (dist * math.tan(math.radians(cam.fov_y) / 2.0)) * cam.height / 2.0


def _fibonacci_dirs(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def _flat_on_wall(lo, hi, box_min, box_max, tol: float) -> bool:
    """Whether the AABB [lo, hi] is flat along an axis and lies on that axis's proxy wall."""
    flat = (hi - lo) <= tol
    on_wall = (np.abs(lo - box_min) <= tol) | (np.abs(hi - box_max) <= tol)
    return bool(np.any(flat & on_wall))


def off_proxy_fraction(scene: Scene, object_index: int, center, box_min, box_max) -> float:
    """Fraction of the directions the reflector can show whose first hit from `center` is off the proxy.

    Rays from B' are traced against the scene itself (`truth.trace`, the reflector left
    out); a direction counts only if it lies in front of some face of the reflector (a
    flat mirror shows one hemisphere). Objects that are flat and lie on a proxy wall are
    on the proxy; everything else is off it.
    """
    from .truth import trace

    box_min, box_max = np.asarray(box_min, float), np.asarray(box_max, float)
    tol = 0.01 * float(np.max(box_max - box_min))
    dirs = _fibonacci_dirs(_RAYS)
    normals = scene.objects[object_index].world_normals()
    normals = normals[:: max(1, len(normals) // 256)]
    dirs = dirs[(dirs @ normals.T).max(1) > 0.0]
    hits = trace(scene, np.broadcast_to(np.asarray(center, float), dirs.shape), dirs, exclude_object=object_index)
    on_proxy = np.array(
        [
            _flat_on_wall(*(lambda p: (p.min(0), p.max(0)))(o.world_positions()), box_min, box_max, tol)
            for o in scene.objects
        ]
        + [True]
    )
    # A ray that escapes the scene (object_id -1, indexing the last entry) needs no proxy either.
    return float(np.mean(~on_proxy[hits.object_id])) if len(dirs) else 0.0


def predict_error(
    method: str, cube_size: int, screen: float, off_proxy: float, k: float = 1.0, segments: int | None = None
) -> float:
    """The model's mirror MAE (see the module docstring); segments None: not a tessellated sphere."""
    tess = 0.0 if segments is None else TESS * (TESS_REF / segments) ** TESS_EXPONENT
    return k * (FLOOR[method] + OFF[method] * off_proxy + RES[method] * screen / cube_size + tess)


def predict_cost(scene: Scene, method: str, cube_size: int, screen: float, num_tris: int) -> float:
    """Relative frame cost: shaded pixels + cube texels (none for traced) + march taps or traced
    rays + triangle work (+ the BVH build for the methods that trace)."""
    cam = scene.camera
    mirror_px = math.pi / 4.0 * min(screen, max(cam.width, cam.height)) ** 2
    cube = 0 if method == "traced" else 6 * cube_size**2
    bvh = BVH_COST * num_tris if method in TRACING_METHODS else 0.0
    return cam.width * cam.height + cube + LOOKUP_COST[method] * mirror_px + TRIANGLE_COST * num_tris * 7 + bvh


def sphere_radius(mesh) -> float | None:
    """The radius if `mesh` is a smooth sphere about its model origin, else None.

    All vertices equidistant is not enough (a cube's or a square's corners are): the
    normals must also point radially.
    """
    r = np.linalg.norm(mesh.positions, axis=1)
    if not r.size or float(r.min()) <= 0.0 or float(np.ptp(r)) > 1e-4 * float(r.mean()):
        return None
    radial = np.einsum("ij,ij->i", mesh.positions / r[:, None], mesh.normals)
    return float(r.mean()) if float(radial.min()) > 0.999 else None


def sphere_segments(screen: float, current: int, silhouette_px: float | None = SILHOUETTE_PX) -> tuple:
    """Candidate segment counts: from the coarsest whose silhouette is within `silhouette_px`
    of a sphere `screen` pixels across (None: from MIN_SEGMENTS), up to `current` (which is
    always a candidate)."""
    needed = MIN_SEGMENTS
    if silhouette_px is not None:
        r = max(screen / 2.0, 1.0)
        needed = math.pi / math.acos(max(1.0 - silhouette_px / r, -1.0))
    return tuple(n for n in SEGMENT_STEPS if needed <= n < current) + (current,)


def choose(scene: Scene, max_error: float) -> list:
    """The AutoChoice of every reflective object of `scene` for the budget `max_error`."""
    max_error = check_float(max_error, "max_error", lo=0.0, lo_open=True)
    choices = []
    for features, candidates in ranked_candidates(scene):
        fitting = [c for c in candidates if c[1] <= max_error]
        cost, err, method, size, seg = min(fitting) if fitting else min(candidates, key=lambda c: (c[1], c[0]))
        choices.append(AutoChoice(*features[:1], method, size, seg, *features[1:], err, cost, bool(fitting)))
    return choices


def ranked_candidates(scene: Scene, silhouette_px: float | None = SILHOUETTE_PX) -> list:
    """Per reflective object: ((object_index, screen, off_proxy), candidates), the candidates
    (predicted cost, predicted error, method, cube size, segments) in increasing cost;
    `silhouette_px` bounds the coarsest tessellation (`sphere_segments`)."""
    out = []
    # Where the capture centre and proxies would be: traced reflectors plan no probe of their own.
    for probe in plan_probes(_with_cube_maps(scene)):
        obj = scene.objects[probe.object_index]
        pts = obj.world_positions()
        radius = 0.5 * float(np.linalg.norm(pts.max(0) - pts.min(0)))
        screen = screen_size(scene, probe.center, radius)
        off = off_proxy_fraction(scene, probe.object_index, probe.center, probe.box_min, probe.box_max)
        k = obj.material.reflectivity
        levels = (
            sphere_segments(screen, _mesh_segments(obj.mesh), silhouette_px) if sphere_radius(obj.mesh) else (None,)
        )
        candidates = []
        for seg in levels:
            tris = scene.num_tris if seg is None else scene.num_tris - obj.mesh.num_tris + seg * seg - 2 * seg
            for m in METHODS:
                # traced uses no cube map: one candidate, whatever the size.
                for size in CUBE_SIZES[:1] if m == "traced" else CUBE_SIZES:
                    candidates.append(
                        (
                            predict_cost(scene, m, size, screen, tris),
                            predict_error(m, size, screen, off, k, seg),
                            m,
                            size,
                            seg,
                        )
                    )
        out.append(((probe.object_index, screen, off), sorted(candidates, key=lambda c: (c[0], c[1]))))
    return out


def _with_cube_maps(scene: Scene) -> Scene:
    """`scene` with its traced reflectors marked depth (the same capture centre and proxies)."""
    objects = tuple(
        dataclasses.replace(o, reflection=dataclasses.replace(o.reflection, method="depth"))
        if o.is_reflective and o.reflection.method == "traced"
        else o
        for o in scene.objects
    )
    return dataclasses.replace(scene, objects=objects)


def _mesh_segments(mesh) -> int:
    """The segment count of a `primitives.sphere` mesh of the same triangle count."""
    # sphere(segments, rings) has 2 segments (rings - 1) triangles; with rings = segments / 2
    # that is segments^2 - 2 segments, solved here for segments.
    return max(MIN_SEGMENTS, int(round(1.0 + math.sqrt(1.0 + mesh.num_tris))))


def apply_auto_quality(scene: Scene, max_error: float) -> tuple:
    """`scene` rewritten with the auto choices, and the choices.

    Parameters
    ----------
    scene : the Scene.
    max_error : float > 0, the mirror MAE budget (linear RGB, 0..1).

    Returns
    -------
    (Scene, list of AutoChoice).
    """
    if not isinstance(scene, Scene):
        raise SceneError(f"apply_auto_quality: expected a Scene, got {type(scene).__name__}")
    choices = choose(scene, max_error)
    return with_choices(scene, choices), choices


def with_choices(scene: Scene, choices) -> Scene:
    """`scene` with each chosen reflector's method, cube size and tessellation, and the chosen
    image settings (samples, filters) where `calibrate` chose them."""
    objects = list(scene.objects)
    for c in choices:
        obj = objects[c.object_index]
        fields = {"reflection": dataclasses.replace(obj.reflection, method=c.method, cube_size=c.cube_size)}
        if c.segments is not None:
            fields["mesh"] = primitives.sphere(sphere_radius(obj.mesh), c.segments, c.segments // 2)
        objects[c.object_index] = dataclasses.replace(obj, **fields)
    image = {}
    for c in choices:
        for key in IMAGE_FIELDS:
            if getattr(c, key) is not None:
                image[key] = getattr(c, key)
    return dataclasses.replace(scene, objects=tuple(objects), **image)


IMAGE_FIELDS = ("samples", "texture_filter", "cube_filter")
"""The scene-wide image settings `calibrate` may choose: `Scene` fields."""

SAMPLE_CHOICES = (1, 4, 8)
TEXTURE_FILTER_CHOICES = ("bilinear", "trilinear", "anisotropic")
CUBE_FILTER_CHOICES = ("bilinear", "trilinear")
# Relative frame cost of each image setting, multiplied (`image_candidates`): measured side by
# side on `standard` at 1024 x 768 (docs/reflections.md, docs/performance.md rows 139-141):
# 4 samples 1.5 x one sample's, 8 samples 2.0 x; trilinear textures 1.56 x, anisotropic 2.0 x;
# trilinear reflections 1.1 x (the mip chains and a second level's taps on the mirror).
SAMPLE_COST = {1: 1.0, 4: 1.5, 8: 2.0}
TEXTURE_FILTER_COST = {"bilinear": 1.0, "trilinear": 1.56, "anisotropic": 2.0}
CUBE_FILTER_COST = {"bilinear": 1.0, "trilinear": 1.1}


def image_candidates(
    samples=SAMPLE_CHOICES, texture_filters=TEXTURE_FILTER_CHOICES, cube_filters=CUBE_FILTER_CHOICES
) -> list:
    """The image settings `calibrate` may choose: (predicted relative cost, samples,
    texture_filter, cube_filter) for every combination, in increasing predicted cost."""
    out = [
        (SAMPLE_COST[n] * TEXTURE_FILTER_COST[t] * CUBE_FILTER_COST[c], n, t, c)
        for n in samples
        for t in texture_filters
        for c in cube_filters
    ]
    return sorted(out)


def image_error_of(image_rgb, truth) -> tuple:
    """(mirror MAE, edge-pixel MAE) of a frame against the box-filtered truth (`accuracy.image_error`;
    0 for a set the truth does not have): the two errors the image settings change."""
    from .accuracy import image_error

    errors = image_error(image_rgb, truth)
    return errors.get("mirror", {}).get("mae", 0.0), errors.get("edges", {}).get("mae", 0.0)


def _image_trial(renderer, truth, scene) -> tuple:
    """One image-settings candidate's (mirror MAE, edge MAE) against the box-filtered `truth`."""
    return image_error_of(renderer.render(scene).rgb, truth)


def _with_image(scene: Scene, settings) -> Scene:
    return dataclasses.replace(scene, **dict(zip(IMAGE_FIELDS, settings, strict=True)))


BOX_SAMPLES = 4
"""Rays per pixel along each axis of the truth of a scene with samples > 1 or trilinear reflections."""


def chooses_image(scene: Scene) -> bool:
    """Whether `calibrate` chooses `scene`'s image settings (samples, texture and cube filter):
    where the scene asks for the box-filtered image (samples > 1 or trilinear reflections,
    `truth_samples`), whose error those settings change."""
    return truth_samples(scene) > 1


def truth_samples(scene: Scene) -> int:
    """The rays per pixel along each axis of the truth `calibrate` grades `scene` against: the
    box filter (`BOX_SAMPLES`) where the scene antialiases (samples > 1) or filters its
    reflections ("trilinear"), else the pixel centres (1)."""
    box = (scene.samples or 1) > 1 or scene.cube_filter == "trilinear"
    return BOX_SAMPLES if box else 1


def _side_by_side_ms(renderer, frames, scenes) -> list:
    """The median summed stage time in ms of each of `scenes` over `frames` frames taken
    round-robin (one warm-up frame each first), so that the machine's load drifting during
    the measurement affects every scene alike; one task on one device."""
    for scene in scenes:
        renderer.render(scene)
    times = [[] for _ in scenes]
    for _ in range(frames):
        for scene, kept in zip(scenes, times, strict=True):
            kept.append(sum(row["total_ms"] for row in renderer.render(scene).stage_times.values()))
    return [float(np.median(kept)) for kept in times]


def _trial(renderer, shared, choices) -> float:
    """One calibration candidate's mirror MAE against the truth; `shared` is (scene so far, truth)."""
    from .accuracy import mirror_error

    current, truth = shared
    return mirror_error(renderer.render(with_choices(current, choices)).rgb, truth)["mae"]


def calibrate(
    scene: Scene,
    max_error: float,
    renderer,
    *,
    truth=None,
    frames: int = 3,
    reach: float = 2.0,
    optimism: float = 4.0,
    show_progress: bool = False,
    engine=None,
    image: list | None = None,
) -> tuple:
    """`quality = "auto"` by measurement: the cheapest set-up whose measured error meets the budget.

    The model ranks every candidate by predicted cost; candidates are then rendered in that
    order and their mirror MAE measured against the ray-traced truth of `scene` itself
    (`clreflect.reference.truth`), until one meets the budget. The candidates that also meet it with a
    predicted cost within `reach` times that one's are timed too (median device time of
    `frames` frames each, the finalists' frames taken round-robin in one task, so that the
    machine's load drifting meanwhile affects them alike), and the fastest measured wins, so a
    misranked cost cannot cost much.
    Reflectors are calibrated one after another, each with the others as already chosen.
    Then, for a scene graded against the box-filtered truth (`chooses_image`), the image
    settings are chosen the same way under the same budget: samples per pixel, texture filter
    and cube filter (`image_candidates`, in increasing predicted cost), each measured against
    that truth with the reflectors as chosen; a candidate meets the budget when both its mirror
    MAE and its edge-pixel MAE (`accuracy.image_error`) are within `max_error` (the first is
    what the reflectors were chosen by, the second what antialiasing changes), the finalists
    within `reach` of the first fit's predicted cost are timed and the fastest wins; where none
    meets it the scene's own settings stay.

    Parameters
    ----------
    scene : the Scene (its own method and cube size are ignored for reflective objects).
    max_error : float > 0, the mirror MAE budget (linear RGB, 0..1).
    renderer : a `clreflect.Renderer` on the device that will render the scene (None with a
        Dask `engine`).
    truth : `clreflect.reference.truth.render_truth(scene, samples=truth_samples(scene))`, if
        already at hand: the pixel centres, or the box-filtered truth for a scene that asks for
        more than one sample per pixel or the trilinear filter (what those converge to), and
        wherever image settings are candidates.
    frames : timed frames per finalist.
    reach : how much dearer (predicted) than the first fit a finalist may be.
    optimism : candidates the model predicts worse than `optimism` times the budget are not
        tried (the model is an upper envelope, so it errs high, not low).
    show_progress : count the trial renders on stderr (tqdm), the reflector in the postfix.
    engine : a `clreflect.distributed.Engine`: its workers measure as many candidates at once
        as it has workers, in the same order, and the same candidates are kept as in one
        process (the measured times differ between runs either way). None: `renderer` alone.
    image : the image-settings candidates (`image_candidates(...)`); None: all of them where
        `chooses_image(scene)`, none elsewhere.

    Returns
    -------
    (Scene, list of AutoChoice with measured_error and measured_ms). A reflector for which
    no candidate meets the budget gets the most accurate one measured, with meets_budget
    False ("MISSED" in `Image.notes`, which the CLI prints).
    """
    from tqdm import tqdm

    from ..distributed import in_process, parallel_width
    from .truth import render_truth

    max_error = check_float(max_error, "max_error", lo=0.0, lo_open=True)
    bar = tqdm(desc='quality = "auto"', unit="render", disable=not show_progress)
    bar.set_postfix_str("ray-traced truth")
    if image is None:
        image = image_candidates() if chooses_image(scene) else []
    truth = truth if truth is not None else render_truth(scene, samples=BOX_SAMPLES if image else truth_samples(scene))
    engine = engine if engine is not None else in_process(renderer)
    width = parallel_width(engine)
    choices = []
    # Measurement judges tessellation too: every segment count is a candidate.
    for (index, screen, off), candidates in ranked_candidates(scene, silhouette_px=None):
        bar.set_postfix_str(scene.objects[index].name)
        # With a budget below what the model thinks any candidate can do, the one it predicts
        # most accurate is still measured, so that there is a best effort to render.
        most_accurate = min(candidates, key=lambda c: c[1])
        tried = [
            AutoChoice(index, method, size, seg, screen, off, err, cost, False)
            for candidate in candidates
            for cost, err, method, size, seg in [candidate]
            if err <= optimism * max_error or candidate is most_accurate
        ]
        shared = (scene, truth)
        finalists, best_effort = [], None
        first_cost, start = None, 0
        while start < len(tried) and not (first_cost is not None and tried[start].predicted_cost > reach * first_cost):
            batch = tried[start : start + width]
            results = engine.map(_trial, [choices + [choice] for choice in batch], shared=shared)
            for choice, mae in zip(batch, results, strict=True):
                if first_cost is not None and choice.predicted_cost > reach * first_cost:
                    break
                start += 1
                bar.update()
                if best_effort is None or mae < best_effort[0]:
                    best_effort = (mae, choice)
                if mae <= max_error:
                    first_cost = choice.predicted_cost if first_cost is None else first_cost
                    finalists.append((mae, choice))
        if finalists:
            scenes = [with_choices(scene, choices + [choice]) for _, choice in finalists]
            (times,) = engine.map(_side_by_side_ms, [scenes], shared=frames)
            ms, (mae, choice) = min(zip(times, finalists, strict=True), key=lambda f: f[0])
            choice = dataclasses.replace(choice, meets_budget=True, measured_error=mae, measured_ms=ms)
        else:
            mae, choice = best_effort
            choice = dataclasses.replace(choice, measured_error=mae)
        choices.append(choice)
    if image:
        choices = _calibrate_image(scene, choices, image, truth, max_error, engine, frames, reach, bar)
    bar.close()
    return with_choices(scene, choices), choices


def _calibrate_image(scene, choices, candidates, truth, max_error, engine, frames, reach, bar) -> list:
    """`calibrate`'s image settings: the reflector `choices` with the chosen samples and filters
    (and the edge MAE measured with them) set on each; unchanged where no candidate meets the budget."""
    from ..distributed import parallel_width

    bar.set_postfix_str("samples and filters")
    current = with_choices(scene, choices)
    width = parallel_width(engine)
    finalists, first_cost, start = [], None, 0
    while start < len(candidates) and not (first_cost is not None and candidates[start][0] > reach * first_cost):
        batch = candidates[start : start + width]
        results = engine.map(_image_trial, [_with_image(current, c[1:]) for c in batch], shared=truth)
        for (cost, *settings), (mirror, edges) in zip(batch, results, strict=True):
            if first_cost is not None and cost > reach * first_cost:
                break
            start += 1
            bar.update()
            if mirror <= max_error and edges <= max_error:
                first_cost = cost if first_cost is None else first_cost
                finalists.append((mirror, edges, settings))
    if not finalists:
        return choices
    (times,) = engine.map(_side_by_side_ms, [[_with_image(current, f[2]) for f in finalists]], shared=frames)
    ms, (mirror, edges, settings) = min(zip(times, finalists, strict=True), key=lambda f: f[0])
    chosen = dict(zip(IMAGE_FIELDS, settings, strict=True))
    # The mirrors' error and the frame time are now those with the chosen settings.
    return [
        dataclasses.replace(
            c, meets_budget=True, measured_error=mirror, measured_ms=ms, measured_edge_error=edges, **chosen
        )
        for c in choices
    ]
