"""The command line on scene files (issue 10): glTF in, --sun (directional), --ortho SIZE, --light
as before; the material flags reach every object of a scene of objects."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong.cli import build_parser
from glphong.cli_options import input_scene

from support.renderers import needs_scene_renderer


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def parse(*argv) -> argparse.Namespace:
    return build_parser().parse_args(["render", *map(str, argv), "-o", "unused.png"])


@pytest.fixture()
def two_boxes(tmp_path):
    import trimesh

    tm = trimesh.Scene()
    tm.add_geometry(trimesh.creation.box(), node_name="a", transform=glphong.transforms.translate(-1, 0, 0))
    tm.add_geometry(
        trimesh.creation.icosphere(1), node_name="b", transform=glphong.transforms.translate(1, 0, 0)
    )
    path = tmp_path / "two.glb"
    path.write_bytes(tm.export(file_type="glb"))
    return path


def test_sun_ortho_and_light_flags(two_boxes):
    args = parse(
        two_boxes,
        "--sun",
        "0,-1,-1:0.5,0.5,0.4",
        "--sun",
        "1,0,0",
        "--light",
        "0,0,5",
        "--ortho",
        "4",
        "--ks",
        "0.25",
        "--shininess",
        "7",
    )
    scene, shading = input_scene(args)
    assert shading is None and len(scene.objects) == 2
    point, sun, sun2 = scene.lights
    assert isinstance(point, glphong.PointLight) and point.position.tolist() == [0, 0, 5]
    assert isinstance(sun, glphong.DirectionalLight) and sun.intensity.tolist() == [0.5, 0.5, 0.4]
    np.testing.assert_allclose(sun.direction, [0, -np.sqrt(0.5), -np.sqrt(0.5)])
    assert sun2.direction.tolist() == [1, 0, 0] and sun2.intensity.tolist() == [1, 1, 1]
    cam = scene.camera
    assert cam.orthographic and cam.height_world == 4.0
    # Material flags reach every object's own material.
    assert all((o.material.ks, o.material.shininess) == (0.25, 7.0) for o in scene.objects)
    # --fov on an orthographic input gives a perspective camera.
    from glphong.cli_options import apply_overrides

    back = apply_overrides(scene, parse(two_boxes, "--fov", "30"))
    assert not back.camera.orthographic and back.camera.fov_y == 30


def test_a_one_mesh_file_takes_the_material_flags_on_its_material(tmp_path):
    import trimesh

    trimesh.creation.icosphere(1).export(tmp_path / "ball.ply")
    scene, _ = input_scene(parse(tmp_path / "ball.ply", "--ka", "0.4"))
    assert scene.material.ka == 0.4 and scene.objects[0].material is scene.material
    assert scene.material.two_sided  # a mesh file's default, kept


@pytest.mark.parametrize(
    "flag, value, message",
    [
        ("--sun", "1,2", "expected a light direction x,y,z"),
        ("--sun", "0,0,0", "light direction: expected a non-zero vector"),
        ("--sun", "0,0,-1:1,1", "expected a light colour r,g,b"),
        ("--ortho", "0", "expected the view's height in world units"),
        ("--ortho", "wide", "expected the view's height in world units"),
    ],
)
def test_bad_scene_flags_are_one_line(tmp_path, flag, value, message):
    out = tmp_path / "out.png"
    r = run("render", "-o", out, flag, value)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


@needs_scene_renderer
def test_render_a_glb_of_one_textured_mesh(tmp_path):
    """A one-object GLB with a texture: red on the left (u = 0), blue on the right."""
    import trimesh

    quad = trimesh.Trimesh(
        [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False
    )
    image = np.zeros((2, 2, 3), np.uint8)
    image[:, 0] = (250, 10, 10)  # left column red, right column blue
    image[:, 1] = (10, 10, 250)
    quad.visual = trimesh.visual.TextureVisuals(
        uv=[[0, 0], [1, 0], [1, 1], [0, 1]], image=Image.fromarray(image)
    )
    path = tmp_path / "quad.glb"
    quad.export(path)
    scene = glphong.load_scene(path)
    assert scene.mesh.uv is not None and scene.material.texture is not None
    out = tmp_path / "quad.png"
    r = run(
        "render",
        path,
        "-o",
        out,
        "--size",
        "64x64",
        "--eye",
        "0,0,3",
        "--target",
        "0,0,0",
        "--light",
        "0,0,3",
    )
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(out)).astype(int)
    assert img[32, 6, 0] > 2 * img[32, 6, 2] and img[32, 57, 2] > 2 * img[32, 57, 0]


@needs_scene_renderer
def test_render_truck_glb_just_works(two_boxes, tmp_path):
    out = tmp_path / "two.png"
    r = run("render", two_boxes, "-o", out, "--size", "96x64")
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(out)).astype(int)
    assert img.shape == (64, 96, 3)
    lit = img.max(axis=2) > 10
    assert lit[:, :48].any() and lit[:, 48:].any()  # both objects are in the picture
    r = run("render", two_boxes, "-o", out, "--size", "96x64", "--sun", "0,0,-1", "--ortho", "5")
    assert r.returncode == 0, r.stderr


def test_the_tweak_page_gets_world_point_lights_it_can_move(tmp_path):
    import trimesh

    from glphong.tweak.cli import page_lights
    from glphong.tweak.state import scene_ranges, scene_state

    trimesh.creation.icosphere(1).export(tmp_path / "ball.ply")
    scene = glphong.load_scene(tmp_path / "ball.ply")  # the camera-fixed directional rig
    page = page_lights(scene)
    assert page.lights == glphong.framing.point_light_rig(scene) and page.mesh is scene.mesh
    assert scene_state(page, "phong", {})["lights"] and scene_ranges(page)
    lit = glphong.Scene(scene.mesh, scene.camera, [glphong.PointLight((1, 2, 3))])
    assert page_lights(lit) is lit


def test_the_readme_scene_pictures_are_drawn_from_a_glb(tmp_path):
    """demo/scenes.py: a GLB of five objects (one mesh placed twice, three textured) drawn by
    `glphong render` with its channels, the README's two pictures."""
    script = Path(__file__).resolve().parent.parent / "demo" / "scenes.py"
    r = subprocess.run(
        [sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    assert "5 objects, 4 meshes, 3 textured" in r.stdout
    picture = np.asarray(Image.open(tmp_path / "scene.png").convert("RGB")).astype(int)
    channels = np.asarray(Image.open(tmp_path / "scene_channels.png").convert("RGB"))
    assert picture.shape == (450, 800, 3) and channels.shape == (225, 1200, 3)
    # The red sphere and the wooden crates are there, not only floor and background.
    red = (picture[..., 0] > 150) & (picture[..., 1] < 60) & (picture[..., 2] < 60)
    wood = (picture[..., 0] > 120) & (picture[..., 1] > 60) & (picture[..., 2] < 60) & ~red
    # (the crates stand left of the knot, whose gold the wood's colours would also take in)
    assert red.mean() > 0.02 and wood[:, :350].mean() > 0.01


def test_the_readme_materials_picture_is_drawn_from_a_glb(tmp_path):
    """demo/materials.py: a GLB whose floor is normal-mapped, whose fence is cut out (MASK), a
    glass sphere blended (BLEND) and a knot glowing, drawn by `glphong render`."""
    script = Path(__file__).resolve().parent.parent / "demo" / "materials.py"
    r = subprocess.run(
        [sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    assert "tiles: opaque, fence: mask, glass: blend, lamp: opaque" in r.stdout
    picture = np.asarray(Image.open(tmp_path / "materials.png").convert("RGB")).astype(int)
    assert picture.shape == (450, 800, 3)
    # The tiles' grooves: the flat floor's brightness varies along a row (its normal map).
    row = picture[400, :, 0]
    assert row.max() - row.min() > 60


def test_the_readme_shadows_picture_is_drawn_from_scene_files(tmp_path):
    """demo/shadows.py: a point light among four crates throws their shadows away from it on
    every side, and a spot light's cone is lit but for the sphere's shadow (`--shadows`)."""
    script = Path(__file__).resolve().parent.parent / "demo" / "shadows.py"
    r = subprocess.run(
        [sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    picture = np.asarray(Image.open(tmp_path / "shadows.png").convert("RGB")).astype(int).sum(-1)
    assert picture.shape == (360, 960)
    # Left: the floor behind the front crate (seen from the camera) is in its shadow, the floor
    # beside it is lit; likewise behind the crate on the left.
    assert picture[300, 240] < 0.6 * picture[300, 100]
    assert picture[170, 60] < 0.6 * picture[300, 100]
    # Right: inside the spot's cone, the sphere's shadow is dark and the rest bright.
    assert picture[200, 765] < 0.2 * picture[250, 650]
