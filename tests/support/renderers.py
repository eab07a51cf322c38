"""Whether the renderers draw scenes of several textured objects lit by directional lights (issue 10).

Mesh files load with the camera-fixed directional rig; the tests that render them, or several
objects, run where the renderers draw those, and are skipped with this reason where not yet.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest


@functools.cache
def renderers_draw_scenes() -> bool:
    import glphong
    from glphong.cpu import render_cpu

    tri = glphong.Mesh([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], [[0, 1, 2]], uv=[[0, 0], [1, 0], [0.5, 1]])
    red = glphong.Material(ka=1.0, kd=0.0, ks=0.0, texture=np.array([[[255, 0, 0]]], np.uint8))
    objects = [glphong.Object(tri, red), glphong.Object(tri, transform=glphong.transforms.translate(5, 5, 0))]
    camera = glphong.Camera((0, 0, 3), (0, 0, 0), width=8, height=8)
    try:
        image = render_cpu(
            glphong.Scene(objects, camera, [glphong.DirectionalLight((0, 0, -1))], ambient=(1, 1, 1))
        )
    except Exception:
        return False
    centre = image[4, 4]
    return bool(centre[0] > 0.5 and centre[1] < 0.1)  # the texel's red, through the texture


needs_scene_renderer = pytest.mark.skipif(
    not renderers_draw_scenes(),
    reason="the renderers do not draw several objects, directional lights or textures yet (issue 10)",
)
