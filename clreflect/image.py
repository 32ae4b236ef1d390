"""Image: a rendered frame (linear float32 and 8-bit sRGB) with its per-stage timings."""

from __future__ import annotations

import fcntl
import io
import os
import stat
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .extras import require
from .scene.colors import linear_to_srgb
from .scene.model import SceneError

# Suffix -> the bit depths it is written with, the default first. PNG and JPEG hold sRGB-encoded
# values (JPEG 8-bit only); EXR holds linear light as half (16) or float (32); NPY linear float32.
OUTPUT_BITS = {".png": (8, 16), ".jpg": (8,), ".jpeg": (8,), ".exr": (16, 32), ".npy": (32,)}
OUTPUT_SUFFIXES = tuple(OUTPUT_BITS)
FORMAT_HELP = (
    ".png (sRGB, 8 or 16 bits), .jpg (sRGB, 8 bits), .exr (linear, 16 = half or 32 = float) or .npy (linear float32)"
)


def check_output_path(path) -> Path:
    """The output path if its suffix is one we write, its folder exists and can be written,
    and it does not name a folder or a non-regular file; else SceneError. A .exr output needs
    the `exr` extra. Checked before any work, so that a bad target costs no frame."""
    path = Path(path)
    if "\0" in str(path):
        raise SceneError(f"{str(path)!r}: output file name contains a NUL character")
    if path.suffix.lower() not in OUTPUT_SUFFIXES:
        raise SceneError(f"{path}: output must end in {FORMAT_HELP}, got {path.suffix or 'no suffix'!r}")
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
    if path.suffix.lower() == ".exr":
        require("exr", f"writing {path.name}")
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


def output_bits(path, bits: int | None) -> int:
    """The bit depth `path` is written with: `bits` if its format has it, its default for None."""
    allowed = OUTPUT_BITS[Path(path).suffix.lower()]
    if bits is None:
        return allowed[0]
    if bits not in allowed:
        raise SceneError(
            f"{path}: {Path(path).suffix} is written with {' or '.join(map(str, allowed))} bits, got {bits!r}"
        )
    return bits


# The frame's fallback counters (image.stats) and what each non-zero one means.
FALLBACK_NOTES = {
    "sphere_misses": "pixels whose reflection ray missed the sphere proxy: looked up by direction alone",
    "box_misses": "pixels whose reflection ray missed the box proxy (the point lies outside it): "
    "looked up by direction alone",
    "depth_escapes": "pixels whose depth march found no surface: looked up where the ray leaves the box proxy",
    "retries": "times a buffer overflowed and the frame was rendered again with larger buffers",
}


def _auto_note(choice: dict) -> str:
    """One line on what quality = "auto" chose for a reflector (`Renderer.render`'s stats entry)."""
    segments = f", {choice['segments']} sphere segments" if choice["segments"] else ""
    measured = "" if choice["measured_error"] is None else f"measured MAE {choice['measured_error']:.4f}, "
    verdict = "met" if choice["meets_budget"] else "MISSED"
    timing = "" if choice["measured_ms"] is None else f", {choice['measured_ms']:.2f} ms"
    line = (
        f'quality = "auto": {choice["object"]!r} rendered with {choice["method"]} at cube size '
        f"{choice['cube_size']}{segments} ({measured}budget {choice['max_error']:g} {verdict}{timing})"
    )
    if choice["scene_method"] != choice["method"]:
        line += f"; replaces the scene's method {choice['scene_method']!r}"
    if choice.get("samples") is not None:
        line += (
            f"; {choice['samples']} samples per pixel, {choice['texture_filter']} textures, "
            f"{choice['cube_filter']} reflections (edge MAE {choice['measured_edge_error']:.4f})"
        )
    return line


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

    def to_pil(self):
        """The 8-bit sRGB frame as a PIL image (mode RGB)."""
        from PIL import Image as PILImage

        return PILImage.fromarray(self.srgb)

    def _repr_png_(self) -> bytes:
        """The 8-bit sRGB frame as PNG bytes: how Jupyter and IPython display an Image."""
        buffer = io.BytesIO()
        self.to_pil().save(buffer, format="PNG")
        return buffer.getvalue()

    def srgb16(self) -> np.ndarray:
        """(H, W, 3) uint16: the linear frame clamped to [0, 1] and sRGB-encoded to 16 bits
        (`srgb` is the output stage's 8-bit encode of the same values)."""
        encoded = linear_to_srgb(np.clip(self.rgb, 0.0, 1.0))
        return np.round(encoded * 65535.0).astype(np.uint16)

    def save(self, path, bits: int | None = None) -> Path:
        """Writes the frame in the format its suffix names (`OUTPUT_BITS`): .png 8-bit (or
        `bits=16`) sRGB, .jpg 8-bit sRGB, .exr linear half (or `bits=32` float, needs the `exr`
        extra), .npy linear float32. Atomic: a temporary file in the same folder renamed into
        place, so a failure or an interrupt (removed in a `finally`) never leaves a partial
        file; temporaries of earlier saves to the same path that were killed outright are
        removed first (`remove_stale_temporaries`)."""
        path = check_output_path(path)
        bits = output_bits(path, bits)
        suffix = path.suffix.lower()
        remove_stale_temporaries(path)
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=path.suffix, dir=path.parent)
            with os.fdopen(fd, "wb") as f:
                fcntl.flock(f, fcntl.LOCK_EX)  # marks the temporary as a live save's
                if suffix == ".exr":
                    self._write_exr(tmp, bits)
                else:
                    self._write(f, suffix, bits)
                f.flush()  # all bytes written (or ENOSPC raised) before the rename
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

    def _write(self, f, suffix: str, bits: int) -> None:
        """Encodes the frame as `suffix` with `bits` per channel into the binary file `f`."""
        if suffix == ".png" and bits == 16:
            import png

            h, w = self.srgb.shape[:2]
            png.Writer(w, h, greyscale=False, bitdepth=16).write_array(f, self.srgb16().reshape(-1))
        elif suffix == ".png":
            self.to_pil().save(f, format="PNG")
        elif suffix in (".jpg", ".jpeg"):
            self.to_pil().save(f, format="JPEG", quality=95)
        else:
            np.save(f, self.rgb.astype(np.float32))

    def _write_exr(self, path: str, bits: int) -> None:
        """Writes the linear frame to the EXR file `path` as half (16) or float (32) RGB."""
        import OpenEXR

        pixels = self.rgb.astype(np.float16 if bits == 16 else np.float32)
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        OpenEXR.File(header, {"RGB": pixels}).write(path)

    def notes(self) -> list:
        """The frame's visible decisions in words: one line per non-zero fallback counter
        (`FALLBACK_NOTES`) and one per reflector that quality = "auto" chose for."""
        lines = [
            f"{name} = {self.stats[name]}: {text}" for name, text in FALLBACK_NOTES.items() if self.stats.get(name)
        ]
        return lines + [_auto_note(choice) for choice in self.stats.get("auto", ())]

    def timing_table(self) -> str:
        """The per-stage device times as a small text table."""
        total = sum(row["total_ms"] for row in self.stage_times.values()) or 1.0
        lines = [f"{'stage':<8} {'launches':>8} {'ms':>9} {'share':>6}"]
        for name, row in self.stage_times.items():
            lines.append(
                f"{name:<8} {row['launches']:>8} {row['total_ms']:>9.3f} {100 * row['total_ms'] / total:>5.1f}%"
            )
        lines.append(f"{'total':<8} {'':>8} {total:>9.3f}")
        return "\n".join(lines)
