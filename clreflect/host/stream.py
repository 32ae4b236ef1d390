"""The streaming form of the pipeline (`RenderSettings(pipeline="stream")`): the only code that
knows its launch order.

The stages are single-work-item kernels joined by channels (kernels/stream.cl), built as one
program. A frame is one launch over the cube faces of every reflector, then one over the main
view, which reads their cube maps; each launch runs every kernel at once (host/stages.py,
`StreamStages`). The scene's tables and the frame's buffers are the NDRange pipeline's
(host/pipeline.py); the bin keeps each tile's list in a fixed slice of `tile_tris`, and the
host reads the launch's counts (`stream_counts`) after it, growing the records or the slices
and running the launch again when either overflowed: never a silent drop.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from ..scene.model import Scene
from ..settings import RenderSettings
from . import contract
from .device import Device, DeviceError
from .pipeline import STAT_NAMES, FrameResult, Pipeline
from .profile import StageTimes
from .program import build_stream
from .stages import StreamStages

CHANNELS = "cl_intel_channels"


def check_stream_device(device: Device) -> None:
    """DeviceError, one line naming the device and what it lacks, where the stream kernels
    cannot run: they need Intel's channels (OpenCL 2.0 pipes, the other way to join kernels,
    are not what stream.cl is written with)."""
    d = device.device
    if CHANNELS in d.extensions.split():
        return
    version = d.version
    pipes = "OpenCL 1" not in version and bool(getattr(d, "pipe_max_packet_size", 0))
    lacking = f"{CHANNELS}" + ("" if pipes else " and OpenCL 2.0 pipes")
    note = "; its OpenCL 2.0 pipes are not what the stream kernels use" if pipes else ""
    raise DeviceError(
        f"pipeline 'stream': device '{device.describe()['platform']} | {d.name}' ({version}) lacks {lacking}{note}; "
        "use pipeline 'ndrange', or Intel's FPGA emulator (pip install 'clreflect[intel]' && clreflect setup-icd)"
    )


class StreamPipeline(Pipeline):
    """Renders scenes with the streaming form on one device with channels.

    Parameters
    ----------
    device : a `Device` with cl_intel_channels (Intel's FPGA emulator); None picks the default.
    settings : RenderSettings with pipeline = "stream".
    binaries : not taken: an FPGA's streaming program is compiled offline
        (`clreflect export-kernels --pipeline stream`).
    """

    def __init__(self, device: Device | None = None, settings: RenderSettings | None = None, binaries=None):
        self.device = device if device is not None else Device()
        self.settings = settings if settings is not None else RenderSettings(pipeline="stream")
        if binaries is not None:
            raise DeviceError("pipeline 'stream': prebuilt binaries are not taken; the program builds from source")
        check_stream_device(self.device)
        self.stream = StreamStages(
            build_stream(self.device, self.settings), self.device.context, self.device.device, self.settings
        )
        self.buffers = {}
        self.max_extra = self.settings.initial_extra
        self.pool_capacity = self.settings.initial_pool
        self.times = StageTimes()
        self._scene = None
        self._scene_size = None
        self._cube_faces_of = None
        self.enqueues_per_frame = 0
        self.last_counts = {}

    def _launch(self, views: range, tiles: range, reflect: bool) -> tuple:
        """Runs one launch to its end; (events, counts): counts by STREAM_COUNTS name."""
        p, b = self.packed, self.buffers
        cam = p.views[0]
        num_records = len(p.views) * p.num_tris + self.max_extra
        zero = np.zeros(len(contract.STREAM_COUNTS), np.int32)
        cleared = cl.enqueue_copy(self.device.queue, b["stream_counts"], zero)
        self.device.queue.finish()
        events = self.stream.enqueue(
            b,
            num_verts=p.num_verts,
            num_tris=p.num_tris,
            view_first=views.start,
            num_views=len(views),
            tile_first=tiles.start,
            num_tiles=len(tiles),
            max_records=num_records,
            tile_capacity=self.pool_capacity // max(len(tiles), 1),
            num_lights=len(p.lights) // 2,
            env_size=p.env_size,
            out_offset=0 if reflect else cam.width * cam.height,
            reflect=reflect,
        )
        cl.wait_for_events([e for _, e in events])
        counts = np.empty(len(contract.STREAM_COUNTS), np.int32)
        cl.enqueue_copy(self.device.queue, counts, b["stream_counts"], wait_for=[cleared])
        return events, dict(zip(contract.STREAM_COUNT_NAMES, map(int, counts)))

    def _launch_fitting(self, views: range, tiles: range, reflect: bool) -> tuple:
        """One launch, run again with grown capacities until its records and tile lists fit;
        (events, counts, retries)."""
        retries = 0
        while True:
            self._frame_buffers()
            events, counts = self._launch(views, tiles, reflect)
            slots = len(self.packed.views) * self.packed.num_tris
            extra = max(counts["bin_pieces"] - slots, 0)
            pool_used = counts["bin_most"] * max(len(tiles), 1)
            if not self._grow(extra, pool_used):
                return events, counts, retries
            retries += 1

    def render(self, scene: Scene) -> FrameResult:
        """Renders one frame of `scene`: the cube faces' launch (unless reused), then the main view's."""
        traced = [o.name for o in scene.objects if o.is_reflective and o.reflection.method in ("traced", "hybrid")]
        if traced:
            raise DeviceError(
                f"pipeline = 'stream': reflector {traced[0]!r} uses a traced method, which only the "
                "'ndrange' pipeline has (bvh, trace and reflect stages)"
            )
        self._prepare(scene)
        q, b = self.device.queue, self.buffers
        self._frame_buffers()
        cl.enqueue_copy(q, b["stats"], np.zeros(len(contract.STATS), np.int32))
        reused = self._reuses_cube_faces()
        events, retries, self.last_counts = [], 0, {}
        num_views, num_tiles = len(self.packed.views), len(self.plan.tile_info)
        if num_views > 1 and not reused:
            ev, counts, tries = self._launch_fitting(range(1, num_views), range(self._main_tiles, num_tiles), False)
            events += ev
            retries += tries
            self.last_counts["cube_faces"] = counts
        ev, counts, tries = self._launch_fitting(range(0, 1), range(0, self._main_tiles), True)
        events += ev
        retries += tries
        self.last_counts["main_view"] = counts
        self.enqueues_per_frame = len(events)
        if self.settings.reuse_cube_maps and not reused:
            self._cube_faces_of = (self.packed, self.buffers["cube_texels"], self.buffers.get("vis_id"))
        frame, stats = self._read_frame(events)
        pieces = sum(c["bin_pieces"] for c in self.last_counts.values())
        return FrameResult(
            **frame,
            stats={
                **dict(zip(STAT_NAMES, map(int, stats))),
                "retries": retries,
                "pieces": pieces,
                "tile_entries": sum(c["bin_entries"] for c in self.last_counts.values()),
                "cube_maps_reused": reused,
                **self.packed.texture_memory(),
            },
        )
