"""Headless OpenGL contexts behind one small interface.

`glphong.gpu.backends.open_context(name)` returns a `GLContext`: a moderngl context plus
the knowledge of how to make it current. Backends are chosen by argument, never by an
environment variable read at import time. Library paths can be overridden (``GLPHONG_EGL_LIBRARY``,
``GLPHONG_OSMESA_LIBRARY``), read when a context is opened.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from ..errors import BackendUnavailable

#: Debian packages that provide each backend's library.
DEBIAN_PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
}
GL_BACKENDS = ("egl", "osmesa")


class GLContext:
    """A moderngl context owned by glphong, made current around each use."""

    name = "?"

    def __init__(self, ctx):
        self.ctx = ctx
        self.thread = threading.get_ident()

    @contextlib.contextmanager
    def current(self) -> Iterator[None]:
        """Make this context current on the calling thread for the block.

        EGL, OSMesa (and other libraries in the process, VTK say) each keep their own idea of
        what is current but share Mesa's GL dispatch, so every bind must be a real one.
        """
        self._forget_other_apis()
        with self.ctx:
            yield

    def _forget_other_apis(self) -> None:
        """Called before each bind: make sure the bind below is a real one."""

    def is_bound(self) -> bool:
        """Inside `current()`: whether the bind took. False when the context was lost (another
        library in the process terminated the EGL display it shared, say)."""
        return True

    def require_bound(self) -> None:
        if not self.is_bound():
            raise ContextLost(
                f"{self.name} backend: the OpenGL context was lost (another library "
                f"in this process may have terminated its display)"
            )

    @property
    def info(self) -> dict[str, object]:
        i = self.ctx.info
        return {
            "backend": self.name,
            "vendor": i.get("GL_VENDOR"),
            "renderer": i.get("GL_RENDERER"),
            "version": i.get("GL_VERSION"),
            "max_renderbuffer_size": i.get("GL_MAX_RENDERBUFFER_SIZE"),
            "max_viewport_dims": tuple(i.get("GL_MAX_VIEWPORT_DIMS") or ()),
            "max_samples": i.get("GL_MAX_SAMPLES"),
        }

    def release(self) -> None:
        with contextlib.suppress(Exception):
            self.ctx.release()


class ContextLost(BackendUnavailable):
    """The context can no longer be made current; a new one may work."""


def unavailable(backend: str, library: str, what: str) -> BackendUnavailable:
    return BackendUnavailable(
        f"{backend} backend unavailable: looked for {library}; {what}. On Debian or Ubuntu "
        f"install it with: apt-get install {DEBIAN_PACKAGES[backend]}"
    )
