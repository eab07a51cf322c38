"""A tweak session: the scene the page edits, the page's shader sources, and the one render
thread that owns the GL context.

The WebSocket side calls `TweakSession.handle` with validated messages; that only updates the
latest requested state under a lock and wakes the render thread. The render thread always
renders the newest state, so a burst of slider moves costs one frame, not a queue of stale
ones. Edited sources are written to a per-session folder that the Renderer uses as its
``shader_dir``; a source set that does not compile is reported (file, line, message) and the
previous good set stays active, so sliders keep rendering and the last good image stays up.
"""

from __future__ import annotations

import io
import itertools
import re
import shutil
import tempfile
import threading
import time
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..errors import BackendUnavailable, GlphongError, ShaderError
from ..scene import Camera, Material, PointLight, Scene
from .protocol import BUILTIN_UNIFORMS, MAX_LIGHTS, MAX_SOURCE_BYTES, MAX_UNIFORMS, ProtocolError

#: Custom uniform types that get a control on the page.
SUPPORTED_UNIFORM_TYPES = ("float", "int", "bool", "vec3")
SHADER_SUFFIXES = (".glsl", ".vert", ".frag", ".geom")
STAGE_SUFFIXES = (".vert", ".geom", ".frag")
JPEG_QUALITY = 90

#: Deliver(event, payload): called on the render thread; payload is the image for frames.
Deliver = Callable[[dict, Optional[bytes]], None]

_DECLARATION = re.compile(r"\buniform\s+(?:(?:lowp|mediump|highp)\s+)?(\w+)\s+(\w+)\s*"
                          r"(?:\[[^\]]*\])?\s*(?:=\s*([^;]+))?;")
_COMMENTS = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)


def initial_sources(shader_dir: Union[str, Path, None] = None) -> Dict[str, str]:
    """{file name: text} of the built-in programs, with the files of `shader_dir` (if given)
    replacing or adding to them."""
    from ..renderer import builtin_shader_dir

    sources: Dict[str, str] = {}
    for folder in [builtin_shader_dir()] + ([Path(shader_dir)] if shader_dir else []):
        for path in sorted(folder.iterdir()):
            if path.is_file() and path.suffix in SHADER_SUFFIXES:
                try:
                    text = path.read_text(encoding="utf-8")
                except UnicodeDecodeError as exc:
                    raise GlphongError(f"{path}: not a text file in UTF-8 (byte {exc.start}: "
                                       f"{exc.reason}); the tweak page edits GLSL sources") from None
                if len(text.encode("utf-8")) > MAX_SOURCE_BYTES:
                    raise GlphongError(f"{path}: {len(text.encode())} bytes, the tweak page edits "
                                       f"sources of at most {MAX_SOURCE_BYTES} bytes")
                sources[path.name] = text
    return sources


def mode_files(sources: Dict[str, str], shading: str) -> List[str]:
    """The editor tabs of a shading mode: the lighting include, then its stages in order."""
    files = ["lighting.glsl"] if "lighting.glsl" in sources else []
    return files + [shading + s for s in STAGE_SUFFIXES if shading + s in sources]


def declared_uniforms(texts: Sequence[str]) -> Dict[str, dict]:
    """Uniforms declared in GLSL `texts` (comments ignored): name -> {"type", "default"}, where
    default is the initialiser's value when it is a plain literal, else None."""
    out: Dict[str, dict] = {}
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


def _coerce_uniforms(values: dict, types: Dict[str, str]) -> dict:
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


def value_range(values: Sequence[float], floor: float = 1.0) -> Tuple[float, float]:
    """[0, hi] covering `values` twice over, at least [0, floor]."""
    return 0.0, float(max(floor, 2.0 * max([abs(float(v)) for v in values] or [0.0])))


