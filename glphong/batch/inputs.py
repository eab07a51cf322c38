"""Which files a batch renders: the models its inputs name (files, folders searched for model
files, lists of paths), each with the name of its output folder, and the shard of them a run
takes."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Union

from ..errors import InvalidValueError
from ..mesh_files import MESH_SUFFIXES
from .folders import safe_name

PathLike = Union[str, os.PathLike]
#: Files a folder of models is searched for (recursively).
MODEL_SUFFIXES = (".npy", ".toml") + MESH_SUFFIXES
#: A text file of these suffixes lists models, one path a line.
LIST_SUFFIXES = (".txt", ".lst")


@dataclass(frozen=True)
class ModelJob:
    """One model of a batch: its position in the full list, its file and its output folder's
    name (unique over the full list, so that shards and resumed runs agree)."""

    index: int
    path: str
    name: str


def find_models(inputs: Sequence[PathLike]) -> list[Path]:
    """The model files `inputs` name: files as given; folders searched recursively for
    mesh, course and scene files (sorted); ``.txt`` / ``.lst`` files read as lists of paths,
    one a line (blank lines and ``#`` comments skipped, relative paths from the list's folder).
    An input that does not exist, or a folder without a model file, is refused (there would be
    nothing to render from it); a missing file a list names is kept, and fails as that model."""
    found: list[Path] = []
    for item in inputs:
        path = Path(item)
        if not path.exists():
            raise InvalidValueError(
                f"models: expected a model file, folder or list, got {str(path)!r}, which does not "
                "exist: nothing to render from it, nothing written"
            )
        if path.is_dir():
            in_folder = sorted(
                p
                for p in path.rglob("*")
                if p.is_file() and p.suffix.lower() in MODEL_SUFFIXES and not p.name.startswith(".")
            )
            if not in_folder:
                raise InvalidValueError(
                    f"models: expected model files ({', '.join(MODEL_SUFFIXES)}) in the folder "
                    f"{str(path)!r}, found none: nothing to render from it, nothing written"
                )
            found.extend(in_folder)
        elif path.suffix.lower() in LIST_SUFFIXES and path.is_file():
            for line in path.read_text(encoding="utf-8").splitlines():
                line = line.strip()
                if line and not line.startswith("#"):
                    entry = Path(line)
                    found.append(entry if entry.is_absolute() else path.parent / entry)
        else:
            found.append(path)
    return found


def unique_names(paths: Sequence[Path]) -> list[str]:
    """Each path's output folder name: its stem made safe (`folders.safe_name`: no leading
    dots, no separators), with ``-2``, ``-3``, ... added to the second and later of names
    that collide (in list order)."""
    used = set()
    names = []
    for p in paths:
        stem = safe_name(p.stem)
        name, k = stem, 1
        while name in used:
            k += 1
            name = f"{stem}-{k}"
        used.add(name)
        names.append(name)
    return names


def model_jobs(inputs: Sequence[PathLike], shard: tuple[int, int] | None = None) -> list[ModelJob]:
    """The jobs of `inputs` (see `find_models`), every N-th from K when `shard` = (K, N)."""
    paths = find_models(inputs)
    if not paths:
        raise InvalidValueError(
            f"models: expected mesh, course or scene files, found none in "
            f"{', '.join(map(str, inputs)) or 'no inputs'}"
        )
    jobs = [ModelJob(i, str(p), n) for i, (p, n) in enumerate(zip(paths, unique_names(paths)))]
    if shard is not None:
        k, n = shard
        if not (isinstance(k, int) and isinstance(n, int) and n >= 1 and 0 <= k < n):
            raise InvalidValueError(f"shard (--shard): expected K/N with 0 <= K < N, got {k}/{n}")
        jobs = jobs[k::n]
    return jobs
