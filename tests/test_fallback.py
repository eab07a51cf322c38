"""backend="auto" falls back to the CPU oracle, with one warning, when no GL backend starts;
a named GL backend that cannot start raises BackendUnavailable naming the Debian package."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

PROBE = r"""
import json, warnings
import numpy as np
import glphong
from glphong.cpu import render_cpu

mesh = glphong.Mesh([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], [[0, 1, 2]])
cam = glphong.Camera((0, 0, 4), (0, 0, 0), width=40, height=30)
scene = glphong.Scene(mesh, cam, (glphong.PointLight((1, 1, 3)),))
out = {}
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    first = glphong.render(scene, "phong", backend="auto")
    second = glphong.render(scene, "gouraud", backend="auto")
    renderer = glphong.Renderer("auto")
    out["renderer_backend"] = renderer.backend
    renderer.close()
out["warnings"] = [f"{w.category.__name__}: {w.message}" for w in caught]
out["same_as_cpu"] = bool(np.array_equal(first, render_cpu(scene, "phong")))
out["covered"] = float(np.any(first > 0, axis=2).mean())
out["shape"] = list(second.shape)
for name in ("egl", "osmesa"):
    try:
        glphong.Renderer(name)
        out[name] = None
    except glphong.BackendUnavailable as exc:
        out[name] = str(exc)
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def probe():
    env = dict(
        os.environ,
        GLPHONG_EGL_LIBRARY="/nonexistent/libEGL.so",
        GLPHONG_OSMESA_LIBRARY="/nonexistent/libOSMesa.so",
    )
    done = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_auto_warns_once_and_renders_on_the_cpu(probe):
    assert len(probe["warnings"]) == 1, probe["warnings"]
    warning = probe["warnings"][0]
    assert warning.startswith("RuntimeWarning") and "CPU renderer" in warning
    assert "/nonexistent/libEGL.so" in warning and "/nonexistent/libOSMesa.so" in warning
    assert probe["renderer_backend"] == "cpu"
    assert probe["same_as_cpu"] and 0.1 < probe["covered"] < 0.9
    assert probe["shape"] == [30, 40, 3]


@pytest.mark.parametrize("name, package", [("egl", "libegl1"), ("osmesa", "libosmesa6")])
def test_named_backend_raises_with_the_package(probe, name, package):
    message = probe[name]
    assert message is not None, f"{name} started although its library does not exist"
    assert "apt-get install" in message and package in message
    assert "/nonexistent/" in message
