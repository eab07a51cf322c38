"""The face colours of an OFF file, which trimesh's reader drops.

Geomview's OFF: a header (``OFF``, ``COFF``, ``NOFF``, ...; the counts ``V F E`` on it or on the
next line), V vertex lines, then F face lines ``n i0 ... i(n-1) [r g b [a]]``, the colour as
integers 0..255 or as numbers in [0, 1]; ``#`` starts a comment.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def off_face_colors(path: Path) -> np.ndarray | None:
    """(T, 3) RGB in [0, 1], one row per triangle as trimesh triangulates the file's faces (an
    n-gon gives n - 2 triangles, in the file's order), or None where the file gives no colour
    to some face (a colour-map index alone is no colour either)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None
    lines = [tokens for tokens in (ln.split("#", 1)[0].split() for ln in text.splitlines()) if tokens]
    if not lines or not lines[0][0].upper().endswith("OFF"):
        return None
    counts, start = (lines[0][1:], 1) if len(lines[0]) > 1 else (lines[1] if len(lines) > 1 else [], 2)
    try:
        n_vertices, n_faces = int(counts[0]), int(counts[1])
    except (IndexError, ValueError):
        return None
    rows = lines[start + n_vertices : start + n_vertices + n_faces]
    if n_faces == 0 or len(rows) < n_faces:
        return None
    colors, repeat = [], []
    for tokens in rows:
        try:
            n = int(tokens[0])
        except ValueError:
            return None
        extra = tokens[1 + n :]
        if n < 3 or len(extra) < 3:
            return None
        colors.append(extra[:3])
        repeat.append(n - 2)
    try:
        values = np.array([[float(c) for c in rgb] for rgb in colors])
    except ValueError:
        return None
    integers = all("." not in c and "e" not in c.lower() for rgb in colors for c in rgb)
    rgb = values / 255.0 if integers else values
    return np.repeat(np.clip(rgb, 0.0, 1.0), repeat, axis=0)
