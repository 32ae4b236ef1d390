"""The pipeline: the only code that knows the stage order.

vertex -> setup -> bin -> raster over every view at once (the main camera and all
cube faces), then shade for the cube faces, shade for the main view, output. With
`settings.reuse_cube_maps`, a frame whose cube faces would show what the buffer already
holds runs the stages over the main view alone.
Buffers come from one declared table, are planned once per scene size and reused
across frames; variable-size outputs overflow into counters that the host checks (after
binning for a scene of a new size, else after the frame), enlarging and running the
stages again (never a silent drop).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyopencl as cl

from ..scene.model import MAX_VIEWPORT, Scene
from ..scene.probes import plan_probes
from ..settings import RenderSettings
from . import contract, layout
from .device import Device, DeviceError
from .fitted import fitted_settings
from .profile import StageTimes
from .program import build_stage, load_stage_binary
from .stages import (
    BinStage,
    BvhStage,
    CubeMipStage,
    OutputStage,
    RasterStage,
    ReflectStage,
    SamplesStage,
    SetupStage,
    ShadeStage,
    TraceStage,
    VertexStage,
)

STAT_NAMES = contract.STAT_NAMES


@dataclass
class FrameResult:
    """What one frame leaves on the host."""

    rgb: np.ndarray  # (H, W, 3) float32 linear
    srgb: np.ndarray  # (H, W, 3) uint8
    distance: np.ndarray  # (H, W) float32, eye to surface (world units; far where empty)
    tri_id: np.ndarray  # (H, W) int32, -1 where empty
    stage_times: dict  # stage -> {launches, total_ms, min_ms, max_ms}
    stats: dict = field(default_factory=dict)


class Pipeline:
    """Renders scenes on one device with one set of settings.

    Parameters
    ----------
    device : a `Device`; None picks one (see `Device`).
    settings : RenderSettings; None fits them to the device (host/fitted.py), or with
        `binaries` takes RenderSettings() (the settings a binary was saved with must be given).
    binaries : a folder of prebuilt program binaries (`program.save_binaries`) to load
        instead of compiling the sources; None compiles.
    """

    def __init__(self, device: Device | None = None, settings: RenderSettings | None = None, binaries=None):
        self.device = device if device is not None else Device()
        if settings is None:
            settings = RenderSettings() if binaries is not None else fitted_settings(self.device.profile)
        self.settings = settings
        s, d = self.settings, self.device

        def program(stage):
            if binaries is not None:
                return load_stage_binary(d, stage, s, binaries)
            return build_stage(d, stage, s)

        self.vertex = VertexStage(program("vertex"), s.wg_vertex, s.vertex_lanes)
        self.setup = SetupStage(program("setup"), s.wg_setup)
        self.bin = BinStage(program("bin"), s.wg_bin, s.wg_bound, s.bin_chunk_log2)
        self.raster = RasterStage(program("raster"), s.wg_raster)
        self.shade = ShadeStage(program("shade"), s.wg_shade, s.shade_lanes)
        self.output = OutputStage(program("output"), s.wg_output)
        # The ray-tracing stages build on the first scene that traces (most never do).
        self._program = program
        self._tracing = None
        # The bvh_lo buffer holding the last BVH, None after a new scene's upload (a camera
        # move keeps it): with settings.keep_bvh a frame reuses it.
        self._bvh_of = None
        self.cubemip = CubeMipStage(program("cubemip"), s.wg_mip) if s.cube_filter == "trilinear" else None
        self.samples = (
            SamplesStage(program("samples"), s.wg_raster, s.wg_shade, s.shade_lanes) if s.samples > 1 else None
        )
        self.buffers = {}
        self.max_extra = s.initial_extra
        self.pool_capacity = s.initial_pool
        self.times = StageTimes()
        self._scene = None
        self._scene_size = None
        # (packed scene, cube_texels buffer) of the last frame that rendered its cube faces.
        self._cube_faces_of = None
        # (rec_bbox buffer, setup groups, setup_empty buffer) since which the slots setup leaves
        # alone are empty and the flags of setup_empty hold.
        self._records_emptied_for = None
        self.enqueues_per_frame = 0

    def tracing_stages(self) -> tuple:
        """(bvh, trace, reflect) stage wrappers, built on first use."""
        if self._tracing is None:
            s = self.settings
            self._tracing = (
                BvhStage(self._program("bvh"), s.wg_bvh, s.radix_bits, s.radix_run, s.bvh_leaf),
                TraceStage(self._program("trace"), s.wg_trace),
                ReflectStage(self._program("reflect"), s.wg_reflect, s.shade_lanes),
            )
        return self._tracing

    # -- buffers -------------------------------------------------------------------------

    def _buffer(self, name: str, itemsize: int, count: int) -> cl.Buffer:
        """The buffer `name` of `count` elements of `itemsize` bytes, reallocated only when it
        must grow.

        Raises DeviceError naming the buffer when the device cannot hold it (OpenCL reports
        that only later, as an unnamed failure of some enqueue), or when its kernels' 32-bit
        indices could not reach every element (`contract.INDEX_LIMIT`).
        """
        self._check_count(name, count, itemsize)
        nbytes = max(int(itemsize) * int(count), 16)
        buf = self.buffers.get(name)
        if buf is None or buf.size < nbytes:
            limit = self.device.device.max_mem_alloc_size
            if nbytes > limit:
                raise DeviceError(
                    f"out of device memory: buffer {name!r} needs {nbytes} bytes, "
                    f"{self.device.device.name} allocates at most {limit} bytes at once"
                )
            if name in self.buffers:
                self.buffers.pop(name).release()
            try:
                buf = cl.Buffer(self.device.context, cl.mem_flags.READ_WRITE, nbytes)
            except cl.Error as exc:
                raise DeviceError(f"out of device memory: buffer {name!r} of {nbytes} bytes: {exc}") from None
            self.buffers[name] = buf
        return buf

    @staticmethod
    def _check_count(name: str, count: int, itemsize: int) -> None:
        try:
            contract.check_count(name, count, itemsize)
        except contract.SizeLimitError as exc:
            raise DeviceError(f"out of device memory: {exc}") from None

    def _upload(self, name: str, array: np.ndarray) -> None:
        array = np.ascontiguousarray(array)
        rows = len(array) if array.ndim else 1
        cl.enqueue_copy(self.device.queue, self._buffer(name, array.nbytes // max(rows, 1), rows), array)

    def _prepare(self, scene: Scene) -> bool:
        """Uploads a scene's tables and plans the frame buffers (skipped for the same scene);
        whether the scene's size (triangles, vertices, views) is new to this pipeline, so that
        its capacities are untried."""
        if scene is self._scene:
            return False
        if self._moves_only_the_camera(scene):
            # Only view 0 changes: its rows of the views table are the one upload.
            self.packed, self.plan = layout.with_main_view(self.packed, self.plan, layout.main_view(scene.camera))
            self._upload("views", self.plan.views)
            self._scene = scene
            return False
        try:
            packed = layout.pack_scene(scene)
            plan = layout.plan_frame(packed.views, self.settings)
        except contract.SizeLimitError as exc:
            raise DeviceError(f"out of device memory: {exc}") from None
        for name in contract.WHOLE_SCENE_BUFFERS:
            self._upload(name, getattr(packed, name))
        texels = self._buffer("texels", 16, packed.num_texels + layout.TEXEL_RUN_SPARE)
        # Written in place through a map: the table never exists a second time on the host (a
        # buffer written by offset copies instead reads as uninitialized on Oclgrind 21.10).
        mapped, _ = cl.enqueue_map_buffer(
            self.device.queue,
            texels,
            cl.map_flags.WRITE_INVALIDATE_REGION,
            0,
            (packed.num_texels + layout.TEXEL_RUN_SPARE, 4),
            np.float32,
        )
        layout.write_texels(packed, mapped)
        mapped.base.release()
        if self.settings.texture_filter != "bilinear" and packed.num_texels:
            count = packed.num_texels + layout.TEXEL_RUN_SPARE
            mips = self._buffer("tex_mips", 16, count)
            mapped, _ = cl.enqueue_map_buffer(
                self.device.queue, mips, cl.map_flags.WRITE_INVALIDATE_REGION, 0, (count, 4), np.float32
            )
            layout.write_tex_mips(packed, mapped)
            mapped.base.release()
        else:
            # Read only with texture_filter "trilinear" or "anisotropic": a stand-in.
            self._buffer("tex_mips", 16, 1)
        self._upload("views", plan.views)
        self._upload("view_info", plan.view_info)
        self._setup_groups = layout.setup_groups(packed, layout.setup_group_triangles(self.settings))
        self._upload("setup_groups", self._setup_groups)
        self._upload("tile_info", plan.tile_info)
        self._upload("bin_info", plan.bin_info)
        self.packed, self.plan = packed, plan
        self._bvh_of = None
        if packed.traces:
            contract.check_bvh(packed.num_tris, self.settings)
        # View 0's tiles and bins come first in the plan.
        self._main_tiles = int(np.count_nonzero(plan.tile_info[:, 0] == 0))
        self._main_bins = int(np.count_nonzero(plan.bin_info[:, 0] == 0))
        self._main_setup_groups = int(np.count_nonzero(self._setup_groups[:, 0] == 0))
        self._scene = scene
        size = (packed.num_tris, packed.num_verts, tuple((v.width, v.height) for v in packed.views))
        new_size, self._scene_size = size != self._scene_size, size
        return new_size

    def _moves_only_the_camera(self, scene: Scene) -> bool:
        """Whether `scene` is the last one with another camera of the same size (the same
        objects, lights and environment objects, as dataclasses.replace leaves them) whose
        cube faces stay where they were (a reflector of automatic cube size may change size
        with the camera's distance)."""
        old = self._scene
        if old is None or not (
            scene.objects is old.objects
            and scene.lights is old.lights
            and scene.environment is old.environment
            and tuple(scene.ambient) == tuple(old.ambient)
            and (scene.camera.width, scene.camera.height) == (old.camera.width, old.camera.height)
        ):
            return False
        if all(not o.is_reflective or o.reflection.cube_size for o in scene.objects):
            return True
        return [p.cube_size for p in plan_probes(scene)] == [p.cube_size for p in self.packed.probes]

    def _frame_buffers(self) -> None:
        """The per-frame buffers, as the contract declares them (bytes per element x count),
        every count checked before any is allocated."""
        sizes = layout.frame_sizes(
            self.packed,
            self.plan,
            self.settings,
            max_extra=self.max_extra,
            pool_capacity=self.pool_capacity,
            groups=self._setup_groups,
        )
        try:
            table = contract.frame_buffers(sizes)
        except contract.SizeLimitError as exc:
            raise DeviceError(f"out of device memory: {exc}") from None
        rgb = self.buffers.get("rgb")
        trace_flag = self.buffers.get("trace_flag")
        for name, (itemsize, count) in table.items():
            self._buffer(name, itemsize, count)
        if self.buffers["trace_flag"] is not trace_flag:
            # Shade sets the flags of a hybrid reflector's pixels, reflect_rays clears them.
            cl.enqueue_copy(self.device.queue, self.buffers["trace_flag"], np.zeros(table["trace_flag"][1], np.int32))
        if self.buffers["rgb"] is not rgb:
            # Shade writes W x H pixels; output reads them in groups of 16. The padding of the
            # last group is zeroed once, so it is never read uninitialized.
            cl.enqueue_copy(self.device.queue, self.buffers["rgb"], np.zeros(table["rgb"][1], np.float32))

    def _empty_record_boxes(self) -> None:
        """Empties every record box and zeroes setup's empty-run flags once per rec_bbox and
        setup_empty buffer and setup-group table."""
        emptied = self._records_emptied_for
        if (
            emptied is None
            or emptied[0] is not self.buffers["rec_bbox"]
            or emptied[2] is not self.buffers["setup_empty"]
            or not np.array_equal(emptied[1], self._setup_groups)
        ):
            # Setup never writes the slots of a view's excluded object (layout.setup_groups), and
            # bin reads every slot's box: each slot's box is empty from the start, for as long as
            # this buffer is written by the same setup groups (an animation's frames keep them; a
            # scene that excludes other triangles does not).
            # A whole-buffer copy, not a fill: Oclgrind 21.10 reads filled memory as uninitialized.
            boxes = self.buffers["rec_bbox"]
            empty = np.tile(np.array([MAX_VIEWPORT, MAX_VIEWPORT, -1, -1], np.int32), (boxes.size // 16, 1))
            cl.enqueue_copy(self.device.queue, boxes, empty)
            # A flag of 1 says that its work-item's slots hold empty boxes, which setup then
            # leaves alone (setup.cl): it holds only for this buffer and these groups, and 0
            # (not known) lets each work-item store its boxes once.
            flags = self.buffers["setup_empty"]
            cl.enqueue_copy(self.device.queue, flags, np.zeros(flags.size // 4, np.int32))
            self._records_emptied_for = (self.buffers["rec_bbox"], self._setup_groups, flags)

    # -- one frame -----------------------------------------------------------------------

    def _reuses_cube_faces(self) -> bool:
        """Whether cube_texels already holds this frame's cube faces (reuse_cube_maps)."""
        last = self._cube_faces_of
        return (
            self.settings.reuse_cube_maps
            and bool(self.packed.probes)
            and last is not None
            and last[1] is self.buffers.get("cube_texels")
            and last[2] is self.buffers.get("vis_id")
            and layout.same_cube_faces(last[0], self.packed)
        )

    def _enqueue_geometry(self, num_views: int) -> list:
        """Enqueues the stages up to binning for views 0..num_views-1 (all, or the main view
        alone), chained by events; returns (name, event) pairs."""
        q, b, p, plan = self.device.queue, self.buffers, self.packed, self.plan
        num_bins = len(plan.bin_info) if num_views == len(p.views) else self._main_bins
        zero = np.zeros(max(len(contract.COUNTERS), len(contract.STATS)), np.int32)
        events = [
            ("clear", cl.enqueue_copy(q, b["counters"], zero[: len(contract.COUNTERS)])),
            ("clear", cl.enqueue_copy(q, b["stats"], zero[: len(contract.STATS)])),
        ]
        ev = self.vertex.enqueue(q, b, p.num_verts, num_views, wait_for=[e for _, e in events])
        events.append((self.vertex.name, ev))
        num_groups = len(self._setup_groups) if num_views == len(p.views) else self._main_setup_groups
        ev = self.setup.enqueue(q, b, num_groups, p.num_tris, p.num_verts, num_views, self.max_extra, wait_for=[ev])
        groups = self._setup_groups[:num_groups]
        self._setup_slots = int(np.sum(groups[:, 2] - groups[:, 1]))
        # The (view, triangle) slots setup's work-items cover, padding included: the same on
        # every device whose groups cover as many triangles, whatever its lanes.
        self._setup_lane_slots = num_groups * self.setup.local_size * self.settings.setup_lanes
        events.append((self.setup.name, ev))
        events += [
            (self.bin.name, e)
            for e in self.bin.enqueue(
                q, b, num_bins, p.num_tris, num_views, self.max_extra, self.pool_capacity, wait_for=[ev]
            )
        ]
        self._bins_launched = num_bins
        return events

    def _enqueue_shade(self, after, cube_faces: bool, mips: bool = True) -> list:
        """Enqueues shade of the cube faces (each probe's six in one launch, then its mip chain
        where `mips` and a mip stage exist), or of none, then of the main view, after event
        `after` (None: no wait); returns (name, event) pairs, the main view's last."""
        q, b, p = self.device.queue, self.buffers, self.packed
        cam = p.views[0]
        shade_args = dict(num_verts=p.num_verts, num_lights=len(p.lights) // 2, env_size=p.env_size)
        events, ev = [], after
        view = 1
        first_texel = 0
        for probe in p.probes if cube_faces else ():
            colors = self._face_colors_read(probe)
            # The six faces of one probe share a size: one launch over the view index.
            ev = self.shade.enqueue(
                q,
                b,
                probe.cube_size,
                probe.cube_size,
                view,
                6,
                cam.width * cam.height,
                False,
                colors=colors,
                wait_for=() if ev is None else [ev],
                **shade_args,
            )
            events.append((self.shade.name, ev))
            view += 6
            # Mip chains filter colours: none for faces whose colours nothing reads.
            if mips and self.cubemip is not None and colors:
                for mip in self.cubemip.enqueue(q, b, first_texel, probe.cube_size, wait_for=[ev]):
                    events.append((self.cubemip.name, mip))
                    ev = mip
            first_texel += 6 * probe.cube_size**2
        ev = self.shade.enqueue(
            q, b, cam.width, cam.height, 0, 1, 0, True, wait_for=() if ev is None else [ev], **shade_args
        )
        events.append((self.shade.name, ev))
        return events

    def _enqueue_pixels(self, after, cube_faces: bool) -> list:
        """Enqueues raster, shade (of the cube faces too, or of the main view alone) and output
        after event `after`; returns (name, event) pairs."""
        q, b, p, plan = self.device.queue, self.buffers, self.packed, self.plan
        cam = p.views[0]
        ev = self.raster.enqueue(q, b, len(plan.tile_info) if cube_faces else self._main_tiles, wait_for=[after])
        events = [(self.raster.name, ev)]
        if self.samples is not None:
            ev = self.samples.enqueue_raster(q, b, self._main_tiles, wait_for=[ev])
            events.append((self.samples.name, ev))
        shade_events = self._enqueue_shade(ev, cube_faces)
        events += shade_events
        ev = shade_events[-1][1]
        if self.samples is not None:
            ev = self.samples.enqueue(q, b, cam.width, cam.height, len(p.lights) // 2, p.env_size, wait_for=[ev])
            events.append((self.samples.name, ev))
        if p.traces:
            events += self._enqueue_traced(ev)
            ev = events[-1][1]
        ev = self.output.enqueue(q, b, cam.width * cam.height, wait_for=[ev])
        events.append((self.output.name, ev))
        return events

    def _enqueue_traced(self, after) -> list:
        """Enqueues the traced reflections of the main view after event `after`: the BVH over
        the frame's world-space triangles (kept from the last frame with `keep_bvh` while the
        geometry is the same), the flagged pixels' rays as a dense list, then (waiting for their
        count) per bounce the traversal and the hits' shading over that list, and the
        compositing into rgb; returns (name, event) pairs."""
        q, b, p, s = self.device.queue, self.buffers, self.packed, self.settings
        bvh, tracer, reflect = self.tracing_stages()
        cam = p.views[0]
        num_keys = contract.bvh_num_keys(p.bvh_tris, s.bvh_leaf)
        events = []
        if not (s.keep_bvh and self._bvh_of is not None and self._bvh_of is self.buffers.get("bvh_lo")):
            events += [
                (bvh.name, e) for _, e in bvh.enqueue(q, b, p.bvh_tris, num_keys, p.bvh_skipped, wait_for=[after])
            ]
            after = events[-1][1]
            self._bvh_of = self.buffers["bvh_lo"]
        events += [
            (reflect.name, e)
            for e in reflect.enqueue_rays(
                q, b, cam.width, cam.height, p.ray_offset, self._cube_first_pixel(), p.num_objects, [after]
            )
        ]
        ev = events[-1][1]
        # The traced rays' total, so that the traversal and the hits' shading launch over them alone.
        num_rays = np.zeros(1, np.int32)
        total_at = 4 * reflect.num_runs(cam.width, cam.height)
        cl.enqueue_copy(q, num_rays, b["ray_offsets"], src_offset=total_at, wait_for=[ev])
        num_rays = int(num_rays[0])
        if not num_rays:
            return events
        for bounce in range(1, s.max_bounces + 1):
            ev = tracer.enqueue(q, b, num_rays, num_keys // s.bvh_leaf, wait_for=[ev])
            events.append((tracer.name, ev))
            last = bounce == s.max_bounces
            ev = reflect.enqueue_hits(q, b, num_rays, len(p.lights) // 2, p.env_size, last, p.ray_offset, wait_for=[ev])
            events.append((reflect.name, ev))
        ev = reflect.enqueue_composite(q, b, num_rays, wait_for=[ev])
        events.append((reflect.name, ev))
        return events

    def _face_colors_read(self, probe) -> bool:
        """Whether anything reads the colours of `probe`'s cube faces: not where it is a hybrid
        reflector's and the frame has one sample per pixel (every one of its pixels takes its
        colour from a ray, the march reads the distances, the hints the ids; extra samples
        would take depth's colour from the faces)."""
        return probe.method != "hybrid" or self.settings.samples > 1

    def _cube_first_pixel(self) -> int:
        """Where the cube faces' triangle ids start in vis_id: the faces follow the main view
        in probe order, as their texels do in cube_texels (layout.pack_scene), so that texel t
        of any cube map (a hybrid pixel's hint) shows triangle vis_id[first + t]."""
        return self.plan.pixel_base[1] if self.packed.probes else 0

    def _counters(self, after) -> tuple:
        """(clipped pieces, tile-list entries) the frame needed, read after event `after`:
        counters[0] and the launched bins' total, bin_first[num_bins] (64-bit)."""
        q = self.device.queue
        extra = np.zeros(1, np.int32)
        entries = np.zeros(1, np.int64)
        cl.enqueue_copy(q, extra, self.buffers["counters"], wait_for=[after])
        cl.enqueue_copy(q, entries, self.buffers["bin_first"], src_offset=8 * self._bins_launched, wait_for=[after])
        return int(extra[0]), int(entries[0])

    def _grow(self, extra: int, pool_used: int) -> bool:
        """Enlarges the capacities that `extra` pieces or `pool_used` entries overflowed, with
        headroom so that a slowly changing scene does not retry every frame (never past
        `contract.INDEX_LIMIT`); whether any did. Raises DeviceError naming the buffer when
        the need itself is past the limit."""
        grown = False
        if extra > self.max_extra:
            slots = len(self.packed.views) * self.packed.num_tris
            self._check_count("rec_bbox", slots + extra, 16)
            self.max_extra = contract.grown_capacity(extra, 1.25, 64, contract.INDEX_LIMIT - slots)
            grown = True
        if pool_used > self.pool_capacity:
            self._check_count("tile_tris", pool_used, 4)
            self.pool_capacity = contract.grown_capacity(pool_used, 1.25, 1024)
            grown = True
        return grown

    def render(self, scene: Scene) -> FrameResult:
        """Renders one frame of `scene`; retries with larger buffers if a capacity overflowed.

        The first frame of a scene of a new size waits for binning to check the capacities (one
        host round trip), so that an overflow repeats only the stages up to binning; frames of
        the same scene, or of same-sized ones (an animation), are enqueued whole and checked at
        their end.
        """
        check_early = self._prepare(scene)
        retries = 0
        while True:
            self._frame_buffers()
            self._empty_record_boxes()
            reused = self._reuses_cube_faces()
            events = self._enqueue_geometry(1 if reused else len(self.packed.views))
            if check_early:
                extra, pool_used = self._counters(events[-1][1])
                if self._grow(extra, pool_used):
                    retries += 1
                    continue
                events += self._enqueue_pixels(events[-1][1], not reused)
                break
            events += self._enqueue_pixels(events[-1][1], not reused)
            extra, pool_used = self._counters(events[-1][1])
            if not self._grow(extra, pool_used):
                break
            retries += 1
            check_early = True
        self.enqueues_per_frame = len(events)
        if self.settings.reuse_cube_maps and not reused:
            # Hybrid pixels' hints read the faces' triangle ids in vis_id too.
            self._cube_faces_of = (self.packed, self.buffers["cube_texels"], self.buffers["vis_id"])
        frame, stats = self._read_frame(events)
        return FrameResult(
            **frame,
            stats={
                **dict(zip(STAT_NAMES, map(int, stats))),
                "retries": retries,
                "setup_slots": self._setup_slots,
                "setup_lane_slots": self._setup_lane_slots,
                "clipped_pieces": extra,
                "tile_entries": pool_used,
                "cube_maps_reused": reused,
                **self._traced_share(stats),
                **self.packed.texture_memory(),
            },
        )

    def _read_frame(self, events: list) -> tuple:
        """Reads the main view's images and the frame's stats once the queue is done, and records
        the stage times of `events` ((stage, event) pairs); (FrameResult's image and stage_times
        fields as a dict, the raw stats counters)."""
        q, b = self.device.queue, self.buffers
        cam = self.packed.views[0]
        h, w = cam.height, cam.width
        rgb = np.empty((h, w, 3), np.float32)
        srgb = np.empty((h, w, 3), np.uint8)
        distance = np.empty((h, w), np.float32)
        tri_id = np.empty((h, w), np.int32)
        stats = np.empty(len(STAT_NAMES), np.int32)
        for host, name in ((rgb, "rgb"), (srgb, "srgb"), (distance, "distance"), (tri_id, "vis_id"), (stats, "stats")):
            cl.enqueue_copy(q, host, b[name])
        q.finish()
        self.times.clear()
        for name, event in events:
            self.times.record(name, event)
        frame = {"rgb": rgb, "srgb": srgb, "distance": distance, "tri_id": tri_id, "stage_times": self.times.summary()}
        return frame, stats

    def _traced_share(self, stats: np.ndarray) -> dict:
        """traced_fraction: the share of traced and hybrid reflectors' pixels whose reflected
        ray was traced (present where the scene has such reflectors)."""
        if not self.packed.traces:
            return {}
        candidates = int(stats[STAT_NAMES.index("trace_candidates")])
        return {"traced_fraction": int(stats[STAT_NAMES.index("traced_pixels")]) / max(candidates, 1)}

    def _read(self, name: str, shape, dtype, first_byte: int = 0) -> np.ndarray:
        """A blocking read of `shape` elements of buffer `name` from byte `first_byte`."""
        host = np.empty(shape, dtype)
        cl.enqueue_copy(self.device.queue, host, self.buffers[name], src_offset=first_byte)
        self.device.queue.finish()
        return host

    def read_visibility(self) -> np.ndarray:
        """The last frame's triangle id of every pixel of every view: (num_pixels,) int32,
        each view's pixels from its first pixel (`plan.pixel_base`), -1 where empty."""
        return self._read("vis_id", self.plan.num_pixels, np.int32)

    def read_record_boxes(self, num_records: int) -> np.ndarray:
        """The last frame's first `num_records` record bounding boxes: (num_records, 4) int32
        pixel rectangles (x0, y0, x1, y1), inclusive; empty records have x0 > x1."""
        return self._read("rec_bbox", (num_records, 4), np.int32)

    def read_records(self) -> dict:
        """The last frame's setup records, every slot and the appended pieces: the five rec_*
        arrays (common/layout.h) by name, num_views * num_tris + appended rows each (appended:
        counters[CLR_COUNTER_APPENDED], at most max_extra). Only rec_bbox is defined for an
        empty slot (x0 > x1); the other four hold whatever an earlier frame left there."""
        appended = min(int(self._read("counters", 1, np.int32)[0]), self.max_extra)
        n = len(self.packed.views) * self.packed.num_tris + appended
        return {
            "rec_edge_a": self._read("rec_edge_a", (n, 4), np.int32),
            "rec_edge_b": self._read("rec_edge_b", (n, 4), np.int32),
            "rec_edge_c": self._read("rec_edge_c", (n, 4), np.int64),
            "rec_bbox": self._read("rec_bbox", (n, 4), np.int32),
            "rec_depth": self._read("rec_depth", (n, 4), np.float32),
        }

    def read_cube_map(self, probe_index: int) -> np.ndarray:
        """The rendered cube map of probe `probe_index` as (6, s, s, 4) float32
        [face, row = t * s, col]: rgb linear, w = distance from the capture centre."""
        probes = self.packed.probes
        first = sum(6 * p.cube_size**2 for p in probes[:probe_index])
        size = probes[probe_index].cube_size
        texels = self._read("cube_texels", (6 * size * size, 4), np.float32, first * 16)
        return layout.cube_from_device(texels, size)

    def read_cube_mips(self, probe_index: int) -> list:
        """The mip chain of probe `probe_index`'s cube map (cube_filter "trilinear"): levels 1..
        as (6, s, s, 4) float32 arrays in `read_cube_map`'s layout, s halving per level."""
        if self.cubemip is None:
            raise ValueError('read_cube_mips: the cube maps have mip chains with cube_filter "trilinear" only')
        probes = self.packed.probes
        first = sum(6 * p.cube_size**2 for p in probes[:probe_index])
        size = probes[probe_index].cube_size
        levels = []
        for level in range(1, CubeMipStage.levels(size)):
            s = size >> level
            texels = self._read("cube_mips", (6 * s * s, 4), np.float32, first * 16)
            levels.append(layout.cube_from_device(texels, s))
            first += 6 * s * s
        return levels
