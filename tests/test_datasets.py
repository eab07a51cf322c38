"""Datasets people train on (docs/datasets.md): OpenCV cameras, NeRF-synthetic splits, COCO
and BOP annotations. Each is checked against the pixels drawn, not against its own numbers."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_batch_datasets import _fill_triangles, _grow, _lshape, _project

import glphong
from glphong import batch


@pytest.fixture(scope="module")
def lshape(tmp_path_factory) -> Path:
    return _lshape(tmp_path_factory.mktemp("models") / "lshape.ply")


def _project_opencv(K: np.ndarray, Rt: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(V, 2) of world `vertices` through K [R | t], moved by half a pixel to coordinates from
    the image's top left corner (pixel (i, j) then covers [j, j + 1) x [i, i + 1))."""
    cam = vertices @ Rt[:, :3].T + Rt[:, 3]
    assert cam[:, 2].min() > 0, "a vertex behind the camera (OpenCV looks along +z)"
    p = cam @ K.T
    return p[:, :2] / p[:, 2:] + 0.5


def _assert_on_drawn(uv: np.ndarray, faces: np.ndarray, drawn: np.ndarray, what: str) -> None:
    """Projected vertices `uv` (corner coordinates) land on drawn pixels and their triangles
    cover the drawn region."""
    h, w = drawn.shape
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    assert inside.mean() > 0.99, f"{what}: the camera misses the model"
    i, j = np.floor(uv[inside, 1]).astype(int), np.floor(uv[inside, 0]).astype(int)
    on = _grow(drawn)[i, j].mean()
    assert on > 0.99, f"{what}: {on:.1%} of the vertices land on drawn pixels"
    silhouette = _fill_triangles(uv, faces, w, h)
    iou = (silhouette & drawn).sum() / (silhouette | drawn).sum()
    assert iou > 0.95, f"{what}: the projected model covers {iou:.1%} of the drawn region"


def _world_mesh(scene) -> tuple[np.ndarray, np.ndarray]:
    parts = [(o.transform, o.mesh) for o in scene.objects]
    vertices = np.concatenate([m.vertices @ t[:3, :3].T + t[:3, 3] for t, m in parts])
    offsets = np.cumsum([0] + [len(m.vertices) for _, m in parts])
    return vertices, np.concatenate([m.faces + k for (_, m), k in zip(parts, offsets)])


# -- item: OpenCV cameras --------------------------------------------------------------------------


def test_opencv_camera_of_the_centred_camera():
    cam = glphong.Camera((1, 2, 3), (0, 0, 0), fov_y=40, width=64, height=48)
    K = cam.intrinsics_opencv()
    assert K[0, 2] == 31.5 and K[1, 2] == 23.5 and K[2].tolist() == [0, 0, 1]
    assert K[0, 0] == pytest.approx(24 / np.tan(np.radians(20))) and K[0, 0] == pytest.approx(K[1, 1])
    Rt = cam.extrinsics_opencv()
    R, t = Rt[:, :3], Rt[:, 3]
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1)
    assert np.allclose(R @ np.array([1.0, 2, 3]) + t, 0)  # the eye is the origin
    assert np.allclose(R @ (-np.array([1.0, 2, 3]) / np.sqrt(14)), [0, 0, 1])  # looking along +z
    up_in_cam = R @ np.array([0.0, 1, 0])
    assert up_in_cam[1] < 0  # world up is image up: OpenCV's y points down
    with pytest.raises(glphong.InvalidValueError, match="orthographic"):
        glphong.Camera((0, 0, 5), (0, 0, 0), projection="orthographic", height_world=2).intrinsics_opencv()


@pytest.mark.parametrize("case", ["wide", "tall", "pinhole", "tile"])
def test_opencv_camera_projects_vertices_onto_their_drawn_pixels(lshape, case):
    """K [R | t] puts the model's vertices on the pixels drawn, and agrees to 1e-9 px with the
    transforms.json numbers (pixel corners) moved by half a pixel."""
    scene, _ = batch.load_model(lshape)
    vertices, faces = _world_mesh(scene)
    eye, target = (2.2, 1.4, 2.9), (0.15, 0.05, 0.0)
    cam = {
        "wide": glphong.Camera(eye, target, fov_y=38, width=96, height=64),
        "tall": glphong.Camera((-2.5, -1.2, 2.4), target, up=(0.2, 1, 0), fov_y=45, width=56, height=88),
        "pinhole": glphong.Camera.pinhole(eye, target, (0, 1, 0), 30.0, 36.0, 20.0, 90, 60),
        "tile": glphong.Camera(eye, target, fov_y=38, width=40, height=30, window=(31, 17, 96, 64)),
    }[case]
    alpha = glphong.render(replace(scene, camera=cam), outputs=("color", "alpha")).alpha
    uv = _project_opencv(cam.intrinsics_opencv(), cam.extrinsics_opencv(), vertices)
    if case == "tile":  # only part of the model is in the tile: check that part by pixels
        full = glphong.Camera(eye, target, fov_y=38, width=96, height=64)
        uv_full = _project_opencv(full.intrinsics_opencv(), full.extrinsics_opencv(), vertices)
        assert np.allclose(uv, uv_full - [31, 17], atol=1e-9)
        i, j = np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int)
        inside = (i >= 0) & (i < 30) & (j >= 0) & (j < 40)
        assert inside.sum() > 20
        assert _grow(alpha > 0)[i[inside], j[inside]].mean() > 0.99
        return
    _assert_on_drawn(uv, faces, alpha > 0, case)
    doc = batch.transforms([cam], ["x.png"])
    corner, _ = _project(doc, doc["frames"][0], vertices)
    assert np.abs(uv - corner).max() < 1e-9
