"""Worker processes of the local batch engine: start, feed, time-limit and stop them.

Each worker is a fresh interpreter (multiprocessing's spawn: no GL state inherited from a
fork) holding one Renderer, fed one model at a time over a pipe of its own, so that the
parent always knows which model each worker has and can stop one worker (a model over
`--model-timeout`, a worker that died) without disturbing the others.

Workers never outlive the batch: a worker stops like on Ctrl-C when it gets SIGTERM, and when
its parent dies, however it dies (SIGKILL included). On Linux the kernel sends the worker
SIGTERM when its parent exits (``prctl(PR_SET_PDEATHSIG)``); everywhere, a thread of the
worker watches the pipe multiprocessing keeps to the parent (it reaches end of file when the
parent dies) and does the same; a worker still busy two seconds later (inside a long draw)
exits at once. So nothing keeps rendering unrecorded, and nothing keeps the parent's stdout
and stderr open after it is gone.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable

from ..errors import GlphongError
from ..renderer import Renderer
from .engine import BatchOptions, ModelJob, _error_text, model_record, open_renderer, render_model
from .views import View

#: Seconds a worker whose parent died may take to finish the files it is writing.
ORPHAN_GRACE = 2.0
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _stop(signum, frame) -> None:
    """SIGTERM in a worker: stop as on Ctrl-C (files being written are finished), once."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


def die_with_parent(parent_pid: int) -> None:
    """Make this process stop when process `parent_pid` (its parent) dies: SIGTERM from the
    kernel on Linux, and on every system a thread watching multiprocessing's pipe to the
    parent (`_watch_parent`)."""
    signal.signal(signal.SIGTERM, _stop)
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(128 + signal.SIGTERM)
    import multiprocessing

    parent = multiprocessing.parent_process()
    sentinel = getattr(parent, "sentinel", None)
    threading.Thread(target=_watch_parent, args=(sentinel, parent_pid), daemon=True).start()


def _watch_parent(sentinel, parent_pid: int) -> None:
    if sentinel is not None:
        from multiprocessing.connection import wait

        wait([sentinel])  # end of file: the parent is gone
    else:  # pragma: no cover - a process not started by multiprocessing
        while os.getppid() == parent_pid:
            time.sleep(0.5)
    with contextlib.suppress(OSError):
        os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(ORPHAN_GRACE)
    os._exit(128 + signal.SIGTERM)


def worker_main(
    device: int | None, options, views: Sequence[View], out_dir: str, conn, parent_pid: int
) -> None:
    """A worker process: one Renderer; models from `conn` until None; messages back on
    `conn`: ("ready", None) once the renderer is open, ("progress", n), ("record", dict),
    ("fatal", text) where the renderer cannot be opened."""
    die_with_parent(parent_pid)
    from tqdm import tqdm

    # The CPU renderer's progress bars lock a named semaphore shared between processes,
    # which a worker stopped by SIGKILL (--model-timeout) would leave behind; one process
    # needs no more than a thread lock.
    tqdm.set_lock(threading.RLock())

    try:
        try:
            renderer = open_renderer(options, device)
        except Exception as exc:
            conn.send(("fatal", _error_text(exc)))
            return
        with renderer, ThreadPoolExecutor(options.encode_threads) as pool:
            conn.send(("ready", None))
            while True:
                job = conn.recv()
                if job is None:
                    return
                record = render_model(
                    job,
                    views,
                    options,
                    renderer,
                    pool,
                    out_dir=Path(out_dir),
                    progress=lambda n: conn.send(("progress", n)) if n else None,
                )
                conn.send(("record", record))
    except (KeyboardInterrupt, EOFError, BrokenPipeError, ConnectionResetError):
        return  # stopped, or the parent is gone


class _Worker:
    """The parent's side of one worker process: its pipe, and the model it is on since when."""

    def __init__(self, ctx, device, options, views, out_dir: str):
        self.device = device
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(
            target=worker_main, args=(device, options, views, out_dir, child, os.getpid()), daemon=True
        )
        self.proc.start()
        child.close()
        self.job: Any = None
        self.started = 0.0
        self.seen = 0  # views reported for the current model
        self.ready = False
        self.finished = False

    def send(self, job) -> None:
        self.job, self.started, self.seen = job, time.monotonic(), 0
        self.conn.send(job)

    def stop(self) -> None:
        """Kill the process (it is stuck or gone) and close the pipe."""
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(timeout=5)
        self.conn.close()


