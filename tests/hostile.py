"""Small mesh, scene and image files written byte by byte for the hostile-input tests: glTF /
GLB of triangles under any node list, PNGs of any header (a huge image of zeros compresses to
a few hundred bytes), ASCII PLY and OBJ text."""

from __future__ import annotations

import base64
import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

#: One triangle (x, y in [0, 1], z = 0) with uv: POSITION, TEXCOORD_0 and indices.
_POSITIONS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
_UV = np.array([[0, 1], [1, 1], [0, 0]], np.float32)
_INDICES = np.array([0, 1, 2], np.uint16)


def triangle_header(nodes, roots=None, *, images=None, material=None, extra=None) -> tuple[dict, bytes]:
    """(glTF JSON, binary buffer) of one triangle mesh placed by `nodes` (node dicts; "mesh": 0
    places the triangle), the default scene's roots `roots` (default [0]); `images` (glTF image
    dicts) give the material a baseColorTexture of image 0."""
    blob = _POSITIONS.tobytes() + _UV.tobytes() + _INDICES.tobytes() + b"\0\0"
    primitive: dict = {"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2}
    header: dict = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0] if roots is None else roots}],
        "nodes": nodes,
        "meshes": [{"primitives": [primitive]}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 24},
            {"buffer": 0, "byteOffset": 60, "byteLength": 6},
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": 3,
                "type": "VEC3",
                "min": [0, 0, 0],
                "max": [1, 1, 0],
            },
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"},
        ],
    }
    if images is not None or material is not None:
        primitive["material"] = 0
        pbr = {"baseColorTexture": {"index": 0}} if images is not None else {}
        header["materials"] = [material or {"pbrMetallicRoughness": pbr}]
    if images is not None:
        header["textures"] = [{"source": 0}]
        header["images"] = images
    header.update(extra or {})
    return header, blob


def gltf_text(header: dict, blob: bytes) -> str:
    """A .gltf of `header` with the buffer as a data URI."""
    header = json.loads(json.dumps(header))
    header["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    return json.dumps(header)


def glb_bytes(header: dict, blob: bytes) -> bytes:
    """A GLB of `header` (its JSON chunk) and `blob` (its binary chunk, buffer 0)."""
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def write_gltf(path: Path, nodes, roots=None, **kw) -> Path:
    path.write_text(gltf_text(*triangle_header(nodes, roots, **kw)))
    return path


def chain_nodes(n: int) -> list[dict]:
    """`n` nodes, each placing the triangle, each the child of the one before."""
    nodes: list[dict] = [{"mesh": 0, "translation": [0.01, 0, 0], "children": [i + 1]} for i in range(n - 1)]
    return nodes + [{"mesh": 0}]


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )


def png_bytes(width: int, height: int, *, depth: int = 8, colour: int = 2, rows: int | None = None) -> bytes:
    """A PNG of zeros, `width` x `height`, bit `depth`, PNG `colour` type (0 grey, 2 RGB); only
    the first `rows` rows are written (None: all), so a huge header costs a few bytes."""
    channels = 3 if colour == 2 else 1
    row = b"\0" * (1 + width * channels * depth // 8)
    comp = zlib.compressobj(9)
    data = b"".join(comp.compress(row) for _ in range(height if rows is None else rows)) + comp.flush()
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", data) + _chunk(b"IEND", b"")


def ply_text(vertices, faces) -> str:
    lines = [
        "ply",
        "format ascii 1.0",
        f"element vertex {len(vertices)}",
        "property float x",
        "property float y",
        "property float z",
        f"element face {len(faces)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    lines += [" ".join(map(str, v)) for v in vertices]
    lines += [f"{len(f)} " + " ".join(map(str, f)) for f in faces]
    return "\n".join(lines) + "\n"


TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"


def obj_text(mtllib: str | None = None, material: str | None = "paint", face: str = "f 1/1 2/2 3/3") -> str:
    head = f"mtllib {mtllib}\n" if mtllib else ""
    use = f"usemtl {material}\n" if material else ""
    return head + TRIANGLE_OBJ + use + face + "\n"


def run_python(code: str, *, timeout: float, stdin=None) -> subprocess.CompletedProcess:
    """`code` run by this Python in a fresh process that imports glphong from this checkout."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=ROOT,
        stdin=stdin,
    )
