"""Datasets people train on (docs/datasets.md): OpenCV cameras, NeRF-synthetic splits, COCO
and BOP annotations. Each is checked against the pixels drawn, not against its own numbers."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import glphong
from glphong import batch

from support.commands import run_batch
from support.datasets import fill_triangles, grow, project, read_rgba
from support.models import write_lshape


@pytest.fixture(scope="module")
def lshape(tmp_path_factory) -> Path:
    return write_lshape(tmp_path_factory.mktemp("models") / "lshape.ply")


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
    on = grow(drawn)[i, j].mean()
    assert on > 0.99, f"{what}: {on:.1%} of the vertices land on drawn pixels"
    silhouette = fill_triangles(uv, faces, w, h)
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
        assert grow(alpha > 0)[i[inside], j[inside]].mean() > 0.99
        return
    _assert_on_drawn(uv, faces, alpha > 0, case)
    doc = batch.transforms([cam], ["x.png"])
    corner, _ = project(doc, doc["frames"][0], vertices)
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
        w = read_rgba(image).shape[1]
        focal = 0.5 * w / np.tan(0.5 * float(meta["camera_angle_x"]))
        out.append((image, np.array(frame["transform_matrix"], float), focal))
    return out


def test_split_files_are_disjoint_complete_and_read_as_blender_scenes(lshape, tmp_path):
    out = tmp_path / "out"
    args = [lshape, "-o", out, "--random", "10", "--seed", "4", "--size", "48x40", "--outputs", "color,alpha"]
    assert run_batch(*args, "--split", "0.6,0.2,0.2") == 0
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
        uv, _ = project(bare, {"transform_matrix": c2w.tolist()}, vertices)
        _assert_on_drawn(uv, faces, read_rgba(image)[..., 3] > 0, image.name)


def test_split_is_seeded(lshape, tmp_path):
    def split_of(seed: int) -> list[list[str]]:
        out = tmp_path / f"seed{seed}"
        assert (
            run_batch(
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
    assert run_batch(lshape, "-o", tmp_path / "out", "--orbit", "2", "--split", text) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--split" in err and repr(text) in err
    assert not (tmp_path / "out").exists()


def test_split_files_are_written_on_resume_and_removed_by_a_run_without_split(lshape, tmp_path):
    out = tmp_path / "out"
    args = [lshape, "-o", out, "--orbit", "4", "--size", "16x16"]
    assert run_batch(*args) == 0
    assert run_batch(*args, "--resume", "--split", "0.5,0.5,0") == 0  # frames done, the files not yet
    assert len(json.loads((out / "lshape" / "transforms_val.json").read_text())["frames"]) == 2
    assert run_batch(*args) == 0
    assert not list((out / "lshape").glob("transforms_*.json"))


# -- item: COCO and BOP annotations ----------------------------------------------------------------


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> Path:
    """Two named objects placed by their nodes, one hiding part of the other in some views."""
    import trimesh

    tm = trimesh.Scene()
    tm.add_geometry(trimesh.creation.box((1.0, 0.4, 0.6)), node_name="slab")
    tm.add_geometry(
        trimesh.creation.icosphere(2, radius=0.4),
        node_name="ball",
        transform=glphong.transforms.translate(0.6, 0.45, 0.2),
    )
    glb = tmp_path_factory.mktemp("pair") / "pair.glb"
    glb.write_bytes(tm.export(file_type="glb"))
    return glb


def test_rle_strings_are_pycocotools_own(tmp_path):
    from pycocotools import mask as mask_utils

    from glphong.batch.annotations import encode_rle, mask_box

    rng = np.random.default_rng(5)
    masks = [np.zeros((7, 5), bool), np.ones((7, 5), bool), np.eye(6, 9, dtype=bool)]
    masks += [rng.random((31, 67)) < p for p in (0.02, 0.5, 0.97)]
    blob = np.zeros((120, 90), bool)
    blob[10:100, 20:85] = True  # long runs: counts past 32, differences of either sign
    blob[40:45, 3:7] = True
    masks.append(blob)
    wide = np.ones((300, 420), bool)  # runs past 2**15 (four characters), then short ones after
    wide[150:152, 200:] = False
    wide[7, 3] = False
    masks += [wide, ~wide, rng.random((1, 700)) < 0.5, rng.random((700, 1)) < 0.5]
    for mask in masks:
        ours = encode_rle(mask)
        theirs = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
        assert ours["counts"] == theirs["counts"].decode() and ours["size"] == list(theirs["size"])
        assert np.array_equal(mask_utils.decode({**ours, "counts": ours["counts"].encode()}), mask)
        if mask.any():
            assert mask_box(mask) == mask_utils.toBbox(theirs).tolist()


def test_bop_depth_and_mask_pngs_decode_to_every_pixel(tmp_path):
    """The depth PNG (Up-filtered, worked inside the box of what is drawn) decodes to
    depth_counts at every pixel and the mask PNG to 255 on the mask, wherever the box lies:
    touching each border, one pixel, the whole image, nothing drawn."""
    from PIL import Image

    from glphong.batch.annotations import depth_counts, encode_png_depth, encode_png_mask, mask_box

    rng = np.random.default_rng(2)
    h, w = 23, 31
    shapes = [(slice(0, 9), slice(4, 12)), (slice(15, 23), slice(20, 31)), (slice(5, 6), slice(7, 8))]
    shapes += [(slice(0, 23), slice(0, 31)), (slice(3, 20), slice(0, 5)), (slice(0, 0), slice(0, 0))]
    for rows, cols in shapes:
        drawn = np.zeros((h, w), bool)
        drawn[rows, cols] = rng.random(drawn[rows, cols].shape) < 0.8
        depth = np.where(drawn, rng.uniform(0.5, 6.0, (h, w)), np.inf).astype(np.float32)
        box = mask_box(drawn)
        for scale, name in ((1000.0, "depth"), (1e4, "far")):
            path = tmp_path / f"{name}.png"
            path.write_bytes(encode_png_depth(depth, scale, box))
            with Image.open(path) as im:
                assert im.mode == "I;16" and im.size == (w, h)
                got = np.asarray(im).astype(np.uint16)
            assert np.array_equal(got, depth_counts(depth, scale)), (rows, cols, scale)
            assert np.array_equal(got > 0, drawn)
        path = tmp_path / "mask.png"
        path.write_bytes(encode_png_mask(drawn, box))
        with Image.open(path) as im:
            assert im.mode == "L"
            assert np.array_equal(np.asarray(im), np.where(drawn, 255, 0).astype(np.uint8))


def test_coco_masks_boxes_and_areas_are_the_id_channel(pair, tmp_path):
    from pycocotools import mask as mask_utils
    from pycocotools.coco import COCO

    out = tmp_path / "out"
    args = ["-o", out, "--random", "6", "--seed", "1", "--size", "80x60", "--annotations", "coco"]
    assert run_batch(pair, *args, "--outputs", "color,object_id") == 0
    folder = out / "pair"
    coco = COCO(str(folder / "coco.json"))
    names = {o["id"]: o["name"] for o in json.loads((folder / "ids.json").read_text())["objects"]}
    assert sorted(names.values()) == ["ball", "slab"]
    assert [c["name"] for c in coco.loadCats(coco.getCatIds())] == [names[0], names[1]]  # object order
    assert sorted(coco.getImgIds()) == list(range(6))
    n_anns = 0
    for image in coco.loadImgs(coco.getImgIds()):
        assert (folder / image["file_name"]).is_file()
        ids = glphong.load_ids(folder / "ids" / f"{image['id']:05d}.png")
        assert (image["height"], image["width"]) == ids.shape
        anns = coco.loadAnns(coco.getAnnIds(imgIds=image["id"]))
        assert sorted(a["object_id"] for a in anns) == sorted(set(np.unique(ids)) - {-1})
        for ann in anns:
            truth = ids == ann["object_id"]
            assert np.array_equal(coco.annToMask(ann).astype(bool), truth)
            assert coco.loadCats(ann["category_id"])[0]["name"] == names[ann["object_id"]]
            rows, cols = np.nonzero(truth)
            box = [cols.min(), rows.min(), cols.max() - cols.min() + 1, rows.max() - rows.min() + 1]
            assert ann["bbox"] == box == mask_utils.toBbox(ann["segmentation"]).tolist()
            assert ann["area"] == truth.sum() == mask_utils.area(ann["segmentation"])
            assert ann["iscrowd"] == 0
            n_anns += 1
    assert n_anns >= 8
    # Without the ids among --outputs the channel is still drawn for the annotations.
    assert run_batch(pair, *args, "-o", tmp_path / "bare") == 0
    assert not (tmp_path / "bare" / "pair" / "ids").exists()
    assert (tmp_path / "bare" / "pair" / "coco.json").read_bytes() == (folder / "coco.json").read_bytes()


def _bop(folder: Path) -> tuple[dict, dict, dict]:
    """scene_camera, scene_gt, scene_gt_info as bop_toolkit's inout reads them: int keys,
    cam_K and cam_R_* 3 x 3, cam_t_* 3 x 1."""

    def load(name):
        doc = json.loads((folder / name).read_text())
        return {int(k): v for k, v in doc.items()}

    cams, gts, infos = load("scene_camera.json"), load("scene_gt.json"), load("scene_gt_info.json")
    for cam in cams.values():
        cam["cam_K"] = np.array(cam["cam_K"]).reshape(3, 3)
        cam["cam_R_w2c"] = np.array(cam["cam_R_w2c"]).reshape(3, 3)
        cam["cam_t_w2c"] = np.array(cam["cam_t_w2c"]).reshape(3, 1)
    for gt in gts.values():
        for g in gt:
            g["cam_R_m2c"] = np.array(g["cam_R_m2c"]).reshape(3, 3)
            g["cam_t_m2c"] = np.array(g["cam_t_m2c"]).reshape(3, 1)
    return cams, gts, infos


def _surface_points(mesh, n: int = 3000) -> np.ndarray:
    """`n` points spread over the triangles of `mesh` (its own coordinates), corners included."""
    rng = np.random.default_rng(0)
    tri = mesh.vertices[mesh.faces[rng.integers(0, len(mesh.faces), n)]]
    a, b = rng.random((2, n, 1))
    flip = (a + b) > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    points = tri[:, 0] + a * (tri[:, 1] - tri[:, 0]) + b * (tri[:, 2] - tri[:, 0])
    return np.concatenate([mesh.vertices, points])


def _grey(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im).copy()


def test_bop_poses_put_each_objects_vertices_on_its_pixels(pair, tmp_path):
    out = tmp_path / "out"
    args = ["-o", out, "--random", "6", "--seed", "2", "--size", "96x72", "--annotations", "bop"]
    assert run_batch(pair, *args, "--outputs", "color,depth,object_id") == 0
    folder = out / "pair"
    cams, gts, infos = _bop(folder / "bop")
    scene, _ = batch.load_model(pair)
    assert sorted(cams) == sorted(gts) == sorted(infos) == list(range(6))
    occluded = 0
    for i in range(6):
        K, scale = cams[i]["cam_K"], cams[i]["depth_scale"]
        depth_mm = _grey(folder / "bop" / "depth" / f"{i:06d}.png").astype(float) * scale
        ids = glphong.load_ids(folder / "ids" / f"{i:05d}.png")
        # depth PNG times depth_scale is the depth channel in millimetres, 0 where nothing
        truth = np.load(folder / "depth" / f"{i:05d}.npy").astype(float) * 1000
        assert np.array_equal(depth_mm > 0, truth > 0) and np.array_equal(truth > 0, ids >= 0)
        assert np.abs(depth_mm - truth).max() <= scale / 2 + 1e-6 * truth.max()
        rgb = read_rgba(folder / "bop" / "rgb" / f"{i:06d}.png")[..., :3]
        assert np.array_equal(rgb, read_rgba(folder / "images" / f"{i:05d}.png")[..., :3])
        assert [g["obj_id"] for g in gts[i]] == [1, 2]
        for k, (obj, gt, info) in enumerate(zip(scene.objects, gts[i], infos[i])):
            visib = _grey(folder / "bop" / "mask_visib" / f"{i:06d}_{k:06d}.png")
            assert set(np.unique(visib)) <= {0, 255} and np.array_equal(visib > 0, ids == k)
            assert info["px_count_visib"] == (ids == k).sum()
            if info["px_count_visib"] == 0:
                continue
            # points of the object's own surface, in millimetres, through its pose and K
            cam = (_surface_points(obj.mesh) * 1000) @ gt["cam_R_m2c"].T + gt["cam_t_m2c"].T
            uv = _project_opencv(K, np.c_[np.eye(3), np.zeros(3)], cam)
            i_, j_ = np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int)
            assert (i_ >= 0).all() and (i_ < 72).all() and (j_ >= 0).all() and (j_ < 96).all()
            assert grow(depth_mm > 0)[i_, j_].mean() > 0.99  # something is drawn where each vertex lands
            seen = np.abs(depth_mm[i_, j_] - cam[:, 2]) < 0.02 * cam[:, 2]  # the vertex itself is seen
            assert seen.sum() > 50
            assert grow(visib > 0)[i_[seen], j_[seen]].mean() > 0.99
            hidden = cam[:, 2] > depth_mm[i_, j_] * 1.05  # behind what is drawn there
            occluded += hidden.any()
            assert 0 < info["visib_fract"] <= 1
            rows, cols = np.nonzero(ids == k)
            assert info["bbox_visib"] == [cols.min(), rows.min(), np.ptp(cols) + 1, np.ptp(rows) + 1]
            x, y, w, h = info["bbox_obj"]
            box = np.r_[uv.min(0), uv.max(0)]
            assert np.abs(box - [x, y, x + w, y + h]).max() <= 1.5
            if info["visib_fract"] == 1:
                assert info["px_count_all"] == info["px_count_visib"]
            # the object's pose: the camera's world-to-camera pose after the object's transform
            m = obj.transform
            assert np.allclose(gt["cam_R_m2c"], cams[i]["cam_R_w2c"] @ m[:3, :3])
            t_m2c = cams[i]["cam_R_w2c"] @ m[:3, 3:] * 1000 + cams[i]["cam_t_w2c"]
            assert np.allclose(gt["cam_t_m2c"], t_m2c)
    assert occluded, "no view hides a part of an object: the test shows nothing of occlusion"


def test_bop_counts_the_whole_silhouette_beyond_the_image(lshape, tmp_path):
    views = tmp_path / "views.json"
    views.write_text(
        json.dumps([{"eye": [0.5, 0.3, 1.1], "target": [0.4, 0.2, 0]}, {"eye": [0.6, 0.9, 3.5]}])
    )
    out = tmp_path / "out"
    assert run_batch(lshape, "-o", out, "--views", views, "--size", "64x48", "--annotations", "bop") == 0
    cams, gts, infos = _bop(out / "lshape" / "bop")
    scene, _ = batch.load_model(lshape)
    cut, whole = infos[0][0], infos[1][0]
    assert cut["px_count_all"] > cut["px_count_valid"] == cut["px_count_visib"] and cut["visib_fract"] < 1
    assert whole["px_count_all"] == whole["px_count_valid"] == whole["px_count_visib"]
    assert whole["visib_fract"] == 1
    for i, info in ((0, cut), (1, whole)):
        cam = (scene.objects[0].mesh.vertices * 1000) @ gts[i][0]["cam_R_m2c"].T + gts[i][0]["cam_t_m2c"].T
        uv = _project_opencv(cams[i]["cam_K"], np.c_[np.eye(3), np.zeros(3)], cam)
        x, y, w, h = info["bbox_obj"]
        assert np.abs(np.r_[uv.min(0), uv.max(0)] - [x, y, x + w, y + h]).max() <= 1.5
    x, y, w, h = cut["bbox_obj"]
    assert x < 0 or y < 0 or x + w > 64 or y + h > 48


def test_bop_unit_scales_millimetres(lshape, tmp_path):
    docs = {}
    for unit in ("m", "mm"):
        out = tmp_path / unit
        assert (
            run_batch(
                lshape,
                "-o",
                out,
                "--orbit",
                "2",
                "--size",
                "32x24",
                "--annotations",
                "bop",
                "--bop-unit",
                unit,
            )
            == 0
        )
        docs[unit] = _bop(out / "lshape" / "bop")
    (cm, gm, _), (cmm, gmm, _) = docs["m"], docs["mm"]
    assert np.allclose(gm[0][0]["cam_t_m2c"], 1000 * gmm[0][0]["cam_t_m2c"])
    assert cm[0]["depth_scale"] == pytest.approx(1000 * cmm[0]["depth_scale"])
    assert np.allclose(cm[1]["cam_K"], cmm[1]["cam_K"])


@pytest.mark.parametrize(
    "flags, named",
    [
        (["--annotations", "yolo"], "--annotations"),
        (["--annotations", "bop", "--bop-unit", "km"], "--bop-unit"),
    ],
)
def test_bad_annotation_flags_are_refused_in_one_line(lshape, tmp_path, capsys, flags, named):
    assert run_batch(lshape, "-o", tmp_path / "out", "--orbit", "2", *flags) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and repr(flags[-1]) in err
    assert not (tmp_path / "out").exists()


def test_annotations_are_complete_after_resume_and_removed_without(pair, tmp_path):
    out = tmp_path / "out"
    args = [pair, "-o", out, "--orbit", "4", "--size", "40x30", "--annotations", "coco,bop"]
    assert run_batch(*args) == 0
    first = (
        (out / "pair" / "coco.json").read_bytes(),
        (out / "pair" / "bop" / "scene_gt_info.json").read_bytes(),
    )
    (out / "pair" / "images" / "00002.png").unlink()
    (out / "pair" / "coco.json").unlink()
    assert run_batch(*args, "--resume") == 0  # every frame's annotations, not only the redrawn one's
    assert (
        (out / "pair" / "coco.json").read_bytes(),
        (out / "pair" / "bop" / "scene_gt_info.json").read_bytes(),
    ) == first
    assert run_batch(pair, "-o", out, "--orbit", "4", "--size", "40x30") == 0
    assert not (out / "pair" / "coco.json").exists() and not list((out / "pair" / "bop").rglob("*.*"))


# -- item: randomisation ---------------------------------------------------------------------------


def _images(folder: Path) -> list[bytes]:
    return [p.read_bytes() for p in sorted((folder / "images").glob("*.png"))]


def _backgrounds(folder: Path) -> Path:
    from PIL import Image

    folder.mkdir()
    rng = np.random.default_rng(0)
    Image.fromarray((rng.random((50, 70, 3)) * 255).astype(np.uint8)).save(folder / "noise.png")
    Image.fromarray(np.full((30, 40, 3), (200, 40, 30), np.uint8)).save(folder / "red.jpg")
    return folder


@pytest.mark.parametrize("what", ["lights", "materials", "background", "lights,materials,background"])
def test_randomize_is_seeded_and_differs_between_views(lshape, tmp_path, what):
    views = tmp_path / "views.json"
    views.write_text(json.dumps([{"eye": [0.6, 0.9, 3.5]}] * 4))  # one camera: only the draws differ
    args = [lshape, "--views", views, "--size", "48x40", "--randomize", what]

    def run(name: str, seed: int) -> list[bytes]:
        assert run_batch(*args, "-o", tmp_path / name, "--seed", seed) == 0
        return _images(tmp_path / name / "lshape")

    first = run("a", 3)
    assert run("b", 3) == first  # the same seed, the same images
    other = run("c", 4)
    assert all(x != y for x, y in zip(first, other))  # another seed, others
    assert len(set(first)) == 4  # the views of one run differ
    plain = tmp_path / "plain"
    assert run_batch(lshape, "--views", views, "--size", "48x40", "-o", plain) == 0
    assert _images(plain / "lshape")[0] not in first
    records = [
        f["randomize"]
        for f in json.loads((tmp_path / "a" / "lshape" / "transforms.json").read_text())["frames"]
    ]
    assert sorted(records[0]) == sorted(what.split(","))


def test_two_models_of_one_file_name_draw_differently(lshape, tmp_path):
    """A view's draws are seeded by the model's output name, which is unique in a batch:
    a/lshape.ply and b/lshape.ply (the same mesh) come out as lshape and lshape-2, with other
    lights; iter_models draws each as the batch does."""
    import shutil

    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        shutil.copy(lshape, tmp_path / folder / "lshape.ply")
    models = [tmp_path / "a" / "lshape.ply", tmp_path / "b" / "lshape.ply"]
    options = batch.BatchOptions(width=48, height=40, randomize=("lights",), seed=2)
    views = batch.orbit(2)
    assert not batch.render_models(models, tmp_path / "out", views, options).failed
    first, second = _images(tmp_path / "out" / "lshape"), _images(tmp_path / "out" / "lshape-2")
    assert all(x != y for x, y in zip(first, second))
    got = {(name, i): frame for name, i, _, frame in batch.iter_models(models, views, options)}
    for name in ("lshape", "lshape-2"):
        for i in range(2):
            png = read_rgba(tmp_path / "out" / name / "images" / f"{i:05d}.png")[..., :3]
            assert np.array_equal(got[name, i], png), (name, i)


def test_a_frame_is_reproduced_alone_from_its_recorded_values(pair, tmp_path):
    """Frame 2 drawn again from transforms.json alone (its camera and "randomize" record, no
    seed) equals the image of the run, lights, materials and the background image included."""
    from glphong.batch.randomize import composite, frame_scene, load_background

    out = tmp_path / "out"
    bgs = _backgrounds(tmp_path / "bgs")
    args = [
        "-o",
        out,
        "--random",
        "4",
        "--seed",
        "8",
        "--size",
        "64x48",
        "--randomize",
        "lights,materials,background",
    ]
    assert run_batch(pair, *args, "--backgrounds", bgs) == 0
    doc = json.loads((out / "pair" / "transforms.json").read_text())
    scene, _ = batch.load_model(pair)
    views = batch.random_views(4, seed=8)
    camera = batch.view_cameras(scene, views, batch.BatchOptions(64, 48))[2]
    frame = doc["frames"][2]
    assert np.allclose(camera.camera_to_world(), frame["transform_matrix"])
    record = frame["randomize"]
    assert record["background"]["image"] in ("noise.png", "red.jpg")
    drawn = glphong.render(
        replace(frame_scene(scene, record), camera=camera, background=np.zeros(3), background_alpha=0.0),
        outputs=("color", "alpha"),
    )
    color8 = np.rint(drawn.color * 255).astype(np.uint8)
    image = composite(
        {"color": color8, "alpha": drawn.alpha}, load_background(bgs / record["background"]["image"], 64, 48)
    )
    written = read_rgba(out / "pair" / frame["file_path"])[..., :3]
    assert np.array_equal(image["color"], written)
    # and the values drawn are those recorded: lights round the model, materials jittered
    centre, radius = scene.bounding_sphere()
    for light in record["lights"]:
        assert 2 * radius - 1e-9 <= np.linalg.norm(np.array(light["point"]) - centre) <= 4 * radius + 1e-9
    assert len(record["materials"]) == 2 and 1 <= len(record["lights"]) <= 3


def test_composite_is_the_formula_at_every_pixel():
    """`composite` picks the colour or the background where alpha is 1 or 0 and works
    round(colour + (1 - alpha) * background) elsewhere: the counts of the formula at every
    pixel, whatever the alpha (uint8, float32, float64, partly covered, out of [0, 1]), the
    colour (an RGB view of RGBA pixels, colour where alpha is 0) and the background (floats,
    uint8 or `background_words`)."""
    from glphong.batch.randomize import background_counts, background_words, composite

    def formula(color, alpha, background):
        a = alpha.astype(np.float32) / 255 if alpha.dtype == np.uint8 else alpha
        out = (1 - a.astype(np.float32))[..., None] * background_counts(background)
        out += color
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    rng = np.random.default_rng(11)
    for case in range(240):
        h, w = (int(n) for n in rng.integers(1, 24, 2))
        a8 = rng.integers(0, 256, (h, w)).astype(np.uint8)
        a8[rng.random((h, w)) < 0.4], a8[rng.random((h, w)) < 0.4] = 0, 255
        alpha = [a8, a8 * np.float32(1 / 255), a8 / 255.0, rng.random((h, w)) * 1.4 - 0.2][case % 4]
        cover = np.clip(a8 / 255.0 if case % 4 < 3 else alpha, 0, 1)
        color = (rng.random((h, w, 3)) * 255 * cover[..., None]).astype(np.uint8)
        if case % 5 == 0:
            color[rng.random((h, w)) < 0.2] = 9  # colour where nothing is drawn too
        if case % 3 == 0:  # the renderer's layout: the first three channels of RGBA pixels
            color = np.concatenate([color, rng.integers(0, 256, (h, w, 1)).astype(np.uint8)], -1)[..., :3]
        background = [
            rng.random((h, w, 3)).astype(np.float32),
            rng.integers(0, 256, (h, w, 3)).astype(np.uint8),
        ][case % 2]
        want = formula(color, alpha, background)
        frame = {"color": color, "alpha": alpha, "depth": np.zeros((h, w), np.float32)}
        for back in (background, background_words(background)):
            got = composite(frame, back)
            assert sorted(got) == ["color", "depth"], case
            assert got["color"].shape == (h, w, 3) and got["color"].flags.c_contiguous, case
            assert np.array_equal(got["color"], want), case


@pytest.mark.parametrize("what", ["lights,materials", "lights,materials,background"])
def test_iterators_yield_the_randomised_frames_the_batch_writes(lshape, tmp_path, what):
    """iter_models and iter_frames draw each view with the values `glphong batch` draws for
    it (the same seed, model and index): the frame equals the batch's PNG, and differs from the
    frame drawn without --randomize."""
    bgs = _backgrounds(tmp_path / "bgs")
    views = batch.orbit(3)
    fields = {"randomize": what, "seed": 5, "backgrounds": str(bgs) if "background" in what else None}
    options = batch.BatchOptions(width=48, height=40, **fields)
    result = batch.render_models([lshape], tmp_path / "out", views, options)
    assert not result.failed
    written = [read_rgba(tmp_path / "out" / "lshape" / "images" / f"{i:05d}.png")[..., :3] for i in range(3)]
    plain = [f for _, _, _, f in batch.iter_models([lshape], views, batch.BatchOptions(width=48, height=40))]
    got = list(batch.iter_models([lshape], views, options))
    assert [(name, i) for name, i, _, _ in got] == [("lshape", 0), ("lshape", 1), ("lshape", 2)]
    for (_, i, _, frame), image, unrandomised in zip(got, written, plain):
        assert frame.dtype == np.uint8 and frame.shape == (40, 48, 3)
        assert np.array_equal(frame, image), i
        assert not np.array_equal(frame, unrandomised), i
    scene, _ = batch.load_model(lshape)
    cams = batch.view_cameras(scene, views, options)
    frames = batch.iter_frames(scene, cams, model=lshape, outputs=("color", "depth"), **fields)
    for (i, _, frame), image in zip(frames, written):
        assert sorted(frame) == ["color", "depth"] and np.isfinite(frame.depth).any()
        assert np.array_equal(frame.color, image), i
    with pytest.raises(glphong.InvalidValueError, match="--randomize"):
        next(batch.iter_frames(scene, cams, randomize="fog"))


def test_randomize_ranges_come_from_a_toml_table(lshape, tmp_path, capsys):
    config = tmp_path / "ranges.toml"
    config.write_text(
        "[randomize]\nlights = [2, 2]\nlight_intensity = [0.5, 0.5]\nlight_saturation = [0, 0]\n"
        "kd = [1, 1]\nks = [2, 2]\n"
    )
    out = tmp_path / "out"
    args = [lshape, "-o", out, "--orbit", "3", "--size", "24x24", "--randomize", "lights,materials"]
    assert run_batch(*args, "--randomize-config", config) == 0
    scene, _ = batch.load_model(lshape)
    material = scene.objects[0].material
    for frame in json.loads((out / "lshape" / "transforms.json").read_text())["frames"]:
        record = frame["randomize"]
        assert len(record["lights"]) == 2 and all(
            np.allclose(li["intensity"], 0.5) for li in record["lights"]
        )
        assert record["materials"][0]["kd"] == pytest.approx(material.kd)
        assert record["materials"][0]["ks"] == pytest.approx(2 * material.ks)
    # the folder's settings hold the ranges: resumed with others, refused
    config.write_text("[randomize]\nlights = [1, 1]\n")
    assert run_batch(*args, "--randomize-config", config, "--resume") == 1
    assert "--randomize" in capsys.readouterr().err
    config.write_text("[randomize]\nlamps = [1, 2]\n")
    assert run_batch(*args, "--randomize-config", config) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'lamps'" in err


@pytest.mark.parametrize(
    "flags, named",
    [
        (["--randomize", "fog"], "--randomize"),
        (["--randomize", "lights", "--light", "1,2,3"], "--light/--sun"),
        (["--randomize", "lights", "--sun", "1,-1,0"], "--light/--sun"),
        (["--randomize", "lights", "--backgrounds", "BGS"], "--backgrounds"),
        (["--randomize", "background", "--backgrounds", "NOWHERE"], "--backgrounds"),
        (["--randomize", "background", "--outputs", "color,alpha"], "alpha"),
    ],
)
def test_bad_randomize_flags_are_refused_in_one_line(lshape, tmp_path, capsys, flags, named):
    bgs = _backgrounds(tmp_path / "bgs")
    flags = [str(bgs) if f == "BGS" else str(tmp_path / "nowhere") if f == "NOWHERE" else f for f in flags]
    assert run_batch(lshape, "-o", tmp_path / "out", "--orbit", "2", *flags) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err
    assert not (tmp_path / "out").exists()


def test_bop_rgb_is_rgb_beside_rgba_images(lshape, tmp_path):
    """With alpha asked for, images/ are RGBA and BOP's rgb/ still RGB (encoded apart); without,
    rgb/ holds the colour PNG's own bytes."""
    from PIL import Image

    for outputs in ("color,alpha", "color"):
        out = tmp_path / outputs.replace(",", "-")
        args = ["-o", out, "--orbit", "2", "--size", "32x24", "--annotations", "bop", "--outputs", outputs]
        assert run_batch(lshape, *args) == 0
        for i in range(2):
            rgb, image = (
                out / "lshape" / "bop" / "rgb" / f"{i:06d}.png",
                out / "lshape" / "images" / f"{i:05d}.png",
            )
            with Image.open(rgb) as im:
                assert im.mode == "RGB"
            rgba = read_rgba(image)
            full = rgba[..., 3] == 255
            assert full.mean() > 0.1 and np.array_equal(read_rgba(rgb)[full], rgba[full])
            assert (rgb.read_bytes() == image.read_bytes()) == (outputs == "color")
            assert rgb.samefile(image) == (outputs == "color")  # one file: a hard link


