"""The Dask worker plugin of `clreflect.distributed` (its own module: it subclasses
distributed's WorkerPlugin, and clreflect imports Dask only when a run uses it)."""

from __future__ import annotations

import os
import socket

from distributed import WorkerPlugin

from .distributed import available_cores, pocl_threads_chosen, pocl_threads_env


class PoclThreads(WorkerPlugin):
    """A Dask worker plugin that gives PoCL a worker's share of its machine's cores, before
    the worker creates an OpenCL context (PoCL reads the variable once, at start-up).

    `threads_by_host` maps a host name to its workers' threads; a worker on another host takes
    that host's cores divided by `workers_per_host`. A variable already set (by the
    `dask worker` command's environment, or a LocalCluster) is left as it is, but not the
    default that clreflect sets in a process of its own (`AUTO_THREADS_ENV`), which a worker
    started from such a process inherits.
    """

    name = "clreflect-pocl-threads"

    def __init__(self, threads_by_host: dict, workers_per_host: int = 1):
        self.threads_by_host = dict(threads_by_host)
        self.workers_per_host = workers_per_host

    def setup(self, worker):
        threads = self.threads_by_host.get(socket.gethostname())
        if threads is None:
            threads = max(1, available_cores() // self.workers_per_host)
        for name, value in pocl_threads_env(threads).items():
            if not pocl_threads_chosen(name):
                os.environ[name] = value
