"""Default framing of meshes (issue 13, items 4, 5, 19): degenerate, tiny and stray-vertex
meshes, the final size and aspect, empty pictures, and trimesh meshes made in code."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from PIL import Image

import glphong

from support.commands import run


def _sphere(scale=1.0, offset=(0.0, 0.0, 0.0)):
    import trimesh

    s = trimesh.creation.icosphere(3)
    return s.vertices * scale + np.asarray(offset), s.faces


def _coverage(image, background=(0, 0, 0)) -> float:
    return float(np.mean(np.any(np.abs(image - np.asarray(background)) > 1e-6, axis=2)))


def test_a_mesh_scaled_by_1e_9_frames_as_the_unit_one():
    v, f = _sphere()
    unit = glphong.render(glphong.framing.framed_scene(glphong.Mesh(v, f)), backend="cpu")
    tiny = glphong.render(glphong.framing.framed_scene(glphong.Mesh(v * 1e-9, f)), backend="cpu")
    assert _coverage(unit) > 0.2
    assert abs(_coverage(tiny) - _coverage(unit)) < 0.01


def test_an_unused_far_vertex_does_not_shrink_the_object():
    v, f = _sphere()
    stray = np.vstack([v, [[1000.0, 0, 0]]])
    alone = glphong.render(glphong.framing.framed_scene(glphong.Mesh(v, f)), backend="cpu")
    with_stray = glphong.render(glphong.framing.framed_scene(glphong.Mesh(stray, f)), backend="cpu")
    assert abs(_coverage(with_stray) - _coverage(alone)) < 0.005


def test_framing_follows_the_aspect():
    v, f = _sphere()
    mesh = glphong.Mesh(v, f)
    for width, height in ((200, 800), (800, 200)):
        image = glphong.render(glphong.framing.framed_scene(mesh, width, height), backend="cpu")
        covered = np.any(image > 0, axis=2)
        rows, cols = np.nonzero(covered)
        # The whole sphere is in the picture: nothing touches the border...
        assert rows.min() > 0 and cols.min() > 0 and rows.max() < height - 1 and cols.max() < width - 1
        # ... and it fills most of the narrower side.
        assert (cols.max() - cols.min()) / width > 0.5 or (rows.max() - rows.min()) / height > 0.5


def test_cli_size_frames_for_the_final_size(tmp_path):
    import trimesh

    mesh = tmp_path / "wide.ply"
    trimesh.creation.box((4.0, 1.0, 1.0)).export(mesh)
    out = tmp_path / "tall.png"
    r = run("render", mesh, "-o", out, "--size", "200x800", "--backend", "cpu")
    assert r.returncode == 0, r.stderr
    covered = np.any(np.asarray(Image.open(out)) > 0, axis=2)
    rows, cols = np.nonzero(covered)
    assert cols.min() > 0 and cols.max() < 199  # the ends of the box are in the picture
    # Same framing as a scene file of that size gives.
    toml = tmp_path / "wide.toml"
    toml.write_text('mesh = "wide.ply"\nsize = [200, 800]\n')
    out2 = tmp_path / "tall2.png"
    r = run("render", toml, "-o", out2, "--backend", "cpu")
    assert r.returncode == 0, r.stderr
    a = np.asarray(Image.open(out)).astype(int)
    b = np.asarray(Image.open(out2)).astype(int)
    assert np.mean(np.abs(a - b).max(axis=2) > 2) < 0.01


def test_all_degenerate_faces_are_an_error_from_a_file(tmp_path):
    path = tmp_path / "flat.obj"
    path.write_text("v 0 0 0\nv 1 1 1\nv 2 2 2\nv 0 0 0\nf 1 2 3\nf 1 4 1\n")
    with pytest.raises(glphong.SceneFileError, match=r"flat.obj: all 2 faces are degenerate"):
        glphong.load_scene(path)
    r = run("render", path, "-o", tmp_path / "flat.png")
    assert r.returncode == 1 and "degenerate" in r.stderr and not (tmp_path / "flat.png").exists()


def test_nothing_drawn_is_a_warning_from_the_api_and_an_error_from_the_cli(tmp_path):
    v, f = _sphere()
    away = glphong.Scene(
        glphong.Mesh(v, f), glphong.Camera((0, 0, 5), (0, 0, 10)), [glphong.PointLight((0, 0, 5))]
    )
    with pytest.warns(glphong.EmptyImageWarning, match="nothing was drawn: all 512x512 pixels"):
        image = glphong.render(away, backend="cpu")
    assert not image.any()
    with glphong.Renderer("cpu") as r, pytest.warns(glphong.EmptyImageWarning):
        r.render(away, dtype=np.uint8)
    with warnings.catch_warnings():
        warnings.simplefilter("error", glphong.GlphongWarning)
        glphong.render(glphong.framing.framed_scene(glphong.Mesh(v, f)), backend="cpu")  # no warning

    import trimesh

    mesh = tmp_path / "ball.ply"
    trimesh.creation.icosphere(2).export(mesh)
    out = tmp_path / "away.png"
    args = ("render", mesh, "-o", out, "--size", "32x32", "--eye", "0,0,5", "--target", "0,0,10")
    r = run(*args)
    assert r.returncode == 1 and "nothing was drawn" in r.stderr and "--allow-empty" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
    r = run(*args, "--allow-empty")
    assert r.returncode == 0 and out.exists()


# -- trimesh in, framing out -------------------------------------------------------------------------


def test_trimesh_meshes_are_taken_where_a_mesh_is():
    import trimesh

    tm = trimesh.creation.box()
    tm.visual.vertex_colors = np.tile([255, 0, 0, 255], (len(tm.vertices), 1))
    mesh = glphong.Mesh.from_trimesh(tm)
    assert mesh.vertices.shape == (8, 3) and np.allclose(mesh.colors, [1, 0, 0])
    camera, lights = glphong.default_view(tm, 64, 48)
    assert camera.width == 64 and camera.height == 48 and lights == glphong.default_lights()
    scene = glphong.Scene(tm, camera, lights)
    assert isinstance(scene.mesh, glphong.Mesh)
    image = glphong.render(scene, backend="cpu")
    assert image.shape == (48, 64, 3) and image[..., 0].max() > 0.5 and image[..., 1].max() < 0.3
    framed = glphong.render(tm, backend="cpu")  # a mesh alone is framed as a mesh file
    assert framed.shape == (512, 512, 3) and _coverage(framed) > 0.1
    assert glphong.default_view(scene, 64, 48).camera == camera
    with pytest.raises(glphong.InvalidTypeError, match="mesh: expected a glphong.Mesh or a trimesh"):
        glphong.default_view("box")


def test_frame_matches_what_a_mesh_file_gets(tmp_path):
    import trimesh

    tm = trimesh.creation.icosphere(2)
    tm.export(tmp_path / "ball.ply")
    loaded = glphong.load_scene(tmp_path / "ball.ply", width=320, height=240)
    camera, lights = glphong.default_view(tm, 320, 240)
    assert np.allclose(loaded.camera.eye, camera.eye) and loaded.camera.width == 320
    assert loaded.lights == lights == glphong.default_lights()  # the camera-fixed rig


def test_demo_frames_a_mesh_file_for_its_size_too(tmp_path):
    import trimesh

    mesh = tmp_path / "wide.ply"
    trimesh.creation.box((4.0, 1.0, 1.0)).export(mesh)
    r = run("demo", mesh, "-o", tmp_path / "demo", "--size", "60x240", "--backend", "cpu")
    assert r.returncode == 0, r.stderr
    covered = np.any(np.asarray(Image.open(tmp_path / "demo" / "phong_all.png")) > 0, axis=2)
    cols = np.nonzero(covered)[1]
    assert cols.min() > 0 and cols.max() < 59


def test_the_old_name_of_default_view_still_works_with_a_warning():
    with pytest.warns(DeprecationWarning, match="glphong.default_view"):
        assert glphong.frame is glphong.default_view
    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        glphong.nosuch  # noqa: B018
