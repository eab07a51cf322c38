"""glTF 2.0 and GLB files: `read_gltf` gives the file's objects, its camera and its lights.

trimesh reads the geometry and the node tree (TRS and matrix transforms composed parent to
child; one geometry per primitive, its uv flipped to the bottom-left origin of docs/conventions.md
section 10).
The file's own JSON gives what trimesh rounds or drops: the material factors as written, the
samplers' wrap modes, and the cameras with their place in the node tree.

Materials: `glphong.readers.materials.phong_from_pbr` (metallic-roughness to Phong);
``baseColorTexture``, ``emissiveTexture`` and ``normalTexture`` through ``TEXCOORD_0`` only,
each with its ``KHR_texture_transform`` where it has one;
``COLOR_0`` vertex colours multiply the base colour; ``TANGENT`` gives the normal map's frame.

The node tree (world matrices, names, the camera) is read by `glphong.readers.gltf_nodes`,
the lights (``KHR_lights_punctual``) by `glphong.readers.gltf_lights`.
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

from ..errors import InvalidValueError, describe
from ..lights import Light
from ..material import IDENTITY_UV
from ..scene import Material, Object, Texture
from .files import REASONS, named_file, warn
from .gltf_lights import EXTENSION as LIGHTS_EXTENSION
from .gltf_lights import file_lights
from .gltf_nodes import FileCamera, GltfError, _first_camera, node_names, node_worlds
from .materials import phong_from_pbr
from .meshes import (
    check_texture_size,
    from_trimesh_scene,
    material_from_trimesh,
    mesh_from_trimesh,
    place_geometries,
    texture_from_image,
    warn_maps_without_uv,
)

#: glTF sampler wrap codes (the GL enums) to `Texture` wrap modes.
WRAP_CODES = {10497: "repeat", 33071: "clamp", 33648: "mirror"}


#: Primitive modes trimesh keeps as geometry, in order (points, lines, triangles, strips).
_KEPT_MODES = (0, 1, 4, 5)


@dataclass(frozen=True)
class GltfContents:
    """What `read_gltf` found: the objects, the file's first camera (or None), and the lights
    its nodes place (None where it places none)."""

    objects: tuple[Object, ...]
    camera: FileCamera | None
    lights: tuple[Light, ...] | None = None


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
    except RecursionError:
        raise GltfError("not valid glTF JSON (nested too deeply to read)") from None
    if not isinstance(header, dict):
        raise GltfError("not valid glTF JSON (not an object)")
    return header


def read_gltf(path: str | os.PathLike, tm_scene=None) -> GltfContents:
    """The objects and camera of a glTF or GLB file at `path` (`tm_scene`: trimesh's reading
    of it, if already loaded). Objects come in the order of the file's nodes (node 0 first;
    a node of several primitives gives one object per primitive, in their order), each with
    its node's world transform, composed in one walk of the node tree. Raises `GltfError`
    (the JSON, or a node tree that is not a tree) or trimesh's own errors. What is not used
    (textures that cannot be read, extensions) is a `SceneFileWarning`."""
    path = Path(path)
    header = read_json(path)
    if tm_scene is None:
        from .files import load_trimesh

        tm_scene = load_trimesh(path)
    _warn_extensions(path, header)
    _warn_unused_maps(path, header)
    primitives = _primitives_by_geometry(header, tm_scene)
    materials: dict[int, Material] = {}
    textures: dict[tuple, Texture | None] = {}
    warned: set = set()

    def material_for(name: str, geometry) -> Material:
        prim = primitives.get(name)
        if prim is None:
            return material_from_trimesh(geometry)  # the file's numbers could not be matched
        index = prim.get("material")
        if index is None:
            return phong_from_pbr((1.0, 1.0, 1.0), 1.0, 1.0)
        if index not in materials:
            materials[index] = _material(path, header, index, geometry, textures)
        warn_maps_without_uv(path, materials[index], geometry, warned)
        return materials[index]

    def mesh_for(name: str, geometry):
        prim = primitives.get(name)
        normals = prim is not None and "NORMAL" in prim.get("attributes", {})
        tangents = None
        if prim is not None and "TANGENT" in prim.get("attributes", {}):
            tangents = _accessor_floats(path, header, prim["attributes"]["TANGENT"], 4)
            if tangents is None or len(tangents) != len(geometry.vertices):
                warn(f"{path}: a TANGENT accessor cannot be read; tangents are computed from the uv")
                tangents = None
        return mesh_from_trimesh(geometry, normals=normals, tangents=tangents)

    by_mesh = _geometries_by_mesh(header, tm_scene) if primitives else None
    if by_mesh is None:  # trimesh's geometries could not be matched to the file's primitives
        objects = from_trimesh_scene(tm_scene, material_for, mesh_for)
    else:
        objects = place_geometries(_placements(header, by_mesh), tm_scene.geometry, material_for, mesh_for)
    lights, unknown = file_lights(header)
    if unknown:
        usable = "drawn with the file's other lights" if lights else "drawn with the default lights"
        warn(f"{path}: {LIGHTS_EXTENSION}: left out light(s) of unknown type: {', '.join(unknown)}; {usable}")
    return GltfContents(objects, _first_camera(header), lights or None)


def _placements(header: dict, by_mesh: dict[int, list[str]]) -> list[tuple[str, str, np.ndarray]]:
    """(object name, geometry name, world matrix) of every primitive a reached node places,
    in node order (file order), then primitive order."""
    worlds = node_worlds(header)
    nodes = header["nodes"]
    names = node_names(header)
    used = set(names)
    found = []
    for i in sorted(worlds):
        geometries = by_mesh.get(nodes[i].get("mesh"), []) if "mesh" in nodes[i] else []
        for k, geometry in enumerate(geometries):
            name = names[i]
            if len(geometries) > 1:
                name = f"{names[i]}_{k}"
                while name in used:
                    name += "_"
                used.add(name)
            found.append((name, geometry, worlds[i]))
    return found


def _geometries_by_mesh(header: dict, tm_scene) -> dict[int, list[str]] | None:
    """{glTF mesh index: trimesh's geometry names of its primitives, in order}, or None where
    they cannot be matched one to one (see `_primitives_by_geometry`)."""
    names = iter(list(getattr(tm_scene, "geometry", {}) or {}))
    by_mesh: dict[int, list[str]] = {}
    meshes = header.get("meshes", [])
    if not isinstance(meshes, list):
        return None
    for m, mesh in enumerate(meshes):
        prims = mesh.get("primitives", []) if isinstance(mesh, dict) else []
        kept = [p for p in prims if isinstance(p, dict) and p.get("mode", 4) in _KEPT_MODES]
        try:
            by_mesh[m] = [next(names) for _ in kept]
        except StopIteration:
            return None
    if next(names, None) is not None:
        return None
    return by_mesh


#: The texture-info extension glphong reads: a uv transform (`gltf_uv_matrix`).
TRANSFORM_EXTENSION = "KHR_texture_transform"
#: The glTF extensions glphong reads.
READ_EXTENSIONS: frozenset[str] = frozenset({LIGHTS_EXTENSION, TRANSFORM_EXTENSION})


def _warn_extensions(path: Path, header: dict) -> None:
    """One warning naming the extensions the file uses that glphong does not read."""
    names: list[str] = []
    for key in ("extensionsRequired", "extensionsUsed"):
        given = header.get(key, [])
        if isinstance(given, list):
            names += [str(n) for n in given]
    for spec in header.get("materials", []) if isinstance(header.get("materials"), list) else []:
        if isinstance(spec, dict) and isinstance(spec.get("extensions"), dict):
            names += [str(n) for n in spec["extensions"]]
    unread = [n for n in dict.fromkeys(names) if n not in READ_EXTENSIONS]
    if unread:
        warn(
            f"{path}: uses glTF extension(s) glphong does not read: {', '.join(unread)}; "
            f"drawn without them (core glTF only)"
        )


#: Material maps a glTF file may hold that glphong does not draw.
UNUSED_MAPS = ("occlusionTexture", "metallicRoughnessTexture")


def _warn_unused_maps(path: Path, header: dict) -> None:
    """One warning naming the material maps the file holds that glphong does not use."""
    specs = header.get("materials", [])
    found: list[str] = []
    for spec in specs if isinstance(specs, list) else []:
        if not isinstance(spec, dict):
            continue
        pbr = spec.get("pbrMetallicRoughness")
        pbr = pbr if isinstance(pbr, dict) else {}
        found += [key for key in UNUSED_MAPS if key in spec or key in pbr]
    unused = [key for key in UNUSED_MAPS if key in found]
    if unused:
        warn(
            f"{path}: its materials hold {', '.join(unused)}, which glphong does not use; drawn without them"
        )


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


def _material(
    path: Path, header: dict, index: int, geometry, textures: dict[tuple, Texture | None]
) -> Material:
    try:
        spec = header["materials"][index]
    except (KeyError, IndexError, TypeError):
        return material_from_trimesh(geometry)
    if not isinstance(spec, dict):
        return material_from_trimesh(geometry)
    pbr = spec.get("pbrMetallicRoughness", {}) or {}
    if not isinstance(pbr, dict):
        pbr = {}
    label = f"material {spec.get('name', index)!r}"
    material = getattr(getattr(geometry, "visual", None), "material", None)
    texture = _texture_map(
        path, header, label, "baseColorTexture", pbr.get("baseColorTexture"), material, textures
    )
    emissive_texture = _texture_map(
        path, header, label, "emissiveTexture", spec.get("emissiveTexture"), material, textures
    )
    normal_info = spec.get("normalTexture")
    normal_texture = _texture_map(path, header, label, "normalTexture", normal_info, material, textures)
    try:
        return phong_from_pbr(
            _numbers(pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0))),
            _number(pbr.get("metallicFactor", 1.0)),
            _number(pbr.get("roughnessFactor", 1.0)),
            texture=texture,
            double_sided=bool(spec.get("doubleSided", False)),
            emissive=_numbers(spec.get("emissiveFactor", (0.0, 0.0, 0.0)), "emissiveFactor", 3),
            emissive_texture=emissive_texture,
            alpha_mode=str(spec.get("alphaMode", "OPAQUE")),
            alpha_cutoff=_number(spec.get("alphaCutoff", 0.5)),
            normal_texture=normal_texture,
            normal_scale=_number(normal_info.get("scale", 1.0)) if isinstance(normal_info, dict) else 1.0,
        )
    except (TypeError, ValueError) as exc:
        raise GltfError(f"materials[{index}]: expected numbers in its factors ({exc})") from None


def _texture_map(
    path: Path, header: dict, label: str, key: str, info, material, textures: dict
) -> Texture | None:
    """The Texture of a material's map `key` ("baseColorTexture", "emissiveTexture"), whose
    texture info in the file is `info`, from the image trimesh read into `material` (its
    attribute of that name), with the info's ``KHR_texture_transform`` as its uv transform;
    None, with a warning, where it cannot be used (a uv set other than TEXCOORD_0 included)."""
    if not isinstance(info, dict) or "index" not in info:
        return None
    transform = _transform(label, key, info)
    texcoord, source = info.get("texCoord", 0), ""
    if transform is not None and "texCoord" in transform:
        texcoord, source = transform["texCoord"], f" ({TRANSFORM_EXTENSION}'s texCoord)"
    if texcoord != 0:
        warn(
            f"{path}: {label}: its {key} uses TEXCOORD_{texcoord}{source}; only "
            f"TEXCOORD_0 is read, so it draws without it"
        )
        return None
    image = getattr(material, key, None)
    if image is None:
        warn(f"{path}: {label}: its {key} {_image_problem(path, header, info['index'])}; it draws without it")
        return None
    wrap = _wrap(header, info["index"])
    mipmaps = _mipmaps(header, info["index"])
    matrix = None if transform is None else _transform_matrix(label, key, transform)
    cache = (id(image), wrap, mipmaps, None if matrix is None else tuple(matrix.ravel().tolist()))
    if cache not in textures:
        try:
            textures[cache] = texture_from_image(image, wrap, mipmaps=mipmaps, uv_transform=matrix)
        except InvalidValueError as exc:
            warn(f"{path}: {label}: its {key} is not used: {exc}; it draws without it")
            textures[cache] = None
    return textures[cache]


def gltf_uv_matrix(offset=(0.0, 0.0), rotation: float = 0.0, scale=(1.0, 1.0)) -> np.ndarray:
    """The 2 x 3 `Texture.uv_transform` in glphong's uv (origin bottom-left, v up) that does
    what ``KHR_texture_transform``'s `offset`, `rotation` (radians) and `scale` do in glTF's
    uv (origin top-left, v down): the extension's ``T @ R @ S``, with
    ``R = [[cos, sin], [-sin, cos]]``, between two flips of v (``v -> 1 - v``)."""
    (ox, oy), (sx, sy) = offset, scale
    c, s = math.cos(rotation), math.sin(rotation)
    gltf = np.array([[1.0, 0.0, ox], [0.0, 1.0, oy], [0.0, 0.0, 1.0]])
    gltf = gltf @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([sx, sy, 1.0])
    flip = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, 1.0]])
    return (flip @ gltf @ flip)[:2] + 0.0  # + 0.0: no -0.0


def _transform(label: str, key: str, info: dict) -> dict | None:
    """The ``KHR_texture_transform`` object of a texture info, None where it has none."""
    extensions = info.get("extensions")
    if not isinstance(extensions, dict) or TRANSFORM_EXTENSION not in extensions:
        return None
    transform = extensions[TRANSFORM_EXTENSION]
    if not isinstance(transform, dict):
        raise GltfError(
            f"{label}: its {key}'s {TRANSFORM_EXTENSION}: expected an object, got {describe(transform)}"
        )
    return transform


def _transform_matrix(label: str, key: str, transform: dict) -> np.ndarray | None:
    """`gltf_uv_matrix` of a ``KHR_texture_transform`` object (None where it is the identity);
    a GltfError naming the map and the property where one is not the numbers it should be."""
    values: list = []
    for name, default in (("offset", (0.0, 0.0)), ("rotation", 0.0), ("scale", (1.0, 1.0))):
        value = transform.get(name, default)
        try:
            if name == "rotation":
                values.append(_number(value))
            elif not isinstance(value, (list, tuple)) or len(value) != 2:
                raise ValueError(f"got {value!r}")
            else:
                values.append(tuple(_number(v) for v in value))
        except ValueError:
            expected = "a number (radians)" if name == "rotation" else "2 numbers"
            raise GltfError(
                f"{label}: its {key}'s {TRANSFORM_EXTENSION} {name}: expected {expected}, "
                f"got {describe(value)}"
            ) from None
    matrix = gltf_uv_matrix(*values)
    return None if np.array_equal(matrix, IDENTITY_UV) else matrix


def _number(value) -> float:
    """A finite JSON number as a float, else ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"got {value!r}")
    return float(value)


