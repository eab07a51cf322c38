"""Vertex normals in NumPy (docs/conventions.md section 3)."""

from __future__ import annotations

import numpy as np


def _face_normal_components(vertices: np.ndarray, faces: np.ndarray):
    """(nx, ny, nz) of ``(v1 - v0) x (v2 - v0)``, each (F,): per-coordinate arrays, which
    NumPy handles several times faster than np.cross on (F, 3) rows."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    x, y, z = (np.ascontiguousarray(v[:, k]) for k in range(3))
    i0, i1, i2 = (np.ascontiguousarray(f[:, k]) for k in range(3))
    ax, ay, az = x[i1] - x[i0], y[i1] - y[i0], z[i1] - z[i0]
    bx, by, bz = x[i2] - x[i0], y[i2] - y[i0], z[i2] - z[i0]
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised face normals ``(v1 - v0) x (v2 - v0)``, shape (F, 3).

    Their length is twice the triangle's area, so summing them weights by area.
    """
    return np.stack(_face_normal_components(vertices, faces), axis=1)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray, crease_angle: float | None = None) -> np.ndarray:
    """Area-weighted unit vertex normals, shape (V, 3), float64.

    `vertices` (V, 3) floats, `faces` (F, 3) vertex indices, counter-clockwise seen from
    outside. Degenerate faces add nothing. A vertex that no face uses, or whose weighted sum
    is zero, gets the normal (0, 0, 1) rather than NaN.

    crease_angle: degrees in [0, 180]. Given, a vertex has a normal per corner instead,
    (F, 3, 3) as `corner_normals` gives: faces that meet at more than the angle do not
    blend, so hard edges stay hard (`split_sharp_edges` turns them into split vertices;
    ``Mesh(..., crease_angle=)`` does that).
    """
    if crease_angle is not None:
        from . import validate as _v

        return corner_normals(vertices, faces, _v.real("crease_angle", crease_angle, low=0, high=180))
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    components = _face_normal_components(v, f)
    sums = np.zeros((len(v), 3))
    corners = [np.ascontiguousarray(f[:, k]) for k in range(3)]
    for axis, fn in enumerate(components):  # bincount: faster than np.add.at, exact in float64
        for corner in corners:
            sums[:, axis] += np.bincount(corner, weights=fn, minlength=len(v))
    length = np.sqrt(np.einsum("ij,ij->i", sums, sums))
    # Relative threshold: a sum that is only rounding noise has no direction to speak of.
    scale = max(max(float(np.abs(c).max(initial=0.0)) for c in components), np.finfo(float).tiny)
    ok = length > scale * 1e-12
    out = np.zeros_like(sums)
    out[:, 2] = 1.0
    out[ok] = sums[ok] / length[ok, None]
    return out


#: Corner-face pairs examined at once by `corner_normals` (bounds its temporaries, ~100 B each).
PAIR_BATCH = 1 << 22


