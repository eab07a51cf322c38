"""The lighting formula (docs/conventions.md section 1) against hand-computed values, one case for
each of its branches, in every place it is evaluated: glphong.lighting (the oracle's formula),
glphong.course.light, the reference written out in tests/analytic.py, and the GPU.

GPU-against-CPU comparisons cannot see a mistake made in shaders/lighting.glsl and
glphong/lighting.py alike; these values are worked out by hand, so they can.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import glphong
from glphong import course
from glphong.compare import compare
from glphong.lighting import phong_lighting

from support.analytic import icosphere_mesh, phong_reference, raycast_sphere


class Lamp:
    """A light as the formula sees it: position and RGB intensity."""

    def __init__(self, position, intensity=(1.0, 1.0, 1.0)):
        self.position, self.intensity = position, intensity


def via_lighting(point, normal, colour, eye, lamps, ka, kd, ks, n, ambient):
    return phong_lighting(
        np.array([point], float),
        np.array([normal], float),
        np.array([colour], float),
        eye,
        lamps,
        ka,
        kd,
        ks,
        n,
        ambient,
    )[0]


def via_course(point, normal, colour, eye, lamps, ka, kd, ks, n, ambient):
    lights = [course.PointLight(lamp.position, lamp.intensity) for lamp in lamps]
    return course.light(point, normal, colour, eye, course.PhongMaterial(ka, kd, ks, n), lights, ambient)


def via_reference(point, normal, colour, eye, lamps, ka, kd, ks, n, ambient):
    return phong_reference([point], [normal], [colour], eye, lamps, ka, kd, ks, n, ambient)[0]


IMPLEMENTATIONS = {
    "glphong.lighting": via_lighting,
    "glphong.course.light": via_course,
    "tests/analytic.py": via_reference,
}

ORIGIN, UP = (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
WHITE, WARM = (1.0, 1.0, 1.0), (1.0, 0.5, 0.25)
# Each case: (point, normal, colour, eye, lamps, ka, kd, ks, n, ambient) and the value worked out
# by hand. ka * Ia = 0.1 * 0.5 = 0.05 throughout.
MAT = dict(ka=0.1, kd=0.5, ks=0.3)
AMB = (0.5, 0.5, 0.5)
HAND_CASES = {
    # No light: ambient only, c * ka * Ia.
    "ambient only": ((ORIGIN, UP, WARM, (0, 0, 5), [], *MAT.values(), 2.0, AMB), 0.05 * np.array(WARM)),
    # Lamp (0, 3, 4): L = (0, .6, .8), N.L = .8; R = (0, -.6, .8), V = +z, R.V = .8, .8^2 = .64.
    "diffuse and specular": (
        (ORIGIN, UP, WHITE, (0, 0, 5), [Lamp((0, 3, 4))], *MAT.values(), 2.0, AMB),
        [0.05 + 0.5 * 0.8 + 0.3 * 0.64] * 3,
    ),
    # The surface colour multiplies every term, and a coloured lamp weights its own terms.
    "colour and lamp colour": (
        (ORIGIN, UP, WARM, (0, 0, 5), [Lamp((0, 3, 4), (1.0, 0.0, 0.5))], *MAT.values(), 2.0, AMB),
        np.array(WARM) * (0.05 + np.array([1.0, 0.0, 0.5]) * (0.4 + 0.192)),
    ),
    # Two lamps add: the second at (4, 0, 3), N.L = .6, R = (-.8, 0, .6), R.V = .6.
    "two lamps": (
        (
            ORIGIN,
            UP,
            WHITE,
            (0, 0, 5),
            [Lamp((0, 3, 4), (1, 0, 0)), Lamp((4, 0, 3), (0, 0, 1))],
            *MAT.values(),
            2.0,
            AMB,
        ),
        [0.05 + 0.4 + 0.192, 0.05, 0.05 + 0.3 + 0.3 * 0.36],
    ),
    # N.L = .6 > 0 but R = (-.8, 0, .6) points away from V = +x: R.V = -.8 is clamped to 0
    # (the seed raised the negative to a fractional power: NaN).
    "lit, reflection away from the eye": (
        (ORIGIN, UP, WHITE, (5, 0, 0), [Lamp((4, 0, 3))], *MAT.values(), 0.5, AMB),
        [0.05 + 0.5 * 0.6] * 3,
    ),
    # n = 0 on a lit point: max(R.V, 0)^0 = 1 even where R.V < 0 (0^0 = 1), so S = 1.
    "lit, exponent 0": (
        (ORIGIN, UP, WHITE, (5, 0, 0), [Lamp((4, 0, 3))], *MAT.values(), 0.0, AMB),
        [0.05 + 0.5 * 0.6 + 0.3] * 3,
    ),
    # The guard: lit from behind (lamp below the plane, N.L = -.0995), seen at a grazing angle
    # from the other side, where R = (-.995, 0, -.0995) and V = (-.981, 0, .196) give
    # R.V = .956 > 0. Without the N.L > 0 guard the specular term would add .3 * .956^2.
    "back-lit, grazing, R.V > 0": (
        (ORIGIN, UP, WARM, (-5, 0, 1), [Lamp((5, 0, -0.5))], *MAT.values(), 2.0, AMB),
        0.05 * np.array(WARM),
    ),
    # The same with n = 0, where an unguarded S would be 1 whatever R.V is.
    "back-lit, grazing, exponent 0": (
        (ORIGIN, UP, WARM, (-5, 0, 1), [Lamp((5, 0, -0.5))], *MAT.values(), 0.0, AMB),
        0.05 * np.array(WARM),
    ),
    # The lamp in the tangent plane: N.L = 0 exactly, so neither diffuse nor (strict N.L > 0)
    # specular, although R = -L = (-1, 0, 0) and R.V = .981 > 0.
    "lamp in the tangent plane": (
        (ORIGIN, UP, WHITE, (-5, 0, 1), [Lamp((5, 0, 0))], *MAT.values(), 2.0, AMB),
        [0.05] * 3,
    ),
    # Lit from behind, seen along the normal (where the guard never matters): ambient only.
    "back-lit, eye on the normal": (
        (ORIGIN, UP, WHITE, (0, 0, 5), [Lamp((0, 0, -3))], *MAT.values(), 0.5, AMB),
        [0.05] * 3,
    ),
    # Each channel clamps at 1 on its own: 3 * (.5 + .3) + .05 = 2.45 in red and green, 0.05 blue.
    "clamped": (
        (ORIGIN, UP, WHITE, (0, 0, 5), [Lamp((0, 0, 4), (3, 3, 0))], *MAT.values(), 2.0, AMB),
        [1.0, 1.0, 0.05],
    ),
}


@pytest.mark.parametrize("where", IMPLEMENTATIONS)
@pytest.mark.parametrize("case", HAND_CASES)
def test_formula_matches_the_hand_computed_value(where, case):
    args, expected = HAND_CASES[case]
    value = IMPLEMENTATIONS[where](*args)
    assert np.all(np.isfinite(value))
    np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-12, err_msg=f"{case} in {where}")


def test_oracle_formula_matches_the_reference_on_random_points():
    """glphong.lighting against the reference written from the conventions, over random
    points, normals (unnormalised), eyes and lamps on both sides, and exponents 0, 0.5, 1, 37."""
    rng = np.random.default_rng(15)
    points = rng.normal(size=(4000, 3))
    normals = rng.normal(size=(4000, 3))
    colours = rng.uniform(size=(4000, 3))
    lamps = [Lamp(rng.normal(size=3) * 3, rng.uniform(size=3)) for _ in range(3)]
    eye = (0.3, -0.2, 4.0)
    for n in (0.0, 0.5, 1.0, 37.0):
        ours = phong_lighting(points, normals, colours, eye, lamps, 0.2, 0.6, 0.5, n, (0.3, 0.2, 0.1))
        ref = phong_reference(points, normals, colours, eye, lamps, 0.2, 0.6, 0.5, n, (0.3, 0.2, 0.1))
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12, err_msg=f"n = {n}")


# -- the guard on the GPU and in the oracle: a quad lit from behind, seen at a grazing angle ------

QUAD_COLOUR = WARM
QUAD_MATERIAL = glphong.Material(ka=0.2, kd=0.7, ks=0.9, shininess=4.0)
QUAD_AMBIENT = (0.5, 0.5, 0.5)
#: What every pixel of the back-lit quad must be: c * ka * Ia, worked out by hand.
QUAD_AMBIENT_ONLY = np.array([0.1, 0.05, 0.025])


def grazing_quad(lamp) -> glphong.Scene:
    """The 2 x 2 quad in the z = 0 plane (normal +z), seen from (-5, 0, 1) at a grazing angle
    of 9 to 14 degrees, lit by one white lamp at `lamp`."""
    verts = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    mesh = glphong.Mesh(verts, [(0, 1, 2), (0, 2, 3)], colors=[QUAD_COLOUR] * 4)
    camera = glphong.Camera((-5, 0, 1), (0, 0, 0), (0, 0, 1), fov_y=30, width=96, height=64)
    return glphong.Scene(
        mesh, camera, [glphong.PointLight(lamp)], QUAD_MATERIAL, ambient=QUAD_AMBIENT, background=(0, 0, 0)
    )


def quad_pixels(image: np.ndarray) -> np.ndarray:
    drawn = np.any(image > 0.5 / 255, axis=2)
    assert drawn.sum() > 300, f"the quad covers only {drawn.sum()} pixels"
    return image[drawn]


def render_quad(renderer, lamp, shading):
    scene = grazing_quad(lamp)
    if renderer == "cpu":
        return glphong.render(scene, shading=shading, backend="cpu")
    return renderer.render(scene, shading)


@pytest.fixture(params=["gpu", "cpu"])
def quad_renderer(request):
    return request.getfixturevalue("gpu_renderer") if request.param == "gpu" else "cpu"


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_quad_lit_from_behind_at_a_grazing_angle_gets_ambient_only(quad_renderer, shading):
    pixels = quad_pixels(render_quad(quad_renderer, (5, 0, -0.5), shading))
    # 8-bit readback on the GPU: within half a step of the hand value, plus float rounding.
    error = np.abs(pixels - QUAD_AMBIENT_ONLY).max()
    assert error <= 0.6 / 255, f"{shading}: up to {error * 255:.1f}/255 off ambient only"


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_quad_lit_from_the_front_at_a_grazing_angle_is_lit(quad_renderer, shading):
    """The control: the lamp mirrored above the plane lights the same pixels, far above
    ambient (so the test above sees the lamp's terms where there are any)."""
    pixels = quad_pixels(render_quad(quad_renderer, (5, 0, 0.5), shading))
    assert np.all(pixels[:, 0] > QUAD_AMBIENT_ONLY[0] + 10 / 255)


# -- a rim-lit sphere against the analytic reference -----------------------------------------------


def rim_lit_sphere() -> glphong.Scene:
    """A sphere with a key light in front and a rim light behind it: where the rim light
    grazes the silhouette from behind, R.V > 0 while N.L < 0."""
    mesh = icosphere_mesh(4)
    camera = glphong.Camera((0.0, 0.0, 3.2), (0, 0, 0), (0, 1, 0), fov_y=45, width=128, height=128)
    lights = (
        glphong.PointLight((2.0, 2.0, 3.0), (0.6, 0.6, 0.6)),
        glphong.PointLight((-1.5, 0.5, -4.0), (1.0, 1.0, 1.0)),
    )
    material = glphong.Material(ka=0.2, kd=0.5, ks=0.8, shininess=4.0, color=(0.9, 0.8, 0.7))
    return glphong.Scene(mesh, camera, lights, material, ambient=(0.2, 0.2, 0.2))


@pytest.mark.parametrize("backend", ["gpu", "cpu"])
def test_rim_lit_sphere_matches_the_analytic_reference(request, backend, artifacts):
    scene = rim_lit_sphere()
    if backend == "gpu":
        image = request.getfixturevalue("gpu_renderer").render(scene, "phong")
    else:
        image = glphong.render(scene, shading="phong", backend="cpu")
    reference, hit = raycast_sphere(scene, (0, 0, 0), 1.0)
    # Away from the silhouette, where the icosphere and the true sphere cover the same pixels.
    radius_px = 64 / math.tan(math.radians(22.5)) / math.sqrt(3.2**2 - 1)
    j, i = np.meshgrid(np.arange(128) + 0.5 - 64, np.arange(128) + 0.5 - 64)
    inner = hit & (np.hypot(i, j) < radius_px - 3)
    diff = compare(image, reference, mask=inner)
    worst = np.abs(image - reference)[inner].max()
    if worst > 3 / 255:
        glphong.save_png(
            np.concatenate([image, reference, diff.heatmap()], 1), artifacts / f"rim_lit_sphere_{backend}.png"
        )
    assert worst <= 3 / 255, diff.summary()