def run_processes(
    jobs,
    views: Sequence[View],
    options,
    out_dir: Path,
    on_record: Callable[[dict], None],
    progress: Callable[[int], None],
    workers: int,
    devices: Sequence[int | None],
    model_timeout: float | None = None,
) -> None:
    """Render `jobs` on `workers` processes over `devices`; `on_record` gets each model's
    record as it finishes. A model over `model_timeout` seconds, or whose worker dies, is
    recorded as failed and its worker replaced; the other models go on."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    from .devices import worker_devices
    from .writing import remove_stale_temporaries

    ctx = mp.get_context("spawn")
    views = list(views)
    queue = deque(jobs)
    n_views = len(views)
    pool = [
        _Worker(ctx, dev, options, views, str(out_dir))
        for dev in worker_devices(min(workers, len(jobs)), list(devices))
    ]
    done = 0

    def feed(w: _Worker) -> None:
        if queue:
            w.send(queue.popleft())
        else:
            w.job, w.finished = None, True
            with contextlib.suppress(OSError):
                w.conn.send(None)

    def fail(w: _Worker, error: str) -> None:
        """Record `w`'s model as failed, stop `w`, and start a worker in its place."""
        nonlocal done
        job, seconds = w.job, time.monotonic() - w.started
        w.stop()
        pool.remove(w)
        remove_stale_temporaries(out_dir / job.name)  # what the stopped worker was writing
        record = model_record(job, n_views, error)
        record["seconds"] = round(seconds, 3)
        progress(n_views - w.seen)
        done += 1
        on_record(record)
        if queue:
            pool.append(_Worker(ctx, w.device, options, views, str(out_dir)))

    def receive(w: _Worker) -> bool:
        """Handle one message of `w`; False where its pipe is closed (the process exited)."""
        nonlocal done
        try:
            kind, value = w.conn.recv()
        except (EOFError, OSError):
            return False
        if kind == "fatal":
            raise GlphongError(f"batch: a worker could not start: {value}")
        if kind == "ready":
            w.ready = True
        elif kind == "progress":
            w.seen += value
            progress(value)
        elif kind == "record":
            w.job = None
            done += 1
            on_record(value)
        return True

    def exited(w: _Worker) -> None:
        while w.conn.poll() and receive(w):  # what it said before it exited
            pass
        w.proc.join(timeout=5)
        code = w.proc.exitcode
        if w.job is not None:
            fail(w, f"its worker process exited (exit code {code}) while rendering it")
        elif not w.ready:
            raise GlphongError(f"batch: a worker process exited before it was ready (exit code {code})")
        else:
            w.stop()
            pool.remove(w)
            if queue and not w.finished:
                pool.append(_Worker(ctx, w.device, options, views, str(out_dir)))

    try:
        while done < len(jobs):
            now = time.monotonic()
            wait_s = 0.5
            if model_timeout is not None:
                for w in [w for w in pool if w.job is not None and now - w.started > model_timeout]:
                    fail(w, f"timed out after {model_timeout:g} s (--model-timeout); its worker was replaced")
                left = [w.started + model_timeout - now for w in pool if w.job is not None]
                wait_s = max(0.01, min([wait_s, *left]))
                if done == len(jobs):
                    break
            if not pool:
                raise GlphongError(f"batch: no worker processes left with {done} of {len(jobs)} models done")
            handles: dict = {}
            for w in pool:
                handles[w.conn] = w
                handles[w.proc.sentinel] = w
            for handle in wait(list(handles), timeout=wait_s):
                w = handles[handle]
                if w not in pool:
                    continue  # stopped already (its pipe and its process both reported)
                if handle is w.conn and receive(w):
                    if w.ready and w.job is None and not w.finished:
                        feed(w)
                else:
                    exited(w)
        for w in pool:
            if not w.finished:
                feed(w)
        for w in pool:
            w.proc.join(timeout=5)
    except BaseException:
        _stop_workers(pool)
        raise
    finally:
        for w in pool:
            w.conn.close()


def _stop_workers(pool: list[_Worker]) -> None:
    """Ctrl-C or SIGTERM reaches the workers too where it was sent to the process group;
    tell them in case it was not, and give them a moment to finish the file each is writing."""
    for w in pool:
        if w.proc.is_alive() and w.proc.pid is not None:
            with contextlib.suppress(OSError):
                os.kill(w.proc.pid, signal.SIGINT)
    deadline = time.monotonic() + 0.8
    for w in pool:
        w.proc.join(timeout=max(0.0, deadline - time.monotonic()))
    for w in pool:
        if w.proc.is_alive():
            w.proc.kill()
            w.proc.join(timeout=1)


def run_local(
    jobs: Sequence[ModelJob],
    views: Sequence[View],
    options: BatchOptions,
    out_dir: Path,
    on_record: Callable[[dict], None],
    progress: Callable[[int], None],
    workers: int = 1,
    devices: Sequence[int | None] = (None,),
    renderer: Renderer | None = None,
    model_timeout: float | None = None,
) -> None:
    """Render `jobs` here (workers == 1, on `renderer` if given) or on `workers` processes
    (always where `model_timeout`, seconds a model may take, is given: a model over it is
    stopped with its process); `on_record` gets each model's record as it finishes (in the
    order they finish)."""
    if renderer is not None or (model_timeout is None and (workers <= 1 or len(jobs) <= 1)):
        own = renderer is None
        r = open_renderer(options, devices[0] if devices else None) if renderer is None else renderer
        try:
            with ThreadPoolExecutor(options.encode_threads, thread_name_prefix="glphong-encode") as pool:
                for job in jobs:
                    on_record(render_model(job, views, options, r, pool, out_dir=out_dir, progress=progress))
        finally:
            if own:
                r.close()
        return
    run_processes(jobs, views, options, out_dir, on_record, progress, workers, devices, model_timeout)
