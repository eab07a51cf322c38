"""A tweak session: the one state every page shows and edits (scene, mode, uniforms, shader
sources), and the render thread that draws it through a renderer in a child process.

The WebSocket side calls `TweakSession.handle` with validated messages; that updates the one
state under a lock, tells the other pages, and wakes the render thread. The render thread
always renders the newest state, so a burst of slider moves costs one frame, not a queue of
stale ones. It never holds the GL context itself: `worker.RenderWorker` compiles and draws in
a child process under a time and a memory limit, so a shader cannot stall or crash the server.
Edited sources are written to a per-session folder that the child's Renderer uses as its
``shader_dir``; a source set that does not compile, or that overruns a limit, is reported and
the mode's last good set stays active, so sliders keep rendering and the last good image stays.
Each mode keeps its own last good set: a set is good once it compiled and drew a frame.
"""

from __future__ import annotations

import contextlib
import itertools
import re
import shutil
import tempfile
import threading
import time
from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, NamedTuple, Optional

import numpy as np

from ..errors import BackendUnavailable, GlphongError, ShaderError
from ..scene import Camera, Material, PointLight, Scene
from .protocol import (
    BUILTIN_UNIFORMS,
    FRAME_UNIFORMS,
    MAX_LIGHTS,
    MAX_MODES,
    MAX_SOURCE_BYTES,
    MAX_UNIFORMS,
    ProtocolError,
)
from .worker import DEFAULT_MEMORY_LIMIT, DEFAULT_TIMEOUT, JPEG_QUALITY, LimitExceeded, RenderWorker, encode  # noqa: F401

#: The material fields of a ``set`` message: they apply to the selected object's material.
MATERIAL_FIELDS = ("ka", "kd", "ks", "shininess", "color")
#: Custom uniform types that get a control on the page.
SUPPORTED_UNIFORM_TYPES = ("float", "int", "bool", "vec3")
SHADER_SUFFIXES = (".glsl", ".vert", ".frag", ".geom")
STAGE_SUFFIXES = (".vert", ".geom", ".frag")
#: Seconds between frames while u_time plays (and the program uses it).
ANIMATION_PERIOD = 1 / 30
#: Earlier good sets kept per mode, to go back to when the good one overruns a limit.
GOOD_HISTORY = 8
#: Programs remembered as having overrun a limit (the oldest forgotten past it).
OVERRAN_KEPT = 64

#: Deliver(event, payload): called on the render thread; payload is the image for frames.
Deliver = Callable[[dict, Optional[bytes]], None]

_DECLARATION = re.compile(
    r"\buniform\s+(?:(?:lowp|mediump|highp)\s+)?(\w+)\s+(\w+)\s*"
    r"(?:\[[^\]]*\])?\s*(?:=\s*([^;]+))?;"
)
_COMMENTS = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)


def initial_sources(shader_dir: str | Path | None = None) -> dict[str, str]:
    """{file name: text} of the built-in programs, with the files of `shader_dir` (if given)
    replacing or adding to them."""
    from ..renderer import builtin_shader_dir

    sources: dict[str, str] = {}
    for folder in [builtin_shader_dir()] + ([Path(shader_dir)] if shader_dir else []):
        for path in sorted(folder.iterdir()):
            if path.is_file() and path.suffix in SHADER_SUFFIXES:
                try:
                    text = path.read_text(encoding="utf-8")
                except UnicodeDecodeError as exc:
                    raise GlphongError(
                        f"{path}: not a text file in UTF-8 (byte {exc.start}: "
                        f"{exc.reason}); the tweak page edits GLSL sources"
                    ) from None
                if len(text.encode("utf-8")) > MAX_SOURCE_BYTES:
                    raise GlphongError(
                        f"{path}: {len(text.encode())} bytes, the tweak page edits "
                        f"sources of at most {MAX_SOURCE_BYTES} bytes"
                    )
                sources[path.name] = text
    return sources


def mode_files(sources: dict[str, str], shading: str) -> list[str]:
    """The editor tabs of a shading mode: the lighting include, then its stages in order."""
    files = ["lighting.glsl"] if "lighting.glsl" in sources else []
    return files + [shading + s for s in STAGE_SUFFIXES if shading + s in sources]


