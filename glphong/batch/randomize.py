"""Domain randomisation of a batch, per view (``--randomize lights,materials,background``):
lights placed round the model with random colours and intensities, the materials' kd, ks,
shininess and hue jittered, a random background colour or an image from ``--backgrounds``.

Every view draws its values from its own generator, seeded by ``--seed``, the model's output
name and the view's index, so a view is the same whichever frames are drawn with it (a resumed
run, a shard). What a view drew is recorded in its frame of transforms.json under
``"randomize"``: absolute values (the lights, each object's material, the background), from
which `frame_scene` rebuilds that view alone. The ranges are a TOML file's ``[randomize]``
table (``--randomize-config``), each key a [low, high] pair; `DEFAULT_RANGES` lists them.
"""

from __future__ import annotations

import colorsys
import math
import sys
import threading
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import validate as _v
from ..errors import InvalidValueError
from ..scene import PointLight

#: What --randomize takes.
RANDOMIZE = ("lights", "materials", "background")
#: The [randomize] table's keys and their defaults, each [low, high].
DEFAULT_RANGES: dict[str, tuple[float, float]] = {
    "lights": (1, 3),  # how many point lights
    "light_distance": (2.0, 4.0),  # from the model's centre, in bounding-sphere radii
    "light_elevation": (-20.0, 80.0),  # degrees above the horizontal plane through the centre
    "light_intensity": (0.4, 1.0),  # the brightest channel of each light
    "light_saturation": (0.0, 0.3),  # 0 white; the hue is uniform
    "kd": (0.7, 1.3),  # multiplies each material's kd
    "ks": (0.5, 1.5),  # multiplies each material's ks
    "shininess": (0.5, 2.0),  # multiplies each material's Phong exponent
    "hue": (-0.05, 0.05),  # turns of the colour wheel added to each material colour's hue
    "background": (0.0, 1.0),  # each channel of a background colour
}
#: Image files --backgrounds reads.
BACKGROUND_SUFFIXES = (".png", ".jpg", ".jpeg")


def check_randomize(value: Sequence[str] | str | None) -> tuple[str, ...]:
    """`value` (names from RANDOMIZE, or one comma-separated string) checked: each once."""
    return _v.names(
        "randomize (--randomize)", value, RANDOMIZE, f"names from {','.join(RANDOMIZE)}, each once"
    )


def check_ranges(table: Mapping | None, source: str = "randomize") -> dict[str, tuple[float, float]]:
    """`table` (a [randomize] table, or None) over `DEFAULT_RANGES`: known keys, each a pair
    low <= high of finite numbers (counts and factors >= 0)."""
    ranges = dict(DEFAULT_RANGES)
    for key, value in (table or {}).items():
        if key not in DEFAULT_RANGES:
            raise InvalidValueError(f"{source}: unknown key {key!r}; expected {', '.join(DEFAULT_RANGES)}")
        try:
            lo, hi = (float(v) for v in value)
        except (TypeError, ValueError):
            lo, hi = math.nan, math.nan
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi) or (
            key not in ("light_elevation", "hue") and lo < 0
        ):
            raise InvalidValueError(
                f"{source}.{key}: expected [low, high] with low <= high"
                f"{'' if key in ('light_elevation', 'hue') else ', both >= 0'}, got {value!r}"
            )
        if key == "lights" and (lo != int(lo) or hi != int(hi) or hi < 1):
            raise InvalidValueError(f"{source}.lights: expected whole numbers, at most >= 1, got {value!r}")
        ranges[key] = (lo, hi)
    return ranges


def read_ranges(path: str | Path | None) -> dict[str, tuple[float, float]]:
    """The ranges of the TOML file `path`'s [randomize] table (the defaults where None)."""
    if path is None:
        return dict(DEFAULT_RANGES)
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python < 3.11 only
        import tomli as tomllib

    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InvalidValueError(f"--randomize-config: {path}: unreadable ({exc})") from None
    table = doc.get("randomize")
    if not isinstance(table, dict):
        raise InvalidValueError(f"--randomize-config: {path}: expected a [randomize] table")
    return check_ranges(table, f"--randomize-config {path}: randomize")


