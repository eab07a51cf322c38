"""Datasets people train on (docs/datasets.md): OpenCV cameras, NeRF-synthetic splits, COCO
and BOP annotations. Each is checked against the pixels drawn, not against its own numbers."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_batch_datasets import _batch, _fill_triangles, _grow, _lshape, _project, _rgba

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


# -- item: NeRF-synthetic splits -------------------------------------------------------------------


def _blender_read(folder: Path, split: str) -> list[tuple[Path, np.ndarray, float]]:
    """What NeRF-synthetic readers (nerfstudio's blender parser, 3D Gaussian Splatting,
    instant-ngp) take from transforms_<split>.json: for each frame, its image (file_path with
    ".png" added, "./" dropped), its camera-to-world matrix and the focal length from
    camera_angle_x and the image's width."""
    meta = json.loads((folder / f"transforms_{split}.json").read_text())
    out = []
    for frame in meta["frames"]:
        image = folder / (frame["file_path"].replace("./", "") + ".png")
        w = _rgba(image).shape[1]
        focal = 0.5 * w / np.tan(0.5 * float(meta["camera_angle_x"]))
        out.append((image, np.array(frame["transform_matrix"], float), focal))
    return out


def test_split_files_are_disjoint_complete_and_read_as_blender_scenes(lshape, tmp_path):
    out = tmp_path / "out"
    args = [lshape, "-o", out, "--random", "10", "--seed", "4", "--size", "48x40", "--outputs", "color,alpha"]
    assert _batch(*args, "--split", "0.6,0.2,0.2") == 0
    folder = out / "lshape"
    doc = json.loads((folder / "transforms.json").read_text())
    by_image = {str(folder / f["file_path"]): f for f in doc["frames"]}
    seen: list[str] = []
    for split, count in (("train", 6), ("val", 2), ("test", 2)):
        frames = _blender_read(folder, split)
        assert len(frames) == count
        for image, c2w, focal in frames:
            assert image.is_file(), f"{split}: {image} does not exist"
            assert np.array_equal(c2w, by_image[str(image)]["transform_matrix"])
            assert focal == pytest.approx(doc["fl_x"])
            seen.append(str(image))
    assert sorted(seen) == sorted(by_image)  # disjoint and together complete
    # Each split's numbers alone still show its images' cameras (camera_angle_x, no fl_x).
    scene, _ = batch.load_model(lshape)
    vertices, faces = _world_mesh(scene)
    train = json.loads((folder / "transforms_train.json").read_text())
    bare = {
        "camera_angle_x": train["camera_angle_x"],
        "w": 48,
        "h": 40,
        "fl_y": doc["fl_y"],
        "cx": 24,
        "cy": 20,
    }
    for image, c2w, _ in _blender_read(folder, "train"):
        uv, _ = _project(bare, {"transform_matrix": c2w.tolist()}, vertices)
        _assert_on_drawn(uv, faces, _rgba(image)[..., 3] > 0, image.name)


def test_split_is_seeded(lshape, tmp_path):
    def split_of(seed: int) -> list[list[str]]:
        out = tmp_path / f"seed{seed}"
        assert (
            _batch(
                lshape,
                "-o",
                out,
                "--orbit",
                "12",
                "--size",
                "16x16",
                "--split",
                "0.5,0.25,0.25",
                "--seed",
                seed,
            )
            == 0
        )
        return [
            [
                f["file_path"]
                for f in json.loads((out / "lshape" / f"transforms_{s}.json").read_text())["frames"]
            ]
            for s in ("train", "val", "test")
        ]

    first = split_of(1)
    assert [len(s) for s in first] == [6, 3, 3]
    assert split_of(1) == first
    assert split_of(2) != first
    assert batch.splits.assign_splits(7, (1, 0, 0), 3) == {"train": list(range(7)), "val": [], "test": []}
    assert [len(v) for v in batch.splits.assign_splits(7, (0.5, 0.25, 0.25), 0).values()] == [
        3,
        2,
        2,
    ]  # 3.5, 1.75, 1.75: the largest remainders


@pytest.mark.parametrize("text", ["0.8,0.1", "0.8,0.1,0.2", "a,b,c", "1.2,-0.1,-0.1"])
def test_a_bad_split_is_refused_in_one_line(lshape, tmp_path, capsys, text):
    assert _batch(lshape, "-o", tmp_path / "out", "--orbit", "2", "--split", text) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--split" in err and repr(text) in err
    assert not (tmp_path / "out").exists()


def test_split_files_are_written_on_resume_and_removed_by_a_run_without_split(lshape, tmp_path):
    out = tmp_path / "out"
    args = [lshape, "-o", out, "--orbit", "4", "--size", "16x16"]
    assert _batch(*args) == 0
    assert _batch(*args, "--resume", "--split", "0.5,0.5,0") == 0  # frames done, the files not yet
    assert len(json.loads((out / "lshape" / "transforms_val.json").read_text())["frames"]) == 2
    assert _batch(*args) == 0
    assert not list((out / "lshape").glob("transforms_*.json"))