def declared_uniforms(texts: Sequence[str]) -> dict[str, dict]:
    """Uniforms declared in GLSL `texts` (comments ignored): name -> {"type", "default"}, where
    default is the initialiser's value when it is a plain literal, else None."""
    out: dict[str, dict] = {}
    for text in texts:
        for gtype, name, init in _DECLARATION.findall(_COMMENTS.sub(" ", text)):
            out.setdefault(name, {"type": gtype, "default": _literal(gtype, init)})
    return out


def _literal(gtype: str, text: str):
    text = text.strip()
    if not text:
        return None
    try:
        if gtype == "bool":
            return {"true": True, "false": False}.get(text)
        if gtype in ("float", "int"):
            return float(text.rstrip("fF"))
        if gtype == "vec3":
            m = re.fullmatch(r"vec3\s*\(([^)]*)\)", text)
            if m:
                parts = [float(p.strip().rstrip("fF")) for p in m.group(1).split(",")]
                if len(parts) == 1:
                    parts *= 3
                if len(parts) == 3:
                    return parts
    except ValueError:
        pass
    return None


def _coerce_uniforms(values: dict, types: dict[str, str]) -> dict:
    """The page's uniform values that fit the current program's declarations (by type)."""
    out = {}
    for name, value in values.items():
        gtype = types.get(name)
        vector = isinstance(value, tuple)
        if gtype == "vec3" and vector:
            out[name] = value
        elif gtype == "bool" and not vector:
            out[name] = bool(value)
        elif gtype == "int" and not vector:
            out[name] = int(round(float(value)))
        elif gtype == "float" and not vector:
            out[name] = float(value)
    return out


def value_range(values: Sequence[float], floor: float = 1.0) -> tuple[float, float]:
    """[0, hi] covering `values` twice over, at least [0, floor]."""
    return 0.0, float(max(floor, 2.0 * max([abs(float(v)) for v in values] or [0.0])))


