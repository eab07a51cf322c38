"""glphong: offscreen Phong and Gouraud rendering of triangle meshes.

GLSL programs on a headless OpenGL context (EGL, or OSMesa), with a vectorised NumPy renderer
as the oracle the GPU output is tested against.

    import glphong
    scene = glphong.load_scene("bunny.ply")
    image = glphong.render(scene, shading="phong")   # (H, W, 3) float32, row 0 on top
    glphong.save_png(image, "bunny.png")
"""

from . import scene as _scene_model
from . import transforms
from .channels import (
    colorize,
    load_depth,
    load_ids,
    load_normals,
    save_depth,
    save_frame,
    save_ids,
    save_normals,
)
from .compare import Diff, compare  # rebinds the name `compare` from the module to the function
from .errors import (
    BackendUnavailable,
    EmptyImageWarning,
    GlphongError,
    GlphongWarning,
    InvalidTypeError,
    InvalidValueError,
    OutOfMemoryError,
    SceneFileError,
    SceneFileNotFoundError,
    SceneFileWarning,
    ShaderError,
)
from .frames import CHANNELS, Frame
from .framing import DefaultView, default_view
from .images import save_image, save_png
from .loader import load_scene
from .mesh_files import load_mesh
from .normals import vertex_normals
from .notebook import scene_repr_png as _scene_repr_png
from .notebook import show
from .readers.meshes import from_trimesh_scene
from .renderer import BACKENDS, SHADINGS, Renderer, render
from .scene import (
    Camera,
    DirectionalLight,
    Material,
    Mesh,
    Object,
    PointLight,
    Scene,
    SpotLight,
    Texture,
    default_lights,
)

__version__ = "0.1.0"

# A notebook cell that ends in a Scene shows a preview (IPython calls _repr_png_); attached here,
# above both the scene model and the renderers, so that neither imports the other.
Scene._repr_png_ = _scene_repr_png  # type: ignore[attr-defined]
# Scene(trimesh_scene, ...) takes the scene's nodes as objects; the reader is attached here too.
_scene_model.trimesh_scene_objects = from_trimesh_scene


__all__ = [
    "BackendUnavailable",
    "EmptyImageWarning",
    "GlphongError",
    "GlphongWarning",
    "InvalidTypeError",
    "InvalidValueError",
    "SceneFileError",
    "SceneFileNotFoundError",
    "SceneFileWarning",
    "ShaderError",
    "vertex_normals",
    "Camera",
    "Material",
    "Mesh",
    "PointLight",
    "SpotLight",
    "DirectionalLight",
    "Object",
    "Texture",
    "Scene",
    "default_lights",
    "transforms",
    "BACKENDS",
    "SHADINGS",
    "Renderer",
    "render",
    "default_view",
    "DefaultView",
    "load_mesh",
    "load_scene",
    "from_trimesh_scene",
    "save_image",
    "save_png",
    "show",
    "compare",
    "Diff",
    "Frame",
    "CHANNELS",
    "save_depth",
    "load_depth",
    "save_normals",
    "load_normals",
    "save_ids",
    "load_ids",
    "save_frame",
    "colorize",
    "OutOfMemoryError",
]


def __getattr__(name: str):
    # glphong.frame was the name of default_view until it was renamed, so that the framing of a
    # mesh and glphong.Frame (a rendered frame's channels) share no word; it still works, warning.
    if name == "frame":
        import warnings

        warnings.warn(
            "glphong.frame is now glphong.default_view (glphong.Frame is a rendered frame)",
            DeprecationWarning,
            stacklevel=2,
        )
        return default_view
    raise AttributeError(f"module 'glphong' has no attribute {name!r}")
