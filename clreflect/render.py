"""The public entry points: `render(scene)` and the reusable `Renderer`."""

from __future__ import annotations

import dataclasses
import threading

from .extras import require
from .image import Image
from .scene.model import Scene, SceneError
from .settings import RenderSettings


class Renderer:
    """Keeps a device, built programs and planned buffers across frames.

    Parameters
    ----------
    device : a `clreflect.host.device.Device`, a device name (substring of
        'platform version | device name'), or None (CLREFLECT_DEVICE, else the
        first PoCL CPU device).
    settings : RenderSettings; "tuned": what `clreflect tune` stored for this device
        (`RenderSettings.tuned`); None: the defaults fitted to the device
        (`clreflect.host.fitted`).
    binaries : folder of prebuilt program binaries for this device and settings
        (`clreflect.host.program.save_binaries`), loaded instead of compiling.
    show_progress : count quality = "auto"'s calibration renders on stderr (tqdm).

    A Renderer may be shared by threads: `render` holds a lock for the whole frame (the
    device queue, the planned buffers and the last scene are one state), so calls from
    several threads run one after another, each returning its own frame in arrays it owns.
    For frames in parallel, give each thread its own Renderer.
    """

    def __init__(
        self, device=None, settings: RenderSettings | str | None = None, binaries=None, show_progress: bool = False
    ):
        from .host.device import Device
        from .host.pipeline import Pipeline

        if settings is not None and not isinstance(settings, RenderSettings) and settings != "tuned":
            raise SceneError(f'settings: expected RenderSettings or "tuned", got {settings!r}')
        if device is None or isinstance(device, str):
            device = Device(device)
        elif not isinstance(device, Device):
            raise SceneError(f"device: expected a device name or Device, got {device!r}")
        if isinstance(settings, str):
            settings = RenderSettings.tuned(device)
        if settings is not None and settings.pipeline == "stream":
            from .host.stream import StreamPipeline

            self.pipeline = StreamPipeline(device, settings, binaries)
        else:
            self.pipeline = Pipeline(device, settings, binaries)
        # One pipeline per distinct settings that scenes asked for (Scene.cube_filter, samples,
        # texture_filter): the
        # renderer's own first; `pipeline` is the one that rendered the last frame.
        self._pipelines = {self.pipeline.settings: self.pipeline}
        self._binaries = binaries
        self.show_progress = show_progress
        self._auto = None  # (auto scene, its calibrated fixed scene, the choices)
        # Re-entrant: calibrating quality = "auto" renders trial frames through `render`.
        self._lock = threading.RLock()

    @property
    def device(self):
        return self.pipeline.device

    @property
    def settings(self) -> RenderSettings:
        """The settings the renderer was made with (a scene's own `cube_filter`, `samples` and
        `texture_filter` replace theirs for its frames)."""
        return next(iter(self._pipelines))

    def _pipeline_for(self, scene: Scene):
        """The pipeline for `scene`'s frames: the renderer's settings with what the scene sets."""
        settings = self.settings
        if scene.cube_filter is not None and scene.cube_filter != settings.cube_filter:
            settings = dataclasses.replace(settings, cube_filter=scene.cube_filter)
        if scene.samples is not None and scene.samples != settings.samples:
            settings = dataclasses.replace(settings, samples=scene.samples)
        if scene.texture_filter is not None and scene.texture_filter != settings.texture_filter:
            settings = dataclasses.replace(settings, texture_filter=scene.texture_filter)
        if settings not in self._pipelines:
            # The same form (NDRange or stream) as the renderer's own.
            self._pipelines[settings] = type(self.pipeline)(self.pipeline.device, settings, self._binaries)
        return self._pipelines[settings]

    def render(self, scene: Scene) -> Image:
        """Renders one frame of `scene` (linear float32 H x W x 3, sRGB, per-stage timings).

        A scene with quality = "auto" is calibrated on its first frame (the choice is kept
        for this scene object and reported in `image.stats["auto"]`: one dict per reflector,
        `AutoChoice`'s fields plus its object's name, the method and cube size its own
        `reflection` gave, and the budget; `image.notes()` says it in words).
        """
        if not isinstance(scene, Scene):
            raise SceneError(f"render: expected a Scene, got {type(scene).__name__}")
        with self._lock:
            stats = {}
            if scene.quality == "auto":
                if self._auto is None or self._auto[0] is not scene:
                    require("reference", 'quality = "auto"')
                    from .reference.quality import calibrate

                    fixed = dataclasses.replace(scene, quality="fixed")
                    resolved, choices = calibrate(fixed, scene.max_error, self, show_progress=self.show_progress)
                    # What each reflector's own `reflection` asked for, which the choice replaces.
                    given = [
                        {
                            "object": scene.objects[c.object_index].name,
                            "scene_method": scene.objects[c.object_index].reflection.method,
                            "scene_cube_size": scene.objects[c.object_index].reflection.cube_size,
                            "max_error": scene.max_error,
                        }
                        for c in choices
                    ]
                    self._auto = (scene, resolved, [{**dataclasses.asdict(c), **g} for c, g in zip(choices, given)])
                scene, stats = self._auto[1], {"auto": self._auto[2]}
            self.pipeline = self._pipeline_for(scene)
            frame = self.pipeline.render(scene)
            return Image(
                rgb=frame.rgb,
                srgb=frame.srgb,
                stage_times=frame.stage_times,
                stats={**frame.stats, **stats},
                tri_id=frame.tri_id,
                distance=frame.distance,
            )


def render(scene: Scene, *, settings: RenderSettings | None = None, device=None) -> Image:
    """Renders `scene` once. For many frames keep a `Renderer`, which reuses programs and buffers."""
    return Renderer(device, settings).render(scene)
