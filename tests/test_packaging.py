"""The wheel carries the shaders: build it, install it into a fresh venv, render from a folder
outside the checkout (issue 2; a well-known renderer once shipped a wheel without them)."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if r.returncode != 0:
        pytest.fail(f"building the wheel failed:\n{r.stdout}\n{r.stderr}")
    wheels = list(out.glob("glphong-*.whl"))
    assert len(wheels) == 1
    return wheels[0]


def test_wheel_contains_every_shader(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for shader in sorted((ROOT / "shaders").iterdir()):
        assert f"glphong/shaders/{shader.name}" in names, f"{shader.name} missing from the wheel"
    assert "glphong/__init__.py" in names


def test_wheel_marks_the_package_typed(wheel):
    """PEP 561: the py.typed marker tells type checkers to read glphong's own annotations."""
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "glphong/py.typed" in names, "glphong/py.typed missing from the wheel"


@pytest.mark.slow
def test_installed_wheel_renders_outside_the_checkout(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(
        subprocess.check_output(
            [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True
        ).strip()
    )
    # Install the wheel itself (no network): unpack it into the new venv's site-packages.
    zipfile.ZipFile(wheel).extractall(site)
    # Its dependencies come from this environment, added after the new venv's own packages.
    # (.pth files of that folder are not processed, so no editable glphong leaks in.)
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    script = (
        "import glphong, pathlib; from glphong.knot import default_scene; "
        "from glphong.gpu.programs import builtin_shader_dir; "
        "print(glphong.__file__); print(builtin_shader_dir()); "
        "img = glphong.render(default_scene(96, 64)); glphong.save_png(img, 'out.png'); "
        "print(img.shape, float(img.std()))"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    r = subprocess.run(
        [str(py), "-c", script], cwd=work, capture_output=True, text=True, timeout=120, env=env
    )
    assert r.returncode == 0, r.stderr
    module_file, shader_dir, shape_line = r.stdout.strip().splitlines()[-3:]
    assert module_file.startswith(str(site)), module_file
    assert shader_dir.startswith(str(site)), shader_dir
    assert shape_line.startswith("(64, 96, 3)") and float(shape_line.split()[-1]) > 0.01
    assert (work / "out.png").is_file()
