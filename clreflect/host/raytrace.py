"""Ray queries on the device outside a frame: the BVH build (bvh.cl) and the traversal
(trace.cl) over any world-space triangles, for the tests and the bench.

The pipeline runs the same two stages inside a frame over the frame's triangles; this class
owns its own buffers, named as the contract declares them.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from ..settings import RenderSettings
from . import contract
from .device import Device
from .program import build_stage
from .stages import BvhStage, TraceStage


class RayTracer:
    """Builds a BVH over triangles once and answers nearest-hit queries against it.

    Parameters
    ----------
    device : a `Device` (None: the default one).
    settings : RenderSettings for the knobs (wg_bvh, radix_bits, radix_run, bvh_leaf,
        wg_trace, trace_stack); None: the defaults.
    """

    def __init__(self, device: Device | None = None, settings: RenderSettings | None = None):
        self.device = device if device is not None else Device()
        s = self.settings = settings if settings is not None else RenderSettings()
        self.bvh = BvhStage(build_stage(self.device, "bvh", s), s.wg_bvh, s.radix_bits, s.radix_run, s.bvh_leaf)
        self.tracer = TraceStage(build_stage(self.device, "trace", s), s.wg_trace)
        self.buffers: dict = {}
        self.num_tris = self.num_keys = 0
        # (kernel name, event) of the last build's launches, in order.
        self.build_events: list = []

    def _put(self, name: str, array: np.ndarray) -> None:
        flags = cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR
        self.buffers[name] = cl.Buffer(self.device.context, flags, hostbuf=np.ascontiguousarray(array))

    def _alloc(self, name: str, itemsize: int, count: int) -> None:
        self.buffers[name] = cl.Buffer(self.device.context, cl.mem_flags.READ_WRITE, max(itemsize * count, 16))

    def build(self, positions, faces, cull_back=None) -> None:
        """Builds the BVH over triangles `faces` ((F, 3) int indices into `positions`, (V, 3)
        world space); `cull_back` ((F,) bool, default none): triangles whose back faces
        (cross(v1 - v0, v2 - v0) . dir > 0) rays pass through."""
        positions = np.asarray(positions, np.float64).reshape(-1, 3)
        faces = np.asarray(faces, np.int64).reshape(-1, 3)
        num_tris = len(faces)
        cull = np.zeros(num_tris, bool) if cull_back is None else np.asarray(cull_back, bool)
        s = self.settings
        self.num_tris = num_tris
        self.num_keys = contract.bvh_num_keys(num_tris, s.bvh_leaf)
        contract.check_bvh(num_tris, s)
        # One "object" per cull mode: tris.w indexes object_flags' rows.
        tris = np.c_[faces, cull.astype(np.int64)].astype(np.int32)
        flags = np.zeros((2, contract.TABLE["object_flags"].num_rows, 4), np.int32)
        ofl_shading, ofl_rows = contract.rows("object_flags", "SHADING", "ROWS")
        flags[0, ofl_shading, 1] = contract.CULL_MODE["none"]
        flags[1, ofl_shading, 1] = contract.CULL_MODE["back"]
        lo, hi = positions.min(0), positions.max(0)
        self._put("tris", tris)
        self._put("pos_world", np.c_[positions, np.ones(len(positions))].astype(np.float32))
        self._put("object_flags", flags.reshape(-1, 4))
        self._put("bvh_bounds", np.array([[*lo, 0.0], [*hi, 0.0]], np.float32))
        for name in ("bvh_keys", "bvh_values", "bvh_keys_swap", "bvh_values_swap"):
            self._alloc(name, 4, num_tris)
        num_counts = (1 << s.radix_bits) * -(-num_tris // (s.wg_bvh * s.radix_run))
        self._alloc("radix_counts", 4, num_counts)
        self._alloc("radix_offsets", 4, num_counts + 1)
        self._alloc("bvh_tri_id", 4, self.num_keys)
        self._alloc("bvh_tri_v", 16, 3 * self.num_keys)
        for name in ("bvh_lo", "bvh_hi"):
            self._alloc(name, 16, 2 * self.num_leaves)
        self.build_events = self.bvh.enqueue(self.device.queue, self.buffers, num_tris, self.num_keys)
        self.device.queue.finish()

    @property
    def num_leaves(self) -> int:
        return self.num_keys // self.settings.bvh_leaf

    def read(self, name: str, dtype, shape) -> np.ndarray:
        """Buffer `name` as an array of `shape`."""
        out = np.empty(shape, dtype)
        cl.enqueue_copy(self.device.queue, out, self.buffers[name])
        self.device.queue.finish()
        return out

    def trace(self, origins, dirs):
        """Nearest hits of rays (origins, unit dirs: (n, 3) world space) with t > 0.

        Returns
        -------
        tri_id : (n,) int32, -1 for a miss.
        bary : (n, 2) float32, the hit's weights of vertices 1 and 2.
        t : (n,) float32 distance along the direction (0 for a miss).
        """
        origins = np.asarray(origins, np.float64).reshape(-1, 3)
        dirs = np.asarray(dirs, np.float64).reshape(-1, 3)
        n = len(origins)
        self._put("ray_origin", np.c_[origins, np.ones(n)].astype(np.float32))
        self._put("ray_dir", np.c_[dirs, np.zeros(n)].astype(np.float32))
        self._alloc("ray_hit", 16, n)
        self._alloc("ray_hit_id", 4, n)
        self.trace_event = self.tracer.enqueue(self.device.queue, self.buffers, n, self.num_leaves)
        hit = self.read("ray_hit", np.float32, (n, 4))
        tri = self.read("ray_hit_id", np.int32, n)
        return tri, hit[:, :2], hit[:, 2]
