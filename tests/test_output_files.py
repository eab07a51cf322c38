"""Writing images: devices, FIFOs, symbolic links, full disks, folders given as files, image
formats by suffix, gamma on the floats (issue 13, items 1, 12, 13, 18)."""

from __future__ import annotations

import os
import stat
import threading

import numpy as np
import pytest
from PIL import Image

import glphong

from support.commands import run


def _device(tmp_path, name, minor):
    """A character device node like /dev/null (minor 3) or /dev/full (minor 7), made in
    tmp_path so that a writer that replaced it would destroy nothing of the machine's."""
    path = tmp_path / name
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
    except (PermissionError, OSError) as exc:
        pytest.skip(f"cannot make a device node here ({exc})")
    return path


def _is_char_device(path) -> bool:
    return stat.S_ISCHR(os.lstat(path).st_mode)


IMAGE = np.linspace(0, 1, 4 * 5 * 3).reshape(4, 5, 3)


def test_a_null_device_is_written_through_not_replaced(tmp_path):
    null = _device(tmp_path, "null", 3)
    glphong.save_png(IMAGE, null)
    assert _is_char_device(null)
    assert os.listdir(tmp_path) == ["null"]  # no temporary left beside it
    # The machine's own /dev/null, now that the writer is known to leave a device alone.
    glphong.save_png(IMAGE, "/dev/null")
    assert _is_char_device("/dev/null")


def test_a_full_device_is_a_clear_error(tmp_path):
    full = _device(tmp_path, "full", 7)
    with pytest.raises(glphong.GlphongError, match=r"full: cannot write the PNG: No space left on device"):
        glphong.save_png(IMAGE, full)
    assert _is_char_device(full)
    with pytest.raises(glphong.GlphongError, match="No space left on device"):
        glphong.save_png(IMAGE, "/dev/full")
    assert _is_char_device("/dev/full")


def test_a_fifo_gets_the_bytes_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)
    received = []

    def reader():
        with open(fifo, "rb") as fh:
            received.append(fh.read())

    thread = threading.Thread(target=reader)
    thread.start()
    glphong.save_png(IMAGE, fifo)
    thread.join(10)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert received and received[0] == glphong.images.encode_png(IMAGE)


def test_a_symlink_is_followed_and_stays_a_link(tmp_path):
    target = tmp_path / "real.png"
    glphong.save_png(np.zeros((4, 5, 3)), target)
    old_inode = target.stat().st_ino
    link = tmp_path / "link.png"
    link.symlink_to("real.png")
    glphong.save_png(IMAGE, link)
    assert link.is_symlink() and os.readlink(link) == "real.png"
    assert np.array_equal(np.asarray(Image.open(target)), glphong.images.to_uint8(IMAGE))
    assert target.stat().st_ino != old_inode  # replaced atomically, not rewritten in place
    assert sorted(os.listdir(tmp_path)) == ["link.png", "real.png"]
    dangling = tmp_path / "dangling.png"
    dangling.symlink_to("made.png")
    glphong.save_png(IMAGE, dangling)
    assert dangling.is_symlink() and (tmp_path / "made.png").is_file()


def test_a_link_to_a_device_writes_through(tmp_path):
    null = _device(tmp_path, "null", 3)
    link = tmp_path / "out.png"
    link.symlink_to(null)
    glphong.save_png(IMAGE, link)
    assert link.is_symlink() and _is_char_device(null)


@pytest.mark.parametrize(
    "name, message",
    [
        ("", "expected a file name, got an empty string"),
        (".", "expected a file name, got the folder '.'"),
        ("sub/", "expected a file name, got the folder"),
        ("sub", "expected a file name, got the folder"),
    ],
)
def test_folders_and_empty_names_are_refused(tmp_path, monkeypatch, name, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    with pytest.raises(glphong.InvalidValueError, match=f"path: {message}"):
        glphong.save_png(IMAGE, name)
    assert sorted(os.listdir(tmp_path)) == ["sub"] and os.listdir(tmp_path / "sub") == []


def test_errors_name_the_file_not_the_temporary(tmp_path, monkeypatch):
    def busy(src, dst):
        raise OSError(16, "Device or resource busy", src, dst)

    monkeypatch.setattr(os, "replace", busy)
    with pytest.raises(glphong.GlphongError) as info:
        glphong.save_png(IMAGE, tmp_path / "out.png")
    assert str(info.value) == f"{tmp_path / 'out.png'}: cannot write the PNG: Device or resource busy"
    assert os.listdir(tmp_path) == []  # the temporary is gone too


def test_the_temporary_never_shows_in_an_os_error(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / ".out.png.abc123.tmp"))

    monkeypatch.setattr("tempfile.mkstemp", refuse)
    with pytest.raises(glphong.GlphongError) as info:
        glphong.save_png(IMAGE, tmp_path / "out.png")
    assert str(info.value) == f"{tmp_path / 'out.png'}: cannot write the PNG: Permission denied"


# -- the command line --------------------------------------------------------------------------------


def test_cli_writes_through_a_device_and_refuses_folders(tmp_path):
    null = _device(tmp_path, "null.png", 3)
    r = run("render", "-o", null, "--size", "32x24")
    assert r.returncode == 0, r.stderr
    assert _is_char_device(null)
    for bad, message in (
        (".", "argument -o/--output: expected a file name, got the folder '.'"),
        ("", "argument -o/--output: expected a file name, got an empty string"),
        (tmp_path, "expected a file name, got the folder"),
    ):
        r = run("render", "-o", bad, "--size", "32x24")
        assert r.returncode != 0 and message in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    full = _device(tmp_path, "full.png", 7)
    r = run("render", "-o", full, "--size", "32x24")
    assert r.returncode == 1 and "No space left on device" in r.stderr and ".tmp" not in r.stderr
    assert _is_char_device(full)


