"""glTF 2.0 and GLB files: `read_gltf` gives the file's objects and its camera.

trimesh reads the geometry and the node tree (TRS and matrix transforms composed parent to
child; one geometry per primitive, its uv flipped to the bottom-left origin of docs/conventions.md
section 10).
The file's own JSON gives what trimesh rounds or drops: the material factors as written, the
samplers' wrap modes, and the cameras with their place in the node tree.

Materials: `glphong.readers.materials.phong_from_pbr` (metallic-roughness to Phong);
``baseColorTexture`` through ``TEXCOORD_0`` only; ``COLOR_0`` vertex colours multiply it.
"""

from __future__ import annotations

import json
import math
import os
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..scene import Camera, Material, Object, Texture
from .materials import phong_from_pbr
from .meshes import from_trimesh_scene, material_from_trimesh, mesh_from_trimesh, texture_from_image

#: glTF sampler wrap codes (the GL enums) to `Texture` wrap modes.
WRAP_CODES = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
#: Primitive modes trimesh keeps as geometry, in order (points, lines, triangles, strips).
_KEPT_MODES = (0, 1, 4, 5)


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


@dataclass(frozen=True)
class GltfContents:
    """What `read_gltf` found: the objects, and the file's first camera (or None)."""

    objects: tuple[Object, ...]
    camera: FileCamera | None


def read_json(path: Path) -> dict:
    """The JSON of a ``.gltf`` file, or of a GLB's first chunk."""
    data = path.read_bytes()
    if data[:4] == b"glTF":
        if len(data) < 20:
            raise GltfError("a GLB file shorter than its header")
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != 0x4E4F534A or 20 + length > len(data):
            raise GltfError("a GLB file whose first chunk is not its JSON")
        text = data[20 : 20 + length]
    else:
        text = data
    try:
        header = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GltfError(f"not valid glTF JSON ({exc})") from None
    if not isinstance(header, dict):
        raise GltfError("not valid glTF JSON (not an object)")
    return header


def read_gltf(path: str | os.PathLike, tm_scene=None) -> GltfContents:
    """The objects and camera of a glTF or GLB file at `path` (`tm_scene`: trimesh's reading
    of it, if already loaded). Raises `GltfError` (JSON) or trimesh's own errors."""
    path = Path(path)
    header = read_json(path)
    if tm_scene is None:
        import trimesh

        tm_scene = trimesh.load(str(path), process=False)
    primitives = _primitives_by_geometry(header, tm_scene)
    materials: dict[int, Material] = {}
    textures: dict[tuple[int, int], Texture] = {}

    def material_for(name: str, geometry) -> Material:
        prim = primitives.get(name)
        if prim is None:
            return material_from_trimesh(geometry)  # the file's numbers could not be matched
        index = prim.get("material")
        if index is None:
            return phong_from_pbr((1.0, 1.0, 1.0), 1.0, 1.0)
        if index not in materials:
            materials[index] = _material(header, index, geometry, textures)
        return materials[index]

    def mesh_for(name: str, geometry):
        prim = primitives.get(name)
        normals = prim is not None and "NORMAL" in prim.get("attributes", {})
        return mesh_from_trimesh(geometry, normals=normals)

    objects = from_trimesh_scene(tm_scene, material_for, mesh_for)
    return GltfContents(objects, _first_camera(header))


def _primitives_by_geometry(header: dict, tm_scene) -> dict[str, dict]:
    """{trimesh geometry name: the glTF primitive it came from}. trimesh makes one geometry
    per primitive, in the file's order; the match is kept only where every vertex count
    agrees with the POSITION accessor (else {} and trimesh's own values are used)."""
    geometry = getattr(tm_scene, "geometry", None)
    if geometry is None:
        return {}
    prims = [
        p
        for m in header.get("meshes", [])
        for p in m.get("primitives", [])
        if p.get("mode", 4) in _KEPT_MODES
    ]
    names = list(geometry)
    if len(prims) != len(names):
        return {}
    accessors = header.get("accessors", [])
    for prim, name in zip(prims, names):
        try:
            count = accessors[prim["attributes"]["POSITION"]]["count"]
        except (KeyError, IndexError, TypeError):
            return {}
        if len(getattr(geometry[name], "vertices", ())) != count:
            return {}
    return dict(zip(names, prims))


def _material(header: dict, index: int, geometry, textures: dict[tuple[int, int], Texture]) -> Material:
    try:
        spec = header["materials"][index]
    except (KeyError, IndexError, TypeError):
        return material_from_trimesh(geometry)
    pbr = spec.get("pbrMetallicRoughness", {}) or {}
    texture = None
    info = pbr.get("baseColorTexture")
    if isinstance(info, dict) and info.get("texCoord", 0) != 0:
        warnings.warn(
            f"material {spec.get('name', index)!r}: its baseColorTexture uses TEXCOORD_"
            f"{info['texCoord']}; only TEXCOORD_0 is read, so it draws untextured",
            RuntimeWarning,
            stacklevel=2,
        )
    elif isinstance(info, dict) and "index" in info:
        image = getattr(
            getattr(getattr(geometry, "visual", None), "material", None), "baseColorTexture", None
        )
        if image is not None:
            wrap = _wrap(header, info["index"])
            key = (id(image), hash(wrap))
            if key not in textures:
                textures[key] = texture_from_image(image, wrap)
            texture = textures[key]
    return phong_from_pbr(
        pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0)),
        pbr.get("metallicFactor", 1.0),
        pbr.get("roughnessFactor", 1.0),
        texture=texture,
        double_sided=bool(spec.get("doubleSided", False)),
    )


def _wrap(header: dict, texture_index: int) -> tuple[str, str]:
    """(wrap_s, wrap_t) of a texture's sampler (repeat where none is given)."""
    try:
        sampler = header["samplers"][header["textures"][texture_index]["sampler"]]
    except (KeyError, IndexError, TypeError):
        return ("repeat", "repeat")
    return (
        WRAP_CODES.get(sampler.get("wrapS", 10497), "repeat"),
        WRAP_CODES.get(sampler.get("wrapT", 10497), "repeat"),
    )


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
        world = parent @ _local_matrix(node)
        cam_index = node.get("camera")
        if isinstance(cam_index, int) and 0 <= cam_index < len(cameras):
            found = _file_camera(cameras[cam_index], world, node.get("name"))
            if found is not None:
                return found
        stack.extend((c, world) for c in reversed(node.get("children", [])))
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