def background_files(folder: str | Path | None) -> list[Path]:
    """The images of `folder` (sorted by name), refused where there are none."""
    if folder is None:
        return []
    root = Path(folder)
    files = (
        sorted(p for p in root.iterdir() if p.suffix.lower() in BACKGROUND_SUFFIXES and p.is_file())
        if root.is_dir()
        else []
    )
    if not files:
        raise InvalidValueError(
            f"backgrounds (--backgrounds): expected a folder of {', '.join(BACKGROUND_SUFFIXES)} "
            f"images, got {str(folder)!r}"
        )
    return files


def _uniform(rng: np.random.Generator, pair: tuple[float, float]) -> float:
    lo, hi = pair
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


def _hue_shift(color, turns: float) -> list[float]:
    h, s, v = colorsys.rgb_to_hsv(*(float(c) for c in color))
    return [float(c) for c in colorsys.hsv_to_rgb((h + turns) % 1.0, s, v)]


def view_record(
    scene,
    what: Sequence[str],
    ranges: Mapping[str, tuple[float, float]],
    seed: int,
    model_name: str,
    index: int,
    backgrounds: Sequence[Path] = (),
) -> dict:
    """What view `index` of the model draws: {"lights": [...], "materials": [...],
    "background": {...}} for those of `what`, from the view's own generator."""
    key = zlib.crc32(model_name.encode("utf-8"))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) & (2**63 - 1), key, int(index), 0x7A9D]))
    record: dict = {}
    if "lights" in what:
        centre, radius = scene.bounding_sphere()
        lo, hi = ranges["lights"]
        lights = []
        for _ in range(int(rng.integers(int(lo), int(hi) + 1))):
            azimuth = rng.uniform(0, 2 * math.pi)
            elevation = math.radians(_uniform(rng, ranges["light_elevation"]))
            distance = _uniform(rng, ranges["light_distance"]) * float(radius)
            direction = [
                math.cos(elevation) * math.sin(azimuth),
                math.sin(elevation),
                math.cos(elevation) * math.cos(azimuth),
            ]
            position = [float(c + distance * d) for c, d in zip(centre, direction)]
            rgb = colorsys.hsv_to_rgb(
                float(rng.uniform(0, 1)), _uniform(rng, ranges["light_saturation"]), 1.0
            )
            brightness = _uniform(rng, ranges["light_intensity"])
            lights.append({"point": position, "intensity": [float(brightness * c) for c in rgb]})
        record["lights"] = lights
    if "materials" in what:
        materials = []
        for obj in scene.objects:
            m = obj.material
            materials.append(
                {
                    "kd": float(m.kd * _uniform(rng, ranges["kd"])),
                    "ks": float(m.ks * _uniform(rng, ranges["ks"])),
                    "shininess": float(m.shininess * _uniform(rng, ranges["shininess"])),
                    "color": _hue_shift(m.color, _uniform(rng, ranges["hue"])),
                }
            )
        record["materials"] = materials
    if "background" in what:
        if backgrounds:
            record["background"] = {"image": backgrounds[int(rng.integers(len(backgrounds)))].name}
        else:
            record["background"] = {"color": [_uniform(rng, ranges["background"]) for _ in range(3)]}
    return record


def frame_scene(scene, record: Mapping):
    """`scene` with the lights, materials and background colour a frame's ``"randomize"``
    record gives (a background image is composited after drawing: `composite`)."""
    if "lights" in record:
        lights = tuple(PointLight(light["point"], light["intensity"]) for light in record["lights"])
        scene = replace(scene, lights=lights)
    if "materials" in record:
        objects = tuple(
            replace(
                obj,
                material=replace(
                    obj.material, kd=m["kd"], ks=m["ks"], shininess=m["shininess"], color=tuple(m["color"])
                ),
            )
            for obj, m in zip(scene.objects, record["materials"])
        )
        scene = replace(scene, objects=objects)
    background = record.get("background", {})
    if "color" in background:
        scene = replace(scene, background=tuple(background["color"]))
    return scene


