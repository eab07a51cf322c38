"""Multisampling on the CPU: the oracle's answer to ``Renderer(samples=N)`` on the GPU.

A multisampled GL frame tests coverage and depth at N points inside each pixel and averages
the N results. The oracle renders the frame once per sample point, each shifted by that
point's offset from the pixel centre (`viewport`'s offset), and averages. Two differences
remain, both sub-pixel: GL shades a fragment once at the pixel centre and copies it to the
samples it covers, the oracle shades at each sample; GL averages 8-bit samples, the oracle
floats.

The sample points are llvmpipe's, measured with ``gl_SamplePosition`` in a 4x multisampled
framebuffer (the standard 4x pattern of Direct3D and Vulkan, which most GPUs use too). Other
counts are not reproduced: llvmpipe's 2x is a subset of its 4x buffer, not a 2x pattern.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidValueError
from ..scene import Scene
from .render import render_cpu

#: Sample positions inside a pixel, GL window coordinates: (x right, y up) from the pixel's
#: bottom-left corner, in sample order.
SAMPLE_POSITIONS: dict[int, tuple[tuple[float, float], ...]] = {
    1: ((0.5, 0.5),),
    4: ((0.375, 0.125), (0.875, 0.375), (0.125, 0.625), (0.625, 0.875)),
}


def sample_offsets(samples: int) -> np.ndarray:
    """(samples, 2) offsets from the pixel centre in the oracle's window axes (x right, y
    down), for the sample counts in `SAMPLE_POSITIONS`."""
    if samples not in SAMPLE_POSITIONS:
        counts = " or ".join(map(str, SAMPLE_POSITIONS))
        raise InvalidValueError(f"samples: the CPU renderer reproduces {counts} samples a pixel (the "
                                f"GPU's sample pattern), got {samples}")
    pos = np.array(SAMPLE_POSITIONS[samples])
    return np.stack([pos[:, 0] - 0.5, 0.5 - pos[:, 1]], axis=1)  # GL's y up -> picture's y down


def render_cpu_multisample(scene: Scene, shading: str = "phong", samples: int = 4) -> np.ndarray:
    """`render_cpu` with `samples` samples a pixel at the GPU's sample points, averaged:
    (height, width, 3) float32 in [0, 1]. samples=1 is `render_cpu` itself."""
    offsets = sample_offsets(samples)
    if samples == 1:
        return render_cpu(scene, shading)
    total = np.zeros((scene.camera.height, scene.camera.width, 3))
    for dx, dy in offsets:
        total += render_cpu(scene, shading, offset=(float(dx), float(dy)))
    return (total / samples).astype(np.float32)
