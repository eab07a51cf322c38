"""Mesh files (issue 4): PLY and GLB vertex colours are used when present; meshes without
them take Material.color; a mesh path that does not exist is a one-line CLI error."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import glphong
from glphong.mesh_files import load_mesh

RED, BLUE = (230, 20, 10), (15, 40, 220)


def two_quads(colored: bool):
    """A trimesh of two unit squares side by side in the z = 0 plane, facing +z: the left one
    red, the right one blue (when `colored`)."""
    import trimesh

    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    verts = np.concatenate([square - [1.2, 0.5, 0], square + [0.2, -0.5, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    mesh = trimesh.Trimesh(verts, faces, process=False)
    if colored:
        rgba = np.array([RED + (255,)] * 4 + [BLUE + (255,)] * 4, np.uint8)
        mesh.visual.vertex_colors = rgba
    return mesh


def lit_by_ambient_only(mesh: glphong.Mesh, color=(0.8, 0.8, 0.8)) -> glphong.Scene:
    """A scene whose picture is the surface colour itself: ka = 1, Ia = 1, kd = ks = 0."""
    camera = glphong.Camera((0, 0, 4), (0, 0, 0), (0, 1, 0), fov_y=40, width=80, height=48)
    return glphong.Scene(
        mesh, camera, (), glphong.Material(1.0, 0.0, 0.0, 1.0, color), ambient=(1, 1, 1), background=(0, 0, 0)
    )


@pytest.fixture(params=["gpu", "cpu"])
def renderer(request):
    """The GPU renderer (skipped without OpenGL) and the CPU oracle."""
    if request.param == "gpu":
        yield request.getfixturevalue("gpu_renderer")
        return
    with glphong.Renderer("cpu") as r:
        yield r


@pytest.mark.parametrize("suffix", [".ply", ".glb"])
def test_vertex_colours_from_ply_and_glb_are_read_and_rendered(tmp_path, suffix, renderer):
    path = tmp_path / f"quads{suffix}"
    two_quads(colored=True).export(path)
    mesh = load_mesh(path)
    assert mesh.colors is not None and mesh.colors.shape == (8, 3)
    order = np.argsort(mesh.vertices[:, 0])  # the left square's four corners first
    np.testing.assert_allclose(mesh.colors[order[:4]], np.array([RED] * 4) / 255)
    np.testing.assert_allclose(mesh.colors[order[4:]], np.array([BLUE] * 4) / 255)
    # The material colour is not used where the mesh has its own colours.
    image = renderer.render(lit_by_ambient_only(mesh, color=(0, 1, 0)), "phong")

    def to8(px):
        return np.rint(px * 255).astype(int).tolist()

    assert to8(image[24, 22]) == list(RED) and to8(image[24, 58]) == list(BLUE)
    assert to8(image[2, 40]) == [0, 0, 0]  # between and above the squares: background


@pytest.mark.parametrize("suffix", [".ply", ".glb"])
def test_a_mesh_without_colours_takes_the_material_colour(tmp_path, suffix, renderer):
    path = tmp_path / f"plain{suffix}"
    two_quads(colored=False).export(path)
    mesh = load_mesh(path)
    assert mesh.colors is None
    for shading in ("phong", "gouraud"):
        image = renderer.render(lit_by_ambient_only(mesh, color=(0.2, 0.6, 1.0)), shading)
        for px in (image[24, 22], image[24, 58]):
            np.testing.assert_allclose(px, [0.2, 0.6, 1.0], atol=0.5 / 255 + 1e-6)


def test_a_scene_file_mesh_without_colours_uses_its_material_colour(tmp_path, gpu_renderer):
    two_quads(colored=False).export(tmp_path / "plain.ply")
    (tmp_path / "scene.toml").write_text(
        'mesh = "plain.ply"\nsize = [80, 48]\nambient = 1\nlights = []\n'
        "[camera]\neye = [0, 0, 4]\ntarget = [0, 0, 0]\nfov = 40\n"
        "[material]\nka = 1\nkd = 0\nks = 0\ncolor = [1, 0.5, 0]\n"
    )
    scene = glphong.load_scene(tmp_path / "scene.toml")
    image = gpu_renderer.render(scene)
    np.testing.assert_allclose(image[24, 22], [1, 0.5, 0], atol=0.5 / 255 + 1e-6)
    # The same file with a coloured mesh: the vertex colours win.
    two_quads(colored=True).export(tmp_path / "plain.ply")
    image = gpu_renderer.render(glphong.load_scene(tmp_path / "scene.toml"))
    assert np.rint(image[24, 22] * 255).astype(int).tolist() == list(RED)


@pytest.mark.parametrize("name", ["missing.ply", "missing.glb"])
def test_a_mesh_path_that_does_not_exist_is_a_one_line_error(tmp_path, name):
    out = tmp_path / "out.png"
    result = subprocess.run(
        [sys.executable, "-m", "glphong", "render", str(tmp_path / name), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1 and "Traceback" not in result.stderr
    assert lines[0] == f"glphong render: error: {tmp_path / name}: no such file"
    assert not out.exists()
