"""What a batch dataset must show: each image the camera its transforms.json says, lights fixed
in the world, the folder's settings checked by --resume, depth 0 where nothing is drawn, the
table from id to object name, and nothing written when there is nothing to render."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from glphong import batch
from glphong.cli import main


def _ball(path: Path, subdivisions: int = 3) -> Path:
    import trimesh

    trimesh.creation.icosphere(subdivisions).export(path)
    return path


def _lshape(path: Path) -> Path:
    """An asymmetric mesh: a mirrored or flipped camera would miss it."""
    import trimesh

    big = trimesh.creation.box((1.0, 0.6, 0.5))
    small = trimesh.creation.box((0.4, 0.5, 0.3))
    small.apply_translation((0.55, 0.45, 0.1))
    trimesh.util.concatenate([big, small]).export(path)
    return path


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("models")
    _lshape(folder / "lshape.ply")
    _ball(folder / "ball.obj")
    return folder


def _batch(*args) -> int:
    return main(["batch", *map(str, args), "--quiet"])


def _rgba(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA")).copy()


def _project(doc: dict, frame: dict, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((V, 2) pixel coordinates, u right and v down from the top left corner; (V,) depth
    along the viewing axis) of world `vertices` by the numbers of a transforms.json alone:
    camera_angle_x or fl_x, fl_y, cx, cy and the camera-to-world transform_matrix in OpenGL
    axes (x right, y up, looking along -z)."""
    w = frame.get("w", doc["w"])
    fl_x = frame.get("fl_x", doc.get("fl_x"))
    if fl_x is None:
        fl_x = w / 2 / np.tan(frame.get("camera_angle_x", doc["camera_angle_x"]) / 2)
    fl_y, cx, cy = (frame.get(k, doc[k]) for k in ("fl_y", "cx", "cy"))
    c2w = np.array(frame["transform_matrix"])
    cam = (np.c_[vertices, np.ones(len(vertices))] @ np.linalg.inv(c2w).T)[:, :3]
    depth = -cam[:, 2]
    assert depth.min() > 0, "a vertex behind the camera"
    return np.c_[cx + fl_x * cam[:, 0] / depth, cy - fl_y * cam[:, 1] / depth], depth


def test_views_without_target_look_at_the_models_centre(models, tmp_path):
    path = tmp_path / "views.json"
    path.write_text(json.dumps([{"eye": [0.5, 1.0, 3.0]}, {"eye": [-3, 0.2, 0.4], "fov": 40}]))
    views = batch.load_views(path)
    assert views[0].target is None
    out = tmp_path / "out"
    assert _batch(models / "lshape.ply", "-o", out, "--views", path, "--size", "48x48") == 0
    centre, _ = batch.load_model(models / "lshape.ply")[0].bounding_sphere()
    doc = json.loads((out / "lshape" / "transforms.json").read_text())
    for frame, eye in zip(doc["frames"], ([0.5, 1.0, 3.0], [-3, 0.2, 0.4])):
        c2w = np.array(frame["transform_matrix"])
        assert np.allclose(c2w[:3, 3], eye)
        to_centre = (centre - c2w[:3, 3]) / np.linalg.norm(centre - c2w[:3, 3])
        assert np.allclose(-c2w[:3, 2], to_centre, atol=1e-9)  # looking along -z, at the centre


# -- depth files, ids, nothing to render ----------------------------------------------------------


def test_dataset_depth_files_hold_0_where_nothing_is_drawn(models, tmp_path):
    out = tmp_path / "out"
    assert (
        _batch(
            models / "ball.obj",
            "-o",
            out,
            "--orbit",
            "2",
            "--size",
            "40x40",
            "--outputs",
            "color,alpha,depth",
        )
        == 0
    )
    for k in range(2):
        depth = np.load(out / "ball" / "depth" / f"{k:05d}.npy")
        alpha = _rgba(out / "ball" / "images" / f"{k:05d}.png")[..., 3]
        assert depth.dtype == np.float32 and np.isfinite(depth).all()
        assert np.array_equal(depth == 0, alpha == 0) and (depth > 0).any() and (depth == 0).any()
    # The API keeps inf where nothing is drawn.
    scene, _ = batch.load_model(models / "ball.obj")
    cams = batch.view_cameras(scene, batch.orbit(1), batch.BatchOptions(40, 40))
    _, _, frame = next(batch.iter_frames(scene, cams, outputs=("color", "depth")))
    assert np.isinf(frame["depth"]).any() and not (frame["depth"] == 0).any()


@pytest.mark.parametrize("kind", ["missing", "empty", "no_models"])
def test_nothing_to_render_writes_nothing(tmp_path, capsys, kind):
    """A folder that does not exist, or holds no model file, is refused (naming it) before
    anything is written, alone or beside a model that renders."""
    source = tmp_path / "nosuch_dir"
    if kind != "missing":
        source.mkdir()
        if kind == "no_models":
            (source / "notes.txt.bak").write_text("not a model")
            (source / "image.png").write_bytes(b"\x89PNG")
    out = tmp_path / "out"
    for inputs in ([source], [_ball(tmp_path / "ball.obj", 1), source]):
        assert main(["batch", *map(str, inputs), "-o", str(out), "--orbit", "2"]) == 1
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("glphong batch: error: models:")
        assert "nosuch_dir" in err and "nothing to render from it, nothing written" in err
        assert not out.exists()
