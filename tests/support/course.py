"""A small scene in the course's ``.npy`` layout (docs/conventions.md section 7)."""

from __future__ import annotations

import numpy as np


def small_course_dict():
    import trimesh

    sphere = trimesh.creation.icosphere(2, radius=100.0)
    v = np.asarray(sphere.vertices).T.astype(np.float32)
    return {
        "verts": v,
        "vertex_colors": np.full_like(v, 0.7),
        "face_indices": np.asarray(sphere.faces).T,
        "cam_eye": np.array([0, 0, 1000.0]),
        "cam_up": np.array([0, 1, 0.0]),
        "cam_lookat": np.zeros(3),
        "ka": 0.1,
        "kd": 0.8,
        "ks": 1.0,
        "n": 1,
        "light_positions": np.array([[0, 500.0, 500], [300, 0, 300]]),
        "light_intensities": np.array([[1, 1, 1.0], [1, 0, 0]]),
        "Ia": np.array([0.2, 0.2, 0.2]),
        "M": 120,
        "N": 160,
        "W": 16,
        "H": 12,
        "bg_color": np.array([1, 1, 1.0]),
        "focal": 70.0,
    }
