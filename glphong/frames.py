"""A rendered frame with several channels (docs/conventions.md section 11): colour, alpha, depth,
normals, ids.

`Renderer.render(scene, outputs=(...))` returns a `Frame`; without `outputs` it returns the
colour array alone. Every channel is row 0 on top, pixel centres as for colour.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from .errors import InvalidTypeError, InvalidValueError, describe

#: The channels a renderer can produce, and what each holds.
CHANNELS: dict[str, str] = {
    "color": "(H, W, 3) float32 in [0, 1] (uint8 where asked), RGB",
    "alpha": "(H, W) float32 in [0, 1]: 1 where a surface covers the pixel centre, else 0",
    "depth": "(H, W) float32: distance along the viewing axis from the eye, world units; inf "
    "where nothing is drawn",
    "normal": "(H, W, 3) float32: unit world-space normal used for lighting; 0 where nothing",
    "object_id": "(H, W) int32: index into scene.objects; -1 where nothing",
}


def parse_outputs(outputs) -> tuple[str, ...]:
    """`outputs` as a tuple of channel names, each once, in the caller's order: a sequence of
    names or one comma-separated string ("color,depth")."""
    if isinstance(outputs, str):
        names = [n.strip() for n in outputs.split(",") if n.strip()]
    else:
        try:
            names = list(outputs)
        except TypeError:
            raise InvalidTypeError(
                f"outputs: expected a sequence of channel names from "
                f"{', '.join(CHANNELS)}, got {describe(outputs)}"
            ) from None
    if not names:
        raise InvalidValueError(f"outputs: expected at least one of {', '.join(CHANNELS)}, got none")
    seen = []
    for name in names:
        if not isinstance(name, str) or name not in CHANNELS:
            raise InvalidValueError(
                f"outputs: expected channel names from {', '.join(CHANNELS)}, got {name!r}"
            )
        if name not in seen:
            seen.append(name)
    return tuple(seen)


class Frame(Mapping[str, np.ndarray]):
    """The channels of one rendered frame: attributes ``frame.color``, ``frame.depth``, ...
    for the channels asked for, and a read-only mapping view (``frame["depth"]``,
    ``dict(frame)``, ``"normal" in frame``). A channel not asked for is an AttributeError
    naming the ones there are."""

    __slots__ = ("_channels",)
    _channels: dict[str, np.ndarray]

    def __init__(self, channels: Mapping[str, np.ndarray]):
        for name in channels:
            if name not in CHANNELS:
                raise InvalidValueError(
                    f"Frame: unknown channel {name!r}; channels are {', '.join(CHANNELS)}"
                )
        object.__setattr__(self, "_channels", dict(channels))

    def __getattr__(self, name: str) -> np.ndarray:
        channels = object.__getattribute__(self, "_channels")
        if name in channels:
            return channels[name]
        if name in CHANNELS:
            raise AttributeError(
                f"Frame: channel {name!r} was not asked for (this frame has "
                f"{', '.join(channels) or 'none'}; pass outputs=(..., {name!r}))"
            )
        raise AttributeError(name)

    def __setattr__(self, name, value):
        raise AttributeError("Frame: read-only")

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._channels[name]
        except KeyError:
            raise KeyError(f"{name!r}: this frame has {', '.join(self._channels)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._channels)

    def __len__(self) -> int:
        return len(self._channels)

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the frame."""
        first = next(iter(self._channels.values()))
        return int(first.shape[0]), int(first.shape[1])

    def __repr__(self) -> str:
        h, w = self.shape
        return f"Frame({w}x{h}: {', '.join(self._channels)})"


def empty_channels(
    names: Sequence[str], height: int, width: int, background: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Each named channel for a frame where nothing is drawn (the values docs/conventions.md section 11 gives
    uncovered pixels), for renderers to fill in."""
    out: dict[str, np.ndarray] = {}
    for name in names:
        if name == "color":
            out[name] = np.empty((height, width, 3), np.float32)
            out[name][:] = np.zeros(3) if background is None else background
        elif name == "alpha":
            out[name] = np.zeros((height, width), np.float32)
        elif name == "depth":
            out[name] = np.full((height, width), np.inf, np.float32)
        elif name == "normal":
            out[name] = np.zeros((height, width, 3), np.float32)
        elif name == "object_id":
            out[name] = np.full((height, width), -1, np.int32)
    return out
