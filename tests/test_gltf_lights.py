"""The lights of glTF files, KHR_lights_punctual (docs/conventions.md section 13): point, spot and
directional lights on nodes, placed by the node tree (a spot and a directional light shine along
the node's -Z), colour times intensity, inverse-square falloff and the range window, in both
renderers; a file with lights is lit by them alone; unknown types are a one-line warning."""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import warnings

import numpy as np
import pytest

import glphong
from glphong.cpu import render_cpu


def _quaternion(axis, degrees):
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    half = math.radians(degrees) / 2
    return [*(axis * math.sin(half)).tolist(), math.cos(half)]


def _floor_gltf(path, light_nodes, lights, extra_nodes=()):
    """A .gltf of a 10 x 10 floor in the plane y = 0 (normal +y) as node 0, then `light_nodes`
    (node dicts; their indices follow from 1), the lights in KHR_lights_punctual."""
    positions = np.array([[-5, 0, -5], [5, 0, -5], [5, 0, 5], [-5, 0, 5]], np.float32)
    normals = np.tile(np.array([0, 1, 0], np.float32), (4, 1))
    indices = np.array([0, 2, 1, 0, 3, 2], np.uint16)
    data = positions.tobytes() + normals.tobytes() + indices.tobytes()
    nodes = [{"mesh": 0, "name": "floor"}, *light_nodes, *extra_nodes]
    children = {c for n in nodes for c in n.get("children", [])}
    header = {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": lights}},
        "scene": 0,
        "scenes": [{"nodes": [i for i in range(len(nodes)) if i not in children]}],
        "nodes": nodes,
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2}]}],
        "buffers": [
            {
                "byteLength": len(data),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(),
            }
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 48},
            {"buffer": 0, "byteOffset": 96, "byteLength": 12},
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": 4,
                "type": "VEC3",
                "min": [-5, 0, -5],
                "max": [5, 0, 5],
            },
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
    }
    path.write_text(json.dumps(header))
    return path


def _light_ref(index):
    return {"extensions": {"KHR_lights_punctual": {"light": index}}}


#: A spot on a child node: its parent turned 90 degrees about +y and moved to (1, 0, -0.5),
#: itself 3 up and turned -60 degrees about +x. So the light sits at (1, 3, -0.5) and shines
#: along R_y(90) (0, -sin 60, -cos 60) = (-0.5, -0.866, 0), meeting the floor at
#: (1 - 3 tan 30, 0, -0.5) = (-0.732, 0, -0.5).
SPOT_NODES = [
    {"name": "rig", "translation": [1, 0, -0.5], "rotation": _quaternion((0, 1, 0), 90), "children": [2]},
    {"name": "lamp", "translation": [0, 3, 0], "rotation": _quaternion((1, 0, 0), -60), **_light_ref(0)},
]
SPOT = {
    "type": "spot",
    "name": "lamp",
    "color": [1.0, 0.8, 0.6],
    "intensity": 20.0,
    "spot": {"innerConeAngle": math.radians(10), "outerConeAngle": math.radians(25)},
}


def _top_view(scene, size=100):
    """`scene` seen straight down from above by an orthographic camera 10 units wide: x to
    the right, +z down the picture; pixel (i, j) has its centre at x = -5 + (j + 0.5) / 10,
    z = -5 + (i + 0.5) / 10."""
    cam = glphong.Camera(
        (0, 10, 0),
        (0, 0, 0),
        (0, 0, -1),
        projection="orthographic",
        height_world=10.0,
        width=size,
        height=size,
    )
    return dataclasses.replace(scene, camera=cam, ambient=(0, 0, 0))


