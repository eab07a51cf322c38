"""Geometry stages of the CPU oracle: vertex transform, clipping in homogeneous coordinates
(as the GL spec's primitive clipping, section 13.7 of the 4.5 core spec) and the viewport
transform."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Clip to |x|, |y| <= GUARD_BAND * w as well as the near and far planes. Off-screen parts go
#: with no visible effect, and window coordinates stay within 2**17 pixels, where the
#: rasteriser's snapped edge functions are exact (see raster.py).
GUARD_BAND = 8.0
#: Clip planes as 4-vectors p: a clip-space point v is inside when p . v >= 0.
PLANES = np.array(
    [
        [0.0, 0.0, 1.0, 1.0],  # near:  z >= -w
        [0.0, 0.0, -1.0, 1.0],  # far:   z <= w
        [1.0, 0.0, 0.0, GUARD_BAND],  # x >= -g w
        [-1.0, 0.0, 0.0, GUARD_BAND],  # x <= g w
        [0.0, 1.0, 0.0, GUARD_BAND],  # y >= -g w
        [0.0, -1.0, 0.0, GUARD_BAND],  # y <= g w
    ]
)
#: A triangle clipped by six planes has at most 3 + 6 corners.
MAX_CORNERS = 3 + len(PLANES)


class ClippedTriangles(NamedTuple):
    """Triangles after clipping, T' of them, in the order of the triangles they come from.

    clip: (T', 3, 4) clip coordinates of the corners. parent: (T',) int64 index of the input
    triangle each piece comes from (non-decreasing). corners: (T', 3, 3) each corner's
    barycentric weights in its parent triangle, or None when no triangle was cut (then the
    corners are the parent's own).
    """

    clip: np.ndarray
    parent: np.ndarray
    corners: np.ndarray | None

    def in_parent(self, tri: np.ndarray, bary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(parent (K,), weights (K, 3) in the parent) of points given by piece `tri` (K,)
        and weights `bary` (K, 3) in that piece. Clip-space weights compose linearly, so
        perspective-correct weights stay perspective-correct."""
        if self.corners is None:
            return self.parent[tri], bary
        return self.parent[tri], np.einsum("kj,kjc->kc", bary, self.corners[tri])


def transform(vertices: np.ndarray, mvp: np.ndarray) -> np.ndarray:
    """Clip coordinates (V, 4) of world `vertices` (V, 3) under the 4 x 4 matrix `mvp`."""
    v = np.asarray(vertices, dtype=np.float64)
    m = np.asarray(mvp, dtype=np.float64)
    return v @ np.ascontiguousarray(m[:, :3].T) + m[:, 3]


def clip_triangles(corners: np.ndarray) -> ClippedTriangles:
    """Clip triangles `corners` (T, 3, 4) in clip coordinates against the near and far planes
    and the guard band. Triangles wholly inside pass unchanged, those wholly outside one plane
    are dropped, and the rest are cut (Sutherland-Hodgman, vectorised over the triangles that
    cross a plane) into convex polygons, then fanned back into triangles."""
    corners = np.asarray(corners, dtype=np.float64)
    whole, dropped = _outcodes(corners)
    cut = np.flatnonzero(~whole & ~dropped)
    if len(cut) == 0:
        if whole.all():  # the common case: nothing to cut, nothing to copy
            return ClippedTriangles(corners, np.arange(len(corners)), None)
        kept = np.flatnonzero(whole)
        return ClippedTriangles(corners[kept], kept, None)
    kept = np.flatnonzero(whole)
    poly, weights, count = _clip_polygons(corners[cut])
    pieces_clip, pieces_w, pieces_parent = [], [], []
    for k in range(1, MAX_CORNERS - 1):  # fan (0, k, k+1)
        m = count > k + 1
        if not m.any():
            break
        pieces_clip.append(poly[m][:, [0, k, k + 1]])
        pieces_w.append(weights[m][:, [0, k, k + 1]])
        pieces_parent.append(cut[m])
    eye = np.broadcast_to(np.eye(3), (len(kept), 3, 3))
    clip = np.concatenate([corners[kept], *pieces_clip])
    w = np.concatenate([eye, *pieces_w])
    parent = np.concatenate([kept, *pieces_parent])
    order = np.argsort(parent, kind="stable")
    return ClippedTriangles(clip[order], parent[order], w[order])


def _outcodes(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(wholly inside (T,), wholly outside some plane (T,)) for triangles (T, 3, 4). Written
    plane by plane on the corners' columns: much faster than a (T, 3, 4) @ (4, 6) product."""
    whole = np.ones(len(corners), bool)
    dropped = np.zeros(len(corners), bool)
    for plane in PLANES:
        d = sum(corners[:, :, i] * plane[i] for i in range(4) if plane[i] != 0)  # (T, 3)
        inside = d >= 0
        whole &= inside[:, 0] & inside[:, 1] & inside[:, 2]
        dropped |= ~(inside[:, 0] | inside[:, 1] | inside[:, 2])
    return whole, dropped


def _clip_polygons(tris: np.ndarray):
    """Sutherland-Hodgman over N triangles at once: (polygons (N, MAX_CORNERS, 4), their
    corners' weights in the triangle (N, MAX_CORNERS, 3), corner counts (N,))."""
    n = len(tris)
    rows = np.arange(n)
    poly = np.zeros((n, MAX_CORNERS, 4))
    poly[:, :3] = tris
    weights = np.zeros((n, MAX_CORNERS, 3))
    weights[:, :3] = np.eye(3)
    count = np.full(n, 3)
    for plane in PLANES:
        d = poly @ plane
        valid = np.arange(MAX_CORNERS) < count[:, None]
        if (d[valid] >= 0).all():
            continue
        out_p, out_w = np.zeros_like(poly), np.zeros_like(weights)
        out_n = np.zeros(n, np.int64)
        for k in range(MAX_CORNERS):
            active = k < count
            if not active.any():
                break
            nxt = np.where(k + 1 < count, k + 1, 0)
            d0, d1 = d[:, k], d[rows, nxt]
            in0, in1 = d0 >= 0, d1 >= 0
            keep = active & in0
            out_p[rows[keep], out_n[keep]] = poly[keep, k]
            out_w[rows[keep], out_n[keep]] = weights[keep, k]
            out_n += keep
            cross = active & (in0 != in1)
            if cross.any():
                # From the inside corner towards the outside one, so that an edge two
                # triangles share is cut at the very same point in both.
                r, kk, nn = rows[cross], k, nxt[cross]
                a = np.where(in0[cross], kk, nn)
                b = np.where(in0[cross], nn, kk)
                da, db = d[r, a], d[r, b]
                t = (da / (da - db))[:, None]
                out_p[r, out_n[cross]] = poly[r, a] + t * (poly[r, b] - poly[r, a])
                out_w[r, out_n[cross]] = weights[r, a] + t * (weights[r, b] - weights[r, a])
                out_n[cross] += 1
        poly, weights, count = out_p, out_w, out_n
    return poly, weights, count


def viewport(
    clip: np.ndarray, width: int, height: int, offset: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Window coordinates (T, 3, 3) [x right, y down from the top edge, depth in [0, 1]] and
    1/w (T, 3) of clip coordinates (T, 3, 4): GL's perspective divide and viewport transform
    (depth range [0, 1]), with y flipped so that row 0 is the top of the picture.
    offset: (dx, dy) in pixels, x right and y down: the picture is sampled at each pixel's
    centre plus the offset (one sample of a multisample pattern) instead of at the centre."""
    inv_w = 1.0 / clip[..., 3]
    screen = np.empty(clip.shape[:-1] + (3,))
    screen[..., 0] = (clip[..., 0] * inv_w + 1.0) * (width / 2.0) - offset[0]
    screen[..., 1] = (1.0 - clip[..., 1] * inv_w) * (height / 2.0) - offset[1]
    screen[..., 2] = clip[..., 2] * inv_w * 0.5 + 0.5
    return screen, inv_w
