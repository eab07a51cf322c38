"""Alpha in the CPU oracle (docs/conventions.md section 14): a material's alpha at points,
mask materials' fragments dropped before the depth test, and the blend pass that composites
blended objects over the opaque picture, farthest first, as the GPU's blend pass draws them."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

import numpy as np

from ..scene import Material
from .clip import ClippedTriangles, clip_triangles, transform, viewport
from .raster import DepthBuffer, Fragments, quantize_depth, rasterize
from .shade import SceneGeometry


def surface_alpha(geom: SceneGeometry, material: Material, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """(K,) the alpha a at the points: `opacity` times the texture's alpha at their uv (where
    the material has a texture with alpha and the mesh has uv)."""
    alpha = np.full(len(tri), float(material.opacity))
    tex = material.texture
    if tex is not None and tex.has_alpha:
        rgba = geom.sample_rgba(tex, tri, bary)
        assert rgba is not None
        alpha *= rgba[:, 3]
    return alpha


def face_modes(geom: SceneGeometry) -> np.ndarray:
    """(F,) each face's alpha mode, as an index into `glphong.material.ALPHA_MODES`."""
    from ..material import ALPHA_MODES

    per_group = np.array([ALPHA_MODES.index(m.alpha_mode) for m, _ in geom.groups], np.int64)
    return per_group[geom.object_group[geom.face_object]]


def _by_material(geom: SceneGeometry, faces: np.ndarray):
    """(material, indices into faces) for each material group among `faces`."""
    group = geom.object_group[geom.face_object[faces]]
    for g, (material, _) in enumerate(geom.groups):
        idx = np.flatnonzero(group == g)
        if len(idx):
            yield material, idx


def drop_masked(
    geom: SceneGeometry, batches: Iterable[Fragments], pieces: ClippedTriangles, drawn: np.ndarray
) -> Iterator[Fragments]:
    """The fragments of `batches` but those of mask materials whose alpha is below the
    material's cutoff (the GPU discards them before the depth test). Fragment triangles index
    `pieces`, whose parents index `drawn` (faces of `geom`)."""
    masked = face_modes(geom)[drawn] == 1
    for frags in batches:
        parent = pieces.parent[frags.tri]
        test = np.flatnonzero(masked[parent])
        if len(test) == 0:
            yield frags
            continue
        keep = np.ones(len(frags.tri), bool)
        piece, bary = pieces.in_parent(frags.tri[test], frags.bary[test])
        faces = drawn[piece]
        for material, idx in _by_material(geom, faces):
            alpha = surface_alpha(geom, material, faces[idx], bary[idx])
            keep[test[idx]] = alpha >= material.alpha_cutoff
        yield Fragments(*(a[keep] for a in frags))


def blend_order(geom: SceneGeometry, faces: np.ndarray) -> np.ndarray:
    """`faces` (blended faces of `geom`) in the order the blend pass draws them: their objects
    farthest first (by the distance of the centre of the mesh's bounds to the eye; equal ones
    in scene order), each object's triangles farthest first (by their centroids; equal ones in
    the mesh's order)."""
    scene = geom.scene
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    objects = geom.face_object[faces]
    centres = {}
    for k in np.unique(objects):
        obj = scene.objects[k]
        lo, hi = obj.mesh.bounds
        m = np.asarray(obj.transform)
        centre = m[:3, :3] @ ((lo + hi) / 2) + m[:3, 3] - eye
        centres[int(k)] = float(centre @ centre)
    by_object = sorted(centres, key=lambda k: -centres[k])  # stable: scene order on ties
    ordered = []
    for k in by_object:
        own = faces[objects == k]
        c = geom.points[geom.faces[own]].mean(axis=1)
        ordered.append(own[np.argsort(-np.einsum("ij,ij->i", c, c), kind="stable")])
    return np.concatenate(ordered) if ordered else faces[:0]


def blend_pass(
    geom: SceneGeometry,
    faces: np.ndarray,
    depth: DepthBuffer,
    image: np.ndarray,
    coverage: np.ndarray,
    shade: Callable[[np.ndarray, np.ndarray], np.ndarray],
    offset: tuple[float, float] = (0.0, 0.0),
) -> None:
    """Composite the blended `faces` over `image` (W*H, 3, the opaque picture, clipped) in
    place: every fragment nearer than the opaque surface (depth LESS, the depth not written),
    in draw order (`blend_order`), C = a C_src + (1 - a) C_dst; `coverage` (W*H,) accumulates
    a + (1 - a) coverage = 1 - prod(1 - a). `shade(tri, bary)` gives the lit colours."""
    cam = geom.scene.camera
    width, height = cam.width, cam.height
    ordered = blend_order(geom, faces)
    if len(ordered) == 0:
        return
    pieces = clip_triangles(transform(geom.points, geom.view_projection)[geom.faces[ordered]])
    screen, inv_w = viewport(pieces.clip, width, height, offset)
    kept_pix, kept_tri, kept_bary = [], [], []
    for frags in rasterize(screen, width, height, inv_w):
        pix = frags.rows * width + frags.cols
        ahead = quantize_depth(frags.depth) < depth.depth[pix]
        parent, bary = pieces.in_parent(frags.tri[ahead], frags.bary[ahead])
        kept_pix.append(pix[ahead])
        kept_tri.append(parent)
        kept_bary.append(bary)
    if not kept_pix:
        return
    pix, draw, bary = np.concatenate(kept_pix), np.concatenate(kept_tri), np.concatenate(kept_bary)
    order = np.lexsort((draw, pix))  # by pixel, then in draw order
    pix, draw, bary = pix[order], draw[order], bary[order]
    tri = ordered[draw]
    colour = np.clip(shade(tri, bary), 0.0, 1.0)
    alpha = np.empty(len(tri))
    for material, idx in _by_material(geom, tri):
        alpha[idx] = surface_alpha(geom, material, tri[idx], bary[idx])
    start = np.ones(len(pix), bool)
    start[1:] = pix[1:] != pix[:-1]
    first = np.maximum.accumulate(np.where(start, np.arange(len(pix)), 0))
    layer = np.arange(len(pix)) - first
    for n in range(int(layer.max()) + 1 if len(layer) else 0):
        sel = layer == n
        p, a = pix[sel], alpha[sel][:, None]
        image[p] = a * colour[sel] + (1 - a) * image[p]
        coverage[p] = a[:, 0] + (1 - a[:, 0]) * coverage[p]
