"""The CPU oracle's pipeline, stage by stage, as GL runs it:

    transform -> clip -> viewport -> rasterize -> resolve depth -> interpolate -> shade

Shading is deferred: the depth buffer keeps, per pixel, the nearest triangle and its
perspective-correct weights, and only those visible points are interpolated and lit.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager

import numpy as np

from ..normals import face_normals
from ..scene import Scene
from .clip import clip_triangles, transform, viewport
from .raster import DepthBuffer, rasterize
from .shade import SHADERS, light_vertices, shade_gouraud

#: Visible pixels interpolated and lit at once (bounds the lighting's temporaries).
SHADE_BATCH = 1 << 18
#: A render that has run this long shows a progress bar (when stderr is a terminal).
PROGRESS_DELAY_S = 2.0


@contextmanager
def _progress(total: int):
    """A tqdm bar on stderr that shows itself after PROGRESS_DELAY_S, and never when stderr
    is not a terminal. Yields ``advance(n)``."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        yield lambda n: None
        return
    bar = tqdm(total=total, desc="glphong cpu", unit="step", delay=PROGRESS_DELAY_S,
               disable=None, file=sys.stderr, leave=False, dynamic_ncols=True)
    try:
        yield bar.update
    finally:
        bar.close()


def render_cpu(scene: Scene, shading: str = "phong") -> np.ndarray:
    """Render `scene` on the CPU: (height, width, 3) float32 in [0, 1], row 0 at the top.

    shading: "phong", "gouraud" or "flat" (CONVENTIONS 2). Same conventions as the GPU path:
    pixel-centre sampling, llvmpipe's fill rule, perspective-correct interpolation, a 24-bit
    depth buffer with test LESS, no back-face culling.
    """
    shade = SHADERS[shading]
    cam = scene.camera
    width, height = cam.width, cam.height
    mesh = scene.mesh
    faces = mesh.faces
    if shading == "flat":  # as flat.geom: a face without a normal is not drawn
        faces = faces[np.any(face_normals(mesh.vertices, faces) != 0, axis=1)]

    pieces = clip_triangles(transform(mesh.vertices, scene.mvp())[faces])
    screen, inv_w = viewport(pieces.clip, width, height)
    depth = DepthBuffer(width, height)
    n_pieces = len(screen)
    with _progress(n_pieces + width * height) as advance:
        done = [0]

        def raster_progress(finished: int, total: int) -> None:
            advance(finished - done[0])
            done[0] = finished

        for frags in rasterize(screen, width, height, inv_w, progress=raster_progress):
            depth.resolve(frags)
        pixel, piece, bary = depth.visible()
        tri, bary = pieces.in_parent(piece, bary)

        image = np.empty((width * height, 3))
        image[:] = scene.background
        advance(width * height - len(pixel))
        lit = light_vertices(scene, faces, tri) if shading == "gouraud" else None
        for start in range(0, len(pixel), SHADE_BATCH):
            part = slice(start, start + SHADE_BATCH)
            if lit is not None:
                image[pixel[part]] = shade_gouraud(scene, faces, tri[part], bary[part], lit)
            else:
                image[pixel[part]] = shade(scene, faces, tri[part], bary[part])
            advance(len(pixel[part]))
    return np.clip(image, 0.0, 1.0).astype(np.float32).reshape(height, width, 3)
