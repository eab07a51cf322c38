"""glphong.batch and `glphong batch` / `glphong turntable`: views, frames equal to `glphong
render`, transforms.json that reproduces them, the manifest, failures, resume, Ctrl-C, memory,
workers, shards, the EGL device choice, and turntables."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong import batch
from glphong.batch import devices as dev
from glphong.batch.writing import encode_png_rgb, png_complete
from glphong.cli import main

from support.commands import long_batch_command

ROOT = Path(__file__).resolve().parent.parent


def _read(path) -> np.ndarray:
    with Image.open(path) as im:
        assert im.mode == "RGB"
        return np.asarray(im).copy()


def _lshape(path: Path) -> Path:
    """An asymmetric mesh (a box with a smaller box stuck to its +x top corner), so that a
    mirrored or flipped projection would miss it."""
    import trimesh

    big = trimesh.creation.box((1.0, 0.6, 0.5))
    small = trimesh.creation.box((0.4, 0.5, 0.3))
    small.apply_translation((0.55, 0.45, 0.1))
    trimesh.util.concatenate([big, small]).export(path)
    return path


def _ball(path: Path, subdivisions: int = 2) -> Path:
    import trimesh

    trimesh.creation.icosphere(subdivisions).export(path)
    return path


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("models")
    _lshape(folder / "lshape.ply")
    _ball(folder / "ball.obj")
    return folder


def _camera_flags(cam) -> list:
    """`glphong render` flags for `cam`'s eye, target and up (repr: every digit kept)."""
    return [
        f"--{name}={','.join(map(repr, getattr(cam, name).tolist()))}" for name in ("eye", "target", "up")
    ]


def _light_flags(scene) -> list:
    """`glphong render` flags that light a frame as the batch lit `scene` (`batch.load_model`:
    its lights fixed in the world)."""
    # --sun adds to the input's lights and --light replaces them: a black point light clears the
    # file's camera-fixed rig, so that the frame is lit by exactly the lights below.
    flags = ["--light=0,0,0:0,0,0"]
    for light in scene.lights:
        assert light.space == "world"
        kind, vec = ("sun", light.direction) if hasattr(light, "direction") else ("light", light.position)
        flags.append(
            f"--{kind}={','.join(map(repr, vec.tolist()))}:{','.join(map(repr, light.intensity.tolist()))}"
        )
    return flags


def _quiet_main(*args) -> int:
    return main(["batch", *map(str, args), "--quiet"])


# -- views -------------------------------------------------------------------------------------


def test_orbit_is_evenly_spaced_at_its_elevation():
    views = batch.orbit(8, elevation=30)
    d = np.array([v.direction for v in views])
    assert np.allclose(np.linalg.norm(d, axis=1), 1)
    assert np.allclose(np.degrees(np.arcsin(d[:, 1])), 30)
    assert np.allclose(d[0], [0, np.sin(np.radians(30)), np.cos(np.radians(30))])  # from the front
    az = np.degrees(np.arctan2(d[:, 0], d[:, 2])) % 360
    assert np.allclose(np.diff(az), 45)
    with pytest.raises(glphong.InvalidValueError, match="elevation"):
        batch.orbit(4, elevation=90)


def test_random_views_are_reproducible_and_uniform():
    a, b = batch.random_views(2000, seed=7), batch.random_views(2000, seed=7)
    assert a == b
    assert a != batch.random_views(2000, seed=8)
    d = np.array([v.direction for v in a])
    assert np.allclose(np.linalg.norm(d, axis=1), 1)
    # Uniform on the sphere: each coordinate uniform in [-1, 1] (mean 0, variance 1/3).
    assert np.all(np.abs(d.mean(axis=0)) < 0.05)
    assert np.allclose(d.var(axis=0), 1 / 3, atol=0.03)
    up = np.array([v.direction for v in batch.random_views(500, seed=1, hemisphere=True)])
    assert up[:, 1].min() >= 0 and up[:, 1].mean() == pytest.approx(0.5, abs=0.05)


def test_the_distance_frames_the_bounding_sphere():
    mesh = glphong.Mesh(
        np.random.default_rng(0).normal(size=(198, 3)) * [3, 1, 1] + 10, np.arange(198).reshape(66, 3)
    )
    for width, height in ((64, 64), (40, 80), (90, 30)):
        for view in batch.orbit(6) + batch.random_views(6, seed=3):
            cam = view.camera(mesh, width, height, fov=40)
            scene = glphong.Scene(mesh, cam)
            clip = np.c_[mesh.vertices, np.ones(len(mesh.vertices))] @ scene.mvp().T
            ndc = clip[:, :2] / clip[:, 3:]
            assert np.abs(ndc).max() < 1  # every vertex inside the picture
            centre, radius = mesh.bounding_sphere()
            assert np.allclose(cam.target, centre)
            half = min(np.radians(20), np.arctan(np.tan(np.radians(20)) * width / height))
            assert np.linalg.norm(cam.eye - centre) == pytest.approx(radius / np.sin(half) * 1.05)