def _numbers(value, name: str = "baseColorFactor", count: int = 4) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) < 3:
        raise ValueError(f"{name}: expected {count} numbers, got {value!r}")
    return tuple(_number(v) for v in value)


def _image_problem(path: Path, header: dict, texture_index) -> str:
    """Why a texture's image was not read (trimesh drops such images without a word), as the
    rest of a sentence: "(image 'a.png') is outside the folder ...", "... is 30000x30000 ..."."""
    try:
        source = header["textures"][texture_index]["source"]
        image = header["images"][source]
    except (KeyError, IndexError, TypeError):
        return f"names texture {texture_index!r}, which names no image"
    if not isinstance(image, dict):
        return f"(image {source!r}) is not an image object"
    uri = image.get("uri")
    if image.get("mimeType") == "image/ktx2":
        return f"(image {source}) is a KTX2 image, which is not read"
    data = None
    if isinstance(uri, str) and not uri.startswith("data:"):
        from urllib.parse import unquote

        label = f"(image {uri!r})"
        file, reason = named_file(path.parent, unquote(uri))
        if reason is not None:
            return f"{label} {REASONS[reason]}"
        data = file.read_bytes()
    elif isinstance(uri, str):
        label = f"(image {source}, a data URI)"
        data = _data_uri(uri)
    else:
        label = f"(image {source}, bufferView {image.get('bufferView')!r})"
        data = _view_bytes(path, header, image.get("bufferView"))
    if data is None:
        return f"{label} cannot be read"
    return f"{label} {_image_bytes_problem(data)}"


