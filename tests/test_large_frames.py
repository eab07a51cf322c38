"""Large frames: tiles (`Camera.window`), 8-bit read-back, conversions in bands, and a clear
error when memory runs out. The peak memory figures themselves come from bench/large_frame.py."""

from __future__ import annotations

import dataclasses
import re
import resource
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest
from conftest import ROOT, backend_available

import glphong
from glphong.images import gamma_encode, to_uint8
from glphong.knot import default_scene
from glphong.renderer import nothing_drawn, tile_layout
from glphong.scene import Camera

from support.agreement import SHADINGS


def sized(scene, width, height, **camera):
    return dataclasses.replace(
        scene, camera=dataclasses.replace(scene.camera, width=width, height=height, **camera)
    )


def ortho(scene):
    _, radius = scene.bounding_sphere()
    return dataclasses.replace(
        scene, camera=dataclasses.replace(scene.camera, projection="orthographic", height_world=2.2 * radius)
    )


def pinhole(scene):
    cam = scene.camera
    return dataclasses.replace(
        scene, camera=Camera.pinhole(cam.eye, cam.target, cam.up, 50.0, 40.0, 30.0, cam.width, cam.height)
    )


# -- the tiles -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "width, height, side, pixels",
    [
        (300, 200, 128, 1 << 30),
        (301, 203, 128, 1 << 30),
        (20000, 12000, 16384, 1 << 23),
        (16384, 16384, 16384, 1 << 23),
        (7, 5, 3, 4),
        (100, 1, 16, 1),
        (1, 1, 16384, 1 << 23),
    ],
)
def test_tiles_are_equal_and_cover_the_picture(width, height, side, pixels):
    tiles = tile_layout(width, height, side, pixels)
    sizes = {(tw, th) for _, _, tw, th in tiles}
    assert len(sizes) == 1  # one framebuffer size serves every tile
    ((tw, th),) = sizes
    assert tw <= side and th <= side and (tw * th <= pixels or th == 1)
    covered = np.zeros((height, width), int) if width * height < 10**6 else None
    for x0, y0, _, _ in tiles:
        assert 0 <= x0 <= width - tw and 0 <= y0 <= height - th
        if covered is not None:
            covered[y0 : y0 + th, x0 : x0 + tw] += 1
    if covered is not None:
        assert covered.min() >= 1
    columns, rows = len({t[0] for t in tiles}), len({t[1] for t in tiles})
    assert columns * tw - width < columns and rows * th - height < rows  # overlaps under a pixel a tile


@pytest.mark.parametrize(
    "make", [lambda s: s, ortho, pinhole], ids=["perspective", "orthographic", "pinhole"]
)
def test_a_window_projects_its_tile_of_the_full_picture(make):
    scene = make(sized(default_scene(), 300, 200))
    full = scene.camera
    near, far = scene.clip_range()
    rng = np.random.default_rng(3)
    points = np.c_[rng.uniform(-1, 1, (50, 3)) + np.asarray(full.target), np.ones(50)]
    view = full.view_matrix()

    def pixels(cam):
        clip = (cam.projection_matrix(near, far) @ view @ points.T).T
        ndc = clip[:, :3] / clip[:, 3:]
        return np.c_[(ndc[:, 0] + 1) / 2 * cam.width, (1 - ndc[:, 1]) / 2 * cam.height, ndc[:, 2]]

    whole = pixels(full)
    for x0, y0, tw, th in [(128, 64, 100, 70), (0, 0, 300, 200), (299, 199, 1, 1)]:
        tile = dataclasses.replace(full, width=tw, height=th, window=(x0, y0, 300, 200))
        np.testing.assert_allclose(pixels(tile), whole - [x0, y0, 0], atol=1e-9)


@pytest.mark.parametrize(
    "window, message",
    [
        ((0, 0, 300), "window: expected (x0, y0, full_width, full_height)"),
        (5, "window: expected (x0, y0, full_width, full_height)"),
        ((-1, 0, 300, 200), "window x0: expected an integer >= 0"),
        ((0, 0.5, 300, 200), "window y0: expected an integer"),
        ((0, 0, 0, 200), "window full_width: expected an integer >= 1"),
        ((250, 0, 300, 200), "window: expected the 100x50 picture to lie inside the 300x200 one"),
        ((0, 151, 300, 200), "at column 0, row 151"),
    ],
)
def test_a_window_is_checked(window, message):
    with pytest.raises(glphong.GlphongError, match=re.escape(message)):
        Camera((0, 0, 5), (0, 0, 0), width=100, height=50, window=window)