class TweakSession:
    """The one state of a tweak session, shared by every page, and the render thread that
    draws it through a `RenderWorker` (the GL context lives in a child process).

    scene: the starting scene (of any number of objects; the page's sliders move world point
    lights, so a scene lit otherwise gets the world rig of `page_lights`); shading: the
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
            self._initial = initial_sources(shader_dir)
            for name, text in self._initial.items():
                (self._folder / name).write_text(text, encoding="utf-8")
        except BaseException:
            shutil.rmtree(self._folder, ignore_errors=True)
            raise
        self._on_disk = dict(self._initial)
        self._cond = threading.Condition()
        # The one state (guarded by _cond): what every page shows and edits.
        self._scene = scene
        self._shading = shading
        self._selected = 0  # the object whose material the sliders show
        self._uniforms: dict[str, object] = {}
        self._pending = dict(self._initial)  # the sources as edited
        self._sources_version = 0
        self._playing = False
        self._time_base = 0.0
        self._time_start = time.monotonic()
        self._mouse = (0.0, 0.0)
        self._acks: dict[int, int | None] = {}
        self._state_dirty = True
        self._image_requests: list[tuple[str, Future]] = []
        self._closing = False
        #: Why the render thread ended (set by it, under _cond); requests then fail at once.
        self._stopped: str | None = None
        # Each mode's last good sources: compiled and drew a frame within the limits.
        self._good: dict[str, dict[str, str]] = {}
        self._history: dict[str, list[dict[str, str]]] = {}
        #: Programs (mode, lights, their files' texts) that overran a limit: never retried.
        self._overran: dict[tuple, dict] = {}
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

    def _state_locked(self) -> dict:
        state = scene_state(self._scene, self._shading, self._uniforms, self._selected)
        state["time"] = {"playing": self._playing, "value": self._time_now()}
        state["mouse"] = list(self._mouse)
        return state

    def _time_now(self) -> float:
        return self._time_base + (time.monotonic() - self._time_start if self._playing else 0.0)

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
                scene, shading, selected = self._apply_set(msg, seq)
                self._scene, self._shading, self._selected = scene, shading, selected
                self._keep_uniforms(msg.get("uniforms", {}))
                if "playing" in msg and msg["playing"] != self._playing:
                    self._time_base = self._time_now()
                    self._time_start = time.monotonic()
                    self._playing = msg["playing"]
                if "time" in msg:
                    self._time_base, self._time_start = msg["time"], time.monotonic()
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
        if source not in self.shadings:
            raise ProtocolError(
                f"from: expected one of {', '.join(map(repr, self.shadings))}, got {source!r}", seq
            )
        if name in self.shadings:
            raise ProtocolError(f"name: there is already a mode {name!r}", seq)
        if len(self.shadings) >= MAX_MODES:
            raise ProtocolError(f"name: the page holds at most {MAX_MODES} modes", seq)
        files = {name + s: self._pending[source + s] for s in STAGE_SUFFIXES if source + s in self._pending}
        if any(f in self._pending for f in files) or not any(f.endswith(".frag") for f in files):
            raise ProtocolError(f"name: {name!r} would replace files this session has", seq)
        self._pending.update(files)
        good = dict(self._good.get(source, self._initial))
        good.update(
            {
                name + s: good.get(source + s, self._pending[name + s])
                for s in STAGE_SUFFIXES
                if name + s in files
            }
        )
        self._good[name] = good
        self.shadings = sorted(self.shadings + [name])
        self._shading = name
        self._sources_version += 1
        return {
            "type": "modes",
            "shadings": list(self.shadings),
            "files": {m: mode_files(self._pending, m) for m in self.shadings},
            "sources": files,
        }

    def _keep_uniforms(self, values: dict) -> None:
        """Record the page's uniform values (under _cond), newest last. Bounded: the current
        program's uniforms are kept, and of the other names (a mode not shown now, a
        declaration being retyped) only the `MAX_UNIFORMS` set last."""
        for name, value in values.items():
            self._uniforms.pop(name, None)
            self._uniforms[name] = value
        others = [name for name in self._uniforms if name not in self._uniform_types]
        for name in others[: max(0, len(others) - MAX_UNIFORMS)]:
            del self._uniforms[name]

    def _apply_set(self, msg: dict, seq) -> tuple[Scene, str, int]:
        scene, shading, selected = self._scene, self._shading, self._selected
        if "object" in msg:
            count = len(scene.objects)
            if msg["object"] >= count:
                raise ProtocolError(
                    f"object: expected an index from 0 to {count - 1} (the scene holds {count} "
                    f"object{'s' if count != 1 else ''}), got {msg['object']}",
                    seq,
                )
            selected = msg["object"]
        if "shading" in msg:
            if msg["shading"] not in self.shadings:
                raise ProtocolError(
                    f"shading: expected one of {', '.join(map(repr, self.shadings))}, got {msg['shading']!r}",
                    seq,
                )
            shading = msg["shading"]
        try:
            changes: dict[str, Any] = {}
            mat = {k: msg[k] for k in MATERIAL_FIELDS if k in msg}
            if mat:
                scene = with_material(scene, selected, replace(scene.objects[selected].material, **mat))
            for name in ("ambient", "background"):
                if name in msg:
                    changes[name] = msg[name]
            if "lights" in msg:
                if len(msg["lights"]) > self.max_lights:
                    raise ProtocolError(
                        f"lights: the tweak page draws at most {self.max_lights} "
                        f"lights, got {len(msg['lights'])}",
                        seq,
                    )
                changes["lights"] = tuple(PointLight(x["position"], x["intensity"]) for x in msg["lights"])
            if "camera" in msg:
                changes["camera"] = replace(scene.camera, **msg["camera"])
            return (replace(scene, **changes) if changes else scene), shading, selected
        except ProtocolError:
            raise
        except GlphongError as exc:
            raise ProtocolError(str(exc), seq) from None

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
            sources = dict(self._good.get(shading, self._initial))
            for mode, good in self._good.items():
                for suffix in STAGE_SUFFIXES:
                    if mode != shading and mode + suffix in good:
                        sources[mode + suffix] = good[mode + suffix]
            for name, text in self._pending.items():  # files of a mode never drawn: as edited
                sources.setdefault(name, text)
            uniforms = dict(self._uniforms)
            for name in ("u_time", "u_resolution", "u_mouse"):
                uniforms.pop(name, None)
            return self._scene, shading, sources, uniforms

    def good_sources(self, shading: str) -> dict[str, str]:
        """The last good sources of mode `shading` (the starting ones until one drew)."""
        with self._cond:
            return dict(self._good.get(shading, self._initial))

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
                        if self._playing and "u_time" in self._builtin_used:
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
            stopped = f"the render thread stopped ({_what(exc)})"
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
        values["u_time"] = self._time_now()
        values["u_resolution"] = (float(cam.width), float(cam.height))
        values["u_mouse"] = tuple(float(v) for v in self._mouse)
        return values

    def _frame_failed(self, exc: Exception, acks, requests: list[tuple[str, Future]]) -> None:
        """Report a frame that failed for a reason not glphong's own, and fail its requests."""
        error = GlphongError(f"tweak: the frame failed ({_what(exc)})")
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
        uniforms = _coerce_uniforms(job.uniforms, types)
        uniforms.update({k: job.uniforms[k] for k in frame_uniforms})
        formats = sorted({fmt for fmt, _ in job.requests} | ({"jpeg"} if state_dirty else set()))
        try:
            result = self.worker.render(job.scene, shading, uniforms, formats)
        except LimitExceeded as exc:
            self._overrun(exc, trial, shading, num_lights, job)
            return
        except ShaderError as exc:  # the good sources do not build this mode or light count
            self._restore(shading)
            self._report_error(self._describe(exc), job.acks)
            for _, fut in job.requests:
                fut.set_exception(exc)
            return
        except GlphongError as exc:
            self._restore(shading)
            self._broadcast({"type": "error", "message": str(exc)}, None, job.acks)
            for _, fut in job.requests:
                fut.set_exception(exc)
            return
        if trial is not None:  # compiled and drew within the limits: the mode's new good set
            key, sources, active = trial
            with self._cond:
                old = self._good.get(shading)
                if old is not None and old != sources:
                    self._history.setdefault(shading, []).append(old)
                    del self._history[shading][:-GOOD_HISTORY]
                self._good[shading] = sources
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

    def _mark_overran(self, key: tuple, error: dict) -> None:
        self._overran.pop(key, None)
        self._overran[key] = error
        for old in list(self._overran)[:-OVERRAN_KEPT]:
            del self._overran[old]

    def _program_key(self, sources: dict[str, str], shading: str, num_lights: int) -> tuple:
        return (shading, num_lights, tuple(sorted(sources.items())))

    def _try_sources(self, sources: dict[str, str], shading: str, num_lights: int):
        """Compile `sources` for `shading`: (key, sources, active uniforms) to draw with, or
        the error as {file, line, message, text, ...} with the mode's good set restored."""
        key = self._program_key(sources, shading, num_lights)
        if key in self._overran:  # it overran before: not tried again
            self._restore(shading)
            return self._overran[key]
        self._write(sources)
        try:
            active = self.worker.compile(shading, num_lights)
        except ShaderError as exc:
            self._restore(shading)
            return self._describe(exc)
        except LimitExceeded as exc:
            error = self._limit_error(exc)
            self._mark_overran(key, error)
            self._restore(shading)
            self._restart()
            return error
        return key, dict(sources), active

    def _overrun(self, exc: LimitExceeded, trial, shading: str, num_lights: int, job: _Job) -> None:
        """A frame overran: the program it drew with is never good again; the renderer is
        restarted with the mode's last good set that did not overrun."""
        error = self._limit_error(exc)
        if trial is not None:
            self._mark_overran(trial[0], error)
        else:
            with self._cond:
                good = self._good.get(shading, self._initial)
                self._mark_overran(self._program_key(good, shading, num_lights), error)
                history = self._history.get(shading)
                if history:
                    self._good[shading] = history.pop()
                self._tried_key = None  # compile the set now good before the next frame
        self._restore(shading)
        self._restart()
        self._report_error(error, job.acks)
        for _, fut in job.requests:
            fut.set_exception(exc)

    def _restart(self) -> None:
        if self._closing:
            return
        with contextlib.suppress(GlphongError):  # else tried again on the next call, which says why
            self.worker.start()

    def _restore(self, shading: str) -> None:
        """Put the mode's last good set back on disk."""
        with self._cond:
            good = dict(self._good.get(shading, self._initial))
        self._write(good)

    def _limit_error(self, exc: LimitExceeded) -> dict:
        text = f"{exc}; the image keeps the last good program"
        return {
            "file": None,
            "line": None,
            "message": str(exc),
            "text": text,
            "limit": exc.kind,
            "log": "",
            "diagnostics": [],
        }

    def _write(self, sources: dict[str, str]) -> None:
        for name, text in sources.items():
            if self._on_disk.get(name) != text:
                (self._folder / name).write_text(text, encoding="utf-8")
                self._on_disk[name] = text

    def _describe(self, exc: ShaderError) -> dict:
        """A ShaderError in the page's terms: the tab name, not the session folder's path."""
        folder = str(self._folder.resolve())
        path = exc.file or ""
        name = self._tab_name(path)
        message = str(exc)
        for prefix in (f"{path}:{exc.line}: ", f"{path}: "):
            if path and message.startswith(prefix):
                message = message[len(prefix) :]
                break
        message = message.replace(folder + "/", "").replace(folder, "(session folder)")
        text = f"{name}:{exc.line}: {message}" if exc.line else (f"{name}: {message}" if name else message)
        diagnostics = [
            {
                "file": self._tab_name(f),
                "line": line,
                "severity": severity,
                "message": m.replace(folder + "/", ""),
            }
            for f, line, severity, m in getattr(exc, "diagnostics", [])[:200]
        ]
        return {
            "file": name or None,
            "line": exc.line,
            "message": message,
            "text": text,
            "log": (exc.log or "")[:8000].replace(folder + "/", ""),
            "diagnostics": diagnostics,
        }

    def _tab_name(self, path: str) -> str:
        folder = str(self._folder.resolve())
        if path and str(Path(path).resolve().parent) == folder:
            return Path(path).name
        if path:
            from ..renderer import builtin_shader_dir

            with contextlib.suppress(Exception):
                if Path(path).resolve().parent == builtin_shader_dir():
                    return Path(path).name
        return path

    def _report_error(self, error: dict, acks) -> None:
        with self._cond:
            self._error = error
        self._broadcast({"type": "shader_error", **error}, None, acks)

    def _report_compiled(self, shading: str, sources: dict[str, str], active: dict, acks) -> None:
        declared = declared_uniforms([sources[f] for f in mode_files(sources, shading)])
        found = []
        for name, info in sorted(active.items()):
            if name in BUILTIN_UNIFORMS or name in FRAME_UNIFORMS:
                continue
            found.append(
                {
                    "name": name,
                    "type": info["type"],
                    "array_length": info["array_length"],
                    "default": declared.get(name, {}).get("default"),
                    "supported": info["type"] in SUPPORTED_UNIFORM_TYPES and info["array_length"] == 1,
                }
            )
        unused = sorted(
            n for n in declared if n not in active and n not in BUILTIN_UNIFORMS and n not in FRAME_UNIFORMS
        )
        warnings = link_warnings(sources, shading)
        used = sorted(n for n in FRAME_UNIFORMS if n in active)
        with self._cond:
            self._error = None
            self._uniform_info = {
                "uniforms": found,
                "unused": unused,
                "warnings": warnings,
                "frame_uniforms": used,
            }
            self._uniform_types = {u["name"]: u["type"] for u in found if u["supported"]}
            self._builtin_used = {n for n in FRAME_UNIFORMS if n in active}
            self._cond.notify_all()
        self._broadcast(
            {
                "type": "compiled",
                "shading": shading,
                "uniforms": found,
                "unused": unused,
                "warnings": warnings,
                "frame_uniforms": used,
                "animated": "u_time" in active,
            },
            None,
            acks,
        )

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


