"""What a batch dataset must show: each image the camera its transforms.json says, lights fixed
in the world, the folder's settings checked by --resume, depth 0 where nothing is drawn, the
table from id to object name, and nothing written when there is nothing to render."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong import batch
from glphong.cli import main

from support.commands import run_batch
from support.datasets import fill_triangles, grow, project, read_rgba
from support.models import write_lshape


def _ball(path: Path, subdivisions: int = 3) -> Path:
    import trimesh

    trimesh.creation.icosphere(subdivisions).export(path)
    return path


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("models")
    write_lshape(folder / "lshape.ply")
    _ball(folder / "ball.obj")
    return folder


def assert_images_show_their_cameras(folder: Path, model: Path) -> int:
    """Every frame of the dataset in `folder` shows the camera its transforms.json says: the
    model's vertices, projected with the written numbers, land on drawn pixels (alpha > 0),
    their bounding box is the drawn region's within a pixel, and the projected triangles cover
    the drawn region (and nothing much besides). Returns the number of frames checked."""
    doc = json.loads((folder / "transforms.json").read_text())
    scene, _ = batch.load_model(model)
    parts = [(o.transform, o.mesh) for o in scene.objects]
    vertices = np.concatenate([m.vertices @ t[:3, :3].T + t[:3, 3] for t, m in parts])
    offsets = np.cumsum([0] + [len(m.vertices) for _, m in parts])
    faces = np.concatenate([m.faces + k for (_, m), k in zip(parts, offsets)])
    for frame in doc["frames"]:
        rgba = read_rgba(folder / frame["file_path"])
        h, w = rgba.shape[:2]
        assert (w, h) == (frame.get("w", doc["w"]), frame.get("h", doc["h"]))
        drawn = rgba[..., 3] > 0
        assert drawn.mean() > 0.02, f"{frame['file_path']}: almost nothing drawn"
        uv, _ = project(doc, frame, vertices)
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        assert inside.mean() > 0.99, f"{frame['file_path']}: the camera misses the model"
        i, j = np.floor(uv[inside, 1]).astype(int), np.floor(uv[inside, 0]).astype(int)
        on = grow(drawn)[i, j].mean()
        assert on > 0.99, f"{frame['file_path']}: {on:.1%} of the vertices land on drawn pixels"
        rows, cols = np.nonzero(drawn)
        box = np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1])
        projected = np.clip(np.r_[uv.min(0), uv.max(0)], 0, [w, h, w, h])
        off = np.abs(projected - box).max()
        assert off <= 1.0, f"{frame['file_path']}: the projected box is {off:.2f} px off the drawn one"
        silhouette = fill_triangles(uv, faces, w, h)
        iou = (silhouette & drawn).sum() / (silhouette | drawn).sum()
        assert iou > 0.95, f"{frame['file_path']}: the projected model covers {iou:.1%} of the drawn region"
    return len(doc["frames"])


# -- what it must show: each image is the camera written down --------------------------------------


@pytest.mark.parametrize(
    "views",
    [
        ["--orbit", "5", "--elevation", "35"],
        ["--random", "5", "--seed", "3"],
        ["--views", "VIEWS"],
    ],
    ids=["orbit", "random", "views"],
)
def test_every_batch_image_shows_the_camera_its_transforms_json_says(models, tmp_path, views):
    path = tmp_path / "views.json"
    path.write_text(
        json.dumps(
            [
                {"eye": [0.3, 0.8, 3.5], "target": [0.1, 0.1, 0], "fov": 50},
                {"eye": [-2.5, -1.0, 2.0], "up": [0, 1, 0]},  # at the model's centre
                {"eye": [2.0, 2.5, -1.5], "target": [0, 0, 0], "up": [0, 0, 1], "fov": 45},
            ]
        )
    )
    views = [str(path) if v == "VIEWS" else v for v in views]
    out = tmp_path / "out"
    for model in ("lshape.ply", "ball.obj"):
        args = ["-o", out, *views, "--size", "80x60", "--outputs", "color,alpha"]
        assert run_batch(models / model, *args) == 0
        n = assert_images_show_their_cameras(out / Path(model).stem, models / model)
        assert n == (3 if "--views" in views else 5)


def test_render_views_images_show_the_cameras_written(models, tmp_path):
    scene, _ = batch.load_model(models / "lshape.ply")
    cameras = batch.view_cameras(scene, batch.random_views(4, seed=9), batch.BatchOptions(96, 64))
    folder = batch.render_views(scene, cameras, tmp_path / "views", outputs=("color", "alpha"))
    assert assert_images_show_their_cameras(folder, models / "lshape.ply") == 4


def test_a_wrong_camera_is_caught(models, tmp_path):
    """The check above can fail: the same frames with the views' matrices shifted by one."""
    out = tmp_path / "out"
    assert (
        run_batch(
            models / "lshape.ply", "-o", out, "--orbit", "4", "--size", "64x48", "--outputs", "color,alpha"
        )
        == 0
    )
    doc_path = out / "lshape" / "transforms.json"
    doc = json.loads(doc_path.read_text())
    matrices = [f["transform_matrix"] for f in doc["frames"]]
    for k, f in enumerate(doc["frames"]):
        f["transform_matrix"] = matrices[(k + 1) % 4]
    doc_path.write_text(json.dumps(doc))
    with pytest.raises(AssertionError):
        assert_images_show_their_cameras(out / "lshape", models / "lshape.ply")


