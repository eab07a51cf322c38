"""COCO instance annotations and BOP scenes of a batch model (docs/conventions.md section 15,
docs/datasets.md), made from the object-id channel (and, for BOP, the depth channel) of each
frame as it is drawn; the id channel is drawn for them whether or not ``--outputs`` writes it.

- COCO: ``coco.json`` in the model's folder: an ``images`` entry per view (``id`` the frame's
  index, ``file_name`` its colour image relative to the folder), a category per object name,
  and an annotation per object seen in a view: ``segmentation`` as COCO's compressed RLE
  (column-major, the string pycocotools' ``encode`` makes; written here, pycocotools is not
  needed), ``bbox`` [x, y, width, height] and ``area`` of its visible pixels, ``iscrowd`` 0.
- BOP: ``bop/`` in the model's folder, bop-toolkit's layout of one scene: ``scene_camera.json``,
  ``scene_gt.json``, ``scene_gt_info.json``, ``rgb/``, ``depth/`` (16-bit, millimetres divided
  by ``depth_scale``), ``mask_visib/``; OpenCV cameras (`Camera.intrinsics_opencv`,
  `Camera.extrinsics_opencv`) and millimetres (the scene's unit times `BOP_UNITS`).
"""

from __future__ import annotations

import json
import math
import re
import threading
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import validate as _v
from ..errors import InvalidValueError
from .channels import id_table
from .writing import encode_png_rgb, png_bytes

#: The annotation formats --annotations takes.
ANNOTATIONS = ("coco", "bop")
#: Millimetres per scene unit, by --bop-unit (glTF's unit is the metre).
BOP_UNITS = {"m": 1000.0, "dm": 100.0, "cm": 10.0, "mm": 1.0, "in": 25.4, "ft": 304.8}
#: The COCO file, in a model's folder.
COCO_FILE = "coco.json"
#: The BOP scene's folder, in a model's folder.
BOP_DIR = "bop"
_BOP_JSON = ("scene_camera.json", "scene_gt.json", "scene_gt_info.json")
_BOP_FRAME = {
    "rgb": re.compile(r"\d{6}\.png"),
    "depth": re.compile(r"\d{6}\.png"),
    "mask_visib": re.compile(r"\d{6}_\d{6}\.png"),
}


def check_annotations(value: Sequence[str] | str | None) -> tuple[str, ...]:
    """`value` (names from ANNOTATIONS, or one comma-separated string) checked: each once."""
    return _v.names("annotations (--annotations)", value, ANNOTATIONS, "coco, bop or coco,bop")


def check_bop_unit(unit: str) -> str:
    if unit not in BOP_UNITS:
        raise InvalidValueError(
            f"bop_unit (--bop-unit): expected the scene's unit, one of {', '.join(BOP_UNITS)}, got {unit!r}"
        )
    return unit


# -- COCO's run-length encoding ----------------------------------------------------------------------


