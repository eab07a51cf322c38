"""The channels of a batch frame: what is drawn, where each file goes, how it is encoded.

Colour is what the renderer draws today. Depth, normals, object ids and alpha come with the
renderer's outputs beyond colour (`Renderer.render(scene, shading, outputs=...)` returning a
`glphong.Frame`, docs/conventions.md section 11); `draw_frame` and `encode_channels` are the two places that
then learn them, and `check_outputs` refuses them until then.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import InvalidValueError
from .writing import encode_png_rgb, png_complete

#: The channels a batch can be asked for, named as the renderer's `outputs` name them.
CHANNELS = ("color", "alpha", "depth", "normal", "object_id")
#: Those this version of the renderer draws.
SUPPORTED_CHANNELS = ("color",)
#: Each channel's folder and file suffix inside a model's folder.
CHANNEL_FILES = {
    "color": ("images", ".png"),
    "alpha": ("alpha", ".png"),
    "depth": ("depth", ".npy"),
    "normal": ("normals", ".png"),
    "object_id": ("ids", ".png"),
}


def check_outputs(outputs: Sequence[str]) -> list[str]:
    """`outputs` validated: names from CHANNELS, each once, "color" among them, and only
    those this version draws (for the others a clear error naming --outputs)."""
    if isinstance(outputs, str):
        outputs = [o.strip() for o in outputs.split(",") if o.strip()]
    outputs = list(outputs)
    unknown = [o for o in outputs if o not in CHANNELS]
    if unknown or not outputs:
        raise InvalidValueError(
            f"outputs (--outputs): expected names from {','.join(CHANNELS)}, "
            f"got {', '.join(map(repr, unknown)) or 'nothing'}"
        )
    if len(set(outputs)) != len(outputs) or "color" not in outputs:
        raise InvalidValueError(
            f"outputs (--outputs): expected each channel once, color among them, got {','.join(outputs)}"
        )
    missing = [o for o in outputs if o not in SUPPORTED_CHANNELS]
    if missing:
        raise InvalidValueError(
            f"outputs (--outputs): {','.join(missing)} need the renderer's "
            f"outputs beyond colour (Renderer.render(outputs=...)), which this "
            f"version of glphong does not have; use --outputs color"
        )
    return outputs


def channel_paths(index: int, outputs: Sequence[str]) -> dict[str, str]:
    """The file of each channel of frame `index`, relative to the model's folder
    (``images/00000.png`` for colour)."""
    return {o: f"{CHANNEL_FILES[o][0]}/{index:05d}{CHANNEL_FILES[o][1]}" for o in outputs}


def draw_frame(renderer, scene, shading: str, outputs: Sequence[str]):
    """One frame of `scene`: the (H, W, 3) uint8 colour image where only colour is asked for
    (the renderer's fastest path: the pixels as read back). With the renderer's outputs beyond
    colour: ``renderer.render(scene, shading, outputs=tuple(outputs))``."""
    return renderer.render(scene, shading, dtype=np.uint8)


def encode_channels(frame, outputs: Sequence[str], level: int) -> dict[str, bytes]:
    """The files of one frame, {channel: bytes}: colour as an RGB PNG at zlib `level`. With the
    renderer's outputs beyond colour, `frame` is a `glphong.Frame` and the others are encoded
    here too (alpha and ids as PNG, depth as .npy by `glphong.save_depth`'s rules, normals as
    (n + 1) / 2 in an RGB PNG, docs/conventions.md section 11)."""
    color = frame if isinstance(frame, np.ndarray) else frame.color
    files = {"color": encode_png_rgb(color, level)}
    for name in outputs:
        if name not in files:
            raise InvalidValueError(f"outputs (--outputs): this version cannot write {name!r}")
    return files


def frame_complete(folder: Path, index: int, outputs: Sequence[str]) -> bool:
    """Whether every file of frame `index` is on disk and whole (what --resume skips)."""
    for rel in channel_paths(index, outputs).values():
        path = folder / rel
        whole = png_complete(path) if rel.endswith(".png") else path.is_file()
        if not whole:
            return False
    return True
