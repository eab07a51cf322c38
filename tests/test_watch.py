"""``glphong watch`` (issue 5): a real subprocess with a bounded life that re-renders on every
save of a shader (or of the input), prints file:line errors and keeps watching."""

from __future__ import annotations

import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from glphong.gpu.programs import builtin_shader_dir

from support.renderers import needs_scene_renderer

ROOT = Path(__file__).resolve().parent.parent
LIFE_SECONDS = 60  # the watch never outlives the test by more than this


class Watch:
    """`glphong watch` as a subprocess whose output lines are read on a thread."""

    def __init__(self, *args: str, cwd: Path):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "glphong", "watch", *args],
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen = []
        self.started = time.monotonic()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def wait_for(self, pattern: str, timeout: float = 20.0) -> str:
        deadline = min(time.monotonic() + timeout, self.started + LIFE_SECONDS)
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            self.seen.append(line)
            if re.search(pattern, line):
                return line
        raise AssertionError(
            f"no line matching {pattern!r}; exit status {self.proc.poll()}; "
            f"output so far:\n" + "\n".join(self.seen)
        )

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                return self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        return self.proc.wait(timeout=10)


def sphere_file(path: Path, radius: float) -> Path:
    import trimesh

    trimesh.creation.icosphere(subdivisions=3, radius=radius).export(path)
    return path