def _renderer(backend):
    if backend != "cpu" and not backend_available("egl") and not backend_available("osmesa"):
        pytest.skip("no OpenGL backend")
    r = glphong.Renderer("auto" if backend == "gpu" else "cpu", cpu_fallback=False)
    return r


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
@pytest.mark.parametrize("size", [(300, 200), (301, 203)])
def test_a_tiled_frame_is_the_untiled_one(backend, size):
    scene = sized(default_scene(), *size)
    with _renderer(backend) as r:
        whole = {s: r.render(scene, s) for s in SHADINGS}
        r._max_tile = 128  # 300x200: 3 x 2 tiles; 301x203: tiles that overlap by a pixel or two
        assert r._tiles(*size) is not None
        for shading in SHADINGS:
            tiled = r.render(scene, shading)
            assert tiled.shape == whole[shading].shape and tiled.dtype == np.float32
            if backend == "cpu":  # float64 all the way: the same numbers
                np.testing.assert_array_equal(tiled, whole[shading])
                continue
            # float32 on the GPU: the tile's matrix rounds differently, so a value on a rounding
            # boundary may land one level over, or a pixel centre on a shared edge may go to the
            # other triangle. Nothing more.
            diff = np.abs(to_uint8(tiled).astype(int) - to_uint8(whole[shading])).max(axis=2)
            assert np.mean(diff > 0) <= 1e-3, (shading, np.count_nonzero(diff))
            assert np.mean(diff > 1) <= 2e-4, (shading, np.count_nonzero(diff > 1))
            assert not nothing_drawn(tiled, scene.background)


@pytest.mark.parametrize("make", [ortho, pinhole], ids=["orthographic", "pinhole"])
def test_tiles_of_other_cameras_and_of_a_window_join_exactly_on_the_cpu(make):
    scene = make(sized(default_scene(), 300, 200))
    with glphong.Renderer("cpu") as r:
        whole = r.render(scene, "phong")
        r._max_tile = 128
        np.testing.assert_array_equal(r.render(scene, "phong"), whole)
        # A camera that is itself a window of a larger picture: its tiles are windows of that one.
        part = dataclasses.replace(scene.camera, width=150, height=130, window=(140, 40, 300, 200))
        np.testing.assert_array_equal(
            r.render(dataclasses.replace(scene, camera=part), "phong"), whole[40:170, 140:290]
        )


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_a_tiled_uint8_frame_is_the_float_one_quantised(backend):
    scene = sized(default_scene(), 300, 200)
    with _renderer(backend) as r:
        r._max_tile = 128
        for shading in SHADINGS:
            image = r.render(scene, shading, dtype=np.uint8)
            assert image.dtype == np.uint8 and image.flags.c_contiguous
            np.testing.assert_array_equal(image, to_uint8(r.render(scene, shading)))


def test_multisampled_tiles_match(gpu_renderer):
    scene = sized(default_scene(), 300, 200)
    with glphong.Renderer(gpu_renderer.backend, samples=4) as r:
        whole = r.render(scene, dtype=np.uint8).astype(int)
        r._max_tile = 128
        diff = np.abs(r.render(scene, dtype=np.uint8) - whole).max(axis=2)
    assert np.mean(diff > 1) <= 1e-3


def test_the_cpu_limit_holds_for_tiles_too():
    scene = sized(default_scene(), 8193, 8192)
    with glphong.Renderer("cpu") as r:
        r._max_tile = 1024
        with pytest.raises(glphong.InvalidValueError, match="the CPU renderer draws at most 67,108,864"):
            r.render(scene)


# -- 8 bits, in bands -----------------------------------------------------------------------------


def _peak(fn, *args):
    tracemalloc.start()
    try:
        result = fn(*args)
        return result, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_to_uint8_makes_no_float64_copy_of_the_frame():
    image = np.random.default_rng(0).random((2048, 2048, 3), dtype=np.float32)
    out, peak = _peak(to_uint8, image)
    assert out.dtype == np.uint8 and out.flags.c_contiguous
    # The answer (12.6 MB) and one band of rows in float64 (25 MB); a float64 copy of the whole
    # frame alone would take 100 MB.
    assert peak < 45e6, peak
    small = image[:64, :64]
    np.testing.assert_array_equal(to_uint8(small), np.rint(small.astype(np.float64) * 255).astype(np.uint8))


def test_gamma_encodes_in_bands_with_the_same_levels():
    ramp = np.linspace(0, 0.25, 3 * 64 * 3000).reshape(3000, 64, 3)
    expected = np.rint(ramp ** (1 / 2.2) * 255).astype(np.uint8)
    np.testing.assert_array_equal(gamma_encode(ramp, 2.2), expected)
    as_bytes = to_uint8(ramp)
    np.testing.assert_array_equal(
        gamma_encode(as_bytes, 2.2), np.rint((as_bytes / 255.0) ** (1 / 2.2) * 255).astype(np.uint8)
    )


