"""The benchmark's named scenes: `standard`, `heavy`, `default` and the three mirror scenes.

`standard` and `heavy` are scene files shipped with the package (clreflect/scenes/); the
mirror scenes are built in code (`clreflect.scenes.mirror`) at 1024 x 768 with a 256 cube
map and the box proxy, the `standard` set-up.
"""

from __future__ import annotations

from pathlib import Path

from ..scene.model import Scene, SceneError
from ..scenes import mirror as mirror_scenes

SCENE_FILES = ("standard", "heavy", "default")
MIRROR_SIZE = (1024, 768)
MIRROR_CUBE = 256
BENCH_SCENES = SCENE_FILES + tuple(mirror_scenes.MIRROR_SCENES)


def scene_file(name: str) -> Path:
    """Path of a shipped scene file by name (package data)."""
    from importlib import resources

    return Path(str(resources.files("clreflect.scenes").joinpath(f"{name}.toml")))


def load_bench_scene(spec) -> tuple:
    """(name, source, Scene) for a standard scene name, a .toml path or a Scene.

    Parameters
    ----------
    spec : one of `BENCH_SCENES`, a path to a scene file (.toml, .gltf, .glb), or a Scene.

    Returns
    -------
    tuple (str name, str source, Scene): source is the file path or "built-in".
    """
    from ..io.scenefile import load_scene

    if isinstance(spec, Scene):
        return spec.name, "in memory", spec
    spec = str(spec)
    if spec in SCENE_FILES:
        path = scene_file(spec)
        return spec, f"clreflect/scenes/{path.name}", load_scene(path)
    if spec in mirror_scenes.MIRROR_SCENES:
        w, h = MIRROR_SIZE
        return spec, "clreflect.scenes.mirror", mirror_scenes.MIRROR_SCENES[spec](MIRROR_CUBE, "box", w, h)
    if spec.lower().endswith((".toml", ".gltf", ".glb")):
        return Path(spec).stem, spec, load_scene(spec)
    raise SceneError(f"scene {spec!r}: expected one of {', '.join(BENCH_SCENES)} or a .toml, .gltf or .glb file")