_IN_DECLARATION = re.compile(r"^\s*(?:(?:flat|smooth|noperspective)\s+)?in\s+\w+\s+(\w+)\s*;", re.M)
#: After a variable's name: an assignment to it (or to an element or a component of it).
_ASSIGNED = r"\b(\s*\[[^\]]*\])?(\s*\.\s*\w+)?\s*([-+*/]?=)(?!=)"
_OUT_DECLARATION = re.compile(r"^\s*(?:(?:flat|smooth|noperspective)\s+)?out\s+\w+\s+(\w+)\s*;", re.M)


def link_warnings(sources: dict[str, str], shading: str) -> list[dict]:
    """What the linker lets pass but a reader wants to know: each input of a stage that the
    stage before it never declares or never writes (it reads an undefined value). A list
    of {file, line, severity: "warning", message}."""
    stages = [shading + s for s in STAGE_SUFFIXES if shading + s in sources]
    out: list[dict] = []
    for before, after in zip(stages, stages[1:]):
        prev = _COMMENTS.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), sources[before])
        text = _COMMENTS.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), sources[after])
        declared = set(_OUT_DECLARATION.findall(prev))
        for m in _IN_DECLARATION.finditer(text):
            name = m.group(1)
            if name.startswith("gl_"):
                continue
            line = text.count("\n", 0, m.start(1)) + 1
            if name not in declared:
                what = f"{before} declares no `out` {name}"
            elif not re.search(r"\b" + re.escape(name) + _ASSIGNED, prev):
                what = f"{before} declares `out` {name} but never writes it"
            else:
                continue
            out.append(
                {
                    "file": after,
                    "line": line,
                    "severity": "warning",
                    "message": f"input {name}: {what}, so this stage reads an undefined value",
                }
            )
    return out


