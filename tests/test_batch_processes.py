"""glphong batch's processes under faults: SIGTERM and SIGKILL of the parent, a model over
--model-timeout, hostile model names, two batches on one folder, stale temporaries."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import glphong
from glphong import batch
from glphong.batch.writing import encode_png_rgb, png_complete
from glphong.cli import main

from support.commands import long_batch_command
from support.models import write_stack

ROOT = Path(__file__).resolve().parent.parent
linux_only = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    import trimesh

    folder = tmp_path_factory.mktemp("models")
    trimesh.creation.icosphere(2).export(folder / "ball.obj")
    trimesh.creation.box((1.0, 0.5, 0.3)).export(folder / "slab.ply")
    return folder


def _start(cmd: list, cwd: Path) -> subprocess.Popen:
    """`cmd` in a session of its own, so that `_end` can stop whatever it left running."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=cwd, start_new_session=True
    )


def _end(proc: subprocess.Popen) -> None:
    """SIGKILL every process left in `proc`'s process group (its workers too, where they
    outlived it), and reap `proc`."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.communicate(timeout=5)


def _wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def _group(pgid: int) -> list[int]:
    """The processes of process group `pgid` that are running (not zombies)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
                found.append(int(entry))
    return found


def _rendering(out: Path) -> bool:
    folders = [out / "ball" / "images", out / "slab" / "images"]
    return all(f.is_dir() and len(os.listdir(f)) > 10 for f in folders)


def _whole_files_only(out: Path) -> None:
    for name in ("ball", "slab"):
        images = out / name / "images"
        names = os.listdir(images)
        assert names and not [n for n in names if not n.endswith(".png")]
        assert all(png_complete(images / n) for n in names)


@linux_only
def test_sigterm_stops_the_batch_and_its_workers_like_ctrl_c(models, tmp_path):
    out = tmp_path / "out"
    proc = _start(long_batch_command(models, out), tmp_path)
    try:
        assert _wait_for(lambda: _rendering(out), 90)
        assert len(_group(proc.pid)) >= 3  # the batch, its two workers
        proc.send_signal(signal.SIGTERM)  # to the parent only, as `kill` and `timeout` send it
        start = time.monotonic()
        _, err = proc.communicate(timeout=10)
        stopped = time.monotonic() - start
        assert proc.returncode == 143, err
        assert err.decode().strip().splitlines()[-1] == "glphong batch: terminated"
        assert stopped < 1.5, f"took {stopped:.2f} s to stop"
        assert _wait_for(lambda: not _group(proc.pid), 3), f"outlived the batch: {_group(proc.pid)}"
    finally:
        _end(proc)
    _whole_files_only(out)
    lines = (out / "manifest.jsonl").read_text().splitlines() if (out / "manifest.jsonl").exists() else []
    assert all(json.loads(line)["status"] == "ok" for line in lines)  # whole lines, no model twice


@linux_only
def test_sigkill_of_the_parent_ends_its_workers_and_their_hold_on_its_pipes(models, tmp_path):
    out = tmp_path / "out"
    proc = _start(long_batch_command(models, out), tmp_path)
    try:
        assert _wait_for(lambda: _rendering(out), 90)
        assert len(_group(proc.pid)) >= 3  # the batch, its two workers
        proc.kill()
        start = time.monotonic()
        # A supervisor reading the batch's stdout and stderr sees them end: nobody holds them.
        proc.communicate(timeout=5)
        closed = time.monotonic() - start
        assert closed < 4, f"stdout and stderr stayed open {closed:.2f} s after the parent died"
        assert _wait_for(lambda: not _group(proc.pid), 3), f"outlived the batch: {_group(proc.pid)}"
    finally:
        _end(proc)
    counts = {n: len(os.listdir(out / n / "images")) for n in ("ball", "slab")}
    time.sleep(0.5)
    assert counts == {n: len(os.listdir(out / n / "images")) for n in ("ball", "slab")}  # nothing renders


