"""Scene files of several objects (issue 10): [[objects]] with transforms and materials (textures
relative to the file), [[lights]] of both kinds, orthographic cameras; errors name the file,
the table and the key."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong import transforms as T
from glphong.scenefile import read_scene_file

from support.renderers import needs_scene_renderer


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    import trimesh

    root = tmp_path_factory.mktemp("objects")
    (root / "meshes").mkdir()
    trimesh.creation.icosphere(2, radius=1.0).export(root / "meshes" / "ball.ply")
    quad = trimesh.Trimesh(
        [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False
    )
    quad.visual = trimesh.visual.TextureVisuals(uv=[[0, 0], [1, 0], [1, 1], [0, 1]])
    quad.export(root / "meshes" / "quad.obj")
    Image.fromarray(np.array([[[200, 100, 50], [10, 20, 30]]], np.uint8)).save(root / "wood.png")
    return root


def write(folder: Path, text: str, name: str = "scene.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


OBJECTS = """\
    size = [96, 64]
    ambient = 0.3

    [camera]
    projection = "orthographic"
    height = 6
    eye = [0, 0, 10]
    target = [0, 0, 0]

    [[objects]]
    mesh = "meshes/ball.ply"
    name = "left"
    translate = [-2, 0, 0]
    rotate = [90, 0, 0, 1]
    scale = [2, 0.5, 1]
    [objects.material]
    color = [0.9, 0.2, 0.2]
    ks = 0.1
    two_sided = false

    [[objects]]
    mesh = "meshes/ball.ply"
    name = "right"
    transform = [[1, 0, 0, 2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]

    [[objects]]
    mesh = "meshes/quad.obj"
    name = "crate"
    scale = 3
    [objects.material]
    texture = "wood.png"
    wrap = "mirror"

    [[lights]]
    type = "directional"
    direction = [-1, -1, -1]
    intensity = [1, 1, 0.9]

    [[lights]]
    position = [3, 3, 3]
    attenuation = [1, 0, 0.01]
    space = "camera"
"""


def test_objects_transforms_materials_lights_and_an_orthographic_camera(folder):
    read = read_scene_file(write(folder, OBJECTS))
    scene = read.scene
    left, right, crate = scene.objects
    assert (left.name, right.name, crate.name) == ("left", "right", "crate")
    # translate @ rotate @ scale, composed in that order.
    np.testing.assert_allclose(
        left.transform, T.translate(-2, 0, 0) @ T.rotate(90, (0, 0, 1)) @ T.scale(2, 0.5, 1), atol=1e-12
    )
    np.testing.assert_allclose(right.transform, T.translate(2, 0, 0))
    np.testing.assert_allclose(crate.transform, T.scale(3, 3, 3))
    # One file in two entries is read once: one Mesh, uploaded once.
    assert left.mesh is right.mesh
    # A PLY brings no material: the table over Material's defaults; the other takes all defaults.
    assert left.material == glphong.Material(ks=0.1, color=(0.9, 0.2, 0.2), two_sided=False)
    assert right.material == glphong.Material()
    tex = crate.material.texture
    assert tex is not None and tex.wrap == ("mirror", "mirror")
    assert tex.image.tolist() == [[[200, 100, 50], [10, 20, 30]]]
    assert crate.mesh.uv is not None
    sun, lamp = scene.lights
    assert isinstance(sun, glphong.DirectionalLight) and sun.space == "world"
    np.testing.assert_allclose(sun.direction, -np.ones(3) / np.sqrt(3))
    assert isinstance(lamp, glphong.PointLight) and lamp.space == "camera"
    assert lamp.attenuation.tolist() == [1, 0, 0.01] and lamp.intensity.tolist() == [1, 1, 1]
    cam = scene.camera
    assert cam.orthographic and cam.height_world == 6.0 and (cam.width, cam.height) == (96, 64)


def test_objects_without_a_camera_are_framed_together_and_keep_world_lights(folder):
    path = write(
        folder,
        """\
        [[objects]]
        mesh = "meshes/ball.ply"
        translate = [-5, 0, 0]
        [[objects]]
        mesh = "meshes/ball.ply"
        translate = [5, 0, 0]
        """,
        "framed.toml",
    )
    scene = glphong.load_scene(path)
    np.testing.assert_allclose(scene.bounds()[:, 0], [-6, 6], atol=1e-6)
    assert scene.camera == glphong.framing.default_camera(scene, 512, 512)
    # No [[lights]]: the camera-fixed rig that mesh files and Scene(lights=None) get.
    assert scene.lights == glphong.default_lights()


def test_a_material_table_overrides_only_its_keys_of_a_files_own_materials(folder, tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 0.8 0.1 0.1\nKs 0.5 0.5 0.5\nNs 50\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n")
    path = write(
        tmp_path,
        """\
        [[objects]]
        mesh = "m.obj"
        [objects.material]
        shininess = 8
        """,
    )
    (obj,) = glphong.load_scene(path).objects
    m = obj.material
    assert m.shininess == 8.0 and m.color.tolist() == [0.8, 0.1, 0.1] and m.ks == 0.5
    assert m.two_sided  # the OBJ reader's, kept


def test_a_single_mesh_file_still_reads_as_one_mesh(folder):
    scene = glphong.load_scene(
        write(folder, 'mesh = "meshes/ball.ply"\n[material]\nka = 0.3\n', "single.toml")
    )
    assert len(scene.objects) == 1 and scene.material.ka == 0.3
    assert scene.objects[0].material is scene.material


BAD = {
    "both": (
        'mesh = "meshes/ball.ply"\n[[objects]]\nmesh = "meshes/ball.ply"\n',
        "mesh, objects: expected either mesh",
    ),
    "neither": ("size = [8, 8]\n", "mesh: missing; expected the path of a mesh file"),
    "objects_table": ('[objects]\nmesh = "meshes/ball.ply"\n', "objects: expected an array of tables"),
    "unknown_key": ('[[objects]]\nmesh = "meshes/ball.ply"\ncolour = 1\n', "objects[0].colour: unknown key"),
    "no_mesh": ('[[objects]]\nname = "x"\n', "objects[0].mesh: missing"),
    "missing_mesh": ('[[objects]]\nmesh = "meshes/nowhere.ply"\n', "objects[0].mesh: "),
    "transform_shape": (
        '[[objects]]\nmesh = "meshes/ball.ply"\ntransform = [[1, 0, 0]]\n',
        "objects[0].transform: expected 4 rows of 4 numbers",
    ),
    "transform_singular": (
        '[[objects]]\nmesh = "meshes/ball.ply"\n'
        "transform = [[0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n",
        "objects[0].transform: expected an invertible matrix",
    ),
    "transform_and_translate": (
        '[[objects]]\nmesh = "meshes/ball.ply"\ntranslate = [1, 0, 0]\n'
        "transform = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n",
        "objects[0].transform, objects[0].translate: expected either",
    ),
    "rotate_short": (
        '[[objects]]\nmesh = "meshes/ball.ply"\nrotate = [30, 0, 1]\n',
        "objects[0].rotate: expected [degrees, x, y, z]",
    ),
    "rotate_axis": (
        '[[objects]]\nmesh = "meshes/ball.ply"\nrotate = [30, 0, 0, 0]\n',
        "objects[0].rotate: expected a non-zero axis",
    ),
    "scale_zero": (
        '[[objects]]\nmesh = "meshes/ball.ply"\nscale = [1, 0, 1]\n',
        "objects[0].scale: expected non-zero factors",
    ),
    "scale_text": (
        '[[objects]]\nmesh = "meshes/ball.ply"\nscale = "big"\n',
        "objects[0].scale: expected 3 numbers",
    ),
    "texture_missing": (
        '[[objects]]\nmesh = "meshes/ball.ply"\n[objects.material]\ntexture = "no.png"\n',
        "objects[0].material.texture: ",
    ),
    "texture_not_image": (
        '[[objects]]\nmesh = "meshes/ball.ply"\n[objects.material]\ntexture = "meshes/ball.ply"\n',
        "objects[0].material.texture: ",
    ),
    "wrap_unknown": (
        '[[objects]]\nmesh = "meshes/quad.obj"\n[objects.material]\ntexture = "wood.png"\nwrap = "tile"\n',
        "objects[0].material.wrap: expected one of",
    ),
    "two_sided_text": (
        '[[objects]]\nmesh = "meshes/ball.ply"\n[objects.material]\ntwo_sided = "yes"\n',
        "objects[0].material.two_sided: expected true or false",
    ),
    "material_with_objects": (
        '[[objects]]\nmesh = "meshes/ball.ply"\n[material]\nka = 1\n',
        "material: applies to the top-level mesh",
    ),
    "light_type": (
        'mesh = "meshes/ball.ply"\n[[lights]]\ntype = "lamp"\nposition = [1, 1, 1]\n',
        "lights[0].type: expected one of 'point', 'directional', 'spot', got string 'lamp'",
    ),
    "sun_without_direction": (
        'mesh = "meshes/ball.ply"\n[[lights]]\ntype = "directional"\n',
        "lights[0].direction: missing",
    ),
    "point_with_direction": (
        'mesh = "meshes/ball.ply"\n[[lights]]\nposition = [1, 1, 1]\ndirection = [0, 0, -1]\n',
        "lights[0].direction: applies to a directional",
    ),
    "zero_direction": (
        'mesh = "meshes/ball.ply"\n[[lights]]\ntype = "directional"\ndirection = [0, 0, 0]\n',
        "lights[0].direction: expected a non-zero vector",
    ),
    "attenuation_negative": (
        'mesh = "meshes/ball.ply"\n[[lights]]\nposition = [1, 1, 1]\nattenuation = [1, -1, 0]\n',
        "lights[0].attenuation: expected (c, l, q) >= 0",
    ),
    "space": (
        'mesh = "meshes/ball.ply"\n[[lights]]\nposition = [1, 1, 1]\nspace = "eye"\n',
        "lights[0].space: expected 'world' or 'camera'",
    ),
    "ortho_no_height": (
        'mesh = "meshes/ball.ply"\n[camera]\nprojection = "orthographic"\n',
        "camera.height: missing",
    ),
    "ortho_fov": (
        'mesh = "meshes/ball.ply"\n[camera]\nprojection = "orthographic"\nheight = 2\nfov = 30\n',
        "camera.fov: an orthographic camera takes height",
    ),
    "height_perspective": (
        'mesh = "meshes/ball.ply"\n[camera]\nheight = 2\n',
        'camera.height: applies to projection = "orthographic"',
    ),
    "projection": (
        'mesh = "meshes/ball.ply"\n[camera]\nprojection = "fisheye"\n',
        "camera.projection: expected 'perspective' or 'orthographic'",
    ),
}


@pytest.mark.parametrize("key", sorted(BAD))
def test_bad_object_files_name_the_file_the_table_and_the_key(folder, key):
    text, message = BAD[key]
    path = write(folder, text, f"bad_{key}.toml")
    with pytest.raises((glphong.SceneFileError, glphong.SceneFileNotFoundError)) as info:
        glphong.load_scene(path)
    assert str(info.value).startswith(f"{path}: "), str(info.value)
    assert message in str(info.value), str(info.value)


def test_a_bad_object_file_is_one_line_on_the_command_line(folder, tmp_path):
    path = write(folder, BAD["transform_singular"][0], "cli_bad_objects.toml")
    out = tmp_path / "out.png"
    result = subprocess.run(
        [sys.executable, "-m", "glphong", "render", str(path), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1 and "Traceback" not in result.stderr
    assert "objects[0].transform: expected an invertible matrix" in lines[0]
    assert not out.exists()


def test_the_tweak_export_writes_what_the_file_reads_back(folder, tmp_path):
    from glphong.tweak.export import export_folder

    base = glphong.load_scene(folder / "meshes" / "ball.ply")
    camera = glphong.Camera(
        (0, 0, 5), (0, 0, 0), projection="orthographic", height_world=3, width=40, height=30
    )
    lights = list(base.lights) + [glphong.PointLight((1, 2, 3), 0.5, (1, 0.1, 0), "camera")]
    scene = glphong.Scene(base.mesh, camera, lights, glphong.Material(ks=0.2, two_sided=True))
    back = glphong.load_scene(export_folder(tmp_path / "export", scene, "phong", {}, {}))
    assert back.material == scene.material
    assert back.camera == glphong.Camera(**{**vars(camera), "fov_y": back.camera.fov_y})  # unused by it
    assert len(back.lights) == 3
    for a, b in zip(back.lights, scene.lights):
        assert type(a) is type(b) and a.space == b.space
        np.testing.assert_allclose(a.intensity, b.intensity)
        np.testing.assert_allclose(
            getattr(a, "direction", getattr(a, "position", None)),
            getattr(b, "direction", getattr(b, "position", None)),
            atol=1e-15,
        )


@needs_scene_renderer
def test_a_scene_file_of_objects_renders_alike_on_the_gpu_and_the_oracle(folder, gpu_renderer):
    from glphong.cpu import render_cpu

    scene = glphong.load_scene(write(folder, OBJECTS, "render.toml"))
    for shading in ("phong", "gouraud", "flat"):
        gpu = gpu_renderer.render(scene, shading)
        diff = glphong.compare(gpu, render_cpu(scene, shading))
        assert diff.frac_over(2 / 255) <= 0.005, (shading, diff)
    assert np.mean(np.any(gpu > 0.05, axis=2)) > 0.1