def test_image_checks_still_name_the_problem():
    bad = np.zeros((4, 4, 3), np.float32)
    bad[1, 1, 1] = np.nan
    with pytest.raises(glphong.InvalidValueError, match="image: expected finite numbers, got 1 NaN"):
        to_uint8(bad)
    with pytest.raises(glphong.InvalidValueError, match=r"image: expected values in \[0, 1\], got 0 to 2"):
        to_uint8(np.array([[[0.0, 0.5, 2.0]]]))
    with pytest.raises(glphong.InvalidValueError, match="expected shape"):
        to_uint8(np.zeros((4, 4), np.float32))


def test_nothing_drawn_compares_in_bands():
    image = np.zeros((2048, 2048, 3), np.uint8)
    drawn, peak = _peak(nothing_drawn, image, (0, 0, 0))
    assert drawn and peak < 4e6, peak  # a boolean image of the frame would be 12.6 MB
    image[-1, -1, 2] = 1
    assert not nothing_drawn(image, (0, 0, 0))
    assert nothing_drawn(np.full((3, 5, 3), 0.5, np.float32), (0.5, 0.5, 0.5))


def test_the_cli_reads_back_8_bits(tmp_path, monkeypatch):
    from glphong import cli
    from glphong.renderer import Renderer

    asked = []
    real = Renderer.render

    def spy(self, scene, shading="phong", **kw):
        asked.append(kw.get("dtype"))
        return real(self, scene, shading, **kw)

    monkeypatch.setattr(Renderer, "render", spy)
    assert cli.main(["render", "-o", str(tmp_path / "a.png"), "--size", "40x30", "--course-framing"]) == 0
    assert asked == [np.uint8]


def test_mirror_in_place():
    from glphong.cli import mirror_in_place

    image = np.arange(7 * 5 * 3, dtype=np.uint8).reshape(7, 5, 3)
    expected = image[:, ::-1].copy()
    mirror_in_place(image, rows=3)
    np.testing.assert_array_equal(image, expected)


# -- out of memory --------------------------------------------------------------------------------


def test_encoding_out_of_memory_names_the_size(monkeypatch, tmp_path):
    from PIL import Image

    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(Image, "fromarray", no_memory)
    with pytest.raises(glphong.OutOfMemoryError, match="encode the image as PNG at 40x30"):
        glphong.save_png(np.zeros((30, 40, 3), np.uint8), tmp_path / "a.png")
    assert not list(tmp_path.iterdir())


def test_conversion_out_of_memory_names_the_size(monkeypatch):
    import glphong.images

    class NoMemory:
        def __getattr__(self, name):
            return getattr(np, name)

        def empty(self, *args, **kwargs):
            raise MemoryError

    monkeypatch.setattr(glphong.images, "np", NoMemory())
    with pytest.raises(MemoryError, match="convert the image to 8 bits at 40x30"):
        to_uint8(np.zeros((30, 40, 3), np.float32))


def _limited_run(args, limit_bytes):
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        preexec_fn=limit,
        timeout=300,
    )


def _baseline_vm(backend, folder) -> int:
    """The address space a small render of `backend` takes (VmPeak), in bytes."""
    code = (
        "import sys; from glphong.cli import main; main(sys.argv[1:]); "
        "print(open('/proc/self/status').read().split('VmPeak:')[1].split()[0])"
    )
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            code,
            "render",
            "-o",
            folder / "small.png",
            "--size",
            "32x32",
            "--backend",
            backend,
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    return int(r.stdout.split()[-1]) * 1024


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc and RLIMIT_AS")
@pytest.mark.parametrize(
    "backend, size, pixels", [("cpu", "8192x8192", "0.20 GB"), ("auto", "30000x30000", "2.70 GB")]
)
def test_running_out_of_memory_is_one_line(tmp_path, backend, size, pixels):
    if backend == "auto" and not (backend_available("egl") or backend_available("osmesa")):
        pytest.skip("no OpenGL backend")
    baseline = _baseline_vm(backend, tmp_path)
    (tmp_path / "small.png").unlink()
    out = tmp_path / "big.png"
    # Room for the program and a little more: not for the frame (the CPU oracle's buffers take
    # ~40 bytes a pixel, the 30000x30000 picture 2.7 GB).
    r = _limited_run(["render", "-o", out, "--size", size, "--backend", backend], baseline + (1 << 30))
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert r.stderr.strip() == (
        f"glphong render: error: not enough memory to render at {size} ({pixels} for "
        f"the uint8 RGB pixels alone); ask for a smaller size or free memory"
    )
    assert not out.exists() and not list(tmp_path.iterdir())
