"""Typed reading of parsed TOML tables and of `key=value,...` command-line options,
with errors that name the field and value.

Getters check types and shapes only; value ranges are left to the scene
dataclasses and primitives so that each rule lives in one place.
"""

from __future__ import annotations

import difflib
import errno
import os
import stat
from pathlib import Path
from typing import Iterable

from ..scene.model import SceneError

REQUIRED = object()
"""Default marking a key that must be present."""


def suggestion(word: str, candidates: Iterable[str]) -> str:
    """Return " (did you mean 'x'?)" for the closest candidate, or "" when none is close."""
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def option_items(
    text: str,
    option: str,
    keys: Iterable[str],
    *,
    form: str = "key=value",
    unknown: str = "unknown key {key!r}",
    noun: str = "keys",
    skip_empty: bool = False,
):
    """The (key, raw value) pairs of a 'key=value,key=value' option, in order.

    Checks what every such option shares, each failure one SceneError naming `option`
    and the item: the `form`, a key among `keys` (`unknown` is the message, formatted
    with the key), no key twice. `skip_empty` lets empty items (and an empty text) pass.
    """
    keys = list(keys)
    seen = set()
    for item in (part.strip() for part in text.split(",")):
        if skip_empty and not item:
            continue
        key, sep, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if not sep or not key or not raw:
            raise SceneError(f"{option}: {item!r} is not {form} ({noun}: {', '.join(keys)})")
        if key not in keys:
            raise SceneError(f"{option}: {unknown.format(key=key)} ({noun}: {', '.join(keys)})")
        if key in seen:
            raise SceneError(f"{option}: {key!r} given twice")
        seen.add(key)
        yield key, raw


def is_number(value) -> bool:
    # TOML booleans are Python bools, which are ints; they are not numbers here.
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class Table:
    """A TOML table being read, remembered with its location for messages.

    Parameters
    ----------
    data : the parsed table (a dict); anything else is reported as an error.
    where : dotted location such as "objects[2].reflection"; "" at the top level.
    keys : the allowed keys; None defers the check to `check_keys`.
    """

    def __init__(self, data, where: str, keys: Iterable[str] | None = None):
        if not isinstance(data, dict):
            raise SceneError(f"{where or 'file'}: expected a table, got {data!r}")
        self.data = data
        self.where = where
        if keys is not None:
            self.check_keys(keys)

    def field(self, key: str) -> str:
        """The location of `key`, e.g. "camera.fov_y"."""
        return f"{self.where}.{key}" if self.where else key

    def error(self, key: str, message: str) -> SceneError:
        return SceneError(f"{self.field(key)}: {message}")

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def check_keys(self, allowed: Iterable[str]) -> None:
        """Raise SceneError for the first key not in `allowed`, suggesting a near match."""
        allowed = list(allowed)
        for key in self.data:
            if key not in allowed:
                raise self.error(key, f"unknown key{suggestion(key, allowed)}")

    def raw(self, key: str, default=REQUIRED):
        if key in self.data:
            return self.data[key]
        if default is REQUIRED:
            raise SceneError(f"{self.where or 'top level'}: missing required key {key!r}")
        return default

    def string(self, key: str, default=REQUIRED):
        if key not in self.data:
            return self.raw(key, default)
        value = self.data[key]
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}")
        return value

    def choice(self, key: str, choices: Iterable[str], default=REQUIRED) -> str:
        choices = list(choices)
        if key not in self.data:
            return self.raw(key, default)
        value = self.string(key)
        if value not in choices:
            raise self.error(
                key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}{suggestion(value, choices)}"
            )
        return value

    def number(self, key: str, default=REQUIRED):
        """An int or float, returned as written (NaN and Inf included)."""
        if key not in self.data:
            return self.raw(key, default)
        value = self.data[key]
        if not is_number(value):
            raise self.error(key, f"expected a number, got {value!r}")
        return value

    def integer(self, key: str, default=REQUIRED):
        if key not in self.data:
            return self.raw(key, default)
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected an integer, got {value!r}")
        return value

    def numbers(self, key: str, count: int, default=REQUIRED, *, scalar: bool = False):
        """A list of exactly `count` numbers, returned as written.

        With `scalar`, a single number is accepted too and returned unchanged.
        """
        if key not in self.data:
            return self.raw(key, default)
        value = self.data[key]
        if scalar and is_number(value):
            return value
        if not (isinstance(value, list) and len(value) == count and all(map(is_number, value))):
            wanted = f"a number or {count} numbers" if scalar else f"{count} numbers"
            raise self.error(key, f"expected {wanted}, got {value!r}")
        return value

    def table(self, key: str, keys: Iterable[str] | None = None, default=REQUIRED):
        """The sub-table at `key` as a Table, or `default` when absent."""
        if key not in self.data:
            return self.raw(key, default)
        return Table(self.data[key], self.field(key), keys)

    def tables(self, key: str) -> list:
        """The entries of an array of tables ([[key]]) as (location, dict) pairs; [] if absent."""
        value = self.raw(key, [])
        if isinstance(value, dict):
            raise self.error(key, f"expected an array of tables ([[{key}]]), got a single table")
        if not isinstance(value, list):
            raise self.error(key, f"expected an array of tables ([[{key}]]), got {value!r}")
        return [(f"{self.field(key)}[{i}]", item) for i, item in enumerate(value)]

    def path(self, key: str, base_dir: Path) -> Path:
        """A file name resolved against `base_dir` (absolute names are kept)."""
        value = self.string(key)
        if not value:
            raise self.error(key, "expected a file name, got ''")
        if "\0" in value:
            raise self.error(key, f"file name {value!r} contains a NUL character")
        return Path(base_dir) / value


FILE_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


def file_problem(path: Path) -> str | None:
    """What keeps `path` from being read as a regular file ("not found", "is a FIFO, not a
    regular file", ...), or None. Symlinks are followed; only regular files are read, since a
    FIFO or a device would block or never end."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "not found"
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "is a symbolic link loop"
        return f"cannot be read ({exc.strerror or exc})"
    except ValueError as exc:  # a NUL byte in a path given in code
        return f"has an invalid name ({exc})"
    if stat.S_ISREG(mode):
        return None
    kind = next((name for test, name in FILE_KINDS if test(mode)), "not a regular file")
    return f"is {kind}, not a regular file"
