"""Image: a rendered frame (linear float32 and 8-bit sRGB) with its per-stage timings."""

from __future__ import annotations

import fcntl
import os
import stat
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .scene.model import SceneError

OUTPUT_SUFFIXES = (".png", ".npy")


def check_output_path(path) -> Path:
    """The output path if its suffix is one we write, its folder exists and can be written,
    and it does not name a folder or a non-regular file; else SceneError. Checked before
    rendering, so that a bad target costs no frame."""
    path = Path(path)
    if "\0" in str(path):
        raise SceneError(f"{str(path)!r}: output file name contains a NUL character")
    if path.suffix.lower() not in OUTPUT_SUFFIXES:
        raise SceneError(f"{path}: output must end in .png (8-bit sRGB) or .npy (linear float32), "
                         f"got {path.suffix or 'no suffix'!r}")
    if not path.parent.is_dir():
        raise SceneError(f"{path}: folder {str(path.parent)!r} does not exist")
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise SceneError(f"{path}: cannot write: {exc.strerror or exc}") from None
    if mode is not None and stat.S_ISDIR(mode):
        raise SceneError(f"{path}: is a folder; name the output file inside it")
    if mode is not None and not stat.S_ISREG(mode):
        raise SceneError(f"{path}: exists and is not a regular file; the output replaces only regular files")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        reason = "read-only file system" if _read_only_fs(path.parent) else "permission denied"
        raise SceneError(f"{path}: cannot write into folder {str(path.parent)!r}: {reason}")
    return path


def _read_only_fs(folder: Path) -> bool:
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except OSError:
        return False


# Temporary files of `Image.save`: ".<name>.<random>.<suffix>" beside the target. A save that
# was killed leaves one; the next save to the same path removes those no live save holds
# (each save keeps an exclusive lock on its own) and that are older than this many seconds.
STALE_TEMP_AGE_S = 2.0


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def remove_stale_temporaries(path: Path) -> list:
    """Removes the temporaries of earlier, interrupted saves to `path` (not locked by a live
    save, older than STALE_TEMP_AGE_S); returns the paths removed."""
    prefix, removed = _temp_prefix(path), []
    try:
        names = os.listdir(path.parent)
    except OSError:
        return removed
    for name in names:
        if not (name.startswith(prefix) and name.endswith(path.suffix) and len(name) > len(prefix) + len(path.suffix)):
            continue
        candidate = path.parent / name
        try:
            fd = os.open(candidate, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        except OSError:
            continue
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode) or time.time() - info.st_mtime < STALE_TEMP_AGE_S:
                continue
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            os.unlink(candidate)
            removed.append(candidate)
        except OSError:
            continue
        finally:
            os.close(fd)
    return removed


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
    stats : render statistics: fallbacks per reflection method, overflow retries, texture
        memory (texture_texels, texture_host_bytes, texture_device_bytes), ...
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
        the same folder renamed into place, so a failure or an interrupt (removed in a
        `finally`) never leaves a partial file; temporaries of earlier saves to the same path
        that were killed outright are removed first (`remove_stale_temporaries`)."""
        from PIL import Image as PILImage

        path = check_output_path(path)
        remove_stale_temporaries(path)
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=path.suffix, dir=path.parent)
            with os.fdopen(fd, "wb") as f:
                fcntl.flock(f, fcntl.LOCK_EX)      # marks the temporary as a live save's
                if path.suffix.lower() == ".png":
                    PILImage.fromarray(self.srgb).save(f, format="PNG")
                else:
                    np.save(f, self.rgb.astype(np.float32))
                f.flush()                           # all bytes written (or ENOSPC raised) before the rename
                # mkstemp makes the file owner-only; give it the mode a plain open() would have.
                os.chmod(tmp, _new_file_mode())
                os.replace(tmp, path)
                tmp = None
        except OSError as exc:
            if exc.errno is None:
                raise
            # Named after the target, not the temporary the user never asked for.
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        finally:
            if tmp is not None:
                try:
                    os.unlink(tmp)
                except FileNotFoundError:
                    pass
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
