"""The renderer in a child process: the only place a shader the user typed is compiled and run.

A shader can ask the GL driver for anything: a ``float a[100000000]`` grows the compiler until it
aborts, a loop of ten million ``sin`` makes a frame take seconds, a large constant array
compiles for minutes inside one GL call. So `RenderWorker` runs a `glphong.Renderer` in a child
process (multiprocessing, "spawn" start method: a fresh interpreter, one GL context), talks to
it over a pipe, and bounds it:

- memory: the child's address space may grow by at most `memory_limit` bytes past what it
  uses once its GL context is up (``resource.setrlimit(RLIMIT_AS)``, set in the child);
- time: every compile and every frame must answer within `timeout` seconds, else the parent
  kills the child with SIGKILL (which works while it is inside a GL call).

A child that overran or died is gone; `LimitExceeded` says in words which limit was hit, and
the next call starts a new child. The child dies with its parent (``PR_SET_PDEATHSIG``) and
ignores Ctrl-C (the parent ends it).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import BackendUnavailable, GlphongError, ShaderError

if TYPE_CHECKING:
    import numpy as np

#: JPEG quality of the frames sent to the page.
JPEG_QUALITY = 90

#: Defaults that a normal frame never meets.
DEFAULT_TIMEOUT = 5.0
DEFAULT_MEMORY_LIMIT = 2 * 1024**3
#: A new child: a fresh interpreter, numpy, the GL context (slow on a loaded machine).
START_TIMEOUT = 60.0
#: Meshes and textures the child keeps past those of the current scene (each sent once, then
#: named by a number; the current scene's are always kept).
MESH_CACHE = 4
_LOG_TAIL = 4000


class LimitExceeded(GlphongError):
    """The renderer process overran a limit (`kind`: "time" or "memory") or died ("crash")
    while compiling or drawing; it was stopped, and the next call starts a new one."""

    def __init__(self, message: str, kind: str, stage: str):
        super().__init__(message)
        self.kind = kind
        self.stage = stage


def parse_memory(text: str) -> int:
    """Bytes of a size such as "2G", "512M", "1.5GB" or "800000000"."""
    units = {"": 1, "k": 1024, "m": 1024**2, "g": 1024**3, "t": 1024**4}
    t = text.strip().lower().rstrip("b").rstrip("i")
    unit = t[-1:] if t[-1:] in units and t[-1:] else ""
    number = t[:-1] if unit else t
    try:
        value = float(number)
    except ValueError:
        value = -1.0
    if not value > 0 or value != value:
        raise ValueError(f"expected a size such as 2G or 512M, got {text!r}")
    return int(value * units[unit])


def describe_memory(n: int) -> str:
    return f"{n / 1024**3:g} GB" if n >= 1024**3 else f"{n / 1024**2:g} MB"


class RenderWorker:
    """A `glphong.Renderer` on `shader_dir` in a child process, bounded in time and memory.

    backend: "auto", "egl" or "osmesa"; timeout: seconds each compile and frame may take;
    memory_limit: bytes the child may add to its address space; specialize: as in Renderer.
    `start()` raises what stopped the child from starting (no GL, say); `close()` kills it.
    Calls are made from one thread at a time; `close()` may come from any thread.
    """

    def __init__(
        self,
        shader_dir: Path,
        *,
        backend: str = "auto",
        timeout: float = DEFAULT_TIMEOUT,
        memory_limit: int = DEFAULT_MEMORY_LIMIT,
        specialize: bool = False,
        jpeg_quality: int = 90,
    ):
        self.shader_dir = Path(shader_dir)
        self.backend = backend
        self.timeout = float(timeout)
        self.memory_limit = int(memory_limit)
        self.specialize = specialize
        self.jpeg_quality = jpeg_quality
        self.info: dict[str, Any] = {}
        self.restarts = 0
        self.sent = 0
        self._proc: Any | None = None
        self._conn: Any | None = None
        self._closed = False
        self._lock = threading.Lock()  # guards _proc against close() from another thread
        # (token, mesh or texture) the child holds, oldest first.
        self._meshes: list[tuple[int, Any]] = []
        self._tokens = 0
        # The child's stderr (where a driver says "out of memory" before it aborts): in the
        # temporary folder, never beside the user's shaders; removed by close().
        self._log = Path(tempfile.gettempdir()) / f"glphong-render-{os.getpid()}-{id(self):x}.log"

    # -- lifetime --------------------------------------------------------------------------------

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.is_alive()

    def start(self) -> dict[str, Any]:
        """Start the child and its GL context; {backend, shadings, max_lights}."""
        import socket
        import subprocess
        import sys
        from multiprocessing.connection import Connection

        mine, theirs = socket.socketpair()
        package_root = str(Path(__file__).resolve().parent.parent.parent)
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            [package_root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])
        )
        config = repr(
            (
                theirs.fileno(),
                str(self.shader_dir),
                self.backend,
                self.memory_limit,
                self.specialize,
                self.jpeg_quality,
                str(self._log),
            )
        )
        with self._lock:
            if self._closed:
                mine.close()
                theirs.close()
                raise GlphongError("the renderer is closed")
            # A fresh interpreter (never a fork of this one, whose threads hold locks), as the
            # "spawn" start method makes, without running the caller's __main__ again.
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    f"from glphong.tweak.worker import _child_entry; _child_entry({config})",
                ],
                pass_fds=(theirs.fileno(),),
                env=env,
                stdin=subprocess.DEVNULL,
                close_fds=True,
            )
            self._proc, self._conn = _Process(proc), Connection(os.dup(mine.fileno()))
        mine.close()
        theirs.close()
        self._meshes = []
        try:
            reply = self._receive(START_TIMEOUT, "starting")
        except LimitExceeded as exc:
            raise BackendUnavailable(f"the renderer process did not start: {exc}") from None
        if reply[0] == "unavailable":
            self._stop()
            raise BackendUnavailable(reply[1])
        if reply[0] != "ready":
            self._stop()
            raise GlphongError(f"the renderer process did not start: {reply[1]}")
        self.info = reply[1]
        return self.info

    def close(self) -> None:
        """Kill the child (from any thread); calls waiting on it fail at once."""
        with self._lock:
            self._closed = True
        self._stop()
        with contextlib.suppress(OSError):
            self._log.unlink()

    def _stop(self) -> None:
        with self._lock:
            proc, conn = self._proc, self._conn
            self._proc = self._conn = None
        if proc is not None:
            if proc.is_alive():
                proc.kill()
            proc.join(timeout=5)
        if conn is not None:
            conn.close()

    def __enter__(self) -> RenderWorker:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- requests ----------------------------------------------------------------------------------

    def compile(self, shading: str, num_lights: int) -> dict[str, dict]:
        """Reload the files of `shader_dir` and compile `shading` for `num_lights` lights:
        its active uniforms {name: {"type", "array_length"}}, or `ShaderError`."""
        return self._call(("compile", shading, num_lights), "compiling")

    def render(
        self, scene, shading: str, uniforms: dict | None = None, formats: Sequence[str] = ("jpeg",)
    ) -> dict:
        """Draw `scene`: {"images": {format: bytes}, "width", "height", "render_ms",
        "encode_ms"} with "png", "jpeg" or "rgb" (raw (H, W, 3) uint8) as asked; `ShaderError`,
        `GlphongError` or `LimitExceeded` otherwise. Each mesh and texture goes to the child
        once (by identity) and is named by a token after that, so the child's renderer keeps
        them uploaded; `sent` counts those sent in the last call."""
        from ..scene import Mesh, Texture

        new = []
        tokens: set[int] = set()
        held = {id(obj): token for token, obj in self._meshes}  # each kept alive by _meshes

        def persistent_id(obj):
            if not isinstance(obj, (Mesh, Texture)):
                return None
            token = held.get(id(obj))
            if token is None:
                self._tokens += 1
                token = held[id(obj)] = self._tokens
                new.append((token, obj))
                self._meshes.append((token, obj))
            tokens.add(token)
            return token

        import io

        buf = io.BytesIO()
        pickler = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
        pickler.persistent_id = persistent_id  # type: ignore[method-assign]
        pickler.dump((scene, uniforms or {}))
        drop = [t for t, _ in self._meshes[:-MESH_CACHE] if t not in tokens]
        self._meshes = [(t, m) for t, m in self._meshes if t not in drop]
        self.sent = len(new)
        try:
            return self._call(("render", new, drop, buf.getvalue(), shading, tuple(formats)), "drawing")
        except BaseException:
            self._meshes = [(t, m) for t, m in self._meshes if all(t != n for n, _ in new)]
            raise

    def shadings(self) -> list[str]:
        """The shading modes in the shader folders now."""
        return self._call(("modes",), "compiling")

    def _call(self, request: tuple, stage: str):
        if self._closed:
            raise GlphongError("the renderer is closed")
        if not self.alive:
            self.restarts += 1
            self.start()
        conn = self._conn
        try:
            if conn is None:
                raise OSError("closed")
            conn.send(request)
        except (OSError, ValueError):
            self._raise_gone(stage)
        reply = self._receive(self.timeout, stage)
        kind = reply[0]
        if kind == "ok":
            return reply[1]
        if kind == "shader_error":
            message, file, line, log, diagnostics = reply[1]
            err = ShaderError(message, file=file, line=line, log=log)
            err.diagnostics = diagnostics  # type: ignore[attr-defined]
            raise err
        if kind == "memory":
            self._stop()
            raise LimitExceeded(self._memory_message(stage), "memory", stage)
        if kind == "glphong_error":
            raise GlphongError(reply[1])
        raise GlphongError(f"the renderer failed while {stage} ({reply[1]})")

    def _receive(self, timeout: float, stage: str):
        conn = self._conn
        deadline = time.monotonic() + timeout
        while True:
            if conn is None or self._closed:
                raise GlphongError("the renderer is closed")
            try:
                # In short steps, so that close() from another thread is seen soon.
                if conn.poll(min(0.25, max(0.0, deadline - time.monotonic()))):
                    return conn.recv()
            except (EOFError, OSError):
                self._raise_gone(stage)
            if time.monotonic() >= deadline:
                self._stop()
                if self._closed:
                    raise GlphongError("the renderer is closed")
                raise LimitExceeded(
                    f"{stage} took longer than the {timeout:g} s time limit, so the "
                    f"renderer was stopped (--frame-timeout)",
                    "time",
                    stage,
                )
            proc = self._proc
            if proc is not None and not proc.is_alive() and not conn.poll(0):
                self._raise_gone(stage)

    def _raise_gone(self, stage: str):
        proc = self._proc
        code = None
        if proc is not None:
            proc.join(timeout=2)
            code = proc.exitcode
        self._stop()
        if self._closed:
            raise GlphongError("the renderer is closed")
        log = self._log_tail().lower()
        name = (
            signal.Signals(-code).name
            if code is not None and code < 0 and -code in signal.Signals._value2member_map_
            else None
        )
        if (
            "out of memory" in log
            or "bad_alloc" in log
            or "cannot allocate" in log
            or name in ("SIGSEGV", "SIGABRT", "SIGBUS")
        ):
            # What the GL driver does when an allocation fails at the address-space cap.
            raise LimitExceeded(
                f"{stage} ran past the {describe_memory(self.memory_limit)} memory "
                f"limit (the renderer process died of {name or 'an allocation failure'}), "
                f"so it was stopped and restarted (--memory-limit)",
                "memory",
                stage,
            )
        how = name or f"exit status {code}"
        raise LimitExceeded(
            f"the renderer process died while {stage} ({how}), so it was restarted", "crash", stage
        )

    def _memory_message(self, stage: str) -> str:
        return (
            f"{stage} ran past the {describe_memory(self.memory_limit)} memory limit, so the "
            f"renderer was stopped (--memory-limit)"
        )

    def _log_tail(self) -> str:
        try:
            with open(self._log, "rb") as fh:
                fh.seek(0, os.SEEK_END)
                fh.seek(max(0, fh.tell() - _LOG_TAIL))
                return fh.read().decode("utf-8", "replace")
        except OSError:
            return ""


class _Process:
    """A `subprocess.Popen` with the few `multiprocessing.Process` methods used here."""

    def __init__(self, popen):
        self.popen = popen

    def is_alive(self) -> bool:
        return self.popen.poll() is None

    def kill(self) -> None:
        with contextlib.suppress(OSError):
            self.popen.kill()

    def join(self, timeout: float | None = None) -> None:
        with contextlib.suppress(Exception):
            self.popen.wait(timeout)

    @property
    def exitcode(self) -> int | None:
        return self.popen.poll()


# -- the child ------------------------------------------------------------------------------------


def _child_entry(config: tuple) -> None:  # pragma: no cover - runs in the child
    from multiprocessing.connection import Connection

    fd, *rest = config
    _child_main(Connection(fd), *rest)


def _child_main(
    conn, shader_dir: str, backend: str, memory_limit: int, specialize: bool, jpeg_quality: int, log_path: str
) -> None:  # pragma: no cover - runs in the child
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    with contextlib.suppress(OSError):
        os.nice(5)  # a runaway shader must not starve the server of CPU
    with contextlib.suppress(OSError):
        fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.dup2(fd, 2)
        os.close(fd)
    try:
        from ..renderer import Renderer

        renderer = Renderer(backend, shader_dir=shader_dir, specialize=specialize, cpu_fallback=False)
        info = {
            "backend": renderer.backend,
            "shadings": list(renderer.shadings),
            "max_lights": int(renderer.max_lights),
        }
    except BackendUnavailable as exc:
        conn.send(("unavailable", str(exc)))
        return
    except BaseException as exc:
        conn.send(("error", what_failed(exc)))
        return
    _limit_memory(memory_limit)
    conn.send(("ready", info))
    meshes: dict[int, Any] = {}
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):
            break
        try:
            reply = ("ok", _serve(renderer, meshes, request, jpeg_quality))
        except ShaderError as exc:
            reply = (
                "shader_error",
                (str(exc), exc.file, exc.line, exc.log, list(getattr(exc, "diagnostics", []))),
            )
        except MemoryError:
            reply = ("memory", "")
        except GlphongError as exc:
            reply = ("glphong_error", str(exc))
        except Exception as exc:
            reply = ("error", what_failed(exc))
        try:
            conn.send(reply)
        except MemoryError:
            conn.send(("memory", ""))
        except (OSError, ValueError):
            break
    os._exit(0)  # the GL context goes with the process; skip the slow interpreter teardown


def _serve(renderer, meshes: dict[int, Any], request: tuple, jpeg_quality: int):  # pragma: no cover
    import numpy as np

    op = request[0]
    if op == "compile":
        _, shading, num_lights = request
        renderer.reload_shaders()
        return renderer.program_uniforms(shading, num_lights)
    if op == "modes":
        renderer.reload_shaders()
        return list(renderer.shadings)
    if op == "render":
        _, new, drop, data, shading, formats = request
        for token in drop:
            meshes.pop(token, None)
        meshes.update(new)
        unpickler = pickle.Unpickler(__import__("io").BytesIO(data))
        unpickler.persistent_load = meshes.__getitem__  # type: ignore[method-assign]
        scene, uniforms = unpickler.load()
        start = time.perf_counter()
        pixels = renderer.render(scene, shading, dtype=np.uint8, uniforms=uniforms)
        render_ms = (time.perf_counter() - start) * 1000
        start = time.perf_counter()
        images = {
            fmt: pixels.tobytes() if fmt == "rgb" else encode(pixels, fmt, jpeg_quality) for fmt in formats
        }
        return {
            "images": images,
            "width": int(pixels.shape[1]),
            "height": int(pixels.shape[0]),
            "render_ms": render_ms,
            "encode_ms": (time.perf_counter() - start) * 1000,
        }
    raise GlphongError(f"unknown request {op!r}")


def encode(pixels: np.ndarray, fmt: str, quality: int = JPEG_QUALITY) -> bytes:
    """(H, W, 3) uint8 as PNG (`glphong.images.encode_png`) or JPEG bytes."""
    import io

    from PIL import Image

    from ..images import encode_png

    if fmt == "png":
        return encode_png(pixels)
    if fmt != "jpeg":
        raise GlphongError(f"format: expected 'png' or 'jpeg', got {fmt!r}")
    buf = io.BytesIO()
    Image.fromarray(pixels, "RGB").save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def _limit_memory(limit: int) -> None:  # pragma: no cover - runs in the child
    """Cap the address space at what the process uses now plus `limit` bytes."""
    try:
        import resource
    except ImportError:
        return
    used = 0
    with contextlib.suppress(OSError, ValueError), open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmSize:"):
                used = int(line.split()[1]) * 1024
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = used + limit
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_AS, (cap, hard))


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    with contextlib.suppress(Exception):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        if os.getppid() == 1:
            os._exit(1)


def what_failed(exc: BaseException) -> str:
    """``Type: message`` of an unexpected exception (a MemoryError may have no message)."""
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
