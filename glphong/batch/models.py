"""`render_models`: the batch's entry point, which runs the jobs on the local engine
(`glphong.batch.engine`) or on Ray (`glphong.batch.ray_engine`), both below it."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from .. import validate as _v
from ..errors import InvalidValueError
from ..renderer import Renderer
from .engine import BatchOptions, BatchResult, PathLike, _Progress, manifest_name, model_jobs
from .folders import FolderLock
from .processes import run_local
from .settings import check_resume, clear_model_folder, model_settings
from .views import View
from .writing import append_manifest, read_manifest, write_manifest


def render_models(
    inputs: Sequence[PathLike],
    out_dir: PathLike,
    views: Sequence[View],
    options: BatchOptions | None = None,
    *,
    workers: int = 1,
    devices: Sequence[int | None] | None = None,
    engine: str = "local",
    shard: tuple[int, int] | None = None,
    ray_address: str | None = None,
    gather: bool = False,
    quiet: bool = True,
    renderer: Renderer | None = None,
    model_timeout: float | None = None,
) -> BatchResult:
    """Render every model `inputs` name (files, folders, lists: `find_models`) from every view
    into out_dir/<name>/ (images/00000.png ..., transforms.json) and append each model's line
    to out_dir/manifest.jsonl (manifest-K-of-N.jsonl for a shard) as it finishes; compacted to
    one line per model at the end. Failed models are recorded and the rest go on. Each model's
    folder gets batch.json (its settings, `glphong.batch.settings`) before its first frame;
    without `options.resume` what an earlier run wrote there is removed first, with it a
    folder made with other settings is refused before anything is written.

    engine: "local" (this process, or `workers` processes over `devices`, EGL device indices,
    default all hardware ones) or "ray" (`ray_address`: a cluster to join, else a local Ray;
    `gather`: frames returned to this process and written here). quiet: no progress bar.
    renderer: a Renderer of the caller's to draw with here (engine "local", one worker; it
    stays open), so that repeated calls start no context and compile nothing again.
    model_timeout: seconds one model may take (None: no limit); a model over it is recorded
    as failed and its worker process (engine "local", which then always uses processes) or
    actor (Ray) is replaced. out_dir is locked while the batch runs (`folders.FolderLock`):
    a second batch on it raises."""
    options = options or BatchOptions()
    _v.choice("engine", engine, ("local", "ray"))
    workers = _v.integer("workers (--workers)", workers, low=1)
    if renderer is not None and (engine != "local" or workers != 1):
        raise InvalidValueError(
            f"renderer: only for engine='local' with one worker, got engine={engine!r}, workers={workers}"
        )
    if model_timeout is not None:
        model_timeout = _v.real("model_timeout (--model-timeout)", model_timeout, low=0, low_open=True)
        if renderer is not None:
            raise InvalidValueError(
                "model_timeout: stops a model with its worker process, so not with a renderer of "
                "the caller's; got both"
            )
    views = list(views)
    if not views:
        raise InvalidValueError("views: expected at least one view, got none")
    for i, v in enumerate(views):
        if not isinstance(v, View):
            raise InvalidValueError(f"views[{i}]: expected a glphong.batch.View, got {type(v).__name__}")
    jobs = model_jobs(inputs, shard)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InvalidValueError(f"out_dir (-o): expected a folder, got the file {str(out)!r}")
    out.mkdir(parents=True, exist_ok=True)
    with FolderLock(out, shard):  # no other batch writes there from now on
        for job in jobs:  # before any frame: refuse, or clear what an earlier run left
            if options.resume:
                check_resume(out / job.name, model_settings(job.path, views, options))
        if not options.resume:
            for job in jobs:
                clear_model_folder(out / job.name)
        manifest = out / manifest_name(shard)
        previous = read_manifest(manifest) if options.resume else {}
        if not options.resume and manifest.exists():
            manifest.unlink()  # a fresh run describes only itself
        if devices is None:
            from .devices import default_devices, egl_devices

            devices = default_devices(egl_devices()) if workers > 1 else [None]
        result = BatchResult(views=len(jobs) * len(views))
        order = {job.name: job.index for job in jobs}
        start = time.perf_counter()

        def on_record(record: dict) -> None:
            result.records.append(record)
            result.rendered += record["rendered"]
            old = previous.get(record["output"])
            if not (
                record["status"] == "ok"
                and record["rendered"] == 0
                and old is not None
                and old.get("status") == "ok"
            ):
                append_manifest(manifest, record)  # a model skipped whole keeps its earlier line

        bar = _Progress(result.views, quiet)
        try:
            if engine == "ray":
                from .ray_engine import run_ray

                run_ray(
                    jobs,
                    views,
                    options,
                    out,
                    on_record,
                    bar,
                    workers=workers,
                    address=ray_address,
                    gather=gather,
                    model_timeout=model_timeout,
                )
            else:
                run_local(
                    jobs,
                    views,
                    options,
                    out,
                    on_record,
                    bar,
                    workers=workers,
                    devices=devices,
                    renderer=renderer,
                    model_timeout=model_timeout,
                )
        finally:
            bar.close()
            result.seconds = time.perf_counter() - start
        final = read_manifest(manifest)
        write_manifest(manifest, sorted(final.values(), key=lambda r: order.get(r["output"], 1 << 62)))
        result.records.sort(key=lambda r: order[r["output"]])
        return result
