"""The Phong reflection model in NumPy: the oracle's twin of ``shaders/lighting.glsl``.

Formula (CONVENTIONS 1, after the seed report, with its defects fixed), per colour channel::

    I = clamp(c * (ka*Ia + sum_i Ii * (kd*max(N.Li, 0) + ks*S_i)), 0, 1)
    S_i = max(Ri.V, 0)^n if N.Li > 0 else 0,   Ri = 2 (N.Li) N - Li

The GLSL include and this function are the only two places the formula lives; the tests hold
them together.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)


def phong_lighting(points: np.ndarray, normals: np.ndarray, colors: np.ndarray, eye,
                   lights: Sequence, ka: float, kd: float, ks: float, shininess: float,
                   ambient) -> np.ndarray:
    """Lit colour at each point, (P, 3) float64 in [0, 1].

    points: (P, 3) world positions of the points lit; normals: (P, 3) normals (renormalised
    here); colors: (P, 3) surface colours; eye: (3,) camera position; lights: objects with
    `position` and `intensity` (3-vectors); ka, kd, ks, shininess: the material; ambient:
    (3,) RGB ambient intensity.
    """
    points = np.asarray(points, dtype=np.float64)
    n = _unit(np.asarray(normals, dtype=np.float64))
    view = _unit(np.asarray(eye, dtype=np.float64) - points)
    total = np.broadcast_to(ka * np.asarray(ambient, dtype=np.float64), points.shape).copy()
    for light in lights:  # a handful of lights; each step is vectorised over all points
        to_light = _unit(np.asarray(light.position, dtype=np.float64) - points)
        n_dot_l = np.einsum("ij,ij->i", n, to_light)
        diffuse = kd * np.maximum(n_dot_l, 0.0)
        reflected = 2.0 * n_dot_l[:, None] * n - to_light
        r_dot_v = np.maximum(np.einsum("ij,ij->i", reflected, view), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            # 0^0 is 1 here, as in GLSL's pow for n = 0 with a lit point.
            specular = np.where(n_dot_l > 0.0, ks * np.power(r_dot_v, shininess), 0.0)
        total += (diffuse + specular)[:, None] * np.asarray(light.intensity, dtype=np.float64)
    return np.clip(np.asarray(colors, dtype=np.float64) * total, 0.0, 1.0)