def test_demo_and_compare_write_through_the_same_writer(tmp_path):
    null = _device(tmp_path, "null.png", 3)
    r = run("compare", "-o", null, "--size", "32x24")
    assert r.returncode == 0, r.stderr
    assert _is_char_device(null)
    r = run("demo", "-o", null, "--size", "32x24")
    assert r.returncode == 2 and "expected a folder" in r.stderr
    assert _is_char_device(null)
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    r = run("demo", "-o", tmp_path / "link", "--size", "32x24")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "link").is_symlink() and len(os.listdir(real)) == 9


# -- formats ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "suffix, fmt", [(".png", "PNG"), (".jpg", "JPEG"), (".JPEG", "JPEG"), (".webp", "WEBP")]
)
def test_save_image_writes_the_format_the_suffix_names(tmp_path, suffix, fmt):
    image = np.zeros((16, 16, 3))
    image[:, 8:] = (0.9, 0.5, 0.1)
    path = glphong.save_image(image, tmp_path / f"out{suffix}")
    with Image.open(path) as im:
        assert im.format == fmt and im.size == (16, 16) and im.mode == "RGB"
        back = np.asarray(im).astype(int)
    assert np.abs(back[4, 12] - [230, 128, 26]).max() <= 8


def test_jpeg_quality_and_unknown_suffixes(tmp_path):
    rng = np.random.default_rng(0)
    image = rng.uniform(size=(64, 64, 3))
    small = glphong.save_image(image, tmp_path / "q10.jpg", quality=10).stat().st_size
    large = glphong.save_image(image, tmp_path / "q95.jpg", quality=95).stat().st_size
    assert small < large / 2
    with pytest.raises(
        glphong.InvalidValueError,
        match=r"path: expected an image file name ending in "
        r"\.png, \.jpg, \.jpeg, \.webp, got '.*out\.gif'",
    ):
        glphong.save_image(image, tmp_path / "out.gif")
    with pytest.raises(glphong.InvalidValueError, match="quality: expected an integer <= 100, got 101"):
        glphong.save_image(image, tmp_path / "q.jpg", quality=101)
    assert sorted(os.listdir(tmp_path)) == ["q10.jpg", "q95.jpg"]


def test_cli_output_format_follows_the_suffix(tmp_path):
    for name, fmt in (("out.jpg", "JPEG"), ("out.webp", "WEBP"), ("out.png", "PNG")):
        r = run("render", "-o", tmp_path / name, "--size", "40x30")
        assert r.returncode == 0, r.stderr
        with Image.open(tmp_path / name) as im:
            assert im.format == fmt and im.size == (40, 30)
    r = run("render", "-o", tmp_path / "q.jpg", "--size", "40x30", "--quality", "20")
    assert r.returncode == 0, r.stderr
    for args, message in (
        (["-o", tmp_path / "out.gif"], "expected an image file name ending in"),
        (["-o", tmp_path / "out.png", "--quality", "50"], "--quality: applies to"),
        (["-o", tmp_path / "o.jpg", "--quality", "0"], "expected a whole number from 1"),
    ):
        r = run("render", *args, "--size", "40x30")
        assert r.returncode != 0 and message in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out.gif").exists() and not (tmp_path / "o.jpg").exists()


# -- gamma -------------------------------------------------------------------------------------------


def test_gamma_is_applied_to_the_floats_before_quantising(tmp_path):
    ramp = np.linspace(0, 0.25, 64)
    image = np.repeat(ramp[None, :, None], 3, axis=2)  # (1, 64, 3): a dark ramp
    back = np.asarray(Image.open(glphong.save_png(image, tmp_path / "g.png", gamma=2.2)))
    levels = np.unique(back[0, :, 0])
    assert len(levels) >= 60  # quantising first kept 14 of 64
    expected = np.rint(255 * ramp ** (1 / 2.2))
    assert np.array_equal(back[0, :, 0], expected)


def test_demo_errors_name_the_folder_not_the_temporary(tmp_path, monkeypatch):
    from PIL import Image as PILImage

    from glphong.demo import write_demo

    def full(self, fp, *args, **kwargs):
        raise OSError(28, "No space left on device")

    images = {
        (s, t): np.zeros((8, 8, 3))
        for s in ("gouraud", "phong")
        for t in ("ambient", "diffuse", "specular", "all")
    }
    monkeypatch.setattr(PILImage.Image, "save", full)
    with pytest.raises(glphong.GlphongError) as info:
        write_demo(images, tmp_path / "demo")
    assert str(info.value).startswith(str(tmp_path / "demo" / "gouraud_ambient.png"))
    assert "No space left on device" in str(info.value) and ".tmp" not in str(info.value)
    assert os.listdir(tmp_path) == []


def test_staging_errors_name_the_folder(tmp_path, monkeypatch):
    from glphong.output_files import staged_folder

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / ".demo.abc123.tmp"))

    monkeypatch.setattr("tempfile.mkdtemp", refuse)
    with pytest.raises(PermissionError) as info, staged_folder(tmp_path / "demo"):
        pass
    assert info.value.filename == str(tmp_path / "demo") and ".tmp" not in str(info.value)
