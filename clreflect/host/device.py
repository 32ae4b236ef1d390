"""Device: an OpenCL context plus one in-order profiling queue (no globals)."""

from __future__ import annotations

import os

import pyopencl as cl

from ..scene import SceneError


class DeviceError(RuntimeError):
    """No usable OpenCL device, or one named that does not exist."""


def describe_all() -> list:
    """Every OpenCL device on this machine as 'platform version | device name' strings."""
    rows = []
    for platform in cl.get_platforms():
        for device in platform.get_devices():
            rows.append(f"{platform.name} {platform.version} | {device.name}")
    return rows


def _find(spec: str) -> cl.Device:
    """The device whose 'platform version | device name' contains `spec` (case-insensitive);
    'TEXT#N' picks the N-th match."""
    text, _, index = spec.partition("#")
    matches = []
    for platform in cl.get_platforms():
        for device in platform.get_devices():
            label = f"{platform.name} {platform.version} | {device.name}"
            if text.lower() in label.lower():
                matches.append(device)
    if not matches:
        raise DeviceError(f"device {spec!r}: no OpenCL device matches; available: {describe_all() or 'none'}")
    try:
        return matches[int(index or 0)]
    except (ValueError, IndexError):
        raise DeviceError(f"device {spec!r}: index {index!r} out of range ({len(matches)} matches)") from None


def _default() -> cl.Device:
    """The first PoCL CPU device, else the first device of any kind."""
    try:
        platforms = cl.get_platforms()
    except cl.Error as exc:
        raise DeviceError(f"no OpenCL platform found ({exc}); install 'pyopencl[pocl]'") from None
    for platform in platforms:
        if "portable computing language" in platform.name.lower() or "pocl" in platform.version.lower():
            cpus = platform.get_devices(device_type=cl.device_type.CPU)
            if cpus:
                return cpus[0]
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
        first PoCL CPU device.
    """

    def __init__(self, spec: str | None = None):
        if spec is None:
            spec = os.environ.get("CLREFLECT_DEVICE") or None
        if spec is not None and not isinstance(spec, str):
            raise SceneError(f"device: expected a name string, got {spec!r}")
        self.device = _find(spec) if spec else _default()
        self.context = cl.Context([self.device])
        self.queue = cl.CommandQueue(self.context, properties=cl.command_queue_properties.PROFILING_ENABLE)
        self.programs = {}

    @property
    def platform(self) -> cl.Platform:
        return self.device.platform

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
        return f"Device({self.device.platform.version} | {self.device.name})"
