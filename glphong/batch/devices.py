"""Which EGL device (GPU) each batch worker draws on.

EGL numbers its devices its own way (glcontext's ``device_index`` indexes
``eglQueryDevicesEXT``), and CUDA_VISIBLE_DEVICES does not choose among them. A worker given a
CUDA GPU (Ray sets CUDA_VISIBLE_DEVICES for an actor with ``num_gpus=1``) finds the EGL device
that is that GPU through the NVIDIA extension EGL_NV_device_cuda (attribute
EGL_CUDA_DEVICE_NV); where no device has the extension (Mesa), the default device serves.
"""

from __future__ import annotations

import ctypes
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

EGL_CUDA_DEVICE_NV = 0x323A
EGL_EXTENSIONS = 0x3055
_MAX_DEVICES = 32


@dataclass(frozen=True)
class EGLDevice:
    """One device `eglQueryDevicesEXT` lists: its index there, the CUDA device ordinal it
    reports (None without EGL_NV_device_cuda), and whether it is a software renderer."""

    index: int
    cuda: int | None = None
    software: bool = False


def egl_devices(libegl: str | None = None) -> list[EGLDevice]:
    """The EGL devices of this machine (empty where EGL or its device extension is missing)."""
    libegl = libegl or os.environ.get("GLPHONG_EGL_LIBRARY") or "libEGL.so.1"
    try:
        egl = ctypes.CDLL(libegl)
    except OSError:
        return []
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_devices = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
    if not query_devices:
        return []
    query_devices = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )(query_devices)
    attrib_ptr = egl.eglGetProcAddress(b"eglQueryDeviceAttribEXT")
    string_ptr = egl.eglGetProcAddress(b"eglQueryDeviceStringEXT")
    query_attrib = (
        None
        if not attrib_ptr
        else ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_ssize_t))(
            attrib_ptr
        )
    )
    query_string = (
        None
        if not string_ptr
        else ctypes.CFUNCTYPE(ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int)(string_ptr)
    )
    handles = (ctypes.c_void_p * _MAX_DEVICES)()
    count = ctypes.c_int(0)
    if not query_devices(_MAX_DEVICES, handles, ctypes.byref(count)):
        return []
    devices = []
    for i in range(count.value):
        extensions = (query_string(handles[i], EGL_EXTENSIONS) or b"") if query_string else b""
        cuda = None
        if b"EGL_NV_device_cuda" in extensions and query_attrib is not None:
            value = ctypes.c_ssize_t(-1)
            if query_attrib(handles[i], EGL_CUDA_DEVICE_NV, ctypes.byref(value)) and value.value >= 0:
                cuda = int(value.value)
        devices.append(EGLDevice(i, cuda, b"EGL_MESA_device_software" in extensions))
    return devices


def default_devices(devices: Sequence[EGLDevice]) -> list[int | None]:
    """The devices workers spread over when none are named: every hardware device EGL lists,
    or [None] (EGL's default) where it lists none (a machine with only Mesa's software one)."""
    hardware = [d.index for d in devices if not d.software]
    return list(hardware) if hardware else [None]


def worker_devices(workers: int, devices: Sequence[int | None]) -> list[int | None]:
    """The device of each of `workers` workers: round robin over `devices`."""
    if not devices:
        devices = [None]
    return [devices[i % len(devices)] for i in range(workers)]


def visible_cuda_devices(environ: Mapping[str, str]) -> list[str] | None:
    """The entries of CUDA_VISIBLE_DEVICES (physical ordinals, or GPU UUIDs), or None when unset."""
    value = environ.get("CUDA_VISIBLE_DEVICES")
    if value is None or not value.strip():
        return None
    return [v.strip() for v in value.split(",") if v.strip()]


def egl_index_for_cuda(
    devices: Sequence[EGLDevice], visible: Sequence[str] | None, local: int = 0
) -> int | None:
    """The EGL device that is CUDA device `local` of a process whose CUDA_VISIBLE_DEVICES
    lists `visible` (None: unset), or None where no EGL device says which CUDA device it is.

    The NVIDIA driver reports EGL_CUDA_DEVICE_NV as the ordinal in the process's own CUDA
    numbering, where only the visible GPUs are numbered (0, 1, ... in CUDA_VISIBLE_DEVICES's
    order) and the others report none; a driver that numbers every GPU (more devices report
    ordinals than are visible) is read by the physical ordinal in CUDA_VISIBLE_DEVICES."""
    reporting = [d for d in devices if d.cuda is not None]
    if not reporting:
        return None
    wanted = local
    if visible is not None and len(reporting) > len(visible):
        if local >= len(visible) or not visible[local].isdigit():
            return None  # a UUID cannot be matched by ordinal
        wanted = int(visible[local])
    for d in reporting:
        if d.cuda == wanted:
            return d.index
    return None


def resolve_device(
    requested: int | None,
    environ: Mapping[str, str] | None = None,
    devices: Sequence[EGLDevice] | None = None,
) -> int | None:
    """The EGL device index a worker opens: `requested` where given; else, when
    CUDA_VISIBLE_DEVICES names the worker's GPU, the EGL device that is that GPU; else None
    (EGL's default). Warns where a CUDA GPU was given but no EGL device could be matched."""
    if requested is not None:
        return requested
    environ = os.environ if environ is None else environ
    visible = visible_cuda_devices(environ)
    if visible is None:
        return None
    devices = egl_devices() if devices is None else devices
    index = egl_index_for_cuda(devices, visible)
    if index is None and any(d.cuda is not None for d in devices):
        warnings.warn(
            f"glphong batch: no EGL device matches CUDA_VISIBLE_DEVICES="
            f"{','.join(visible)}; drawing on EGL's default device",
            RuntimeWarning,
            stacklevel=2,
        )
    return index
