"""Mesh files as users export them (issue 13, items 3, 7, 8): truncated files, coincident
vertices merged on load, and hard edges kept hard by a crease angle."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong import normals as nm
from glphong.normals import vertex_normals

from support.commands import run


def _box():
    import trimesh

    b = trimesh.creation.box()
    b.merge_vertices()
    return np.asarray(b.vertices), np.asarray(b.faces)


def _cylinder(sections=32):
    import trimesh

    c = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=sections)
    c.merge_vertices()
    return np.asarray(c.vertices), np.asarray(c.faces)


# -- crease angle --------------------------------------------------------------------------------------


def test_corner_normals_of_a_box_are_its_face_normals():
    v, f = _box()
    corners = vertex_normals(v, f, crease_angle=60)
    assert corners.shape == (12, 3, 3)
    geometric = glphong.normals.face_normals(v, f)
    geometric /= np.linalg.norm(geometric, axis=1, keepdims=True)
    np.testing.assert_allclose(corners, np.repeat(geometric[:, None], 3, axis=1), atol=1e-12)
    smooth = vertex_normals(v, f)  # the default: one normal a vertex, the corners' average
    assert smooth.shape == (8, 3)
    assert np.all(np.count_nonzero(np.abs(smooth) > 0.1, axis=1) == 3)  # blended across the edges


def test_a_box_splits_into_24_vertices_and_keeps_its_shape():
    v, f = _box()
    colors = np.random.default_rng(1).uniform(size=(len(v), 3))
    mesh = glphong.Mesh(v, f, colors=colors, crease_angle=60)
    assert len(mesh.vertices) == 24 and mesh.crease_angle == 60
    np.testing.assert_array_equal(mesh.vertices[mesh.faces], v[f])  # same triangles
    split_colors = mesh.colors[mesh.faces]
    np.testing.assert_allclose(split_colors, colors[f])  # colours carried along
    n = mesh.normals
    assert np.allclose(np.sort(np.abs(n), axis=1), [0, 0, 1])  # axis-aligned normals
    assert "crease_angle=60" in repr(mesh)


def test_a_cylinder_splits_at_its_rims_only():
    v, f = _cylinder(32)
    faces, source, normals = nm.split_sharp_edges(v, f, 60)
    assert len(source) == len(v) + 64  # each rim vertex: one for the cap, one for the side
    on_cap = np.abs(normals[:, 2]) > 0.999
    side = np.abs(normals[:, 2]) < 1e-9
    assert np.all(on_cap | side)
    # The side stays smooth: one normal a side vertex, pointing out radially.
    radial = v[source][side][:, :2]
    np.testing.assert_allclose(
        normals[side][:, :2], radial / np.linalg.norm(radial, axis=1)[:, None], atol=0.05
    )  # area weights of the side's two triangles a quad


def test_a_smooth_surface_does_not_split():
    import trimesh

    s = trimesh.creation.icosphere(3)
    mesh = glphong.Mesh(s.vertices, s.faces, crease_angle=60)
    assert len(mesh.vertices) == len(s.vertices)
    np.testing.assert_allclose(mesh.normals, vertex_normals(s.vertices, s.faces), atol=1e-12)
    # Angle 180: nothing is sharp, the box stays one vertex a corner with smooth normals.
    v, f = _box()
    assert len(glphong.Mesh(v, f, crease_angle=180).vertices) == 8


def test_mesh_and_course_keep_smooth_normals_by_default():
    v, f = _box()
    mesh = glphong.Mesh(v, f)
    assert mesh.crease_angle is None and len(mesh.vertices) == 8
    np.testing.assert_allclose(mesh.normals, vertex_normals(v, f))
    with pytest.raises(glphong.InvalidValueError, match="crease_angle: expected a value <= 180"):
        glphong.Mesh(v, f, crease_angle=200)
    with pytest.raises(glphong.InvalidValueError, match="crease_angle: expected None when normals"):
        glphong.Mesh(v, f, normals=np.ones((8, 3)), crease_angle=30)


def test_degenerate_faces_and_unused_vertices_survive_the_split():
    v, f = _box()
    v = np.vstack([v, [[5.0, 5, 5]]])  # unused
    f = np.vstack([f, [[0, 0, 1]]])  # degenerate
    faces, source, normals = nm.split_sharp_edges(v, f, 60)
    assert 8 in source and np.all(np.isfinite(normals))
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1)
    np.testing.assert_array_equal(v[source][faces], v[f])
    assert nm.corner_normals(v, f, 60).shape == (13, 3, 3)


def test_gpu_and_cpu_draw_the_same_split_mesh(gpu_renderer):
    v, f = _box()
    mesh = glphong.Mesh(v, f, crease_angle=60)
    scene = glphong.framing.framed_scene(mesh, 128, 128)
    gpu = gpu_renderer.render(scene, "phong")
    cpu = glphong.render(scene, "phong", backend="cpu")
    assert glphong.compare(gpu, cpu).frac_over(2 / 255) <= 0.005
    # Split at the edges, Phong shading of a box is flat shading: the faces do not blend.
    flat = gpu_renderer.render(scene, "flat")
    assert glphong.compare(gpu, flat).frac_over(2 / 255) <= 0.005
    smooth = gpu_renderer.render(glphong.framing.framed_scene(glphong.Mesh(v, f), 128, 128), "phong")
    assert glphong.compare(smooth, flat).frac_over(2 / 255) > 0.2


# -- loading: merging, the default crease, truncated files -----------------------------------------------


def test_stl_vertices_are_merged_and_split_at_60_degrees(tmp_path):
    import trimesh

    path = tmp_path / "box.stl"
    trimesh.creation.box().export(path)
    assert len(trimesh.load(path, process=False).vertices) == 36  # STL: three a triangle
    assert len(glphong.mesh_files.load_mesh(path).vertices) == 24
    smooth = glphong.mesh_files.load_mesh(path, crease_angle=None)
    assert len(smooth.vertices) == 8
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(2).export(path)
    ball = glphong.mesh_files.load_mesh(path)
    assert len(ball.vertices) == 162  # merged, smooth: no edge is sharp
    scene = glphong.load_scene(path)
    phong = glphong.render(scene, "phong", backend="cpu")
    flat = glphong.render(scene, "flat", backend="cpu")
    assert glphong.compare(phong, flat).frac_over(4 / 255) > 0.1  # not faceted


def test_merging_keeps_colour_seams_apart(tmp_path):
    # Two triangles sharing an edge whose vertices are written twice: once red, once blue.
    lines = [
        "ply",
        "format ascii 1.0",
        "element vertex 6",
        "property float x",
        "property float y",
        "property float z",
        "property uchar red",
        "property uchar green",
        "property uchar blue",
        "element face 2",
        "property list uchar int vertex_indices",
        "end_header",
        "0 0 0 255 0 0",
        "1 0 0 255 0 0",
        "0 1 0 255 0 0",
        "1 0 0 255 0 0",
        "1 1 0 0 0 255",
        "0 1 0 0 0 255",
        "3 0 1 2",
        "3 3 4 5",
    ]
    path = tmp_path / "seam.ply"
    path.write_text("\n".join(lines) + "\n")
    mesh = glphong.mesh_files.load_mesh(path, crease_angle=None)
    assert len(mesh.vertices) == 5  # (1,0,0) red merges; (0,1,0) red and blue stay apart
    assert mesh.faces[0, 1] == mesh.faces[1, 0]
    assert mesh.faces[0, 2] != mesh.faces[1, 2]


def test_files_with_normals_are_not_merged(tmp_path):
    path = tmp_path / "two.obj"
    path.write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf 4//1 5//1 6//1\n"
    )
    assert len(glphong.mesh_files.load_mesh(path, crease_angle=None).vertices) == 6
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 4 5 6\n")
    assert len(glphong.mesh_files.load_mesh(path, crease_angle=None).vertices) == 4


def test_cli_crease_flag(tmp_path):
    import trimesh

    path = tmp_path / "box.stl"
    trimesh.creation.box().export(path)
    images = {}
    for name, extra in (("default", []), ("off", ["--crease", "off"]), ("30", ["--crease", "30"])):
        out = tmp_path / f"{name}.png"
        r = run("render", path, "-o", out, "--size", "96x96", "--backend", "cpu", *extra)
        assert r.returncode == 0, r.stderr
        images[name] = np.asarray(Image.open(out)).astype(int)
    out = tmp_path / "flat.png"
    assert (
        run("render", path, "-o", out, "--size", "96x96", "--backend", "cpu", "--shading", "flat").returncode
        == 0
    )
    flat = np.asarray(Image.open(out)).astype(int)
    assert np.mean(np.abs(images["default"] - flat).max(axis=2) > 2) < 0.005
    assert np.array_equal(images["30"], images["default"])
    assert np.mean(np.abs(images["off"] - flat).max(axis=2) > 2) > 0.2
    r = run("render", path, "-o", tmp_path / "x.png", "--crease", "wide")
    assert r.returncode == 2 and "expected an angle in degrees from 0 to 180, or off" in r.stderr


@pytest.mark.parametrize("encoding", ["ascii", "binary_little_endian"])
def test_a_truncated_ply_is_an_error(tmp_path, encoding):
    import trimesh

    ball = trimesh.creation.icosphere(2)
    data = ball.export(file_type="ply", encoding="ascii" if encoding == "ascii" else "binary")
    data = data.encode() if isinstance(data, str) else data
    for keep in (0.9, 0.6):
        path = tmp_path / f"cut{keep}.ply"
        path.write_bytes(data[: int(len(data) * keep)])
        with pytest.raises(glphong.SceneFileError, match=f"cut{keep}.ply: "):
            glphong.load_scene(path)
        r = run("render", path, "-o", tmp_path / "cut.png")
        assert r.returncode == 1 and "Traceback" not in r.stderr
        assert not (tmp_path / "cut.png").exists()


def test_a_file_promising_more_faces_than_it_holds_is_an_error(tmp_path):
    import trimesh

    ball = trimesh.creation.icosphere(2)
    text = ball.export(file_type="ply", encoding="ascii")
    text = text.decode() if isinstance(text, bytes) else text
    lines = text.splitlines()
    path = tmp_path / "short.ply"
    path.write_text("\n".join(lines[:-40]) + "\n")  # 40 faces missing: trimesh reads the rest
    with pytest.raises(
        glphong.SceneFileError,
        match=r"short.ply: the header promises 320 faces, "
        r"the file holds 280: truncated or corrupt",
    ):
        glphong.load_scene(path)
    off = tmp_path / "short.off"
    off_text = ball.export(file_type="off")
    off_text = off_text.decode() if isinstance(off_text, bytes) else off_text
    off.write_text("\n".join(off_text.splitlines()[:-40]) + "\n")
    with pytest.raises(glphong.SceneFileError, match=r"short.off: the header promises 320 faces"):
        glphong.load_scene(off)
