"""A pytest plugin that counts, per test file, what makes the suite slow on a cold compiler
cache: the programs built (each distinct device, file and options is a compile; a repeat is a
load from PoCL's cache or an in-memory hit) and the first launches of each (program, kernel,
local size) through host/stages.py (PoCL compiles a kernel's work-group function there).
Counts, not times, so that runs on a loaded machine compare.

    POCL_CACHE_DIR=$(mktemp -d) PYOPENCL_NO_CACHE=1 python -m pytest -p tests.build_counts tests/kernels

prints one line per file that built or launched anything, in run order (a file after another
that built the same options counts no new build: what it shares). Builds in subprocesses
(the CLI's tests, test_oclgrind) are not seen.
"""

from __future__ import annotations

import collections
from pathlib import Path

import pytest

_state = {"file": "(collection)"}
_built, _launched = set(), set()
_program_keys = {}
_counts = collections.defaultdict(collections.Counter)


def pytest_configure(config):
    from clreflect.host import program, stages

    checked_build, launcher_init, launcher_call = (
        program._checked_build,
        stages.Launcher.__init__,
        stages.Launcher.__call__,
    )

    def counted_build(built_program, device, options, what):
        built = checked_build(built_program, device, options, what)
        key = (device.device.name, Path(what).name, tuple(o for o in options if not o.startswith("/")))
        _program_keys[id(built)] = key
        counts = _counts[_state["file"]]
        counts["builds"] += 1
        if key not in _built:
            _built.add(key)
            counts["new builds"] += 1
        return built

    def counted_init(self, built_program, kernel_name):
        launcher_init(self, built_program, kernel_name)
        self.counted_program = _program_keys.get(id(built_program), id(built_program))

    def counted_call(self, queue, global_size, local_size, bindings, wait_for=()):
        key = (self.counted_program, self.name, tuple(local_size))
        if key not in _launched:
            _launched.add(key)
            _counts[_state["file"]]["new launches"] += 1
        return launcher_call(self, queue, global_size, local_size, bindings, wait_for)

    program._checked_build = counted_build
    stages.Launcher.__init__, stages.Launcher.__call__ = counted_init, counted_call


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _state["file"] = item.nodeid.split("::")[0]
    yield


def pytest_terminal_summary(terminalreporter):
    columns = ("new builds", "builds", "new launches")
    terminalreporter.section("program builds and first launches per file")
    terminalreporter.write_line(" | ".join(columns) + " | file")
    for name, counts in _counts.items():
        terminalreporter.write_line(" | ".join(f"{counts[c]:{len(c)}d}" for c in columns) + f" | {name}")
    total = sum((c for c in _counts.values()), collections.Counter())
    terminalreporter.write_line(" | ".join(f"{total[c]:{len(c)}d}" for c in columns) + " | all")