def _image_bytes_problem(data: bytes) -> str:
    import io

    from PIL import Image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data)) as im:
                check_texture_size(*im.size)
    except Image.DecompressionBombError as exc:
        return f"is too large to read ({exc})".replace(" DOS attack", "").replace(", could be", ": could be")
    except InvalidValueError as exc:
        return f"is too large to read ({str(exc).removeprefix('texture: ')})"
    except Exception as exc:  # Pillow raises many types for a corrupt image
        return f"is not an image Pillow reads ({type(exc).__name__}: {exc})"
    return "cannot be read"


def _data_uri(uri: str) -> bytes | None:
    import base64
    import binascii

    head, _, body = uri.partition(",")
    try:
        return base64.b64decode(body) if head.endswith(";base64") else body.encode()
    except (binascii.Error, ValueError):
        return None


def _view_bytes(path: Path, header: dict, view) -> bytes | None:
    """The bytes of a bufferView (a GLB's binary chunk, a data URI or a file beside it)."""
    try:
        spec = header["bufferViews"][view]
        buffer = header["buffers"][spec.get("buffer", 0)]
        start = int(spec.get("byteOffset", 0))
        length = int(spec["byteLength"])
    except (KeyError, IndexError, TypeError, ValueError):
        return None
    uri = buffer.get("uri") if isinstance(buffer, dict) else None
    if uri is None:
        blob = _glb_binary(path)
    elif isinstance(uri, str) and uri.startswith("data:"):
        blob = _data_uri(uri)
    elif isinstance(uri, str):
        file, reason = named_file(path.parent, uri)
        blob = None if reason else file.read_bytes()
    else:
        blob = None
    return None if blob is None else blob[start : start + length]


