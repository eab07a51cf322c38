"""The CPU oracle's pipeline, stage by stage, as GL runs it:

    transform -> clip -> viewport -> rasterize -> resolve depth -> interpolate -> shade

Shading is deferred: the depth buffer keeps, per pixel, the nearest triangle and its
perspective-correct weights, and only those visible points are interpolated and lit.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from contextlib import contextmanager
from functools import partial

import numpy as np

from .. import validate as _v
from ..errors import InvalidValueError
from ..frames import Frame, empty_channels, parse_outputs
from ..limits import MAX_CPU_PIXELS, SHADINGS
from ..scene import Scene
from .alpha import blend_pass, drop_masked, face_modes
from .clip import clip_triangles, transform, viewport
from .raster import rasterize, resolve_depth
from .shade import (
    SceneGeometry,
    interpolate,
    light_vertices,
    shade_flat,
    shade_gouraud,
    shade_phong,
    shading_normals,
)

#: Visible pixels interpolated and lit at once (bounds the lighting's temporaries).
SHADE_BATCH = 1 << 18
#: A render that has run this long shows a progress bar (when stderr is a terminal).
PROGRESS_DELAY_S = 2.0


#: Share of the progress bar given to rasterising (the rest: shading the visible pixels).
RASTER_SHARE = 0.75


@contextmanager
def _progress():
    """A tqdm bar on stderr, in percent, that shows itself after PROGRESS_DELAY_S and never
    when stderr is not a terminal. Yields ``advance(fraction)``."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        yield lambda fraction: None
        return
    bar = tqdm(
        total=100.0,
        desc="glphong cpu",
        delay=PROGRESS_DELAY_S,
        disable=None,
        file=sys.stderr,
        leave=False,
        dynamic_ncols=True,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
    )
    try:
        yield lambda fraction: bar.update(100.0 * fraction)
    finally:
        bar.close()


def _weights_at_centre(
    bary: np.ndarray, screen: np.ndarray, inv_w: np.ndarray, offset: tuple[float, float]
) -> np.ndarray:
    """Perspective-correct weights (K, 3) found at a pixel's sample point (centre + offset)
    moved to the pixel centre, for triangles `screen` (K, 3, 3) with 1/w `inv_w` (K, 3): GL
    evaluates a multisampled fragment's attributes at the centre, extrapolating where the
    centre lies outside the triangle."""
    affine = bary / inv_w
    affine /= affine.sum(axis=1, keepdims=True)
    x, y = screen[..., 0], screen[..., 1]
    area2 = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    nxt, prv = [1, 2, 0], [2, 0, 1]
    ddx = (y[:, nxt] - y[:, prv]) / area2[:, None]  # d(weight k)/dx: opposite edge's normal
    ddy = (x[:, prv] - x[:, nxt]) / area2[:, None]
    affine = affine - ddx * offset[0] - ddy * offset[1]
    weights = affine * inv_w
    return weights / weights.sum(axis=1, keepdims=True)


