"""Per-face colours of PLY and OFF files, and of a ``trimesh.Trimesh``, become the colours of their
corners, split where neighbouring faces differ; no SciPy needed (issue 19, item 6)."""

from __future__ import annotations

import dataclasses
import struct

import numpy as np
import pytest

import glphong
from glphong.face_colors import split_face_colors

# A unit square in z = 0 of two triangles along its diagonal: the lower right one red, the
# upper left one blue, and a third, red, triangle beside the first sharing its edge.
VERTICES = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0), (2, -1, 0)]
FACES = [(0, 1, 2), (0, 2, 3), (1, 4, 2)]
COLOURS = [(255, 0, 0), (0, 0, 255), (255, 0, 0)]


def write_ascii_ply(path):
    lines = [
        "ply",
        "format ascii 1.0",
        f"element vertex {len(VERTICES)}",
        "property float x",
        "property float y",
        "property float z",
        f"element face {len(FACES)}",
        "property list uchar int vertex_indices",
        "property uchar red",
        "property uchar green",
        "property uchar blue",
        "end_header",
    ]
    lines += [" ".join(map(str, v)) for v in VERTICES]
    lines += [f"3 {' '.join(map(str, f))} {' '.join(map(str, c))}" for f, c in zip(FACES, COLOURS)]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_binary_ply(path):
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(VERTICES)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(FACES)}\nproperty list uchar int vertex_indices\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    ).encode()
    body = b"".join(struct.pack("<3f", *v) for v in VERTICES)
    body += b"".join(struct.pack("<B3i3B", 3, *f, *c) for f, c in zip(FACES, COLOURS))
    path.write_bytes(header + body)
    return path


def write_off(path, floats=False):
    def colour(c):
        return " ".join(f"{x / 255:.1f}" for x in c) if floats else " ".join(map(str, c))

    lines = ["OFF", "# a comment", f"{len(VERTICES)} {len(FACES)} 0"]
    lines += [" ".join(map(str, v)) for v in VERTICES]
    lines += [f"3 {' '.join(map(str, f))} {colour(c)}" for f, c in zip(FACES, COLOURS)]
    path.write_text("\n".join(lines) + "\n")
    return path


WRITERS = {
    "ascii.ply": write_ascii_ply,
    "binary.ply": write_binary_ply,
    "ints.off": write_off,
    "floats.off": lambda p: write_off(p, floats=True),
}


def _picture(scene):
    cam = glphong.Camera((0.5, 0, 5), (0.5, 0, 0), width=48, height=32, fov_y=40)
    flat = dataclasses.replace(scene, camera=cam, lights=[glphong.DirectionalLight((0, 0, -1))])
    return glphong.render(flat, backend="cpu")


@pytest.mark.parametrize("name", list(WRITERS))
def test_a_face_coloured_file_draws_its_face_colours(tmp_path, name):
    path = WRITERS[name](tmp_path / name)
    scene = glphong.load_scene(path)
    mesh = scene.mesh
    assert mesh.colors is not None
    # every face's corners carry its colour
    corner = mesh.colors[mesh.faces]
    np.testing.assert_allclose(corner, np.repeat(np.array(COLOURS)[:, None] / 255, 3, axis=1), atol=0.003)
    # the diagonal's two vertices are split (red and blue); the red faces share theirs
    assert len(mesh.vertices) == 7
    image = _picture(scene)
    lower_right, upper_left = image[22, 26], image[9, 14]
    assert lower_right[0] > 0.5 and lower_right[2] < 0.1, lower_right
    assert upper_left[2] > 0.5 and upper_left[0] < 0.1, upper_left


def test_a_trimesh_with_face_colours_renders_them():
    import trimesh

    tm = trimesh.Trimesh(VERTICES, FACES, process=False)
    tm.visual.face_colors = [(*c, 255) for c in COLOURS]
    mesh = glphong.Mesh.from_trimesh(tm)
    assert len(mesh.vertices) == 7
    np.testing.assert_allclose(mesh.colors[mesh.faces[1]], [[0, 0, 1]] * 3)
    image = _picture(glphong.Scene(mesh, glphong.Camera((0, 0, 5), (0, 0, 0))))
    assert image[9, 14, 2] > 0.5 and image[22, 26, 0] > 0.5


def test_split_face_colors_keeps_shared_corners_shared():
    faces = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    colours = np.array([[1.0, 0, 0], [0, 0, 1.0], [1.0, 0, 0]])
    source, new_faces, new_colours = split_face_colors(faces, colours)
    assert source.tolist() == [0, 0, 1, 2, 2, 3, 4]  # 0 and 2 twice (red and blue), in order
    np.testing.assert_array_equal(source[new_faces], faces)
    np.testing.assert_array_equal(new_colours[new_faces], np.repeat(colours[:, None], 3, axis=1))
