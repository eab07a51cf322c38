"""A glTF file's camera survives --size and --fov, and its aspectRatio shapes the default size;
--sun adds a light; --ortho on a file camera keeps the model in view (issue 19, items 4, 5 and
the rough edges)."""

from __future__ import annotations

import base64
import dataclasses
import json
import math

import numpy as np
import pytest

import glphong
from glphong.cli import build_parser
from glphong.cli_options import input_scene


def parse(*argv):
    return build_parser().parse_args(["render", *map(str, argv), "-o", "unused.png"])


def write_gltf(path, camera: dict, eye=(0.0, 0.0, 6.0), look=(0.0, 0.0, -1.0), offset=(0.0, 0.0, 0.0)):
    """A unit box centred at `offset`, and a camera node at `eye` looking along `look` (its
    own -z), the camera given by the glTF `camera` dict."""
    import trimesh

    box = trimesh.creation.box()
    v = (np.asarray(box.vertices) + offset).astype(np.float32)
    f = np.asarray(box.faces, np.uint16)
    data = v.tobytes() + f.tobytes()
    look = np.asarray(look, float) / np.linalg.norm(look)
    z = -look
    x = np.cross((0.0, 1.0, 0.0), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0}, {"camera": 0, "matrix": m.T.ravel().tolist()}],
        "cameras": [camera],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [
            {
                "byteLength": len(data),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(),
            }
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": v.nbytes},
            {"buffer": 0, "byteOffset": v.nbytes, "byteLength": f.nbytes},
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": len(v),
                "type": "VEC3",
                "min": v.min(0).tolist(),
                "max": v.max(0).tolist(),
            },
            {"bufferView": 1, "componentType": 5123, "count": f.size, "type": "SCALAR"},
        ],
    }
    path.write_text(json.dumps(doc))
    return path


PERSPECTIVE = {"type": "perspective", "perspective": {"yfov": 0.5, "aspectRatio": 1.5, "znear": 0.1}}


@pytest.fixture()
def wide_camera_gltf(tmp_path):
    return write_gltf(tmp_path / "wide.gltf", PERSPECTIVE, eye=(0.5, 1.0, 6.0))


def test_the_file_camera_gives_the_default_size_its_aspect(wide_camera_gltf):
    scene = glphong.load_scene(wide_camera_gltf)
    cam = scene.camera
    assert (cam.width, cam.height) == (512, 341)
    assert cam.eye.tolist() == [0.5, 1.0, 6.0] and math.isclose(cam.fov_y, math.degrees(0.5))
    scene, _ = input_scene(parse(wide_camera_gltf))
    assert (scene.camera.width, scene.camera.height) == (512, 341)


def test_size_and_fov_keep_the_file_camera(wide_camera_gltf):
    scene, _ = input_scene(parse(wide_camera_gltf, "--size", "800x450"))
    cam = scene.camera
    assert (cam.width, cam.height) == (800, 450)
    assert cam.eye.tolist() == [0.5, 1.0, 6.0]  # the file's camera, not a default view
    np.testing.assert_allclose(cam.forward, [0, 0, -1], atol=1e-12)
    assert math.isclose(cam.fov_y, math.degrees(0.5))
    scene, _ = input_scene(parse(wide_camera_gltf, "--fov", "20"))
    cam = scene.camera
    assert cam.eye.tolist() == [0.5, 1.0, 6.0] and cam.fov_y == 20
    assert (cam.width, cam.height) == (512, 341)


def test_size_and_fov_still_frame_a_file_without_a_camera(tmp_path):
    import trimesh

    trimesh.creation.box().export(tmp_path / "box.ply")
    scene, _ = input_scene(parse(tmp_path / "box.ply", "--size", "300x100", "--fov", "20"))
    cam = scene.camera
    assert (cam.width, cam.height, cam.fov_y) == (300, 100, 20)
    assert np.linalg.norm(cam.eye) > 5  # the framing follows the narrow field of view


def test_sun_adds_a_light_and_light_replaces(wide_camera_gltf):
    base, _ = input_scene(parse(wide_camera_gltf))
    assert len(base.lights) == 2  # the mesh file's camera-fixed rig
    scene, _ = input_scene(parse(wide_camera_gltf, "--sun", "0,-1,0:0.5,0.5,0.5"))
    assert scene.lights[:2] == base.lights and len(scene.lights) == 3
    sun = scene.lights[2]
    assert isinstance(sun, glphong.DirectionalLight) and sun.direction.tolist() == [0, -1, 0]
    scene, _ = input_scene(parse(wide_camera_gltf, "--light", "0,0,5", "--sun", "0,-1,0"))
    assert [type(light).__name__ for light in scene.lights] == ["PointLight", "DirectionalLight"]
    scene, _ = input_scene(parse(wide_camera_gltf, "--light", "0,0,5"))
    assert len(scene.lights) == 1


def _drawn_columns_rows(scene):
    frame = glphong.render(scene, backend="cpu", outputs="color,object_id")
    ids = frame.object_id
    rows, cols = np.nonzero(ids >= 0)
    return ids, rows, cols


def test_ortho_on_a_file_camera_looking_past_the_model_keeps_it_in_view(tmp_path):
    """The file's camera looks past the box (which sits off its axis): --ortho SIZE views SIZE
    world units around the model, which is wholly in the picture."""
    path = write_gltf(tmp_path / "off.gltf", PERSPECTIVE, eye=(0.0, 0.0, 6.0), offset=(1.5, 0.0, 0.0))
    scene, _ = input_scene(parse(path, "--ortho", "2.5"))
    cam = scene.camera
    assert cam.orthographic and cam.height_world == 2.5
    np.testing.assert_allclose(cam.forward, [0, 0, -1], atol=1e-12)  # the file's view direction
    small = dataclasses.replace(scene, camera=dataclasses.replace(cam, width=96, height=64))
    ids, rows, cols = _drawn_columns_rows(small)
    assert len(rows) > 0
    # nothing of the box touches the picture's border: it is not cropped
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < 63 and cols.max() < 95
    # --target given: the view is where it was asked for
    scene, _ = input_scene(parse(path, "--ortho", "2.5", "--target", "0,0,0", "--eye", "0,0,6"))
    assert scene.camera.target.tolist() == [0, 0, 0]


def test_glphong_render_with_size_draws_the_file_cameras_view(wide_camera_gltf, tmp_path):
    """`glphong render file.gltf --size WxH` end to end: the picture is the file camera's view
    at that size (not a default framing of the model)."""
    import subprocess
    import sys

    from PIL import Image

    out = tmp_path / "out.png"
    r = subprocess.run(
        [sys.executable, "-m", "glphong", "render", str(wide_camera_gltf), "--size", "96x64"]
        + ["--backend", "cpu", "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    scene = glphong.load_scene(wide_camera_gltf)
    expected = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=96, height=64))
    drawn = np.asarray(Image.open(out).convert("RGB"))
    assert np.array_equal(drawn, glphong.images.to_uint8(glphong.render(expected, backend="cpu")))
    framed = glphong.framing.framed_scene(list(scene.objects), 96, 64)  # what --size used to give
    assert not np.array_equal(drawn, glphong.images.to_uint8(glphong.render(framed, backend="cpu")))
