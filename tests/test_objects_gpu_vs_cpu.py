"""Scenes of several objects, textures, light kinds, two-sided materials and orthographic
cameras (docs/conventions.md sections 4, 9, 10): the GPU programs against the NumPy oracle
within section 6's bound, in every shading mode, and far from the origin (camera-relative
rendering)."""

from __future__ import annotations

import numpy as np
import pytest

import glphong

from support.agreement import SHADINGS, check_agreement
from support.objects import SCENES, far_away, open_surface


@pytest.mark.parametrize("shading", SHADINGS)
@pytest.mark.parametrize("name", sorted(SCENES))
def test_objects_gpu_matches_cpu(gpu_renderer, artifacts, name, shading):
    check_agreement(gpu_renderer, SCENES[name](), shading, artifacts, name)


@pytest.mark.parametrize("shading", SHADINGS)
@pytest.mark.parametrize("offset, radius", [(1e3, 1.0), (1e6, 1.0), (1e9, 1.0), (1e6, 0.01)])
def test_far_from_the_origin_gpu_matches_cpu(gpu_renderer, artifacts, offset, radius, shading):
    """An icosphere moved to 1e3, 1e6 and 1e9 (and a 0.01-radius one at 1e6): the same
    picture on both renderers, and the sphere is there (not blank, not lumpy)."""
    scene = far_away(offset, radius)
    check_agreement(gpu_renderer, scene, shading, artifacts, f"far_{offset:g}_{radius:g}")
    near = gpu_renderer.render(far_away(0.0, 1.0), shading)
    far = gpu_renderer.render(scene, shading)
    # The same sphere at the origin: the picture does not change with the offset.
    assert glphong.compare(far, near).frac_over(2 / 255) <= 0.005


def test_two_sided_lights_the_side_the_eye_sees(gpu_renderer):
    """From behind, a one-sided sheet lit from the camera's side is lit on its other side
    (dark here: ambient only where N.L <= 0); a two-sided one is lit where the eye sees it."""
    one = gpu_renderer.render(open_surface(False), "phong")
    two = gpu_renderer.render(open_surface(True), "phong")
    covered = np.any(two != 0, axis=2)
    assert covered.mean() > 0.2
    assert two[covered].mean() > 1.5 * one[covered].mean()


@pytest.mark.parametrize(
    "name",
    [
        "overlapping",
        "scaled_mirrored",
        "grazing_mirror",
        "open_two_sided",
        "orthographic",
        "instanced",
        "mixed_lights",
    ],
)
def test_objects_on_osmesa_match_cpu(osmesa_renderer, artifacts, name):
    """The same programs through the OSMesa fallback."""
    for shading in SHADINGS:
        check_agreement(osmesa_renderer, SCENES[name](), shading, artifacts, f"osmesa_{name}")
    check_agreement(osmesa_renderer, far_away(1e9), "phong", artifacts, "osmesa_far_1e9")
