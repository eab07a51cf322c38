"""Camera matrices, OpenGL style (gluLookAt, gluPerspective), shared by both renderers.

All matrices are float64, 4 x 4, acting on column vectors: ``clip = P @ V @ [x, y, z, 1]``.
"""

from __future__ import annotations

import numpy as np


def look_at(eye, target, up) -> np.ndarray:
    """World-to-camera matrix: the camera at `eye` looks down its -z towards `target`.

    Camera x is ``normalize(forward x up)`` (the image's right), camera y the part of `up`
    orthogonal to the view direction (the image's up), as in gluLookAt.
    """
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = right, true_up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(scale_x: float, scale_y: float, near: float, far: float) -> np.ndarray:
    """Projection matrix with ``x_ndc = scale_x * x / -z`` and ``y_ndc = scale_y * y / -z``.

    For a vertical field of view, ``scale_y = 1 / tan(fov_y / 2)``; depth maps [near, far] to
    NDC [-1, 1] as glFrustum does.
    """
    p = np.zeros((4, 4))
    p[0, 0] = scale_x
    p[1, 1] = scale_y
    p[2, 2] = (far + near) / (near - far)
    p[2, 3] = 2.0 * far * near / (near - far)
    p[3, 2] = -1.0
    return p
