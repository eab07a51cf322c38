"""``glphong watch``: glslViewer-style hot reload from your own editor.

Polls the modification times of the files in a shader folder (and of the scene input); on
every save it recompiles, re-renders, writes the PNG and prints the time taken, or prints the
compile error as ``file:line: message``. A bad shader or scene never ends the watch, and
neither does a shader that runs away: compiling and drawing happen in a child process under
a time and a memory limit (`worker.RenderWorker`), which is restarted after it overran.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, TextIO

import numpy as np

from ..errors import BackendUnavailable, GlphongError, ShaderError
from ..scene import Scene
from .worker import DEFAULT_MEMORY_LIMIT, DEFAULT_TIMEOUT, RenderWorker

#: Editor droppings that must not trigger a render (swap files, backups, temporaries).
_IGNORED_SUFFIXES = (".swp", ".swx", ".swo", ".tmp", ".bak", "~")
#: Files looked at in a shader folder (its subfolders too, for includes), at most.
MAX_WATCHED_FILES = 2000
Stamps = dict[str, tuple[int, int]]


def file_stamps(shader_dir: Path, extra: tuple[Path, ...] = (), skip: tuple[Path, ...] = ()) -> Stamps:
    """{path: (mtime_ns, size)} of the visible files under `shader_dir` and of `extra`."""
    stamps: Stamps = {}
    skipped = {str(p.resolve()) for p in skip}
    for root, dirs, files in os.walk(shader_dir):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(files):
            if name.startswith(".") or name.endswith(_IGNORED_SUFFIXES):
                continue
            path = os.path.join(root, name)
            if os.path.realpath(path) in skipped:
                continue
            _stamp(stamps, path)
            if len(stamps) >= MAX_WATCHED_FILES:
                return stamps
    for extra_path in extra:
        _stamp(stamps, str(extra_path))
    return stamps


def _stamp(stamps: Stamps, path: str) -> None:
    try:
        st = os.stat(path)
    except OSError:
        stamps[path] = (-1, -1)  # gone (or being replaced): a change too
        return
    stamps[path] = (st.st_mtime_ns, st.st_size)


def shown_path(path: str) -> str:
    """`path` relative to the working folder when it lies inside it (as a compiler prints)."""
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return path
    return path if rel.startswith("..") else rel


def format_shader_error(exc: ShaderError) -> str:
    """``file:line: message`` with the file shown relative to the working folder."""
    text = str(exc)
    if exc.file and text.startswith(exc.file):
        text = shown_path(exc.file) + text[len(exc.file) :]
    return text


class Watcher:
    """Re-renders `load_scene()` with the programs in `shader_dir` to `output` on each change.

    load_scene: returns the Scene (called again when `input_path` changes); shading: the
    mode to draw; interval: seconds between polls; frame_timeout, memory_limit: the limits
    of the renderer process (seconds per compile and per frame, bytes).
    """

    def __init__(
        self,
        load_scene: Callable[[], Scene],
        input_path: Path | None,
        shader_dir: Path,
        output: Path,
        *,
        shading: str = "phong",
        backend: str = "auto",
        interval: float = 0.2,
        out: TextIO = sys.stdout,
        err: TextIO = sys.stderr,
        frame_timeout: float = DEFAULT_TIMEOUT,
        memory_limit: int = DEFAULT_MEMORY_LIMIT,
    ):

        self.load_scene = load_scene
        self.input_path = input_path
        self.shader_dir = Path(shader_dir)
        self.output = Path(output)
        self.shading = shading
        self.interval = interval
        self.out, self.err = out, err
        if backend == "cpu":
            raise BackendUnavailable(
                "watch: the CPU renderer does not run GLSL programs; use an OpenGL backend (egl or osmesa)"
            )
        self.renderer = RenderWorker(
            self.shader_dir,
            backend=backend,
            timeout=frame_timeout,
            memory_limit=memory_limit,
            specialize=True,
        )
        try:
            self.renderer.start()
        except BackendUnavailable as exc:
            self.renderer.close()
            raise BackendUnavailable(f"watch: {exc} (the CPU renderer does not run GLSL programs)") from None
        self.scene: Scene | None = None
        self.renders = 0

    def stamps(self) -> Stamps:
        extra = (self.input_path,) if self.input_path is not None else ()
        return file_stamps(self.shader_dir, extra, skip=(self.output,))

    def render_once(self, changed: tuple[str, ...] = ()) -> bool:
        """Reload what changed and render; print the outcome. True when a PNG was written."""
        from ..images import save_png

        if self.scene is None or (self.input_path is not None and str(self.input_path) in changed):
            try:
                self.scene = self.load_scene()
            except GlphongError as exc:
                self._print_error(f"error: {exc}")
                return False
        scene: Any = self.scene
        start = time.perf_counter()
        try:
            self.renderer.compile(self.shading, len(scene.lights))  # the files as saved now
            result = self.renderer.render(scene, self.shading, formats=("rgb",))
        except ShaderError as exc:
            self._print_error(format_shader_error(exc))
            return False
        except GlphongError as exc:  # LimitExceeded too: the next save starts a new renderer
            self._print_error(f"error: {exc}")
            return False
        elapsed = time.perf_counter() - start
        image = np.frombuffer(result["images"]["rgb"], np.uint8).reshape(result["height"], result["width"], 3)
        try:
            save_png(image, self.output)
        except GlphongError as exc:
            self._print_error(f"error: {exc}")
            return False
        self.renders += 1
        h, w = image.shape[:2]
        what = ", ".join(shown_path(p) for p in changed) if changed else "start"
        print(
            f"{shown_path(str(self.output))}: {w}x{h} {self.shading} in "
            f"{elapsed * 1000:.0f} ms (compile + draw; {what})",
            file=self.out,
            flush=True,
        )
        return True

    def run(self, max_seconds: float | None = None) -> None:
        """Watch until interrupted (or for `max_seconds`)."""
        deadline = None if max_seconds is None else time.monotonic() + max_seconds
        print(
            f"watching {shown_path(str(self.shader_dir))}"
            + (f" and {shown_path(str(self.input_path))}" if self.input_path else "")
            + f" (every {self.interval:g} s; Ctrl-C to stop)",
            file=self.out,
            flush=True,
        )
        last = self.stamps()
        self.render_once()
        try:
            while deadline is None or time.monotonic() < deadline:
                time.sleep(self.interval)
                now = self.stamps()
                if now == last:
                    continue
                time.sleep(min(0.05, self.interval))  # let the editor finish its write
                now = self.stamps()
                changed = tuple(sorted(p for p in set(now) | set(last) if now.get(p) != last.get(p)))
                last = now
                self.render_once(changed)
        finally:
            self.renderer.close()

    def _print_error(self, text: str) -> None:
        print(text, file=self.err, flush=True)
