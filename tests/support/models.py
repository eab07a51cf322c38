"""Model files the batch tests write: an asymmetric L shape, and a stack of squares slow to draw."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_lshape(path: Path) -> Path:
    """An asymmetric mesh: a mirrored or flipped camera would miss it."""
    import trimesh

    big = trimesh.creation.box((1.0, 0.6, 0.5))
    small = trimesh.creation.box((0.4, 0.5, 0.3))
    small.apply_translation((0.55, 0.45, 0.1))
    trimesh.util.concatenate([big, small]).export(path)
    return path


def write_stack(path: Path, layers: int = 20000) -> Path:
    """A slow model: `layers` squares stacked along z, each covering the whole view, drawn
    back to front so that every one of their pixels is shaded (one 64 x 64 view took 15 s
    on the CPU backend here, loading included)."""
    import trimesh

    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    z = np.linspace(-0.5, 0.5, layers)
    vertices = np.concatenate([np.column_stack([corners, np.full(4, zi)]) for zi in z])
    base = np.arange(layers)[:, None] * 4
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return path
