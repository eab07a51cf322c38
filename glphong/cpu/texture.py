"""Texture sampling for the CPU oracle (docs/conventions.md sections 10 and 14), as GL's sampler
with filter LINEAR (`sample_bilinear`), and LINEAR_MIPMAP_LINEAR over a mip pyramid
(`sample_trilinear`): bilinear between the four nearest texel centres, texel (i, j)
(counted from the bottom-left) centred at ((j + 0.5) / w, (i + 0.5) / h), each coordinate
wrapped by repeat, clamp (to edge) or mirror (mirrored repeat)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def wrap_index(index: np.ndarray, size: int, mode: str) -> np.ndarray:
    """Texel indices (any shape, integers, any range) wrapped into [0, size) by `mode`."""
    if mode == "clamp":
        return np.clip(index, 0, size - 1)
    if mode == "mirror":
        m = np.mod(index, 2 * size)
        return np.where(m < size, m, 2 * size - 1 - m)
    return np.mod(index, size)


def sample_bilinear(texels: np.ndarray, wrap: Sequence[str], uv: np.ndarray) -> np.ndarray:
    """(K, 3) float64 colours of `texels` (h, w, 3), row 0 on top, at texture coordinates
    `uv` (K, 2) (origin bottom-left, v up); `wrap` is (wrap_s, wrap_t)."""
    h, w = texels.shape[:2]
    uv = np.asarray(uv, dtype=np.float64)
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5  # texel rows counted from the bottom
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    cols = [wrap_index(x0, w, wrap[0]), wrap_index(x0 + 1, w, wrap[0])]
    rows = [h - 1 - wrap_index(y0, h, wrap[1]), h - 1 - wrap_index(y0 + 1, h, wrap[1])]  # row 0 on top
    bottom = texels[rows[0], cols[0]] * (1 - fx) + texels[rows[0], cols[1]] * fx
    top = texels[rows[1], cols[0]] * (1 - fx) + texels[rows[1], cols[1]] * fx
    return bottom * (1 - fy) + top * fy


def texel_footprint(duv: np.ndarray, width: int, height: int) -> np.ndarray:
    """(K,) rho, the larger length of the two screen-space derivatives of the texel
    coordinates (u w, v h), from `duv` (K, 2, 2) d(u, v)/d(x, y): GL's scale factor, whose log2
    is the mip level."""
    scaled = duv * np.array([width, height], np.float64)[None, :, None]
    return np.sqrt(np.maximum((scaled**2).sum(axis=1).max(axis=1), 0.0))


def float_levels(texture) -> list[np.ndarray]:
    """The texture's mip levels (`Texture.pyramid`) as (h, w, 4) float64 RGBA in [0, 1]."""
    out = []
    for level in texture.pyramid():
        scale = 255.0 if level.dtype == np.uint8 else 1.0
        rgba = level.astype(np.float64) / scale
        if rgba.shape[2] == 3:
            rgba = np.concatenate([rgba, np.ones(rgba.shape[:2] + (1,))], axis=2)
        out.append(rgba)
    return out


def sample_trilinear(
    levels: Sequence[np.ndarray], wrap: Sequence[str], uv: np.ndarray, lod: np.ndarray
) -> np.ndarray:
    """GL's LINEAR_MIPMAP_LINEAR: at level of detail `lod` (K,) (log2 of the footprint), level 0
    bilinearly where lod <= 0 (magnified), else the bilinear samples of levels floor(lod) and
    the one after blended by lod's fraction, clamped to the last level."""
    lod = np.nan_to_num(np.asarray(lod, np.float64), nan=0.0, posinf=len(levels) - 1.0)
    top = len(levels) - 1
    lod = np.clip(lod, 0.0, top)
    base = np.floor(lod).astype(np.int64)
    frac = (lod - base)[:, None]
    out = np.empty((len(uv), levels[0].shape[2]))
    for d in np.unique(base):
        idx = np.flatnonzero(base == d)
        near = sample_bilinear(levels[d], wrap, uv[idx])
        if d < top:
            near = near * (1 - frac[idx]) + sample_bilinear(levels[d + 1], wrap, uv[idx]) * frac[idx]
        out[idx] = near
    return out
