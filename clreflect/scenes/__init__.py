"""Built-in scenes shipped with clreflect as package data."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..io.scenefile import load_scene
from ..scene.model import Scene


def default_scene_path() -> Path:
    """Path of the built-in default scene file (default.toml).

    The package must be installed as plain files (not zipped), which is how
    pip installs it, so that the scene's textures sit next to it on disk.
    """
    return Path(str(resources.files(__package__).joinpath("default.toml")))


def load_default_scene() -> Scene:
    """The built-in scene: a textured room with a mirror ball, a crate and a torus."""
    return load_scene(default_scene_path())
