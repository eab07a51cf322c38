"""What the benchmarks share: the scenes of bench/scenes.py, a ring of cameras, and guards for
features that an older commit lacks (asv skips a benchmark whose setup raises
NotImplementedError)."""

from __future__ import annotations

import importlib
import importlib.util
import math
from dataclasses import replace
from pathlib import Path
from types import ModuleType

import numpy as np

import glphong

SCENES_FILE = Path(__file__).resolve().parent.parent / "bench" / "scenes.py"
_scenes: ModuleType | None = None


def scenes() -> ModuleType:
    """bench/scenes.py of this checkout, loaded from its file (neither bench/ nor the
    repository's top goes on sys.path, so `import glphong` stays the commit asv installed)."""
    global _scenes
    if _scenes is None:
        spec = importlib.util.spec_from_file_location("glphong_bench_scenes", SCENES_FILE)
        if spec is None or spec.loader is None:
            raise ImportError(f"cannot load the benchmark scenes from {SCENES_FILE}")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _scenes = module
    return _scenes


def require(*names: str) -> None:
    """Raise NotImplementedError unless the installed glphong has every one of `names`:
    attributes of the package ("Object", "CHANNELS") or modules ("glphong.batch")."""
    for name in names:
        if name.startswith("glphong."):
            try:
                importlib.import_module(name)
            except ImportError as exc:
                raise NotImplementedError(f"this glphong has no {name}") from exc
        elif not hasattr(glphong, name):
            raise NotImplementedError(f"this glphong has no glphong.{name}")


def close_renderer(benchmark) -> None:
    """Close `benchmark.renderer` where its setup got that far: asv runs teardown after a
    setup that raised NotImplementedError too."""
    renderer = getattr(benchmark, "renderer", None)
    if renderer is not None:
        renderer.close()


def stand_in() -> glphong.Scene:
    """The course scene's stand-in: a bumpy coloured sphere of 10,000 triangles, 3 point
    lights, Phong, 512x512 (bench/scenes.generated_like_course)."""
    return scenes().generated_like_course()


def cone_cameras(camera, count: int = 24, degrees: float = 10.0) -> list:
    """`count` cameras whose eyes circle the view direction of `camera` at `degrees` off it,
    the same distance from the same target: each frame sees about what `camera` sees, so an
    orbit frame differs from a still one only in being a new camera."""
    eye = np.asarray(camera.eye, dtype=float)
    target = np.asarray(camera.target, dtype=float)
    offset = eye - target
    dist = float(np.linalg.norm(offset))
    axis = offset / dist
    side = np.cross(axis, np.asarray(camera.up, dtype=float))
    side /= np.linalg.norm(side)
    other = np.cross(axis, side)
    tilt = math.radians(degrees)
    cameras = []
    for k in range(count):
        turn = 2 * math.pi * k / count
        towards = axis * math.cos(tilt) + math.sin(tilt) * (side * math.cos(turn) + other * math.sin(turn))
        cameras.append(replace(camera, eye=tuple(target + dist * towards)))
    return cameras