def corner_normals(vertices: np.ndarray, faces: np.ndarray, crease_angle: float) -> np.ndarray:
    """Unit normals at each corner of each face, shape (F, 3, 3), float64: at corner (f, k),
    the area-weighted average of the normals of the faces that share the corner's vertex and
    whose own normal is within `crease_angle` degrees of face f's (f itself included), as
    PyVista's ``split_sharp_edges`` and three.js's ``toCreasedNormals`` do. A vertex with no
    two faces further apart than the angle keeps its smooth normal (`vertex_normals`) at
    every corner, bit for bit; so do a degenerate face's corners."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return _corner_normals(v, f, crease_angle)[0].reshape(len(f), 3, 3)


def _corner_normals(v: np.ndarray, f: np.ndarray, crease_angle: float):
    """(corner normals (3F, 3), the corners (K,) of the vertices near an edge, the smooth
    vertex normals (V, 3)): `corner_normals`' work; every other corner has its vertex's
    smooth normal."""
    n_faces = len(f)
    weighted = face_normals(v, f)
    length = np.sqrt(np.einsum("ij,ij->i", weighted, weighted))
    unit = np.zeros_like(weighted)
    ok = length > 0
    unit[ok] = weighted[ok] / length[ok, None]
    threshold = np.cos(np.radians(crease_angle)) - 1e-12

    corner_v = f.ravel()  # (3F,) vertex of each corner
    corner_f = np.repeat(np.arange(n_faces), 3)  # (3F,) face of each corner
    smooth = vertex_normals(v, f)
    out = smooth[corner_v]
    # A vertex whose faces all lie within half the angle of its smooth normal has no two
    # faces further apart than the angle: every corner of it is smooth. Only the others,
    # on or near an edge, need their faces compared pair by pair.
    near = np.einsum("ij,ij->i", unit[corner_f], out) < np.cos(np.radians(crease_angle / 2)) - 1e-12
    sharp = np.zeros(len(v), bool)
    sharp[corner_v[near & ok[corner_f]]] = True
    todo = np.flatnonzero(sharp[corner_v])  # corners of the sharp vertices
    if len(todo) == 0:
        return out, todo, smooth

    order = np.argsort(corner_v, kind="stable")
    incident = corner_f[order]  # faces of vertex 0, then of 1, ...
    degree = np.bincount(corner_v, minlength=len(v))
    first = np.cumsum(degree) - degree
    counts = degree[corner_v[todo]]  # pairs per corner to do
    sums = np.zeros((len(todo), 3))
    ends = np.cumsum(counts)
    begin = 0
    while begin < len(todo):
        base = ends[begin - 1] if begin else 0
        end = max(int(np.searchsorted(ends, base + PAIR_BATCH, side="right")), begin + 1)
        k = np.arange(begin, end)
        pair_k = np.repeat(k, counts[k])
        offsets = np.arange(len(pair_k)) - np.repeat(ends[k] - counts[k] - base, counts[k])
        pair_g = incident[np.repeat(first[corner_v[todo[k]]], counts[k]) + offsets]
        cos = np.einsum("ij,ij->i", unit[corner_f[todo[pair_k]]], unit[pair_g])
        keep = cos >= threshold
        local = pair_k[keep] - begin
        for axis in range(3):
            sums[begin:end, axis] = np.bincount(
                local, weights=weighted[pair_g[keep], axis], minlength=end - begin
            )
        begin = end
    norm = np.sqrt(np.einsum("ij,ij->i", sums, sums))
    good = norm > np.maximum(length[corner_f[todo]], np.finfo(float).tiny) * 1e-12
    out[todo[good]] = sums[good] / norm[good, None]
    return out, todo, smooth


def split_sharp_edges(vertices: np.ndarray, faces: np.ndarray, crease_angle: float):
    """Split the vertices where faces meet at more than `crease_angle` degrees.

    Returns (faces (F, 3) int64 into the new vertices, source (V2,) int64: the original
    vertex each new one copies, normals (V2, 3) unit). The first V new vertices are the
    original ones, in order (unused ones too, with their smooth normal); a vertex whose
    corners get more than one normal (`corner_normals`) keeps the first and gets a copy
    appended for each other."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    corners, todo, smooth = _corner_normals(v, f, crease_angle)
    flat = f.ravel().copy()
    normals = smooth.copy()
    if len(todo) == 0:
        return flat.reshape(-1, 3), np.arange(len(v), dtype=np.int64), normals
    cv, cn = flat[todo], corners[todo]
    order = np.lexsort((cn[:, 2], cn[:, 1], cn[:, 0], cv))
    sv, sn = cv[order], cn[order]
    new_vertex = np.ones(len(order), bool)  # the (vertex, normal) key changes here
    new_vertex[1:] = np.any(sn[1:] != sn[:-1], axis=1) | (sv[1:] != sv[:-1])
    first_of_vertex = np.ones(len(order), bool)
    first_of_vertex[1:] = sv[1:] != sv[:-1]
    group = np.cumsum(new_vertex) - 1  # each sorted corner's (vertex, normal) group
    starts = np.flatnonzero(new_vertex)
    extra = ~first_of_vertex[starts]  # groups beyond a vertex's first become copies
    index = sv[starts].copy()
    index[extra] = len(v) + np.arange(int(extra.sum()))
    normals[sv[starts][~extra]] = sn[starts][~extra]
    flat[todo[order]] = index[group]
    source = np.concatenate([np.arange(len(v)), sv[starts][extra]])
    normals = np.concatenate([normals, sn[starts][extra]])
    return flat.reshape(-1, 3), source.astype(np.int64), normals


def face_tangents(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, 3) and (F, 3): each face's unnormalised directions of +u and +v in space (the
    solution of e1 = du1 T + dv1 B, e2 = du2 T + dv2 B), weighted by the face's area in space
    over its area in uv (Lengyel's accumulation); 0 for a face whose uv has no area."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(uv, dtype=np.float64)
    f = np.asarray(faces)
    e1, e2 = v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]
    d1, d2 = t[f[:, 1]] - t[f[:, 0]], t[f[:, 2]] - t[f[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 0
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    tangent = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    bitangent = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    return tangent, bitangent


def vertex_tangents(
    vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, normals: np.ndarray
) -> np.ndarray:
    """(V, 4) unit tangents (docs/conventions.md section 14): the faces' +u directions summed
    per vertex, made perpendicular to the vertex normal (Gram-Schmidt) and normalised; w is
    the sign of +v against cross(N, T) (-1 where the uv is mirrored). A vertex with no
    tangent (no uv area around it) gets any unit vector perpendicular to its normal, w = 1."""
    f = np.asarray(faces)
    n = np.asarray(normals, dtype=np.float64)
    ft, fb = face_tangents(vertices, faces, uv)
    t = np.zeros_like(n)
    b = np.zeros_like(n)
    for corner in range(3):
        np.add.at(t, f[:, corner], ft)
        np.add.at(b, f[:, corner], fb)
    t -= n * np.einsum("ij,ij->i", n, t)[:, None]
    length = np.linalg.norm(t, axis=1)
    missing = length <= 1e-12 * np.maximum(np.abs(t).max(), 1e-300)
    if np.any(missing):  # any direction perpendicular to the normal
        axis = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        other = axis - n * np.einsum("ij,ij->i", n, axis)[:, None]
        t = np.where(missing[:, None], other, t)
        length = np.linalg.norm(t, axis=1)
    t /= np.maximum(length, 1e-300)[:, None]
    w = np.where(np.einsum("ij,ij->i", np.cross(n, t), b) < 0, -1.0, 1.0)
    return np.concatenate([t, w[:, None]], axis=1)
