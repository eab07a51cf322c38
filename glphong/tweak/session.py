"""A tweak session: the one state every page shows and edits (scene, mode, uniforms, shader
sources), and the render thread that draws it through a renderer in a child process.

The WebSocket side calls `TweakSession.handle` with validated messages; that updates the one
state under a lock, tells the other pages, and wakes the render thread. The render thread
always renders the newest state, so a burst of slider moves costs one frame, not a queue of
stale ones. It never holds the GL context itself: `worker.RenderWorker` compiles and draws in
a child process under a time and a memory limit, so a shader cannot stall or crash the server.
Edited sources go to a per-session folder, the child's ``shader_dir`` (`sources.SourceSets`:
a set that does not compile or overruns a limit is reported, and the mode's last good set, one
that compiled and drew a frame, stays active). The page's view of the scene is `state`'s.
"""

from __future__ import annotations

import contextlib
import itertools
import shutil
import tempfile
import threading
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Callable, NamedTuple, Optional

from ..errors import BackendUnavailable, GlphongError, ShaderError
from ..scene import Scene
from .protocol import FRAME_UNIFORMS, MAX_LIGHTS, MAX_MODES, MAX_SOURCE_BYTES, ProtocolError, check_new_mode
from .sources import (
    STAGE_SUFFIXES,
    SUPPORTED_UNIFORM_TYPES,
    SourceSets,
    coerce_uniforms,
    copied_stages,
    describe_error,
    initial_sources,
    keep_uniforms,
    limit_error,
    mode_files,
    program_key,
    uniform_report,
)
from .state import (
    PageClock,
    apply_set,
    camera_state,
    map_thumbnail,
    object_list,
    page_lights,
    scene_ranges,
    scene_state,
)
from .worker import (
    DEFAULT_MEMORY_LIMIT,
    DEFAULT_TIMEOUT,
    JPEG_QUALITY,
    LimitExceeded,
    RenderWorker,
    what_failed,
)

#: Seconds between frames while u_time plays (and the program uses it).
ANIMATION_PERIOD = 1 / 30

#: Deliver(event, payload): called on the render thread; payload is the image for frames.
Deliver = Callable[[dict, Optional[bytes]], None]