def render_cpu(
    scene: Scene,
    shading: str = "phong",
    outputs: Sequence[str] | None = None,
    *,
    offset: tuple[float, float] = (0.0, 0.0),
):
    """Render `scene` on the CPU: (height, width, 3) float32 in [0, 1], row 0 at the top.

    shading: "phong", "gouraud" or "flat" (docs/conventions.md section 2). Same conventions as the GPU path:
    pixel-centre sampling, llvmpipe's fill rule, perspective-correct interpolation, a 24-bit
    depth buffer with test LESS, no back-face culling. outputs: channel names
    (`glphong.frames.CHANNELS`): then a `glphong.Frame` of them, from the same visible surface
    (docs/conventions.md section 11). offset: (dx, dy) pixels (x right, y down): one sample of a
    multisampled frame, as GL draws it: coverage and depth are tested at each pixel's centre
    plus the offset (`viewport`), the surface found there is shaded at the pixel centre
    (`render_cpu_multisample` averages these frames).
    """
    names = None if outputs is None else parse_outputs(outputs)
    _v.choice("shading", shading, SHADINGS)
    cam = scene.camera
    width, height = cam.width, cam.height
    if width * height > MAX_CPU_PIXELS:  # its buffers take ~40 bytes a pixel
        raise InvalidValueError(
            f"width, height: the CPU renderer draws at most {MAX_CPU_PIXELS:,} "
            f"pixels a frame, got {width}x{height}"
        )
    geom = SceneGeometry(scene)
    faces = geom.faces
    drawn = None
    if shading == "flat":  # as flat.geom: a face without a normal is not drawn
        drawn = np.flatnonzero(geom.flat_drawn)
    modes = face_modes(geom)  # 0 opaque, 1 mask, 2 blend (docs/conventions.md section 14)
    blended = None
    if np.any(modes == 2):  # blended faces are drawn after the opaque ones, by blend_pass
        every = np.arange(len(faces)) if drawn is None else drawn
        blended = every[modes[every] == 2]
        drawn = every[modes[every] != 2]
    if drawn is not None:
        faces = faces[drawn]

    with _progress() as advance:
        pieces = clip_triangles(transform(geom.points, geom.view_projection)[faces])
        screen, inv_w = viewport(pieces.clip, width, height, offset)
        pieces = pieces._replace(clip=None)  # type: ignore[arg-type]  # only parent and corners from here on
        done = [0]

        def raster_progress(finished: int, total: int) -> None:
            advance(RASTER_SHARE * (finished - done[0]) / max(total, 1))
            done[0] = finished

        batches = rasterize(screen, width, height, inv_w, progress=raster_progress)
        if np.any(modes == 1):
            batches = drop_masked(
                geom, batches, pieces, np.arange(len(geom.faces)) if drawn is None else drawn
            )
        depth = resolve_depth(batches, width, height)
        pixel, piece, bary = depth.visible()
        if offset[0] or offset[1]:
            bary = _weights_at_centre(bary, screen[piece], inv_w[piece], offset)
        tri, bary = pieces.in_parent(piece, bary)
        if drawn is not None:
            tri = drawn[tri]

        if shading == "gouraud":
            lit_tri = tri if blended is None else np.concatenate([tri, blended])
            shade = partial(shade_gouraud, geom, lit=light_vertices(geom, lit_tri))
        elif shading == "flat":
            shade = partial(shade_flat, geom)
        else:
            shade = partial(shade_phong, geom)
        image = np.empty((width * height, 3))
        image[:] = scene.background
        want_normals = names is not None and "normal" in names
        normals = np.zeros((width * height, 3)) if want_normals else None
        for start in range(0, len(pixel), SHADE_BATCH):
            part = slice(start, start + SHADE_BATCH)
            image[pixel[part]] = shade(tri[part], bary[part])
            if normals is not None:
                normals[pixel[part]] = shading_normals(geom, shading, tri[part], bary[part])
            advance((1 - RASTER_SHARE) * len(pixel[part]) / max(len(pixel), 1))
        coverage = None
        if blended is not None:
            image = np.clip(image, 0.0, 1.0)
            coverage = np.zeros(width * height)
            coverage[pixel] = 1.0
            blend_pass(geom, blended, depth, image, coverage, shade, offset)
    if names is not None:
        return Frame(_channels(names, geom, image, normals, pixel, tri, bary, coverage))
    return np.clip(image, 0.0, 1.0).astype(np.float32).reshape(height, width, 3)


def _channels(
    names, geom: SceneGeometry, image, normals, pixel, tri, bary, coverage=None
) -> dict[str, np.ndarray]:
    """The channels of docs/conventions.md section 11 from the visible-surface data: pixel
    (K,) flat indices, tri (K,) faces and bary (K, 3) their weights; `coverage` (W*H,), where
    blended surfaces accumulated alpha (section 14), the alpha channel."""
    cam = geom.scene.camera
    width, height = cam.width, cam.height
    out = empty_channels(names, height, width)
    for name in names:
        flat = out[name].reshape(height * width, -1)
        if name == "color":
            flat[:] = np.clip(image, 0.0, 1.0)
        elif name == "alpha":
            flat[:] = 0.0  # coverage: 0 where nothing is drawn, whatever the background
            flat[pixel] = 1.0
            if coverage is not None:
                flat[:, 0] = coverage
        elif name == "depth":
            points = interpolate(geom.points, geom.faces, tri, bary)
            flat[pixel, 0] = points @ np.asarray(cam.forward)
        elif name == "normal":
            flat[pixel] = normals[pixel]
        elif name == "object_id":
            flat[pixel, 0] = geom.face_object[tri]
    return out
