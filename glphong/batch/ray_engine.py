"""The Ray engine: the same batch on a Ray cluster (``pip install 'glphong[ray]'``).

One actor per worker holds a warm `Renderer` (``num_gpus=1`` each where the cluster has GPUs:
Ray gives the actor its GPU through CUDA_VISIBLE_DEVICES, and `devices.resolve_device` finds
the EGL device that is that GPU; ``num_cpus=1`` otherwise). Models are tasks, handed to the
next free actor. The actors write each model's files to the output folder themselves, which
on a real cluster must be a file system every node shares; with ``gather`` they send the
encoded files back and this process writes them instead. In a Ray session the caller
started (``ray.init`` before the run), the actors stay up, renderers warm, for the next run.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable

from ..errors import GlphongError, GlphongWarning
from .channels import frame_complete
from .engine import BatchOptions, ModelJob, model_done, model_record, open_renderer, render_model
from .folders import inside, model_folder
from .views import View
from .writing import remove_stale_temporaries, write_atomic

INSTALL_HINT = "pip install 'glphong[ray]' (or pip install ray)"


class BatchActor:
    """A Ray actor's state: one Renderer (made on first use, on the thread that uses it) and
    the encoding threads, kept warm across the models, and the runs, it is given."""

    def __init__(self, backend: str, samples: int, shader_dir: str | None):
        self.key = (backend, samples, shader_dir)
        self.renderer: Any = None
        self.thread: int | None = None
        self.pools: dict = {}

    def _renderer(self, options: BatchOptions):
        # A GL context is current on one thread: make it on the thread Ray runs tasks on.
        if self.renderer is None or self.thread != threading.get_ident():
            self.renderer = open_renderer(options)
            self.thread = threading.get_ident()
        return self.renderer

    def _pool(self, threads: int) -> ThreadPoolExecutor:
        if threads not in self.pools:
            self.pools[threads] = ThreadPoolExecutor(threads, thread_name_prefix="glphong-encode")
        return self.pools[threads]

    def render(
        self,
        job: ModelJob,
        views: list,
        options: BatchOptions,
        out_dir: str,
        todo: list | None = None,
        gather: bool = False,
    ):
        """(the model's manifest record, {relative path: bytes} of its files when `gather`)."""
        try:
            renderer = self._renderer(options)
        except Exception as exc:
            return (
                model_record(job, len(views), f"worker could not start: {exc}"),
                None,
            )
        pool = self._pool(options.encode_threads)
        if not gather:
            return render_model(job, views, options, renderer, pool, out_dir=Path(out_dir), todo=todo), None
        files: dict = {}
        record = render_model(job, views, options, renderer, pool, write=files.__setitem__, todo=todo)
        return record, files


def _import_ray():
    try:
        import ray
    except ImportError:
        raise GlphongError(f"engine (--engine ray): Ray is not installed; {INSTALL_HINT}") from None
    return ray


#: Actors kept warm between runs in a Ray session this process did not start itself:
#: {"session": id of the Ray session, "key": (backend, samples, shader_dir, resources), "actors": [...]}.
_warm: dict = {}


def _actors(ray, count: int, options: BatchOptions, resources: dict) -> list:
    """`count` actors for `options`: the warm ones of an earlier run where they fit, more if needed."""
    key = (options.backend, options.samples, options.shader_dir, tuple(sorted(resources.items())))
    context = ray.get_runtime_context()
    # A Ray started again in this process numbers its jobs from 1 again: its node is new.
    session = (context.get_node_id(), context.get_job_id())
    if _warm.get("session") != session or _warm.get("key") != key:
        _drop_warm(ray)
        _warm.update(session=session, key=key, actors=[])
    while len(_warm["actors"]) < count:
        _warm["actors"].append(_new_actor(ray, options, resources))
    return _warm["actors"][:count]


def _new_actor(ray, options: BatchOptions, resources: dict):
    return ray.remote(**resources)(BatchActor).remote(options.backend, options.samples, options.shader_dir)


def _drop_warm(ray) -> None:
    for actor in _warm.get("actors", ()):
        with contextlib.suppress(Exception):
            ray.kill(actor)
    _warm.clear()


def run_ray(
    jobs: Sequence[ModelJob],
    views: Sequence[View],
    options: BatchOptions,
    out_dir: Path,
    on_record: Callable[[dict], None],
    progress: Callable[[int], None],
    *,
    workers: int = 1,
    address: str | None = None,
    gather: bool = False,
    model_timeout: float | None = None,
) -> None:
    """Render `jobs` on Ray: `address` a cluster to join ("auto": the running one), else a
    Ray already started in this process, else a local one started (and stopped) here. At
    most `workers` actors (and no more than the cluster's GPUs where it has any). In a Ray
    session the caller started, the actors stay warm for the next run.

    An actor that dies (its process killed) is reported once (a `GlphongWarning`) and its
    model handed to another actor (once: a model whose actor dies twice is recorded as
    failed); a new actor takes the dead one's place. A model over `model_timeout` seconds is
    recorded as failed and its actor replaced."""
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
        started = True
    finished = False
    try:
        gpus = int(ray.cluster_resources().get("GPU", 0))
        count = max(1, min(workers, len(jobs), gpus if gpus else workers))
        resources = {"num_gpus": 1} if gpus else {"num_cpus": 1}
        actors = list(_actors(ray, count, options, resources))
        views_ref = ray.put(list(views))  # once in the object store, not once per task
        out = str(out_dir)
        queue = list(jobs)[::-1]
        running: dict = {}  # task: (actor, job, start time)
        requeued: set = set()  # models whose actor died under them once
        replacements = count  # new actors this run may start for lost ones

        def submit(actor) -> None:
            while queue:
                job = queue.pop()
                todo = None
                if gather and options.resume:  # the driver holds the files: it decides what is left
                    folder = model_folder(out_dir, job.name)
                    remove_stale_temporaries(folder)
                    if model_done(folder, len(views), options):
                        progress(len(views))
                        on_record(model_record(job, len(views)))
                        continue
                    todo = [
                        i
                        for i in range(len(views))
                        if not frame_complete(folder, i, options.outputs, options.depth_format)
                    ]
                task = actor.render.remote(job, views_ref, options, out, todo, gather)
                running[task] = (actor, job, time.monotonic())
                return

        def lose(actor) -> Any:
            """Forget `actor` (dead or killed); a new actor in its place, or None."""
            nonlocal replacements
            actors.remove(actor)
            with contextlib.suppress(ValueError):
                _warm.get("actors", []).remove(actor)
            if not (queue and replacements):
                return None
            replacements -= 1
            new = _new_actor(ray, options, resources)
            actors.append(new)
            _warm.setdefault("actors", []).append(new)
            return new

        for actor in actors:
            submit(actor)
        while running:
            wait_s = None
            if model_timeout is not None:
                now = time.monotonic()
                wait_s = max(0.01, min(start + model_timeout - now for _, _, start in running.values()))
            ready, _ = ray.wait(list(running), num_returns=1, timeout=wait_s)
            if not ready:
                now = time.monotonic()
                for task, (actor, job, start) in list(running.items()):
                    if now - start > model_timeout:
                        del running[task]
                        ray.kill(actor)
                        if not gather:  # what the actor was writing, once it is gone
                            ray.wait([task], timeout=5)
                            remove_stale_temporaries(model_folder(out_dir, job.name))
                        record = model_record(
                            job,
                            len(views),
                            f"timed out after {model_timeout:g} s (--model-timeout); its worker was replaced",
                        )
                        record["seconds"] = round(now - start, 3)
                        progress(len(views))
                        on_record(record)
                        new = lose(actor)
                        if new is not None:
                            submit(new)
                continue
            actor, job, _ = running.pop(ready[0])
            try:
                record, files = ray.get(ready[0])
            except ray.exceptions.RayActorError as exc:
                # The actor's process died (killed, out of memory): its model goes to another.
                warnings.warn(
                    f"glphong batch: a Ray worker died ({type(exc).__name__}) while rendering "
                    f"{job.path}; its model goes to another worker",
                    GlphongWarning,
                    stacklevel=2,
                )
                if job.index not in requeued:
                    requeued.add(job.index)
                    queue.append(job)
                else:
                    progress(len(views))
                    on_record(model_record(job, len(views), "its Ray worker died twice while rendering it"))
                lose(actor)  # after the model is queued again: the last actor gets a successor too
                busy = {a for a, _, _ in running.values()}
                for idle in [a for a in actors if a not in busy]:
                    submit(idle)
                if not running and queue:
                    raise GlphongError(
                        f"batch: every Ray worker died, {len(queue)} models left (see the manifest)"
                    ) from None
                continue
            except ray.exceptions.RayError as exc:
                record, files = (
                    model_record(job, len(views), f"Ray worker failed: {type(exc).__name__}: {exc}"),
                    None,
                )
            if files:
                folder = model_folder(out_dir, job.name)
                for rel, data in files.items():
                    path = folder / rel
                    if not inside(folder, path):
                        raise GlphongError(f"batch: a Ray worker sent a file outside {folder}: {rel!r}")
                    path.parent.mkdir(parents=True, exist_ok=True)
                    write_atomic(path, data)
            progress(len(views))
            on_record(record)
            submit(actor)
        finished = True
    finally:
        if started or not finished:  # stopped midway (Ctrl-C, an error): the actors' state is unknown
            _drop_warm(ray)
        if started:
            ray.shutdown()
