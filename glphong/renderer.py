"""The public entry points: `Renderer` (a reusable context) and `render` (one call).

Backends: "egl" and "osmesa" (the GLSL programs on a headless OpenGL context), "cpu" (the
NumPy oracle) and "auto" (EGL, then OSMesa, then, with one warning, the CPU).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import validate as _v
from .errors import (
    BackendUnavailable,
    EmptyImageWarning,
    GlphongError,
    InvalidTypeError,
    InvalidValueError,
    OutOfMemoryError,
    out_of_memory,
)
from .frames import Frame, parse_outputs
from .gpu.context import GL_BACKENDS
from .gpu.programs import builtin_shader_dir
from .gpu.uniforms import BUILTIN_UNIFORMS
from .limits import MAX_CPU_PIXELS, SHADINGS
from .scene import Scene

BACKENDS = ("auto", "egl", "osmesa", "cpu")
# The faces (the command line, the tweak page) take GL_BACKENDS (the GL backends, in the order
# "auto" tries them), builtin_shader_dir and BUILTIN_UNIFORMS (the uniforms glphong sets from
# the scene) from here: they talk to the entry layer, not to gpu/.
__all__ = [
    "Renderer",
    "render",
    "shared_renderer",
    "BACKENDS",
    "GL_BACKENDS",
    "SHADINGS",
    "MAX_CPU_PIXELS",
    "builtin_shader_dir",
    "BUILTIN_UNIFORMS",
]
#: The most pixels a GPU frame draws at once (divided by the sample count): a larger frame is
#: drawn in tiles of equal size into one output array. This bounds the framebuffer (in main
#: memory on llvmpipe: 8 bytes a pixel a sample) and the buffers a tile is read back through.
TILE_PIXELS = 1 << 23
_warned_cpu_fallback = False


class Renderer:
    """Holds one rendering backend: a GL context with compiled programs and uploaded meshes,
    or the CPU oracle. Repeated frames of the same mesh with another camera, light or
    material re-upload and recompile nothing.

    backend: "auto", "egl", "osmesa" or "cpu". shader_dir: a folder of your own GLSL programs,
    searched before the built-in ones (``NAME.vert`` + ``NAME.frag`` make a shading mode NAME;
    a ``lighting.glsl`` there replaces the built-in include). device_index: the EGL device
    (GPU) to use. specialize: accepted for compatibility and ignored (the Phong exponent is a
    uniform: one program serves every exponent). cpu_fallback: with "auto", use the CPU
    renderer when no GL backend starts (False: raise `BackendUnavailable`, for callers that
    need GLSL). samples: multisample anti-aliasing on the GPU (1 = off, the default, and what
    the oracle matches; 4 smooths edges for pictures; a count the context makes, else an
    error naming those it does); the CPU renderer reproduces 1 and 4 at the GPU's sample
    points (`glphong.cpu.multisample`). Use as a context manager, or call `close()`.
    """

    def __init__(
        self,
        backend: str = "auto",
        *,
        shader_dir: str | Path | None = None,
        device_index: int | None = None,
        specialize: bool = True,
        cpu_fallback: bool = True,
        samples: int = 1,
    ):
        _v.choice("backend", backend, BACKENDS)
        self._gpu = None
        self._closed = False
        self.backend = backend
        if shader_dir is not None:
            shader_dir = Path(shader_dir)
            if not shader_dir.is_dir():
                raise InvalidValueError(f"shader_dir: expected an existing folder, got {str(shader_dir)!r}")
        self.shader_dir = shader_dir
        self._samples = _v.integer("samples", samples, low=1)
        #: The largest tile side (None: the GL context's limit; the CPU draws whole frames).
        self._max_tile: int | None = None
        if backend == "cpu":
            from .cpu.multisample import sample_offsets

            sample_offsets(self._samples)  # the counts whose sample pattern the CPU reproduces
            return
        if device_index is not None:
            device_index = _v.integer("device_index", device_index, low=0)
        self._device_index = device_index
        self._specialize = bool(specialize)
        tried: list[str] = []
        for name in GL_BACKENDS if backend == "auto" else (backend,):
            try:
                self._gpu = self._open_gpu(name)
            except BackendUnavailable as exc:
                if backend != "auto":
                    raise
                tried.append(str(exc))
                continue
            self.backend = name
            return
        if not cpu_fallback:
            raise BackendUnavailable("no OpenGL backend could start: " + " | ".join(tried))
        from .cpu.multisample import sample_offsets

        sample_offsets(self._samples)
        global _warned_cpu_fallback
        if not _warned_cpu_fallback:
            _warned_cpu_fallback = True
            warnings.warn(
                "glphong: no OpenGL backend could start, using the CPU renderer "
                "(slower). " + " | ".join(tried),
                RuntimeWarning,
                stacklevel=2,
            )
        self.backend = "cpu"

    def _open_gpu(self, name: str):
        from .gpu.backends import open_context
        from .gpu.renderer import GPURenderer

        gl = open_context(name, device_index=self._device_index)
        try:
            return GPURenderer(
                gl, [self.shader_dir] if self.shader_dir else [], self._specialize, self._samples
            )
        except Exception:
            gl.release()
            raise

    # -- context manager -------------------------------------------------------------------------

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the GL context and everything on it. Safe to call twice; from the thread
        that made the renderer (another thread gets a clear error and nothing is released)."""
        if not self._closed:
            self._check_open()
            self._closed = True
            if self._gpu is not None:
                self._gpu.release()
                self._gpu = None

    def __del__(self):  # a dropped Renderer should not keep a context alive
        try:
            if self._gpu is not None and self._gpu.gl.thread == threading.get_ident():
                self.close()
        except Exception:
            pass

    # -- facts -----------------------------------------------------------------------------------

    @property
    def info(self) -> dict[str, object]:
        """backend, GL vendor, renderer, version and limits (for the CPU: backend only)."""
        self._check_open()
        if self._gpu is None:
            return {
                "backend": "cpu",
                "vendor": "glphong",
                "renderer": "NumPy oracle",
                "version": np.__version__,
            }
        return self._gpu.gl.info

    @property
    def max_lights(self) -> int:
        """The most point lights one frame may have on this backend."""
        self._check_open()
        return 1 << 20 if self._gpu is None else self._gpu.max_lights

    @property
    def shadings(self) -> list[str]:
        """The shading modes this renderer can draw."""
        if self._gpu is None:
            return list(SHADINGS)
        return self._gpu.modes()

    # -- frames ----------------------------------------------------------------------------------

    def render(
        self,
        scene: Scene,
        shading: str = "phong",
        *,
        uniforms: dict[str, object] | None = None,
        dtype=np.float32,
        outputs: str | Sequence[str] | None = None,
    ):
        """Render `scene` with `shading` ("phong", "gouraud", "flat", or a mode from
        `shader_dir`): (height, width, 3) float32 in [0, 1], row 0 the top of the picture.
        A `Mesh`, ``trimesh.Trimesh`` or ``trimesh.Scene`` in place of the scene is framed as
        mesh files are (`glphong.default_view`, 512 x 512).

        outputs: channel names from "color", "alpha", "depth", "normal", "object_id" (a
        sequence, or one comma-separated string): then a `glphong.Frame` holding those
        channels (docs/conventions.md section 11), drawn in one pass; None (the default): the
        colour array alone. Alpha is coverage: 1 where a surface covers the pixel, 0 where
        nothing is drawn (fractional at multisampled edges), whatever the background.

        uniforms: values for uniforms of your own programs, by name (GPU backends only);
        names a program does not use are ignored, the built-in ones (u_mvp, u_ka, ...) are
        refused. dtype: np.float32 (default) or np.uint8 (round(255 * I), what a PNG holds;
        skips a conversion where the pixels go straight to an encoder), or their names
        ("float32", "uint8") or `numpy.dtype`s. shading is matched regardless of case
        ("Phong") where that leaves one mode. A frame in which no surface covers a pixel gives
        an `EmptyImageWarning` (on the GPU an occlusion query says so; on the CPU the coverage,
        looked at only where every pixel is the background).

        A frame larger than the GL context's framebuffer limit, or than `TILE_PIXELS`, is
        drawn in tiles (`Camera.window`) into one array: the same frame, up to float32
        rounding on the GPU (a few pixels in a million, docs/conventions.md section 4). Not
        enough memory for it raises `OutOfMemoryError` naming the size."""
        dtype = pixel_dtype(dtype)
        names = None if outputs is None else parse_outputs(outputs)
        self._check_open()
        shading = self._shading_name(shading)
        if not isinstance(scene, Scene):
            scene = _as_scene(scene)
        try:
            result, drawn = self._render_tiled(scene, shading, uniforms, dtype, names)
        except OutOfMemoryError:
            raise
        except MemoryError:
            cam, kind = scene.camera, np.dtype(dtype)
            raise out_of_memory("render", cam.width, cam.height, kind.name, kind.itemsize) from None
        empty = not drawn if drawn is not None else _frame_empty(result, scene, shading, self._samples)
        if empty:
            warnings.warn(empty_image_message(scene), EmptyImageWarning, stacklevel=_caller_level())
        return result

    def _shading_name(self, shading):
        """`shading`, or the one mode whose name it is in another case ("Phong": "phong");
        anything else as given (refused where it is drawn, naming the modes)."""
        if isinstance(shading, str) and shading not in self.shadings:
            same = [mode for mode in self.shadings if mode.lower() == shading.lower()]
            if len(same) == 1:
                return same[0]
        return shading

    def _tiles(self, width: int, height: int) -> list[tuple[int, int, int, int]] | None:
        """The tiles (x0, y0, tile width, tile height) a width x height frame is drawn in, or
        None where it is drawn whole."""
        if self._gpu is None:
            if self._max_tile is None:
                return None
            side, pixels = self._max_tile, width * height
        else:
            side = min(self._gpu.max_size, self._max_tile or self._gpu.max_size)
            pixels = max(1, TILE_PIXELS // self._samples)
        tiles = tile_layout(width, height, side, pixels)
        return None if len(tiles) == 1 else tiles

    def _render_tiled(self, scene: Scene, shading: str, uniforms, dtype, names):
        """(the frame, whether anything was drawn: from the GPU's occlusion query, None from
        the CPU, whose frame is scanned instead)."""
        cam = scene.camera
        tiles = self._tiles(cam.width, cam.height)
        if tiles is None:
            return self._render(scene, shading, uniforms, dtype, names), self._drawn()
        if self._gpu is None and cam.width * cam.height > MAX_CPU_PIXELS:  # its limit, tiles or not
            raise InvalidValueError(
                f"width, height: the CPU renderer draws at most {MAX_CPU_PIXELS:,} "
                f"pixels a frame, got {cam.width}x{cam.height}"
            )
        out: dict[str, np.ndarray] = {}  # each channel's whole frame ("color" alone without names)
        drawn = False
        near, far = scene.clip_range()  # of the whole frame: every tile clips alike
        ox, oy, full_w, full_h = cam.window or (0, 0, cam.width, cam.height)
        for x0, y0, tw, th in tiles:
            tile_cam = dataclasses.replace(
                cam, width=tw, height=th, near=near, far=far, window=(ox + x0, oy + y0, full_w, full_h)
            )
            tile = self._render(dataclasses.replace(scene, camera=tile_cam), shading, uniforms, dtype, names)
            drawn = drawn or bool(self._drawn())
            parts = {"color": tile} if names is None else dict(tile)
            for name, part in parts.items():
                if name not in out:
                    out[name] = np.empty((cam.height, cam.width) + part.shape[2:], part.dtype)
                out[name][y0 : y0 + th, x0 : x0 + tw] = part
            del tile, parts
        return (out["color"] if names is None else Frame(out)), (drawn if self._gpu is not None else None)

    def _drawn(self) -> bool | None:
        """Whether the last GPU frame covered any pixel (None on the CPU)."""
        return None if self._gpu is None else self._gpu.last_drawn

    def _render(self, scene: Scene, shading: str, uniforms, dtype, names):
        if self._gpu is None:
            from .cpu.multisample import render_cpu_multisample  # checks shading and frame size
            from .images import to_uint8

            result = render_cpu_multisample(scene, shading, self._samples, names)
            if dtype != np.uint8:
                return result
            if names is None:
                return to_uint8(result)
            return Frame({k: to_uint8(v) if k == "color" else v for k, v in result.items()})
        if not isinstance(shading, str) or shading not in self.shadings:
            raise InvalidValueError(
                f"shading: expected one of {', '.join(map(repr, self.shadings))}, got {shading!r}"
            )
        from .gpu.context import ContextLost

        try:
            return self._gpu.render(scene, shading, uniforms, dtype, names)
        except ContextLost:
            # Start over once on a new context of the same backend; a second loss is final.
            lost, self._gpu = self._gpu, None
            with contextlib.suppress(Exception):
                lost.release()
            try:
                self._gpu = self._open_gpu(self.backend)
            except BackendUnavailable:
                self._closed = True
                raise
            return self._gpu.render(scene, shading, uniforms, dtype, names)

    def program_uniforms(self, shading: str = "phong", num_lights: int = 1) -> dict[str, dict]:
        """The active uniforms of a shading mode's compiled program: name ->
        {"type": "float" | "int" | "bool" | "vec2" | "vec3" | "vec4" | "mat4" | ...,
        "array_length": n}. Compiles the program if needed (raises `ShaderError`)."""
        self._check_open()
        if self._gpu is None:
            raise GlphongError("program_uniforms: the CPU backend runs no GLSL programs")
        return self._gpu.program_uniforms(shading, num_lights)

    def reload_shaders(self) -> None:
        """Recompile the programs from disk on the next frame (for shader tweaking)."""
        self._check_open()
        if self._gpu is not None:
            self._gpu.reload_programs()

    def _check_open(self) -> None:
        """Every use goes through here: the renderer is open, and a GL one is used from the
        thread that made its context (a context is current on one thread at a time)."""
        if self._closed:
            raise GlphongError("Renderer: used after close()")
        if self._gpu is not None and self._gpu.gl.thread != threading.get_ident():
            raise GlphongError(
                "Renderer: this renderer's GL context belongs to the thread that "
                "created it; make one Renderer per thread (glphong.render does)"
            )


def pixel_dtype(dtype) -> type:
    """np.float32 or np.uint8 for `dtype` given as either type, its name or a `numpy.dtype`."""
    try:
        kind = np.dtype(dtype) if dtype is not None and not isinstance(dtype, bool) else None
    except (TypeError, ValueError):
        kind = None
    if kind is None or kind not in (np.float32, np.uint8):
        raise InvalidValueError(
            f"dtype: expected numpy.float32 or numpy.uint8 (or 'float32', 'uint8'), got {dtype!r}"
        )
    return kind.type


def _as_scene(scene) -> Scene:
    from .scene import Mesh, _is_trimesh, _is_trimesh_scene

    kind = type(scene)
    if isinstance(scene, Mesh) or _is_trimesh(scene) or _is_trimesh_scene(scene):
        from .framing import framed_scene

        return framed_scene(scene)
    raise InvalidTypeError(
        f"scene: expected a glphong.Scene (or a Mesh, trimesh.Trimesh or trimesh.Scene to "
        f"frame; glphong.from_trimesh_scene gives a trimesh.Scene's objects), got {kind.__name__}"
    )


def _caller_level() -> int:
    """The `stacklevel` that points a warning at the first caller outside glphong."""
    import sys
    from types import FrameType

    frame: FrameType | None = sys._getframe(1)
    level = 1
    while frame is not None and frame.f_globals.get("__name__", "").startswith("glphong"):
        frame, level = frame.f_back, level + 1
    return level


def tile_layout(width: int, height: int, max_side: int, max_pixels: int) -> list[tuple[int, int, int, int]]:
    """Equal tiles (x0, y0, tile width, tile height) in pixels that cover a width x height
    picture, row 0 on top: no side over `max_side`, no tile over `max_pixels` pixels (but at
    least one row). The columns and rows are as even as whole pixels allow; where the sizes
    do not divide, the last column and row start early enough to end at the picture's edge,
    overlapping the ones before by fewer pixels than there are columns (rows)."""
    columns = math.ceil(width / max_side)
    tw = math.ceil(width / columns)
    rows = math.ceil(height / max(1, min(max_side, max_pixels // tw)))
    th = math.ceil(height / rows)
    return [
        (min(i * tw, width - tw), min(j * th, height - th), tw, th)
        for j in range(rows)
        for i in range(columns)
    ]


#: Pixels compared at once by `nothing_drawn` (its temporaries stay small at any frame size).
_CHUNK_PIXELS = 1 << 20


def nothing_drawn(image: np.ndarray, background) -> bool:
    """Whether every pixel of `image` ((H, W, 3) float in [0, 1], or uint8) is the
    `background` colour (RGB in [0, 1]): the frame shows nothing."""
    bg = np.asarray(background, dtype=np.float64)
    bg = np.rint(bg * 255).astype(np.uint8) if image.dtype == np.uint8 else bg.astype(image.dtype)
    step = max(1, _CHUNK_PIXELS // max(1, image.shape[1]))
    return all(bool(np.all(image[r : r + step] == bg)) for r in range(0, image.shape[0], step))


def _frame_empty(result, scene: Scene, shading: str, samples: int) -> bool:
    """Whether a CPU frame (a colour array or a `Frame`) covers no pixel, as the GPU's
    occlusion query tells: the ids, the depth or the alpha say so where the frame has them;
    a colour frame is compared with the background first, and only where every pixel is the
    background is its coverage drawn (a surface lit exactly as the background covers pixels)."""
    if isinstance(result, Frame):
        if "object_id" in result:
            return not bool(np.any(result["object_id"] >= 0))
        if "depth" in result:
            return not bool(np.any(np.isfinite(result["depth"])))
        if "alpha" in result:
            return not bool(np.any(result["alpha"] > 0))
        if "color" not in result:
            return False
        result = result["color"]
    if not nothing_drawn(result, scene.background):
        return False
    from .cpu.multisample import render_cpu_multisample

    alpha = render_cpu_multisample(scene, shading, samples, ("alpha",))["alpha"]
    return not bool(np.any(alpha > 0))


def empty_image_message(scene: Scene) -> str:
    """Why a frame of `scene` may show nothing, for the warning and the CLI's error."""
    cam = scene.camera
    return (
        f"nothing was drawn: all {cam.width}x{cam.height} pixels are the background colour "
        f"{np.asarray(scene.background).round(3).tolist()}, no surface covers one (the mesh is "
        f"outside the view or behind the camera, smaller than a pixel, or has no faces with area)"
    )


_shared = threading.local()


def shared_renderer(backend: str = "auto") -> Renderer:
    """The per-thread Renderer that `render` uses for `backend` (created on first use)."""
    cache = getattr(_shared, "renderers", None)
    if cache is None:
        cache = _shared.renderers = {}
    r = cache.get(backend)
    if r is None:
        r = cache[backend] = Renderer(backend)
    return r


def render(
    scene: Scene,
    shading: str = "phong",
    backend: str = "auto",
    *,
    outputs: str | Sequence[str] | None = None,
    dtype=np.float32,
):
    """Render `scene` (or a `Mesh`, ``trimesh.Trimesh`` or ``trimesh.Scene``, framed as
    `Renderer.render` says): (height, width, 3) float32 in [0, 1], row 0 at the top. A frame
    in which no surface covers a pixel gives an `EmptyImageWarning`.

    shading: "phong" (per-fragment lighting), "gouraud" (per-vertex), "flat" (per-face
    normal), in any case. backend: "auto", "egl", "osmesa" or "cpu". outputs: channel names
    for a `glphong.Frame` instead of the colour array (see `Renderer.render`). dtype:
    np.float32 (default) or np.uint8 (round(255 * I)), or their names. Reuses one Renderer
    per backend and thread.
    """
    _v.choice("backend", backend, BACKENDS)
    return shared_renderer(backend).render(scene, shading, outputs=outputs, dtype=dtype)
