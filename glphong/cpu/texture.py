"""Texture sampling for the CPU oracle (docs/conventions.md section 10), as GL's sampler with
filter LINEAR and no mipmaps: bilinear between the four nearest texel centres, texel (i, j)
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
