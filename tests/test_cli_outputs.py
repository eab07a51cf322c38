"""The channels beyond colour on the command line (docs/conventions.md section 11): glphong render
--transparent / --depth / --normals / --ids, and the channel figures of glphong compare.

The first tests stand a fixed frame in for the renderer, so they test the command's plumbing
(one render call, the files, the errors); the ones marked `needs_outputs` render for real."""

from __future__ import annotations

import inspect
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong import cli
from glphong import cpu as cpu_module
from glphong.compare import compare_channels
from glphong.cpu import multisample
from glphong.frames import Frame, empty_channels

needs_outputs = pytest.mark.skipif(
    "outputs" not in inspect.signature(glphong.Renderer.render).parameters,
    reason="needs Renderer.render(outputs=) (issue 11, the renderers' side)",
)


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)], capture_output=True, text=True, timeout=300
    )


# -- with a stand-in frame ------------------------------------------------------------------------


@pytest.fixture
def fake_render(monkeypatch):
    """Renderer.render returns a 40x30 frame with a drawn square (id 0 at depth 2.5, facing
    the viewer); every call is recorded."""
    calls = []

    def render(self, scene, shading="phong", *, outputs=None, **kw):
        calls.append(
            {"outputs": outputs, "transparent": scene.transparent, "background_alpha": scene.background_alpha}
        )
        h, w = 30, 40
        ch = empty_channels(outputs or ("color",), h, w, scene.background)
        if "color" in ch:
            ch["color"][8:20, 10:30] = (0.4, 0.2, 0.1) if "alpha" in ch else (0.8, 0.4, 0.2)
        if "alpha" in ch:
            ch["alpha"][8:20, 10:30] = 0.5  # a half-covered (multisampled) square, premultiplied
        if "depth" in ch:
            ch["depth"][8:20, 10:30] = 2.5
        if "normal" in ch:
            ch["normal"][8:20, 10:30] = (0, 0, 1)
        if "object_id" in ch:
            ch["object_id"][8:20, 10:30] = 0
        return ch["color"] if outputs is None else Frame(ch)

    monkeypatch.setattr(glphong.Renderer, "render", render)
    # glphong compare's colour side calls the oracle directly
    monkeypatch.setattr(
        cpu_module, "render_cpu", lambda scene, shading="phong", **kw: render(None, scene, shading, **kw)
    )
    monkeypatch.setattr(
        multisample,
        "render_cpu_multisample",
        lambda scene, shading="phong", samples=1, outputs=None: render(None, scene, shading, outputs=outputs),
    )
    return calls


