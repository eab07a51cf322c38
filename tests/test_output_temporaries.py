"""`glphong render` checks every output before it writes one, and removes what a render
killed mid-write left beside its files (only what no live writer holds)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import glphong

ROOT = Path(__file__).resolve().parent.parent


def run(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        env=env,
    )


@pytest.mark.parametrize(
    "outputs, message",
    [
        (
            ["-o", "missing/c.png", "--depth", "d.npy", "--normals", "n.png"],
            "glphong render: error: -o: cannot write 'missing/c.png': the folder 'missing' does not exist",
        ),
        (
            ["-o", "c.png", "--depth", "d.npy", "--ids", "gone/i.png"],
            "glphong render: error: --ids: cannot write 'gone/i.png': the folder 'gone' does not exist",
        ),
    ],
)
def test_render_checks_every_output_before_writing_any(tmp_path, outputs, message):
    r = run("render", "--size", "32x24", *outputs, cwd=tmp_path)
    assert r.returncode == 1
    assert r.stderr.strip() == message
    assert os.listdir(tmp_path) == []  # no channel written before the failure


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_render_into_a_read_only_folder_writes_no_channel(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    r = run("render", "--size", "32x24", "-o", "ro/c.png", "--depth", "d.npy", cwd=tmp_path)
    assert r.returncode == 1
    assert (
        r.stderr.strip()
        == "glphong render: error: -o: cannot write 'ro/c.png': the folder 'ro' is not writable"
    )
    assert sorted(os.listdir(tmp_path)) == ["ro"]


def test_save_frame_checks_every_folder_first(tmp_path):
    import trimesh

    frame = glphong.render(trimesh.creation.icosphere(1), outputs=("color", "depth"))
    with pytest.raises(glphong.GlphongError, match="the folder .*nowhere.* does not exist"):
        glphong.save_frame(frame, tmp_path / "c.png", depth=tmp_path / "nowhere" / "d.npy")
    assert os.listdir(tmp_path) == []


def _kill_mid_write(path: Path) -> Path:
    """Start a writer of `path` that stops mid-write, SIGKILL it, and return the temporary it
    left (as a render killed while writing its PNG leaves one)."""
    code = (
        "import sys, time\n"
        "from glphong.output_files import write_file\n"
        "def slow(fh):\n"
        "    fh.write(b'half a picture'); fh.flush(); print('writing', flush=True); time.sleep(60)\n"
        f"write_file({str(path)!r}, slow)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env)
    try:
        assert proc.stdout is not None and proc.stdout.readline() == b"writing\n"
    finally:
        proc.kill()
        proc.wait()
    (left,) = [p for p in path.parent.iterdir() if p.name.startswith(f".{path.name}.")]
    return left


def test_the_next_render_removes_what_a_killed_render_left(tmp_path):
    out = tmp_path / "c.png"
    stale = _kill_mid_write(out)
    assert stale.name.endswith(".tmp") and stale.read_bytes() == b"half a picture"
    other = tmp_path / ".other.png.abcd1234.tmp"  # another file's: not ours to remove
    other.write_bytes(b"x")
    # A live writer of the same file, in another process: its temporary is locked, and stays.
    code = (
        "import sys, time\n"
        "from glphong.output_files import write_file\n"
        "def slow(fh):\n"
        "    fh.write(b'in flight'); fh.flush(); print('writing', flush=True); time.sleep(60)\n"
        f"write_file({str(out)!r}, slow)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    live = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env)
    try:
        assert live.stdout is not None and live.stdout.readline() == b"writing\n"
        in_flight = {p for p in tmp_path.iterdir() if p.name.startswith(".c.png.")} - {stale}
        assert len(in_flight) == 1
        r = run("render", "-o", out, "--size", "32x24", "--depth", tmp_path / "d.npy")
        assert r.returncode == 0, r.stderr
        assert not stale.exists()
        assert all(p.exists() for p in in_flight) and other.exists()
    finally:
        live.kill()
        live.wait()
    with Image.open(out) as im:
        assert im.size == (32, 24)
    assert np.load(tmp_path / "d.npy").shape == (24, 32)


def test_batch_files_are_written_whole_with_their_mode_and_nothing_beside(tmp_path, monkeypatch):
    """`write_atomic`: the bytes whole (the driver may take them in pieces), the mode asked for
    whatever the umask, a temporary name another writer holds drawn again, and after a failed
    write neither the file nor a temporary."""
    from glphong.batch import writing
    from glphong.errors import GlphongError

    data = bytes(range(256)) * 4000
    real_write = os.write
    monkeypatch.setattr(writing.os, "write", lambda fd, b: real_write(fd, bytes(b[:4096])))
    old = os.umask(0o077)
    try:
        writing.write_atomic(tmp_path / "a.png", data)
    finally:
        os.umask(old)
    assert (tmp_path / "a.png").read_bytes() == data
    assert (tmp_path / "a.png").stat().st_mode & 0o777 == 0o644

    names = iter(["0badf00d", "0badf00d", "1234abcd"])
    monkeypatch.setattr(writing.secrets, "token_hex", lambda n: next(names))
    held = tmp_path / ".b.json.0badf00d.tmp"
    held.write_bytes(b"another writer's")
    writing.write_atomic(tmp_path / "b.json", b"{}")
    assert (tmp_path / "b.json").read_bytes() == b"{}" and held.read_bytes() == b"another writer's"
    assert writing.TEMPORARY_NAME.fullmatch(held.name)
    held.unlink()

    def full(fd, b):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(writing.os, "write", full)
    monkeypatch.setattr(writing.secrets, "token_hex", lambda n: "5eed5eed")
    with pytest.raises(GlphongError, match=r"c\.png: cannot write: No space left on device"):
        writing.write_atomic(tmp_path / "c.png", data)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.json"]
