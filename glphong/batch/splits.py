"""NeRF-synthetic splits of a model's views: ``transforms_train.json``, ``transforms_val.json``
and ``transforms_test.json`` beside ``transforms.json`` (docs/conventions.md section 15).

The views are dealt out by a shuffle seeded by the batch's ``--seed``: the same seed and number
of views give the same split, the three are disjoint and together hold every view. Each file
is the NeRF-synthetic form instant-ngp, 3D Gaussian Splatting and nerfstudio's ``blender``
parser read: ``camera_angle_x`` (with the rest of transforms.json's intrinsics) at the top and
frames with ``file_path`` and ``transform_matrix``. Those readers add ``.png`` to
``file_path`` themselves, so it is written without it (``./images/00000``), as the Blender
scenes have it; the frames' other keys are transforms.json's own.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np

from ..errors import InvalidValueError

#: The splits, in the order --split gives their fractions.
SPLITS = ("train", "val", "test")
#: The file of each split, beside transforms.json.
SPLIT_FILES = {name: f"transforms_{name}.json" for name in SPLITS}


def check_split(fractions: Sequence[float] | str) -> tuple[float, float, float]:
    """`fractions` (three numbers, or the text "TRAIN,VAL,TEST") checked: each in [0, 1],
    summing to 1 (within 1e-6)."""
    given = fractions
    try:
        if isinstance(fractions, str):
            values = [float(p) for p in fractions.split(",")]
        else:
            values = [float(p) for p in fractions]
    except (TypeError, ValueError):
        values = []
    if (
        len(values) != 3
        or not all(math.isfinite(v) and 0 <= v <= 1 for v in values)
        or abs(sum(values) - 1) > 1e-6
    ):
        raise InvalidValueError(
            f"split (--split): expected three fractions TRAIN,VAL,TEST in [0, 1] summing to 1, "
            f"such as 0.8,0.1,0.1, got {given if isinstance(given, str) else list(given)!r}"
        )
    return values[0], values[1], values[2]


def split_counts(n: int, fractions: Sequence[float]) -> list[int]:
    """How many of `n` views each split gets: the largest-remainder rounding of n * fraction
    (ties to the earlier split), so the counts sum to n."""
    exact = [n * f for f in fractions]
    counts = [math.floor(x + 1e-9) for x in exact]
    order = sorted(range(len(exact)), key=lambda k: (-(exact[k] - counts[k]), k))
    for k in order[: n - sum(counts)]:
        counts[k] += 1
    return counts


def assign_splits(n: int, fractions: Sequence[float], seed: int = 0) -> dict[str, list[int]]:
    """{split: sorted view indices}: the views 0..n-1 shuffled by `seed` and dealt out in the
    counts `split_counts` gives, train first."""
    fractions = check_split(fractions)
    order = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5917])).permutation(n)
    out, start = {}, 0
    for name, count in zip(SPLITS, split_counts(n, fractions)):
        out[name] = sorted(int(i) for i in order[start : start + count])
        start += count
    return out


def _blender_path(path: str) -> str:
    stem = path[: -len(".png")] if path.lower().endswith(".png") else path
    return stem if stem.startswith("./") else f"./{stem}"


def split_documents(doc: dict, fractions: Sequence[float], seed: int = 0) -> dict[str, dict]:
    """{file name: document} of the three split files of the transforms.json document `doc`
    (its frames in view order)."""
    frames = doc["frames"]
    top = {k: v for k, v in doc.items() if k != "frames"}
    if "camera_angle_x" not in top:
        raise InvalidValueError("split (--split): transforms.json has no camera_angle_x")
    out = {}
    for name, indices in assign_splits(len(frames), fractions, seed).items():
        chosen = []
        for i in indices:
            frame = copy.deepcopy(frames[i])
            frame["file_path"] = _blender_path(frame["file_path"])
            chosen.append(frame)
        out[SPLIT_FILES[name]] = {**copy.deepcopy(top), "frames": chosen}
    return out
