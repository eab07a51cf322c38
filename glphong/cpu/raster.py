"""Rasterisation and depth resolve for the CPU oracle (docs/conventions.md sections 4-6), vectorised in NumPy.

Public stage API (kept stable; `glphong.course` builds on it):

``rasterize(screen, width, height, inv_w=None, *, batch_size=BATCH_SIZE, progress=None,
fill_rule="top-left")``
    screen: (T, 3, 3) float64 window coordinates of T triangles, one row per corner:
    [x right in pixels from the left edge, y DOWN in pixels from the top edge, depth].
    inv_w: optional (T, 3) 1/w_clip of the corners, for perspective-correct weights.
    Yields `Fragments` batches (at most about `batch_size` candidate pixels are examined per
    batch, so memory stays bounded). Triangles are visited in index order, and within a batch
    fragments are ordered by triangle, so "first fragment wins a tie" means "lower triangle
    index wins", as with GL's depth test LESS in draw order.
    progress: optional callable ``progress(done, total)`` in triangles, after each batch.

``Fragments`` (a NamedTuple of arrays, P fragments)
    tri (P,) int64 triangle index into `screen`; rows (P,), cols (P,) int64 pixel indices
    (row 0 at the top); bary (P, 3) float64 weights of the three corners, perspective-correct
    when `inv_w` was given, screen-affine otherwise; depth (P,) float64, the corners' depth
    interpolated affinely in screen space (as GL interpolates z_ndc).

``DepthBuffer(width, height)`` and ``resolve_depth(batches, width, height) -> DepthBuffer``
    Keeps the nearest fragment per pixel: ``buffer.resolve(fragments)`` per batch; then
    ``buffer.visible()`` -> (pixel (K,) flat index row * width + col, tri (K,), bary (K, 3))
    of the covered pixels. Depth is stored as a 24-bit unsigned integer (GL's D24 buffer,
    cleared to 1.0) and tested with LESS.

Sampling rule, matched to Mesa's llvmpipe (checked in tests/test_gpu_vs_cpu.py):
- pixel (row i, col j) samples the window point (j + 0.5, i + 0.5);
- corners are snapped to 1/256 pixel (llvmpipe's 8 sub-pixel bits) before any test, so the
  edge functions below are exact in float64 for |x|, |y| < 2**17 pixels (the clip stage's
  guard band keeps them there) and a shared edge is decided the same way by both triangles;
- a sample exactly on an edge belongs to the triangle if the edge is a left edge (interior to
  its right) or a top edge (horizontal, interior below it in the picture): no pixel of a
  shared edge is drawn twice, none is missed. That is llvmpipe's rule as measured: a
  top-left rule in its memory order (GL's window y). The GPU renderer's clip space is flipped
  so that its first row is the picture's top row, so the rule is top-left in the picture too
  (`fill_rule="top-left"`, the default); a shadow map is drawn unflipped, its first row GL's
  y = 0, which is its last in these y-down coordinates: `fill_rule="bottom-left"`;
- triangles of zero (snapped) area are dropped.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Callable, NamedTuple

import numpy as np

#: llvmpipe snaps window coordinates to 1/2**SUBPIXEL_BITS pixel.
SUBPIXEL_BITS = 8
#: Candidate pixels examined per batch: bounds memory (about 250 bytes each at the peak).
BATCH_SIZE = 1 << 19
#: Pixel rows expanded at once (about 60 bytes each).
ROW_BATCH = 1 << 20
#: Depth buffer resolution: GL's 24-bit depth buffer.
DEPTH_BITS = 24
DEPTH_MAX = (1 << DEPTH_BITS) - 1


class Fragments(NamedTuple):
    """A batch of P fragments: see the module docstring."""

    tri: np.ndarray  # (P,) int64
    rows: np.ndarray  # (P,) int64
    cols: np.ndarray  # (P,) int64
    bary: np.ndarray  # (P, 3) float64
    depth: np.ndarray  # (P,) float64


def snap(xy: np.ndarray) -> np.ndarray:
    """Window x, y snapped to the sub-pixel grid, as the GL rasteriser does."""
    scale = float(1 << SUBPIXEL_BITS)
    return np.rint(xy * scale) / scale


def _repeat_ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(s, s + c)`` for each (s, c), without a Python loop."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    ends = np.cumsum(counts)
    offsets = np.arange(total, dtype=np.int64) - np.repeat(ends - counts, counts)
    return np.repeat(starts.astype(np.int64), counts) + offsets


def _chunks(counts: np.ndarray, budget: int) -> Iterator[tuple[int, int]]:
    """(begin, end) index ranges whose counts sum to at most `budget` (or one item each)."""
    csum = np.cumsum(counts)
    begin, n = 0, len(counts)
    while begin < n:
        base = csum[begin - 1] if begin else 0
        end = int(np.searchsorted(csum, base + budget, side="right"))
        end = max(end, begin + 1)
        yield begin, end
        begin = end


def rasterize(
    screen: np.ndarray,
    width: int,
    height: int,
    inv_w: np.ndarray | None = None,
    *,
    batch_size: int = BATCH_SIZE,
    progress: Callable[[int, int], None] | None = None,
    fill_rule: str = "top-left",
) -> Iterator[Fragments]:
    """Fragments of triangles `screen` (T, 3, 3) on a `width` x `height` image, in batches.

    See the module docstring for the conventions (window coordinates with y down, pixel
    centres, snapping, the fill rule: "top-left" or "bottom-left") and for what each
    `Fragments` array holds.
    """
    if fill_rule not in ("top-left", "bottom-left"):
        raise ValueError(f"fill_rule: expected 'top-left' or 'bottom-left', got {fill_rule!r}")
    screen = np.asarray(screen, dtype=np.float64)
    n_tris = len(screen)
    tris = _setup(screen, width, height, inv_w, fill_rule == "top-left")
    n_rows = tris.row1 - tris.row0 + 1
    for r_begin, r_end in _chunks(n_rows, ROW_BATCH):
        # One entry per (triangle, pixel row) of the bounding box; k indexes `tris`.
        k_r = np.repeat(np.arange(r_begin, r_end), n_rows[r_begin:r_end])
        row_r = _repeat_ranges(tris.row0[r_begin:r_end], n_rows[r_begin:r_end])
        c0, c1 = _row_spans(tris, k_r, row_r + 0.5)
        n_cols = np.maximum(c1 - c0 + 1, 0)
        for p_begin, p_end in _chunks(n_cols, batch_size):
            counts = n_cols[p_begin:p_end]
            frags = _fragments(
                tris,
                np.repeat(k_r[p_begin:p_end], counts),
                np.repeat(row_r[p_begin:p_end], counts),
                _repeat_ranges(c0[p_begin:p_end], counts),
            )
            if len(frags.tri):
                yield frags
            if progress is not None:
                progress(int(tris.ids[k_r[p_end - 1]]), n_tris)
    if progress is not None:
        progress(n_tris, n_tris)


class _Triangles(NamedTuple):
    """Per-triangle set-up of the triangles that can cover a pixel centre, K of them.

    ids: (K,) their index in the input. Edge k runs from corner k+1 to corner k+2 (opposite
    corner k): it starts at (xa, ya) and has direction (dx, dy), all (K, 3) snapped. sign:
    (K,) sign of twice the area `area2`. owns: (K, 3) the fill rule's verdict for samples
    exactly on each edge. z, inv_w: (K, 3). col0..col1, row0..row1: the bounding box's
    pixel centres, clamped to the image.
    """

    ids: np.ndarray
    xa: np.ndarray
    ya: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    sign: np.ndarray
    area2: np.ndarray
    owns: np.ndarray
    z: np.ndarray
    inv_w: np.ndarray | None
    col0: np.ndarray
    col1: np.ndarray
    row0: np.ndarray
    row1: np.ndarray


def _setup(screen: np.ndarray, width: int, height: int, inv_w, top_owns: bool = True) -> _Triangles:
    x = snap(screen[:, :, 0])
    y = snap(screen[:, :, 1])
    with np.errstate(invalid="ignore"):
        col0 = np.maximum(np.ceil(_min3(x) - 0.5), 0)
        col1 = np.minimum(np.floor(_max3(x) - 0.5), width - 1)
        row0 = np.maximum(np.ceil(_min3(y) - 0.5), 0)
        row1 = np.minimum(np.floor(_max3(y) - 0.5), height - 1)
        # Most triangles of a fine mesh cover no pixel centre at all: drop them first.
        ids = np.flatnonzero((col1 >= col0) & (row1 >= row0))
    x, y = x[ids], y[ids]
    xa, ya = x[:, [1, 2, 0]], y[:, [1, 2, 0]]
    dx, dy = x[:, [2, 0, 1]] - xa, y[:, [2, 0, 1]] - ya
    area2 = dx[:, 0] * (y[:, 0] - ya[:, 0]) - dy[:, 0] * (x[:, 0] - xa[:, 0])
    ok = np.flatnonzero((area2 != 0) & np.isfinite(area2))
    if len(ok) < len(ids):
        ids, xa, ya, dx, dy, area2 = ids[ok], xa[ok], ya[ok], dx[ok], dy[ok], area2[ok]
    sign = np.sign(area2)
    # Fill rule: the normalised edge function (interior positive) has gradient
    # (-sign*dy, sign*dx); the edge owns its samples if it is a left edge, or a top edge
    # (the interior below it, y down: gy > 0) where `top_owns`, else a bottom one.
    gx, gy = -sign[:, None] * dy, sign[:, None] * dx
    owns = (gx > 0) | ((gx == 0) & ((gy > 0) if top_owns else (gy < 0)))
    return _Triangles(
        ids,
        xa,
        ya,
        dx,
        dy,
        sign,
        area2,
        owns,
        screen[ids, :, 2],
        None if inv_w is None else np.asarray(inv_w, dtype=np.float64)[ids],
        col0[ids].astype(np.int64),
        col1[ids].astype(np.int64),
        row0[ids].astype(np.int64),
        row1[ids].astype(np.int64),
    )


def _min3(a: np.ndarray) -> np.ndarray:
    # Reductions over a length-3 axis are slow in NumPy; two elementwise minima are not.
    return np.minimum(np.minimum(a[:, 0], a[:, 1]), a[:, 2])


def _max3(a: np.ndarray) -> np.ndarray:
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def _row_spans(tris: _Triangles, k: np.ndarray, yc: np.ndarray):
    """First and last candidate column of each (triangle k, row centre yc): where the row's
    centre line crosses the triangle, widened by a hair so that the exact test decides."""
    lo = np.full(len(k), -np.inf)
    hi = np.full(len(k), np.inf)
    empty = np.zeros(len(k), bool)
    s = tris.sign[k]
    for e in range(3):
        sdy = s * tris.dy[k, e]
        c = s * tris.dx[k, e] * (yc - tris.ya[k, e])  # edge(x) = c - sdy * (x - xa) >= 0
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = tris.xa[k, e] + c / sdy
        lo = np.where(sdy < 0, np.maximum(lo, bound), lo)
        hi = np.where(sdy > 0, np.minimum(hi, bound), hi)
        empty |= (sdy == 0) & (c < 0)
    eps = 1e-6
    c0 = np.maximum(np.ceil(lo - 0.5 - eps), tris.col0[k])
    c1 = np.minimum(np.floor(hi - 0.5 + eps), tris.col1[k])
    c1 = np.where(empty, c0 - 1, c1)
    return c0.astype(np.int64), c1.astype(np.int64)


def _fragments(tris: _Triangles, k: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> Fragments:
    """The exact inside test (edge functions with the fill rule) and the weights."""
    px = (cols + 0.5)[:, None]
    py = (rows + 0.5)[:, None]
    edge = tris.dx[k] * (py - tris.ya[k]) - tris.dy[k] * (px - tris.xa[k])  # (P, 3), exact
    e_in = edge * tris.sign[k, None]
    ok = (e_in > 0) | ((e_in == 0) & tris.owns[k])
    inside = ok[:, 0] & ok[:, 1] & ok[:, 2]
    k, rows, cols, edge = k[inside], rows[inside], cols[inside], edge[inside]
    bary = edge / tris.area2[k, None]
    depth = np.einsum("ij,ij->i", bary, tris.z[k])
    if tris.inv_w is not None:
        bary *= tris.inv_w[k]
        bary /= (bary[:, 0] + bary[:, 1] + bary[:, 2])[:, None]
    return Fragments(tris.ids[k], rows, cols, bary, depth)


# -- depth -------------------------------------------------------------------------------------


def quantize_depth(depth: np.ndarray) -> np.ndarray:
    """Window depth in [0, 1] as the 24-bit integer a D24 depth buffer stores."""
    return np.rint(np.clip(depth, 0.0, 1.0) * DEPTH_MAX).astype(np.int64)


class DepthBuffer:
    """The nearest fragment per pixel so far: depth (24-bit integers, cleared to 1.0), the
    triangle index (-1 where empty) and its weights. Feed it batches in triangle order."""

    def __init__(self, width: int, height: int):
        self.width, self.height = int(width), int(height)
        n = self.width * self.height
        self.depth = np.full(n, DEPTH_MAX, np.int64)
        self.tri = np.full(n, -1, np.int64)
        self.bary = np.zeros((n, 3))

    def resolve(self, frags: Fragments) -> None:
        """Depth test LESS for one batch: keep, per pixel, the nearest fragment (the earlier
        triangle on a tie) if it is nearer than what the buffer holds."""
        pix = frags.rows * self.width + frags.cols
        depth = quantize_depth(frags.depth)
        ahead = depth < self.depth[pix]  # cheap early reject before sorting
        if not ahead.all():
            pix, depth = pix[ahead], depth[ahead]
            idx = np.flatnonzero(ahead)
        else:
            idx = None
        if len(pix) == 0:
            return
        # Sort by (pixel, depth); a stable sort keeps triangle order within ties.
        order = np.argsort((pix << DEPTH_BITS) | depth, kind="stable")
        pix_sorted = pix[order]
        first = np.ones(len(order), bool)
        first[1:] = pix_sorted[1:] != pix_sorted[:-1]
        win = order[first]
        src = win if idx is None else idx[win]
        p = pix[win]
        self.depth[p] = depth[win]
        self.tri[p] = frags.tri[src]
        self.bary[p] = frags.bary[src]

    def visible(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pixel (K,), tri (K,), bary (K, 3)) of the covered pixels, pixel = row*width + col."""
        pixel = np.flatnonzero(self.tri >= 0)
        return pixel, self.tri[pixel], self.bary[pixel]


def resolve_depth(batches, width: int, height: int) -> DepthBuffer:
    """A `DepthBuffer` fed every batch of `batches` (an iterable of `Fragments`)."""
    buffer = DepthBuffer(width, height)
    for frags in batches:
        buffer.resolve(frags)
    return buffer