def test_a_spot_on_a_rotated_node_is_where_the_node_tree_puts_it(tmp_path):
    scene = glphong.load_scene(_floor_gltf(tmp_path / "spot.gltf", SPOT_NODES, [SPOT]))
    (spot,) = scene.lights  # the file's light, and no default rig
    assert isinstance(spot, glphong.SpotLight) and spot.space == "world"
    np.testing.assert_allclose(spot.position, (1, 3, -0.5), atol=1e-6)
    np.testing.assert_allclose(spot.direction, (-0.5, -math.sqrt(3) / 2, 0), atol=1e-6)
    np.testing.assert_allclose(spot.intensity, (20, 16, 12))
    np.testing.assert_allclose(spot.attenuation, (0, 0, 1))
    assert spot.outer_cone == pytest.approx(25) and spot.inner_cone == pytest.approx(10)


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_the_lit_spot_on_the_floor_is_where_the_nodes_minus_z_meets_it(tmp_path, backend, gpu_renderer):
    """Every floor pixel whose centre lies 25 degrees or more off the file's cone axis is dark,
    every one well inside it is lit, and the brightest lies near where the axis meets the
    floor, (-0.73, 0, -0.5); nothing else lights the floor."""
    scene = _top_view(glphong.load_scene(_floor_gltf(tmp_path / "spot.gltf", SPOT_NODES, [SPOT])))
    img = render_cpu(scene) if backend == "cpu" else gpu_renderer.render(scene)
    centres = -5 + (np.arange(100) + 0.5) / 10
    x, z = np.meshgrid(centres, centres)
    ray = np.stack([x - 1, np.full_like(x, -3.0), z + 0.5], -1)
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    angle = np.degrees(np.arccos(ray @ np.array([-0.5, -math.sqrt(3) / 2, 0])))
    lum = img.sum(2)
    assert np.all(lum[angle >= 25] == 0)
    assert np.all(lum[angle < 20] > 0.02)
    assert (angle < 25).mean() > 0.02  # the disc covers something
    i, j = np.unravel_index(np.argmax(lum), lum.shape)
    hit = (1 - 3 * math.tan(math.radians(30)), -0.5)
    # The peak sits inside the inner cone, nearer the light's foot than the axis' hit.
    assert angle[i, j] <= 10.5
    assert math.hypot(centres[j] - hit[0], centres[i] - hit[1]) < 3 * math.tan(math.radians(30)) * 0.6


def test_gpu_matches_the_oracle_on_a_file_of_every_kind_of_light(tmp_path, gpu_renderer):
    lights = [
        SPOT,
        {"type": "point", "color": [0.3, 0.5, 1.0], "intensity": 6.0, "range": 4.0},
        {"type": "directional", "color": [1, 1, 1], "intensity": 0.2},
    ]
    nodes = [
        *SPOT_NODES,
        {"translation": [-2, 1.5, 2], **_light_ref(1)},
        {"rotation": _quaternion((1, 0, 0), -45), **_light_ref(2)},
    ]
    base = glphong.load_scene(_floor_gltf(tmp_path / "all.gltf", nodes, lights))
    assert [type(x) for x in base.lights] == [glphong.SpotLight, glphong.PointLight, glphong.DirectionalLight]
    cam = glphong.Camera((0, 7, 8), (0, 0, 0), fov_y=50, width=200, height=150)
    scene = dataclasses.replace(base, camera=cam)
    for shading in ("phong", "gouraud", "flat"):
        gpu = gpu_renderer.render(scene, shading)
        cpu = render_cpu(scene, shading)
        diff = glphong.compare(gpu, cpu)
        assert diff.frac_over(2 / 255) <= 0.005, (shading, diff.summary())


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_a_point_lights_range_ends_it_by_glTFs_window(tmp_path, backend, gpu_renderer):
    """A point light 1 above the floor with range 3 and intensity 2: at floor distance r the
    value is kd * I * cos t / d^2 * clamp(1 - (d / 3)^4, 0, 1), d = sqrt(1 + r^2); at r = 1
    (d = sqrt 2): 2 * 0.70711 / 2 * (1 - 4/81) = 0.67219 (times kd); 0 from d = 3 on."""
    light = {"type": "point", "intensity": 2.0, "range": 3.0}
    path = _floor_gltf(tmp_path / "point.gltf", [{"translation": [0, 1, 0], **_light_ref(0)}], [light])
    scene = _top_view(glphong.load_scene(path))
    (point,) = scene.lights
    assert point.range == 3.0 and point.attenuation.tolist() == [0, 0, 1]
    kd = scene.objects[0].material.kd
    img = render_cpu(scene) if backend == "cpu" else gpu_renderer.render(scene)
    centres = -5 + (np.arange(100) + 0.5) / 10
    x, z = np.meshgrid(centres, centres)
    d = np.sqrt(1 + x**2 + z**2)
    colour = scene.objects[0].material.color
    want = np.clip(kd * 2 * (1 / d) / d**2 * np.clip(1 - (d / 3) ** 4, 0, 1), 0, None)[..., None] * colour
    assert np.all(img[d >= 3] == 0)
    assert np.abs(img - np.clip(want, 0, 1)).max() <= 1.5 / 255
    assert kd * 2 * (1 / math.sqrt(2)) / 2 * (1 - 4 / 81) == pytest.approx(0.67219 * kd, abs=1e-5)


