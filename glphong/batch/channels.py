"""The channels of a batch frame: what is drawn, where each file goes, how it is encoded.

One render call per view draws every channel asked for (`Renderer.render(scene, shading,
outputs=...)`, docs/conventions.md section 11). The files of frame k, relative to the model's
folder:

- colour: ``images/0000k.png``, RGB; RGBA (straight alpha, 0 exactly where nothing is drawn)
  where alpha is asked for, the background then transparent black as with
  ``glphong render --transparent``;
- depth: ``depth/0000k.npy`` (float32, world units along the viewing axis, 0 where nothing is
  drawn, as nerfstudio and BOP read "no depth"; the API's arrays hold inf there) or
  ``depth/0000k.png`` (16-bit, `glphong.save_depth`'s layout: round(depth * scale), 0 where
  nothing, the scale in the text chunk ``glphong:depth_scale``; one scale for every frame of a
  model, from its bounding sphere: `depth_png_scale`);
- normals: ``normals/0000k.png``, (n + 1) / 2 in 8-bit RGB, black where nothing (`save_normals`);
- object ids: ``ids/0000k.png``, id + 1 in an indexed PNG (16-bit past 254 objects; `save_ids`),
  and once per model ``ids.json``, the table from id to object name (`id_table`).

Each is listed in the frame's entry of transforms.json under `FRAME_KEYS`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..channels import depth_scale as _depth_scale
from ..channels import encode_depth, encode_ids, encode_normals, normal_pixels
from ..errors import InvalidValueError
from ..images import rgba_pixels
from .writing import encode_png_rgb, png_complete

#: The channels a batch can be asked for, named as the renderer's `outputs` name them.
CHANNELS = ("color", "alpha", "depth", "normal", "object_id")
#: The table from object id to object name, beside ``ids/`` in a model's folder.
IDS_FILE = "ids.json"
#: Those this version of the renderer draws.
SUPPORTED_CHANNELS = CHANNELS
#: Each channel's folder and file suffix inside a model's folder (alpha is in the colour PNG;
#: depth's suffix is the batch's depth format).
CHANNEL_FILES = {
    "color": ("images", ".png"),
    "depth": ("depth", ".npy"),
    "normal": ("normals", ".png"),
    "object_id": ("ids", ".png"),
}
#: How depth maps can be written: float32 .npy, or 16-bit .png.
DEPTH_FORMATS = ("npy", "png")
#: The key of each channel's file in a frame of transforms.json (nerfstudio's names for colour
#: and depth; glphong's for normals and ids).
FRAME_KEYS = {
    "color": "file_path",
    "depth": "depth_file_path",
    "normal": "normal_file_path",
    "object_id": "object_id_file_path",
}


def id_table(scene, model=None) -> dict:
    """The ``ids.json`` document of `scene` (read from the file `model`, or None): for each
    object, in the scene's order (docs/conventions.md section 11), its id (the value of the
    object_id channel; the ids PNG holds id + 1), and its name (the file's node, OBJ material or
    ``[[objects]]`` name; where the object has none, the file's stem, or "object" without a
    file, with ``#k`` for the k-th of several)."""
    stem = Path(str(model)).stem if model is not None else "object"
    objects = scene.objects
    return {
        "background": {"id": -1, "png_value": 0},
        "objects": [
            {
                "id": k,
                "png_value": k + 1,
                "name": obj.name or (stem if len(objects) == 1 else f"{stem}#{k}"),
            }
            for k, obj in enumerate(objects)
        ],
    }


def check_outputs(outputs: Sequence[str] | str) -> list[str]:
    """`outputs` validated: names from CHANNELS (a sequence, or one comma-separated string),
    each once; "color" first where it is not named, as colour is always written (alpha goes
    into the colour PNG, which makes it RGBA)."""
    if isinstance(outputs, str):
        outputs = [o.strip() for o in outputs.split(",") if o.strip()]
    outputs = list(outputs)
    if outputs and "color" not in outputs:
        outputs.insert(0, "color")
    unknown = [o for o in outputs if o not in CHANNELS]
    if unknown or not outputs:
        raise InvalidValueError(
            f"outputs (--outputs): expected names from {','.join(CHANNELS)}, "
            f"got {', '.join(map(repr, unknown)) or 'nothing'}"
        )
    if len(set(outputs)) != len(outputs):
        raise InvalidValueError(f"outputs (--outputs): expected each channel once, got {','.join(outputs)}")
    missing = [o for o in outputs if o not in SUPPORTED_CHANNELS]
    if missing:
        raise InvalidValueError(
            f"outputs (--outputs): this version of glphong does not draw {','.join(missing)}"
        )
    return outputs


def check_depth_format(depth_format: str, outputs: Sequence[str]) -> str:
    """`depth_format` ("npy" or "png") checked, and refused where depth is not asked for."""
    if depth_format not in DEPTH_FORMATS:
        raise InvalidValueError(
            f"depth_format (--depth-format): expected one of {', '.join(DEPTH_FORMATS)}, got {depth_format!r}"
        )
    if depth_format != "npy" and "depth" not in outputs:
        raise InvalidValueError(
            f"depth_format (--depth-format): only with depth in --outputs, got {depth_format!r} "
            f"with --outputs {','.join(outputs)}"
        )
    return depth_format


def channel_paths(index: int, outputs: Sequence[str], depth_format: str = "npy") -> dict[str, str]:
    """The file of each channel of frame `index` that has one, relative to the model's
    folder (``images/00000.png`` for colour, RGBA where alpha is among `outputs`)."""
    paths = {}
    for name in outputs:
        if name in CHANNEL_FILES:
            folder, suffix = CHANNEL_FILES[name]
            if name == "depth":
                suffix = f".{depth_format}"
            paths[name] = f"{folder}/{index:05d}{suffix}"
    return paths


def frame_entry(index: int, outputs: Sequence[str], depth_format: str = "npy") -> dict[str, str]:
    """The file keys of frame `index` in transforms.json (`FRAME_KEYS`)."""
    return {FRAME_KEYS[name]: rel for name, rel in channel_paths(index, outputs, depth_format).items()}


def add_channel_files(doc: dict, outputs: Sequence[str], depth_format: str = "npy", scale=None) -> dict:
    """`doc` (a transforms.json document whose frames are the batch's frames 0, 1, ...) with
    each frame's channel files (`frame_entry`) and, where depth is written, the top-level
    ``depth_unit_scale_factor`` (world units per stored value: 1 for .npy, 1 / `scale` for
    16-bit PNGs, nerfstudio's name for it)."""
    for k, frame in enumerate(doc["frames"]):
        frame.update(frame_entry(k, outputs, depth_format))
    if "depth" in outputs:
        doc["depth_unit_scale_factor"] = 1.0 if depth_format == "npy" else 1.0 / float(scale)
    return doc


def depth_png_scale(scene, cameras: Sequence) -> float:
    """The scale (counts per world unit) of every 16-bit depth PNG of `scene` seen from
    `cameras`: the largest power of ten at which the farthest a point of the model can be
    (eye to the centre of its bounding sphere, plus the radius) fits in 16 bits
    (`glphong.channels.depth_scale`)."""
    centre, radius = scene.bounding_sphere()
    far = max(float(np.linalg.norm(np.asarray(cam.eye) - centre)) + float(radius) for cam in cameras)
    return _depth_scale(np.full((1, 1), far, np.float32))


def draw_frame(renderer, scene, shading: str, outputs: Sequence[str]):
    """One frame of `scene`: the (H, W, 3) uint8 colour image where only colour is asked for
    (the renderer's fastest path: the pixels as read back); otherwise a `glphong.Frame` of
    `outputs` from one render call (colour uint8), the background transparent black where
    alpha is asked for (as ``glphong render --transparent`` draws it)."""
    outputs = tuple(outputs)
    if outputs == ("color",):
        return renderer.render(scene, shading, dtype=np.uint8)
    if "alpha" in outputs:
        scene = replace(scene, background=np.zeros(3), background_alpha=0.0)
    return renderer.render(scene, shading, dtype=np.uint8, outputs=outputs)


def encode_channels(
    frame, paths: Mapping[str, str], level: int, depth_scale: float | None = None
) -> dict[str, bytes]:
    """The files of one frame, {channel: bytes}, one for each channel in `paths` (as
    `channel_paths` names them; each encoded by its suffix): colour as an RGB PNG at zlib
    `level`, or RGBA where `frame` has alpha (straight alpha: the colour over transparent black
    divided by it, as `glphong.save_png` writes it); depth, normals and ids as
    `glphong.save_depth` (a PNG at `depth_scale` counts per unit; a .npy with 0, not inf, where
    nothing is drawn), `save_normals` (its pixels,
    encoded as colour is) and `save_ids` write them."""
    if isinstance(frame, np.ndarray):
        frame = {"color": frame}
    files: dict[str, bytes] = {}
    for name, rel in paths.items():
        if name not in frame:
            raise InvalidValueError(f"outputs (--outputs): the frame has no {name!r} channel")
        suffix = Path(rel).suffix
        if name == "color":
            pixels = frame["color"]
            if "alpha" in frame:
                pixels = rgba_pixels(pixels, frame["alpha"], premultiplied=True)
            files[name] = encode_png_rgb(pixels, level)
        elif name == "depth":
            depth = frame["depth"]
            if suffix == ".npy":  # datasets mark "no depth" with 0 (nerfstudio, BOP), not inf
                depth = np.where(np.isfinite(depth), depth, np.float32(0))
            files[name] = encode_depth(depth, suffix, scale=depth_scale if suffix == ".png" else None)
        elif name == "normal":  # the pixels save_normals writes, through the fast encoder
            normal = frame["normal"]
            files[name] = (
                encode_png_rgb(normal_pixels(normal), level)
                if suffix == ".png"
                else encode_normals(normal, suffix)
            )
        elif name == "object_id":
            files[name] = encode_ids(frame["object_id"], suffix)
        else:
            raise InvalidValueError(f"outputs (--outputs): no file for {name!r}")
    return files


def frame_complete(folder: Path, index: int, outputs: Sequence[str], depth_format: str = "npy") -> bool:
    """Whether every file of frame `index` is on disk and whole (what --resume skips). A
    colour PNG must also be RGBA exactly where alpha is asked for."""
    for name, rel in channel_paths(index, outputs, depth_format).items():
        path = folder / rel
        whole = png_complete(path) if rel.endswith(".png") else path.is_file()
        if whole and name == "color":
            whole = _png_colour_type(path) == (6 if "alpha" in outputs else 2)
        if not whole:
            return False
    return True


def _png_colour_type(path: Path) -> int | None:
    """The colour type in a PNG's header (2 RGB, 6 RGBA), or None where unreadable."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(26)
    except OSError:
        return None
    return head[25] if len(head) == 26 and head[12:16] == b"IHDR" else None
