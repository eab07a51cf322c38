"""The seed's demo (issue 4): `glphong demo [INPUT] -o DIR` and demo/demo.py write the 8
images (Gouraud and Phong, each lighting term alone and all three) and a labelled contact
sheet; bad course scenes give one-line errors and no output."""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong import course, demo
from glphong.knot import default_scene

ROOT = Path(__file__).resolve().parent.parent
NAMES = [f"{s}_{t}.png" for s in demo.SHADERS for t in demo.TERMS]


def run_glphong(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def read_png(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


def test_demo_command_writes_eight_images_and_a_contact_sheet(tmp_path):
    out = tmp_path / "new" / "demo"  # the folder does not exist yet
    result = run_glphong("demo", "-o", out, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(NAMES + [demo.SHEET_NAME])
    images = {name: read_png(out / name) for name in NAMES}
    assert all(img.shape == (512, 512, 3) for img in images.values())
    # Eight pictures, all different but the two ambient-only ones (ambient light does not
    # depend on where the lighting is computed).
    assert np.abs(images["gouraud_ambient.png"].astype(int) - images["phong_ambient.png"]).max() <= 1
    flat = [img.astype(int) for name, img in images.items() if name != "phong_ambient.png"]
    assert min(np.abs(a - b).mean() for i, a in enumerate(flat) for b in flat[i + 1 :]) > 0.2
    # The all-terms Phong picture is the built-in scene's ordinary render.
    reference = glphong.images.to_uint8(glphong.render(default_scene(), "phong"))
    assert np.abs(images["phong_all.png"].astype(int) - reference).max() <= 1
    sheet = read_png(out / demo.SHEET_NAME)
    assert sheet.shape[1] > 4 * 300 and sheet.shape[0] > 2 * 300
    assert "8 images" in result.stdout


def test_term_images_add_up_and_gouraud_differs_from_phong():
    scene = default_scene(160, 160)
    # Lights dimmed so that no term sum reaches 1 anywhere: 0.35 * 0.4 + (0.75 + 0.8) * 0.4 *
    # (0.85 + 0.32) < 1. (Gouraud clamps at the vertices, so near a clamped vertex the
    # interpolated terms would not add up, rightly.)
    dim = tuple(replace(light, intensity=0.4 * light.intensity) for light in scene.lights)
    images = demo.demo_images(replace(scene, lights=dim, background=(0, 0, 0)))
    for shader in demo.SHADERS:
        parts = sum(images[shader, t].astype(np.float64) for t in ("ambient", "diffuse", "specular"))
        total = images[shader, "all"].astype(np.float64)
        assert total.max() < 1 and all(images[shader, t].max() > 0.05 for t in demo.TERMS)
        assert np.abs(parts - total).max() <= 2 / 255 + 1e-6, shader
    # The built-in model is coarse enough that Gouraud smears the highlights Phong keeps.
    images = demo.demo_images(scene)
    spec = glphong.compare(images["gouraud", "specular"], images["phong", "specular"])
    assert spec.max_abs > 0.2 and images["phong", "specular"].max() > 0.5


def test_term_material_switches_off_the_other_terms():
    mat = glphong.Material(ka=0.2, kd=0.7, ks=0.4, shininess=9, color=(1, 0, 0))

    def terms(m):
        return (m.ka, m.kd, m.ks, m.shininess, tuple(m.color))

    assert terms(demo.term_material(mat, "ambient")) == (0.2, 0, 0, 9, (1, 0, 0))
    assert terms(demo.term_material(mat, "diffuse")) == (0, 0.7, 0, 9, (1, 0, 0))
    assert terms(demo.term_material(mat, "specular")) == (0, 0, 0.4, 9, (1, 0, 0))
    assert demo.term_material(mat, "all") is mat


def test_contact_sheet_holds_each_image_under_its_labels():
    rng = np.random.default_rng(4)
    images = {(s, t): rng.random((40, 60, 3)).astype(np.float32) for s in demo.SHADERS for t in demo.TERMS}
    sheet = demo.contact_sheet(images, tile=100, title="a title")
    pad, label_h, left = demo.SHEET_PAD, demo.SHEET_LABEL_H, demo.SHEET_ROW_LABEL_W
    top = 2 * label_h  # title strip + label strip
    for r, shader in enumerate(demo.SHADERS):
        y = top + r * (40 + pad)
        row_label = sheet[y : y + 40, :left]
        assert (row_label.min(axis=2) < 128).sum() > 30, shader  # the shader's name is drawn
        for c, term in enumerate(demo.TERMS):
            x = left + pad + c * (60 + pad)
            tile = sheet[y : y + 40, x : x + 60]
            np.testing.assert_array_equal(tile, glphong.images.to_uint8(images[shader, term]))
            if r == 0:
                label = sheet[label_h:top, x : x + 60]
                assert (label.min(axis=2) < 128).sum() > 30, term  # the term's label is drawn
    assert (sheet[:label_h].min(axis=2) < 128).sum() > 30  # the title


def fail_fifth_call(monkeypatch, owner, name):
    """`owner.name` raises on its 5th call (a full disk, say); the calls before it work."""
    real = getattr(owner, name)
    calls = []

    def call(*args, **kw):
        calls.append(1)
        if len(calls) == 5:
            raise glphong.GlphongError("disk full (the test)")
        return real(*args, **kw)

    monkeypatch.setattr(owner, name, call)
    return calls


def test_a_failed_write_leaves_no_demo_images_behind(tmp_path, monkeypatch):
    rng = np.random.default_rng(3)
    images = {(s, t): rng.random((12, 16, 3)).astype(np.float32) for s in demo.SHADERS for t in demo.TERMS}
    old = tmp_path / "old"
    old.mkdir()
    (old / "keep.txt").write_text("mine")
    calls = fail_fifth_call(monkeypatch, glphong.images, "save_png")
    for out in (tmp_path / "new" / "demo", old):
        calls.clear()
        with pytest.raises(glphong.GlphongError, match="disk full"):
            demo.write_demo(images, out)
        assert len(calls) == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old"]  # no "new", no temporary
    assert [p.name for p in old.iterdir()] == ["keep.txt"]
    monkeypatch.undo()
    written = demo.write_demo(images, old)
    assert sorted(p.name for p in old.iterdir()) == sorted(NAMES + [demo.SHEET_NAME, "keep.txt"])
    assert written[-1] == old / demo.SHEET_NAME and all(p.is_file() for p in written)


def test_course_scene_demo_gives_the_course_pictures(course_path, course_dict, tmp_path):
    out = tmp_path / "course"
    result = run_glphong("demo", course_path, "-o", out)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(NAMES + [demo.SHEET_NAME])
    d = course_dict
    lights = [course.PointLight(p, i) for p, i in zip(d["light_positions"], d["light_intensities"])]
    for shader in demo.SHADERS:
        for term, (a, k, s) in {
            "ambient": (1, 0, 0),
            "diffuse": (0, 1, 0),
            "specular": (0, 0, 1),
            "all": (1, 1, 1),
        }.items():
            mat = course.PhongMaterial(a * d["ka"], k * d["kd"], s * d["ks"], d["n"])
            expected = course.render_object(
                shader,
                d["focal"],
                d["cam_eye"],
                d["cam_lookat"],
                d["cam_up"],
                d["bg_color"],
                d["M"],
                d["N"],
                d["H"],
                d["W"],
                d["verts"],
                d["vertex_colors"],
                d["face_indices"],
                mat,
                lights,
                d["Ia"],
            )
            got = read_png(out / f"{shader}_{term}.png").astype(int)
            assert np.abs(got - glphong.images.to_uint8(expected)).max() <= 1, (shader, term)
    # Course framing: of the dog's upper half, the nose (furthest to world -x) is on the right.
    picture = read_png(out / "phong_all.png")
    dog = np.any(picture < 250, axis=2)
    rows = np.flatnonzero(dog.any(axis=1))
    upper = dog[rows.min() : (rows.min() + rows.max()) // 2]
    assert np.flatnonzero(upper.any(axis=0)).max() > 0.85 * picture.shape[1]


def test_demo_script_for_students(course_path, tmp_path):
    result = subprocess.run(
        [sys.executable, str(ROOT / "demo" / "demo.py"), str(course_path), str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(NAMES)
    cli = tmp_path / "cli"
    assert run_glphong("demo", course_path, "-o", cli).returncode == 0
    for name in NAMES:
        assert np.array_equal(read_png(tmp_path / "out" / name), read_png(cli / name)), name


def test_demo_script_without_a_scene_uses_the_built_in_model(tmp_path):
    result = subprocess.run(
        [sys.executable, str(ROOT / "demo" / "demo.py")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    phong = read_png(tmp_path / "demo-out" / "phong_all.png")
    # The course framing mirrors the main API's picture of the same scene.
    main = glphong.images.to_uint8(glphong.render(default_scene(), "phong"))
    assert np.mean(np.abs(phong.astype(int) - main[:, ::-1]) > 2) < 0.01


# -- bad course scenes on the command line ----------------------------------------------------------


def bad_course_dicts():
    from glphong.knot import course_dict

    good = course_dict(32, 32)
    return {
        "missing_key": ({k: v for k, v in good.items() if k != "focal"}, r"missing key\(s\) focal"),
        "verts_rows": ({**good, "verts": good["verts"].T}, r"verts: expected shape \(3, Nv\)"),
        "faces_rows": ({**good, "face_indices": good["face_indices"][:2]}, "face_indices: expected shape"),
        "faces_range": (
            {**good, "face_indices": good["face_indices"] + 10**6},
            "face_indices: expected indices in",
        ),
        "colors_count": (
            {**good, "vertex_colors": good["vertex_colors"][:, :5]},
            "vertex_colors: expected shape",
        ),
        "lights_text": ({**good, "light_positions": "abc"}, "light_positions: expected numbers"),
        "ragged_verts": ({**good, "verts": [[1.0, 2.0], [3.0]]}, "verts: expected numbers"),
        "focal_text": ({**good, "focal": "seventy"}, "focal: expected a real number"),
        "M_fraction": ({**good, "M": 31.5}, "M: expected a whole number"),
    }


@pytest.mark.parametrize("command", ["render", "demo"])
def test_bad_course_files_give_one_line_errors_and_no_output(tmp_path, command):
    cases = bad_course_dicts()
    np.save(tmp_path / "not_a_dict.npy", np.zeros(3))
    (tmp_path / "junk.npy").write_bytes(b"this is not a .npy file")
    files = [(tmp_path / f"{name}.npy", pattern) for name, (data, pattern) in cases.items()]
    for path, (data, _) in zip([f for f, _ in files], cases.values()):
        np.save(path, data, allow_pickle=True)
    files += [
        (tmp_path / "not_a_dict.npy", "expected a course scene"),
        (tmp_path / "junk.npy", "not a readable .npy file"),
    ]
    if command == "demo":
        files = files[::3]  # the same loader; a few suffice
    for path, pattern in files:
        out = tmp_path / (path.stem + ("_out.png" if command == "render" else "_out"))
        result = run_glphong(command, path, "-o", out)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 1, (path.name, result.stderr)
        assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
        assert lines[0].startswith(f"glphong {command}: error: {path}"), lines[0]
        assert re.search(pattern, lines[0]), (pattern, lines[0])
        assert not out.exists()


def test_term_images_of_a_scene_of_several_objects_switch_every_objects_terms():
    """Each object keeps its own material in the demo; only the term's coefficients stay on."""
    from glphong.transforms import translate

    ball = glphong.Mesh(*_ico())
    scene = glphong.Scene(
        [
            glphong.Object(ball, glphong.Material(color=(0.9, 0.2, 0.2)), translate(-1.2, 0, 0)),
            glphong.Object(ball, glphong.Material(color=(0.2, 0.3, 0.9), ks=0.0), translate(1.2, 0, 0)),
        ],
        glphong.Camera((0, 0, 6), (0, 0, 0), width=96, height=64),
        [glphong.PointLight((2, 3, 5))],
        background=(0, 0, 0),
    )
    images = demo.demo_images(scene, backend="cpu")
    ambient, diffuse, everything = (images["phong", t] for t in ("ambient", "diffuse", "all"))
    # Ambient alone is ka * Ia * c: far darker than all three terms, on both objects.
    for half in (slice(0, 48), slice(48, 96)):
        assert ambient[:, half].max() < 0.5 * everything[:, half].max()
        assert diffuse[:, half].max() > 2 * ambient[:, half].max()
    # Each keeps its colour: the left ball is red, the right one blue.
    assert everything[:, :48, 0].max() > everything[:, :48, 2].max()
    assert everything[:, 48:, 2].max() > everything[:, 48:, 0].max()


def _ico():
    import trimesh

    tm = trimesh.creation.icosphere(2)
    return tm.vertices, tm.faces
