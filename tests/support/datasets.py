"""Checking a batch dataset by its pixels: its PNGs read as RGBA, world points projected by the
numbers of its transforms.json alone, and the silhouette the projected triangles cover."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image


def read_rgba(path: Path) -> np.ndarray:
    """(H, W, 4) uint8: the image at `path` converted to RGBA."""
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA")).copy()


def project(doc: dict, frame: dict, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((V, 2) pixel coordinates, u right and v down from the top left corner; (V,) depth
    along the viewing axis) of world `vertices` by the numbers of a transforms.json alone:
    camera_angle_x or fl_x, fl_y, cx, cy and the camera-to-world transform_matrix in OpenGL
    axes (x right, y up, looking along -z)."""
    w = frame.get("w", doc["w"])
    fl_x = frame.get("fl_x", doc.get("fl_x"))
    if fl_x is None:
        fl_x = w / 2 / np.tan(frame.get("camera_angle_x", doc["camera_angle_x"]) / 2)
    fl_y, cx, cy = (frame.get(k, doc[k]) for k in ("fl_y", "cx", "cy"))
    c2w = np.array(frame["transform_matrix"])
    cam = (np.c_[vertices, np.ones(len(vertices))] @ np.linalg.inv(c2w).T)[:, :3]
    depth = -cam[:, 2]
    assert depth.min() > 0, "a vertex behind the camera"
    return np.c_[cx + fl_x * cam[:, 0] / depth, cy - fl_y * cam[:, 1] / depth], depth


def fill_triangles(uv: np.ndarray, faces: np.ndarray, w: int, h: int) -> np.ndarray:
    """(h, w) bool: pixel centres inside any of the projected triangles (the silhouette)."""
    mask = np.zeros((h, w), bool)
    for a, b, c in uv[faces]:
        lo = np.floor(np.minimum(np.minimum(a, b), c)).astype(int)
        hi = np.ceil(np.maximum(np.maximum(a, b), c)).astype(int)
        x0, y0 = max(lo[0], 0), max(lo[1], 0)
        x1, y1 = min(hi[0], w - 1), min(hi[1], h - 1)
        if x0 > x1 or y0 > y1:
            continue
        px, py = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
        e = [(q[0] - p[0]) * (py - p[1]) - (q[1] - p[1]) * (px - p[0]) for p, q in ((a, b), (b, c), (c, a))]
        inside = ((e[0] >= 0) & (e[1] >= 0) & (e[2] >= 0)) | ((e[0] <= 0) & (e[1] <= 0) & (e[2] <= 0))
        mask[y0 : y1 + 1, x0 : x1 + 1] |= inside
    return mask


def grow(mask: np.ndarray) -> np.ndarray:
    """`mask` and its 8 neighbours: a vertex on the silhouette may miss its pixel's centre."""
    h, w = mask.shape
    padded = np.pad(mask, 1)
    out = np.zeros_like(mask)
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            out |= padded[di : di + h, dj : dj + w]
    return out
