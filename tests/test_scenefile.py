"""TOML scene files (issue 4): what they hold, defaults, `glphong render scene.toml` honouring
the file's shading and size, and errors that name the file and the key."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong.errors import SceneFileError, SceneFileNotFoundError
from glphong.framing import default_camera
from glphong.mesh_files import load_mesh
from glphong.scenefile import load_toml_scene, read_scene_file, scene_file_shading


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory) -> Path:
    """A folder with a small sphere PLY (no colours) in a sub-folder."""
    import trimesh

    folder = tmp_path_factory.mktemp("scenes")
    (folder / "meshes").mkdir()
    trimesh.creation.icosphere(subdivisions=3, radius=1.0).export(folder / "meshes" / "ball.ply")
    return folder


def values(obj) -> dict:
    """A frozen dataclass's fields, arrays as lists, so that two can be compared with ==."""
    import dataclasses

    return {
        f.name: (v.tolist() if isinstance(v, np.ndarray) else v)
        for f in dataclasses.fields(obj)
        for v in [getattr(obj, f.name)]
    }


def write(folder: Path, text: str, name: str = "scene.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


FULL = """\
    mesh = "meshes/ball.ply"
    shading = "gouraud"
    size = [96, 64]
    ambient = 0.3
    background = [0.1, 0.2, 0.3]

    [camera]
    eye = [0, 1, 5]
    target = [0, 0.5, 0]
    up = [0, 1, 0]
    fov = 30
    near = 0.5
    far = 50

    [material]
    ka = 0.25
    kd = 0.6
    ks = 0.3
    shininess = 12
    color = [0.9, 0.4, 0.1]

    [[lights]]
    position = [3, 3, 3]
    intensity = [1, 0.9, 0.8]

    [[lights]]
    position = [-3, 0, 1]
    intensity = 0.25
"""


def test_a_full_scene_file(mesh_dir, monkeypatch, tmp_path):
    path = write(mesh_dir, FULL)
    monkeypatch.chdir(tmp_path)  # the mesh path is relative to the file, not to the cwd
    read = read_scene_file(path)
    scene = read.scene
    assert read.shading == "gouraud" and read.path == path
    assert len(scene.mesh.vertices) == 642 and scene.mesh.colors is None
    cam = scene.camera
    assert (cam.width, cam.height, cam.fov_y, cam.near, cam.far) == (96, 64, 30.0, 0.5, 50.0)
    assert cam.eye.tolist() == [0, 1, 5] and cam.target.tolist() == [0, 0.5, 0]
    mat = scene.material
    assert (mat.ka, mat.kd, mat.ks, mat.shininess) == (0.25, 0.6, 0.3, 12.0)
    assert mat.color.tolist() == [0.9, 0.4, 0.1]
    assert [light.position.tolist() for light in scene.lights] == [[3, 3, 3], [-3, 0, 1]]
    assert [light.intensity.tolist() for light in scene.lights] == [[1, 0.9, 0.8], [0.25] * 3]
    assert scene.ambient.tolist() == [0.3] * 3 and scene.background.tolist() == [0.1, 0.2, 0.3]
    # glphong.load_scene reads the same file to the same scene.
    again = glphong.load_scene(path)
    assert values(again.camera) == values(cam) and values(again.material) == values(mat)
    assert scene_file_shading(path) == "gouraud" and scene_file_shading(None) is None


def test_a_minimal_scene_file_takes_the_framing_of_a_plain_mesh(mesh_dir):
    path = write(mesh_dir, 'mesh = "meshes/ball.ply"\n', "minimal.toml")
    read = read_scene_file(path)
    mesh = load_mesh(mesh_dir / "meshes" / "ball.ply")
    assert read.shading is None and scene_file_shading(path) is None
    assert values(read.scene.camera) == values(default_camera(mesh, 512, 512))
    assert read.scene.lights == glphong.default_lights()  # what a mesh file and Scene(lights=None) get
    assert values(read.scene.material) == values(glphong.Material())


def test_pinhole_camera_and_no_lights(mesh_dir):
    path = write(
        mesh_dir,
        """\
        mesh = "meshes/ball.ply"
        size = [200, 100]
        lights = []
        [camera]
        eye = [0, 0, 10]
        focal = 70
        sensor_width = 30
        sensor_height = 15
    """,
        "pinhole.toml",
    )
    scene = load_toml_scene(path)
    assert scene.lights == ()
    assert math.isclose(scene.camera.fov_y, math.degrees(2 * math.atan(15 / 140)))
    assert math.isclose(scene.camera.fov_x, math.degrees(2 * math.atan(30 / 140)))


def run_glphong(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def test_glphong_render_honours_the_files_shading_and_size(mesh_dir, tmp_path):
    path = write(mesh_dir, FULL, "cli.toml")
    outputs = {}
    for name, extra in (
        ("file", []),
        ("gouraud", ["--shading", "gouraud"]),
        ("phong", ["--shading", "phong"]),
    ):
        out = tmp_path / f"{name}.png"
        result = run_glphong("render", path, "-o", out, *extra)
        assert result.returncode == 0, result.stderr
        outputs[name] = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert outputs["file"].shape == (64, 96, 3)
    assert np.array_equal(outputs["file"], outputs["gouraud"])
    assert np.abs(outputs["file"] - outputs["phong"]).max() > 3  # --shading wins over the file


# -- errors ---------------------------------------------------------------------------------------

BAD = {
    "unknown_top": ('mesh = "meshes/ball.ply"\ncolour = [1, 0, 0]\n', "colour: unknown key"),
    "unknown_camera": ('mesh = "meshes/ball.ply"\n[camera]\nfovy = 30\n', "camera.fovy: unknown key"),
    "unknown_light": (
        'mesh = "meshes/ball.ply"\n[[lights]]\nposition = [1, 1, 1]\ncolor = 1\n',
        r"lights\[0\].color: unknown key",
    ),
    "fov_text": (
        'mesh = "meshes/ball.ply"\n[camera]\nfov = "wide"\n',
        "camera.fov: expected a number, got string 'wide'",
    ),
    "fov_range": ('mesh = "meshes/ball.ply"\n[camera]\nfov = 200\n', "camera.fov: expected a value < 180"),
    "eye_short": ('mesh = "meshes/ball.ply"\n[camera]\neye = [1, 2]\n', r"camera.eye: expected 3 numbers"),
    "eye_bool": (
        'mesh = "meshes/ball.ply"\n[camera]\neye = [true, 0, 1]\n',
        r"camera.eye: expected 3 numbers",
    ),
    "eye_number": ('mesh = "meshes/ball.ply"\n[camera]\neye = 5\n', r"camera.eye: expected 3 numbers"),
    "intensity_bool": (
        'mesh = "meshes/ball.ply"\n[[lights]]\nposition = [1, 1, 1]\nintensity = true\n',
        r"lights\[0\].intensity: expected 3 numbers",
    ),
    "pinhole_part": ('mesh = "meshes/ball.ply"\n[camera]\nfocal = 70\n', "camera.sensor_width: missing"),
    "fov_and_focal": (
        'mesh = "meshes/ball.ply"\n[camera]\nfov = 30\nfocal = 70\nsensor_width = 1\nsensor_height = 1\n',
        "camera.fov, camera.focal: expected either",
    ),
    "camera_not_table": ('mesh = "meshes/ball.ply"\ncamera = 3\n', r"camera: expected a table"),
    "ks_negative": ('mesh = "meshes/ball.ply"\n[material]\nks = -1\n', "material.ks: expected a value >= 0"),
    "shininess_bool": (
        'mesh = "meshes/ball.ply"\n[material]\nshininess = true\n',
        "material.shininess: expected a number",
    ),
    "color_range": (
        'mesh = "meshes/ball.ply"\n[material]\ncolor = [255, 0, 0]\n',
        r"material.color: expected values in \[0, 1\]",
    ),
    "background_range": (
        'mesh = "meshes/ball.ply"\nbackground = [0, 0, 2]\n',
        "background: expected values in",
    ),
    "size_float": ('mesh = "meshes/ball.ply"\nsize = [64.5, 64]\n', r"size: expected \[width, height\]"),
    "size_zero": (
        'mesh = "meshes/ball.ply"\nsize = [0, 64]\n',
        r"size\[0\] \(width\): expected an integer >= 1",
    ),
    "shading_unknown": (
        'mesh = "meshes/ball.ply"\nshading = "../toon"\n',
        "shading: expected one of 'phong', 'gouraud', 'flat'",
    ),
    "lights_table": (
        'mesh = "meshes/ball.ply"\n[lights]\nposition = [1, 1, 1]\n',
        r"lights: expected an array of tables",
    ),
    "light_no_position": (
        'mesh = "meshes/ball.ply"\n[[lights]]\nintensity = 1\n',
        r"lights\[0\].position: missing",
    ),
    "no_mesh": ('shading = "phong"\n', "mesh: missing"),
    "mesh_number": ("mesh = 3\n", "mesh: expected a file path"),
    "syntax": ('mesh = "meshes/ball.ply"\nsize = [1\n', "not valid TOML"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_scene_file_errors_name_the_file_and_the_key(mesh_dir, name):
    text, pattern = BAD[name]
    path = write(mesh_dir, text, f"bad_{name}.toml")
    with pytest.raises(SceneFileError) as info:
        load_toml_scene(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert re.search(pattern, message), message
    assert "\n" not in message


def test_missing_mesh_and_non_utf8_files(mesh_dir):
    path = write(mesh_dir, 'mesh = "meshes/nowhere.ply"\n', "nowhere.toml")
    with pytest.raises(SceneFileNotFoundError, match=r"nowhere.toml: mesh: .*nowhere.ply' does not exist"):
        load_toml_scene(path)
    binary = mesh_dir / "binary.toml"
    binary.write_bytes(b'mesh = "\xff\xfe"\n')
    with pytest.raises(SceneFileError, match="binary.toml: not a UTF-8 text file"):
        load_toml_scene(binary)
    corrupt = mesh_dir / "meshes" / "corrupt.ply"
    corrupt.write_bytes(b"ply\nformat nonsense\n")
    path = write(mesh_dir, 'mesh = "meshes/corrupt.ply"\n', "corrupt.toml")
    with pytest.raises(SceneFileError, match=r"corrupt.toml: mesh: .*corrupt.ply"):
        load_toml_scene(path)


@pytest.mark.parametrize(
    "text, pattern",
    [
        ('mesh = "meshes/ball.ply"\n[camera]\nfov = "wide"\n', "camera.fov: expected a number"),
        ('mesh = "meshes/ball.ply"\nsize = [1\n', "not valid TOML"),
        ('mesh = "meshes/missing.ply"\n', "missing.ply' does not exist"),
    ],
)
def test_bad_scene_files_on_the_command_line(mesh_dir, tmp_path, text, pattern):
    path = write(mesh_dir, text, "cli_bad.toml")
    out = tmp_path / "out.png"
    result = run_glphong("render", path, "-o", out)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1 and "Traceback" not in result.stderr
    assert lines[0].startswith(f"glphong render: error: {path}: ") and pattern in lines[0], lines[0]
    assert not out.exists()
