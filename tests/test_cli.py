"""The command line: render and info (issue 2)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def test_render_builtin_model(tmp_path):
    out = tmp_path / "knot.png"
    r = run("render", "-o", out, "--size", "160x120", "--shading", "gouraud")
    assert r.returncode == 0, r.stderr
    assert "160x120 gouraud" in r.stdout
    img = np.asarray(Image.open(out))
    assert img.shape == (120, 160, 3) and img.std() > 10


def test_render_flags_override_the_input(tmp_path):
    import trimesh

    mesh = tmp_path / "ball.ply"
    trimesh.creation.icosphere(3).export(mesh)
    out = tmp_path / "ball.png"
    r = run(
        "render",
        mesh,
        "-o",
        out,
        "--size",
        "64x64",
        "--eye",
        "0,0,4",
        "--target",
        "0,0,0",
        "--fov",
        "40",
        "--light",
        "0,0,4:1,0,0",
        "--ka",
        "0",
        "--ks",
        "0",
        "--background",
        "0,0,1",
    )
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(out)).astype(int)
    assert img[0, 0].tolist() == [0, 0, 255]  # background flag
    centre = img[32, 32]
    assert centre[0] > 150 and centre[1] == 0 and centre[2] == 0  # only a red light, no ambient


@pytest.mark.parametrize(
    "args, message",
    [
        (["render", "-o", "{out}", "--size", "12"], "expected WIDTHxHEIGHT"),
        (["render", "-o", "{out}", "--light", "1,2"], "expected a light position"),
        (["render", "-o", "{out}", "--ka", "-1"], "ka: expected a value >= 0"),
        (["render", "-o", "{out}", "--eye", "0,0,0", "--target", "0,0,0"], "eye, target"),
        (["render", "{missing}", "-o", "{out}"], "no such file"),
        (["render", "-o", "{out}", "--size", "40000x10"], "width"),
    ],
)
def test_bad_arguments_give_one_line_and_no_file(tmp_path, args, message):
    out = tmp_path / "out.png"
    args = [a.format(out=out, missing=tmp_path / "missing.obj") for a in args]
    r = run(*args)
    assert r.returncode != 0
    assert message in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


def test_debug_shows_the_traceback(tmp_path):
    r = run("--debug", "render", "-o", tmp_path / "x.png", "--ka", "-1")
    assert r.returncode != 0 and "Traceback" in r.stderr


def test_info_lists_the_backends():
    r = run("info")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert any(line.startswith("egl: ") for line in lines) and any(
        line.startswith("osmesa: ") for line in lines
    )
    assert any(line.startswith("cpu: ") for line in lines)


def test_render_a_shading_mode_of_your_own(tmp_path):
    shaders = tmp_path / "shaders"
    shaders.mkdir()
    (shaders / "toon.vert").write_text(
        "#version 330 core\nin vec3 in_position;\nuniform mat4 u_mvp;\n"
        "void main() { gl_Position = u_mvp * vec4(in_position, 1.0); }\n"
    )
    (shaders / "toon.frag").write_text(
        "#version 330 core\nout vec4 f;\nvoid main() { f = vec4(0.0, 1.0, 0.0, 1.0); }\n"
    )
    out = tmp_path / "toon.png"
    r = run("render", "-o", out, "--size", "64x48", "--shaders", shaders, "--shading", "toon")
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(out))
    assert (img == [0, 255, 0]).all(axis=2).mean() > 0.05
    r = run("render", "-o", tmp_path / "x.png", "--shading", "toon")  # not without --shaders
    assert r.returncode == 1 and "shading: expected one of" in r.stderr and not (tmp_path / "x.png").exists()
