"""OSMesa: Mesa's off-screen software context, created with ctypes and handed to moderngl.

glcontext has no OSMesa backend, so this module makes a core-profile context
(``OSMesaCreateContextAttribs``), makes it current on a small buffer of its own (rendering goes
to framebuffer objects), and gives moderngl a loader whose functions come from
``OSMesaGetProcAddress``.
"""

from __future__ import annotations

import ctypes
import os
import threading

from .context import GLContext, unavailable

_OSMESA_FORMAT, _OSMESA_RGBA = 0x22, 0x1908
_OSMESA_DEPTH_BITS, _OSMESA_STENCIL_BITS = 0x30, 0x31
_OSMESA_PROFILE, _OSMESA_CORE_PROFILE = 0x33, 0x34
_OSMESA_MAJOR, _OSMESA_MINOR = 0x36, 0x37
_GL_UNSIGNED_BYTE = 0x1401
_lock = threading.Lock()


def _load_library(path: str):
    lib = ctypes.CDLL(path)
    lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
    lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
    lib.OSMesaMakeCurrent.restype = ctypes.c_ubyte
    lib.OSMesaMakeCurrent.argtypes = [
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_uint,
        ctypes.c_int,
        ctypes.c_int,
    ]
    lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
    lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
    lib.OSMesaGetCurrentContext.restype = ctypes.c_void_p
    lib.OSMesaGetCurrentContext.argtypes = []
    lib.OSMesaDestroyContext.restype = None
    lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
    return lib


class _Loader:
    """What moderngl asks of a context object: function addresses, enter/exit, release."""

    def __init__(self, lib, handle):
        self.lib = lib
        self.handle = handle
        self.buffer = (ctypes.c_ubyte * (4 * 4 * 4))()  # 4 x 4 RGBA: the default framebuffer

    def make_current(self) -> bool:
        return bool(self.lib.OSMesaMakeCurrent(self.handle, self.buffer, _GL_UNSIGNED_BYTE, 4, 4))

    def load_opengl_function(self, name: str) -> int:
        return self.lib.OSMesaGetProcAddress(name.encode("ascii")) or 0

    def load(self, name: str) -> int:  # older moderngl versions ask for `load`
        return self.load_opengl_function(name)

    def __enter__(self):
        self.make_current()
        return self

    def __exit__(self, *exc):
        return False

    def release(self):
        if self.handle:
            self.lib.OSMesaDestroyContext(self.handle)
            self.handle = None


class OSMesaContext(GLContext):
    name = "osmesa"

    def __init__(self, ctx, loader: _Loader):
        super().__init__(ctx)
        self._loader = loader

    def is_bound(self) -> bool:
        return self._loader.handle is not None and (
            self._loader.lib.OSMesaGetCurrentContext() == self._loader.handle
        )

    def release(self) -> None:
        super().release()
        self._loader.release()


def open_osmesa() -> OSMesaContext:
    import moderngl

    path = os.environ.get("GLPHONG_OSMESA_LIBRARY") or "libOSMesa.so.8"
    try:
        lib = _load_library(path)
    except OSError as exc:
        if "GLPHONG_OSMESA_LIBRARY" not in os.environ:
            try:
                lib = _load_library("libOSMesa.so.6")
                path = "libOSMesa.so.6"
            except OSError:
                raise unavailable("osmesa", path, f"it could not be loaded ({exc})") from None
        else:
            raise unavailable("osmesa", path, f"it could not be loaded ({exc})") from None
    except AttributeError as exc:
        raise unavailable("osmesa", path, f"it lacks an OSMesa function ({exc})") from None
    attrs = (ctypes.c_int * 13)(
        _OSMESA_FORMAT,
        _OSMESA_RGBA,
        _OSMESA_DEPTH_BITS,
        24,
        _OSMESA_STENCIL_BITS,
        8,
        _OSMESA_PROFILE,
        _OSMESA_CORE_PROFILE,
        _OSMESA_MAJOR,
        3,
        _OSMESA_MINOR,
        3,
        0,
    )
    handle = lib.OSMesaCreateContextAttribs(attrs, None)
    if not handle:
        raise unavailable("osmesa", path, "OSMesaCreateContextAttribs refused a 3.3 core context")
    loader = _Loader(lib, handle)
    if not loader.make_current():
        loader.release()
        raise unavailable("osmesa", path, "OSMesaMakeCurrent failed")
    with _lock:  # init_context also sets moderngl's process-wide default: put the old one back
        store = getattr(moderngl, "_store", None)  # private: absent in some moderngl version?
        previous = getattr(store, "default_context", None)
        try:
            moderngl.init_context(loader)
            ctx = moderngl.get_context()
        except Exception as exc:
            loader.release()
            raise unavailable("osmesa", path, f"moderngl could not use the context ({exc})") from None
        finally:
            if store is not None:
                store.default_context = previous
    if ctx.version_code < 330:
        ctx.release()
        loader.release()
        raise unavailable("osmesa", path, f"it gave OpenGL {ctx.version_code}, 3.3 is needed")
    return OSMesaContext(ctx, loader)