def test_views_json(tmp_path):
    path = tmp_path / "views.json"
    path.write_text(
        json.dumps(
            [
                {"eye": [0, 0, 5], "target": [0, 0, 0]},
                {"eye": [3, 1, 0], "target": [0, 0.5, 0], "up": [0, 1, 0], "fov": 50},
            ]
        )
    )
    views = batch.load_views(path)
    mesh = glphong.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    cam = views[1].camera(mesh, 32, 32)
    assert cam.eye.tolist() == [3, 1, 0] and cam.fov_y == 50
    assert views[0].camera(mesh, 32, 32, fov=20).fov_y == 20
    for bad, message in (
        ([{"target": [0, 0, 1]}], r"views\.json\[0\]: missing 'eye'"),
        ([{"eye": [0, 0, 1], "target": [0, 0, 1]}], r"\[0\]: eye, target: expected two"),
        ([{"eye": [0, 0, 1], "target": [0, 0, 0], "look": 1}], r"unknown key\(s\) look"),
        ({"eye": 1}, "expected a non-empty JSON list"),
    ):
        path.write_text(json.dumps(bad))
        with pytest.raises(glphong.GlphongError, match=message):
            batch.load_views(path)


# -- PNG -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(1, 1, 3), (7, 5, 3), (64, 96, 3)])
@pytest.mark.parametrize("level", [0, 1, 6, 9])
def test_png_encoder_is_a_standard_png_pillow_reads_back_equal(shape, level):
    pixels = np.random.default_rng(level).integers(0, 256, shape, dtype=np.uint8)
    pixels[: shape[0] // 2] = pixels[0, 0]  # some flat area too
    data = encode_png_rgb(pixels, level)
    with Image.open(io.BytesIO(data)) as im:
        im.load()
        assert im.format == "PNG" and im.mode == "RGB"
        assert np.array_equal(np.asarray(im), pixels)


def test_png_encoder_without_isal_uses_zlib(monkeypatch):
    from glphong.batch import writing

    pixels = np.random.default_rng(3).integers(0, 256, (33, 17, 3), dtype=np.uint8)
    with_isal = encode_png_rgb(pixels, 1)
    monkeypatch.setattr(writing, "_isal_compress", None)
    assert writing.deflate_library() == "zlib"
    plain = encode_png_rgb(pixels, 1)
    for data in (with_isal, plain):
        with Image.open(io.BytesIO(data)) as im:
            assert np.array_equal(np.asarray(im), pixels)


def test_png_complete_spots_a_truncated_file(tmp_path):
    path = tmp_path / "a.png"
    path.write_bytes(encode_png_rgb(np.zeros((4, 4, 3), np.uint8)))
    assert png_complete(path)
    path.write_bytes(path.read_bytes()[:-5])
    assert not png_complete(path)


# -- frames equal glphong render; transforms.json reproduces them ---------------------------------


def test_batch_frames_equal_glphong_render(models, tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        _quiet_main(models / "lshape.ply", "-o", out, "--orbit", "3", "--size", "72x48", "--fov", "40") == 0
    )
    scene, _ = batch.load_model(models / "lshape.ply")
    cams = batch.view_cameras(scene, batch.orbit(3), batch.BatchOptions(width=72, height=48, fov=40))
    for k, cam in enumerate(cams):
        png = tmp_path / f"render{k}.png"
        assert (
            main(
                [
                    "render",
                    str(models / "lshape.ply"),
                    "-o",
                    str(png),
                    "--size",
                    "72x48",
                    *_camera_flags(cam),
                    *_light_flags(scene),
                    "--fov",
                    "40",
                ]
            )
            == 0
        )
        frame = _read(out / "lshape" / "images" / f"{k:05d}.png")
        assert frame.shape == (48, 72, 3)
        assert np.array_equal(frame, _read(png)), f"frame {k} differs from glphong render"
        assert frame.std() > 5  # a picture, not a blank


def test_batch_frames_of_a_scene_of_several_objects_equal_glphong_render(tmp_path):
    """A GLB of two objects (one mesh placed twice): framed around both, drawn as glphong render
    draws the file."""
    import trimesh

    tm = trimesh.Scene()
    tm.add_geometry(
        trimesh.creation.box(),
        geom_name="box",
        node_name="a",
        transform=glphong.transforms.translate(-1.5, 0, 0),
    )
    tm.graph.update(
        frame_to="b",
        frame_from=tm.graph.base_frame,
        geometry="box",
        matrix=glphong.transforms.translate(1.5, 0.5, 0) @ glphong.transforms.rotate(30, (0, 1, 0)),
    )
    glb = tmp_path / "pair.glb"
    glb.write_bytes(tm.export(file_type="glb"))
    out = tmp_path / "out"
    assert _quiet_main(glb, "-o", out, "--orbit", "2", "--size", "64x48") == 0
    scene, _ = batch.load_model(glb)
    assert len(scene.objects) == 2
    cams = batch.view_cameras(scene, batch.orbit(2), batch.BatchOptions(width=64, height=48))
    for k, cam in enumerate(cams):
        png = tmp_path / f"render{k}.png"
        flags = [
            "render",
            str(glb),
            "-o",
            str(png),
            "--size",
            "64x48",
            *_camera_flags(cam),
            *_light_flags(scene),
            "--fov",
            str(batch.DEFAULT_FOV),
        ]
        assert main(flags) == 0
        frame = _read(out / "pair" / "images" / f"{k:05d}.png")
        assert np.array_equal(frame, _read(png)), f"frame {k} differs from glphong render"
        # Both boxes are in the picture: two separate blobs across the middle row.
        row = np.any(frame[frame.shape[0] // 2 - 4 : frame.shape[0] // 2 + 4] > 0, axis=(0, 2))
        assert np.count_nonzero(np.diff(row.astype(int)) == 1) >= 1 and row.mean() > 0.2


def test_batch_frames_of_a_scene_file_keep_its_shading_lights_and_material(models, tmp_path):
    toml = tmp_path / "scene.toml"
    toml.write_text(
        f'mesh = "{models / "lshape.ply"}"\nshading = "flat"\nbackground = [0.1, 0.2, 0.3]\n'
        "[material]\nks = 0.9\nshininess = 8\ncolor = [0.9, 0.5, 0.2]\n"
        "[[lights]]\nposition = [3, 4, 5]\nintensity = [1, 0.9, 0.8]\n"
    )
    out = tmp_path / "out"
    assert _quiet_main(toml, "-o", out, "--orbit", "2", "--size", "48x40") == 0
    scene, shading = batch.load_model(toml)
    assert shading == "flat"
    cam = batch.view_cameras(scene, batch.orbit(2), batch.BatchOptions(width=48, height=40))[1]
    png = tmp_path / "render.png"
    assert (
        main(["render", str(toml), "-o", str(png), "--size", "48x40", *_camera_flags(cam), "--fov", "35"])
        == 0
    )
    frame = _read(out / "scene" / "images" / "00001.png")
    assert np.array_equal(frame, _read(png))
    assert tuple(frame[0, 0]) == (26, 51, 76)  # the file's background


def test_batch_frames_of_the_course_scene_equal_glphong_render(course_path, tmp_path):
    out = tmp_path / "out"
    view = batch.random_views(1, seed=5)[0]
    assert _quiet_main(course_path, "-o", out, "--random", "1", "--seed", "5", "--size", "64x64") == 0
    scene, _ = batch.load_model(course_path)
    cam = view.camera(scene.mesh, 64, 64)
    png = tmp_path / "render.png"
    assert (
        main(
            [
                "render",
                str(course_path),
                "-o",
                str(png),
                "--size",
                "64x64",
                *_camera_flags(cam),
                "--fov",
                "35",
            ]
        )
        == 0
    )
    assert np.array_equal(_read(out / "h3" / "images" / "00000.png"), _read(png))


def _project(doc: dict, frame: dict, vertices: np.ndarray) -> np.ndarray:
    """(V, 2) pixel coordinates (u right, v down, from the top left corner) of `vertices` by
    the numbers of a transforms.json alone (docs/conventions.md section 12)."""
    c2w = np.array(frame["transform_matrix"])
    cam = (np.c_[vertices, np.ones(len(vertices))] @ np.linalg.inv(c2w).T)[:, :3]
    fl_x, fl_y = frame.get("fl_x", doc["fl_x"]), frame.get("fl_y", doc["fl_y"])
    cx, cy = frame.get("cx", doc["cx"]), frame.get("cy", doc["cy"])
    depth = -cam[:, 2]  # OpenGL axes: the camera looks along -z
    assert depth.min() > 0
    return np.c_[cx + fl_x * cam[:, 0] / depth, cy - fl_y * cam[:, 1] / depth]


def test_transforms_json_projects_every_vertex_onto_a_covered_pixel(models, tmp_path):
    out = tmp_path / "out"
    assert (
        _quiet_main(models / "lshape.ply", "-o", out, "--random", "6", "--seed", "2", "--size", "96x64") == 0
    )
    folder = out / "lshape"
    doc = json.loads((folder / "transforms.json").read_text())
    assert (doc["w"], doc["h"], doc["cx"], doc["cy"]) == (96, 64, 48, 32)
    assert [f["file_path"] for f in doc["frames"]] == [f"images/{k:05d}.png" for k in range(6)]
    vertices = glphong.mesh_files.load_mesh(models / "lshape.ply").vertices
    for frame in doc["frames"]:
        image = _read(folder / frame["file_path"])
        covered = np.any(image != 0, axis=2)  # the background is black; the lit mesh never is
        assert 0.05 < covered.mean() < 0.9
        uv = _project(doc, frame, vertices)
        assert uv.min() >= 0 and uv[:, 0].max() < 96 and uv[:, 1].max() < 64
        j, i = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
        # A corner on the silhouette may sit just outside its pixel's centre: a neighbour is drawn.
        padded = np.pad(covered, 1)
        near = np.zeros_like(covered)
        for di in (0, 1, 2):
            for dj in (0, 1, 2):
                near |= padded[di : di + 64, dj : dj + 96]
        assert near[i, j].all()
        # The same numbers mirrored left-right (a common mistake) miss the asymmetric mesh.
        assert not near[i, 95 - j].all() or not near[63 - i, j].all()


def test_transforms_json_per_frame_intrinsics_for_views_of_their_own_fov(models, tmp_path):
    views = tmp_path / "v.json"
    views.write_text(
        json.dumps(
            [{"eye": [0, 0.3, 4], "target": [0, 0, 0]}, {"eye": [0, 0.3, 4], "target": [0, 0, 0], "fov": 60}]
        )
    )
    assert _quiet_main(models / "lshape.ply", "-o", tmp_path / "o", "--views", views, "--size", "64x64") == 0
    doc = json.loads((tmp_path / "o" / "lshape" / "transforms.json").read_text())
    assert "fl_x" not in doc["frames"][0]
    assert doc["frames"][1]["fl_y"] == pytest.approx(32 / np.tan(np.radians(30)))
    assert doc["fl_y"] == pytest.approx(32 / np.tan(np.radians(17.5)))


def test_iter_frames_yields_the_renderers_pixels(models, gpu_renderer):
    scene, _ = batch.load_model(models / "ball.obj")
    cams = batch.view_cameras(scene, batch.orbit(3), batch.BatchOptions(width=40, height=30))
    frames = list(batch.iter_frames(scene, cams, renderer=gpu_renderer))
    assert [f[0] for f in frames] == [0, 1, 2]
    for _, cam, image in frames:
        from dataclasses import replace

        assert image.dtype == np.uint8 and image.shape == (30, 40, 3)
        assert np.array_equal(image, gpu_renderer.render(replace(scene, camera=cam), dtype=np.uint8))


def test_iter_models_yields_what_batch_writes(models, tmp_path):
    out = tmp_path / "out"
    options = batch.BatchOptions(width=32, height=24)
    batch.render_models([models], out, batch.orbit(2), options)
    got = list(batch.iter_models([models], batch.orbit(2), options))
    assert [(name, i) for name, i, _, _ in got] == [("ball", 0), ("ball", 1), ("lshape", 0), ("lshape", 1)]
    for name, i, _, frame in got:
        assert np.array_equal(frame, _read(out / name / "images" / f"{i:05d}.png"))


def test_render_views_writes_frames_and_transforms(models, tmp_path):
    scene, _ = batch.load_model(models / "ball.obj")
    cams = batch.view_cameras(scene, batch.orbit(2), batch.BatchOptions(width=32, height=32))
    folder = batch.render_views(scene, cams, tmp_path / "views")
    assert sorted(p.name for p in (folder / "images").iterdir()) == ["00000.png", "00001.png"]
    assert len(json.loads((folder / "transforms.json").read_text())["frames"]) == 2


# -- channels beyond colour ------------------------------------------------------------------------

ALL_CHANNELS = "color,alpha,depth,normal,object_id"


def _two_balls(folder: Path) -> Path:
    """A scene file of two objects (ids 0 and 1) overlapping in most views."""
    ball = _ball(folder / "unit.obj")
    toml = folder / "pair.toml"
    toml.write_text(
        f'[[objects]]\nmesh = "{ball}"\ntranslate = [-0.6, 0, 0]\n'
        f'[[objects]]\nmesh = "{ball}"\ntranslate = [0.7, 0.2, -0.3]\nscale = 0.8\n'
    )
    return toml


def test_batch_channels_equal_glphong_render(tmp_path):
    from glphong.channels import load_depth, load_ids

    toml = _two_balls(tmp_path)
    out = tmp_path / "out"
    assert _quiet_main(toml, "-o", out, "--orbit", "3", "--size", "48x40", "--outputs", ALL_CHANNELS) == 0
    folder = out / "pair"
    scene, _ = batch.load_model(toml)
    cams = batch.view_cameras(scene, batch.orbit(3), batch.BatchOptions(width=48, height=40))
    doc = json.loads((folder / "transforms.json").read_text())
    assert doc["depth_unit_scale_factor"] == 1.0
    for k, cam in enumerate(cams):
        ref = {n: tmp_path / f"ref{k}.{n}" for n in ("png", "npy", "normals.png", "ids.png")}
        args = ["render", str(toml), "-o", str(ref["png"]), "--size", "48x40", *_camera_flags(cam)]
        args += _light_flags(scene)
        args += ["--fov", "35", "--transparent", "--depth", str(ref["npy"])]
        assert main([*args, "--normals", str(ref["normals.png"]), "--ids", str(ref["ids.png"])]) == 0
        frame = doc["frames"][k]
        assert frame["file_path"] == f"images/{k:05d}.png"
        assert frame["depth_file_path"] == f"depth/{k:05d}.npy"
        assert frame["normal_file_path"] == f"normals/{k:05d}.png"
        assert frame["object_id_file_path"] == f"ids/{k:05d}.png"
        with Image.open(folder / frame["file_path"]) as im, Image.open(ref["png"]) as want:
            assert im.mode == want.mode == "RGBA"
            rgba = np.asarray(im)
            assert np.array_equal(rgba, np.asarray(want)), f"frame {k}: colour and alpha differ"
        depth = np.load(folder / frame["depth_file_path"])
        want = np.load(ref["npy"])  # inf where nothing is drawn; a dataset's file holds 0 there
        assert depth.dtype == np.float32 and np.array_equal(depth, np.where(np.isfinite(want), want, 0))
        with Image.open(folder / frame["normal_file_path"]) as im, Image.open(ref["normals.png"]) as want:
            assert np.array_equal(np.asarray(im), np.asarray(want))
        ids = load_ids(folder / frame["object_id_file_path"])
        assert np.array_equal(ids, load_ids(ref["ids.png"]))
        with Image.open(folder / frame["object_id_file_path"]) as im:
            assert im.mode == "P"  # indexed: id + 1, 0 where nothing is drawn
        # What the channels say agrees: both objects seen, alpha 0 exactly off the objects,
        # depth positive exactly on them.
        assert set(np.unique(ids)) == {-1, 0, 1}
        assert np.array_equal(rgba[..., 3] == 0, ids < 0)
        assert np.isfinite(depth).all() and np.array_equal(depth > 0, ids >= 0)
    assert load_depth(folder / "depth" / "00000.npy").shape == (40, 48)


def test_batch_depth_png_has_one_scale_per_model_and_reads_back(tmp_path, models):
    from glphong.channels import DEPTH_SCALE_KEY, load_depth

    out = tmp_path / "out"
    args = [models / "lshape.ply", "-o", out, "--orbit", "4", "--size", "40x32"]
    assert _quiet_main(*args, "--outputs", "color,depth", "--depth-format", "png") == 0
    assert _quiet_main(*args, "-o", tmp_path / "npy", "--outputs", "color,depth") == 0
    doc = json.loads((out / "lshape" / "transforms.json").read_text())
    scale = 1.0 / doc["depth_unit_scale_factor"]
    for k in range(4):
        path = out / "lshape" / doc["frames"][k]["depth_file_path"]
        assert path.name == f"{k:05d}.png"
        with Image.open(path) as im:
            assert im.mode == "I;16" and float(im.info[DEPTH_SCALE_KEY]) == scale
        exact = np.load(tmp_path / "npy" / "lshape" / "depth" / f"{k:05d}.npy")  # 0: nothing
        got = load_depth(path)
        assert np.array_equal(np.isfinite(got), exact > 0) and (exact > 0).any()
        covered = exact > 0
        assert np.abs(got[covered] - exact[covered]).max() <= 0.5 / scale + 1e-6 * exact[covered].max()
    assert scale == 10_000.0  # the model's farthest point (about 4.3 units) fits 16 bits at 1e4


def test_resume_with_channels_redoes_frames_missing_any_file(models, tmp_path):
    out = tmp_path / "out"
    folder = out / "ball"
    options = batch.BatchOptions(width=32, height=32, resume=True, outputs=("color", "depth", "object_id"))
    result = batch.render_models([models / "ball.obj"], out, batch.orbit(4), options)
    assert result.records[0]["rendered"] == 4
    doc = json.loads((folder / "transforms.json").read_text())
    assert [f["object_id_file_path"] for f in doc["frames"]] == [f"ids/{k:05d}.png" for k in range(4)]
    before = {p: p.stat().st_mtime_ns for p in folder.rglob("0000*")}
    (folder / "depth" / "00001.npy").unlink()
    (folder / "ids" / "00002.png").write_bytes((folder / "ids" / "00002.png").read_bytes()[:50])  # torn
    result = batch.render_models([models / "ball.obj"], out, batch.orbit(4), options)
    assert result.records[0]["rendered"] == 2
    after = {p: p.stat().st_mtime_ns for p in folder.rglob("0000*")}
    redone = {p.relative_to(folder).as_posix() for p in after if after[p] != before.get(p)}
    assert redone == {
        f"{d}/0000{k}.{s}" for k in (1, 2) for d, s in (("images", "png"), ("depth", "npy"), ("ids", "png"))
    }
    assert (
        batch.render_models([models / "ball.obj"], out, batch.orbit(4), options).records[0]["rendered"] == 0
    )
    # Alpha asked for now: the folder was made with other channels, and --resume says so.
    rgba = replace_options(options, outputs=("color", "alpha", "depth", "object_id"))
    with pytest.raises(glphong.GlphongError, match=r"--outputs: color,depth,object_id there, color,alpha"):
        batch.render_models([models / "ball.obj"], out, batch.orbit(4), rgba)
    with Image.open(folder / "images" / "00003.png") as im:
        assert im.mode == "RGB"


def replace_options(options, **changes):
    from dataclasses import replace

    return replace(options, **changes)


def test_iter_frames_and_render_views_with_channels(models, tmp_path, gpu_renderer):
    from dataclasses import replace

    scene, _ = batch.load_model(models / "ball.obj")
    cams = batch.view_cameras(scene, batch.orbit(2), batch.BatchOptions(width=32, height=24))
    outputs = ("color", "normal", "object_id")
    for _, cam, frame in batch.iter_frames(scene, cams, renderer=gpu_renderer, outputs=outputs):
        assert isinstance(frame, glphong.Frame) and tuple(frame) == outputs
        want = gpu_renderer.render(replace(scene, camera=cam), outputs=outputs, dtype=np.uint8)
        assert all(np.array_equal(frame[n], want[n]) for n in outputs)
        assert frame.color.dtype == np.uint8
    folder = batch.render_views(scene, cams, tmp_path / "views", outputs=outputs, renderer=gpu_renderer)
    assert sorted(p.name for p in (folder / "normals").iterdir()) == ["00000.png", "00001.png"]
    assert sorted(p.name for p in (folder / "ids").iterdir()) == ["00000.png", "00001.png"]
    assert not (folder / "depth").exists()
    with pytest.raises(glphong.InvalidValueError, match="depth_format.*only with depth"):
        batch.render_views(scene, cams, tmp_path / "bad", outputs=outputs, depth_format="png")
    assert not (tmp_path / "bad").exists()


# -- many models: names, manifest, failures ------------------------------------------------------


def test_models_from_folders_and_lists_get_unique_names(models, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    _ball(other / "ball.obj", 1)
    listing = tmp_path / "list.txt"
    listing.write_text(f"# models\n{models / 'lshape.ply'}\n\nother/ball.obj\n")
    jobs = batch.model_jobs([models, listing])
    assert [(Path(j.path).name, j.name) for j in jobs] == [
        ("ball.obj", "ball"),
        ("lshape.ply", "lshape"),
        ("lshape.ply", "lshape-2"),
        ("ball.obj", "ball-2"),
    ]
    assert Path(jobs[3].path) == other / "ball.obj"
    assert [j.name for j in batch.model_jobs([models, listing], shard=(1, 2))] == ["lshape", "ball-2"]


def test_bad_models_are_recorded_and_the_rest_go_on(models, tmp_path, capsys):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "corrupt.ply").write_bytes(b"ply\nformat nonsense\n\x00\x01")
    (bad / "empty.obj").write_text("# nothing\n")
    (bad / "nan.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    listing = tmp_path / "list.txt"  # a list's missing entry fails as that model
    listing.write_text("missing.obj\n")
    out = tmp_path / "out"
    code = main(
        [
            "batch",
            str(models),
            str(bad),
            str(listing),
            "-o",
            str(out),
            "--orbit",
            "2",
            "--size",
            "32x32",
        ]
    )
    captured = capsys.readouterr()
    assert code == 1
    assert "4 of 6 models failed" in captured.err and "manifest.jsonl" in captured.err
    assert "6 models, 4 views rendered, 4 failed" in captured.out
    lines = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert len(lines) == 6
    status = {Path(r["input"]).name: r for r in lines}
    assert status["ball.obj"]["status"] == status["lshape.ply"]["status"] == "ok"
    assert status["ball.obj"]["views"] == 2 and status["ball.obj"]["rendered"] == 2
    assert "no triangles" in status["empty.obj"]["error"]
    assert "NaN" in status["nan.obj"]["error"]
    assert "corrupt.ply" in status["corrupt.ply"]["error"]
    assert "no such file" in status["missing.obj"]["error"]
    for r in lines:
        assert set(r) == {"input", "output", "views", "rendered", "seconds", "status", "error"}
    assert not (out / "nan" / "transforms.json").exists()
    assert len(list((out / "ball" / "images").iterdir())) == 2


@pytest.mark.parametrize(
    "args, message",
    [
        (["--outputs", "color,alpha,alpha"], "--outputs.*each channel once"),
        (["--depth-format", "png"], "--depth-format.*only with depth in --outputs"),
        (["--outputs", "colour"], "--outputs.*expected names from color,alpha"),
        (["--png-level", "12"], "--png-level.*<= 9"),
        (["--shading", "toon"], "shading: expected one of"),
        (["--gather"], "--gather: only with --engine ray"),
    ],
)
def test_bad_options_give_one_line_and_write_nothing(models, tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(["batch", str(models / "ball.obj"), "-o", str(out), *args]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("glphong batch: error:")
    import re

    assert re.search(message, err), err
    assert not out.exists()


def test_engine_ray_without_ray_says_how_to_install(models, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(glphong.GlphongError, match=r"pip install 'glphong\[ray\]'"):
        batch.render_models([models / "ball.obj"], tmp_path / "o", batch.orbit(1), engine="ray")


# -- resume, Ctrl-C, memory -------------------------------------------------------------------------


def test_resume_redoes_only_missing_and_broken_frames(models, tmp_path):
    out = tmp_path / "out"
    args = [models / "ball.obj", models / "lshape.ply", "-o", out, "--orbit", "6", "--size", "40x40"]
    assert _quiet_main(*args) == 0
    images = out / "ball" / "images"
    before = {p.name: p.stat().st_mtime_ns for p in images.iterdir()}
    reference = _read(images / "00002.png")
    (images / "00001.png").unlink()
    (images / "00002.png").write_bytes((images / "00002.png").read_bytes()[:100])  # torn
    (images / ".00003.png.abcd.tmp").write_bytes(b"left by a killed run")
    lshape_line = json.loads((out / "manifest.jsonl").read_text().splitlines()[1])
    result = batch.render_models(
        args[:2], out, batch.orbit(6), batch.BatchOptions(width=40, height=40, resume=True)
    )
    assert [r["rendered"] for r in result.records] == [2, 0]
    assert result.rendered == 2 and result.views == 12
    after = {p.name: p.stat().st_mtime_ns for p in images.iterdir()}
    assert sorted(after) == [f"{k:05d}.png" for k in range(6)]  # the temporary is gone
    assert all(after[n] == before[n] for n in after if n not in ("00001.png", "00002.png"))
    assert np.array_equal(_read(images / "00002.png"), reference)
    lines = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert [r["output"] for r in lines] == ["ball", "lshape"]  # compacted: one line per model
    assert lines[1] == lshape_line  # skipped whole: its line stands


def _wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def test_ctrl_c_stops_within_a_second_leaves_whole_files_and_resumes(models, tmp_path):
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "glphong",
        "batch",
        str(models / "lshape.ply"),
        "-o",
        str(out),
        "--orbit",
        "1500",
        "--size",
        "96x96",
        "--quiet",
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=tmp_path)
    images = out / "lshape" / "images"
    try:
        assert _wait_for(lambda: images.is_dir() and len(os.listdir(images)) > 20, 60)
        proc.send_signal(signal.SIGINT)
        start = time.monotonic()
        _, err = proc.communicate(timeout=10)
        stopped = time.monotonic() - start
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err.decode()
    assert stopped < 1.0, f"took {stopped:.2f} s to stop"
    names = os.listdir(images)
    assert 20 < len(names) < 1500
    assert not [n for n in names if not n.endswith(".png")]  # no temporaries
    assert all(png_complete(images / n) for n in names)
    assert not (out / "lshape" / "transforms.json").exists()
    # Run again with --resume: only what is left, then the model is complete.
    result = batch.render_models(
        [models / "lshape.ply"], out, batch.orbit(1500), batch.BatchOptions(width=96, height=96, resume=True)
    )
    assert result.rendered == 1500 - len(names)
    assert len(os.listdir(images)) == 1500 and (out / "lshape" / "transforms.json").is_file()


def test_ctrl_c_stops_worker_processes_within_a_second(models, tmp_path):
    out = tmp_path / "out"
    cmd = long_batch_command(models, out)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=tmp_path)
    folders = [out / "ball" / "images", out / "lshape" / "images"]
    try:
        assert _wait_for(lambda: all(f.is_dir() and len(os.listdir(f)) > 10 for f in folders), 90)
        proc.send_signal(signal.SIGINT)  # to the parent only: it tells its workers
        start = time.monotonic()
        _, err = proc.communicate(timeout=10)
        stopped = time.monotonic() - start
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert stopped < 1.0, f"took {stopped:.2f} s to stop"
    for folder in folders:
        names = os.listdir(folder)
        assert names and not [n for n in names if not n.endswith(".png")]
        assert all(png_complete(folder / n) for n in names)


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="reads /proc/self/statm")
def test_memory_stays_flat_over_many_views(models, tmp_path, gpu_renderer):
    from concurrent.futures import ThreadPoolExecutor

    samples = []
    job = batch.ModelJob(0, str(models / "ball.obj"), "ball")
    options = batch.BatchOptions(width=64, height=64)
    views = batch.random_views(1500, seed=4)
    count = [0]

    def progress(n):
        count[0] += n
        if count[0] % 250 == 0:
            samples.append(_rss_mb())

    with ThreadPoolExecutor(2) as pool:
        record = batch.render_model(
            job, views, options, gpu_renderer, pool, out_dir=tmp_path, progress=progress
        )
    assert record["status"] == "ok" and record["rendered"] == 1500
    growth = max(samples[1:]) - samples[1]
    assert growth < 8, f"RSS grew {growth:.1f} MB from 500 to 1500 views: {samples}"


# -- workers, shards, devices ----------------------------------------------------------------------


def test_worker_processes_write_what_one_process_writes(models, tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    views = batch.orbit(3)
    options = batch.BatchOptions(width=48, height=40)
    batch.render_models([models], one, views, options)
    result = batch.render_models([models], two, views, options, workers=2, devices=[0])  # both on EGL 0
    assert [r["status"] for r in result.records] == ["ok", "ok"]
    for name in ("ball", "lshape"):
        assert (one / name / "transforms.json").read_bytes() == (two / name / "transforms.json").read_bytes()
        for k in range(3):
            rel = f"{name}/images/{k:05d}.png"
            assert (one / rel).read_bytes() == (two / rel).read_bytes()
    lines = (two / "manifest.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["output"] for line in lines) == ["ball", "lshape"]


def test_shards_split_the_models_and_merge_joins_their_manifests(models, tmp_path, capsys):
    out = tmp_path / "out"
    more = tmp_path / "more"
    more.mkdir()
    _ball(more / "c.obj", 1)
    args = [models, more, "-o", out, "--orbit", "1", "--size", "24x24"]
    assert _quiet_main(*args, "--shard", "0/2") == 0
    assert main(["batch", "--merge", str(out)]) == 1
    assert "shard(s) 1 of 2 have no manifest" in capsys.readouterr().err
    assert _quiet_main(*args, "--shard", "1/2") == 0
    first = {json.loads(x)["output"] for x in (out / "manifest-0-of-2.jsonl").read_text().splitlines()}
    second = {json.loads(x)["output"] for x in (out / "manifest-1-of-2.jsonl").read_text().splitlines()}
    assert first == {"ball", "c"} and second == {"lshape"}
    assert main(["batch", "--merge", str(out)]) == 0
    merged = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert [r["output"] for r in merged] == ["ball", "c", "lshape"]
    assert all(r["status"] == "ok" for r in merged)


def test_egl_device_for_a_cuda_gpu():
    four = [dev.EGLDevice(0, cuda=None, software=True)] + [
        dev.EGLDevice(i + 1, cuda=c) for i, c in enumerate((1, 0, 3, 2))
    ]
    # A driver numbering every GPU: match CUDA_VISIBLE_DEVICES's physical ordinal.
    assert dev.egl_index_for_cuda(four, ["3"]) == 3
    assert dev.egl_index_for_cuda(four, ["0"]) == 2
    assert dev.egl_index_for_cuda(four, None) == 2  # nothing masked: CUDA device 0
    # A driver numbering only the visible GPUs (one visible: it reports ordinal 0).
    masked = [dev.EGLDevice(0, software=True), dev.EGLDevice(1), dev.EGLDevice(2, cuda=0), dev.EGLDevice(3)]
    assert dev.egl_index_for_cuda(masked, ["2"]) == 2
    assert dev.egl_index_for_cuda(four, ["GPU-1234-abcd"]) is None  # a UUID: no ordinal to match
    assert dev.egl_index_for_cuda([dev.EGLDevice(0, software=True)], ["0"]) is None  # Mesa only
    assert dev.resolve_device(5, {"CUDA_VISIBLE_DEVICES": "3"}, four) == 5  # asked for: kept
    assert dev.resolve_device(None, {"CUDA_VISIBLE_DEVICES": "3"}, four) == 3
    assert dev.resolve_device(None, {}, four) is None
    with pytest.warns(RuntimeWarning, match="no EGL device matches CUDA_VISIBLE_DEVICES=7"):
        assert dev.resolve_device(None, {"CUDA_VISIBLE_DEVICES": "7"}, four) is None


def test_workers_spread_over_the_hardware_devices():
    listed = [dev.EGLDevice(0, cuda=0), dev.EGLDevice(1, cuda=1), dev.EGLDevice(2, software=True)]
    assert dev.default_devices(listed) == [0, 1]
    assert dev.default_devices([dev.EGLDevice(0, software=True)]) == [None]
    assert dev.worker_devices(5, [0, 1]) == [0, 1, 0, 1, 0]
    assert dev.worker_devices(2, []) == [None, None]
    for d in dev.egl_devices():  # this machine's, whatever they are
        assert isinstance(d.index, int) and (d.cuda is None or d.cuda >= 0)


# -- turntables -----------------------------------------------------------------------------------


def test_turntable_gif_loops_and_shows_the_model(models, tmp_path, gpu_renderer):
    pytest.importorskip("imageio")
    path = tmp_path / "spin.gif"
    assert (
        main(
            [
                "turntable",
                str(models / "lshape.ply"),
                "-o",
                str(path),
                "--frames",
                "12",
                "--fps",
                "20",
                "--size",
                "64x48",
            ]
        )
        == 0
    )
    scene, _ = batch.load_model(models / "lshape.ply")
    cams = batch.view_cameras(scene, batch.orbit(12), batch.BatchOptions(width=64, height=48))
    with Image.open(path) as im:
        assert im.n_frames == 12 and im.info["loop"] == 0 and im.info["duration"] == 50
        assert im.size == (64, 48)
        for k in (0, 5):
            im.seek(k)
            frame = np.asarray(im.convert("RGB")).astype(int)
            from dataclasses import replace

            ref = gpu_renderer.render(replace(scene, camera=cams[k]), dtype=np.uint8).astype(int)
            assert np.abs(frame - ref).mean() < 4  # the palette's rounding only
    assert not [p for p in tmp_path.iterdir() if p.name != "spin.gif"]


def test_turntable_mp4_decodes_to_its_frames(models, tmp_path):
    iio = pytest.importorskip("imageio.v2")
    pytest.importorskip("imageio_ffmpeg")
    path = tmp_path / "spin.mp4"
    assert (
        main(["turntable", str(models / "ball.obj"), "-o", str(path), "--frames", "10", "--size", "64x64"])
        == 0
    )
    reader = iio.get_reader(path)
    frames = [f for f in reader]
    reader.close()
    assert len(frames) == 10 and frames[0].shape == (64, 64, 3) and frames[0].max() > 50
    assert (
        main(["turntable", str(models / "ball.obj"), "-o", str(tmp_path / "odd.mp4"), "--size", "63x64"]) == 1
    )
    assert main(["turntable", str(models / "ball.obj"), "-o", str(tmp_path / "spin.avi")]) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spin.mp4"]
