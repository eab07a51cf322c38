"""Pictures in Jupyter: `show` displays an image or a scene inline, and `Scene._repr_png_`
(a notebook cell ending in a scene) shows a small preview. Rendered arrays stay NumPy arrays."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .errors import GlphongError, InvalidTypeError, describe

#: The longer side, in pixels, of the preview a notebook shows for a `Scene`.
PREVIEW_SIDE = 256


def preview(scene, side: int = PREVIEW_SIDE, shading: str = "phong") -> np.ndarray:
    """`scene` rendered with its camera at most `side` pixels on the longer side (the same
    aspect and field of view): (h, w, 3) float32."""
    from .renderer import render

    cam = scene.camera
    scale = min(1.0, side / max(cam.width, cam.height))
    small = replace(cam, width=max(1, round(cam.width * scale)), height=max(1, round(cam.height * scale)))
    return render(replace(scene, camera=small), shading)


def png_bytes(image_or_scene, shading: str = "phong") -> bytes:
    """PNG bytes of an image ((H, W, 3) float in [0, 1], or uint8), or of a `Scene`, `Mesh`,
    ``trimesh.Trimesh`` or ``trimesh.Scene`` rendered with `shading` (a mesh framed by
    `glphong.default_view`)."""
    from .framing import framed_scene
    from .images import encode_png
    from .renderer import render
    from .scene import Mesh, Scene, _is_trimesh, _is_trimesh_scene

    thing = image_or_scene
    if isinstance(thing, Scene):
        return encode_png(render(thing, shading))
    if isinstance(thing, Mesh) or _is_trimesh(thing) or _is_trimesh_scene(thing):
        return encode_png(render(framed_scene(thing), shading))
    if isinstance(thing, (np.ndarray, list, tuple)):
        return encode_png(thing if isinstance(thing, np.ndarray) else np.asarray(thing))
    raise InvalidTypeError(
        f"image_or_scene: expected an (H, W, 3) image, a glphong.Scene, a Mesh, "
        f"a trimesh.Trimesh or a trimesh.Scene, got {describe(thing)}"
    )


def show(image_or_scene, shading: str = "phong") -> None:
    """Display an image ((H, W, 3) float in [0, 1], or uint8) or a scene (rendered with
    `shading`; a `Mesh`, ``trimesh.Trimesh`` or ``trimesh.Scene`` framed as mesh files are)
    inline in a Jupyter notebook, as a PNG, through IPython's display machinery."""
    try:
        from IPython.display import Image, display
    except ImportError:
        raise GlphongError(
            "show: needs IPython (pip install ipython); glphong.save_image writes a file instead"
        ) from None
    display(Image(data=png_bytes(image_or_scene, shading), format="png"))


def scene_repr_png(scene) -> bytes:
    """`Scene._repr_png_`: a small preview (`preview`) as PNG bytes, which a notebook cell
    ending in a scene shows. Attached to `Scene` by the package's entry (glphong/__init__.py),
    so that the scene model imports no renderer."""
    from .images import encode_png

    return encode_png(preview(scene))