def _what(exc: BaseException) -> str:
    """``Type: message`` of an unexpected exception (a MemoryError may have no message)."""
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


# -- the state as the page sees it ----------------------------------------------------------------


def _list(v) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


def camera_state(cam: Camera) -> dict:
    return {
        "eye": _list(cam.eye),
        "target": _list(cam.target),
        "up": _list(cam.up),
        "fov_y": float(cam.fov_y),
        "width": cam.width,
        "height": cam.height,
    }


def page_lights(scene: Scene) -> Scene:
    """`scene` with lights the page's sliders can move: world point lights. A scene lit by
    other kinds (a mesh file's camera-fixed directional rig) gets the world rig around it."""
    from ..io import point_light_rig

    if all(isinstance(light, PointLight) and light.space == "world" for light in scene.lights):
        return scene
    return replace(scene, lights=point_light_rig(scene))


def _point_lights(scene: Scene) -> list[PointLight]:
    """The scene's lights, all point lights on a page's scene (`page_lights` makes them so)."""
    return [light for light in scene.lights if isinstance(light, PointLight)]


def with_material(scene: Scene, index: int, material: Material) -> Scene:
    """`scene` with object `index` given `material`; the other objects are the same objects
    (their meshes and textures keep their identity, so nothing is sent or uploaded again)."""
    objects = list(scene.objects)
    objects[index] = replace(objects[index], material=material)
    return replace(scene, objects=tuple(objects))


