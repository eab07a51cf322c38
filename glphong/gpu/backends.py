"""Starting a GL backend by name: `open_context` (the one place that imports every backend;
`glphong.gpu.context` holds what they share, so none of them imports this)."""

from __future__ import annotations

from ..errors import BackendUnavailable
from .context import GL_BACKENDS, GLContext


def open_context(name: str, *, device_index: int | None = None) -> GLContext:
    """Start backend `name` ("egl" or "osmesa"); raise `BackendUnavailable` if it cannot."""
    if name == "egl":
        from .egl import open_egl

        return open_egl(device_index=device_index)
    if name == "osmesa":
        from .osmesa import open_osmesa

        return open_osmesa()
    raise BackendUnavailable(f"backend: expected one of {GL_BACKENDS}, got {name!r}")
