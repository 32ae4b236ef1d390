"""Device: an OpenCL context plus one in-order profiling queue (no globals)."""

from __future__ import annotations

import importlib.metadata
import os
import re

import pyopencl as cl

from ..distributed import AUTO_THREADS_ENV, POCL_THREAD_VARS, available_cores, pocl_threads_chosen
from ..errors import DeviceError
from ..scene.model import SceneError

__all__ = ["Device", "DeviceError", "describe_all", "default_label"]

# PoCL's CPU device runs each launch's work-groups on as many threads as it reads from these
# variables (default: one per core), each taking groups as it finishes the last. With one per
# core, a thread the OS deschedules for another busy process holds up the end of every
# launch; with two per core the OS runs another of ours meanwhile. Beside one busy process a
# frame then slowed x1.39-1.54 instead of x1.54-1.75 on a 2-core EPYC, and no slower alone
# (docs/performance.md row 174). Set before PoCL first runs in the process; a value the user
# (or a Dask worker, distributed.py) chose is kept.
THREADS_PER_CORE = 2
if not any(pocl_threads_chosen(name) for name in POCL_THREAD_VARS):
    os.environ[AUTO_THREADS_ENV] = str(THREADS_PER_CORE * available_cores())
    for _name in POCL_THREAD_VARS:
        os.environ[_name] = os.environ[AUTO_THREADS_ENV]


def _label(device: cl.Device) -> str:
    """'platform version | device name': what a device spec is matched against."""
    return f"{device.platform.name} {device.platform.version} | {device.name}"


def describe_all() -> list:
    """Every OpenCL device on this machine as 'platform version | device name' strings."""
    return [_label(device) for platform in cl.get_platforms() for device in platform.get_devices()]


def default_label() -> str:
    """The label (as in `describe_all`) of the device `Device(None)` opens: CLREFLECT_DEVICE's
    match if that is set, else `_default`'s choice."""
    spec = os.environ.get("CLREFLECT_DEVICE") or None
    return _label(_find(spec) if spec else _default())


def profiles_all() -> list:
    """(label, profile text) for every OpenCL device: what it reports and the knobs fitted to it
    (host/fitted.py), as `clreflect devices` prints them."""
    from .fitted import format_profile

    labels = describe_all()
    rows = []
    for i, label in enumerate(labels):
        # A label shared by several devices names each by its index among them ('#N', see _find).
        try:
            rows.append((label, format_profile(Device(f"{label}#{labels[:i].count(label)}").profile)))
        except (cl.Error, DeviceError) as exc:
            rows.append((label, f"  profile: unavailable ({exc})"))
    return rows


def _find(spec: str) -> cl.Device:
    """The device whose 'platform version | device name' contains `spec` (case-insensitive);
    'TEXT#N' picks the N-th match."""
    text, _, index = spec.partition("#")
    matches = []
    for platform in cl.get_platforms():
        for device in platform.get_devices():
            if text.lower() in _label(device).lower():
                matches.append(device)
    if not matches:
        raise DeviceError(f"device {spec!r}: no OpenCL device matches; available: {describe_all() or 'none'}")
    try:
        return matches[int(index or 0)]
    except (ValueError, IndexError):
        raise DeviceError(f"device {spec!r}: index {index!r} out of range ({len(matches)} matches)") from None


def _bundled_pocl_version() -> str | None:
    """The version of the PoCL that pip installed with pyopencl[pocl], if any."""
    try:
        return importlib.metadata.version("pocl-binary-distribution")
    except importlib.metadata.PackageNotFoundError:
        return None


