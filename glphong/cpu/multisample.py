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

from collections.abc import Sequence

import numpy as np

from ..errors import InvalidValueError
from ..frames import Frame, parse_outputs
from ..scene import Scene
from .render import render_cpu

#: Sample positions inside a pixel, GL window coordinates: (x right, y along GL's rows) from
#: the pixel's corner at GL's (0, 0), in sample order.
SAMPLE_POSITIONS: dict[int, tuple[tuple[float, float], ...]] = {
    1: ((0.5, 0.5),),
    4: ((0.375, 0.125), (0.875, 0.375), (0.125, 0.625), (0.625, 0.875)),
}


def sample_offsets(samples: int) -> np.ndarray:
    """(samples, 2) offsets from the pixel centre in the oracle's window axes (x right, y
    down), for the sample counts in `SAMPLE_POSITIONS`."""
    if samples not in SAMPLE_POSITIONS:
        counts = " or ".join(map(str, SAMPLE_POSITIONS))
        raise InvalidValueError(
            f"samples: the CPU renderer reproduces {counts} samples a pixel (the "
            f"GPU's sample pattern), got {samples}"
        )
    pos = np.array(SAMPLE_POSITIONS[samples])
    # The GPU renderer's first row is the picture's top row (its clip space is flipped): GL's
    # window y runs down the picture, as the oracle's does.
    return np.stack([pos[:, 0] - 0.5, pos[:, 1] - 0.5], axis=1)


def render_cpu_multisample(
    scene: Scene, shading: str = "phong", samples: int = 4, outputs: Sequence[str] | None = None
):
    """`render_cpu` with `samples` samples a pixel at the GPU's sample points, averaged:
    (height, width, 3) float32 in [0, 1]; with `outputs`, a `glphong.Frame` whose colour and
    alpha are averaged over the samples and whose depth, normal and object id are sample 0's,
    as the GPU resolves them (never an average of two surfaces). samples=1 is `render_cpu`."""
    offsets = sample_offsets(samples)
    if samples == 1:
        return render_cpu(scene, shading, outputs)
    names = None if outputs is None else parse_outputs(outputs)
    averaged = [n for n in (names or ("color",)) if n in ("color", "alpha")]
    first = None
    totals: dict = {}
    for i, (dx, dy) in enumerate(offsets):
        wanted = names if i == 0 and names is not None else tuple(averaged) or ("color",)
        frame = render_cpu(scene, shading, wanted, offset=(float(dx), float(dy)))
        if i == 0:
            first = frame
        for name in averaged:
            totals[name] = totals.get(name, 0.0) + np.asarray(frame[name], dtype=np.float64)
    means = {name: (total / samples).astype(np.float32) for name, total in totals.items()}
    if names is None:
        return means["color"]
    assert first is not None
    return Frame({name: means.get(name, first[name]) for name in names})
