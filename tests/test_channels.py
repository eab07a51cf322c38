"""Files of the channels beyond colour (docs/conventions.md section 11): RGBA PNGs, depth, normal
and object-id maps written and read back, and the pictures of depth and id maps."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong import channels


def _depth_map(h=24, w=32, near=2.0, far=9.0):
    """A depth ramp with an undrawn border."""
    d = np.linspace(near, far, h * w, dtype=np.float32).reshape(h, w)
    d[:3] = np.inf
    d[:, -2:] = np.inf
    return d


def _sphere_normals(n=33):
    y, x = np.mgrid[1 : -1 : n * 1j, -1 : 1 : n * 1j]
    r2 = x * x + y * y
    inside = r2 < 1
    normal = np.zeros((n, n, 3), np.float32)
    normal[inside] = np.stack([x, y, np.sqrt(np.clip(1 - r2, 0, 1))], -1)[inside]
    return normal, inside


# -- RGBA PNG -----------------------------------------------------------------------------------


def test_rgba_png_has_alpha_0_exactly_where_nothing_is_drawn(tmp_path):
    color = np.random.default_rng(1).random((20, 30, 3)).astype(np.float32)
    alpha = np.zeros((20, 30), np.float32)
    alpha[5:15, 8:22] = 1.0
    path = glphong.save_png(color, tmp_path / "a.png", alpha=alpha)
    with Image.open(path) as im:
        assert im.mode == "RGBA"
        px = np.asarray(im)
    assert np.array_equal(px[..., 3] == 0, alpha == 0)
    assert np.all(px[..., 3][alpha == 1] == 255)
    assert np.array_equal(px[..., :3], np.rint(color * 255).astype(np.uint8))


def test_rgba_from_an_hw4_image_float_and_uint8(tmp_path):
    rgba = np.zeros((4, 5, 4))
    rgba[..., 0] = 0.5
    rgba[1:3, 1:4, 3] = 0.5
    with Image.open(glphong.save_png(rgba, tmp_path / "f.png")) as im:
        px = np.asarray(im)
    assert im.mode == "RGBA" and px[0, 0, 3] == 0 and px[1, 1, 3] == 128 and px[0, 0, 0] == 128
    u8 = np.dstack([np.full((4, 5, 3), 7, np.uint8), np.arange(20, dtype=np.uint8).reshape(4, 5)])
    with Image.open(glphong.save_png(u8, tmp_path / "u.png")) as im:
        assert np.array_equal(np.asarray(im), u8)


def test_premultiplied_colour_is_divided_back_to_straight_alpha():
    color = np.full((1, 3, 3), 0.8)
    alpha = np.array([[1.0, 0.5, 0.0]])
    premult = color * alpha[..., None]
    px = channels.rgba_pixels(premult, alpha, premultiplied=True)
    assert px[0, 0, 0] == 204 and px[0, 1, 0] == 204 and px[0, 2, 0] == 0
    assert list(px[0, :, 3]) == [255, 128, 0]
    assert channels.rgba_pixels(premult, alpha)[0, 1, 0] == 102


def test_gamma_leaves_alpha_linear():
    px = channels.rgba_pixels(np.full((1, 1, 3), 0.25), np.full((1, 1), 0.25), gamma=2.0)
    assert px[0, 0, 0] == 128 and px[0, 0, 3] == 64


@pytest.mark.parametrize(
    "image, alpha, match",
    [
        (np.zeros((4, 4, 3)), np.zeros((4, 5)), r"alpha: expected shape \(4, 4\)"),
        (np.zeros((4, 4, 4)), np.zeros((4, 4)), "alpha: the image"),
        (np.zeros((4, 4, 3)), np.full((4, 4), 1.5), r"alpha: expected values in \[0, 1\]"),
        (np.zeros((4, 4, 3)), np.full((4, 4), np.nan), r"alpha: expected values in \[0, 1\]"),
        (np.zeros((4, 4, 2)), np.zeros((4, 4)), r"image: expected shape \(H, W, 3\) with alpha="),
        (np.full((4, 4, 4), 2.0), None, r"image: expected values in \[0, 1\]"),
    ],
)
def test_rgba_errors_name_the_argument(tmp_path, image, alpha, match):
    with pytest.raises(glphong.InvalidValueError, match=match):
        glphong.save_png(image, tmp_path / "x.png", alpha=alpha)
    assert list(tmp_path.iterdir()) == []


# -- depth --------------------------------------------------------------------------------------


def test_depth_npy_is_float32_as_is(tmp_path):
    d = _depth_map()
    back = glphong.load_depth(glphong.save_depth(d.astype(np.float64), tmp_path / "d.npy"))
    assert back.dtype == np.float32 and np.array_equal(back, d)
    assert np.load(tmp_path / "d.npy").dtype == np.float32


def test_depth_png_is_16_bit_with_its_scale_in_a_text_chunk(tmp_path):
    d = _depth_map(near=2.0, far=9.0)
    path = glphong.save_depth(d, tmp_path / "d.png")
    with Image.open(path) as im:
        assert im.mode in ("I;16", "I;16B", "I")
        scale = float(im.text[channels.DEPTH_SCALE_KEY])
        counts = np.asarray(im).astype(np.int64)
    assert scale == 1000.0  # the farthest point, 9 units, fits in 16 bits at 1000 a unit, not 10000
    assert np.array_equal(counts == 0, np.isinf(d))
    assert counts.max() == round(1000 * d[np.isfinite(d)].max())
    back = glphong.load_depth(path)
    covered = np.isfinite(d)
    assert np.array_equal(np.isinf(back), ~covered)
    assert np.abs(back[covered] - d[covered]).max() <= 0.5 / scale + 1e-6


@pytest.mark.parametrize("far, scale", [(0.5, 100000.0), (60.0, 1000.0), (70.0, 100.0), (3e4, 1.0)])
def test_depth_png_scale_is_the_largest_power_of_ten_that_fits(far, scale):
    d = np.array([[far / 2, far]], np.float32)
    assert channels.depth_scale(d) == scale


def test_depth_png_with_a_fixed_scale_and_the_scale_argument_of_load(tmp_path):
    d = _depth_map(near=0.5, far=3.0)
    path = glphong.save_depth(d, tmp_path / "d.png", scale=1000)
    with Image.open(path) as im:
        counts = np.asarray(im).astype(np.int64)
    assert counts[np.isfinite(d)].max() == round(1000 * d[np.isfinite(d)].max())  # millimetres, for metres
    plain = tmp_path / "plain.png"  # the same counts, from elsewhere, without the text chunk
    Image.fromarray(counts.astype(np.uint16)).save(plain)
    with pytest.raises(glphong.InvalidValueError, match="scale: .* give scale="):
        glphong.load_depth(plain)
    assert np.allclose(glphong.load_depth(plain, scale=1000)[np.isfinite(d)], d[np.isfinite(d)], atol=5e-4)


def test_depth_png_tiny_depths_stay_drawn_and_overflow_is_refused(tmp_path):
    d = np.array([[1e-7, 1.0, np.inf]], np.float32)
    with Image.open(glphong.save_depth(d, tmp_path / "d.png", scale=1000)) as im:
        assert list(np.asarray(im)[0]) == [1, 1000, 0]
    with pytest.raises(glphong.InvalidValueError, match="scale: the farthest drawn point, 100 units"):
        glphong.save_depth(np.array([[100.0]]), tmp_path / "big.png", scale=1000)
    assert not (tmp_path / "big.png").exists()


def test_depth_exr_round_trip(tmp_path):
    pytest.importorskip("OpenEXR", reason="the OpenEXR package (glphong[exr]) is not installed")
    d = _depth_map()
    back = glphong.load_depth(glphong.save_depth(d, tmp_path / "d.exr"))
    assert back.dtype == np.float32 and np.array_equal(back, d)


@pytest.mark.parametrize(
    "depth, error, match",
    [
        (np.zeros((4, 4, 1)), glphong.InvalidValueError, r"depth: expected .* shape \(H, W\), got shape"),
        (np.full((2, 2), -1.0), glphong.InvalidValueError, "depth: expected distances >= 0"),
        (np.full((2, 2), np.nan), glphong.InvalidValueError, "NaN or negative"),
        (np.zeros((0, 3)), glphong.InvalidValueError, "non-empty"),
        (np.full((2, 2), "a"), glphong.InvalidTypeError, "depth: expected a depth map"),
        (None, glphong.InvalidTypeError, "depth: expected"),
    ],
)
def test_depth_errors(tmp_path, depth, error, match):
    with pytest.raises(error, match=match):
        glphong.save_depth(depth, tmp_path / "d.png")
    assert list(tmp_path.iterdir()) == []


def test_bad_suffixes_are_refused_naming_the_argument(tmp_path):
    with pytest.raises(
        glphong.InvalidValueError,
        match=r"path: expected a file name ending in "
        r"\.npy, \.png, \.exr, got '.*d\.jpg'",
    ):
        glphong.save_depth(np.ones((2, 2)), tmp_path / "d.jpg")
    with pytest.raises(glphong.InvalidValueError, match=r"ending in \.npy, \.png"):
        glphong.save_normals(np.zeros((2, 2, 3)), tmp_path / "n.exr")
    with pytest.raises(glphong.InvalidValueError, match=r"ending in \.npy, \.png"):
        glphong.save_ids(np.zeros((2, 2), int), tmp_path / "i")
    with pytest.raises(glphong.InvalidTypeError, match="path: expected a file path"):
        glphong.save_depth(np.ones((2, 2)), 3)
    assert list(tmp_path.iterdir()) == []


def test_a_missing_folder_is_an_error_naming_the_file(tmp_path):
    with pytest.raises(glphong.SceneFileNotFoundError, match="cannot write the depth map, folder"):
        glphong.save_depth(np.ones((2, 2)), tmp_path / "nope" / "d.npy")


# -- normals ------------------------------------------------------------------------------------


def test_normal_png_maps_n_plus_1_over_2_and_0_where_nothing(tmp_path):
    normal, inside = _sphere_normals()
    path = glphong.save_normals(normal, tmp_path / "n.png")
    with Image.open(path) as im:
        assert im.mode == "RGB"
        px = np.asarray(im).astype(np.int64)
    assert np.all(px[~inside] == 0)
    expect = np.rint((normal[inside].astype(np.float64) + 1) * 127.5)
    assert np.array_equal(px[inside], expect)
    centre = px[16, 16]  # facing the viewer: (0, 0, 1) -> (128, 128, 255)
    assert list(centre) == [128, 128, 255]
    back = glphong.load_normals(path)
    assert np.all(back[~inside] == 0)
    assert np.abs(back[inside] - normal[inside]).max() < 0.006
    assert np.allclose(np.linalg.norm(back[inside], axis=1), 1, atol=1e-5)


def test_normal_npy_round_trip_and_errors(tmp_path):
    normal, _ = _sphere_normals(9)
    assert np.array_equal(glphong.load_normals(glphong.save_normals(normal, tmp_path / "n.npy")), normal)
    with pytest.raises(glphong.InvalidValueError, match=r"normal: expected a normal map .* \(H, W, 3\)"):
        glphong.save_normals(np.zeros((4, 4)), tmp_path / "x.png")
    with pytest.raises(glphong.InvalidValueError, match="normal: expected unit normals"):
        glphong.save_normals(np.full((4, 4, 3), 2.0), tmp_path / "x.png")
    with pytest.raises(glphong.InvalidValueError, match="normal: expected finite"):
        glphong.save_normals(np.full((4, 4, 3), np.nan), tmp_path / "x.png")


# -- object ids ---------------------------------------------------------------------------------


def test_id_png_is_indexed_holding_id_plus_1(tmp_path):
    ids = np.full((10, 12), -1, np.int32)
    ids[2:5, 2:5] = 0
    ids[6:9, 3:10] = 1
    ids[1, 11] = 7
    path = glphong.save_ids(ids, tmp_path / "ids.png")
    with Image.open(path) as im:
        assert im.mode == "P"
        assert im.text[channels.IDS_KEY] == channels.IDS_MEANING
        values = np.asarray(im)
        rgb = np.asarray(im.convert("RGB"))
    assert np.array_equal(values, ids + 1)
    assert np.all(rgb[ids == -1] == 0)
    palette = channels.id_colors(8)
    assert np.array_equal(rgb[3, 3], palette[0]) and np.array_equal(rgb[1, 11], palette[7])
    back = glphong.load_ids(path)
    assert back.dtype == np.int32 and np.array_equal(back, ids)


def test_id_png_with_more_than_255_objects_is_16_bit(tmp_path):
    ids = (np.arange(40 * 50).reshape(40, 50) % 1500 - 1).astype(np.int64)  # -1 .. 1498
    path = glphong.save_ids(ids, tmp_path / "ids.png")
    with Image.open(path) as im:
        assert im.mode in ("I;16", "I;16B", "I")
        assert int(np.asarray(im).max()) == 1499
    assert np.array_equal(glphong.load_ids(path), ids)
    edge = np.array([[253, 254]])  # values 254, 255: still 8-bit; 255 -> 256: 16-bit
    with Image.open(glphong.save_ids(edge, tmp_path / "e.png")) as im:
        assert im.mode == "P"
    with Image.open(glphong.save_ids(edge + 1, tmp_path / "f.png")) as im:
        assert im.mode != "P"
    assert np.array_equal(glphong.load_ids(tmp_path / "f.png"), edge + 1)


def test_ids_npy_and_errors(tmp_path):
    ids = np.array([[-1, 0], [3, 70000]])
    back = glphong.load_ids(glphong.save_ids(ids, tmp_path / "i.npy"))
    assert back.dtype == np.int32 and np.array_equal(back, ids)
    with pytest.raises(glphong.InvalidValueError, match="ids: a 16-bit PNG holds ids up to 65534, got 70000"):
        glphong.save_ids(ids, tmp_path / "i.png")
    with pytest.raises(glphong.InvalidTypeError, match="ids: expected integers"):
        glphong.save_ids(np.zeros((2, 2)), tmp_path / "i.png")
    with pytest.raises(glphong.InvalidValueError, match="ids: expected ids >= 0, or -1"):
        glphong.save_ids(np.full((2, 2), -2), tmp_path / "i.png")
    assert not (tmp_path / "i.png").exists()


def test_neighbouring_ids_are_far_apart_in_colour():
    c = channels.id_colors(256).astype(np.float64)
    for step in (1, 2, 3):
        distance = np.linalg.norm(c[step:] - c[:-step], axis=1)
        assert distance.min() > 60, step  # of 441 (black to white)
    assert len({tuple(x) for x in c}) == 256


def test_colorize_ids_matches_the_png_palette(tmp_path):
    ids = np.array([[-1, 0, 1, 2]])
    pic = channels.colorize_ids(ids)
    with Image.open(glphong.save_ids(ids, tmp_path / "i.png")) as im:
        assert np.array_equal(np.rint(pic * 255).astype(np.uint8), np.asarray(im.convert("RGB")))


# -- colorize -----------------------------------------------------------------------------------


def _lightness(rgb):
    """CIE L* of sRGB values in [0, 1]."""
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    y = lin @ np.array([0.2126, 0.7152, 0.0722])
    return np.where(y > 0.008856, 116 * np.cbrt(y) - 16, 903.3 * y)


def test_colorize_near_is_lighter_than_far_monotonically():
    d = np.linspace(1.0, 5.0, 200, dtype=np.float32)[None, :]
    pic = glphong.colorize(d)
    assert pic.shape == (1, 200, 3) and pic.dtype == np.float32
    L = _lightness(pic[0].astype(np.float64))
    assert np.all(np.diff(L) < 0)  # farther is darker, step by step
    assert L[0] > 85 and L[-1] < 35
    assert np.allclose(pic[0, 0], channels.VIRIDIS[-1]) and np.allclose(pic[0, -1], channels.VIRIDIS[0])


def test_colorize_background_and_range():
    d = _depth_map(near=2, far=9)
    pic = glphong.colorize(d)
    assert np.allclose(pic[np.isinf(d)], channels.UNCOVERED_GREY)
    fixed = glphong.colorize(d, near=0.0, far=20.0)  # a fixed range: 2..9 sits in its near half
    L = _lightness(fixed[np.isfinite(d)].astype(np.float64))
    assert L.min() > _lightness(channels.VIRIDIS[:1])[0] + 10
    flat = glphong.colorize(np.full((2, 2), 3.0))
    assert np.allclose(flat, channels.VIRIDIS[-1])
    assert np.allclose(glphong.colorize(np.full((2, 2), np.inf), background=(0, 0, 0)), 0)
    with pytest.raises(glphong.InvalidValueError, match="far: expected at least near"):
        glphong.colorize(d, near=5, far=1)


# -- save_frame ---------------------------------------------------------------------------------


def _frame(h=12, w=16):
    from glphong.frames import Frame, empty_channels

    ch = empty_channels(("color", "alpha", "depth", "normal", "object_id"), h, w)
    ch["color"][4:8, 4:12] = (0.9, 0.3, 0.1)
    ch["alpha"][4:8, 4:12] = 1
    ch["depth"][4:8, 4:12] = 3.25
    ch["normal"][4:8, 4:12] = (0, 0, 1)
    ch["object_id"][4:8, 4:12] = 0
    return Frame(ch)


def test_save_frame_writes_every_channel_asked_for(tmp_path):
    frame = _frame()
    out = glphong.save_frame(
        frame,
        tmp_path / "c.png",
        depth=tmp_path / "d.png",
        normals=tmp_path / "n.png",
        ids=tmp_path / "i.png",
    )
    assert [p.name for p in out] == ["c.png", "d.png", "n.png", "i.png"]
    with Image.open(tmp_path / "c.png") as im:
        assert im.mode == "RGBA" and np.array_equal(np.asarray(im)[..., 3] > 0, frame.alpha > 0)
    assert np.array_equal(glphong.load_depth(tmp_path / "d.png"), frame.depth)
    assert np.array_equal(glphong.load_ids(tmp_path / "i.png"), frame.object_id)
    assert np.abs(glphong.load_normals(tmp_path / "n.png") - frame.normal).max() < 0.006


def test_save_frame_checks_everything_before_writing(tmp_path):
    from glphong.frames import Frame

    frame = _frame()
    with pytest.raises(glphong.InvalidValueError, match=r"ids: expected a file name ending in"):
        glphong.save_frame(frame, tmp_path / "c.png", depth=tmp_path / "d.npy", ids=tmp_path / "i.jpg")
    only_color = Frame({"color": frame.color})
    with pytest.raises(glphong.InvalidValueError, match="depth: the frame has no 'depth' channel"):
        glphong.save_frame(only_color, tmp_path / "c.png", depth=tmp_path / "d.npy")
    assert list(tmp_path.iterdir()) == []
    glphong.save_frame(only_color, tmp_path / "c.png")
    with Image.open(tmp_path / "c.png") as im:
        assert im.mode == "RGB"


def test_readers_name_the_file(tmp_path):
    with pytest.raises(glphong.SceneFileNotFoundError, match="no such file"):
        glphong.load_depth(tmp_path / "none.png")
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(glphong.SceneFileError, match="bad.png: not a readable id PNG"):
        glphong.load_ids(bad)
    rgb = tmp_path / "rgb.png"
    Image.fromarray(np.zeros((2, 2, 3), np.uint8)).save(rgb)
    with pytest.raises(glphong.SceneFileError, match="expected a greyscale depth PNG"):
        glphong.load_depth(rgb)
    np.save(tmp_path / "neg.npy", np.full((2, 2), -1.0))
    with pytest.raises(glphong.SceneFileError, match="neg.npy: depth: expected distances"):
        glphong.load_depth(tmp_path / "neg.npy")


def test_the_docs_read_the_files_back_by_hand_as_the_readers_do(tmp_path, monkeypatch):
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "docs" / "outputs.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "depth_scale" in b)
    monkeypatch.chdir(tmp_path)
    frame = _frame()
    glphong.save_depth(frame.depth, "depth.png")
    glphong.save_ids(frame.object_id, "ids.png")
    names = {"np": np}
    exec(block, names)
    assert np.array_equal(names["depth"].astype(np.float32), glphong.load_depth("depth.png"))
    assert np.array_equal(names["ids"], frame.object_id)


@pytest.mark.parametrize(
    "write, name",
    [
        (lambda p: glphong.save_depth(_depth_map(), p), "d.png"),
        (lambda p: glphong.save_depth(_depth_map(), p), "d.npy"),
        (lambda p: glphong.save_normals(_sphere_normals(5)[0], p), "n.png"),
        (lambda p: glphong.save_ids(np.zeros((3, 3), int), p), "i.png"),
        (lambda p: glphong.save_png(np.zeros((3, 3, 4)), p), "c.png"),
    ],
)
def test_a_failed_write_leaves_the_old_file_whole_and_no_temporary(tmp_path, monkeypatch, write, name):
    import os

    target = tmp_path / name
    target.write_bytes(b"old")

    def full(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(glphong.GlphongError, match=f"{name}: cannot write the .*No space left"):
        write(target)
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == [name]


def test_exr_without_openexr_is_a_clear_error_before_anything_is_written(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "OpenEXR", None)  # import OpenEXR now raises ImportError
    with pytest.raises(
        glphong.GlphongError, match=r"needs the OpenEXR package \(pip install 'glphong\[exr\]'\)"
    ):
        glphong.save_depth(_depth_map(), tmp_path / "d.exr")
    with pytest.raises(glphong.GlphongError, match="needs the OpenEXR package"):
        glphong.save_frame(_frame(), tmp_path / "c.png", depth=tmp_path / "d.exr")
    assert list(tmp_path.iterdir()) == []