def test_a_scene_of_several_placed_objects_shows_its_cameras(tmp_path):
    """Objects placed by their nodes' transforms: the written cameras see them where drawn."""
    import trimesh

    tm = trimesh.Scene()
    tm.add_geometry(trimesh.creation.box((1.0, 0.4, 0.6)), node_name="slab")
    tm.add_geometry(
        trimesh.creation.icosphere(2, radius=0.4),
        node_name="ball",
        transform=glphong.transforms.translate(0.9, 0.7, -0.3),
    )
    glb = tmp_path / "pair.glb"
    glb.write_bytes(tm.export(file_type="glb"))
    out = tmp_path / "out"
    args = ["-o", out, "--random", "4", "--seed", "2", "--size", "72x56", "--outputs", "color,alpha"]
    assert run_batch(glb, *args) == 0
    assert assert_images_show_their_cameras(out / "pair", glb) == 4


def test_a_resumed_dataset_still_shows_its_cameras(models, tmp_path):
    """A run with --seed 0 that lost an image, resumed by mistake with --seed 5 and then with
    --seed 0: every image must still show the camera its transforms.json gives it (not images
    of one seed under the cameras of the other)."""
    out = tmp_path / "out"
    args = [models / "lshape.ply", "-o", out, "--random", "4", "--size", "64x48", "--outputs", "color,alpha"]
    assert run_batch(*args, "--seed", "0") == 0
    (out / "lshape" / "images" / "00002.png").unlink()
    run_batch(*args, "--seed", "5", "--resume")  # refused: the folder was made with seed 0's views
    assert run_batch(*args, "--seed", "0", "--resume") == 0
    assert assert_images_show_their_cameras(out / "lshape", models / "lshape.ply") == 4


def test_views_without_target_look_at_the_models_centre(models, tmp_path):
    path = tmp_path / "views.json"
    path.write_text(json.dumps([{"eye": [0.5, 1.0, 3.0]}, {"eye": [-3, 0.2, 0.4], "fov": 40}]))
    views = batch.load_views(path)
    assert views[0].target is None
    out = tmp_path / "out"
    assert run_batch(models / "lshape.ply", "-o", out, "--views", path, "--size", "48x48") == 0
    centre, _ = batch.load_model(models / "lshape.ply")[0].bounding_sphere()
    doc = json.loads((out / "lshape" / "transforms.json").read_text())
    for frame, eye in zip(doc["frames"], ([0.5, 1.0, 3.0], [-3, 0.2, 0.4])):
        c2w = np.array(frame["transform_matrix"])
        assert np.allclose(c2w[:3, 3], eye)
        to_centre = (centre - c2w[:3, 3]) / np.linalg.norm(centre - c2w[:3, 3])
        assert np.allclose(-c2w[:3, 2], to_centre, atol=1e-9)  # looking along -z, at the centre