def test_bop_rgb_is_written_again_where_links_fail(lshape, tmp_path, monkeypatch):
    """A file system without hard links: rgb/ gets the colour PNG's bytes as its own file, and
    no temporary is left behind."""

    def refuse(src, dst, **kwargs):
        raise OSError(1, "Operation not permitted")

    monkeypatch.setattr("glphong.batch.writing.os.link", refuse)
    out = tmp_path / "out"
    assert run_batch(lshape, "-o", out, "--orbit", "2", "--size", "32x24", "--annotations", "bop") == 0
    for i in range(2):
        rgb, image = (
            out / "lshape" / "bop" / "rgb" / f"{i:06d}.png",
            out / "lshape" / "images" / f"{i:05d}.png",
        )
        assert rgb.read_bytes() == image.read_bytes() and not rgb.samefile(image)
    assert not [p for p in out.rglob("*.tmp")]


def test_a_negative_seed_is_refused_in_one_line(lshape, tmp_path, capsys):
    args = [lshape, "-o", tmp_path / "out", "--orbit", "2", "--split", "0.5,0.5,0", "--seed", "-1"]
    assert run_batch(*args) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--seed" in err and "-1" in err
    assert not (tmp_path / "out").exists()


def test_ray_writes_the_local_engines_dataset_files(pair, tmp_path):
    """Splits, COCO, BOP and randomisation under Ray, writing on the nodes or gathered back:
    the same files, byte for byte, as the local engine's."""
    ray = pytest.importorskip("ray", reason="needs ray (pip install 'glphong[ray]')")
    options = batch.BatchOptions(
        width=40,
        height=30,
        split=(0.5, 0.25, 0.25),
        annotations=("coco", "bop"),
        randomize=("lights", "materials", "background"),
        seed=3,
    )
    views = batch.orbit(4)

    def files(folder: Path) -> dict:
        return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}

    batch.render_models([pair], tmp_path / "local", views, options)
    local = files(tmp_path / "local" / "pair")
    assert "coco.json" in local and "bop/rgb/000003.png" in local and "transforms_test.json" in local
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        for gather in (False, True):
            out = tmp_path / f"ray-{gather}"
            result = batch.render_models([pair], out, views, options, engine="ray", gather=gather)
            assert not result.failed
            assert files(out / "pair") == local
    finally:
        ray.shutdown()
