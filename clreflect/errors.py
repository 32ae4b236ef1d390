"""Error types a user of the package catches, importable without OpenCL.

`SceneError` (bad input: the message names the file, field and value) lives with the scene
model that raises it; `DeviceError` is here rather than in `clreflect.host.device`, which
imports pyopencl, so that `from clreflect import DeviceError` costs no OpenCL import.
"""

from __future__ import annotations

from .scene.model import SceneError


class DeviceError(RuntimeError):
    """No usable OpenCL device, or one named that does not exist."""


__all__ = ["DeviceError", "SceneError"]
