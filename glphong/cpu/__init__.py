"""The NumPy CPU renderer: the oracle the GPU output is tested against (docs/conventions.md section 6).

Read it in pipeline order: `shade.SceneGeometry` (every object's vertices, normals, colours
and uv in world axes relative to the eye, concatenated), `clip` (transform, clip_triangles,
viewport), `raster` (rasterize, DepthBuffer / resolve_depth), `shade` (interpolate,
shade_phong, shade_gouraud, shade_flat, with `texture.sample_bilinear`), and `render`
(render_cpu, which runs them in turn). Vectorised throughout: no
Python loop over pixels or triangles, only over batches.
"""

from .clip import ClippedTriangles, clip_triangles, transform, viewport
from .raster import DepthBuffer, Fragments, rasterize, resolve_depth
from .render import render_cpu
from .shade import SceneGeometry, interpolate, shade_flat, shade_gouraud, shade_phong

__all__ = [
    "render_cpu",
    "transform",
    "clip_triangles",
    "ClippedTriangles",
    "viewport",
    "rasterize",
    "Fragments",
    "DepthBuffer",
    "resolve_depth",
    "interpolate",
    "shade_phong",
    "shade_gouraud",
    "shade_flat",
    "SceneGeometry",
]