def test_lights_other_than_the_three_kinds_are_left_out_with_one_warning(tmp_path):
    lights = [SPOT, {"type": "area", "name": "panel"}, {"type": "laser"}]
    nodes = [*SPOT_NODES, {**_light_ref(1)}, {**_light_ref(2)}]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = glphong.load_scene(_floor_gltf(tmp_path / "odd.gltf", nodes, lights))
    texts = [str(w.message) for w in caught if "KHR_lights_punctual" in str(w.message)]
    assert len(texts) == 1 and "\n" not in texts[0]
    assert "lights[1] 'panel' of type 'area'" in texts[0] and "lights[2] of type 'laser'" in texts[0]
    assert "drawn with the file's other lights" in texts[0]
    assert len(scene.lights) == 1 and isinstance(scene.lights[0], glphong.SpotLight)
    # No extension warning for the extension that is read.
    assert not any("does not read" in str(w.message) for w in caught)


def test_a_file_whose_lights_are_all_unknown_gets_the_default_rig(tmp_path):
    with pytest.warns(glphong.SceneFileWarning, match="drawn with the default lights"):
        scene = glphong.load_scene(_floor_gltf(tmp_path / "odd.gltf", [_light_ref(0)], [{"type": "area"}]))
    assert scene.lights == glphong.default_lights()


def test_a_file_without_lights_keeps_the_default_rig(tmp_path):
    path = _floor_gltf(tmp_path / "plain.gltf", [], [])
    assert glphong.load_scene(path).lights == glphong.default_lights()


@pytest.mark.parametrize(
    "light, message",
    [
        ({"type": "point", "color": [1, 1]}, "lights[0].color: expected 3 numbers, got [1, 1]"),
        ({"type": "point", "intensity": -1}, "lights[0].intensity: expected a number >= 0, got -1"),
        ({"type": "point", "range": 0}, "lights[0].range: expected a number > 0, got 0"),
        (
            {"type": "spot", "spot": {"innerConeAngle": 0.5, "outerConeAngle": 0.4}},
            "lights[0].spot.innerConeAngle: expected at most outerConeAngle (0.4), got 0.5",
        ),
        (
            {"type": "spot", "spot": {"outerConeAngle": 2.0}},
            "lights[0].spot.outerConeAngle: expected a number in",
        ),
    ],
)
def test_a_malformed_light_is_a_one_line_error_naming_it(tmp_path, light, message):
    path = _floor_gltf(tmp_path / "bad.gltf", [_light_ref(0)], [light])
    with pytest.raises(glphong.SceneFileError) as info:
        glphong.load_scene(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and message in text and "\n" not in text


def test_a_node_naming_a_light_that_does_not_exist_is_an_error(tmp_path):
    path = _floor_gltf(tmp_path / "bad.gltf", [_light_ref(3)], [SPOT])
    with pytest.raises(
        glphong.SceneFileError, match=r"nodes\[1\]\.extensions\.KHR_lights_punctual\.light: light 3"
    ):
        glphong.load_scene(path)


def test_a_spot_of_equal_cones_keeps_a_hard_edge(tmp_path):
    """inner = outer (a spot with no blend): drawn with the narrowest ramp, not refused."""
    spot = {"type": "spot", "spot": {"innerConeAngle": 0.3, "outerConeAngle": 0.3}}
    (light,) = glphong.load_scene(_floor_gltf(tmp_path / "hard.gltf", [_light_ref(0)], [spot])).lights
    assert light.outer_cone == pytest.approx(math.degrees(0.3))
    assert 0 < light.outer_cone - light.inner_cone <= 1e-4 + 1e-12
