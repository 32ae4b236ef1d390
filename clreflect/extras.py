"""Optional dependencies, grouped as the package's extras: a missing one is reported in one
line that names the extra to install, before any work is done."""

from __future__ import annotations

import importlib.util

# Extra -> the modules it provides, as imported.
EXTRAS = {
    "reference": ("scipy", "rtree"),  # the float64 truth's ray queries, accuracy's image filters
    "bench": ("matplotlib", "scipy", "rtree"),  # the studies' charts, and [reference] for their truth
    "peer": ("moderngl",),  # the OpenGL (llvmpipe) peer
    "video": ("imageio", "imageio_ffmpeg"),  # `clreflect animate`'s .mp4 and .gif output
    "dask": ("dask", "distributed"),  # renders as Dask tasks (clreflect.distributed)
    "exr": ("OpenEXR",),  # .exr output (linear half or float)
}


class MissingExtra(RuntimeError):
    """An optional dependency is not installed; the message names the extra."""


def missing_modules(extra: str) -> list:
    """The modules of `extra` that cannot be imported here."""
    return [name for name in EXTRAS[extra] if importlib.util.find_spec(name) is None]


def require(extra: str, purpose: str) -> None:
    """Raises MissingExtra unless every module of `extra` is importable; `purpose` says what
    needed it (e.g. 'quality = "auto"')."""
    absent = missing_modules(extra)
    if absent:
        raise MissingExtra(f"{purpose} needs {', '.join(absent)}: pip install 'clreflect[{extra}]'")