# -- lights fixed in the world ---------------------------------------------------------------------


def _visible_colours(folder: Path, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(colours (frames, V, 3) at each vertex's pixel, visible (frames, V) bool): a vertex is
    visible in a frame where the depth drawn at its pixel (and its neighbours') is its own."""
    doc = json.loads((folder / "transforms.json").read_text())
    colours, visible = [], []
    for frame in doc["frames"]:
        rgb = read_rgba(folder / frame["file_path"])[..., :3].astype(int)
        depth = np.load(folder / frame["depth_file_path"])
        uv, z = project(doc, frame, vertices)
        i, j = np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int)
        h, w = depth.shape
        ok = (i >= 1) & (i < h - 1) & (j >= 1) & (j < w - 1)
        i, j = np.clip(i, 1, h - 2), np.clip(j, 1, w - 2)
        near = np.ones(len(z), bool)
        for di in (-1, 0, 1):  # not at a silhouette or behind an edge: the neighbours agree
            for dj in (-1, 0, 1):
                d = depth[i + di, j + dj]
                near &= (d > 0) & (np.abs(d - z) < 0.02 * z)
        colours.append(rgb[i, j])
        visible.append(ok & near)
    return np.array(colours), np.array(visible)


def _point_colour_change(folder: Path, model: Path) -> tuple[float, int]:
    """(median over surface points seen in orbit views 0 and 1 of the largest channel
    difference of their colours, /255; how many points)."""
    vertices = glphong.mesh_files.load_mesh(model).vertices
    colours, visible = _visible_colours(folder, vertices)
    both = visible[0] & visible[1]
    change = np.abs(colours[0, both] - colours[1, both]).max(axis=1)
    return float(np.median(change)), int(both.sum())


def test_batch_lights_stay_fixed_in_the_world(models, tmp_path):
    """Orbit views 45 degrees apart: a surface point keeps its colour (the lights stay where
    they are; only the highlight moves with the eye), and four views of a sphere differ."""
    out = tmp_path / "out"
    args = ["-o", out, "--orbit", "8", "--size", "128x128", "--outputs", "color,depth"]
    assert run_batch(models / "ball.obj", *args) == 0
    change, count = _point_colour_change(out / "ball", models / "ball.obj")
    assert count > 50
    assert change <= 3, f"a surface point's colour changes by a median {change}/255 between views"
    four = tmp_path / "four"
    assert run_batch(models / "ball.obj", "-o", four, "--orbit", "4", "--size", "64x64") == 0
    images = [read_rgba(four / "ball" / "images" / f"{k:05d}.png").astype(int) for k in range(4)]
    for a in range(4):
        for b in range(a + 1, 4):
            assert np.abs(images[a] - images[b]).mean() > 2, f"views {a} and {b} are the same picture"
    settings = json.loads((four / "ball" / "batch.json").read_text())
    assert settings["lights"] == "the model's, fixed in the world"


def test_batch_light_replaces_the_lights_and_sun_adds_one_as_render_does(models, tmp_path, capsys):
    out = tmp_path / "out"
    model = models / "lshape.ply"
    flags = ["--sun", "0,-1,0:0.9,0.8,0.7", "--light", "3,1,2:0.5,0.5,0.5"]
    assert run_batch(model, "-o", out, "--orbit", "2", "--size", "48x40", *flags) == 0
    scene, _ = batch.load_model(model)
    cams = batch.view_cameras(scene, batch.orbit(2), batch.BatchOptions(48, 40))
    for k, cam in enumerate(cams):
        png = tmp_path / f"render{k}.png"
        camera = [f"--{n}={','.join(map(repr, getattr(cam, n).tolist()))}" for n in ("eye", "target", "up")]
        assert main(["render", str(model), "-o", str(png), "--size", "48x40", *camera, *flags]) == 0
        frame = read_rgba(out / "lshape" / "images" / f"{k:05d}.png")
        assert np.array_equal(frame, read_rgba(png)), f"frame {k} is not lit by --sun and --light"
    # --sun alone adds to the model's own lights (fixed in the world), as on glphong render.
    own, added = tmp_path / "own", tmp_path / "added"
    assert run_batch(model, "-o", own, "--orbit", "2", "--size", "48x40") == 0
    assert (
        run_batch(model, "-o", added, "--orbit", "2", "--size", "48x40", "--sun", "0,-1,0:0.9,0.8,0.7") == 0
    )
    added_settings = json.loads((added / "lshape" / "batch.json").read_text())
    assert added_settings["lights"] == "the model's, fixed in the world"
    assert len(added_settings["added_lights"]) == 1
    for k in range(2):
        a = read_rgba(own / "lshape" / "images" / f"{k:05d}.png").astype(int)
        b = read_rgba(added / "lshape" / "images" / f"{k:05d}.png").astype(int)
        assert (b >= a).all() and (b > a).any(), f"frame {k}: --sun did not add light to the model's"
    settings = json.loads((out / "lshape" / "batch.json").read_text())
    assert settings["lights"] == [
        {"point": [3.0, 1.0, 2.0], "intensity": [0.5, 0.5, 0.5], "attenuation": [1.0, 0.0, 0.0]},
    ]
    assert settings["added_lights"] == [{"sun": [0.0, -1.0, 0.0], "intensity": [0.9, 0.8, 0.7]}]
    with pytest.raises(SystemExit):
        main(["batch", str(model), "-o", str(tmp_path / "bad"), "--sun", "1,2"])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--sun" in err and "x,y,z" in err and "'1,2'" in err
    assert not (tmp_path / "bad").exists()
    for bad, named in (
        ([glphong.DirectionalLight((0, 0, -1), space="camera")], r"lights\[0\] .*world-space"),
        (glphong.PointLight((1, 2, 3)), r"lights .*expected a sequence of lights"),
    ):
        with pytest.raises(glphong.GlphongError, match=named):
            batch.BatchOptions(lights=bad)


def test_turntable_is_lit_by_world_lights_and_takes_sun(models, tmp_path):
    pytest.importorskip("imageio")
    paths = {}
    for name, flags in (("default", []), ("sun", ["--sun", "0,0,-1:1,0.2,0.2"])):
        paths[name] = tmp_path / f"{name}.gif"
        args = ["turntable", str(models / "ball.obj"), "-o", str(paths[name]), "--frames", "4"]
        assert main([*args, "--size", "48x48", *flags]) == 0
    frames = {}
    for name, path in paths.items():
        with Image.open(path) as im:
            frames[name] = []
            for k in range(4):
                im.seek(k)
                frames[name].append(np.asarray(im.convert("RGB")).astype(int))
    # The default rig stays in the world: a view from behind is not the view from the front.
    assert np.abs(frames["default"][0] - frames["default"][2]).mean() > 2
    # A red sun from the front (travelling along -z) is added to the rig: the front view gains
    # red, and much less green and blue (a GIF's palette moves single pixels a little).
    gain = frames["sun"][0] - frames["default"][0]
    assert gain[..., 0].mean() > 5 and gain[..., 0].mean() > 3 * gain[..., 1].mean()


# -- depth files, ids, nothing to render ----------------------------------------------------------


def test_dataset_depth_files_hold_0_where_nothing_is_drawn(models, tmp_path):
    out = tmp_path / "out"
    assert (
        run_batch(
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
        alpha = read_rgba(out / "ball" / "images" / f"{k:05d}.png")[..., 3]
        assert depth.dtype == np.float32 and np.isfinite(depth).all()
        assert np.array_equal(depth == 0, alpha == 0) and (depth > 0).any() and (depth == 0).any()
    # The API keeps inf where nothing is drawn.
    scene, _ = batch.load_model(models / "ball.obj")
    cams = batch.view_cameras(scene, batch.orbit(1), batch.BatchOptions(40, 40))
    _, _, frame = next(batch.iter_frames(scene, cams, outputs=("color", "depth")))
    assert np.isinf(frame["depth"]).any() and not (frame["depth"] == 0).any()


def test_ids_json_names_each_object_id(models, tmp_path):
    import trimesh

    tm = trimesh.Scene()
    for name, x in (("left_box", -1.5), ("right_ball", 1.5)):
        geom = trimesh.creation.box() if name == "left_box" else trimesh.creation.icosphere(2)
        tm.add_geometry(
            geom, geom_name=f"{name}_mesh", node_name=name, transform=glphong.transforms.translate(x, 0, 0)
        )
    glb = tmp_path / "pair.glb"
    glb.write_bytes(tm.export(file_type="glb"))
    out = tmp_path / "out"
    assert (
        run_batch(
            glb,
            models / "ball.obj",
            "-o",
            out,
            "--orbit",
            "1",
            "--size",
            "64x32",
            "--outputs",
            "color,object_id",
        )
        == 0
    )
    table = json.loads((out / "pair" / "ids.json").read_text())
    scene, _ = batch.load_model(glb)
    names = [o.name for o in scene.objects]
    assert sorted(names) == ["left_box", "right_ball"]
    assert table["objects"] == [{"id": k, "png_value": k + 1, "name": n} for k, n in enumerate(names)]
    assert table["background"] == {"id": -1, "png_value": 0}
    ids = glphong.load_ids(out / "pair" / "ids" / "00000.png")
    # The object named left_box is drawn on the left half of the front view, and only there.
    left = table["objects"][names.index("left_box")]["id"]
    assert (ids[:, :32] == left).sum() > 20 and not (ids[:, 32:] == left).any()
    cams = batch.view_cameras(scene, batch.orbit(1), batch.BatchOptions(32, 16))
    folder = batch.render_views(scene, cams, tmp_path / "views", outputs=("color", "object_id"))
    assert json.loads((folder / "ids.json").read_text()) == table
    one = json.loads((out / "ball" / "ids.json").read_text())
    assert one["objects"] == [{"id": 0, "png_value": 1, "name": "ball"}]
    assert not (out / "pair-2").exists()
    none = tmp_path / "none"
    assert run_batch(glb, "-o", none, "--orbit", "1", "--size", "16x16") == 0
    assert not (none / "pair" / "ids.json").exists()  # no ids channel, no table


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


# -- resume against the folder's settings ---------------------------------------------------------


def _settings_case(models: Path, tmp_path: Path, change: str) -> tuple[list, list]:
    """(the first run's arguments, the resumed run's) for a change of one setting."""
    base = ["-o", tmp_path / "out", "--random", "4", "--seed", "0", "--size", "40x32"]
    model = models / "ball.obj"
    changed = {
        "seed": ["--seed", "5"],
        "views": ["--orbit", "4"],
        "size": ["--size", "40x30"],
        "fov": ["--fov", "50"],
        "shading": ["--shading", "flat"],
        "samples": ["--samples", "2"],
        "outputs": ["--outputs", "color,depth"],
        "lights": ["--light", "1,2,3"],
        "added_lights": ["--sun", "0,-1,0"],
    }.get(change, [])
    second = [model, *base]
    if change == "views":
        second = [model, *base[:2], *changed, *base[6:]]
    elif changed:
        second = [model, *base, *changed]
    return [model, *base], second


@pytest.mark.parametrize(
    "change, named",
    [
        ("seed", r"the views \(--orbit, --random, --seed.*: view 0 differs"),
        ("views", r"the views .*: view 0 differs"),
        ("size", r"--size: 40x32 there, 40x30 now"),
        ("fov", r"--fov: 35.0 there, 50.0 now"),
        ("shading", r'--shading: not given there, "flat" now'),
        ("samples", r"--samples: 1 there, 2 now"),
        ("outputs", r"--outputs: color there, color,depth now"),
        ("lights", r"--light: \"the model's, fixed in the world\" there, 1 given now"),
        ("added_lights", r"--sun: 0 given there, 1 given now"),
        ("model", r"the model file's content \(SHA-256\): [0-9a-f]{12} there, [0-9a-f]{12} now"),
    ],
)
def test_resume_refuses_a_folder_made_with_other_settings(models, tmp_path, capsys, change, named):
    import re
    import shutil

    model = tmp_path / "ball.obj"
    shutil.copy(models / "ball.obj", model)
    first, second = _settings_case(tmp_path, tmp_path, change)
    assert run_batch(*first) == 0
    folder = tmp_path / "out" / "ball"
    (folder / "images" / "00002.png").unlink()  # an interrupted run
    original = model.read_bytes()
    if change == "model":
        _ball(model, subdivisions=2)
    changed = model.read_bytes()
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert run_batch(*second, "--resume") == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("glphong batch: error: --resume:"), err
    assert re.search(named, err), err
    after = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert after == before  # nothing written
    # Complete, and still refused rather than "already done".
    model.write_bytes(original)
    assert run_batch(*first, "--resume") == 0
    assert (folder / "images" / "00002.png").is_file()
    model.write_bytes(changed)
    assert run_batch(*second, "--resume") == 1
    assert re.search(named, capsys.readouterr().err)


def test_resume_with_the_same_settings_finishes_and_then_says_done(models, tmp_path, capsys):
    out = tmp_path / "out"
    args = [models / "ball.obj", "-o", out, "--random", "4", "--seed", "7", "--size", "40x32"]
    assert run_batch(*args) == 0
    reference = (out / "ball" / "transforms.json").read_bytes()
    (out / "ball" / "images" / "00001.png").unlink()
    assert main(["batch", *map(str, args), "--resume"]) == 0
    assert "1 views rendered (3 already done)" in capsys.readouterr().out
    assert (out / "ball" / "transforms.json").read_bytes() == reference
    assert main(["batch", *map(str, args), "--resume"]) == 0
    assert "0 views rendered (4 already done)" in capsys.readouterr().out


def test_resume_refuses_frames_without_settings(models, tmp_path, capsys):
    out = tmp_path / "out"
    args = [models / "ball.obj", "-o", out, "--orbit", "2", "--size", "32x32"]
    assert run_batch(*args) == 0
    (out / "ball" / "batch.json").unlink()  # as an earlier glphong left it
    assert run_batch(*args, "--resume") == 1
    assert "has frames but no batch.json" in capsys.readouterr().err


def test_a_run_without_resume_leaves_only_its_own_frames(models, tmp_path):
    """A fresh run first removes what an earlier one wrote, so that a stopped fresh run followed
    by --resume never keeps frames of the earlier settings."""
    out = tmp_path / "out"
    assert (
        run_batch(
            models / "ball.obj", "-o", out, "--orbit", "6", "--size", "32x32", "--outputs", "color,depth"
        )
        == 0
    )
    (out / "ball" / "notes.txt").write_text("mine")
    assert run_batch(models / "ball.obj", "-o", out, "--orbit", "3", "--size", "32x32") == 0
    folder = out / "ball"
    assert sorted(p.name for p in (folder / "images").iterdir()) == [f"{k:05d}.png" for k in range(3)]
    assert not list((folder / "depth").iterdir())
    assert (folder / "notes.txt").read_text() == "mine"
    assert len(json.loads((folder / "transforms.json").read_text())["frames"]) == 3
