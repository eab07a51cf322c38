"""glphong.compare: known differences give known figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

import glphong
from glphong.compare import Diff, side_by_side


def _image(h=20, w=30, seed=0):
    return np.random.default_rng(seed).uniform(0.1, 0.9, size=(h, w, 3))


def test_identical_images():
    a = _image()
    d = glphong.compare(a, a.copy())
    assert d.psnr == math.inf
    assert d.max_abs == 0 and d.mean_abs == 0 and d.frac_over(0) == 0
    assert not d.heatmap().any()


def test_single_changed_pixel():
    a = _image()
    b = a.copy()
    b[3, 7, 1] += 0.05
    d = glphong.compare(a, b)
    assert d.max_abs == pytest.approx(0.05)
    assert d.mean_abs == pytest.approx(0.05 / (20 * 30 * 3))
    assert d.psnr == pytest.approx(10 * math.log10(20 * 30 * 3 / 0.05**2))
    assert d.frac_over(2 / 255) == pytest.approx(1 / 600)
    assert d.frac_over(0.06) == 0
    heat = d.heatmap()
    assert heat.shape == (20, 30, 3) and heat.dtype == np.float32
    assert np.array_equal(np.argwhere(heat.any(axis=2)), [[3, 7]])
    assert np.allclose(heat[3, 7], 1)  # the largest difference is white


def test_constant_offset():
    a = _image()
    d = glphong.compare(a, a + 0.1)
    assert d.max_abs == pytest.approx(0.1) and d.mean_abs == pytest.approx(0.1)
    assert d.psnr == pytest.approx(20.0)
    assert d.frac_over(0.05) == 1.0 and d.frac_over(0.2) == 0.0


def test_tolerance_is_inclusive_for_8_bit_steps():
    """A GPU value k/255 against an oracle 2/255 away is within 2/255 (rounding aside)."""
    a = np.full((4, 4, 3), 100 / 255)
    b = a + 2 / 255
    assert glphong.compare(a, b).frac_over(2 / 255) == 0
    assert glphong.compare(a, b + 1e-4).frac_over(2 / 255) == 1


def test_mask_limits_every_figure():
    a = np.zeros((10, 10, 3))
    b = a.copy()
    b[:5] = 0.5
    mask = np.zeros((10, 10), bool)
    mask[5:] = True
    d = glphong.compare(a, b, mask=mask)
    assert d.max_abs == 0 and d.psnr == math.inf and d.frac_over() == 0
    d = glphong.compare(a, b, mask=~mask)
    assert d.max_abs == 0.5 and d.frac_over() == 1.0
    assert d.psnr == pytest.approx(10 * math.log10(1 / 0.25))
    assert np.allclose(d.heatmap()[mask], 0.15)  # outside the mask: grey


def test_uint8_is_read_as_0_to_255():
    a = np.full((3, 3, 3), 128, np.uint8)
    d = glphong.compare(a, np.full((3, 3, 3), 128 / 255))
    assert d.max_abs == pytest.approx(0, abs=1e-12)
    assert glphong.compare(a, np.full((3, 3, 3), 130, np.uint8)).max_abs == pytest.approx(2 / 255)


def test_bad_inputs_are_named():
    with pytest.raises(glphong.InvalidValueError, match="b: expected the shape of a"):
        glphong.compare(np.zeros((4, 4, 3)), np.zeros((4, 5, 3)))
    with pytest.raises(glphong.InvalidValueError, match="mask: expected shape"):
        glphong.compare(np.zeros((4, 4, 3)), np.zeros((4, 4, 3)), mask=np.ones((3, 3), bool))
    with pytest.raises(glphong.InvalidValueError, match="a: expected shape"):
        glphong.compare(np.zeros((4, 4)), np.zeros((4, 4)))


def test_diff_built_directly_uses_the_pixel_error():
    d = Diff(np.array([[0.0, 0.2], [0.0, 0.0]]))
    assert d.max_abs == pytest.approx(0.2) and d.mean_abs == pytest.approx(0.05)
    assert d.frac_over(0.1) == 0.25


def test_side_by_side_picture():
    a, b = _image(8, 5, 1), _image(8, 5, 2)
    pic = side_by_side(a, b)
    assert pic.shape == (8, 15, 3) and pic.dtype == np.float32
    np.testing.assert_allclose(pic[:, :5], a, atol=1e-6)
    np.testing.assert_allclose(pic[:, 5:10], b, atol=1e-6)
    np.testing.assert_allclose(pic[:, 10:], glphong.compare(a, b).heatmap())


# -- the command line ---------------------------------------------------------------------------


def _run(*args):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)], capture_output=True, text=True, timeout=120
    )


def test_compare_command(gpu_renderer, tmp_path):
    from PIL import Image

    out = tmp_path / "report.png"
    # --check holds every channel to docs/conventions.md section 11 too: a frame big enough that the knot's
    # silhouette, where GPU and oracle normals differ most, is under 0.5% of what is drawn.
    r = _run("compare", "-o", out, "--size", "320x240", "--shading", "gouraud", "--check")
    assert r.returncode == 0, r.stderr
    assert "320x240 gouraud" in r.stdout and "psnr" in r.stdout and "within" in r.stdout
    from glphong.compare_cli import LABEL_H, PAD

    pic = np.asarray(Image.open(out))
    assert pic.shape[1] == 3 * 320 + 4 * PAD and pic.shape[0] > 240 + LABEL_H
    panel = pic[LABEL_H : LABEL_H + 240]
    gpu = panel[:, PAD : PAD + 320].astype(int)
    cpu = panel[:, 2 * PAD + 320 : 2 * PAD + 640].astype(int)
    assert np.mean(np.abs(gpu - cpu).max(axis=2) > 2) <= 0.005 and gpu.std() > 10
    # Nothing is within a zero tolerance of an 8-bit image: --check then fails.
    r = _run(
        "compare",
        "-o",
        tmp_path / "strict.png",
        "--size",
        "60x40",
        "--tol",
        "0",
        "--max-frac",
        "0",
        "--check",
    )
    assert r.returncode == 1 and "OVER" in r.stdout