def object_list(scene: Scene) -> list[dict]:
    """What the page's object list shows of each object: its name ("object N" when it has
    none), its mesh's vertex and triangle counts, its texture's size (or None), its material."""
    out = []
    for i, obj in enumerate(scene.objects):
        tex = obj.material.texture
        out.append(
            {
                "name": obj.name or f"object {i + 1}",
                "vertices": int(len(obj.mesh.vertices)),
                "triangles": int(len(obj.mesh.faces)),
                "texture": [tex.width, tex.height] if tex is not None else None,
                "vertex_colors": obj.mesh.colors is not None,
                "material": material_state(obj.material),
            }
        )
    return out


def material_state(mat: Material) -> dict:
    return {
        "ka": mat.ka,
        "kd": mat.kd,
        "ks": mat.ks,
        "shininess": mat.shininess,
        "color": _list(mat.color),
    }


def scene_state(scene: Scene, shading: str, uniforms: dict, selected: int = 0) -> dict:
    """The one state as the page sees it; the material fields are those of object `selected`."""
    return {
        "shading": shading,
        "object": selected,
        **material_state(scene.objects[selected].material),
        "ambient": _list(scene.ambient),
        "background": _list(scene.background),
        "lights": [
            {"position": _list(x.position), "intensity": _list(x.intensity)} for x in _point_lights(scene)
        ],
        "camera": camera_state(scene.camera),
        "uniforms": {k: (list(v) if isinstance(v, tuple) else v) for k, v in uniforms.items()},
    }


def scene_ranges(scene: Scene) -> dict:
    """Slider ranges that suit the scene's scale: light positions around the mesh (and its
    lights), material coefficients and intensities around their starting values."""
    centre, radius = scene.bounding_sphere()
    radius = max(radius, 1e-6)
    positions = np.array([x.position for x in _point_lights(scene)]).reshape(-1, 3)
    lo = np.minimum(centre - 4 * radius, positions.min(0) if len(positions) else np.inf)
    hi = np.maximum(centre + 4 * radius, positions.max(0) if len(positions) else -np.inf)
    intensities = [v for x in scene.lights for v in x.intensity]
    mats = [obj.material for obj in scene.objects]
    return {
        "position": [[float(a), float(b)] for a, b in zip(lo, hi)],
        "centre": _list(centre),
        "radius": float(radius),
        "ka": value_range([m.ka for m in mats]),
        "kd": value_range([m.kd for m in mats]),
        "ks": value_range([m.ks for m in mats]),
        "shininess": value_range([m.shininess for m in mats], 256.0),
        "intensity": [0.0, max(1.0, *intensities)],
        "ambient": [0.0, max(1.0, *_list(scene.ambient))],
    }
