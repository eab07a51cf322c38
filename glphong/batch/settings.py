"""What decides a model's frames, written into its folder so that ``--resume`` can tell a
folder to finish from one made with other settings.

Before its first frame, a model's folder gets ``batch.json``: the views, size, field of view,
shading, samples, channels, depth format, lights, shader folder and the SHA-256 of the model
file. ``--resume`` compares it with the run's own before anything is written and refuses,
naming the first setting that differs, rather than mixing frames of two settings in one
folder or calling a folder made with others "already done".
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import GlphongError
from ..scene import DirectionalLight, PointLight, SpotLight
from .channels import CHANNEL_FILES
from .views import View

#: The file of a model's folder that holds its settings.
SETTINGS_FILE = "batch.json"
#: The layout of that file; a folder of another layout is refused by --resume.
SETTINGS_FORMAT = 1
#: Files of a model's folder a batch writes besides its frames.
FOLDER_FILES = (SETTINGS_FILE, "transforms.json", "ids.json")
#: A frame's file name (`channels.channel_paths`).
_FRAME_NAME = re.compile(r"\d{5}\.(png|npy)")

#: How each setting is named in a refusal: the flags that set it.
_LABELS = {
    "format": "the layout of batch.json",
    "model": "the model file's content (SHA-256)",
    "views": "the views (--orbit, --random, --seed, --hemisphere, --elevation, --views)",
    "size": "--size",
    "fov": "--fov",
    "shading": "--shading",
    "samples": "--samples",
    "outputs": "--outputs",
    "depth_format": "--depth-format",
    "lights": "--light",
    "added_lights": "--sun",
    "shadows": "--shadows",
    "shaders": "--shaders (the folder's programs)",
    "randomize": "--randomize (with --seed, --randomize-config, --backgrounds)",
}


def file_digest(path: str | Path) -> str | None:
    """The SHA-256 (hex) of the file at `path`, or None where it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return None
    return digest.hexdigest()


def _folder_digest(folder: str | None) -> str | None:
    if folder is None:
        return None
    digest = hashlib.sha256()
    root = Path(folder)
    for p in sorted(q for q in root.rglob("*") if q.is_file()):
        digest.update(str(p.relative_to(root)).encode() + b"\0")
        digest.update((file_digest(p) or "").encode())
    return digest.hexdigest()


def _view_record(view: View) -> dict[str, Any]:
    record: dict[str, Any] = {}
    for key in ("direction", "eye", "target", "up", "fov"):
        value = getattr(view, key)
        if value is not None:
            record[key] = float(value) if isinstance(value, (int, float)) else [float(x) for x in value]
    return record


def _light_record(light) -> dict[str, Any]:
    record = _kind_record(light)
    if getattr(light, "range", None) is not None:
        record["range"] = float(light.range)
    if getattr(light, "shadow", False):
        record["shadow"] = True
    return record


def _kind_record(light) -> dict[str, Any]:
    if isinstance(light, PointLight):
        return {
            "point": [float(x) for x in light.position],
            "intensity": [float(x) for x in light.intensity],
            "attenuation": [float(x) for x in light.attenuation],
        }
    if isinstance(light, SpotLight):
        return {
            "spot": [float(x) for x in light.position],
            "direction": [float(x) for x in light.direction],
            "cones": [float(light.inner_cone), float(light.outer_cone)],
            "intensity": [float(x) for x in light.intensity],
            "attenuation": [float(x) for x in light.attenuation],
        }
    assert isinstance(light, DirectionalLight)
    return {"sun": [float(x) for x in light.direction], "intensity": [float(x) for x in light.intensity]}


