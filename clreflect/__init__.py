"""clreflect: Phong lighting and cube-map reflections rendered in portable OpenCL C kernels.

Importing clreflect never touches OpenCL; a device is created on first render.
"""

from importlib import metadata as _metadata

from .animate import animate
from .errors import DeviceError
from .image import Image
from .render import Renderer, render
from .scene import (
    Camera,
    Environment,
    Light,
    Material,
    Mesh,
    Object,
    Reflection,
    Scene,
    SceneError,
    Texture,
    primitives,
)
from .settings import RenderSettings

__version__ = _metadata.version("clreflect")


def __getattr__(name):
    # The scene-file reader pulls in trimesh (about a second with scipy): only when asked.
    if name == "load_scene":
        from .io.scenefile import load_scene

        return load_scene
    raise AttributeError(f"module 'clreflect' has no attribute {name!r}")


__all__ = [
    "render",
    "animate",
    "Renderer",
    "Image",
    "Scene",
    "Camera",
    "Light",
    "Material",
    "Mesh",
    "Object",
    "Reflection",
    "Texture",
    "Environment",
    "RenderSettings",
    "SceneError",
    "DeviceError",
    "load_scene",
    "primitives",
    "__version__",
]