def read_png(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as img:
        return np.asarray(img.convert("RGB"), dtype=np.float32) / 255


@pytest.fixture
def gl_backend(gpu_renderer):
    return gpu_renderer.backend


@needs_scene_renderer  # a mesh file: lit by the camera-fixed directional rig
def test_watch_rerenders_on_save_reports_errors_and_keeps_running(tmp_path, gl_backend):
    shaders = tmp_path / "shaders"
    shaders.mkdir()
    shutil.copy(builtin_shader_dir() / "phong.vert", shaders)
    frag = (builtin_shader_dir() / "phong.frag").read_text()
    frag_path = shaders / "phong.frag"
    frag_path.write_text(frag)
    mesh = sphere_file(tmp_path / "ball.ply", 1.0)
    out = tmp_path / "out.png"
    watch = Watch(
        "ball.ply",
        "--shaders",
        "shaders",
        "-o",
        "out.png",
        "--size",
        "96x96",
        "--backend",
        gl_backend,
        "--interval",
        "0.05",
        "--eye",
        "0,0,6",
        "--target",
        "0,0,0",
        cwd=tmp_path,
    )
    try:
        first = watch.wait_for(r"^out\.png: 96x96 phong in \d+ ms", timeout=40)
        assert "start" in first
        plain = read_png(out)

        # An edit of the fragment program: a new picture and the time it took.
        frag_path.write_text(
            frag.replace("f_color = vec4(phong_lighting(", "f_color = vec4(0.5 * phong_lighting(")
        )
        line = watch.wait_for(r"^out\.png: 96x96 phong in \d+ ms")
        assert "shaders/phong.frag" in line
        half = read_png(out)
        hit = np.abs(plain - plain[0, 0]).sum(2) > 0.02
        assert 0.1 < hit.mean() < 0.9
        assert abs(half[hit].mean() - plain[hit].mean() / 2) < 2 / 255

        # A broken line: file:line: message, the old picture stays, the watch goes on.
        lines = frag.split("\n")
        at = next(i for i, line in enumerate(lines) if "void main()" in line) + 1
        frag_path.write_text("\n".join(lines[:at] + ["    vec3 broken = ;"] + lines[at:]))
        err = watch.wait_for(r"phong\.frag:\d+: ")
        assert re.match(rf"^shaders/phong\.frag:{at + 1}: ", err), err
        time.sleep(0.3)
        assert watch.proc.poll() is None
        assert np.array_equal(read_png(out), half)

        # Fixed: a new picture again.
        frag_path.write_text(
            frag.replace("f_color = vec4(phong_lighting(", "f_color = vec4(0.25 * phong_lighting(")
        )
        watch.wait_for(r"^out\.png: 96x96 phong in \d+ ms")
        quarter = read_png(out)
        assert abs(quarter[hit].mean() - plain[hit].mean() / 4) < 2 / 255

        # A save of the input re-renders too: a bigger ball covers more of the picture.
        sphere_file(mesh, 1.6)
        line = watch.wait_for(r"^out\.png: 96x96 phong in \d+ ms")
        assert "ball.ply" in line
        bigger = read_png(out)
        assert (np.abs(bigger - bigger[0, 0]).sum(2) > 0.02).mean() > hit.mean() * 1.5

        # A broken input is reported, and the watch still runs.
        mesh.write_text("not a mesh")
        watch.wait_for(r"^error: .*ball\.ply")
        assert watch.proc.poll() is None
    finally:
        status = watch.stop()
    assert status == 130  # stopped by Ctrl-C, as a user would


def test_watch_needs_an_existing_shader_folder(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "glphong", "watch", "--shaders", "nowhere", "-o", "x.png"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1
    assert "--shaders: expected an existing folder" in out.stderr
    assert not (tmp_path / "x.png").exists()


def no_gl(monkeypatch, folder: Path):
    """Make every OpenGL backend fail to start in the renderer process (a Python started with
    `folder` on its path), with a reason the errors must pass on."""
    (folder / "sitecustomize.py").write_text(
        "import glphong.renderer\nfrom glphong.errors import BackendUnavailable\n\n"
        "def _refuse(self, name):\n    raise BackendUnavailable(name + ': refused by the test')\n\n"
        "glphong.renderer.Renderer._open_gpu = _refuse\n"
    )
    monkeypatch.setenv("PYTHONPATH", f"{folder}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")


def test_watch_without_opengl_says_why_and_never_makes_a_cpu_renderer(tmp_path, monkeypatch):
    import warnings

    import glphong
    from glphong.tweak.watch import Watcher

    no_gl(monkeypatch, tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "using the CPU renderer" warning on the way
        with pytest.raises(glphong.BackendUnavailable, match=r"^watch: .*egl: refused by the test"):
            Watcher(lambda: None, None, tmp_path, tmp_path / "out.png")
        with pytest.raises(glphong.BackendUnavailable, match="CPU renderer does not run GLSL"):
            Watcher(lambda: None, None, tmp_path, tmp_path / "out.png", backend="cpu")


def test_a_runaway_shader_is_stopped_at_the_time_limit_and_the_watch_goes_on(tmp_path, gl_backend):
    shaders = tmp_path / "shaders"
    shaders.mkdir()
    shutil.copy(builtin_shader_dir() / "phong.vert", shaders)
    frag = (builtin_shader_dir() / "phong.frag").read_text()
    frag_path = shaders / "phong.frag"
    frag_path.write_text(frag)
    watch = Watch(
        "--shaders",
        "shaders",
        "-o",
        "out.png",
        "--size",
        "512x512",
        "--backend",
        gl_backend,
        "--interval",
        "0.05",
        "--frame-timeout",
        "1.5",
        cwd=tmp_path,
    )
    try:
        watch.wait_for(r"^out\.png: 512x512 phong in \d+ ms", timeout=40)
        before = read_png(tmp_path / "out.png")
        slow = frag.replace(
            "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);",
            "float s = 0.0; for (int i = 0; i < 1000; i++) for (int j = 0; j < 1000; j++) "
            "for (int k = 0; k < 1000; k++) s += sin(float(i * j + k) * gl_FragCoord.x); "
            "f_color = vec4(s);",
        )
        # llvmpipe caps the iterations of each loop, so the work is bounded per pixel: at
        # 512x512 it is still several times the 1.5 s limit.
        start = time.monotonic()
        frag_path.write_text(slow)
        err = watch.wait_for(r"^error: ")
        assert "1.5 s time limit" in err and "--frame-timeout" in err, err
        assert time.monotonic() - start < 10
        assert watch.proc.poll() is None and np.array_equal(read_png(tmp_path / "out.png"), before)
        frag_path.write_text(
            frag.replace("f_color = vec4(phong_lighting(", "f_color = vec4(0.5 * phong_lighting(")
        )
        watch.wait_for(r"^out\.png: 512x512 phong in \d+ ms", timeout=30)
    finally:
        status = watch.stop()
    assert status == 130


def test_an_include_outside_the_shader_folder_is_refused_and_reveals_nothing(tmp_path, gl_backend):
    shaders = tmp_path / "shaders"
    shaders.mkdir()
    (tmp_path / "secret.glsl").write_text("const float SECRET = 42.0;\n")
    shutil.copy(builtin_shader_dir() / "phong.vert", shaders)
    frag = (builtin_shader_dir() / "phong.frag").read_text()
    (shaders / "phong.frag").write_text(
        frag.replace('#include "lighting.glsl"', '#include "lighting.glsl"\n#include "../secret.glsl"')
    )
    watch = Watch(
        "--shaders", "shaders", "-o", "out.png", "--size", "32x32", "--backend", gl_backend, cwd=tmp_path
    )
    try:
        err = watch.wait_for(r"phong\.frag:\d+: ", timeout=40)
    finally:
        watch.stop()
    assert err.endswith(
        '#include "../secret.glsl" not found: an include names a file inside the shader folders'
    ), err
    assert "SECRET" not in "\n".join(watch.seen) and not (tmp_path / "out.png").exists()