def model_settings(model: str | Path, views: Sequence[View], options) -> dict[str, Any]:
    """The settings that decide the frames of `model` (a file) seen from `views` with
    `options` (a `BatchOptions`), as ``batch.json`` holds them. What only changes how files
    are encoded (PNG level, threads, workers, backend) is not among them."""
    doc = {
        "format": SETTINGS_FORMAT,
        "model": {"file": Path(model).name, "sha256": file_digest(model)},
        "views": [_view_record(v) for v in views],
        "size": [options.width, options.height],
        "fov": options.fov,
        "shading": options.shading,
        "samples": options.samples,
        "outputs": list(options.outputs),
        "depth_format": options.depth_format,
        "lights": "the model's, fixed in the world"
        if options.lights is None
        else [_light_record(light) for light in options.lights],
        "added_lights": [_light_record(light) for light in options.added_lights],
        # Only where asked, so that a folder made before --shadows existed still resumes.
        **({"shadows": True} if options.shadows else {}),
        "shaders": _folder_digest(options.shader_dir),
        "randomize": None
        if not options.randomize
        else {
            "what": list(options.randomize),
            "seed": options.seed,
            "ranges": None if options.randomize_ranges is None else dict(options.randomize_ranges),
            "backgrounds": _folder_digest(options.backgrounds),
        },
    }
    return json.loads(json.dumps(doc))  # as it reads back: lists, not tuples


def settings_bytes(settings: dict[str, Any]) -> bytes:
    return (json.dumps(settings, indent=1) + "\n").encode()


def _show(key: str, value: Any) -> str:
    if value is None:
        return "not given"
    if key == "size" and isinstance(value, list) and len(value) == 2:
        return f"{value[0]}x{value[1]}"
    if key == "views" and isinstance(value, list):
        return f"{len(value)} views"
    if key == "model" and isinstance(value, dict):
        return str(value.get("sha256"))[:12]
    if key in ("lights", "added_lights") and isinstance(value, list):
        return f"{len(value)} given"
    if key == "outputs" and isinstance(value, list):
        return ",".join(map(str, value))
    return json.dumps(value)


def settings_difference(old: Any, new: dict[str, Any]) -> str | None:
    """The first setting in which `old` (a folder's batch.json) differs from `new`, in words
    (the flag, what the folder has, what the run has), or None where they agree."""
    if not isinstance(old, dict):
        return "batch.json: not a settings object"
    for key, label in _LABELS.items():
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if key == "views" and isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
            k = next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)
            return f"{label}: view {k} differs ({json.dumps(a[k])} there, {json.dumps(b[k])} now)"
        return f"{label}: {_show(key, a)} there, {_show(key, b)} now"
    return None


def has_frames(folder: Path) -> bool:
    """Whether `folder` holds any file a batch writes (frames, transforms.json, ...)."""
    if any((folder / name).is_file() for name in FOLDER_FILES):
        return True
    for sub, _ in CHANNEL_FILES.values():
        d = folder / sub
        if d.is_dir() and any(_FRAME_NAME.fullmatch(p.name) for p in d.iterdir()):
            return True
    return False


def check_resume(folder: Path, settings: dict[str, Any]) -> None:
    """Raise, in one line, where `folder` holds frames made with other `settings` than these
    (or without a batch.json saying what made them); pass where it is empty or agrees."""
    if not folder.is_dir() or not has_frames(folder):
        return
    path = folder / SETTINGS_FILE
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise GlphongError(
            f"--resume: {folder} has frames but no {SETTINGS_FILE} saying what made them (an earlier "
            f"glphong); render it again without --resume, or into another -o folder"
        ) from None
    except (OSError, ValueError) as exc:
        raise GlphongError(
            f"--resume: {path}: unreadable ({exc}); render it again without --resume"
        ) from None
    difference = settings_difference(old, settings)
    if difference is not None:
        raise GlphongError(
            f"--resume: {folder} was made with other settings, {difference}; use the same options, "
            f"or render it again without --resume, or into another -o folder"
        )


def clear_model_folder(folder: Path) -> int:
    """Delete what an earlier run wrote in a model's `folder` (its frames, named as
    `channels.channel_paths` names them, batch.json, transforms.json, ids.json), so that a run
    without --resume leaves only its own; other files stay. How many were removed."""
    from .datasets import clear_dataset_files

    removed = 0
    if not folder.is_dir():
        return removed
    removed += clear_dataset_files(folder)
    for name in FOLDER_FILES:
        p = folder / name
        if p.is_file():
            p.unlink()
            removed += 1
    for sub, _ in CHANNEL_FILES.values():
        d = folder / sub
        if d.is_dir():
            for p in d.iterdir():
                if _FRAME_NAME.fullmatch(p.name) and p.is_file():
                    p.unlink()
                    removed += 1
    return removed
