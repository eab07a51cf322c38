"""Image comparison (docs/conventions.md section 6): max and mean absolute difference, PSNR, the fraction of
pixels over a tolerance, and a heat map of where two images differ; and the agreement of the
channels beyond colour (docs/conventions.md section 11: `compare_channels`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from . import validate as _v
from .errors import InvalidValueError

#: The heat map's white: this quantile of the pixels that differ (`Diff.heat_scale`).
HEAT_QUANTILE = 0.99


def heat_colors(t: np.ndarray) -> np.ndarray:
    """The heat map's colours for `t` (any shape; 0 black, through red and yellow, to white
    at 1 and above): shape ``t.shape + (3,)``, float32."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    return np.stack([np.clip(3 * t, 0, 1), np.clip(3 * t - 1, 0, 1), np.clip(3 * t - 2, 0, 1)], -1).astype(
        np.float32
    )


@dataclass(frozen=True, eq=False)
class Diff:
    """The difference of two (H, W, 3) images with values in [0, 1].

    `pixel_error` is each pixel's largest absolute channel difference, (H, W) float64.
    `mask` (H, W) bool, if given, limits every figure to those pixels. `channel_error`
    (H, W, 3), the absolute difference of every channel, feeds `mean_abs` and `psnr`; when
    absent they use `pixel_error` alone.
    """

    pixel_error: np.ndarray
    mask: np.ndarray | None = None
    channel_error: np.ndarray | None = field(default=None, repr=False)

    def _values(self) -> np.ndarray:
        return self.pixel_error if self.mask is None else self.pixel_error[self.mask]

    @property
    def max_abs(self) -> float:
        """Largest absolute difference of any channel of any pixel."""
        v = self._values()
        return float(v.max()) if v.size else 0.0

    @property
    def mean_abs(self) -> float:
        """Mean absolute difference over all channels of all (masked) pixels."""
        v = self._channel_errors()
        return float(v.mean()) if v.size else 0.0

    @property
    def psnr(self) -> float:
        """Peak signal-to-noise ratio in dB for peak 1.0; inf for identical images."""
        v = self._channel_errors()
        mse = float(np.mean(v**2)) if v.size else 0.0
        return math.inf if mse == 0 else 10.0 * math.log10(1.0 / mse)

    def frac_over(self, tol: float = 2 / 255) -> float:
        """Fraction of (masked) pixels whose largest channel difference exceeds `tol`."""
        v = self._values()
        return float(np.count_nonzero(v > tol + 1e-9) / v.size) if v.size else 0.0

    def heat_scale(self, quantile: float = HEAT_QUANTILE) -> float:
        """The difference the heat map shows as white: the `quantile` of the (masked) pixels
        that differ at all, at least 4/255, so that a few outliers do not turn the rest of
        the map black."""
        v = self._values()
        v = v[v > 0]
        top = float(np.quantile(v, quantile)) if v.size else 0.0
        return max(top, 4 / 255)

    def heatmap(self, scale: float | None = None) -> np.ndarray:
        """(H, W, 3) float32 image: black where equal, through red and yellow to white at
        `scale` and beyond (default: `heat_scale`, a robust top); `heat_colors` is the map."""
        top = scale if scale is not None else self.heat_scale()
        out = heat_colors(self.pixel_error / top)
        if self.mask is not None:
            out[~self.mask] = 0.15
        return out

    def summary(self, tol: float = 2 / 255) -> str:
        return (
            f"max_abs={self.max_abs:.4f} ({self.max_abs * 255:.1f}/255)  mean_abs={self.mean_abs:.5f}  "
            f"psnr={self.psnr:.2f} dB  over {tol * 255:.0f}/255: {100 * self.frac_over(tol):.3f}%"
        )

    def _channel_errors(self) -> np.ndarray:
        errors = self.pixel_error if self.channel_error is None else self.channel_error
        return errors if self.mask is None else errors[self.mask]