class TweakSession:
    """The one state of a tweak session, shared by every page, and the render thread that
    draws it through a `RenderWorker` (the GL context lives in a child process).

    scene: the starting scene (of any number of objects; the page's sliders move world lights,
    so camera-fixed ones are placed in the world by `page_lights`); shading: the
    starting mode; backend: "auto", "egl" or "osmesa" (the page edits GLSL, so the CPU renderer
    cannot serve it); shader_dir: a folder whose files replace or add to the built-in sources
    the page starts from; frame_timeout: seconds each compile and each frame may take;
    memory_limit: bytes the renderer process may grow by. Call `start()` (raises if no GL
    backend starts) and `close()`.
    """

    def __init__(
        self,
        scene: Scene,
        shading: str = "phong",
        *,
        backend: str = "auto",
        shader_dir: str | Path | None = None,
        jpeg_quality: int = JPEG_QUALITY,
        frame_timeout: float = DEFAULT_TIMEOUT,
        memory_limit: int = DEFAULT_MEMORY_LIMIT,
    ):
        if backend == "cpu":
            raise BackendUnavailable(
                "tweak: the page edits GLSL programs, so it needs an OpenGL backend (egl or osmesa), not cpu"
            )
        self.backend = backend
        self.jpeg_quality = jpeg_quality
        scene = page_lights(scene)
        self.initial_scene = scene
        self.frame_timeout = float(frame_timeout)
        self.memory_limit = int(memory_limit)
        self._folder = Path(tempfile.mkdtemp(prefix="glphong-tweak-"))
        try:
            self._sets = SourceSets(self._folder, initial_sources(shader_dir))
        except BaseException:
            shutil.rmtree(self._folder, ignore_errors=True)
            raise
        self._cond = threading.Condition()
        # The one state (guarded by _cond): what every page shows and edits.
        self._scene = scene
        self._shading = shading
        self._selected = 0  # the object whose material the sliders show
        self._uniforms: dict[str, object] = {}
        self._pending = dict(self._sets.initial)  # the sources as edited
        self._sources_version = 0
        self._clock = PageClock()
        self._mouse = (0.0, 0.0)
        self._acks: dict[int, int | None] = {}
        self._state_dirty = True
        self._image_requests: list[tuple[str, Future]] = []
        self._closing = False
        #: Why the render thread ended (set by it, under _cond); requests then fail at once.
        self._stopped: str | None = None
        self._clients: dict[int, Deliver] = {}
        self._client_ids = itertools.count(1)
        self._tried_key: tuple | None = None
        self._error: dict | None = None
        self._uniform_info: dict = {"uniforms": [], "unused": [], "warnings": [], "frame_uniforms": []}
        self._uniform_types: dict[str, str] = {}
        self._builtin_used: set = set()
        self.shadings: list[str] = []
        self.backend_name = backend
        self.max_lights = MAX_LIGHTS
        self.frames = 0
        self.last_frame: dict | None = None
        self.worker = RenderWorker(
            self._folder,
            backend=backend,
            timeout=self.frame_timeout,
            memory_limit=self.memory_limit,
            jpeg_quality=jpeg_quality,
        )
        self._ready = threading.Event()
        self._startup_error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="glphong-tweak-render", daemon=True)

    # -- lifetime --------------------------------------------------------------------------------

    def start(self) -> TweakSession:
        """Start the render thread and the renderer process; raise what stopped them."""
        self._thread.start()
        self._ready.wait()
        if self._startup_error is not None:
            self._thread.join()
            self.worker.close()
            shutil.rmtree(self._folder, ignore_errors=True)
            raise self._startup_error
        return self

    def close(self) -> None:
        """Stop the render thread, kill the renderer process, delete the session's folder."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self.worker.close()  # a frame in progress ends now, not when the driver is done
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=5)
        shutil.rmtree(self._folder, ignore_errors=True)

    def __enter__(self) -> TweakSession:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def folder(self) -> Path:
        """The per-session folder of the active shader sources (the renderer's shader_dir)."""
        return self._folder

    # -- clients ---------------------------------------------------------------------------------

    def connect(self, deliver: Deliver) -> int:
        """Register a page; `deliver` gets its frames, compile results and the changes other
        pages make. Returns its id."""
        with self._cond:
            cid = next(self._client_ids)
            self._clients[cid] = deliver
            self._acks[cid] = None
            self._state_dirty = True  # a new page needs a first frame
            self._cond.notify_all()
        return cid

    def disconnect(self, cid: int) -> None:
        with self._cond:
            self._clients.pop(cid, None)
            self._acks.pop(cid, None)

    def init_message(self) -> dict:
        """Everything a page needs to build its controls: state, sources, tabs, ranges."""
        with self._cond:
            state = self._state_locked()
            objects = object_list(self._scene)
            sources = dict(self._pending)
            error = self._error
            info = dict(self._uniform_info)
            shadings = list(self.shadings)
        return {
            "type": "init",
            "state": state,
            "initial_camera": camera_state(self.initial_scene.camera),
            "sources": sources,
            "files": {mode: mode_files(sources, mode) for mode in shadings},
            "shadings": shadings,
            "ranges": scene_ranges(self.initial_scene),
            "objects": objects,
            "limits": {
                "max_lights": self.max_lights,
                "max_source_bytes": MAX_SOURCE_BYTES,
                "max_modes": MAX_MODES,
                "frame_timeout": self.frame_timeout,
                "memory_limit": self.memory_limit,
            },
            "error": error,
            **info,
        }

    def state_message(self) -> dict:
        """The one state now, as the ``state`` message that tells a page of a change."""
        with self._cond:
            return {"type": "state", "state": self._state_locked()}

    def _state_locked(self) -> dict:
        state = scene_state(self._scene, self._shading, self._uniforms, self._selected)
        state["time"] = {"playing": self._clock.playing, "value": self._clock.now()}
        state["mouse"] = list(self._mouse)
        return state

    def handle(self, cid: int, msg: dict) -> dict | None:
        """Apply one validated message (`protocol.parse_message`) from page `cid` to the one
        state and tell the other pages; returns an immediate reply or None; raises
        `ProtocolError` for a value the scene refuses."""
        seq = msg.get("seq")
        kind = msg["type"]
        if kind == "ping":
            return {"type": "pong", "seq": seq, "frames": self.frames}
        news: list[tuple[dict, bool]] = []  # (event, to the sender too)
        with self._cond:
            if kind == "source":
                name = msg["file"]
                if name not in self._pending:
                    raise ProtocolError(
                        f"file: {name!r} is not one of this session's shader files "
                        f"({', '.join(sorted(self._pending))})",
                        seq,
                    )
                if self._pending[name] != msg["text"]:
                    self._pending[name] = msg["text"]
                    self._sources_version += 1
                    news.append(({"type": "source", "file": name, "text": msg["text"]}, False))
            elif kind == "new_mode":
                news.append((self._new_mode(msg, seq), True))
                news.append(({"type": "state", "state": self._state_locked()}, True))
                self._state_dirty = True
            else:
                scene, shading, selected = apply_set(
                    self._scene, self._shading, self._selected, self.shadings, self.max_lights, msg
                )
                self._scene, self._shading, self._selected = scene, shading, selected
                keep_uniforms(self._uniforms, msg.get("uniforms", {}), self._uniform_types)
                if "playing" in msg:
                    self._clock.play(msg["playing"])
                if "time" in msg:
                    self._clock.set(msg["time"])
                if "mouse" in msg:
                    self._mouse = msg["mouse"]
                self._state_dirty = True
                news.append(({"type": "state", "state": self._state_locked()}, False))
            if cid in self._acks and seq is not None:
                self._acks[cid] = seq
            self._cond.notify_all()
        for event, to_sender in news:
            self._broadcast(event, None, {cid: seq}, skip=None if to_sender else cid)
        return None

    def _new_mode(self, msg: dict, seq) -> dict:
        """A copy of mode msg["from"] named msg["name"] (under _cond); the event telling pages."""
        name, source = msg["name"], msg["from"]
        check_new_mode(name, source, self.shadings, seq)
        files = copied_stages(self._pending, source, name)
        if any(f in self._pending for f in files) or not any(f.endswith(".frag") for f in files):
            raise ProtocolError(f"name: {name!r} would replace files this session has", seq)
        self._pending.update(files)
        self._sets.add_copy(source, name, files)
        self.shadings = sorted(self.shadings + [name])
        self._shading = name
        self._sources_version += 1
        return {
            "type": "modes",
            "shadings": list(self.shadings),
            "files": {m: mode_files(self._pending, m) for m in self.shadings},
            "sources": files,
        }

    def request_image(self, fmt: str = "png") -> Future:
        """A Future of the current state rendered and encoded as "png" or "jpeg" bytes; it
        fails with the `ShaderError` or `GlphongError` that stopped the frame."""
        fut: Future = Future()
        with self._cond:
            if self._closing or self._stopped is not None:
                fut.set_exception(
                    GlphongError(
                        "tweak: the session is closed" if self._closing else f"tweak: {self._stopped}"
                    )
                )
                return fut
            self._image_requests.append((fmt, fut))
            self._cond.notify_all()
        return fut

    def snapshot(self) -> tuple[Scene, str, dict[str, str], dict]:
        """(scene, shading, the good sources, custom uniform values) now: the shown mode's
        last good set, with each other mode's own stage files from its own last good set."""
        with self._cond:
            shading = self._shading
            sources = self._sets.good(shading)
            for mode, good in self._sets.all_good().items():
                for suffix in STAGE_SUFFIXES:
                    if mode != shading and mode + suffix in good:
                        sources[mode + suffix] = good[mode + suffix]
            for name, text in self._pending.items():  # files of a mode never drawn: as edited
                sources.setdefault(name, text)
            uniforms = dict(self._uniforms)
            for name in ("u_time", "u_resolution", "u_mouse"):
                uniforms.pop(name, None)
            return self._scene, shading, sources, uniforms

    def map_png(self, index: int, name: str) -> bytes:
        """A PNG thumbnail of map `name` of object `index`'s material (`state.map_thumbnail`)."""
        with self._cond:
            scene = self._scene
        return map_thumbnail(scene, index, name)

    def good_sources(self, shading: str) -> dict[str, str]:
        """The last good sources of mode `shading` (the starting ones until one drew)."""
        return self._sets.good(shading)

    # -- the render thread -----------------------------------------------------------------------

    def _run(self) -> None:
        try:
            try:
                info = self.worker.start()
            except BackendUnavailable as exc:
                raise BackendUnavailable(
                    f"tweak: {exc} (the page edits GLSL, so the CPU renderer cannot serve it)"
                ) from None
            self.shadings = list(info["shadings"])
            self.backend_name = info["backend"]
            self.max_lights = min(MAX_LIGHTS, info["max_lights"])
            if self._shading not in self.shadings:
                raise GlphongError(
                    f"shading: expected one of {', '.join(map(repr, self.shadings))}, got {self._shading!r}"
                )
        except BaseException as exc:
            self._startup_error = exc
            self._ready.set()
            return
        requests: list[tuple[str, Future]] = []  # those of the frame being drawn
        stopped = "the session closed"
        try:
            first = True
            while True:
                if not first:
                    self._ready.set()  # started: compiled (or failed to) and drew the first frame
                first = False
                with self._cond:
                    while not (
                        self._state_dirty
                        or self._image_requests
                        or self._closing
                        or self._sources_key() != self._tried_key
                    ):
                        if self._clock.playing and "u_time" in self._builtin_used:
                            if not self._cond.wait(ANIMATION_PERIOD):
                                self._state_dirty = True
                        else:
                            self._cond.wait()
                    if self._closing:
                        break
                    # A request whose caller gave up is dropped; the others can no longer
                    # be cancelled, so only this thread completes them.
                    requests = [
                        (fmt, fut) for fmt, fut in self._image_requests if fut.set_running_or_notify_cancel()
                    ]
                    job = _Job(
                        self._scene,
                        self._shading,
                        self._frame_uniforms(),
                        dict(self._pending),
                        self._sources_key(),
                        dict(self._acks),
                        self._state_dirty,
                        requests,
                    )
                    self._image_requests = []
                    self._state_dirty = False
                try:
                    self._frame(job)
                except Exception as exc:  # a bug, a closed renderer: this frame only
                    if self._closing:
                        break
                    self._frame_failed(exc, job.acks, requests)
        except BaseException as exc:
            stopped = f"the render thread stopped ({what_failed(exc)})"
            raise
        finally:
            self._ready.set()
            with self._cond:
                self._stopped = stopped
                waiting, self._image_requests = self._image_requests, []
                acks = dict(self._acks)
            for fut in [fut for _, fut in requests if not fut.done()] + [
                fut for _, fut in waiting if fut.set_running_or_notify_cancel()
            ]:
                fut.set_exception(GlphongError(f"tweak: {stopped}"))
            if not self._closing:
                self._broadcast({"type": "error", "message": f"tweak: {stopped}"}, None, acks)
            self.worker.close()

    def _frame_uniforms(self) -> dict:
        """The custom uniforms and the built-in u_time, u_resolution, u_mouse (under _cond)."""
        values = dict(self._uniforms)
        cam = self._scene.camera
        values["u_time"] = self._clock.now()
        values["u_resolution"] = (float(cam.width), float(cam.height))
        values["u_mouse"] = tuple(float(v) for v in self._mouse)
        return values

    def _frame_failed(self, exc: Exception, acks, requests: list[tuple[str, Future]]) -> None:
        """Report a frame that failed for a reason not glphong's own, and fail its requests."""
        error = GlphongError(f"tweak: the frame failed ({what_failed(exc)})")
        error.__cause__ = exc
        self._broadcast({"type": "error", "message": str(error)}, None, acks)
        for _, fut in requests:
            if not fut.done():
                fut.set_exception(error)

    def _sources_key(self) -> tuple:
        return (self._sources_version, self._shading, len(self._scene.lights))

    def _frame(self, job: _Job) -> None:
        compile_ms = 0.0
        state_dirty = job.state_dirty
        trial: tuple[tuple, dict[str, str], dict] | None = None  # compiled, not yet drawn
        shading, num_lights = job.shading, len(job.scene.lights)
        if job.key != self._tried_key:
            self._tried_key = job.key
            start = time.perf_counter()
            outcome = self._try_sources(job.sources, shading, num_lights)
            compile_ms = (time.perf_counter() - start) * 1000
            if isinstance(outcome, dict):
                self._report_error(outcome, job.acks)
                if not state_dirty and not job.requests:
                    return  # nothing new to show: the last good image stays up
            else:
                trial = outcome
                state_dirty = True
        if trial is not None:  # the uniforms of the program about to draw, not the last one's
            active = trial[2]
            types = {n: i["type"] for n, i in active.items() if i["type"] in SUPPORTED_UNIFORM_TYPES}
            frame_uniforms = {n for n in FRAME_UNIFORMS if n in active}
        else:
            types, frame_uniforms = self._uniform_types, self._builtin_used
        uniforms = coerce_uniforms(job.uniforms, types)
        uniforms.update({k: job.uniforms[k] for k in frame_uniforms})
        formats = sorted({fmt for fmt, _ in job.requests} | ({"jpeg"} if state_dirty else set()))
        try:
            result = self.worker.render(job.scene, shading, uniforms, formats)
        except LimitExceeded as exc:
            self._overrun(exc, trial, shading, num_lights, job)
            return
        except ShaderError as exc:  # the good sources do not build this mode or light count
            self._sets.restore(shading)
            self._report_error(describe_error(exc, self._folder), job.acks)
            for _, fut in job.requests:
                fut.set_exception(exc)
            return
        except GlphongError as exc:
            self._sets.restore(shading)
            self._broadcast({"type": "error", "message": str(exc)}, None, job.acks)
            for _, fut in job.requests:
                fut.set_exception(exc)
            return
        if trial is not None:  # compiled and drew within the limits: the mode's new good set
            key, sources, active = trial
            self._sets.drew(shading, sources)
            self._report_compiled(shading, sources, active, job.acks)
        images = result["images"]
        for fmt, fut in job.requests:
            fut.set_result(images[fmt])
        if not state_dirty:
            return
        self.frames += 1
        header = {
            "type": "frame",
            "format": "jpeg",
            "width": result["width"],
            "height": result["height"],
            "frame": self.frames,
            "shading": shading,
            "render_ms": round(result["render_ms"], 2),
            "compile_ms": round(compile_ms, 2),
            "encode_ms": round(result["encode_ms"], 2),
        }
        self.last_frame = header
        self._broadcast(header, images["jpeg"], job.acks)

    def _try_sources(self, sources: dict[str, str], shading: str, num_lights: int):
        """Compile `sources` for `shading`: (key, sources, active uniforms) to draw with, or
        the error as {file, line, message, text, ...} with the mode's good set restored."""
        key = program_key(sources, shading, num_lights)
        overran = self._sets.overran(key)
        if overran is not None:  # it overran before: not tried again
            self._sets.restore(shading)
            return overran
        self._sets.write(sources)
        try:
            active = self.worker.compile(shading, num_lights)
        except ShaderError as exc:
            self._sets.restore(shading)
            return describe_error(exc, self._folder)
        except LimitExceeded as exc:
            error = limit_error(exc)
            self._sets.mark_overran(key, error)
            self._sets.restore(shading)
            self._restart()
            return error
        return key, dict(sources), active

    def _overrun(self, exc: LimitExceeded, trial, shading: str, num_lights: int, job: _Job) -> None:
        """A frame overran: the program it drew with is never good again; the renderer is
        restarted with the mode's last good set that did not overrun."""
        error = limit_error(exc)
        if trial is not None:
            self._sets.mark_overran(trial[0], error)
        else:
            self._sets.good_overran(shading, num_lights, error)
            with self._cond:
                self._tried_key = None  # compile the set now good before the next frame
        self._sets.restore(shading)
        self._restart()
        self._report_error(error, job.acks)
        for _, fut in job.requests:
            fut.set_exception(exc)

    def _restart(self) -> None:
        if self._closing:
            return
        with contextlib.suppress(GlphongError):  # else tried again on the next call, which says why
            self.worker.start()

    def _report_error(self, error: dict, acks) -> None:
        with self._cond:
            self._error = error
        self._broadcast({"type": "shader_error", **error}, None, acks)

    def _report_compiled(self, shading: str, sources: dict[str, str], active: dict, acks) -> None:
        report = uniform_report(sources, shading, active)
        with self._cond:
            self._error = None
            self._uniform_info = report
            self._uniform_types = {u["name"]: u["type"] for u in report["uniforms"] if u["supported"]}
            self._builtin_used = set(report["frame_uniforms"])
            self._cond.notify_all()
        event = {"type": "compiled", "shading": shading, **report, "animated": "u_time" in active}
        self._broadcast(event, None, acks)

    def _broadcast(self, event: dict, payload: bytes | None, acks, skip: int | None = None) -> None:
        with self._cond:
            clients = list(self._clients.items())
        for cid, deliver in clients:
            if cid == skip:
                continue
            with contextlib.suppress(Exception):  # a page that went away must not stop the render thread
                deliver({**event, "seq": acks.get(cid)}, payload)


class _Job(NamedTuple):
    scene: Scene
    shading: str
    uniforms: dict
    sources: dict[str, str]
    key: tuple
    acks: dict[int, int | None]
    state_dirty: bool
    requests: list[tuple[str, Future]]
