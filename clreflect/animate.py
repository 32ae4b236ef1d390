"""Animations: `animate(scene)` yields the frames of `scene.animation` as Images, and
`write_animation` renders them into a folder of numbered frames, an .mp4 or a .gif.

Each frame is `clreflect.scene.animation.scene_at(scene, animation, frame)` rendered by a
`Renderer` that lives as long as the run (one per Dask worker when the frames run as
tasks, `clreflect.distributed`), so programs and buffers are built once. A frame that moves
only the camera keeps the scene's objects, lights and environment as the same Python
objects, which the pipeline recognises as a camera-only change: with
`RenderSettings(reuse_cube_maps=True)` it then keeps the cube faces and renders the main
view alone.

Writing is resumable: every frame is written atomically (a temporary file renamed into
place), a re-run renders only the frames that are missing, and a video is assembled only
when every frame exists. The frame folder keeps a small manifest naming the scene and
animation its frames belong to, so frames of another scene are never mixed in.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Iterable, Iterator

from .distributed import Engine
from .extras import require
from .image import OUTPUT_SUFFIXES, Image
from .scene.animation import Animation, scene_at
from .scene.model import Scene, SceneError

VIDEO_SUFFIXES = (".mp4", ".gif")
MANIFEST = "animation.json"


def _animation_of(scene: Scene) -> Animation:
    if not isinstance(scene, Scene):
        raise SceneError(f"animate: expected a Scene, got {type(scene).__name__}")
    if scene.animation is None:
        raise SceneError(f"{scene.name}: the scene has no animation (an [animation] table, or Scene(animation=...))")
    return scene.animation


def frame_numbers(scene: Scene, frames: Iterable[int] | None = None) -> list:
    """The frames to render: all of `scene.animation` for None, else `frames` checked to lie
    in 0 .. frames - 1."""
    animation = _animation_of(scene)
    if frames is None:
        return list(range(animation.frames))
    numbers = []
    for f in frames:
        if isinstance(f, bool) or not isinstance(f, int) or not 0 <= f < animation.frames:
            raise SceneError(f"frames: {f!r} is not a frame of this animation (0 .. {animation.frames - 1})")
        numbers.append(int(f))
    return numbers


def _frame_task(renderer, scene: Scene, frame: int) -> Image:
    # `scene` is the same object for every frame a worker renders (sent to it once), so
    # consecutive camera-only frames share their objects and the pipeline sees that.
    return renderer.render(scene_at(scene, scene.animation, frame))


def resolve_quality(scene: Scene, first_frame: int = 0, engine: Engine | None = None) -> Scene:
    """`scene` with quality = "auto" calibrated once, on `first_frame`, and its choices
    applied to the whole animation (a scene of quality "fixed" is returned as it is)."""
    if scene.quality != "auto":
        return scene
    require("reference", 'quality = "auto"')
    from .reference.quality import calibrate, with_choices

    fixed = dataclasses.replace(scene, quality="fixed")
    _, choices = calibrate(
        scene_at(fixed, fixed.animation, first_frame), scene.max_error, None, engine=engine or Engine(1)
    )
    return with_choices(fixed, choices)


def _run_task(renderer, scene: Scene, frames: tuple) -> list:
    return [_frame_task(renderer, scene, frame) for frame in frames]


# A Dask task renders a run of consecutive frames: dispatching a task cost ~9 ms on a loaded
# 2-core machine, a quarter of a 320 x 240 frame, and a run's camera-only frames share the
# worker's cube faces. Runs stay short enough that every worker gets several.
MAX_FRAMES_PER_TASK = 8
TASKS_PER_WORKER = 4


def frame_runs(numbers: list, workers: int) -> list:
    """`numbers` cut into runs of consecutive items, one task each: single frames in this
    process, else about TASKS_PER_WORKER runs per worker of at most MAX_FRAMES_PER_TASK."""
    if workers <= 1:
        return [(f,) for f in numbers]
    size = max(1, min(MAX_FRAMES_PER_TASK, len(numbers) // (workers * TASKS_PER_WORKER)))
    return [tuple(numbers[i : i + size]) for i in range(0, len(numbers), size)]


def _frames_unordered(scene: Scene, numbers: list, engine: Engine) -> Iterator[tuple]:
    """(frame number, Image) as each run of frames finishes."""
    scene = resolve_quality(scene, numbers[0] if numbers else 0, engine)
    runs = frame_runs(numbers, engine.workers)
    for i, images in engine.map_unordered(_run_task, runs, shared=scene):
        yield from zip(runs[i], images, strict=True)


def animate(
    scene: Scene,
    frames: Iterable[int] | None = None,
    *,
    engine: Engine | None = None,
    renderer=None,
    settings=None,
    device=None,
    workers: int | None = 1,
    scheduler: str | None = None,
) -> Iterator[Image]:
    """Yields the Images of `scene.animation`'s frames, in frame order.

    Parameters
    ----------
    scene : a Scene with an `animation`.
    frames : frame numbers to render (None: all of them).
    engine : a `clreflect.distributed.Engine` to run on; else one is made from `workers`
        (1: this process; N: an embedded Dask LocalCluster; None: $CLREFLECT_SCHEDULER or a
        cluster sized to the machine) or `scheduler` (a Dask scheduler address), with
        `device` and `settings` (RenderSettings; `reuse_cube_maps=True` keeps the cube faces
        of camera-only frames), and closed at the end.
    renderer : in this process, a Renderer to use (its device and settings apply).
    """
    numbers = frame_numbers(scene, frames)
    own = engine is None
    if own:
        engine = Engine(workers, scheduler, device=device, settings=settings, renderer=renderer)
    try:
        pending, next_index = {}, 0
        for frame, image in _frames_unordered(scene, numbers, engine):
            pending[frame] = image
            while next_index < len(numbers) and numbers[next_index] in pending:
                yield pending.pop(numbers[next_index])
                next_index += 1
    finally:
        if own:
            engine.close()


# ---- writing ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Output:
    """Where `write_animation` puts a run: `folder` of frames frame_NNNNN`suffix` (`digits`
    wide), and the `video` (.mp4 / .gif) assembled from them, if any."""

    folder: Path
    suffix: str
    video: Path | None
    digits: int

    def frame_path(self, frame: int) -> Path:
        return self.folder / f"frame_{frame:0{self.digits}d}{self.suffix}"


def plan_output(out, frames: int, frame_format: str = "png") -> Output:
    """The Output for OUT: a folder (created if missing, its parent must exist) of frames in
    `frame_format`, or a .mp4 / .gif whose frames (PNG) go to the folder OUT + '.frames'.

    Raises SceneError for an unknown suffix or format, or a missing parent folder.
    """
    out = Path(out)
    digits = max(5, len(str(frames - 1)))
    suffix = "." + frame_format.lower().lstrip(".")
    if suffix not in OUTPUT_SUFFIXES:
        raise SceneError(
            f"--format: frames are written as {', '.join(s[1:] for s in OUTPUT_SUFFIXES)}, got {frame_format!r}"
        )
    if out.suffix.lower() in VIDEO_SUFFIXES:
        if suffix != ".png":
            raise SceneError(f"{out}: a video is assembled from PNG frames, not {suffix[1:]}")
        folder, video = out.with_name(out.name + ".frames"), out
    elif out.suffix and not out.is_dir():
        raise SceneError(
            f"{out}: output must be a folder (of numbered frames) or end in "
            f"{' or '.join(VIDEO_SUFFIXES)}, got {out.suffix!r}"
        )
    else:
        folder, video = out, None
    parent = (video if video is not None else folder).parent
    if not parent.is_dir():
        raise SceneError(f"{out}: folder {str(parent)!r} does not exist")
    if folder.exists() and not folder.is_dir():
        raise SceneError(f"{folder}: exists and is not a folder")
    if video is not None and video.suffix.lower() == ".mp4":
        require("video", "writing .mp4")
    if suffix == ".exr":
        require("exr", "writing .exr frames")
    return Output(folder, suffix, video, digits)


def _check_manifest(output: Output, fingerprint: dict) -> None:
    """Raises SceneError when the folder holds frames of another run (manifest differs)."""
    path = output.folder / MANIFEST
    if not path.exists():
        if any(output.folder.glob(f"frame_*{output.suffix}")):
            raise SceneError(
                f"{output.folder}: holds frames that no {MANIFEST} describes; remove them or choose another folder"
            )
        return
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SceneError(f"{path}: unreadable ({exc}); remove it or choose another folder") from None
    if old != fingerprint:
        changed = sorted(k for k in set(old) | set(fingerprint) if old.get(k) != fingerprint.get(k))
        raise SceneError(
            f"{output.folder}: holds frames of another scene or animation ({', '.join(changed)} "
            f"differ); remove them or choose another folder"
        )


def _write_atomically(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_TEMPORARY = re.compile(r"^\.frame_\d+\..+")


def missing_frames(output: Output, numbers: list) -> list:
    """The frames of `numbers` not yet in the folder (a finished frame is a complete file:
    frames are renamed into place only once written)."""
    return [f for f in numbers if not output.frame_path(f).exists()]


def write_animation(
    scene: Scene,
    out,
    *,
    engine: Engine | None = None,
    frame_format: str = "png",
    fingerprint: dict | None = None,
    progress: bool = True,
    output: Output | None = None,
) -> dict:
    """Renders the frames of `scene.animation` that `out` lacks, then the video if asked.

    Parameters
    ----------
    scene : a Scene with an animation.
    out : a folder, or a .mp4 / .gif path (see `plan_output`).
    engine : where the frames render (default: in this process).
    frame_format : "png", or another `Image.save` format ("jpg", "exr", "npy"); videos need PNG.
    fingerprint : what identifies this run's frames (scene, size, frames); stored in the
        folder's manifest and compared on a re-run.
    progress : a tqdm progress bar on stderr.

    Returns
    -------
    dict: folder, video (or None), rendered (frames rendered now), skipped (already there).
    """
    from tqdm import tqdm

    animation = _animation_of(scene)
    output = output or plan_output(out, animation.frames, frame_format)
    fingerprint = {
        **(fingerprint or {}),
        "scene": scene.name,
        "frames": animation.frames,
        "width": scene.camera.width,
        "height": scene.camera.height,
        "format": output.suffix[1:],
    }
    if output.folder.is_dir():
        _check_manifest(output, fingerprint)
    numbers = list(range(animation.frames))
    todo = missing_frames(output, numbers) if output.folder.is_dir() else numbers
    engine = engine or Engine(1)
    output.folder.mkdir(exist_ok=True)
    for stale in output.folder.iterdir():
        # Left by a run killed between creating a temporary frame and renaming it.
        if _TEMPORARY.match(stale.name):
            stale.unlink()
    manifest = output.folder / MANIFEST
    if not manifest.exists():
        _write_atomically(manifest, lambda tmp: Path(tmp).write_text(json.dumps(fingerprint, indent=1)))
    if todo:
        with tqdm(
            total=len(todo), desc=scene.name, unit="frame", file=sys.stderr, disable=None if progress else True
        ) as bar:
            for frame, image in _frames_unordered(scene, todo, engine):
                image.save(output.frame_path(frame))
                bar.update()
    if output.video is not None:
        _assemble(output, numbers, animation.fps)
    return {"folder": output.folder, "video": output.video, "rendered": len(todo), "skipped": len(numbers) - len(todo)}


def _assemble(output: Output, numbers: list, fps: float) -> None:
    """The video from every frame (all exist: `write_animation` has just rendered the missing
    ones), written atomically."""
    from PIL import Image as PILImage

    missing = missing_frames(output, numbers)
    if missing:
        raise SceneError(f"{output.folder}: frames {missing[:5]} missing; the video is assembled only from all frames")
    paths = [output.frame_path(f) for f in numbers]
    video = output.video
    if video.suffix.lower() == ".gif":

        def write(tmp):
            first, *rest = (PILImage.open(p).convert("RGB") for p in paths)
            # GIF delays are in whole centiseconds; Pillow rounds the millisecond duration.
            first.save(tmp, format="GIF", save_all=True, append_images=rest, duration=1000.0 / fps, loop=0)
    else:
        import imageio.v2 as imageio
        import numpy as np

        def write(tmp):
            # macro_block_size 2: H.264 in yuv420p needs even sizes; odd ones are padded by one.
            with imageio.get_writer(
                tmp, format="FFMPEG", fps=fps, codec="libx264", quality=8, macro_block_size=2, ffmpeg_log_level="error"
            ) as writer:
                for p in paths:
                    writer.append_data(np.asarray(PILImage.open(p).convert("RGB")))

    _write_atomically(video, write)
