"""Per-face colours (PLY, OFF, a ``trimesh.Trimesh`` with face colours) as the per-vertex colours
the scene model draws (docs/conventions.md section 1: `c` is a vertex colour, interpolated).

Each face's colour becomes the colour of its three corners; a vertex whose faces disagree is
split into one vertex per colour, so every face keeps its colour to its edges and faces of one
colour still share their vertices (and shade smooth). NumPy only.
"""

from __future__ import annotations

import numpy as np


def split_face_colors(
    faces: np.ndarray, face_colors: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(source, faces, colors) for `faces` (F, 3) vertex indices and `face_colors` (F, k):
    `source` (V2,) the original vertex each new vertex copies, `faces` (F, 3) re-indexed into
    the new vertices, `colors` (V2, k) their colours (the dtype of `face_colors`). Vertices
    that no face uses are dropped; the new ones follow the original vertex order."""
    faces = np.asarray(faces, dtype=np.int64)
    face_colors = np.asarray(face_colors)
    if face_colors.ndim != 2 or len(face_colors) != len(faces):
        raise ValueError(
            f"face_colors: expected one colour a face ({len(faces)} rows), got shape {face_colors.shape}"
        )
    corner_vertex = faces.reshape(-1)
    corner_color = np.repeat(face_colors, 3, axis=0)
    # One new vertex per distinct (vertex, colour) pair, found by sorting rows of the pair.
    keys = np.column_stack([corner_vertex.astype(np.float64), corner_color.astype(np.float64)])
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    source = unique[:, 0].astype(np.int64)
    colors = unique[:, 1:].astype(face_colors.dtype)  # exact: float64 holds any 8-bit or float32 value
    return source, inverse.reshape(-1, 3).astype(np.int64), colors
