"""What a new user meets at the edges of the command line: ``--outputs alpha``, misspelled
options, and errors that name the flag as typed (issue 19, rough edges)."""

from __future__ import annotations

import json
import re

import pytest
from PIL import Image

from glphong.cli import main

from support.commands import one_line_error, run

# -- --outputs alpha --------------------------------------------------------------------------------


@pytest.fixture()
def ball(tmp_path):
    import trimesh

    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(2).export(path)
    return path


@pytest.mark.parametrize("outputs, files", [("alpha", ["images"]), ("depth", ["depth", "images"])])
def test_outputs_without_color_still_write_colour(ball, tmp_path, outputs, files):
    out = tmp_path / "out"
    argv = ["batch", str(ball), "-o", str(out), "--orbit", "1", "--size", "24x16", "--backend", "cpu"]
    assert main([*argv, "--outputs", outputs]) == 0
    model = out / "ball"
    assert sorted(p.name for p in model.iterdir() if p.is_dir()) == files
    image = Image.open(model / "images" / "00000.png")
    assert image.mode == ("RGBA" if outputs == "alpha" else "RGB")
    frame = json.loads((model / "transforms.json").read_text())["frames"][0]
    assert frame["file_path"] == "images/00000.png"


# -- misspelled options, flags named as typed ------------------------------------------------------


def test_a_misspelled_option_suggests_the_nearest_and_the_subcommand_help(tmp_path):
    r = run("render", "-o", tmp_path / "out.png", "--shadding", "flat")
    one_line_error(r, "glphong render: error: unrecognized arguments: --shadding")
    assert "did you mean --shading?" in r.stderr and "(see glphong render --help)" in r.stderr
    r = run("render", "-o", tmp_path / "out.png", "--fvo=20")
    one_line_error(r, "did you mean --fov?")
    r = run("render", "-o", tmp_path / "out.png", "--zzzzzz")
    one_line_error(r, "unrecognized arguments: --zzzzzz (see glphong render --help)")
    assert not (tmp_path / "out.png").exists()


def test_a_misspelled_batch_option_points_at_batch_help(tmp_path, capsys):
    with pytest.raises(SystemExit) as caught:
        main(["batch", "m.obj", "-o", str(tmp_path / "out"), "--outptus", "depth"])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert "did you mean --outputs?" in err and "(see glphong batch --help)" in err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fov", "200"], "error: --fov: expected a value < 180, got 200"),
        (["--fov", "0"], "error: --fov: expected a value > 0, got 0"),
        (
            ["--shaders", "no_such_folder"],
            "error: --shaders: expected an existing folder, got 'no_such_folder'",
        ),
        (["--samples", "0"], "error: --samples: expected an integer >= 1, got 0"),
        (["--samples", "3", "--backend", "cpu"], "error: --samples: the CPU renderer reproduces"),
        (["--size", "40000x10"], "error: --size (width): expected an integer <= "),
    ],
)
def test_errors_from_a_flag_name_the_flag(tmp_path, args, message):
    out = tmp_path / "out.png"
    r = run("render", "-o", out, "--size", "16x16", *args)
    one_line_error(r, message)
    for param in ("fov_y:", "shader_dir:", "samples:", "width:"):
        assert not re.search(rf"error: {param}", r.stderr)
    assert not out.exists()


def test_errors_from_a_flag_on_a_mesh_file_name_the_flag(ball, tmp_path):
    r = run("render", ball, "-o", tmp_path / "out.png", "--fov", "190")
    one_line_error(r, "error: --fov: expected a value < 180, got 190")
