"""clreflect: Phong lighting and cube-map reflections rendered in portable OpenCL C kernels.

Importing clreflect never touches OpenCL; a device is created on first render.
"""

from .image import Image
from .render import Renderer, render
from .animate import animate
from .scene import (Camera, Environment, Light, Material, Mesh, Object, Reflection, Scene, SceneError,
                    Texture)
from .settings import RenderSettings

__all__ = [
    "render", "animate", "Renderer", "Image", "Scene", "Camera", "Light", "Material", "Mesh", "Object",
    "Reflection", "Texture", "Environment", "RenderSettings", "SceneError",
]
