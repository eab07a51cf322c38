"""Vertex normals in NumPy (CONVENTIONS 3)."""

from __future__ import annotations

import numpy as np


def _face_normal_components(vertices: np.ndarray, faces: np.ndarray):
    """(nx, ny, nz) of ``(v1 - v0) x (v2 - v0)``, each (F,): per-coordinate arrays, which
    NumPy handles several times faster than np.cross on (F, 3) rows."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    x, y, z = (np.ascontiguousarray(v[:, k]) for k in range(3))
    i0, i1, i2 = (np.ascontiguousarray(f[:, k]) for k in range(3))
    ax, ay, az = x[i1] - x[i0], y[i1] - y[i0], z[i1] - z[i0]
    bx, by, bz = x[i2] - x[i0], y[i2] - y[i0], z[i2] - z[i0]
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised face normals ``(v1 - v0) x (v2 - v0)``, shape (F, 3).

    Their length is twice the triangle's area, so summing them weights by area.
    """
    return np.stack(_face_normal_components(vertices, faces), axis=1)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, shape (V, 3), float64.

    `vertices` (V, 3) floats, `faces` (F, 3) vertex indices, counter-clockwise seen from
    outside. Degenerate faces add nothing. A vertex that no face uses, or whose weighted sum
    is zero, gets the normal (0, 0, 1) rather than NaN.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    components = _face_normal_components(v, f)
    sums = np.zeros((len(v), 3))
    corners = [np.ascontiguousarray(f[:, k]) for k in range(3)]
    for axis, fn in enumerate(components):  # bincount: faster than np.add.at, exact in float64
        for corner in corners:
            sums[:, axis] += np.bincount(corner, weights=fn, minlength=len(v))
    length = np.sqrt(np.einsum("ij,ij->i", sums, sums))
    # Relative threshold: a sum that is only rounding noise has no direction to speak of.
    scale = max(max(float(np.abs(c).max(initial=0.0)) for c in components), np.finfo(float).tiny)
    ok = length > scale * 1e-12
    out = np.zeros_like(sums)
    out[:, 2] = 1.0
    out[ok] = sums[ok] / length[ok, None]
    return out
