"""trimesh objects to the scene model: `mesh_from_trimesh`, `from_trimesh_scene`, `texture_from_image`.

A ``trimesh.Scene`` keeps a graph of nodes, each placing one geometry with a 4x4 transform
(trimesh composes a file's transforms parent to child); a geometry placed by several nodes
becomes ONE `Mesh` in several `Object`s, so it uploads once (docs/conventions.md section 9).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import InvalidTypeError, InvalidValueError, describe
from ..scene import MAX_IMAGE_SIDE, MAX_TRANSFORM_ENTRY, Material, Mesh, Object, Texture
from .files import warn
from .materials import phong_from_mtl, phong_from_pbr

#: Material of a mesh whose file carries none (OBJ, PLY, STL, OFF: no two-sided flag, so
#: they load two-sided: docs/conventions.md section 9).
MESH_FILE_MATERIAL = Material(two_sided=True)


#: Rows of a texture image converted at once (a band's temporaries stay small).
_BAND_TEXELS = 1 << 20
#: Pillow modes of 16-bit (and 32-bit integer) grey images: read as 0..65535.
_WIDE_MODES = ("I;16", "I;16B", "I;16L", "I;16N", "I")


def texture_limit() -> int:
    """The most texels a texture read from a file may have: Pillow's own decompression-bomb
    limit (twice ``PIL.Image.MAX_IMAGE_PIXELS``, 179 million by default), each side at most
    `glphong.scene.MAX_IMAGE_SIDE`."""
    from PIL import Image

    limit = Image.MAX_IMAGE_PIXELS
    return MAX_IMAGE_SIDE * MAX_IMAGE_SIDE if limit is None else min(2 * int(limit), MAX_IMAGE_SIDE**2)


def check_texture_size(width: int, height: int) -> None:
    """Refuse (InvalidValueError) a texture image of `width` x `height` over `texture_limit`,
    from the sizes in its header, before anything is decoded."""
    limit = texture_limit()
    if max(width, height) > MAX_IMAGE_SIDE or width * height > limit:
        raise InvalidValueError(
            f"texture: expected at most {limit:,} texels with sides of at most {MAX_IMAGE_SIDE}, "
            f"got {width}x{height} ({width * height:,} texels)"
        )


def texture_from_image(
    image, wrap: str | tuple[str, str] = "repeat", mipmaps: bool = True, uv_transform=None
) -> Texture:
    """A `Texture` of a Pillow image (as trimesh gives them, possibly not decoded yet) or an
    image array: uint8 RGB texels as stored, without an sRGB decode (docs/conventions.md
    section 10), RGBA where the image has an alpha channel or a transparent colour (section
    14). Palette and grey images are expanded to RGB, 16-bit images rounded to 8 bits
    (value / 257), float ones clipped to [0, 1]. The size is checked from the image's header
    first (`check_texture_size`), and the image is converted a band of rows at a time, so
    memory is the decoded image plus 3 bytes a texel. An image that cannot be decoded raises
    InvalidValueError."""
    if isinstance(image, np.ndarray):
        return Texture(image, wrap, mipmaps, uv_transform)
    mode = getattr(image, "mode", None)
    size = getattr(image, "size", None)
    if mode is None or size is None or not hasattr(image, "convert"):
        raise InvalidTypeError(f"texture: expected a Pillow image or an image array, got {describe(image)}")
    width, height = (int(v) for v in size)
    check_texture_size(width, height)
    from PIL import Image

    try:
        image.load()
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError, EOFError) as exc:
        raise InvalidValueError(f"texture: the image cannot be decoded ({exc})") from None
    mode = image.mode
    alpha = (
        mode not in _WIDE_MODES
        and mode != "F"
        and (any(band in ("A", "a") for band in image.getbands()) or "transparency" in image.info)
    )
    try:
        texels = np.empty((height, width, 4 if alpha else 3), np.uint8)
    except MemoryError:
        raise InvalidValueError(f"texture: not enough memory for {width}x{height} texels") from None
    step = max(1, _BAND_TEXELS // max(width, 1))
    for top in range(0, height, step):
        bottom = min(height, top + step)
        band = image.crop((0, top, width, bottom))
        if mode in _WIDE_MODES:
            values = np.asarray(band).astype(np.int64)
            grey = ((np.clip(values, 0, 65535) + 128) // 257).astype(np.uint8)
            texels[top:bottom] = grey[:, :, None]
        elif mode == "F":
            values = np.nan_to_num(np.asarray(band, dtype=np.float32), nan=0.0)
            grey = np.rint(np.clip(values, 0.0, 1.0) * 255.0).astype(np.uint8)
            texels[top:bottom] = grey[:, :, None]
        else:
            texels[top:bottom] = np.asarray(band.convert("RGBA" if alpha else "RGB"))
    return Texture(texels, wrap, mipmaps, uv_transform)


def _unit_colors(values, n: int) -> np.ndarray | None:
    """(n, 3) floats in [0, 1] of per-vertex colours as trimesh stores them (uint8 RGBA, or a
    glTF COLOR_0 accessor: floats, or normalised 8/16-bit integers); None if not per vertex."""
    arr = np.asarray(values)
    if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] not in (3, 4):
        return None
    if arr.dtype == np.uint8:
        rgb = arr[:, :3] / 255.0
    elif arr.dtype == np.uint16:
        rgb = arr[:, :3] / 65535.0
    else:
        rgb = arr[:, :3].astype(np.float64)
    return np.clip(rgb, 0.0, 1.0)


def mesh_from_trimesh(tm, *, normals: bool = False, tangents: np.ndarray | None = None) -> Mesh:
    """A `Mesh` of a ``trimesh.Trimesh``: vertices and faces as they are, its per-vertex
    colours (vertex colours, or the colours a textured glTF primitive keeps beside its uv),
    its uv where it has a texture visual (trimesh gives them bottom-left, v up: docs/conventions.md
    section 10), its vertex normals when `normals` (the file gave them), and `tangents`
    (the file's, (V, 4)) where it has uv."""
    vertices, faces = getattr(tm, "vertices", None), getattr(tm, "faces", None)
    if vertices is None or faces is None:
        raise InvalidTypeError(f"mesh: expected a trimesh.Trimesh, got {describe(tm)}")
    vertices = np.asarray(vertices, dtype=np.float64)
    n = len(vertices)
    visual = getattr(tm, "visual", None)
    kind = getattr(visual, "kind", None)
    colors = uv = None
    if kind == "vertex" and visual is not None:
        colors = _unit_colors(visual.vertex_colors, n)
    elif kind == "face":  # each face's colour on its corners (glphong.scene.Mesh.from_trimesh)
        return Mesh.from_trimesh(tm)
    elif kind == "texture" or hasattr(visual, "uv"):
        extra = getattr(visual, "vertex_attributes", None) or {}
        if "color" in extra:
            colors = _unit_colors(extra["color"], n)
        raw_uv = getattr(visual, "uv", None)
        if raw_uv is not None and len(raw_uv) == n:
            uv = np.asarray(raw_uv, dtype=np.float64)[:, :2]
    given = np.asarray(tm.vertex_normals) if normals else None
    tangents = tangents if uv is not None else None
    return Mesh(vertices, np.asarray(faces), colors=colors, normals=given, uv=uv, tangents=tangents)


def material_from_trimesh(tm) -> Material:
    """The Phong `Material` of a trimesh geometry's own material, by the rules of
    `glphong.readers.materials`: a PBR one (glTF) by `phong_from_pbr`, a simple one (OBJ's
    MTL) by `phong_from_mtl`; no material: `MESH_FILE_MATERIAL`. Values come as trimesh
    keeps them (8-bit colours); the glTF and OBJ readers read the files' own numbers."""
    visual = getattr(tm, "visual", None)
    mat = getattr(visual, "material", None) if getattr(visual, "kind", None) == "texture" else None
    if mat is None:
        return MESH_FILE_MATERIAL
    has_uv = getattr(visual, "uv", None) is not None
    if hasattr(mat, "baseColorFactor") or hasattr(mat, "metallicFactor"):
        factor = getattr(mat, "baseColorFactor", None)
        base = (
            (1.0, 1.0, 1.0)
            if factor is None
            else np.asarray(factor, dtype=np.float64)[:3]
            / (255.0 if np.asarray(factor).dtype == np.uint8 else 1.0)
        )
        image = getattr(mat, "baseColorTexture", None)
        metallic = getattr(mat, "metallicFactor", None)
        roughness = getattr(mat, "roughnessFactor", None)
        return phong_from_pbr(
            tuple(base),
            1.0 if metallic is None else metallic,
            1.0 if roughness is None else roughness,
            texture=texture_from_image(image) if image is not None and has_uv else None,
            double_sided=bool(getattr(mat, "doubleSided", False)),
        )

    def colour(name):
        value = getattr(mat, name, None)
        return None if value is None else np.asarray(value, dtype=np.float64)[:3] / 255.0

    image = getattr(mat, "image", None)
    return phong_from_mtl(
        colour("ambient"),
        colour("diffuse"),
        colour("specular"),
        getattr(mat, "glossiness", None),
        texture=texture_from_image(image) if image is not None and has_uv else None,
    )


def from_trimesh_scene(
    tm_scene,
    material_for: Callable[[str, object], Material] | None = None,
    mesh_for: Callable[[str, object], Mesh] | None = None,
) -> tuple[Object, ...]:
    """The `Object`s of a ``trimesh.Scene`` (or one ``trimesh.Trimesh``): one per node that
    places a triangle geometry, with that node's world transform and name, in the order of a
    depth-first walk of the graph (children in the order they were added); a geometry placed
    by several nodes is one `Mesh` (and one `Material`) shared by their Objects. Points and
    lines are not drawn; a node whose transform is singular (a zero scale hides it) neither.

    material_for(geometry_name, geometry) and mesh_for(...) replace `material_from_trimesh`
    and `mesh_from_trimesh` (the file readers pass the file's own numbers)."""
    if not hasattr(tm_scene, "graph"):
        if getattr(tm_scene, "faces", None) is None:
            raise InvalidTypeError(
                f"scene: expected a trimesh.Scene or trimesh.Trimesh, got {describe(tm_scene)}"
            )
        mesh = mesh_for("mesh", tm_scene) if mesh_for else mesh_from_trimesh(tm_scene)
        material = material_for("mesh", tm_scene) if material_for else material_from_trimesh(tm_scene)
        return (Object(mesh, material),)
    return place_geometries(graph_placements(tm_scene), tm_scene.geometry, material_for, mesh_for)


def graph_placements(tm_scene) -> list[tuple[str, str, np.ndarray]]:
    """(node, geometry name, world matrix) of every node of a ``trimesh.Scene`` that places a
    geometry, found in ONE depth-first walk from the base frame (each node's matrix composed
    once onto its parent's; asking trimesh for each node's transform apart costs a path
    search per node, minutes for a chain of a few hundred). Each node is visited once."""
    graph = tm_scene.graph
    forest = graph.transforms
    children: dict = forest.children
    edges: dict = forest.edge_data
    base = graph.base_frame
    found = []
    seen = {base}
    stack = [(base, child, np.eye(4)) for child in reversed(children.get(base, []))]
    while stack:
        parent, node, above = stack.pop()
        if node in seen:
            continue
        seen.add(node)
        data = edges.get((parent, node), {})
        matrix = data.get("matrix")
        world = above if matrix is None else above @ np.asarray(matrix, dtype=np.float64)
        if data.get("geometry") is not None:
            found.append((str(node), data["geometry"], world))
        stack.extend((node, child, world) for child in reversed(children.get(node, [])))
    return found


def place_geometries(
    placements,
    geometries,
    material_for: Callable[[str, object], Material] | None = None,
    mesh_for: Callable[[str, object], Mesh] | None = None,
) -> tuple[Object, ...]:
    """The `Object`s of `placements` ((object name, geometry name, world matrix), in the order
    the objects take) over `geometries` ({name: trimesh geometry}): a geometry without faces
    is left out, and so is a placement whose matrix is singular; a matrix that is not finite,
    or has an entry over `glphong.scene.MAX_TRANSFORM_ENTRY`, is an InvalidValueError naming
    the node."""
    cache: dict[str, tuple[Mesh, Material]] = {}
    objects = []
    for node, name, transform in placements:
        geometry = geometries.get(name)
        faces = getattr(geometry, "faces", None)
        if faces is None or len(faces) == 0:
            continue
        matrix = np.asarray(transform, dtype=np.float64)
        if not np.all(np.isfinite(matrix)):
            raise InvalidValueError(
                f"node {node!r}: its world transform is not finite (a scale or translation "
                f"overflows, or the file gives NaN)"
            )
        if np.abs(matrix).max() > MAX_TRANSFORM_ENTRY:
            raise InvalidValueError(
                f"node {node!r}: its world transform has an entry of {np.abs(matrix).max():.3g}, "
                f"expected at most {MAX_TRANSFORM_ENTRY:.3g} (the float32 range the renderers draw in)"
            )
        if name not in cache:
            mesh = mesh_for(name, geometry) if mesh_for else mesh_from_trimesh(geometry)
            material = material_for(name, geometry) if material_for else material_from_trimesh(geometry)
            if mesh.uv is None and (material.texture is not None or material.emissive_texture is not None):
                material = _untextured(material)
            cache[name] = (mesh, material)
        mesh, material = cache[name]
        try:
            objects.append(Object(mesh, material, matrix, name=node))
        except InvalidValueError:  # a singular transform (a zero scale hides a node): not drawn
            continue
    if not objects:
        raise InvalidValueError("scene: holds no triangles")
    return tuple(objects)


def _untextured(material: Material) -> Material:
    """A texture needs texture coordinates: without them the material draws its colour."""
    from dataclasses import replace

    return replace(material, texture=None, emissive_texture=None)


def warn_maps_without_uv(path, material: Material, geometry, warned: set) -> None:
    """One warning for the file where a material's textures land on a mesh without uv (they
    are not drawn there)."""
    maps = [
        material.texture,
        material.emissive_texture,
        material.normal_texture,
        material.specular_texture,
        material.shininess_texture,
    ]
    if "uv" in warned or all(m is None for m in maps):
        return
    if getattr(getattr(geometry, "visual", None), "uv", None) is None:
        warn(
            f"{path}: a textured material is on a mesh without texture coordinates; "
            f"drawn without its textures"
        )
        warned.add("uv")