class TweakSession:
    """The state of one tweak page, and the render thread that draws it.

    scene: the starting scene; shading: the starting mode; backend: "auto", "egl" or
    "osmesa" (the page edits GLSL, so the CPU renderer cannot serve it); shader_dir: a folder
    whose files replace or add to the built-in sources the page starts from.
    Call `start()` (raises if no GL backend starts) and `close()`.
    """

    def __init__(self, scene: Scene, shading: str = "phong", *, backend: str = "auto",
                 shader_dir: Union[str, Path, None] = None, jpeg_quality: int = JPEG_QUALITY):
        if backend == "cpu":
            raise BackendUnavailable("tweak: the page edits GLSL programs, so it needs an OpenGL "
                                     "backend (egl or osmesa), not cpu")
        self.backend = backend
        self.jpeg_quality = jpeg_quality
        self.initial_scene = scene
        self._folder = Path(tempfile.mkdtemp(prefix="glphong-tweak-"))
        try:
            self._good = initial_sources(shader_dir)
            for name, text in self._good.items():
                (self._folder / name).write_text(text, encoding="utf-8")
        except BaseException:
            shutil.rmtree(self._folder, ignore_errors=True)
            raise
        self._on_disk = dict(self._good)
        self._cond = threading.Condition()
        # The latest requested state (guarded by _cond).
        self._scene = scene
        self._shading = shading
        self._uniforms: Dict[str, object] = {}
        self._pending = dict(self._good)
        self._sources_version = 0
        self._acks: Dict[int, Optional[int]] = {}
        self._state_dirty = True
        self._image_requests: List[Tuple[str, Future]] = []
        self._closing = False
        #: Why the render thread ended (set by it, under _cond); requests then fail at once.
        self._stopped: Optional[str] = None
        # Render-thread state (also read by init_message under _cond).
        self._clients: Dict[int, Deliver] = {}
        self._client_ids = itertools.count(1)
        self._tried_key: Optional[tuple] = None
        self._error: Optional[dict] = None
        self._uniform_info: dict = {"uniforms": [], "unused": []}
        self._uniform_types: Dict[str, str] = {}
        self.shadings: List[str] = []
        self.backend_name = backend
        self.max_lights = MAX_LIGHTS
        self.frames = 0
        self.last_frame: Optional[dict] = None
        self._ready = threading.Event()
        self._startup_error: Optional[BaseException] = None
        self._thread = threading.Thread(target=self._run, name="glphong-tweak-render", daemon=True)

    # -- lifetime --------------------------------------------------------------------------------

    def start(self) -> "TweakSession":
        """Start the render thread and its GL context; raise what stopped it from starting."""
        self._thread.start()
        self._ready.wait()
        if self._startup_error is not None:
            self._thread.join()
            shutil.rmtree(self._folder, ignore_errors=True)
            raise self._startup_error
        return self

    def close(self) -> None:
        """Stop the render thread, release the GL context, delete the session's folder."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout=10)
        shutil.rmtree(self._folder, ignore_errors=True)

    def __enter__(self) -> "TweakSession":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def folder(self) -> Path:
        """The per-session folder of the active shader sources (the Renderer's shader_dir)."""
        return self._folder

    # -- clients ---------------------------------------------------------------------------------

    def connect(self, deliver: Deliver) -> int:
        """Register a page; `deliver` gets its frames and compile results. Returns its id."""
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
            scene, shading = self._scene, self._shading
            sources = dict(self._pending)
            error = self._error
            info = self._uniform_info
            values = dict(self._uniforms)
        return {"type": "init", "state": scene_state(scene, shading, values),
                "initial_camera": camera_state(self.initial_scene.camera),
                "sources": sources,
                "files": {mode: mode_files(sources, mode) for mode in self.shadings},
                "shadings": list(self.shadings), "ranges": scene_ranges(self.initial_scene),
                "limits": {"max_lights": self.max_lights, "max_source_bytes": MAX_SOURCE_BYTES},
                "error": error, **info}

    def handle(self, cid: int, msg: dict) -> Optional[dict]:
        """Apply one validated message (`protocol.parse_message`) from page `cid`; returns an
        immediate reply or None; raises `ProtocolError` for a value the scene refuses."""
        seq = msg.get("seq")
        kind = msg["type"]
        if kind == "ping":
            return {"type": "pong", "seq": seq, "frames": self.frames}
        with self._cond:
            if kind == "source":
                name = msg["file"]
                if name not in self._pending:
                    raise ProtocolError(f"file: {name!r} is not one of this session's shader files "
                                        f"({', '.join(sorted(self._pending))})", seq)
                if self._pending[name] != msg["text"]:
                    self._pending[name] = msg["text"]
                    self._sources_version += 1
            else:
                scene, shading = self._apply_set(msg, seq)
                self._scene, self._shading = scene, shading
                self._keep_uniforms(msg.get("uniforms", {}))
                self._state_dirty = True
            if cid in self._acks and seq is not None:
                self._acks[cid] = seq
            self._cond.notify_all()
        return None

    def _keep_uniforms(self, values: dict) -> None:
        """Record the page's uniform values (under _cond), newest last. Bounded: the current
        program's uniforms are kept, and of the other names (a mode not shown now, a
        declaration being retyped) only the `MAX_UNIFORMS` set last."""
        for name, value in values.items():
            self._uniforms.pop(name, None)
            self._uniforms[name] = value
        others = [name for name in self._uniforms if name not in self._uniform_types]
        for name in others[:max(0, len(others) - MAX_UNIFORMS)]:
            del self._uniforms[name]

    def _apply_set(self, msg: dict, seq) -> Tuple[Scene, str]:
        scene, shading = self._scene, self._shading
        if "shading" in msg:
            if msg["shading"] not in self.shadings:
                raise ProtocolError(f"shading: expected one of {', '.join(map(repr, self.shadings))}, "
                                    f"got {msg['shading']!r}", seq)
            shading = msg["shading"]
        try:
            changes: Dict[str, Any] = {}
            mat = {k: msg[k] for k in ("ka", "kd", "ks", "shininess") if k in msg}
            if mat:
                changes["material"] = replace(scene.material, **mat)
            for name in ("ambient", "background"):
                if name in msg:
                    changes[name] = msg[name]
            if "lights" in msg:
                if len(msg["lights"]) > self.max_lights:
                    raise ProtocolError(f"lights: the tweak page draws at most {self.max_lights} "
                                        f"lights, got {len(msg['lights'])}", seq)
                changes["lights"] = tuple(PointLight(l["position"], l["intensity"]) for l in msg["lights"])
            if "camera" in msg:
                changes["camera"] = replace(scene.camera, **msg["camera"])
            return (replace(scene, **changes) if changes else scene), shading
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
                fut.set_exception(GlphongError("tweak: the session is closed" if self._closing
                                               else f"tweak: {self._stopped}"))
                return fut
            self._image_requests.append((fmt, fut))
            self._cond.notify_all()
        return fut

    def snapshot(self) -> Tuple[Scene, str, Dict[str, str], dict]:
        """(scene, shading, the active good sources, custom uniform values) now."""
        with self._cond:
            return self._scene, self._shading, dict(self._good), dict(self._uniforms)

    # -- the render thread -----------------------------------------------------------------------

    def _run(self) -> None:
        from ..renderer import Renderer

        try:
            # The exponent is a slider here: one general program, no compile per value.
            try:
                renderer = Renderer(self.backend, shader_dir=self._folder, specialize=False,
                                    cpu_fallback=False)
            except BackendUnavailable as exc:
                raise BackendUnavailable(f"tweak: {exc} (the page edits GLSL, so the CPU "
                                         f"renderer cannot serve it)") from None
            self.shadings = renderer.shadings
            self.backend_name = renderer.backend
            self.max_lights = min(MAX_LIGHTS, renderer.max_lights)
            if self._shading not in self.shadings:
                renderer.close()
                raise GlphongError(f"shading: expected one of {', '.join(map(repr, self.shadings))}, "
                                   f"got {self._shading!r}")
        except BaseException as exc:
            self._startup_error = exc
            self._ready.set()
            return
        self._ready.set()
        requests: List[Tuple[str, Future]] = []  # those of the frame being drawn
        try:
            while True:
                with self._cond:
                    while not (self._state_dirty or self._image_requests or self._closing
                               or self._sources_key() != self._tried_key):
                        self._cond.wait()
                    if self._closing:
                        break
                    # A request whose caller gave up is dropped; the others can no longer
                    # be cancelled, so only this thread completes them.
                    requests = [(fmt, fut) for fmt, fut in self._image_requests
                                if fut.set_running_or_notify_cancel()]
                    job = (self._scene, self._shading, dict(self._uniforms), dict(self._pending),
                           self._sources_key(), dict(self._acks), self._state_dirty, requests)
                    self._image_requests = []
                    self._state_dirty = False
                try:
                    self._frame(renderer, *job)
                except Exception as exc:  # a driver error, MemoryError, a bug: this frame only
                    self._frame_failed(exc, job[5], requests)
        except BaseException as exc:
            stopped = f"the render thread stopped ({_what(exc)})"
            raise
        else:
            stopped = "the session closed"
        finally:
            with self._cond:
                self._stopped = stopped
                waiting, self._image_requests = self._image_requests, []
                acks = dict(self._acks)
            for fut in ([fut for _, fut in requests if not fut.done()]
                        + [fut for _, fut in waiting if fut.set_running_or_notify_cancel()]):
                fut.set_exception(GlphongError(f"tweak: {stopped}"))
            if not self._closing:
                self._broadcast({"type": "error", "message": f"tweak: {stopped}"}, None, acks)
            renderer.close()

    def _frame_failed(self, exc: Exception, acks, requests: List[Tuple[str, Future]]) -> None:
        """Report a frame that failed for a reason not glphong's own, and fail its requests."""
        error = GlphongError(f"tweak: the frame failed ({_what(exc)})")
        error.__cause__ = exc
        self._broadcast({"type": "error", "message": str(error)}, None, acks)
        for _, fut in requests:
            if not fut.done():
                fut.set_exception(error)

    def _sources_key(self) -> tuple:
        return (self._sources_version, self._shading, len(self._scene.lights))

    def _frame(self, renderer, scene: Scene, shading: str, uniforms: dict, sources: Dict[str, str],
               key: tuple, acks: Dict[int, Optional[int]], state_dirty: bool,
               requests: List[Tuple[str, Future]]) -> None:
        compile_ms = 0.0
        if key != self._tried_key:
            self._tried_key = key
            start = time.perf_counter()
            error = self._try_sources(renderer, sources, shading, len(scene.lights))
            compile_ms = (time.perf_counter() - start) * 1000
            if error is not None:
                self._report_error(error, acks)
                if not state_dirty and not requests:
                    return  # nothing new to show: the last good image stays up
            else:
                self._report_compiled(renderer, shading, len(scene.lights), sources, acks)
                state_dirty = True
        start = time.perf_counter()
        try:
            pixels = renderer.render(scene, shading, dtype=np.uint8,
                                     uniforms=_coerce_uniforms(uniforms, self._uniform_types))
        except ShaderError as exc:  # the good sources do not build this mode or light count
            self._report_error(self._describe(exc), acks)
            for _, fut in requests:
                fut.set_exception(exc)
            return
        except GlphongError as exc:
            self._broadcast({"type": "error", "message": str(exc)}, None, acks)
            for _, fut in requests:
                fut.set_exception(exc)
            return
        render_ms = (time.perf_counter() - start) * 1000
        for fmt, fut in requests:
            try:
                fut.set_result(encode(pixels, fmt, self.jpeg_quality))
            except Exception as exc:  # pragma: no cover - Pillow failing is not expected
                fut.set_exception(exc)
        if not state_dirty:
            return
        start = time.perf_counter()
        data = encode(pixels, "jpeg", self.jpeg_quality)
        self.frames += 1
        header = {"type": "frame", "format": "jpeg", "width": int(pixels.shape[1]),
                  "height": int(pixels.shape[0]), "frame": self.frames, "shading": shading,
                  "render_ms": round(render_ms, 2), "compile_ms": round(compile_ms, 2),
                  "encode_ms": round((time.perf_counter() - start) * 1000, 2)}
        self.last_frame = header
        self._broadcast(header, data, acks)

    def _try_sources(self, renderer, sources: Dict[str, str], shading: str,
                     num_lights: int) -> Optional[dict]:
        """Make `sources` active if they compile for `shading`; else restore the good set and
        return the error as {file, line, message, text}."""
        self._write(sources)
        renderer.reload_shaders()
        try:
            renderer.program_uniforms(shading, num_lights)
        except ShaderError as exc:
            self._write(self._good)
            renderer.reload_shaders()
            return self._describe(exc)
        with self._cond:
            self._good = dict(sources)
        return None

    def _write(self, sources: Dict[str, str]) -> None:
        for name, text in sources.items():
            if self._on_disk.get(name) != text:
                (self._folder / name).write_text(text, encoding="utf-8")
                self._on_disk[name] = text

    def _describe(self, exc: ShaderError) -> dict:
        """A ShaderError in the page's terms: the tab name, not the session folder's path."""
        folder = str(self._folder.resolve())
        path = exc.file or ""
        name = Path(path).name if path and str(Path(path).resolve().parent) == folder else path
        message = str(exc)
        for prefix in (f"{path}:{exc.line}: ", f"{path}: "):
            if path and message.startswith(prefix):
                message = message[len(prefix):]
                break
        message = message.replace(folder + "/", "").replace(folder, "(session folder)")
        text = f"{name}:{exc.line}: {message}" if exc.line else (f"{name}: {message}" if name else message)
        return {"file": name or None, "line": exc.line, "message": message, "text": text,
                "log": (exc.log or "")[:8000].replace(folder + "/", "")}

    def _report_error(self, error: dict, acks) -> None:
        with self._cond:
            self._error = error
        self._broadcast({"type": "shader_error", **error}, None, acks)

    def _report_compiled(self, renderer, shading: str, num_lights: int, sources: Dict[str, str],
                         acks) -> None:
        active = renderer.program_uniforms(shading, num_lights)
        declared = declared_uniforms([sources[f] for f in mode_files(sources, shading)])
        found = []
        for name, info in sorted(active.items()):
            if name in BUILTIN_UNIFORMS:
                continue
            found.append({"name": name, "type": info["type"], "array_length": info["array_length"],
                          "default": declared.get(name, {}).get("default"),
                          "supported": info["type"] in SUPPORTED_UNIFORM_TYPES
                          and info["array_length"] == 1})
        unused = sorted(n for n in declared if n not in active and n not in BUILTIN_UNIFORMS)
        with self._cond:
            self._error = None
            self._uniform_info = {"uniforms": found, "unused": unused}
            self._uniform_types = {u["name"]: u["type"] for u in found if u["supported"]}
        self._broadcast({"type": "compiled", "uniforms": found, "unused": unused}, None, acks)

    def _broadcast(self, event: dict, payload: Optional[bytes], acks) -> None:
        with self._cond:
            clients = list(self._clients.items())
        for cid, deliver in clients:
            try:
                deliver({**event, "seq": acks.get(cid)}, payload)
            except Exception:  # a page that went away must not stop the render thread
                pass


def _what(exc: BaseException) -> str:
    """``Type: message`` of an unexpected exception (a MemoryError may have no message)."""
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def encode(pixels: np.ndarray, fmt: str, quality: int = JPEG_QUALITY) -> bytes:
    """(H, W, 3) uint8 as PNG (`glphong.io.encode_png`) or JPEG bytes."""
    from PIL import Image

    from ..io import encode_png

    if fmt == "png":
        return encode_png(pixels)
    if fmt != "jpeg":
        raise GlphongError(f"format: expected 'png' or 'jpeg', got {fmt!r}")
    buf = io.BytesIO()
    Image.fromarray(pixels, "RGB").save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


# -- the state as the page sees it ----------------------------------------------------------------

def _list(v) -> List[float]:
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


def camera_state(cam: Camera) -> dict:
    return {"eye": _list(cam.eye), "target": _list(cam.target), "up": _list(cam.up),
            "fov_y": float(cam.fov_y), "width": cam.width, "height": cam.height}


def scene_state(scene: Scene, shading: str, uniforms: dict) -> dict:
    mat: Material = scene.material
    return {"shading": shading, "ka": mat.ka, "kd": mat.kd, "ks": mat.ks,
            "shininess": mat.shininess, "ambient": _list(scene.ambient),
            "background": _list(scene.background),
            "lights": [{"position": _list(l.position), "intensity": _list(l.intensity)}
                       for l in scene.lights],
            "camera": camera_state(scene.camera),
            "uniforms": {k: (list(v) if isinstance(v, tuple) else v) for k, v in uniforms.items()}}


def scene_ranges(scene: Scene) -> dict:
    """Slider ranges that suit the scene's scale: light positions around the mesh (and its
    lights), material coefficients and intensities around their starting values."""
    centre, radius = scene.mesh.bounding_sphere()
    radius = max(radius, 1e-6)
    positions = np.array([l.position for l in scene.lights]).reshape(-1, 3)
    lo = np.minimum(centre - 4 * radius, positions.min(0) if len(positions) else np.inf)
    hi = np.maximum(centre + 4 * radius, positions.max(0) if len(positions) else -np.inf)
    intensities = [x for l in scene.lights for x in l.intensity]
    mat = scene.material
    return {"position": [[float(a), float(b)] for a, b in zip(lo, hi)],
            "centre": _list(centre), "radius": float(radius),
            "ka": value_range([mat.ka]), "kd": value_range([mat.kd]), "ks": value_range([mat.ks]),
            "shininess": value_range([mat.shininess], 256.0),
            "intensity": [0.0, max(1.0, *intensities)],
            "ambient": [0.0, max(1.0, *_list(scene.ambient))]}
