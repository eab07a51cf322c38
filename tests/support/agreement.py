"""The three shading modes, and the check that a GPU renderer agrees with the NumPy oracle
(docs/conventions.md section 6): at least 99.5% of pixels within 2/255, a failing scene writing
GPU | CPU | heat map into the `artifacts` folder."""

from __future__ import annotations

import numpy as np
import pytest

import glphong
from glphong.compare import side_by_side

SHADINGS = ("phong", "gouraud", "flat")
TOL = 2 / 255
MAX_FRAC = 0.005


def check_agreement(gpu_renderer, scene, shading, artifacts, name):
    gpu = gpu_renderer.render(scene, shading)
    cpu = glphong.render(scene, shading, backend="cpu")
    assert cpu.shape == gpu.shape == (scene.camera.height, scene.camera.width, 3)
    assert cpu.dtype == np.float32 and cpu.min() >= 0 and cpu.max() <= 1
    diff = glphong.compare(gpu, cpu)
    frac = diff.frac_over(TOL)
    if frac > MAX_FRAC:
        path = artifacts / f"{name}-{shading}.png"
        glphong.save_png(side_by_side(gpu, cpu, diff), path)
        pytest.fail(
            f"{name} {shading}: {100 * frac:.3f}% of pixels differ by more than 2/255 "
            f"({diff.summary()}); picture: {path}"
        )
    # The surface must actually be there: a scene that renders background only proves nothing.
    background = np.all(np.abs(cpu - np.asarray(scene.background, np.float32)) < 1e-6, axis=2)
    assert background.mean() < 0.95, f"{name}: the surface covers under 5% of the image"
    return diff
