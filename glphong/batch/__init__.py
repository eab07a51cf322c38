"""Batch rendering: many views of many models to disk, with the cameras written down.

    from glphong import batch
    batch.render_models(["meshes/"], "out", batch.orbit(24))      # out/<name>/images/00000.png ...
    for i, camera, image in batch.iter_frames(scene, cameras):    # frames without writing
        ...

Each model folder gets images/00000.png ... and a transforms.json (docs/conventions.md section 12); the run's
manifest.jsonl has a line per model. `glphong batch` and `glphong turntable` are the command
line (glphong/batch/cli.py).
"""

from .engine import (
    BatchOptions,
    BatchResult,
    ModelJob,
    find_models,
    iter_frames,
    iter_models,
    load_model,
    model_jobs,
    render_model,
    render_views,
    view_cameras,
)
from .models import render_models
from .views import (
    DEFAULT_FOV,
    View,
    camera_to_world,
    framing_distance,
    intrinsics,
    load_views,
    orbit,
    random_views,
    transforms,
)
from .writing import DEFAULT_PNG_LEVEL, encode_png_rgb, merge_manifests, read_manifest

__all__ = [
    "BatchOptions",
    "BatchResult",
    "ModelJob",
    "find_models",
    "iter_frames",
    "iter_models",
    "load_model",
    "model_jobs",
    "render_model",
    "render_models",
    "render_views",
    "view_cameras",
    "DEFAULT_FOV",
    "View",
    "camera_to_world",
    "framing_distance",
    "intrinsics",
    "load_views",
    "orbit",
    "random_views",
    "transforms",
    "DEFAULT_PNG_LEVEL",
    "encode_png_rgb",
    "merge_manifests",
    "read_manifest",
]
