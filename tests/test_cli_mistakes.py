"""Everyday command-line mistakes and gaps (issue 13, items 16, 17, 18)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import glphong

from support.commands import run


def _one_line_error(r, message, status=None):
    assert r.returncode != 0 if status is None else r.returncode == status
    assert message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_version():
    r = run("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"glphong {glphong.__version__}"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--light", "1,2,3:"], "argument --light: expected a light colour r,g,b after ':', got '1,2,3:'"),
        (["--size", "-5x10"], "argument --size: expected positive sizes, got '-5x10'"),
        (["--size", "0x10"], "argument --size: expected positive sizes"),
        (["--near", "-1"], "argument --near: expected a positive number, got '-1'"),
        (["--color", "2,0,0"], "color: expected values in [0, 1]"),
        (["--ambient", "1,1"], "argument --ambient: expected x,y,z as 3 comma-separated numbers"),
        (["--near", "5", "--far", "1"], "far: expected a value > near (5), got 1"),
    ],
)
def test_bad_values_are_named(tmp_path, args, message):
    out = tmp_path / "out.png"
    _one_line_error(run("render", "-o", out, "--size", "16x16", *args), message)
    assert not out.exists()


def test_negative_coordinates_are_values_not_options(tmp_path):
    out = tmp_path / "out.png"
    r = run(
        "render",
        "-o",
        out,
        "--size",
        "32x32",
        "--eye",
        "-3,-1,-4",
        "--target",
        "0,0,0",
        "--light",
        "-3,2,-4:1,1,1",
    )
    assert r.returncode == 0, r.stderr


def test_debug_works_after_the_subcommand(tmp_path):
    r = run("render", "-o", tmp_path / "out.png", "--size", "12", "--debug")
    assert r.returncode == 2  # a usage error is still one line
    r = run("render", tmp_path / "missing.obj", "-o", tmp_path / "out.png", "--debug")
    assert r.returncode == 1 and "Traceback" in r.stderr and "SceneFileNotFoundError" in r.stderr
    r = run("--debug", "render", tmp_path / "missing.obj", "-o", tmp_path / "out.png")
    assert "Traceback" in r.stderr


def test_color_ambient_near_far_flags(tmp_path):
    import trimesh

    mesh = tmp_path / "ball.ply"
    trimesh.creation.icosphere(3).export(mesh)
    common = ("--size", "48x48", "--eye", "0,0,4", "--target", "0,0,0", "--backend", "cpu")
    out = tmp_path / "green.png"
    r = run(
        "render",
        mesh,
        "-o",
        out,
        *common,
        "--color",
        "0,1,0",
        "--ambient",
        "1,1,1",
        "--ka",
        "1",
        "--kd",
        "0",
        "--ks",
        "0",
    )
    assert r.returncode == 0, r.stderr
    assert np.asarray(Image.open(out))[24, 24].tolist() == [0, 255, 0]  # ambient only: c * ka * Ia
    out = tmp_path / "clipped.png"  # a far plane in front of the ball clips all of it away
    r = run("render", mesh, "-o", out, *common, "--near", "0.5", "--far", "2", "--allow-empty")
    assert r.returncode == 0, r.stderr
    assert not np.asarray(Image.open(out)).any()
    r = run("render", mesh, "-o", out, *common, "--near", "3.5", "--far", "6")
    assert r.returncode == 0 and np.asarray(Image.open(out)).any()


def test_help_says_what_the_demo_is_and_how_the_course_framing_mirrors():
    top = run("--help").stdout
    assert "seed" not in top and "the course demo" in top
    render_help = " ".join(run("render", "--help").stdout.split())
    assert "--course-framing" in render_help
    assert "dog faces left here and right in `glphong demo" in render_help
    demo_help = " ".join(run("demo", "--help").stdout.split())
    assert "dog faces right here, left in `glphong render`" in demo_help


def test_course_framing_mirrors_the_render(tmp_path):
    plain, mirrored = tmp_path / "plain.png", tmp_path / "mirrored.png"
    assert run("render", "-o", plain, "--size", "64x48").returncode == 0
    r = run("render", "-o", mirrored, "--size", "64x48", "--course-framing")
    assert r.returncode == 0, r.stderr
    a, b = np.asarray(Image.open(plain)), np.asarray(Image.open(mirrored))
    assert np.array_equal(a[:, ::-1], b) and not np.array_equal(a, b)


def test_course_framing_of_the_course_scene_matches_the_demo(tmp_path, course_path):
    from glphong.course import render_course_framed

    r = run("render", course_path, "-o", tmp_path / "dog.png", "--course-framing")
    assert r.returncode == 0, r.stderr
    framed = render_course_framed(glphong.load_scene(course_path))
    png = np.asarray(Image.open(tmp_path / "dog.png")).astype(int)
    assert np.mean(np.abs(png - np.rint(framed * 255)).max(axis=2) > 2) < 0.005


def test_compare_refuses_bad_limits(tmp_path):
    _one_line_error(
        run("compare", "-o", tmp_path / "r.png", "--tol", "-1"),
        "argument --tol: expected a tolerance from 0 to 255 steps of 1/255, got '-1'",
        2,
    )
    _one_line_error(
        run("compare", "-o", tmp_path / "r.png", "--max-frac", "2"),
        "argument --max-frac: expected a fraction from 0 to 1, got '2'",
        2,
    )
    assert not (tmp_path / "r.png").exists()


def test_heat_map_scale_is_robust():
    a = np.zeros((100, 100, 3))
    b = a.copy()
    b[:50] += 3 / 255  # half the picture off by 3/255...
    b[0, 0] = 1.0  # ...and one pixel off by everything
    d = glphong.compare(a, b)
    assert d.heat_scale() == pytest.approx(4 / 255)  # the 99th percentile, floored at 4/255
    heat = d.heatmap()
    assert heat[10, 10].max() > 0.5  # the 3/255 region shows, not black beside the outlier
    b[:50] += 7 / 255
    b[0, 0] = 1.0
    assert glphong.compare(a, b).heat_scale() == pytest.approx(10 / 255)


def test_compare_report_is_labelled_with_a_colour_scale(tmp_path):
    from glphong.compare_cli import BAR_H, LABEL_H, PAD

    out = tmp_path / "report.png"
    r = run("compare", "-o", out, "--size", "120x90")
    assert r.returncode == 0, r.stderr
    assert "heat map  white at" in r.stdout
    pic = np.asarray(Image.open(out)).astype(int)
    assert pic.shape == (LABEL_H + 90 + PAD + BAR_H + 18 + PAD, 3 * 120 + 4 * PAD, 3)
    labels = pic[:LABEL_H]
    for k in range(3):  # dark text above each panel
        strip = labels[:, PAD + k * (120 + PAD) : PAD + k * (120 + PAD) + 120]
        assert np.count_nonzero(strip.max(axis=2) < 100) > 20
    bar = pic[LABEL_H + 90 + PAD + BAR_H // 2, 3 * PAD + 240 : 3 * PAD + 360]
    assert bar[0].max() < 30 and bar[-1].min() > 225  # black to white, left to right
    assert np.all(np.diff(bar.sum(axis=1)) >= -3)
    ticks = pic[LABEL_H + 90 + PAD + BAR_H + 1 :, 3 * PAD + 240 :]
    assert np.count_nonzero(ticks.max(axis=2) < 100) > 20  # the scale's values