def _default() -> cl.Device:
    """The first CPU device of pip's PoCL (pyopencl[pocl]), else of the PoCL first in
    (platform version, device name) order, else the first device of any kind.

    A system PoCL (e.g. Debian's pocl-opencl-icd) may be listed before the bundled one;
    the choice must not depend on the ICD loader's order.
    """
    try:
        platforms = cl.get_platforms()
    except cl.Error as exc:
        raise DeviceError(f"no OpenCL platform found ({exc}); install 'pyopencl[pocl]'") from None
    pocl = sorted(
        (
            (p.version, d.name, d)
            for p in platforms
            if "portable computing language" in p.name.lower() or "pocl" in p.version.lower()
            for d in p.get_devices(device_type=cl.device_type.CPU)
        ),
        key=lambda row: row[:2],
    )
    bundled = _bundled_pocl_version()
    if bundled:
        pattern = re.compile(rf"PoCL {re.escape(bundled)}(?![\d.])")
        pip_pocl = [row for row in pocl if pattern.search(row[0])]
        if pip_pocl:
            return pip_pocl[0][2]
    if pocl:
        return pocl[0][2]
    for platform in platforms:
        devices = platform.get_devices()
        if devices:
            return devices[0]
    raise DeviceError("no OpenCL device found; install 'pyopencl[pocl]'")


class Device:
    """An OpenCL device with its context, queue and per-device program cache.

    Parameters
    ----------
    spec : a substring of 'platform version | device name' (see `describe_all`),
        optionally '#N' for the N-th match; None reads CLREFLECT_DEVICE, else the
        CPU device of pip's PoCL (see `_default`).
    cpu_class : on PoCL's CPU device, a CPU class narrower than the host CPU's ("sse" on an
        AVX2 CPU) whose profile the knobs and target macros are fitted to, as a stand-in for
        such a CPU (host/fitted.py, `narrowed_profile`); None reads CLREFLECT_CPU_CLASS, else
        the CPU's own class. Checked here, before anything renders.
    """

    def __init__(self, spec: str | None = None, cpu_class: str | None = None):
        from .fitted import CPU_CLASS_ENV, device_profile

        if spec is None:
            spec = os.environ.get("CLREFLECT_DEVICE") or None
        if spec is not None and not isinstance(spec, str):
            raise SceneError(f"device: expected a name string, got {spec!r}")
        self.cpu_class = cpu_class if cpu_class is not None else (os.environ.get(CPU_CLASS_ENV) or None)
        self.device = _find(spec) if spec else _default()
        self.context = cl.Context([self.device])
        self.queue = cl.CommandQueue(self.context, properties=cl.command_queue_properties.PROFILING_ENABLE)
        self.programs = {}
        self._profile = None
        if self.cpu_class:
            # A class this device cannot stand in for is an error here, before anything renders.
            self._profile = device_profile(self, self.cpu_class)

    @property
    def platform(self) -> cl.Platform:
        return self.device.platform

    @property
    def profile(self):
        """What this device reports that the kernels' shapes depend on (host/fitted.py)."""
        if self._profile is None:
            from .fitted import device_profile

            self._profile = device_profile(self, self.cpu_class)
        return self._profile

    @property
    def stand_in(self) -> str:
        """The profile's class ("sse stand-in on avx2") where it is a stand-in's, else ""."""
        return self.profile.cpu_class if self.cpu_class and self.profile.stand_in_on else ""

    @property
    def is_pocl_cpu(self) -> bool:
        """Whether this is a CPU device of PoCL (kernels compiled by clang for the host CPU)."""
        return bool(self.device.type & cl.device_type.CPU) and (
            "portable computing language" in self.platform.name.lower() or "pocl" in self.platform.version.lower()
        )

    def describe(self) -> dict:
        """Platform, device and driver versions, for benchmark reports."""
        d = self.device
        return {
            "platform": d.platform.name,
            "platform_version": d.platform.version,
            "device": d.name,
            "device_version": d.version,
            "driver_version": d.driver_version,
            "compute_units": d.max_compute_units,
            "global_mem_bytes": d.global_mem_size,
        }

    def __repr__(self) -> str:
        as_class = f", {self.stand_in}" if self.stand_in else ""
        return f"Device({self.device.platform.version} | {self.device.name}{as_class})"