def test_every_channel_in_one_render_call(fake_render, tmp_path, capsys):
    out = tmp_path / "c.png"
    rc = cli.main(
        [
            "render",
            "--backend",
            "cpu",
            "-o",
            str(out),
            "--transparent",
            "--depth",
            str(tmp_path / "d.png"),
            "--normals",
            str(tmp_path / "n.png"),
            "--ids",
            str(tmp_path / "i.png"),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    assert len(fake_render) == 1
    assert fake_render[0]["outputs"] == ("color", "alpha", "depth", "normal", "object_id")
    assert fake_render[0]["transparent"] and fake_render[0]["background_alpha"] == 0
    with Image.open(out) as im:
        assert im.mode == "RGBA"
        px = np.asarray(im)
    assert np.all(px[..., 3][:8] == 0) and np.all(px[8:20, 10:30, 3] == 128)
    assert list(px[10, 15, :3]) == [204, 102, 51]  # the premultiplied colour divided back
    ids = glphong.load_ids(tmp_path / "i.png")
    assert np.array_equal(ids >= 0, px[..., 3] > 0)
    depth = glphong.load_depth(tmp_path / "d.png")
    assert np.all(depth[ids == 0] == 2.5) and np.all(np.isinf(depth[ids == -1]))
    assert np.array_equal(np.asarray(Image.open(tmp_path / "n.png"))[10, 15], [128, 128, 255])
    assert "c.png, " in (printed := capsys.readouterr().out) and "i.png: 40x30" in printed


def test_one_channel_at_a_time_and_colour_alone(fake_render, tmp_path, capsys):
    assert (
        cli.main(
            ["render", "--backend", "cpu", "-o", str(tmp_path / "c.png"), "--depth", str(tmp_path / "d.npy")]
        )
        == 0
    )
    assert fake_render[-1]["outputs"] == ("color", "depth")
    with Image.open(tmp_path / "c.png") as im:
        assert im.mode == "RGB"
    assert np.load(tmp_path / "d.npy").dtype == np.float32
    assert cli.main(["render", "--backend", "cpu", "-o", str(tmp_path / "plain.png")]) == 0
    assert fake_render[-1]["outputs"] is None  # colour alone: the call of before


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--depth", "d.jpg"], "--depth: expected a file name ending in .npy, .png, .exr, got 'd.jpg'"),
        (["--normals", "n.exr"], "--normals: expected a file name ending in .npy, .png"),
        (["--ids", "ids"], "--ids: expected a file name ending in .npy, .png"),
        (["--transparent", "--background", "1,1,1"], "--background: expected no background colour"),
    ],
)
def test_bad_output_flags_are_one_line_before_any_rendering(fake_render, tmp_path, capsys, flags, message):
    rc = cli.main(["render", "--backend", "cpu", "-o", str(tmp_path / "c.png"), *flags])
    err = capsys.readouterr().err
    assert rc == 1 and message in err and len(err.strip().splitlines()) == 1
    assert fake_render == [] and list(tmp_path.iterdir()) == []


def test_compare_prints_and_checks_every_channel(fake_render, gpu_renderer, tmp_path, capsys):
    rc = cli.main(["compare", "-o", str(tmp_path / "r.png"), "--check"])
    out, err = capsys.readouterr()
    assert rc == 0, out + err
    channels = ("alpha", "depth", "normal", "object_id")
    assert [c["outputs"] for c in fake_render] == [None, None, channels, channels]  # colour, then channels
    for name in ("alpha", "depth", "normal", "object_id"):
        line = next(s for s in out.splitlines() if s.startswith(name))
        assert "100.000%" in line and line.endswith("within"), line


def test_compare_check_fails_on_a_channel_alone(fake_render, gpu_renderer, tmp_path, capsys, monkeypatch):
    render = glphong.Renderer.render

    def ids_off_on_the_gpu(self, scene, shading="phong", *, outputs=None, **kw):
        result = render(self, scene, shading, outputs=outputs, **kw)
        if outputs is not None and self.backend != "cpu":
            ids = result.object_id.copy()
            ids[ids == 0] = 1  # every drawn pixel gets another object's id
            result = Frame({**result, "object_id": ids})
        return result

    monkeypatch.setattr(glphong.Renderer, "render", ids_off_on_the_gpu)
    rc = cli.main(["compare", "-o", str(tmp_path / "r.png"), "--check"])
    out = capsys.readouterr().out
    assert rc == 1
    assert "over 2/255: 0.000% of pixels (limit 0.50%): within" in out
    assert next(s for s in out.splitlines() if s.startswith("object_id")).endswith("OVER")


# -- compare_channels -----------------------------------------------------------------------------


def _frame(shift_depth=0.0, flip_ids=0, tilt=0.0):
    ch = empty_channels(("color", "alpha", "depth", "normal", "object_id"), 20, 20)
    ch["alpha"][5:15, 5:15] = 1
    ch["depth"][5:15, 5:15] = 4.0
    ch["depth"][5, 5] += shift_depth
    ch["normal"][5:15, 5:15] = (0, 0, 1)
    ch["normal"][6, 6] = (tilt, 0, np.sqrt(1 - tilt**2))
    ch["object_id"][5:15, 5:15] = 2
    ch["object_id"].flat[:flip_ids] = 7
    return Frame(ch)


