"""Spot lights (docs/conventions.md sections 9 and 13): the cone's falloff by hand on both
renderers and in the oracle's formula, the cone's edge where the formula puts it, GPU against
the oracle on a spot-lit floor and sphere, camera-fixed spots, and the checks of the values."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import glphong
from glphong.cpu import render_cpu
from glphong.lighting import phong_lighting, spot_factor
from glphong.transforms import translate

from support.analytic import icosphere_mesh
from support.objects import grid_mesh

WHITE = glphong.Material(ka=0.0, kd=1.0, ks=0.0, color=(1, 1, 1))


def _render(backend, gpu_renderer, scene, shading="phong"):
    return render_cpu(scene, shading) if backend == "cpu" else gpu_renderer.render(scene, shading)


def _plane_under_spot(spot, width=41, height_world=4.1):
    """The plane z = 0 (normal +z, white, kd = 1) seen straight down by an orthographic camera:
    pixel (20 - round(y / 0.1), 20 + round(x / 0.1)) has its centre at the world point (x, y, 0)."""
    cam = glphong.Camera(
        (0, 0, 5),
        (0, 0, 0),
        (0, 1, 0),
        projection="orthographic",
        height_world=height_world,
        width=width,
        height=width,
    )
    return glphong.Scene(grid_mesh(16, 8.0), cam, (spot,), WHITE, ambient=(0, 0, 0))


# -- by hand ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
@pytest.mark.parametrize("shading", ["phong", "flat"])
def test_spot_falloff_by_hand_inside_between_and_outside_the_cones(backend, shading, gpu_renderer):
    """A spot 1 above the plane shining straight down, cones 20 and 40 degrees, kd = 1, so the
    value at (x, 0, 0) is N.L * s^2 with N.L = cos t = 1 / sqrt(1 + x^2):
    x = 0.2: t = 11.3 degrees, inside the inner cone: s = 1, 1 / sqrt(1.04) = 0.98058;
    x = 0.6: t = 30.96 degrees, between: cos t = 0.857493, s = (0.857493 - cos 40 = 0.766044) /
    (cos 20 = 0.939693 - 0.766044) = 0.526629, so 0.857493 * 0.277338 = 0.237815;
    x = 1.0: t = 45 degrees, outside the outer cone: 0."""
    spot = glphong.SpotLight((0, 0, 1), (0, 0, -1), (1, 1, 1), inner_cone=20, outer_cone=40)
    img = _render(backend, gpu_renderer, _plane_under_spot(spot), shading)
    for x, want in ((0.2, 0.98058), (0.6, 0.237815), (1.0, 0.0), (-0.6, 0.237815)):
        got = img[20, 20 + round(x / 0.1)]
        assert np.allclose(got, want, atol=1 / 255), (x, got, want)


def test_spot_factor_is_one_inside_the_inner_cone_and_zero_from_the_outer_cone_on():
    """The formula's ends (section 13): s = 1 for t <= inner, 0 for t >= outer, (between) the
    square of the linear ramp in cos t."""
    spot = glphong.SpotLight((0, 0, 0), (0, 0, -1), inner_cone=10, outer_cone=30)
    t = np.radians([0, 5, 10, 20, 30, 30.001, 60, 120, 180])
    # The unit vectors from points at angle t off the axis back to the light.
    to_light = -np.stack([np.sin(t), np.zeros_like(t), -np.cos(t)], 1)
    s = spot_factor(spot, to_light)
    ramp = (np.cos(np.radians(20)) - np.cos(np.radians(30))) / (
        np.cos(np.radians(10)) - np.cos(np.radians(30))
    )
    assert np.allclose(s, [1, 1, 1, ramp**2, 0, 0, 0, 0, 0], atol=1e-12)


def test_the_oracle_lights_a_spot_as_a_point_light_times_its_cone():
    """glphong.lighting with a spot light equals the same point light scaled by s, with
    attenuation and the specular term too (the cone scales every term of the light)."""
    rng = np.random.default_rng(3)
    points = rng.uniform(-1, 1, (200, 3)) * [2, 2, 0]
    normals = np.tile([0.0, 0.0, 1.0], (200, 1))
    colors = rng.uniform(0.2, 1, (200, 3))
    spot = glphong.SpotLight((0.3, 0, 1.5), (0.2, 0, -1), (0.9, 0.8, 0.7), 15, 35, attenuation=(1, 0.2, 0.1))
    point = glphong.PointLight(spot.position, spot.intensity, spot.attenuation)
    args = ((0, 0, 3), 0.0, 0.7, 0.5, 20.0, (0, 0, 0))
    to_light = spot.position - points
    to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
    s = spot_factor(spot, to_light)
    assert 0 < (s == 0).sum() < 200 and 0 < (s == 1).sum() < 200 and ((s > 0) & (s < 1)).any()
    lit = phong_lighting(points, normals, np.ones((200, 3)), args[0], [spot], *args[1:])
    unlit = phong_lighting(points, normals, np.ones((200, 3)), args[0], [point], *args[1:])
    assert np.allclose(lit, unlit * s[:, None], atol=1e-12)
    assert phong_lighting(points, normals, colors, args[0], [spot], *args[1:]).shape == (200, 3)


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_the_cone_edge_is_where_the_formula_puts_it(backend, gpu_renderer):
    """On the plane 1 below a spot of outer cone 35 degrees (inner 25), the lit disc ends at
    radius tan 35 = 0.7002: every pixel whose centre lies at t >= 35 degrees is black, every
    one where the formula gives more than 2/255 is lit, and inside the inner cone the value is
    N.L alone."""
    spot = glphong.SpotLight((0, 0, 1), (0, 0, -1), (1, 1, 1), inner_cone=25, outer_cone=35)
    img = _render(backend, gpu_renderer, _plane_under_spot(spot, width=81, height_world=4.05))
    centres = (np.arange(81) + 0.5) * 0.05 - 2.025
    x, y = np.meshgrid(centres, -centres)
    r = np.hypot(x, y)
    t = np.degrees(np.arctan(r))
    cos_t = np.cos(np.radians(t))
    s = np.clip((cos_t - np.cos(np.radians(35))) / (np.cos(np.radians(25)) - np.cos(np.radians(35))), 0, 1)
    want = cos_t * s**2
    value = img[..., 0]
    assert np.all(value[t >= 35] == 0)
    assert np.all(value[want > 2 / 255] > 0)
    assert np.allclose(value[t <= 25], cos_t[t <= 25], atol=1 / 255)
    assert np.abs(value - want).max() <= 1 / 255
    lit_radius = r[value > 0].max()
    assert np.tan(np.radians(35)) - 0.1 < lit_radius < np.tan(np.radians(35))


# -- GPU against the oracle -----------------------------------------------------------------------


def _floor_and_sphere(width=200, height=160, camera_spot=False):
    floor = glphong.Object(
        grid_mesh(24, 6.0),
        glphong.Material(ka=0.1, kd=0.8, ks=0.3, shininess=20),
        transform=glphong.transforms.rotate(-90, (1, 0, 0)),
    )
    sphere = glphong.Object(
        icosphere_mesh(3, 0.7),
        glphong.Material(ka=0.1, kd=0.7, ks=0.6, shininess=40, color=(0.9, 0.5, 0.3)),
        transform=translate(0.3, 0.7, -0.2),
    )
    lights = [
        glphong.SpotLight((1.5, 3, 1), (-0.5, -1, -0.4), (1, 0.9, 0.7), inner_cone=12, outer_cone=28),
        glphong.DirectionalLight((0.3, -1, -0.2), (0.1, 0.1, 0.15)),
        glphong.SpotLight((-2, 2, 2), (1, -0.8, -0.9), (0.4, 0.5, 0.9), 5, 20, attenuation=(0.5, 0.1, 0.05)),
        glphong.PointLight((-1, 2, -2), (0.2, 0.2, 0.2)),
    ]
    if camera_spot:  # a head lamp: at the eye, along the view
        lights.append(glphong.SpotLight((0, 0, 0), (0, 0, -1), (0.5, 0.5, 0.5), 3, 8, space="camera"))
    cam = glphong.Camera((0.5, 3.5, 5), (0, 0.3, 0), fov_y=45, width=width, height=height)
    return glphong.Scene([floor, sphere], cam, lights, ambient=(0.2, 0.2, 0.2), background=(0.05, 0.05, 0.1))


@pytest.mark.parametrize("camera_spot", [False, True])
@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_gpu_matches_the_oracle_on_a_spot_lit_floor_and_sphere(gpu_renderer, artifacts, shading, camera_spot):
    scene = _floor_and_sphere(camera_spot=camera_spot)
    gpu = gpu_renderer.render(scene, shading)
    cpu = render_cpu(scene, shading)
    diff = glphong.compare(gpu, cpu)
    if diff.frac_over(2 / 255) > 0.005:
        from glphong.compare import side_by_side

        path = artifacts / f"spot-{shading}-{camera_spot}.png"
        glphong.save_png(side_by_side(gpu, cpu, diff), path)
        pytest.fail(f"spot {shading}: {diff.summary()}; picture: {path}")
    # The spots light something: without them the picture is darker where their cones fall.
    unlit = render_cpu(dataclasses.replace(scene, lights=scene.lights[1::2]), shading)
    assert (cpu.sum(2) - unlit.sum(2) > 0.1).mean() > 0.03


def test_a_camera_fixed_spot_follows_the_camera():
    """space="camera": position and direction in the camera's frame, turned into the world's."""
    scene = _floor_and_sphere(camera_spot=True)
    head = scene.world_lights()[-1]
    assert isinstance(head, glphong.SpotLight) and head.space == "world"
    assert np.allclose(head.position, scene.camera.eye)
    assert np.allclose(head.direction, scene.camera.forward)
    assert (head.inner_cone, head.outer_cone) == (3, 8)


# -- the values -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            {"inner_cone": 30, "outer_cone": 30},
            "inner_cone: expected less than outer_cone (30 degrees), got 30",
        ),
        (
            {"inner_cone": 40, "outer_cone": 30},
            "inner_cone: expected less than outer_cone (30 degrees), got 40",
        ),
        ({"outer_cone": 91}, "outer_cone: expected a value <= 90, got 91"),
        ({"inner_cone": -1}, "inner_cone: expected a value >= 0, got -1"),
        ({"direction": (0, 0, 0)}, "light direction: expected a non-zero vector, got (0, 0, 0)"),
        ({"attenuation": (0, 0, 0)}, "light attenuation: expected (c, l, q) >= 0, not all 0"),
        ({"space": "screen"}, "light space"),
        ({"range": 0}, "light range: expected a value > 0, got 0"),
        ({"range": float("inf")}, "light range: expected a finite number"),
    ],
)
def test_spot_light_values_are_checked(kwargs, message):
    args = {"position": (0, 1, 0), "direction": (0, -1, 0), **kwargs}
    with pytest.raises(glphong.InvalidValueError) as info:
        glphong.SpotLight(**args)
    assert message in str(info.value)


def test_spot_light_defaults_follow_gltf_and_compare_by_value():
    spot = glphong.SpotLight((0, 1, 0), (0, -2, 0))
    assert (spot.inner_cone, spot.outer_cone) == (0.0, 45.0)
    assert np.allclose(spot.direction, (0, -1, 0)) and np.allclose(spot.attenuation, (1, 0, 0))
    assert spot == glphong.SpotLight((0, 1, 0), (0, -1, 0), 1.0)
    assert spot != glphong.SpotLight((0, 1, 0), (0, -1, 0), 1.0, outer_cone=40)
    assert glphong.Scene(grid_mesh(2), glphong.Camera((0, 0, 3), (0, 0, 0)), spot).lights == (spot,)


# -- scene files ------------------------------------------------------------------------------------


def _scene_file(tmp_path, lights: str):
    import trimesh

    trimesh.creation.box().export(tmp_path / "box.ply")
    path = tmp_path / "scene.toml"
    path.write_text(f'mesh = "box.ply"\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\n{lights}')
    return path


def test_a_scene_file_reads_a_spot_light_and_an_export_writes_it_back(tmp_path):
    from glphong.tweak.export import scene_toml

    path = _scene_file(
        tmp_path,
        '[[lights]]\ntype = "spot"\nposition = [0, 3, 0]\ndirection = [0, -1, 0]\n'
        "inner_cone = 10\nouter_cone = 25.5\nintensity = [1, 0.5, 0.25]\nattenuation = [1, 0, 0.1]\n"
        "range = 8\n"
        '[[lights]]\ntype = "spot"\nposition = [1, 1, 1]\ndirection = [-1, -1, -1]\nspace = "camera"\n',
    )
    first, second = glphong.load_scene(path).lights
    assert first == glphong.SpotLight((0, 3, 0), (0, -1, 0), (1, 0.5, 0.25), 10, 25.5, (1, 0, 0.1), range=8)
    assert second == glphong.SpotLight((1, 1, 1), (-1, -1, -1), space="camera")  # glTF's cones, 0 and 45
    scene = glphong.load_scene(path)
    text = scene_toml(scene, "phong", "box.ply")
    (tmp_path / "again.toml").write_text(text)
    assert glphong.load_scene(tmp_path / "again.toml").lights == scene.lights


@pytest.mark.parametrize(
    "table, message",
    [
        ('type = "spot"\ndirection = [0, -1, 0]', "lights[0].position: missing; expected 3 numbers"),
        ('type = "spot"\nposition = [0, 1, 0]', "lights[0].direction: missing; expected 3 numbers"),
        (
            'type = "spot"\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\ninner_cone = 50',
            "lights[0].inner_cone: expected less than outer_cone (45 degrees), got 50",
        ),
        (
            'type = "spot"\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\nouter_cone = 100',
            "lights[0].outer_cone: expected a value <= 90, got 100",
        ),
        (
            'type = "spot"\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\nouter_cone = "wide"',
            "lights[0].outer_cone: expected a number",
        ),
        (
            'type = "spot"\nposition = [0, 1, 0]\ndirection = [0, 0, 0]',
            "lights[0].direction: expected a non-zero vector",
        ),
        ("position = [0, 1, 0]\nrange = 0", "lights[0].range: expected a value > 0, got 0"),
        (
            'type = "directional"\ndirection = [0, -1, 0]\nrange = 3',
            "lights[0].range: applies to a point or spot light",
        ),
        (
            "position = [0, 1, 0]\nouter_cone = 30",
            "lights[0].outer_cone: applies to a spot light, this one is type = 'point'",
        ),
        (
            'type = "lamp"\nposition = [0, 1, 0]',
            "lights[0].type: expected one of 'point', 'directional', 'spot'",
        ),
    ],
)
def test_a_scene_files_spot_light_mistakes_are_named(tmp_path, table, message):
    path = _scene_file(tmp_path, f"[[lights]]\n{table}\n")
    with pytest.raises(glphong.GlphongError) as info:
        glphong.load_scene(path)
    assert message in str(info.value)


def test_the_conventions_page_spot_light_example_loads(tmp_path):
    """docs/conventions.md section 13's [[lights]] table is a spot light as the page says."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "conventions.md").read_text()
    section = text[text.index("## 13. Spot lights") :]
    table = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    (spot,) = glphong.load_scene(_scene_file(tmp_path, table)).lights
    assert spot == glphong.SpotLight((0, 3, 0), (0, -1, 0), 1.0, 15, 30, (1, 0, 0.1))


def test_a_batch_takes_world_spot_lights_and_records_their_cones():
    """A batch's lights decide its frames, so batch.json records a spot's cones with it."""
    from glphong.batch.engine import _world_lights
    from glphong.batch.settings import _light_record

    spot = glphong.SpotLight((0, 3, 0), (0, -1, 0), 1.0, 15, 30)
    assert _world_lights("lights (--light)", [spot]) == (spot,)
    with pytest.raises(glphong.InvalidValueError, match="expected a world-space PointLight, SpotLight"):
        _world_lights("lights (--light)", [dataclasses.replace(spot, space="camera")])
    record = _light_record(spot)
    assert record["spot"] == [0, 3, 0] and record["cones"] == [15, 30] and record["direction"] == [0, -1, 0]