def _glb_binary(path: Path) -> bytes | None:
    data = path.read_bytes()
    if data[:4] != b"glTF" or len(data) < 20:
        return None
    (json_length,) = struct.unpack_from("<I", data, 12)
    at = 20 + json_length
    if at + 8 > len(data):
        return None
    length, kind = struct.unpack_from("<II", data, at)
    return data[at + 8 : at + 8 + length] if kind == 0x004E4942 else None


#: glTF sampler min filters that ask for no mipmaps (NEAREST, LINEAR).
NO_MIPMAP_FILTERS = (9728, 9729)


def _accessor_floats(path: Path, header: dict, index, width: int) -> np.ndarray | None:
    """(count, width) float64 of a float accessor of `width` components (VEC4 for TANGENT),
    or None where it is not one or its bytes cannot be read."""
    try:
        accessor = header["accessors"][index]
        if accessor.get("componentType") != 5126 or accessor.get("type") != f"VEC{width}":
            return None
        count = int(accessor["count"])
        view = header["bufferViews"][accessor["bufferView"]]
        stride = int(view.get("byteStride", 4 * width))
    except (KeyError, IndexError, TypeError, ValueError):
        return None
    data = _view_bytes(path, header, accessor.get("bufferView"))
    start = int(accessor.get("byteOffset", 0))
    if (
        data is None
        or count < 1
        or stride < 4 * width
        or start + stride * (count - 1) + 4 * width > len(data)
    ):
        return None
    rows = np.lib.stride_tricks.as_strided(
        np.frombuffer(data, np.uint8, offset=start), (count, 4 * width), (stride, 1)
    )
    values = np.ascontiguousarray(rows).view("<f4").astype(np.float64)
    return values if np.all(np.isfinite(values)) else None


def _mipmaps(header: dict, texture_index: int) -> bool:
    """Whether a texture's sampler lets it have mipmaps (all but minFilter NEAREST or LINEAR)."""
    try:
        sampler = header["samplers"][header["textures"][texture_index]["sampler"]]
    except (KeyError, IndexError, TypeError):
        return True
    return not (isinstance(sampler, dict) and sampler.get("minFilter") in NO_MIPMAP_FILTERS)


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