def load_background(path: Path, width: int, height: int) -> np.ndarray:
    """(height, width, 3) float32 in [0, 1]: the image at `path` scaled to cover the frame
    and cropped to it about its centre."""
    from PIL import Image

    with Image.open(path) as im:
        rgb = im.convert("RGB")
        scale = max(width / rgb.width, height / rgb.height)
        w, h = max(width, math.ceil(rgb.width * scale)), max(height, math.ceil(rgb.height * scale))
        rgb = rgb.resize((w, h), Image.Resampling.BILINEAR)
        x0, y0 = (w - width) // 2, (h - height) // 2
        rgb = rgb.crop((x0, y0, x0 + width, y0 + height))
        return np.asarray(rgb, np.float32) / 255


def background_counts(background: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 of a background: `load_background`'s floats as 8-bit counts, or uint8 as is."""
    background = np.asarray(background)
    if background.dtype == np.uint8:
        return background
    return np.clip(np.rint(background * np.float32(255)), 0, 255).astype(np.uint8)


#: The bits of a pixel's colour in a 32-bit word of RGBA bytes (the fourth byte out).
_RGB_BITS = np.frombuffer(bytes((255, 255, 255, 0)), np.uint32)[0]


def _pixel_words(pixels: np.ndarray) -> np.ndarray:
    """(H, W) uint32: each pixel of (H, W, 3+) uint8 `pixels` as one word of its bytes R, G, B
    and a fourth (0, or the fourth channel's byte where `pixels` is a view of the first three
    channels of an RGBA array: then a view of it, no copy)."""
    base = pixels.base
    h, w = pixels.shape[:2]
    if (
        isinstance(base, np.ndarray)
        and base.dtype == np.uint8
        and base.shape == (h, w, 4)
        and base.flags.c_contiguous
        and pixels.strides == base.strides[:2] + (1,)
        and pixels.__array_interface__["data"][0] == base.__array_interface__["data"][0]
    ):
        return base.view(np.uint32)[..., 0]
    words = np.zeros((h, w), np.uint32)
    px = words.view(np.uint8).reshape(h, w, 4)
    for c in range(3):  # a channel at a time: (H, W, 3) loops run 3 long and cost several times more
        px[..., c] = pixels[..., c]
    return words


def background_words(background: np.ndarray) -> np.ndarray:
    """(H, W) uint32 of a background (as `composite` takes it): each pixel's 8-bit counts R, G, B
    and 0 as one word, what `composite` works on (`Randomizer` keeps them per image and size)."""
    return _pixel_words(background_counts(background))


def composite(frame, background: np.ndarray):
    """The frame (a mapping with uint8 colour over transparent black, and alpha) over
    `background` (floats in [0, 1], or uint8, or `background_words` of them), both in 8-bit
    counts: ``round(colour + (1 - alpha) * background)``, so the background where nothing is
    drawn and the colour where a surface covers the pixel; alpha dropped. Those two (almost
    every pixel) are picked as 32-bit words; the formula is worked, in float32, at the other
    pixels alone (partly covered, or colour where nothing is drawn): the counts of working it
    at every pixel."""
    color = np.asarray(frame["color"])
    if color.dtype != np.uint8:
        color = np.clip(np.rint(color * np.float32(255)), 0, 255).astype(np.uint8)
    raw = np.asarray(frame["alpha"])
    background = np.asarray(background)
    back = background if background.ndim == 2 else background_words(background)
    h, w = color.shape[:2]
    if raw.dtype == np.uint8:
        covered, empty = raw == 255, raw == 0
    else:
        alpha = np.asarray(raw, np.float32)  # no copy of a float32 frame
        covered, empty = alpha == 1, alpha == 0
    drawn = _pixel_words(color)
    words = back.copy()
    np.copyto(words, drawn, where=covered)
    others = np.flatnonzero(~covered & (~empty | ((drawn & _RGB_BITS) != 0)))
    if others.size:
        a = raw.reshape(-1)[others]
        a = a.astype(np.float32) / 255 if raw.dtype == np.uint8 else a.astype(np.float32)
        rgb = lambda x: x.view(np.uint8).reshape(-1, 4)[:, :3]  # noqa: E731
        mixed = (1 - a)[:, None] * rgb(back.reshape(-1)[others])
        mixed += rgb(drawn.reshape(-1)[others])
        np.rint(mixed, out=mixed)
        picked = words.reshape(-1)[others]
        rgb(picked)[:] = np.clip(mixed, 0, 255, out=mixed).astype(np.uint8)
        words.reshape(-1)[others] = picked
    out = np.empty((h, w, 3), np.uint8)
    flat, px = out.reshape(-1), words.view(np.uint8).reshape(-1)
    for c in range(3):
        flat[c::3] = px[c::4]
    channels = {k: v for k, v in frame.items() if k not in ("color", "alpha")}
    return {"color": out, **channels}


class Randomizer:
    """The randomisation of one model's views: `scene` per view, `finish_frame` after drawing
    (a background image composited), `records` for transforms.json."""

    def __init__(self, options, model_name: str, scene, n_views: int):
        self.backgrounds = background_files(options.backgrounds)
        self.folder = None if options.backgrounds is None else Path(options.backgrounds)
        self.records = [
            view_record(
                scene,
                options.randomize,
                dict(options.randomize_ranges or DEFAULT_RANGES),
                options.seed,
                model_name,
                i,
                self.backgrounds,
            )
            for i in range(n_views)
        ]
        self.cache: dict[tuple[str, int, int], np.ndarray] = {}
        self.lock = threading.Lock()

    @property
    def needs_alpha(self) -> bool:
        return bool(self.backgrounds)

    def scene(self, index: int, scene):
        return frame_scene(scene, self.records[index])

    def finish_frame(self, index: int, frame):
        image = self.records[index].get("background", {}).get("image")
        if image is None:
            return frame
        h, w = np.asarray(frame["color"]).shape[:2]
        key = (image, w, h)
        with self.lock:
            if key not in self.cache:
                if len(self.cache) > 64:
                    self.cache.clear()
                self.cache[key] = background_words(load_background(self.folder / image, w, h))
        return composite(frame, self.cache[key])

    def add_records(self, doc: dict) -> dict:
        for frame, record in zip(doc["frames"], self.records):
            frame["randomize"] = record
        return doc


def check_options(options) -> None:
    """The randomisation fields of a `BatchOptions` checked (and normalised in place)."""
    what = check_randomize(options.randomize)
    object.__setattr__(options, "randomize", what)
    if options.randomize_ranges is not None:
        ranges = check_ranges(dict(options.randomize_ranges))
        object.__setattr__(options, "randomize_ranges", tuple(ranges.items()))  # hashable, as the rest
    if options.backgrounds is not None:
        if "background" not in what:
            raise InvalidValueError(
                f"backgrounds (--backgrounds): only with --randomize background, got --randomize "
                f"{','.join(what) or 'not given'}"
            )
        background_files(options.backgrounds)
        object.__setattr__(options, "backgrounds", str(options.backgrounds))
    if "lights" in what and (options.lights is not None or bool(options.added_lights)):
        raise InvalidValueError(
            "randomize (--randomize lights): draws each view's lights; give it or --light/--sun, not both"
        )
    if "background" in what and "alpha" in options.outputs:
        raise InvalidValueError(
            "randomize (--randomize background): draws a background; with alpha in --outputs the "
            "background is transparent; give one of them"
        )