def rle_counts(mask: np.ndarray) -> list[int]:
    """The run lengths of the (H, W) bool `mask` in column-major order, starting with a run
    of zeros (0 long where the first pixel is set): COCO's uncompressed RLE ``counts``."""
    m = np.asarray(mask, bool)
    h, w = m.shape
    if m.size == 0:
        return [0]
    # Where the column-major sequence changes, found in row-major passes (a transposed copy of
    # a bool mask costs several times more): down each column, and from the bottom of one
    # column to the top of the next; pixel (i, j) is at j * h + i.
    down = np.flatnonzero(m[1:] != m[:-1])  # at (k // w + 1, k % w)
    across = np.flatnonzero(m[0, 1:] != m[-1, :-1]) + 1  # at (0, j)
    edges = np.sort(np.concatenate(((down % w) * h + down // w + 1, across * h)))
    counts = np.diff(np.concatenate(([0], edges, [m.size]))).tolist()
    return [0, *counts] if m[0, 0] else counts


def rle_string(counts: Sequence[int]) -> str:
    """COCO's compressed form of RLE `counts`: each count from the third on taken relative
    to the one two before it, then written 5 bits a character (a continuation bit, and the
    sign in the last character's top data bit), offset by 48 into printable ASCII. Every
    count at once: a value takes the fewest 5-bit groups that hold it as a signed number."""
    c = np.asarray(counts, np.int64).ravel()
    x = c.copy()
    x[3:] -= c[1:-2]  # from i = 3 on, as pycocotools' encoder (i > 2)
    if x.size == 0:
        return ""
    n = np.ones(x.size, np.int64)  # the groups of each value
    for k in range(1, 13):  # 13 groups hold any int64
        bound = np.int64(1) << np.int64(5 * k - 1)
        wider = (x < -bound) | (x >= bound)
        if not wider.any():
            break
        n += wider
    g = np.arange(int(n.max()), dtype=np.int64)
    digits = (x[:, None] >> (5 * g)) & 0x1F  # arithmetic shifts: a negative x keeps its sign
    digits |= np.where(g < (n - 1)[:, None], 0x20, 0)  # more groups follow
    return (digits[g < n[:, None]] + 48).astype(np.uint8).tobytes().decode("ascii")


def encode_rle(mask: np.ndarray) -> dict:
    """{"size": [H, W], "counts": str}: `mask` as COCO's compressed RLE (what
    ``pycocotools.mask.encode`` gives, with str counts)."""
    h, w = mask.shape
    return {"size": [int(h), int(w)], "counts": rle_string(rle_counts(mask))}


def mask_box(mask: np.ndarray) -> list[int]:
    """[x, y, width, height] of the set pixels of `mask`, [-1, -1, -1, -1] where none."""
    cols = np.flatnonzero(mask.any(axis=0))
    if cols.size == 0:
        return [-1, -1, -1, -1]
    rows = np.flatnonzero(mask.any(axis=1))
    return [int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1)]


class SeenObjects:
    """What the id channel `ids` of one frame shows of each of `count` objects, worked out
    once for every annotator of the frame: ``pixels[k]`` its visible pixels, `mask(k)` them,
    `box(k)` their box, `drawn_box` the box of everything drawn."""

    def __init__(self, ids: np.ndarray, count: int):
        self.ids, self.count = ids, count
        self._masks: dict[int, np.ndarray] = {}
        self._boxes: dict[int, list[int]] = {}
        self._drawn_box: list[int] | None = None
        if count == 1:  # no histogram of the ids needed
            self._masks[0] = ids == 0
            self.pixels = np.array([np.count_nonzero(self._masks[0])])
        else:
            self.pixels = np.bincount(ids.ravel() + 1, minlength=count + 1)[1:]

    def mask(self, k: int) -> np.ndarray:
        if k not in self._masks:
            self._masks[k] = self.ids == k
        return self._masks[k]

    def box(self, k: int) -> list[int]:
        """[x, y, width, height] of object k's visible pixels ([-1, -1, -1, -1]: none)."""
        if k not in self._boxes:
            self._boxes[k] = mask_box(self.mask(k)) if self.pixels[k] else [-1, -1, -1, -1]
        return self._boxes[k]

    @property
    def drawn_box(self) -> list[int]:
        if self.count == 1:
            return self.box(0)
        if self._drawn_box is None:
            self._drawn_box = mask_box(self.ids >= 0)
        return self._drawn_box


# -- PNGs of one channel -------------------------------------------------------------------------------


def encode_png_mask(mask: np.ndarray, box: Sequence[int], level: int = 1) -> bytes:
    """An 8-bit greyscale PNG of the (H, W) bool `mask`: 255 where set, 0 elsewhere; `box`
    ([x, y, width, height], `mask_box`) holds every set pixel (only it is worked)."""
    h, w = mask.shape
    rows = np.zeros((h, w + 1), np.uint8)  # filter 0 (none) on every row
    x, y, bw, bh = box
    if bw > 0:
        crop = mask[y : y + bh, x : x + bw]
        np.multiply(crop.view(np.uint8), np.uint8(255), out=rows[y : y + bh, 1 + x : 1 + x + bw])
    return png_bytes(rows, w, 8, 0, level)


def encode_png_depth(depth: np.ndarray, scale: float, box: Sequence[int], level: int = 1) -> bytes:
    """BOP's 16-bit depth PNG of (H, W) float32 `depth`: `depth_counts(depth, scale)`, stored
    big-endian with PNG filter 2 (Up: each byte minus the byte above it, a third smaller than
    no filter on smooth depth); `box` ([x, y, width, height]) holds every finite depth (only it
    is worked: the rest is 0)."""
    h, w = depth.shape
    rows = np.zeros((h, 2 * w + 1), np.uint8)
    rows[:, 0] = 2
    x, y, bw, bh = box
    if bw > 0:
        counts = depth_counts(depth[y : y + bh, x : x + bw], scale)
        big = counts.astype(">u2").view(np.uint8)  # (bh, 2 bw)
        cols = slice(1 + 2 * x, 1 + 2 * (x + bw))
        rows[y, cols] = big[0]  # the row above is 0
        np.subtract(big[1:], big[:-1], out=rows[y + 1 : y + bh, cols])  # uint8 arithmetic wraps
        if y + bh < h:
            np.subtract(0, big[-1], out=rows[y + bh, cols], dtype=np.uint8)  # 0 below the box
    return png_bytes(rows, w, 16, 0, level)


# -- the annotators ---------------------------------------------------------------------------------


def _names(scene, model) -> list[str]:
    return [o["name"] for o in id_table(scene, model)["objects"]]


class CocoAnnotator:
    """Collects the COCO annotations of one model's frames; `finish` writes coco.json."""

    channels = ("object_id",)

    def __init__(self, model: str, scene, cameras: Sequence, write, paths: Sequence[str]):
        self.write, self.cameras, self.paths = write, cameras, paths
        self.names = _names(scene, model)
        self.categories = list(dict.fromkeys(self.names))
        self.per_frame: dict[int, list[dict]] = {}

    def add(self, index: int, frame, seen: SeenObjects) -> None:
        anns = []
        for k in np.flatnonzero(seen.pixels).tolist():
            anns.append(
                {
                    "image_id": index,
                    "category_id": self.categories.index(self.names[k]) + 1,
                    "object_id": k,
                    "segmentation": encode_rle(seen.mask(k)),
                    "area": int(seen.pixels[k]),
                    "bbox": seen.box(k),
                    "iscrowd": 0,
                }
            )
        self.per_frame[index] = anns

    def finish(self) -> None:
        images = [
            {"id": i, "file_name": self.paths[i], "width": cam.width, "height": cam.height}
            for i, cam in enumerate(self.cameras)
        ]
        annotations: list[dict] = []
        for i in range(len(self.cameras)):
            for ann in self.per_frame[i]:
                annotations.append({"id": len(annotations) + 1, **ann})
        doc = {
            "info": {"description": "glphong batch", "version": "1.0"},
            "images": images,
            "categories": [
                {"id": k + 1, "name": n, "supercategory": "object"} for k, n in enumerate(self.categories)
            ],
            "annotations": annotations,
        }
        self.write(COCO_FILE, (json.dumps(doc) + "\n").encode())


def _flat(a: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(a, float).ravel()]


def _enlarged(camera, factor: int = 3):
    """`camera` seeing `factor` times as far to each side at `factor` times the size, pixel
    for pixel: its middle `camera.width x camera.height` pixels are `camera`'s own."""
    grow = lambda fov: math.degrees(2 * math.atan(factor * math.tan(math.radians(fov) / 2)))  # noqa: E731
    return replace(
        camera,
        width=camera.width * factor,
        height=camera.height * factor,
        fov_y=grow(camera.fov_y),
        fov_x=None if camera.fov_x is None else grow(camera.fov_x),
    )


def depth_counts(depth: np.ndarray, scale: float) -> np.ndarray:
    """(H, W) uint16 of BOP's depth PNG: round(depth * `scale`) held in 1-65535 where the
    depth is finite, 0 where it is not (nothing drawn: inf)."""
    scaled = np.multiply(depth, np.float32(scale), dtype=np.float32)
    np.rint(scaled, out=scaled)
    np.clip(scaled, 1, 65535, out=scaled)  # inf to 65535: made 0 below
    counts = scaled.astype(np.uint16)
    return np.multiply(counts, np.isfinite(depth), out=counts)


class BopAnnotator:
    """Writes one model's frames as a BOP scene under bop/; `finish` writes its three JSON files.

    px_count_all and bbox_obj count the object's whole silhouette, beyond the image too (drawn
    alone, on a picture three times as wide and high where it reaches the image's border),
    as bop-toolkit's calc_gt_info does; px_count_visib, bbox_visib and mask_visib its visible
    pixels (the id channel); px_count_valid its silhouette's pixels inside the image."""

    channels = ("object_id", "depth")

    def __init__(self, model, scene, cameras: Sequence, write, renderer, shading: str, unit: str, level: int):
        self.write, self.scene, self.cameras = write, scene, cameras
        self.renderer, self.shading, self.level = renderer, shading, level
        self.mm = BOP_UNITS[check_bop_unit(unit)]
        centre, radius = scene.bounding_sphere()
        far = max(float(np.linalg.norm(np.asarray(c.eye) - centre)) + float(radius) for c in cameras)
        # depth in mm = stored value * depth_scale: the smallest power of ten that fits the far side.
        k = math.ceil(math.log10(max(far * self.mm, 1e-9) / 65535))
        while far * self.mm / 10.0**k > 65535:
            k += 1
        self.depth_scale = 10.0**k
        self.camera_docs: dict[int, dict] = {}
        self.gt: dict[int, list[dict]] = {}
        self.info: dict[int, list[dict]] = {}
        self.silhouettes: dict[int, list[tuple[int, list[int], int] | None]] = {}
        #: Views whose rgb/ file is the colour PNG's bytes, written beside it (`DatasetFiles.tee`).
        self.shared_rgb: set[int] = set()
        self.lock = threading.Lock()

    def silhouettes_of(self, index: int, ids: np.ndarray) -> list[tuple[int, list[int], int] | None]:
        """(px_count_all, bbox_obj, px_count_valid) of each object in view `index` that needs
        drawing (drawn on this thread, the renderer's own, before `add`); None for the one
        object of a scene that does not reach the image's border, whose silhouette is its
        visible pixels (`add` counts them, on a writing thread)."""
        cam = self.cameras[index]
        h, w = ids.shape
        out: list[tuple[int, list[int], int] | None] = []
        objects = self.scene.objects
        for k, obj in enumerate(objects):
            if len(objects) == 1:  # the id channel is its silhouette, within the image
                if not any((side == k).any() for side in (ids[0], ids[-1], ids[:, 0], ids[:, -1])):
                    out.append(None)
                    continue
            else:
                alone = self._alone(obj, cam)
                if not (alone[0].any() or alone[-1].any() or alone[:, 0].any() or alone[:, -1].any()):
                    n = int(np.count_nonzero(alone))
                    out.append((n, mask_box(alone), n))
                    continue
            big = self._alone(obj, _enlarged(cam))
            box = mask_box(big)
            if box[0] >= 0:
                box[0] -= w
                box[1] -= h
            inside = big[h : 2 * h, w : 2 * w]
            out.append((int(np.count_nonzero(big)), box, int(np.count_nonzero(inside))))
        return out

    def _alone(self, obj, cam) -> np.ndarray:
        scene = replace(self.scene, objects=(obj,), camera=cam)
        with warnings.catch_warnings():  # an object alone may be out of the picture
            warnings.simplefilter("ignore")
            return (
                np.asarray(
                    self.renderer.render(scene, self.shading, dtype=np.uint8, outputs=("object_id",))[
                        "object_id"
                    ]
                )
                == 0
            )

    def prepare(self, index: int, frame) -> None:
        """The part of `add` that draws (on the renderer's thread)."""
        self.silhouettes[index] = self.silhouettes_of(index, np.asarray(frame["object_id"]))

    def add(self, index: int, frame, seen: SeenObjects) -> None:
        cam = self.cameras[index]
        K = cam.intrinsics_opencv()
        Rt = cam.extrinsics_opencv()
        R, t = Rt[:, :3], Rt[:, 3]
        depth = np.asarray(frame["depth"])
        name = f"{index:06d}.png"
        if index not in self.shared_rgb:  # else the colour PNG's own bytes (`DatasetFiles.tee`)
            rgb = np.ascontiguousarray(frame["color"][..., :3])
            self.write(f"{BOP_DIR}/rgb/{name}", encode_png_rgb(rgb, self.level))
        depth_png = encode_png_depth(depth, self.mm / self.depth_scale, seen.drawn_box, self.level)
        self.write(f"{BOP_DIR}/depth/{name}", depth_png)
        gt, info = [], []
        for k, obj in enumerate(self.scene.objects):
            m = np.asarray(obj.transform, float)
            gt.append(
                {
                    "cam_R_m2c": _flat(R @ m[:3, :3]),
                    "cam_t_m2c": _flat((R @ m[:3, 3] + t) * self.mm),
                    "obj_id": k + 1,
                }
            )
            n_visib = int(seen.pixels[k])
            box_visib = seen.box(k)
            whole = self.silhouettes[index][k]
            n_all, box_all, n_valid = (n_visib, box_visib, n_visib) if whole is None else whole
            info.append(
                {
                    "bbox_obj": box_all if n_visib else [-1, -1, -1, -1],
                    "bbox_visib": box_visib,
                    "px_count_all": n_all,
                    "px_count_valid": n_valid,
                    "px_count_visib": n_visib,
                    "visib_fract": n_visib / n_all if n_all else 0.0,
                }
            )
            mask_png = encode_png_mask(seen.mask(k), box_visib, self.level)
            self.write(f"{BOP_DIR}/mask_visib/{index:06d}_{k:06d}.png", mask_png)
        with self.lock:
            self.camera_docs[index] = {
                "cam_K": _flat(K),
                "cam_R_w2c": _flat(R),
                "cam_t_w2c": _flat(t * self.mm),
                "depth_scale": self.depth_scale,
            }
            self.gt[index], self.info[index] = gt, info

    def finish(self) -> None:
        n = len(self.cameras)
        tables: tuple[dict, ...] = (self.camera_docs, self.gt, self.info)
        for name, table in zip(_BOP_JSON, tables):
            lines = ",\n".join(f' "{i}": {json.dumps(table[i])}' for i in range(n))  # a view a line
            self.write(f"{BOP_DIR}/{name}", ("{\n" + lines + "\n}\n").encode())


def bop_rgb_path(image_path: str) -> str | None:
    """The BOP rgb/ file of a frame's colour image ``images/0000k.png``, or None for another file."""
    match = re.fullmatch(r"images/(\d{5})\.png", image_path)
    return None if match is None else f"{BOP_DIR}/rgb/{int(match.group(1)):06d}.png"


def annotation_file_names(annotations: Sequence[str]) -> list[str]:
    """The file of each format written last, whose presence says it is complete."""
    names = []
    if "coco" in annotations:
        names.append(COCO_FILE)
    if "bop" in annotations:
        names.append(f"{BOP_DIR}/{_BOP_JSON[-1]}")
    return names


def clear_annotations(folder: Path) -> int:
    """Remove the COCO and BOP files an earlier run wrote in a model's `folder`; how many."""
    removed = 0
    paths = [folder / COCO_FILE] + [folder / BOP_DIR / n for n in _BOP_JSON]
    for sub, pattern in _BOP_FRAME.items():
        d = folder / BOP_DIR / sub
        if d.is_dir():
            paths += [p for p in d.iterdir() if pattern.fullmatch(p.name)]
    for p in paths:
        if p.is_file():
            p.unlink()
            removed += 1
    return removed
