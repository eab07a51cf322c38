"""The node tree of a glTF file, read from its JSON: each node's world matrix in one walk from the
roots (a cycle, a node with two parents or a transform out of range is an error naming the
node), the nodes' names, and the file's first camera with its place in the tree."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..scene import Camera


class GltfError(ValueError):
    """A glTF file whose JSON cannot be read (the caller names the file)."""


@dataclass(frozen=True)
class FileCamera:
    """A camera a glTF file holds: its node's world matrix (camera x right, y up, looking
    along -z) and its projection: "perspective" with `yfov` (radians) or "orthographic" with
    `ymag` (half the view's height); `znear`, `zfar` (None: infinite); `aspect_ratio`, the
    width over height the file means it for (perspective `aspectRatio`, orthographic
    `xmag / ymag`; None where it gives none)."""

    matrix: np.ndarray
    projection: str
    yfov: float | None = None
    ymag: float | None = None
    znear: float | None = None
    zfar: float | None = None
    name: str | None = None
    aspect_ratio: float | None = None

    def camera(self, width: int, height: int, centre=None) -> Camera:
        """A glphong `Camera` of `width` x `height` pixels seen from this camera; `centre`
        (a world point, e.g. the scene's) only sets how far ahead the target is placed."""
        m = np.asarray(self.matrix, dtype=np.float64)
        eye = m[:3, 3]
        forward = -m[:3, 2] / np.linalg.norm(m[:3, 2])
        up = m[:3, 1] / np.linalg.norm(m[:3, 1])
        ahead = 1.0
        if centre is not None:
            ahead = float(np.dot(np.asarray(centre, dtype=np.float64) - eye, forward))
        ahead = max(ahead, 1e-6 * max(1.0, float(np.abs(eye).max())), 1e-3)
        near = self.znear
        far = self.zfar
        if near is not None and far is not None and far <= near:
            far = None
        target = (eye + forward * ahead).tolist()
        if self.projection == "orthographic":
            return Camera(
                eye.tolist(),
                target,
                up.tolist(),
                width=width,
                height=height,
                projection="orthographic",
                height_world=2.0 * float(self.ymag or 1.0),
                near=near,
                far=far,
            )
        if near is not None and near <= 0:
            near = None
        return Camera(
            eye.tolist(),
            target,
            up.tolist(),
            fov_y=math.degrees(float(self.yfov or 0.8)),
            width=width,
            height=height,
            near=near,
            far=far,
        )


def node_worlds(header: dict) -> dict[int, np.ndarray]:
    """{node index: world matrix} of every node the default scene reaches, in ONE walk of the
    node tree (each node's local matrix composed once onto its parent's). The tree is checked
    as glTF requires: every index names a node, no node is its own ancestor (a cycle), none
    has two parents. Raises `GltfError` saying which node is wrong."""
    nodes = header.get("nodes", [])
    if not isinstance(nodes, list) or not all(isinstance(n, dict) for n in nodes):
        raise GltfError("nodes: expected an array of node objects")
    count = len(nodes)

    def index(value, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < count:
            raise GltfError(f"{where}: node {value!r} does not exist (the file has {count} nodes)")
        return value

    scenes = header.get("scenes")
    if scenes:
        scene_index = header.get("scene", 0)
        try:
            roots_given = scenes[scene_index].get("nodes", [])
        except (IndexError, TypeError, AttributeError):
            raise GltfError(f"scene: scene {scene_index!r} does not exist") from None
        if not isinstance(roots_given, list):
            raise GltfError(f"scenes[{scene_index}].nodes: expected an array of node indices")
        roots = [index(r, f"scenes[{scene_index}].nodes") for r in roots_given]
    else:
        children_of_someone = {c for n in nodes for c in n.get("children", []) if isinstance(c, int)}
        roots = [i for i in range(count) if i not in children_of_someone]
    worlds: dict[int, np.ndarray] = {}
    parent_of: dict[int, int | None] = {}
    stack: list[tuple[int, int | None, np.ndarray]] = [(r, None, np.eye(4)) for r in reversed(roots)]
    while stack:
        i, parent, above = stack.pop()
        if i in parent_of:
            if _is_ancestor(i, parent, parent_of):
                raise GltfError(f"nodes: node {i} is its own ancestor (a cycle through node {parent})")
            first = parent_of[i]
            raise GltfError(
                f"nodes[{i}]: placed twice (under {_where(first)} and {_where(parent)}); "
                f"glTF nodes form trees, each node with at most one parent"
            )
        parent_of[i] = parent
        node = nodes[i]
        try:
            local = _local_matrix(node)
        except (TypeError, ValueError) as exc:
            raise GltfError(
                f"nodes[{i}]: expected a 4x4 matrix or translation, rotation, scale ({exc})"
            ) from None
        with np.errstate(all="ignore"):
            world = above @ local
        worlds[i] = world
        kids = node.get("children", [])
        if not isinstance(kids, list):
            raise GltfError(f"nodes[{i}].children: expected an array of node indices")
        stack.extend((index(c, f"nodes[{i}].children"), i, world) for c in reversed(kids))
    return worlds


def _is_ancestor(i: int, node: int | None, parent_of: dict) -> bool:
    seen = set()
    while node is not None and node not in seen:
        if node == i:
            return True
        seen.add(node)
        node = parent_of.get(node)
    return False


def _where(parent: int | None) -> str:
    return "the scene's roots" if parent is None else f"node {parent}"


def node_names(header: dict) -> list[str]:
    """The name of each node: its "name", else its index, made unique (as trimesh names them)."""
    from trimesh.util import unique_name

    names: dict[str, int] = {}
    counts: dict = {}
    for i, node in enumerate(header.get("nodes", [])):
        name = node.get("name") if isinstance(node, dict) else None
        names[unique_name(str(name) if name is not None else str(i), names, counts=counts)] = i
    return list(names)


def _local_matrix(node: dict) -> np.ndarray:
    """A node's matrix, or its T @ R @ S (rotation a unit quaternion x, y, z, w)."""
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
    m = np.eye(4)
    x, y, z, w = (float(v) for v in node.get("rotation", (0.0, 0.0, 0.0, 1.0)))
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m[:3, :3] = rot * np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)
    m[:3, 3] = np.asarray(node.get("translation", (0.0, 0.0, 0.0)), dtype=np.float64)
    return m


def _first_camera(header: dict) -> FileCamera | None:
    """The first camera met walking the default scene's node tree depth first, with its
    node's world matrix (parents' transforms composed); None if the file has none."""
    nodes: list[dict] = header.get("nodes", [])
    cameras = header.get("cameras", [])
    scenes = header.get("scenes", [])
    if not cameras or not nodes:
        return None
    scene_index = header.get("scene", 0)
    try:
        roots = list(scenes[scene_index].get("nodes", [])) if scenes else list(range(len(nodes)))
    except (IndexError, TypeError, AttributeError):
        return None
    stack = [(i, np.eye(4)) for i in reversed(roots)]
    seen = set()
    while stack:
        i, parent = stack.pop()
        if i in seen or not isinstance(i, int) or not 0 <= i < len(nodes):
            continue
        seen.add(i)
        node = nodes[i]
        try:
            with np.errstate(all="ignore"):
                world = parent @ _local_matrix(node)
        except (TypeError, ValueError, AttributeError):
            continue  # node_worlds says what is wrong with it
        if not np.all(np.isfinite(world)):
            continue
        cam_index = node.get("camera")
        if isinstance(cam_index, int) and 0 <= cam_index < len(cameras):
            found = _file_camera(cameras[cam_index], world, node.get("name"))
            if found is not None:
                return found
        kids = node.get("children", [])
        stack.extend((c, world) for c in reversed(kids if isinstance(kids, list) else []))
    return None


def _file_camera(spec: dict, world: np.ndarray, name) -> FileCamera | None:
    kind = spec.get("type")
    if kind == "perspective" and isinstance(spec.get("perspective"), dict):
        p = spec["perspective"]
        yfov = p.get("yfov")
        if not isinstance(yfov, (int, float)) or not 0 < yfov < math.pi:
            return None
        return FileCamera(
            world,
            "perspective",
            yfov=float(yfov),
            znear=_positive(p.get("znear")),
            zfar=_positive(p.get("zfar")),
            name=name,
            aspect_ratio=_positive(p.get("aspectRatio")),
        )
    if kind == "orthographic" and isinstance(spec.get("orthographic"), dict):
        o = spec["orthographic"]
        ymag = o.get("ymag")
        if not isinstance(ymag, (int, float)) or ymag == 0:
            return None
        znear, zfar = o.get("znear"), o.get("zfar")
        xmag = o.get("xmag")
        return FileCamera(
            world,
            "orthographic",
            ymag=abs(float(ymag)),
            znear=float(znear) if isinstance(znear, (int, float)) else None,
            zfar=_positive(zfar),
            name=name,
            aspect_ratio=abs(xmag / ymag) if isinstance(xmag, (int, float)) and xmag != 0 else None,
        )
    return None


def _positive(value) -> float | None:
    return float(value) if isinstance(value, (int, float)) and value > 0 else None
