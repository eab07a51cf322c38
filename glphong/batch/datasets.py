"""The files of a batch for training beyond its frames and transforms.json: NeRF-synthetic
splits (`splits`), COCO and BOP annotations (`annotations`). `render_model` asks
`dataset_files` for a `DatasetFiles` of the model, hands it each frame drawn (`add`), and
calls `finish` after transforms.json; `files_done` tells --resume whether they are on disk.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Callable

import numpy as np

from .annotations import (
    BopAnnotator,
    CocoAnnotator,
    SeenObjects,
    annotation_file_names,
    bop_rgb_path,
    clear_annotations,
)
from .channels import channel_paths
from .folders import safe_name
from .splits import SPLIT_FILES, split_documents


def _json_bytes(doc) -> bytes:
    return (json.dumps(doc, indent=1) + "\n").encode()


class DatasetFiles:
    """The dataset files of one model: fed every frame of the model (`add`, from the drawing
    loop; the work runs on the batch's encoding threads), written by `finish`."""

    def __init__(
        self,
        options,
        model: str,
        scene,
        cameras: Sequence,
        write: Callable[[str, bytes], None],
        renderer=None,
        shading: str = "phong",
        name: str | None = None,
    ):
        self.options, self.cameras, self.write = options, cameras, write
        self.objects = len(scene.objects)
        self.annotators: list = []
        self.randomizer = None
        if options.randomize:
            from .randomize import Randomizer

            seeded_by = name or safe_name(Path(str(model)).stem)  # the model's output name
            self.randomizer = Randomizer(options, seeded_by, scene, len(cameras))
        if "coco" in options.annotations:
            paths = [channel_paths(i, ("color",))["color"] for i in range(len(cameras))]
            self.annotators.append(CocoAnnotator(model, scene, cameras, write, paths))
        if "bop" in options.annotations:
            self.annotators.append(
                BopAnnotator(
                    model, scene, cameras, write, renderer, shading, options.bop_unit, options.png_level
                )
            )

    @property
    def every_frame(self) -> bool:
        """Whether every frame must be drawn and handed over (annotations), even those
        --resume finds complete on disk."""
        return bool(self.annotators)

    def draw_outputs(self, outputs: Sequence[str]) -> tuple[str, ...]:
        """The channels to draw: `outputs` and those the annotations read."""
        extra = [c for a in self.annotators for c in a.channels if c not in outputs]
        if self.randomizer is not None and self.randomizer.needs_alpha:
            extra.append("alpha")
        return tuple(outputs) + tuple(dict.fromkeys(extra))

    def scene(self, index: int, scene):
        """The scene of view `index` (its randomised lights, materials, background)."""
        return scene if self.randomizer is None else self.randomizer.scene(index, scene)

    def finish_frame(self, index: int, frame):
        """Frame `index` as drawn, made final (a background image composited)."""
        return frame if self.randomizer is None else self.randomizer.finish_frame(index, frame)

    def add_records(self, doc: dict) -> dict:
        """The transforms.json document `doc` with what each frame drew (``"randomize"``)."""
        return doc if self.randomizer is None else self.randomizer.add_records(doc)

    def _bop(self) -> BopAnnotator | None:
        return next((a for a in self.annotators if isinstance(a, BopAnnotator)), None)

    def tee(self, write: Callable[[str, bytes], None]) -> Callable[[str, bytes], None]:
        """`write` for the frames' files, which also writes BOP's rgb/ file of a view as the
        bytes of its colour PNG, where that is RGB (no alpha asked for): one encoding for both,
        and one file for both where `write` can make hard links (a `FolderWriter`)."""
        if self._bop() is None or "alpha" in self.options.outputs:
            return write
        link = getattr(write, "link", None)

        def both(rel: str, data: bytes) -> None:
            write(rel, data)
            rgb = bop_rgb_path(rel)
            if rgb is not None and not (link is not None and link(rel, rgb)):
                write(rgb, data)

        return both

    def frame_work(self, index: int, frame, written: bool = False) -> Callable[[], None] | None:
        """Take frame `index` (as `channels.draw_frame` drew it with `draw_outputs`): the
        annotators' drawing runs here (on the renderer's thread); the rest is returned, for a
        writing thread to run after the frame's own files (None: nothing to do). `written`:
        the frame's colour PNG is written (through `tee`)."""
        bop = self._bop()
        if bop is not None and written and "alpha" not in self.options.outputs:
            bop.shared_rgb.add(index)
        if not self.annotators:
            return None
        for a in self.annotators:
            if hasattr(a, "prepare"):
                a.prepare(index, frame)
        return functools.partial(self._annotate, index, frame)

    def _annotate(self, index: int, frame) -> None:
        """Every annotator's part of frame `index`, with what its id channel shows worked out once."""
        seen = SeenObjects(np.asarray(frame["object_id"]), self.objects)
        for a in self.annotators:
            a.add(index, frame, seen)

    def finish(self, doc: dict) -> None:
        """Write the files, given the model's transforms.json document `doc` (after every
        frame handed over is done: the writer's `finish`)."""
        for a in self.annotators:
            a.finish()
        if self.options.split is not None:
            for name, split_doc in split_documents(doc, self.options.split, self.options.seed).items():
                self.write(name, _json_bytes(split_doc))


def check_dataset_options(options) -> None:
    """The dataset fields of a `BatchOptions` checked, and normalised in place: split (three
    fractions summing to 1, or None: `splits.check_split`), seed (>= 0: the split's shuffle and
    the randomisation), annotations (from "coco", "bop") and bop_unit (`annotations`),
    randomize, randomize_ranges and backgrounds (`randomize.check_options`)."""
    from .. import validate as _v
    from .annotations import check_annotations, check_bop_unit
    from .randomize import check_options
    from .splits import check_split

    if options.split is not None:
        object.__setattr__(options, "split", check_split(options.split))
    object.__setattr__(options, "seed", _v.integer("seed (--seed)", options.seed, low=0))
    object.__setattr__(options, "annotations", check_annotations(options.annotations))
    check_bop_unit(options.bop_unit)
    check_options(options)


def dataset_files(
    options,
    model: str,
    scene,
    cameras: Sequence,
    write,
    renderer=None,
    shading: str = "phong",
    name: str | None = None,
) -> DatasetFiles:
    """The `DatasetFiles` of a model (doing nothing where `options` asks for none). `renderer`
    draws what BOP needs besides the frames (an object alone, for its whole silhouette).
    `name`: the model's output name, which seeds its randomisation (default: its file's stem
    made safe, the name a batch of this model alone gives it)."""
    return DatasetFiles(options, model, scene, cameras, write, renderer, shading, name)


def dataset_file_names(options) -> list[str]:
    """The files (relative to a model's folder) whose presence says its dataset files are
    written (each is written last of its kind)."""
    names = list(SPLIT_FILES.values()) if options.split is not None else []
    return names + annotation_file_names(options.annotations)


def files_done(folder: Path, options) -> bool:
    """Whether the dataset files `options` asks for are in `folder`."""
    return all((folder / name).is_file() for name in dataset_file_names(options))


def clear_dataset_files(folder: Path) -> int:
    """Remove the dataset files an earlier run wrote in a model's `folder`; how many."""
    removed = clear_annotations(folder)
    for name in SPLIT_FILES.values():
        p = folder / name
        if p.is_file():
            p.unlink()
            removed += 1
    return removed


# -- the command line --------------------------------------------------------------------------------


def add_arguments(p) -> None:
    """The dataset flags of ``glphong batch``."""
    p.add_argument(
        "--split",
        metavar="TRAIN,VAL,TEST",
        help="fractions summing to 1, such as 0.8,0.1,0.1: transforms_train/val/test.json beside "
        "transforms.json (NeRF-synthetic), views dealt out by a shuffle seeded by --seed",
    )
    p.add_argument(
        "--annotations",
        metavar="coco,bop",
        help="instance annotations from the object-id channel (drawn for them): coco (coco.json, "
        "RLE masks, boxes) and/or bop (bop/: scene_camera, scene_gt, scene_gt_info, rgb, depth, "
        "mask_visib; OpenCV cameras, millimetres)",
    )
    p.add_argument(
        "--bop-unit",
        default="m",
        metavar="UNIT",
        help="the scene's unit for BOP's millimetres: m (default, glTF's), dm, cm, mm, in, ft",
    )
    p.add_argument(
        "--randomize",
        metavar="LIST",
        help="per view, seeded by --seed and recorded in each frame of transforms.json: any of "
        "lights (1-3 point lights round the model), materials (kd, ks, shininess, hue jitter), "
        "background (a colour, or an image of --backgrounds)",
    )
    p.add_argument(
        "--randomize-config",
        metavar="FILE.toml",
        help="the ranges of --randomize: a [randomize] table of [low, high] pairs (see docs)",
    )
    p.add_argument(
        "--backgrounds", metavar="DIR", help="with --randomize background: images (.png, .jpg) to draw over"
    )


def dataset_options(args) -> dict:
    """The `BatchOptions` fields the dataset flags give."""
    from .randomize import read_ranges

    return {
        "randomize": args.randomize,
        "randomize_ranges": read_ranges(args.randomize_config) if args.randomize_config else None,
        "backgrounds": args.backgrounds,
        "split": args.split,
        "seed": args.seed,
        "annotations": args.annotations,
        "bop_unit": args.bop_unit,
    }
