"""Where independent renders run: in this process, on an embedded Dask `LocalCluster`, or on
a Dask cluster reached through its scheduler.

Frames of an animation, `bench sweep` points, `bench stability` points, `tune` settings and
`quality = "auto"` calibration candidates are each a *task*: a module-level function
``task(renderer, shared, item)`` run once per item, with `renderer` a `Renderer` of the
worker running it and `shared` one object common to all items (a scene, truth images),
sent to each worker once. `Engine.map` runs the tasks and returns their results in item
order; the results are the same whichever way they ran, because every way runs the same
function on the same inputs.

* ``Engine(workers=1)``: the plain in-process loop, one Renderer, no Dask.
* ``Engine(workers=N)``: an embedded LocalCluster of N worker processes, one thread each,
  and each told to give PoCL its share of the cores (``POCL_MAX_PTHREAD_COUNT``, PoCL
  3.0's name, and ``POCL_CPU_MAX_CU_COUNT``, its name from PoCL 4 on), so that N workers
  do not run N x cores threads.
* ``Engine(workers=None)``: `default_workers` for this machine (1, this process, below
  2 x MIN_DEFAULT_CORES_PER_WORKER cores), unless ``$CLREFLECT_SCHEDULER`` names a cluster.
* ``Engine(scheduler="tcp://host:8786")`` (or ``$CLREFLECT_SCHEDULER``): the workers of a
  running cluster (``dask scheduler``, ``dask worker``; docs/distributed.md).

Each worker process builds its OpenCL device and Renderer once per (device, settings) and
keeps it (`worker_renderer`), so programs compile and buffers are planned once per worker.
A worker lost mid-run costs its tasks a retry on another worker (the scheduler reschedules
them), never a result; a task that itself fails (bad input) fails the run at once.
"""

from __future__ import annotations

import logging
import os
from typing import Callable, Iterable, Iterator

from .extras import require
from .scene.model import SceneError

SCHEDULER_ENV = "CLREFLECT_SCHEDULER"
# PoCL 3.0 reads the first; later PoCL versions renamed it to the second.
POCL_THREAD_VARS = ("POCL_MAX_PTHREAD_COUNT", "POCL_CPU_MAX_CU_COUNT")
MAX_DEFAULT_WORKERS = 8
# The embedded cluster's default keeps at least this many cores per worker: on 2 cores two
# 1-thread workers ran 0.55-0.73x the frames per second of one process (docs/distributed.md),
# Dask's dispatch costing ~9 ms a task there.
MIN_DEFAULT_CORES_PER_WORKER = 4
CONNECT_TIMEOUT_S = 10

_RENDERERS = {}


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be reached, or its workers cannot run the work."""


def worker_renderer(device=None, settings=None):
    """This process's Renderer for (device spec, settings), built on first use and kept."""
    from .render import Renderer

    key = (device, settings)
    if key not in _RENDERERS:
        _RENDERERS[key] = Renderer(device=device, settings=settings)
    return _RENDERERS[key]


