"""Camera and model matrices, OpenGL style (gluLookAt, gluPerspective, glOrtho, glTranslate,
glRotate, glScale), shared by both renderers.

All matrices are float64, 4 x 4, acting on column vectors: ``clip = P @ V @ [x, y, z, 1]``.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidValueError


def look_at(eye, target, up) -> np.ndarray:
    """World-to-camera matrix: the camera at `eye` looks down its -z towards `target`.

    Camera x is ``normalize(forward x up)`` (the image's right), camera y the part of `up`
    orthogonal to the view direction (the image's up), as in gluLookAt.
    """
    # Python floats: NumPy's cross and norm cost more than the arithmetic for 3-vectors, and
    # this runs for every frame.
    ex, ey, ez = (float(v) for v in np.asarray(eye, dtype=np.float64).reshape(3))
    tx, ty, tz = (float(v) for v in np.asarray(target, dtype=np.float64).reshape(3))
    ux, uy, uz = (float(v) for v in np.asarray(up, dtype=np.float64).reshape(3))
    fx, fy, fz = tx - ex, ty - ey, tz - ez
    length = math.sqrt(fx * fx + fy * fy + fz * fz)
    fx, fy, fz = fx / length, fy / length, fz / length
    rx, ry, rz = fy * uz - fz * uy, fz * ux - fx * uz, fx * uy - fy * ux
    length = math.sqrt(rx * rx + ry * ry + rz * rz)
    rx, ry, rz = rx / length, ry / length, rz / length
    vx, vy, vz = ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx
    return np.array(
        [
            [rx, ry, rz, -(rx * ex + ry * ey + rz * ez)],
            [vx, vy, vz, -(vx * ex + vy * ey + vz * ez)],
            [-fx, -fy, -fz, fx * ex + fy * ey + fz * ez],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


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


def orthographic(half_width: float, half_height: float, near: float, far: float) -> np.ndarray:
    """Projection matrix with ``x_ndc = x / half_width``, ``y_ndc = y / half_height`` (rays
    parallel to the viewing axis, glOrtho); depth maps [near, far] to NDC [-1, 1]."""
    p = np.zeros((4, 4))
    p[0, 0] = 1.0 / half_width
    p[1, 1] = 1.0 / half_height
    p[2, 2] = -2.0 / (far - near)
    p[2, 3] = -(far + near) / (far - near)
    p[3, 3] = 1.0
    return p


# -- model transforms (4 x 4 float64, compose with @: translate(...) @ rotate(...) @ scale(...)) --


def translate(x, y: float | None = None, z: float | None = None) -> np.ndarray:
    """Translation by (x, y, z); `translate(v)` takes a 3-vector."""
    v = np.asarray(x, dtype=np.float64).reshape(-1) if y is None else np.array([x, y, z], np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InvalidValueError(f"translate: expected three finite numbers, got {v.tolist()}")
    m = np.eye(4)
    m[:3, 3] = v
    return m


def rotate(angle_deg: float, axis=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Rotation by `angle_deg` degrees about `axis` (right-handed: counter-clockwise seen from
    the axis' tip looking back at the origin), as glRotate."""
    a = np.asarray(axis, dtype=np.float64).reshape(-1)
    length = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if a.shape != (3,) or not np.isfinite(length) or length == 0 or not np.isfinite(angle_deg):
        raise InvalidValueError(
            f"rotate: expected a finite angle and a non-zero 3-vector axis, "
            f"got angle {angle_deg!r} and axis {a.tolist()}"
        )
    x, y, z = a / length
    t = np.radians(float(angle_deg))
    c, s = np.cos(t), np.sin(t)
    k = 1.0 - c
    m = np.eye(4)
    m[:3, :3] = [
        [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
        [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
        [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
    ]
    return m


def scale(sx, sy: float | None = None, sz: float | None = None) -> np.ndarray:
    """Scale by `sx` on every axis, or by (sx, sy, sz)."""
    if sy is None and sz is None:
        sy = sz = sx
    v = np.array([sx, sy, sz], dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise InvalidValueError(f"scale: expected finite factors, got {v.tolist()}")
    return np.diag([*v, 1.0])