def compare(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> Diff:
    """Compare two images of the same shape (H, W, 3), values in [0, 1] (uint8 is read as
    0..255). `mask`: optional (H, W) bool selecting the pixels to measure."""
    a = _image("a", a)
    b = _image("b", b)
    if a.shape != b.shape:
        raise InvalidValueError(f"b: expected the shape of a {a.shape}, got {b.shape}")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != a.shape[:2]:
            raise InvalidValueError(f"mask: expected shape {a.shape[:2]}, got {mask.shape}")
    channels = np.abs(a - b)
    return Diff(channels.max(axis=2), mask, channels)


def side_by_side(a: np.ndarray, b: np.ndarray, diff: Diff | None = None) -> np.ndarray:
    """One (H, 3 W, 3) float32 picture: `a` | `b` | the heat map of their difference (the
    comparison picture of docs/conventions.md section 6: GPU | CPU | heat map)."""
    a = _image("a", a)
    b = _image("b", b)
    if diff is None:
        diff = compare(a, b)
    return np.concatenate([np.clip(a, 0, 1), np.clip(b, 0, 1), diff.heatmap()], axis=1).astype(np.float32)


def _image(name: str, img) -> np.ndarray:
    raw = _v.to_numpy(name, img, "an image of shape (H, W, 3)")
    arr = _v.as_array(name, raw, ("H", "W", 3))
    return arr / 255.0 if raw.dtype == np.uint8 else arr


# -- channels beyond colour (docs/conventions.md section 11) -------------------------------------------

#: Per-pixel tolerance of each channel against the oracle (docs/conventions.md section 11): alpha equal as an
#: 8-bit PNG holds it, ids exactly, depth relative, normal per component.
CHANNEL_TOLERANCES = {"alpha": 0.5 / 255, "object_id": 0.0, "depth": 1e-4, "normal": 1e-3}
#: docs/conventions.md section 11: each channel agrees on at least 99.5% of its pixels.
CHANNEL_MIN_SHARE = 0.995


@dataclass(frozen=True)
class ChannelAgreement:
    """How far one channel of two frames agrees. `share`: the fraction of the `pixels`
    measured whose difference is within `tol` (alpha and object_id: every pixel; depth and
    normal: the pixels drawn in both frames); `worst`: the largest difference there (depth:
    relative; normal: largest component; object_id: 1 where any id differs)."""

    channel: str
    share: float
    worst: float
    tol: float
    pixels: int

    def ok(self, min_share: float = CHANNEL_MIN_SHARE) -> bool:
        return self.share >= min_share

    def summary(self) -> str:
        where = "of pixels" if self.channel in ("alpha", "object_id") else "of pixels drawn in both"
        if self.channel == "object_id":
            return f"equal on {100 * self.share:.3f}% {where}"
        if self.channel == "alpha":
            return (
                f"equal (within {self.tol * 255:g}/255) on {100 * self.share:.3f}% {where}, "
                f"max {self.worst:.3g}"
            )
        rel = " relative" if self.channel == "depth" else ""
        return (
            f"within {self.tol:g}{rel} on {100 * self.share:.3f}% {where} ({self.pixels}), "
            f"max {self.worst:.3g}"
        )


def compare_channels(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> dict[str, ChannelAgreement]:
    """The agreement of every channel beyond colour that frames `a` and `b` (a `glphong.Frame`
    or a mapping of channel arrays, e.g. GPU and oracle) both have, by channel name, in the
    order alpha, depth, normal, object_id."""
    out: dict[str, ChannelAgreement] = {}
    for name in ("alpha", "depth", "normal", "object_id"):
        if name not in a or name not in b:
            continue
        x, y = np.asarray(a[name]), np.asarray(b[name])
        if x.shape != y.shape:
            raise InvalidValueError(f"b: expected {name} of shape {x.shape} like a's, got {y.shape}")
        tol = CHANNEL_TOLERANCES[name]
        if name == "alpha":
            err = np.abs(x.astype(np.float64) - y)
        elif name == "object_id":
            err = (x != y).astype(np.float64)
        elif name == "depth":
            both = np.isfinite(x) & np.isfinite(y)
            err = np.abs(x[both].astype(np.float64) - y[both]) / np.maximum(np.abs(y[both]), 1e-30)
        else:
            both = x.any(axis=2) & y.any(axis=2)
            err = np.abs(x[both].astype(np.float64) - y[both]).max(axis=1)
        n = int(err.size)
        share = float(np.count_nonzero(err <= tol + 1e-12) / n) if n else 1.0
        out[name] = ChannelAgreement(name, share, float(err.max()) if n else 0.0, tol, n)
    return out