def available_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def default_workers(cores: int | None = None) -> int:
    """The embedded cluster's size: a worker per MIN_DEFAULT_CORES_PER_WORKER cores, at most
    MAX_DEFAULT_WORKERS; 1 (this process, no Dask) on a machine of fewer cores."""
    cores = cores or available_cores()
    return max(1, min(cores // MIN_DEFAULT_CORES_PER_WORKER, MAX_DEFAULT_WORKERS))


def pocl_threads_env(threads: int) -> dict:
    """The environment that gives PoCL `threads` threads."""
    return {name: str(threads) for name in POCL_THREAD_VARS}


# Names the value host/device.py gave POCL_THREAD_VARS itself (where the user set none), so
# that processes started from this one (Dask workers) can tell it from a user's choice.
AUTO_THREADS_ENV = "CLREFLECT_POCL_THREADS_AUTO"


def pocl_threads_chosen(name: str) -> bool:
    """Whether PoCL thread variable `name` holds a value someone chose (not clreflect's own
    default, which a process inherits from the one that started it)."""
    value = os.environ.get(name)
    return value is not None and value != os.environ.get(AUTO_THREADS_ENV)


def _run_task(task, shared, item, device, settings):
    return task(worker_renderer(device, settings), shared, item)


def _worker_facts() -> tuple:
    """(host name, cores) of the worker process running this."""
    import socket

    return socket.gethostname(), available_cores()


class Engine:
    """Runs tasks (see the module docstring) in-process or on Dask workers.

    Parameters
    ----------
    workers : 1: in this process; N > 1: an embedded LocalCluster of N workers; None: the
        scheduler of $CLREFLECT_SCHEDULER if set, else `default_workers` for this machine.
    scheduler : a Dask scheduler address (tcp://host:port); excludes `workers`.
    device : OpenCL device spec every worker opens (None: its default device).
    settings : RenderSettings (or "tuned") of every worker's Renderer.
    renderer : for the in-process engine, a Renderer to use instead of building one.
    """

    def __init__(
        self, workers: int | None = None, scheduler: str | None = None, *, device=None, settings=None, renderer=None
    ):
        if workers is not None and scheduler is not None:
            raise SceneError("give a number of workers or a scheduler address, not both")
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise SceneError(f"workers: expected an integer >= 1, got {workers!r}")
        if workers is None and scheduler is None:
            scheduler = os.environ.get(SCHEDULER_ENV) or None
        self.device, self.settings = device, settings
        self._renderer = renderer
        self.client = self.cluster = None
        self.pocl_threads = None
        if scheduler is None and workers is None:
            workers = default_workers()
        if scheduler is None and workers == 1:
            self.workers = 1
            return
        require("dask", "running on Dask workers")
        if scheduler is not None:
            self._connect(scheduler)
        else:
            self._start_local(workers)

    # -- set-up ---------------------------------------------------------------------------

    def _start_local(self, workers: int) -> None:
        from distributed import Client, LocalCluster

        cores = available_cores()
        self.pocl_threads = max(1, cores // workers)
        # The variables go into each worker process's environment before it starts (a
        # restarted worker gets them too); the in-process PoCL of this client is unaffected.
        # Workers log only what is fatal: a task's own error reaches the caller as an
        # exception, and the heartbeats cut short by closing the cluster are not news.
        self.cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port: several clusters may run at once
            env=pocl_threads_env(self.pocl_threads),
            silence_logs=logging.CRITICAL,
        )
        self.client = Client(self.cluster)
        self.workers = workers
        self.address = self.cluster.scheduler_address

    def _connect(self, address: str) -> None:
        from distributed import Client

        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SchedulerError(
                f"scheduler {address}: cannot connect within {CONNECT_TIMEOUT_S} s ({reason})"
            ) from None
        self.address = address
        facts = self.client.run(_worker_facts)
        if not facts:
            self.client.close()
            raise SchedulerError(f"scheduler {address}: no workers connected")
        per_host = {}
        for host, cores in facts.values():
            per_host.setdefault(host, []).append(cores)
        threads = {host: max(1, cores[0] // len(cores)) for host, cores in per_host.items()}
        from .dask_workers import PoclThreads

        self.client.register_plugin(PoclThreads(threads, max(len(c) for c in per_host.values())))
        self.workers = len(facts)

    # -- running --------------------------------------------------------------------------

    @property
    def is_local(self) -> bool:
        """Whether tasks run in this process."""
        return self.client is None

    def renderer(self):
        """The in-process engine's Renderer."""
        if self._renderer is None:
            self._renderer = worker_renderer(self.device, self.settings)
        return self._renderer

    def map_unordered(self, task: Callable, items: Iterable, shared=None) -> Iterator[tuple]:
        """(index, result) of every item as each finishes."""
        items = list(items)
        if self.is_local:
            renderer = self.renderer()
            for i, item in enumerate(items):
                yield i, task(renderer, shared, item)
            return
        from distributed import as_completed

        # A key of its own (hash=False): releasing an earlier map's copy of equal data must
        # not cancel this map's tasks.
        shared_future = self.client.scatter(shared, broadcast=True, hash=False) if shared is not None else None
        futures = self.client.map(
            _run_task,
            [task] * len(items),
            [shared_future] * len(items),
            items,
            [self.device] * len(items),
            [self.settings] * len(items),
            pure=False,
        )
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for future in as_completed(futures):
                yield index[future.key], future.result()
        finally:
            self.client.cancel(futures)

    def map(self, task: Callable, items: Iterable, shared=None) -> list:
        """The results of `task` over `items`, in item order."""
        items = list(items)
        results = [None] * len(items)
        for i, result in self.map_unordered(task, items, shared):
            results[i] = result
        return results

    def describe(self) -> str:
        if self.is_local:
            return "in-process (1 worker)"
        split = f", {self.pocl_threads} PoCL threads each" if self.pocl_threads else ""
        return f"{self.workers} Dask workers at {self.address}{split}"

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def in_process(renderer) -> Engine:
    """The in-process engine around an existing Renderer."""
    return Engine(1, renderer=renderer)


def parallel_width(engine: Engine | None) -> int:
    """How many tasks `engine` runs at once (1 for None or in-process)."""
    return 1 if engine is None else engine.workers
