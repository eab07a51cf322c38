"""Turntables: one orbit of a model as a looping GIF or an MP4 (imageio; ``pip install
'glphong[video]'``, whose imageio-ffmpeg wheel brings ffmpeg)."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

from .. import validate as _v
from ..errors import GlphongError, InvalidValueError
from ..renderer import Renderer
from ..scene import Light
from .engine import BatchOptions, iter_frames, load_model, view_cameras
from .views import DEFAULT_FOV, orbit

VIDEO_SUFFIXES = (".gif", ".mp4")
INSTALL_HINT = "pip install 'glphong[video]' (imageio and imageio-ffmpeg)"


def turntable(
    model: str | Path,
    path: str | Path,
    *,
    frames: int = 120,
    fps: float = 30.0,
    width: int = 512,
    height: int = 512,
    elevation: float = 20.0,
    shading: str | None = None,
    fov: float = DEFAULT_FOV,
    samples: int = 1,
    backend: str = "auto",
    lights: Sequence[Light] | None = None,
    added_lights: Sequence[Light] = (),
    shadows: bool = False,
) -> Path:
    """Write one turn of `model` around y (`frames` views of `glphong.batch.orbit` at
    `elevation` degrees, framed and lit as `glphong batch` does: the model's lights fixed in
    the world, or `lights`, world-space `PointLight`s and `DirectionalLight`s, instead, and
    `added_lights` added to them; `shadows`: every light casts shadows) to
    `path`: a GIF that loops forever, or an H.264 MP4 (width and height even), at `fps` frames
    per second. Atomic: a failure leaves no file. Returns `path`."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise InvalidValueError(f"output (-o): expected a .gif or .mp4 file, got {str(path)!r}")
    frames = _v.integer("frames (--frames)", frames, low=1)
    fps = _v.real("fps (--fps)", fps, low=0, low_open=True)
    if suffix == ".mp4" and (width % 2 or height % 2):
        raise InvalidValueError(
            f"size (--size): an MP4 (H.264, 4:2:0) needs even sides, got {width}x{height}"
        )
    if not path.parent.is_dir():
        raise GlphongError(f"{path}: cannot write, folder {str(path.parent)!r} does not exist")
    try:
        import imageio.v2 as imageio

        if suffix == ".mp4":
            import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise GlphongError(f"turntable: writing {suffix} needs imageio: {INSTALL_HINT}") from None
    options = BatchOptions(
        width=width,
        height=height,
        shading=shading,
        fov=fov,
        samples=samples,
        backend=backend,
        lights=None if lights is None else tuple(lights),
        added_lights=tuple(added_lights),
        shadows=shadows,
    )
    scene, file_shading = load_model(model, options.lights, options.added_lights, options.shadows)
    cameras = view_cameras(scene, orbit(frames, elevation), options)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        if suffix == ".gif":
            # GIF frame delays are whole hundredths of a second; loop=0 loops forever.
            writer = imageio.get_writer(tmp, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
        else:
            writer = imageio.get_writer(
                tmp,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                quality=8,
                pixelformat="yuv420p",
                macro_block_size=1,
            )
        with Renderer(backend, samples=samples) as renderer, writer:
            for _, _, image in iter_frames(
                scene, cameras, options.shading or file_shading or "phong", renderer=renderer
            ):
                writer.append_data(image)  # type: ignore[arg-type]
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path