def test_compare_channels_figures_and_thresholds():
    same = compare_channels(_frame(), _frame())
    assert list(same) == ["alpha", "depth", "normal", "object_id"]
    assert all(a.share == 1.0 and a.ok() for a in same.values())
    assert same["depth"].pixels == 100 and same["alpha"].pixels == 400
    off = compare_channels(_frame(shift_depth=4e-3, flip_ids=3, tilt=0.01), _frame())
    assert off["depth"].share == 0.99 and abs(off["depth"].worst - 1e-3) < 1e-6 and not off["depth"].ok()
    assert off["normal"].share == 0.99 and off["normal"].worst == pytest.approx(0.01, abs=1e-6)
    assert off["object_id"].share == 1 - 3 / 400 and not off["object_id"].ok()
    assert compare_channels(_frame(flip_ids=2), _frame())["object_id"].ok()  # 99.5% exactly
    assert "within 0.0001 relative on 99.000% of pixels drawn in both (100)" in off["depth"].summary()
    assert compare_channels({"color": np.zeros((2, 2, 3))}, _frame()) == {}


# -- rendering for real (the renderers' side of issue 11) -------------------------------------------


@needs_outputs
@pytest.mark.parametrize("backend", ["cpu", "auto"])
def test_render_every_channel_of_the_builtin_model(tmp_path, backend):
    r = run(
        "render",
        "--backend",
        backend,
        "--size",
        "96x72",
        "-o",
        tmp_path / "c.png",
        "--transparent",
        "--depth",
        tmp_path / "d.png",
        "--normals",
        tmp_path / "n.png",
        "--ids",
        tmp_path / "i.png",
    )
    assert r.returncode == 0, r.stderr
    with Image.open(tmp_path / "c.png") as im:
        assert im.mode == "RGBA" and im.size == (96, 72)
        alpha = np.asarray(im)[..., 3]
    ids = glphong.load_ids(tmp_path / "i.png")
    depth = glphong.load_depth(tmp_path / "d.png")
    normal = glphong.load_normals(tmp_path / "n.png")
    drawn = ids >= 0
    assert 0.05 < drawn.mean() < 0.95
    assert np.array_equal(alpha == 0, ~drawn)  # alpha 0 exactly where nothing was drawn
    assert np.array_equal(np.isfinite(depth), drawn) and np.array_equal(normal.any(axis=2), drawn)
    assert set(np.unique(ids[drawn])) == {0}
    assert np.allclose(np.linalg.norm(normal[drawn], axis=1), 1, atol=1e-4)
    from glphong.knot import default_scene

    cam = default_scene().camera
    distance = np.linalg.norm(cam.eye - cam.target)
    assert 0.3 * distance < depth[drawn].min() < distance < depth[drawn].max() < 1.7 * distance


@needs_outputs
def test_compare_reports_every_channel(tmp_path):
    # Big enough that the knot's silhouette, where normals differ most, is under 0.5% of it.
    r = run("compare", "-o", tmp_path / "report.png", "--size", "320x240", "--check")
    if "no OpenGL backend" in r.stderr or "unavailable" in r.stderr:
        pytest.skip(r.stderr.strip())
    assert r.returncode == 0, r.stdout + r.stderr
    for name in ("alpha", "depth", "normal", "object_id"):
        line = next(s for s in r.stdout.splitlines() if s.startswith(name))
        assert line.endswith("within"), line


@needs_outputs
def test_the_readme_picture_script_shows_five_objects(tmp_path):
    from pathlib import Path

    script = Path(__file__).resolve().parent.parent / "demo" / "outputs.py"
    out = tmp_path / "sheet.png"
    r = subprocess.run(
        [sys.executable, script, "-o", out, "--size", "160x120", "--samples", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    pic = np.asarray(Image.open(out))
    assert pic.shape == (120, 640, 3)
    ids = pic[:, 480:].reshape(-1, 3)
    colours = {tuple(c) for c in ids}
    assert (0, 0, 0) in colours and len(colours) == 6  # nothing drawn + five objects
