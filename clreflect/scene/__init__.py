"""The scene model: what to render (frozen, validated dataclasses), procedural meshes,
reflection probes and colour transfer functions. Plain NumPy; imported by every other part,
imports none of them."""

from .animation import Animation, Key, Keyframes, Orbit
from .model import Camera, Environment, Light, Material, Mesh, Object, Reflection, Scene, SceneError, Texture

__all__ = [
    "Animation",
    "Key",
    "Keyframes",
    "Orbit",
    "Camera",
    "Environment",
    "Light",
    "Material",
    "Mesh",
    "Object",
    "Reflection",
    "Scene",
    "SceneError",
    "Texture",
]
