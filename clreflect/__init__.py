"""clreflect: Phong lighting and cube-map reflections rendered in portable OpenCL C kernels.

Importing clreflect never touches OpenCL; a device is created on first render.
"""

from importlib import metadata as _metadata

from .animate import animate
from .errors import DeviceError
from .image import Image
from .io.scenefile import load_scene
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
