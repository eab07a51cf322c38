"""EGL: moderngl's standalone context through glcontext's EGL backend (no display needed)."""

from __future__ import annotations

import ctypes
import os
from typing import Any

from .context import GLContext, unavailable


class EGLContext(GLContext):
    name = "egl"

    def __init__(self, ctx, libegl: str):
        super().__init__(ctx)
        self._egl = ctypes.CDLL(libegl)
        self._egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
        self._egl.eglGetCurrentContext.restype = ctypes.c_void_p
        self._egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
        self._egl.eglMakeCurrent.restype = ctypes.c_uint

    def is_bound(self) -> bool:
        return bool(self._egl.eglGetCurrentContext())

    def _forget_other_apis(self) -> None:
        # EGL skips eglMakeCurrent of the context it already thinks current, even when an
        # OSMesa context (ours or another library's) took Mesa's dispatch since: unbind first
        # so the bind is real. Costs two driver calls a frame.
        if self._egl.eglGetCurrentContext():
            self._egl.eglMakeCurrent(self._egl.eglGetCurrentDisplay(), None, None, None)


def open_egl(device_index: int | None = None) -> EGLContext:
    import moderngl

    libegl = os.environ.get("GLPHONG_EGL_LIBRARY") or "libEGL.so.1"
    libgl = os.environ.get("GLPHONG_GL_LIBRARY") or "libGL.so.1"
    try:
        ctypes.CDLL(libegl)
    except OSError as exc:
        raise unavailable("egl", libegl, f"it could not be loaded ({exc})") from None
    kwargs: dict[str, Any] = {"backend": "egl", "libegl": libegl, "libgl": libgl}
    if device_index is not None:
        kwargs["device_index"] = int(device_index)
    try:
        ctx = moderngl.create_standalone_context(require=330, **kwargs)
    except Exception as exc:  # glcontext raises plain Exception with the EGL call that failed
        raise unavailable("egl", libegl, f"creating an OpenGL 3.3 core context failed ({exc})") from None
    return EGLContext(ctx, libegl)
