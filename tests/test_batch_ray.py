"""The Ray engine of glphong.batch against the local one: the same files, the same failure
records, resume. One local Ray (2 CPUs) for the module: Ray takes seconds to start."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from glphong import batch

from support.models import write_stack

ray = pytest.importorskip("ray", reason="the Ray engine's tests need ray (pip install 'glphong[ray]')")

VIEWS = batch.orbit(4)
OPTIONS = batch.BatchOptions(width=48, height=40)


@pytest.fixture(scope="module")
def ray_session():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    import trimesh

    folder = tmp_path_factory.mktemp("models")
    trimesh.creation.icosphere(2).export(folder / "ball.obj")
    trimesh.creation.box((1.0, 0.5, 0.3)).export(folder / "slab.ply")
    (folder / "broken.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    return folder


@pytest.fixture(scope="module")
def local_run(models, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local")
    batch.render_models([models], out, VIEWS, OPTIONS)
    return out


def _files(folder: Path) -> dict:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != "manifest.jsonl"
    }


def _records(folder: Path) -> list:
    return [
        {k: v for k, v in json.loads(line).items() if k != "seconds"}
        for line in (folder / "manifest.jsonl").read_text().splitlines()
    ]


@pytest.mark.parametrize("gather", [False, True])
def test_ray_writes_the_local_engines_files_and_failures(ray_session, models, local_run, tmp_path, gather):
    out = tmp_path / "ray"
    result = batch.render_models([models], out, VIEWS, OPTIONS, engine="ray", workers=2, gather=gather)
    assert [r["status"] for r in result.records] == ["ok", "failed", "ok"]
    assert "NaN" in result.records[1]["error"]
    files = _files(out)
    assert sorted(files) == sorted(_files(local_run))
    assert files == _files(local_run)  # equal images, equal transforms.json
    assert _records(out) == _records(local_run)


def test_resume_under_ray(ray_session, models, local_run, tmp_path):
    out = tmp_path / "ray"
    batch.render_models([models / "ball.obj", models / "slab.ply"], out, VIEWS, OPTIONS, engine="ray")
    (out / "ball" / "images" / "00001.png").unlink()
    (out / "slab" / "images" / "00003.png").write_bytes(b"\x89PNG torn")
    resumed = batch.BatchOptions(width=48, height=40, resume=True)
    for gather in (False, True):
        result = batch.render_models(
            [models / "ball.obj", models / "slab.ply"], out, VIEWS, resumed, engine="ray", gather=gather
        )
        assert [r["rendered"] for r in result.records] == ([1, 1] if not gather else [0, 0])
    for name in ("ball", "slab"):
        assert _files(out / name) == _files(local_run / name)


def test_actors_stay_warm_between_runs_in_the_callers_session(ray_session, models, tmp_path):
    from glphong.batch import ray_engine

    batch.render_models([models / "ball.obj"], tmp_path / "a", VIEWS, OPTIONS, engine="ray")
    first = list(ray_engine._warm["actors"])
    batch.render_models([models / "slab.ply"], tmp_path / "b", VIEWS, OPTIONS, engine="ray")
    assert ray_engine._warm["actors"][:1] == first[:1]  # the same actor, its renderer warm
    assert (
        ray.get(
            first[0].render.remote(
                batch.ModelJob(0, str(models / "ball.obj"), "ball"), VIEWS, OPTIONS, str(tmp_path / "c")
            )
        )[0]["status"]
        == "ok"
    )


def test_ray_writes_the_local_engines_channel_files(ray_session, models, tmp_path):
    options = batch.BatchOptions(
        width=40, height=32, outputs=("color", "alpha", "depth", "normal", "object_id"), depth_format="png"
    )
    inputs = [models / "ball.obj", models / "slab.ply"]
    batch.render_models(inputs, tmp_path / "local", VIEWS[:2], options)
    batch.render_models(inputs, tmp_path / "ray", VIEWS[:2], options, engine="ray", gather=True)
    files = _files(tmp_path / "ray")
    assert "ball/depth/00001.png" in files and "slab/ids/00000.png" in files
    assert files == _files(tmp_path / "local")
    (tmp_path / "ray" / "slab" / "normals" / "00001.png").unlink()
    resumed = batch.BatchOptions(**{**options.__dict__, "resume": True})
    result = batch.render_models(inputs, tmp_path / "ray", VIEWS[:2], resumed, engine="ray")
    assert [r["rendered"] for r in result.records] == [0, 1]
    assert _files(tmp_path / "ray") == _files(tmp_path / "local")


@pytest.mark.parametrize("workers", [2, 1])
def test_the_model_of_a_killed_actor_goes_to_another(ray_session, models, tmp_path, workers):
    import os
    import shutil
    import signal
    import threading
    import time
    import warnings

    from glphong import GlphongWarning
    from glphong.batch import ray_engine

    src = tmp_path / "in"
    src.mkdir()
    for k in range(6):
        shutil.copy(models / "ball.obj", src / f"m{k}.obj")
    inputs = sorted(src.glob("*.obj"))
    batch.render_models(inputs[:2], tmp_path / "warm", VIEWS[:1], OPTIONS, engine="ray", workers=2)
    actors = list(ray_engine._warm["actors"])
    assert len(actors) == 2
    pid = ray.get(actors[0].__ray_call__.remote(lambda self: os.getpid()))
    out = tmp_path / "out"
    killed = threading.Event()

    def kill_once_rendering() -> None:  # the first actor is busy until the queue is empty
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list(out.glob("*/images/*.png")):
            time.sleep(0.01)
        os.kill(pid, signal.SIGKILL)
        killed.set()

    killer = threading.Thread(target=kill_once_rendering)
    killer.start()
    views = batch.orbit(40)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = batch.render_models(inputs, out, views, OPTIONS, engine="ray", workers=workers)
    finally:
        killer.join()
    assert killed.is_set()
    assert [(r["status"], r["rendered"]) for r in result.records] == [("ok", 40)] * 6
    lost = [str(w.message) for w in caught if issubclass(w.category, GlphongWarning)]
    assert len(lost) == 1 and lost[0].startswith("glphong batch: a Ray worker died"), lost
    for k in range(6):
        images = out / f"m{k}" / "images"
        assert sorted(os.listdir(images)) == [f"{i:05d}.png" for i in range(40)]


def test_a_model_over_model_timeout_fails_under_ray_and_the_rest_go_on(ray_session, models, tmp_path):
    import os

    out = tmp_path / "out"
    options = batch.BatchOptions(width=64, height=64, backend="cpu")
    inputs = [models / "ball.obj", write_stack(tmp_path / "stack.ply"), models / "slab.ply"]
    result = batch.render_models(inputs, out, VIEWS, options, engine="ray", model_timeout=5)
    assert [r["status"] for r in result.records] == ["ok", "failed", "ok"]
    assert result.records[1]["error"] == "timed out after 5 s (--model-timeout); its worker was replaced"
    assert 5 <= result.records[1]["seconds"] < 7
    for name in ("ball", "slab"):
        assert sorted(os.listdir(out / name / "images")) == [f"{k:05d}.png" for k in range(4)]
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_a_ray_started_again_in_the_process_gets_new_actors(ray_session, models, local_run, tmp_path):
    """The warm actors belong to the Ray they were started in: after ray.shutdown() and a new
    ray.init() (whose job ids start again from 1) a run starts its own."""
    files = _files(local_run / "ball")
    for run in ("first", "second"):
        if run == "second":
            ray.shutdown()
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        out = tmp_path / run
        result = batch.render_models([models / "ball.obj"], out, VIEWS, OPTIONS, engine="ray")
        assert [r["status"] for r in result.records] == ["ok"], result.records
        assert _files(out / "ball") == files