def test_a_model_over_model_timeout_fails_and_the_rest_go_on(models, tmp_path):
    slow = write_stack(tmp_path / "stack.ply")
    out = tmp_path / "out"
    start = time.monotonic()
    result = batch.render_models(
        [models / "ball.obj", slow, models / "slab.ply"],
        out,
        batch.orbit(4),
        batch.BatchOptions(width=64, height=64, backend="cpu"),
        model_timeout=2,
    )
    took = time.monotonic() - start
    assert [r["status"] for r in result.records] == ["ok", "failed", "ok"]
    assert result.records[1]["error"] == "timed out after 2 s (--model-timeout); its worker was replaced"
    assert 2 <= result.records[1]["seconds"] < 3
    assert took < 20, f"{took:.1f} s"  # the slow model alone would take over 10 s
    lines = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert [r["status"] for r in lines] == ["ok", "failed", "ok"]
    for name in ("ball", "slab"):
        assert sorted(os.listdir(out / name / "images")) == [f"{k:05d}.png" for k in range(4)]
    stack = out / "stack"
    assert not stack.exists() or not [p for p in stack.rglob("*") if p.name.endswith(".tmp")]


def test_model_timeout_must_be_positive(models, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(models / "ball.obj"), "-o", str(out), "--model-timeout", "0"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "glphong batch: error: model_timeout (--model-timeout): expected a value > 0, got 0"
    assert not out.exists()


# -- names, the folder's lock, stale temporaries ---------------------------------------------------


def test_model_names_stay_inside_the_output_folder(models, tmp_path):
    import shutil

    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(models / "ball.obj", src / "...obj")  # Path("...obj").stem == ".."
    shutil.copy(models / "ball.obj", src / "..obj")  # stem "."
    shutil.copy(models / "ball.obj", src / "manifest.jsonl.obj")
    out = tmp_path / "deep" / "out"
    result = batch.render_models(
        [src / "...obj", src / "..obj", src / "manifest.jsonl.obj"],
        out,
        batch.orbit(1),
        batch.BatchOptions(width=24, height=24),
    )
    assert [r["output"] for r in result.records] == ["model", "model-2", "manifest.jsonl_"]
    assert [r["status"] for r in result.records] == ["ok"] * 3
    assert sorted(p.name for p in (tmp_path / "deep").iterdir()) == ["out"]  # nothing beside out
    assert (out / "model" / "images" / "00000.png").is_file()
    assert [json.loads(line)["output"] for line in (out / "manifest.jsonl").read_text().splitlines()] == [
        "model",
        "model-2",
        "manifest.jsonl_",
    ]


def test_safe_names():
    assert [batch.folders.safe_name(s) for s in ("..", ".", "", ".hidden", "a\\b", "x\ny", "ok. ")] == [
        "model",
        "model",
        "model",
        "hidden",
        "a_b",
        "x_y",
        "ok",
    ]


def test_a_job_naming_a_folder_outside_fails_without_writing(models, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    out = tmp_path / "out"
    out.mkdir()
    options = batch.BatchOptions(width=16, height=16, backend="cpu")
    with ThreadPoolExecutor(1) as pool:
        for name in ("..", "../escape", "a/b"):
            job = batch.ModelJob(0, str(models / "ball.obj"), name)
            record = batch.render_model(job, batch.orbit(1), options, None, pool, out_dir=out)  # type: ignore[arg-type]
            assert record["status"] == "failed"
            assert "expected a model folder name inside the output folder" in record["error"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"] and not os.listdir(out)


def test_resume_removes_only_glphongs_own_temporaries_in_the_model_folder(models, tmp_path):
    out = tmp_path / "out"
    args = ([models / "ball.obj"], out, batch.orbit(2))
    batch.render_models(*args, batch.BatchOptions(width=24, height=24))
    stale = out / "ball" / "images" / ".00001.png.k2j4x9_a.tmp"
    stale.write_bytes(b"left by a killed run")
    mine = [
        out / "ball" / "images" / "notes.tmp",  # not glphong's name
        out / "ball" / "images" / "deep" / ".x.png.abcdefgh.tmp",  # two levels down
        out / ".elsewhere.png.abcdefgh.tmp",  # in the output folder, not a model's
        tmp_path / ".parent.png.abcdefgh.tmp",  # beside the output folder
    ]
    for p in mine:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"someone else's")
    batch.render_models(*args, batch.BatchOptions(width=24, height=24, resume=True))
    assert not stale.exists()
    assert all(p.exists() for p in mine)


def test_a_second_batch_on_a_folder_in_use_is_refused(models, tmp_path, capsys):
    import fcntl

    out = tmp_path / "out"
    batch.render_models([models / "ball.obj"], out, batch.orbit(1), batch.BatchOptions(width=24, height=24))
    stale = out / "ball" / "images" / ".00000.png.abcdefgh.tmp"
    stale.write_bytes(b"in flight in the other batch")
    manifest = (out / "manifest.jsonl").read_bytes()
    # Another live batch holds the folder (a process of its own: flock is per open file).
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, os, sys, time\n"
            f"fd = os.open({str(out / '.glphong-batch.lock')!r}, os.O_RDWR | os.O_CREAT)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX); os.write(fd, b'4242\\n'); print('locked', flush=True)\n"
            "time.sleep(60)\n",
        ],
        stdout=subprocess.PIPE,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == b"locked\n"
        code = main(["batch", str(models / "ball.obj"), "-o", str(out), "--resume", "--quiet"])
        err = capsys.readouterr().err.strip()
        assert code == 1
        assert err == (
            f"glphong batch: error: -o/--output: expected a folder no other batch is writing to, got "
            f"{str(out)!r}, in use by a running glphong batch (process 4242); wait for it to end, or "
            "choose another folder"
        )
        assert stale.exists()  # its temporaries untouched
        assert (out / "manifest.jsonl").read_bytes() == manifest
        # Without --resume a batch clears an earlier run's frames first: not the live one's.
        frame = out / "ball" / "images" / "00000.png"
        before = frame.read_bytes()
        assert main(["batch", str(models / "ball.obj"), "-o", str(out), "--quiet"]) == 1
        assert "in use by a running glphong batch" in capsys.readouterr().err
        assert frame.read_bytes() == before and (out / "ball" / "batch.json").is_file()
        # Shards of one split run at once beside each other, but not beside an unsharded batch.
        with pytest.raises(glphong.GlphongError, match="in use by a running glphong batch"):
            batch.render_models([models], out, batch.orbit(1), shard=(0, 2))
    finally:
        holder.kill()
        holder.wait()
    lock = batch.folders.FolderLock(out, (0, 2))
    with lock, batch.folders.FolderLock(out, (1, 2)):
        with pytest.raises(glphong.GlphongError, match="in use"):
            batch.folders.FolderLock(out, (0, 2)).__enter__()
        with pytest.raises(glphong.GlphongError, match="in use"):
            batch.folders.FolderLock(out).__enter__()
    assert fcntl is not None


def test_resume_checks_every_png_chunk_crc(models, tmp_path):
    png = tmp_path / "f.png"
    data = bytearray(encode_png_rgb(np.full((8, 8, 3), 100, np.uint8)))
    png.write_bytes(bytes(data))
    assert png_complete(png)
    data[50] ^= 0xFF  # inside the compressed pixels: same length, IEND intact
    png.write_bytes(bytes(data))
    assert not png_complete(png)
    out = tmp_path / "out"
    options = batch.BatchOptions(width=24, height=24)
    batch.render_models([models / "ball.obj"], out, batch.orbit(2), options)
    frame = out / "ball" / "images" / "00001.png"
    good = frame.read_bytes()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0x55
    frame.write_bytes(bytes(bad))
    resumed = batch.render_models([models / "ball.obj"], out, batch.orbit(2), replace_resume(options))
    assert [r["rendered"] for r in resumed.records] == [1]
    assert frame.read_bytes() == good


def replace_resume(options):
    from dataclasses import replace

    return replace(options, resume=True)
