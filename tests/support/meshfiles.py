"""Mesh files the tests write in their tmp_path: a .gltf of one textured quad seen by a camera
under a chain of nodes, and an OBJ of three material groups with its MTL and texture."""

from __future__ import annotations

import base64
import io
import json
import textwrap
from pathlib import Path

import numpy as np
from PIL import Image


def png_uri(image: np.ndarray) -> str:
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def write_gltf(
    tmp_path: Path,
    *,
    camera: dict,
    camera_nodes: list,
    sampler=None,
    material=None,
    normals=None,
    name="made.gltf",
    texels=None,
    extra=None,
) -> Path:
    """A .gltf of one textured quad (x, y in [-1, 1], z = 0, facing +z, its texture upright)
    with the given camera under the given node chain (a list of node dicts, parent first);
    `texels` the image (default 2 x 2, the top left red), `extra` more top-level keys."""
    positions = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)  # glTF: v down
    indices = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    blob = positions.tobytes() + uv.tobytes() + indices.tobytes()
    attributes = {"POSITION": 0, "TEXCOORD_0": 1}
    if normals is not None:
        attributes["NORMAL"] = 3
    blob += np.asarray(normals if normals is not None else np.zeros((4, 3)), np.float32).tobytes()
    if texels is None:
        texels = np.zeros((2, 2, 3), np.uint8)
        texels[0, 0] = (255, 0, 0)  # top left red
    chain = []
    for i, node in enumerate(camera_nodes):
        node = dict(node)
        if i + 1 < len(camera_nodes):
            node["children"] = [2 + i]
        else:
            node["camera"] = 0
        chain.append(node)
    header = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0, "name": "quad"}] + chain,
        "meshes": [{"primitives": [{"attributes": attributes, "indices": 2, "material": 0}]}],
        "materials": [material or {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        "textures": [{"source": 0, **({"sampler": 0} if sampler else {})}],
        "samplers": [sampler] if sampler else [],
        "images": [{"uri": png_uri(texels)}],
        "cameras": [camera],
        "buffers": [
            {
                "byteLength": len(blob),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
            }
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12},
            {"buffer": 0, "byteOffset": 92, "byteLength": 48},
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": 4,
                "type": "VEC3",
                "min": [-1, -1, 0],
                "max": [1, 1, 0],
            },
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
            {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC3"},
        ],
        **(extra or {}),
    }
    path = tmp_path / name
    path.write_text(json.dumps(header))
    return path


#: The texels of the wood.png that write_obj writes beside the OBJ.
TEXELS = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)


def write_obj(folder: Path, mtl: str, obj_extra: str = "") -> Path:
    """parts.obj in `folder` (three `usemtl` groups: shiny, wood with uv, matte, then `obj_extra`),
    its parts.mtl of the text `mtl` (dedented) and wood.png of TEXELS."""
    Image.fromarray(TEXELS).save(folder / "wood.png")
    (folder / "parts.mtl").write_text(textwrap.dedent(mtl))
    (folder / "parts.obj").write_text(
        textwrap.dedent("""\
        mtllib parts.mtl
        v 0 0 0
        v 1 0 0
        v 1 1 0
        v 0 1 0
        v 2 0 0
        v 3 0 0
        v 3 1 0
        v 0 0 -1
        v 1 0 -1
        v 1 1 -1
        vt 0 0
        vt 1 0
        vt 1 1
        usemtl shiny
        f 1 2 3
        f 1 3 4
        usemtl wood
        f 5/1 6/2 7/3
        usemtl matte
        f 8 9 10
        """)
        + obj_extra
    )
    return folder / "parts.obj"
