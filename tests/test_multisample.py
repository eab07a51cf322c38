"""Multisampling means the same on every backend (issue 13, item 15): sample counts checked
against what the GL context makes, and the CPU oracle's 4x frame against the GPU's."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from conftest import backend_available

import glphong
from glphong.cpu.multisample import SAMPLE_POSITIONS
from glphong.knot import default_scene


def _msaa_renderer(samples):
    if not backend_available("egl"):
        pytest.skip("EGL unavailable")
    return glphong.Renderer("egl", samples=samples)


def test_the_cpu_uses_the_gpus_sample_points():
    """gl_SamplePosition of each sample of a 4x framebuffer, read back: the table the oracle uses."""
    if not backend_available("egl"):
        pytest.skip("EGL unavailable")
    import moderngl

    ctx = moderngl.create_standalone_context(backend="egl")
    try:
        msaa = ctx.texture((1, 1), 4, samples=4, dtype="f4")
        quad = ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], "f4"))
        vert = "#version 330\nin vec2 p; void main() { gl_Position = vec4(p, 0, 1); }"
        write = ctx.program(
            vertex_shader=vert,
            fragment_shader="#version 400\nout vec4 c; void main() "
            "{ c = vec4(gl_SamplePosition, float(gl_SampleID), 1); }",
        )
        fbo = ctx.framebuffer([msaa])
        fbo.use()
        ctx.vertex_array(write, [(quad, "2f", "p")]).render()
        out = ctx.texture((4, 1), 4, dtype="f4")
        read = ctx.program(
            vertex_shader=vert,
            fragment_shader="#version 330\nuniform sampler2DMS t; "
            "out vec4 c; void main() { c = texelFetch(t, ivec2(0), int(gl_FragCoord.x)); }",
        )
        msaa.use(0)
        read["t"] = 0
        fbo2 = ctx.framebuffer([out])
        fbo2.use()
        ctx.vertex_array(read, [(quad, "2f", "p")]).render()
        measured = np.frombuffer(fbo2.read(components=4, dtype="f4"), "f4").reshape(4, 4)
    finally:
        ctx.release()
    if "llvmpipe" not in glphong.Renderer("egl").info["renderer"]:
        pytest.skip("the sample table is llvmpipe's")
    np.testing.assert_array_equal(measured[:, :2], SAMPLE_POSITIONS[4])


def _course(course_path, size=192):
    scene = glphong.load_scene(course_path)
    return replace(scene, camera=replace(scene.camera, width=size, height=size, fov_x=None))


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_cpu_4x_matches_gpu_4x(shading, course_path):
    with _msaa_renderer(4) as gpu:
        for scene in (
            replace(default_scene(), camera=replace(default_scene().camera, width=160, height=120)),
            _course(course_path),
        ):
            image = gpu.render(scene, shading)
            with glphong.Renderer("cpu", samples=4) as cpu:
                oracle = cpu.render(scene, shading)
            diff = glphong.compare(image, oracle)
            assert diff.frac_over(2 / 255) <= 0.005, diff.summary()  # docs/conventions.md section 6
            # And the comparison can tell: one sample a pixel is far from the GPU's four.
            single = glphong.render(scene, shading, backend="cpu")
            assert glphong.compare(image, single).frac_over(2 / 255) > 0.01


def test_sample_counts_are_checked():
    with pytest.raises(
        glphong.InvalidValueError,
        match=r"samples: the CPU renderer reproduces 1 or 4 "
        r"samples a pixel \(the GPU's sample pattern\), got 2",
    ):
        glphong.Renderer("cpu", samples=2)
    if backend_available("egl"):
        with pytest.raises(
            glphong.InvalidValueError,
            match=r"samples: expected one of 1, .*4 \(what "
            r"this GL context allows\), got 3",
        ):
            glphong.Renderer("egl", samples=3)


@pytest.mark.parametrize(
    "backend, message", [("auto", "expected one of 1"), ("cpu", "the CPU renderer reproduces 1 or 4")]
)
def test_cli_samples_errors_are_one_line(tmp_path, backend, message):
    out = tmp_path / "x.png"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "glphong",
            "render",
            "-o",
            str(out),
            "--size",
            "32x32",
            "--samples",
            "3",
            "--backend",
            backend,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1 and message in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not out.exists()


def test_compare_command_checks_4x_against_4x(tmp_path):
    if not backend_available("egl"):
        pytest.skip("EGL unavailable")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "glphong",
            "compare",
            "-o",
            str(tmp_path / "r.png"),
            "--size",
            "320x240",
            "--samples",
            "4",
            "--check",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "320x240 phong, 4 samples a pixel" in r.stdout and "within" in r.stdout
