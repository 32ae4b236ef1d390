"""Image: a rendered frame (linear float32 and 8-bit sRGB) with its per-stage timings."""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .scene.model import SceneError

OUTPUT_SUFFIXES = (".png", ".npy")


def check_output_path(path) -> Path:
    """The output path if its suffix is one we write and its folder exists; else SceneError."""
    path = Path(path)
    if path.suffix.lower() not in OUTPUT_SUFFIXES:
        raise SceneError(f"{path}: output must end in .png (8-bit sRGB) or .npy (linear float32), "
                         f"got {path.suffix or 'no suffix'!r}")
    if not path.parent.is_dir():
        raise SceneError(f"{path}: folder {str(path.parent)!r} does not exist")
    return path


def _new_file_mode() -> int:
    """0o666 less this process's umask, the mode open() gives a new file."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@dataclass
class Image:
    """A rendered frame.

    Attributes
    ----------
    rgb : (H, W, 3) float32, linear RGB.
    srgb : (H, W, 3) uint8, sRGB-encoded by the output stage.
    stage_times : stage name -> {launches, total_ms, min_ms, max_ms} device times.
    stats : render statistics: fallbacks per reflection method, overflow retries, ...
    tri_id : (H, W) int32 visible triangle (global id over the scene's objects), -1 empty.
    distance : (H, W) float32, distance from the eye to the visible point (world units).
    """

    rgb: np.ndarray
    srgb: np.ndarray
    stage_times: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    tri_id: np.ndarray | None = None
    distance: np.ndarray | None = None

    @property
    def shape(self):
        return self.rgb.shape

    def save(self, path) -> Path:
        """Writes .png (8-bit sRGB) or .npy (linear float32) atomically: a temporary file in
        the same folder renamed into place, so a failure never leaves a partial file."""
        from PIL import Image as PILImage

        path = check_output_path(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                if path.suffix.lower() == ".png":
                    PILImage.fromarray(self.srgb).save(f, format="PNG")
                else:
                    np.save(f, self.rgb.astype(np.float32))
            # mkstemp makes the file owner-only; give it the mode a plain open() would have.
            os.chmod(tmp, _new_file_mode())
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        return path

    def timing_table(self) -> str:
        """The per-stage device times as a small text table."""
        total = sum(row["total_ms"] for row in self.stage_times.values()) or 1.0
        lines = [f"{'stage':<8} {'launches':>8} {'ms':>9} {'share':>6}"]
        for name, row in self.stage_times.items():
            lines.append(f"{name:<8} {row['launches']:>8} {row['total_ms']:>9.3f} "
                         f"{100 * row['total_ms'] / total:>5.1f}%")
        lines.append(f"{'total':<8} {'':>8} {total:>9.3f}")
        return "\n".join(lines)
