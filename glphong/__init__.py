"""glphong: offscreen Phong and Gouraud rendering of triangle meshes.

GLSL programs on a headless OpenGL context (EGL, or OSMesa), with a vectorised NumPy renderer
as the oracle the GPU output is tested against.

    import glphong
    scene = glphong.load_scene("bunny.ply")
    image = glphong.render(scene, shading="phong")   # (H, W, 3) float32, row 0 on top
    glphong.save_png(image, "bunny.png")
"""

from .errors import (BackendUnavailable, EmptyImageWarning, GlphongError, GlphongWarning,
                     InvalidTypeError, InvalidValueError, OutOfMemoryError, SceneFileError,
                     SceneFileNotFoundError, ShaderError)
from .normals import vertex_normals
from . import transforms
from .scene import (Camera, DirectionalLight, Material, Mesh, Object, PointLight, Scene, Texture,
                    default_lights)
from .renderer import BACKENDS, SHADINGS, Renderer, render
from .io import frame, load_mesh, load_scene, save_image, save_png
from .notebook import show
from .frames import CHANNELS, Frame
from .compare import Diff, compare  # rebinds the name `compare` from the module to the function

__version__ = "0.1.0"


__all__ = ["BackendUnavailable", "EmptyImageWarning", "GlphongError", "GlphongWarning",
           "InvalidTypeError", "InvalidValueError", "SceneFileError", "SceneFileNotFoundError",
           "ShaderError", "vertex_normals", "Camera", "Material", "Mesh", "PointLight",
           "DirectionalLight", "Object", "Texture", "Scene", "default_lights", "transforms",
           "BACKENDS", "SHADINGS", "Renderer", "render", "frame", "load_mesh", "load_scene",
           "save_image", "save_png", "show", "compare", "Diff", "Frame", "CHANNELS",
           "OutOfMemoryError"]
