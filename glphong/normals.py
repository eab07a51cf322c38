"""Vertex normals in NumPy (CONVENTIONS 3)."""

from __future__ import annotations

import numpy as np


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised face normals ``(v1 - v0) x (v2 - v0)``, shape (F, 3).

    Their length is twice the triangle's area, so summing them weights by area.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    v0, v1, v2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return np.cross(v1 - v0, v2 - v0)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, shape (V, 3), float64.

    `vertices` (V, 3) floats, `faces` (F, 3) vertex indices, counter-clockwise seen from
    outside. Degenerate faces add nothing. A vertex that no face uses, or whose weighted sum
    is zero, gets the normal (0, 0, 1) rather than NaN.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    fn = face_normals(v, f)
    sums = np.zeros((len(v), 3))
    idx = f.ravel()
    for axis in range(3):  # three bincounts: faster than np.add.at and exact in float64
        sums[:, axis] = np.bincount(idx, weights=np.repeat(fn[:, axis], 3), minlength=len(v))
    length = np.linalg.norm(sums, axis=1)
    # Relative threshold: a sum that is only rounding noise has no direction to speak of.
    scale = max(float(np.abs(fn).max(initial=0.0)), np.finfo(float).tiny)
    ok = length > scale * 1e-12
    out = np.zeros_like(sums)
    out[:, 2] = 1.0
    out[ok] = sums[ok] / length[ok, None]
    return out
