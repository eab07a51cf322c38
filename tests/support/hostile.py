"""Small mesh, scene and image files written byte by byte for the hostile-input tests: glTF /
GLB of triangles under any node list, PNGs of any header (a huge image of zeros compresses to
a few hundred bytes), ASCII PLY and OBJ text."""

from __future__ import annotations

import base64
import json
import os
import re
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


# -- the fuzz cases ---------------------------------------------------------------------------

#: What a field mutation puts in place of a JSON value of a GLB.
HOSTILE_JSON = [-1, 0, 7, 2**31, 2**64, 1e308, -1e308, 1e-320, "x", "", [], {}, None, True, [0] * 20, [[]]]
#: What a field mutation puts in place of a number (or a quoted name) of a text file.
HOSTILE_WORDS = ["0", "-1", "-99999", "99999999999", "1e308", "-1e308", "nan", "inf", "1e-320", "x", "3.5"]
HOSTILE_NAMES = ['"../x.png"', '"/dev/zero"', '""', '"nosuch.ply"', '"tex.png"', '"tri.ply"']


def fuzz_seeds(folder: Path) -> dict[str, Path]:
    """The files the fuzz cases start from, written in `folder`: a GLB of two nodes with an
    embedded PNG texture, an OBJ with its MTL and texture, an ASCII and a binary PLY, a TOML
    scene placing a PLY and the OBJ with a texture."""
    folder.mkdir(parents=True, exist_ok=True)
    png = png_bytes(4, 4)
    header, blob = triangle_header(
        [{"mesh": 0, "children": [1]}, {"mesh": 0, "translation": [0.5, 0, 0], "scale": [2, 2, 2]}],
        images=[{"bufferView": 3, "mimeType": "image/png"}],
    )
    header["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(png)})
    blob += png
    header["buffers"][0]["byteLength"] = len(blob)
    (folder / "tri.glb").write_bytes(glb_bytes(header, blob))
    (folder / "tex.png").write_bytes(png)
    (folder / "tri.mtl").write_text(
        "newmtl paint\nKa 0.1 0.1 0.1\nKd 1 0.5 0\nKs 0.5 0.5 0.5\nNs 32\nmap_Kd tex.png\n"
    )
    (folder / "tri.obj").write_text(obj_text("tri.mtl") + "vn 0 0 1\nf 1/1/1 3/3/1 2/2/1\nf -3 -2 -1\n")
    square = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    (folder / "tri.ply").write_text(ply_text(square, [[0, 1, 2], [0, 2, 3]]))
    head = ply_text(square, [[0, 1, 2]]).split("end_header\n")[0]
    binary = head.replace("ascii", "binary_little_endian").replace("face 1", "face 2") + "end_header\n"
    body = np.array(square, "<f4").tobytes() + b"".join(
        struct.pack("<Biii", 3, *f) for f in ([0, 1, 2], [0, 2, 3])
    )
    (folder / "bin.ply").write_bytes(binary.encode() + body)
    (folder / "s.toml").write_text(
        "size = [24, 24]\nambient = 0.2\n[camera]\neye = [0.5, 0.5, 3]\ntarget = [0.5, 0.5, 0]\nfov = 40\n"
        '[[objects]]\nmesh = "tri.ply"\ntranslate = [0, 0, 0.1]\n[objects.material]\ncolor = [1, 0, 0]\n'
        '[[objects]]\nmesh = "tri.obj"\nscale = 0.5\n[objects.material]\ntexture = "tex.png"\n'
        'wrap = "clamp"\n[[lights]]\nposition = [1, 1, 3]\nintensity = [1, 1, 1]\n'
    )
    return {
        "glb": folder / "tri.glb",
        "obj": folder / "tri.obj",
        "mtl": folder / "tri.mtl",
        "png": folder / "tex.png",
        "ply": folder / "tri.ply",
        "bply": folder / "bin.ply",
        "toml": folder / "s.toml",
    }


#: The file each kind of case is loaded through (a mutated MTL or PNG is read by the OBJ).
LOADED_AS = {"mtl": "obj", "png": "obj"}


def _json_slots(value, found):
    """Every (container, key) of a JSON value, depth first."""
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, child in items:
        found.append((value, key))
        _json_slots(child, found)
    return found


def _glb_field(data: bytes, rng) -> bytes:
    length = struct.unpack_from("<I", data, 12)[0]
    header = json.loads(data[20 : 20 + length])
    for _ in range(rng.randint(1, 3)):
        container, key = rng.choice(_json_slots(header, []))
        container[key] = json.loads(json.dumps(rng.choice(HOSTILE_JSON)))  # a fresh copy
    rest = data[20 + length :]
    blob_length = struct.unpack_from("<I", rest, 0)[0]
    return glb_bytes(header, rest[8 : 8 + blob_length])


def _text_field(data: bytes, rng) -> bytes:
    text = data.decode("latin-1")
    spans = [m.span() for m in re.finditer(r'-?\d+(?:\.\d+)?(?:e[-+]?\d+)?|"[^"\n]*"', text)]
    for _ in range(rng.randint(1, 3)):
        if not spans:
            break
        start, end = rng.choice(spans)
        word = rng.choice(HOSTILE_NAMES if text[start] == '"' else HOSTILE_WORDS)
        text = text[:start] + word + text[end:]
        spans = [m.span() for m in re.finditer(r'-?\d+(?:\.\d+)?(?:e[-+]?\d+)?|"[^"\n]*"', text)]
    lines = text.split("\n")
    if rng.random() < 0.3 and len(lines) > 2:  # a line repeated or dropped
        i = rng.randrange(len(lines))
        lines[i:i] = [lines[i]] if rng.random() < 0.5 else []
        if lines and rng.random() < 0.5:
            del lines[rng.randrange(len(lines))]
    return "\n".join(lines).encode("latin-1")


def mutate(kind: str, data: bytes, rng) -> tuple[str, bytes]:
    """(how, the mutated bytes) of a seed file of `kind`: a truncation, byte flips, or a field
    mutation (a JSON value of a GLB, a number or quoted name of a text file)."""
    how = rng.choice(
        ["truncate", "flip", "field", "field"] if kind not in ("png", "bply") else ["truncate", "flip"]
    )
    if how == "truncate":
        return how, data[: rng.randrange(len(data))]
    if how == "flip":
        out = bytearray(data)
        for _ in range(rng.randint(1, 8)):
            out[rng.randrange(len(out))] = rng.randrange(256)
        return how, bytes(out)
    return how, (_glb_field(data, rng) if kind == "glb" else _text_field(data, rng))


def fuzz_case(
    folder: Path, seeds: dict[str, Path], kind: str, number: int, seed: int = 0
) -> tuple[Path, str]:
    """Case `number` of `kind`: a copy of the seed files in `folder` with the `kind` file
    mutated; (the file to load, how it was mutated)."""
    import random
    import shutil

    rng = random.Random(f"{seed}:{kind}:{number}")
    folder.mkdir(parents=True, exist_ok=True)
    for file in seeds.values():
        shutil.copyfile(file, folder / file.name)
    how, data = mutate(kind, seeds[kind].read_bytes(), rng)
    (folder / seeds[kind].name).write_bytes(data)
    return folder / seeds[LOADED_AS.get(kind, kind)].name, how


_CLI = """
import resource, sys
from glphong.cli import main
try:
    rc = main(sys.argv[2:])
finally:
    with open(sys.argv[1], "w") as fh:
        fh.write(str(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))
sys.exit(rc)
"""


def check_in_process(path: Path, renderer, limit_s: int = 10) -> tuple[str, str]:
    """("picture" | "error" | "FAIL", detail) of loading `path` with `glphong.load_scene` and
    drawing it 24 x 24 with `renderer`, in this process under a `limit_s` alarm: a picture,
    a one-line GlphongError, or a failure (a traceback, an error of several lines, a hang)."""
    import dataclasses
    import signal
    import traceback
    import warnings

    import glphong

    class Hang(BaseException):
        pass

    def alarm(signum, frame):
        raise Hang()

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(limit_s)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = glphong.load_scene(path)
            camera = dataclasses.replace(scene.camera, width=24, height=24)
            image = renderer.render(dataclasses.replace(scene, camera=camera), dtype=np.uint8)
        return "picture", str(image.shape)
    except glphong.GlphongError as exc:
        text = str(exc)
        return ("FAIL", f"an error of several lines: {text!r}") if "\n" in text else ("error", text)
    except Hang:
        return "FAIL", f"took over {limit_s} s"
    except BaseException:
        return "FAIL", traceback.format_exc()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def check_cli(path: Path, out: Path, limit_s: float) -> tuple[str, str, int]:
    """("picture" | "error" | "FAIL", detail, peak RSS in KiB) of ``glphong render PATH -o
    OUT.png --backend cpu --size 24x24`` in a fresh process: exit 0 with the picture written,
    or exit 1 with one error line (after one-line warnings, if any); nothing else on stderr."""
    peak = out.with_suffix(".rss")
    argv = ["render", str(path), "-o", str(out), "--backend", "cpu", "--size", "24x24"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    try:
        r = subprocess.run(
            [sys.executable, "-c", _CLI, str(peak), *argv],
            capture_output=True,
            text=True,
            timeout=limit_s,
            env=env,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        return "FAIL", f"glphong render took over {limit_s} s", 0
    rss = int(peak.read_text()) if peak.exists() else 0
    lines = r.stderr.splitlines()
    warned = all(line.startswith("glphong render: warning: ") for line in lines[:-1])
    if (
        r.returncode == 0
        and out.is_file()
        and warned
        and (not lines or lines[-1].startswith("glphong render: warning: "))
    ):
        return "picture", "", rss
    if r.returncode == 1 and lines and warned and lines[-1].startswith("glphong render: error: "):
        return "error", lines[-1], rss
    return "FAIL", f"exit {r.returncode}, stderr:\n{r.stderr}", rss


#: The kinds of case that `fuzz_sweep` also runs through the command line.
CLI_KINDS = ("glb", "obj", "ply", "toml")


def fuzz_sweep(folder: Path, per_kind: int, cli_every: int, seed: int = 0) -> dict:
    """Every kind's `per_kind` cases checked in this process, and every `cli_every`-th one of
    the `CLI_KINDS` also by the command line; {"counts": {outcome: n}, "failures": [...], "cli": n,
    "peak_kib": this process's peak RSS, "cli_peak_kib": the largest command's}."""
    import resource
    import shutil

    import glphong

    seeds = fuzz_seeds(folder / "seeds")
    counts: dict[str, int] = {}
    failures = []
    cli = cli_peak = 0
    with glphong.Renderer("cpu") as renderer:
        for number in range(per_kind):
            for kind in seeds:
                case = folder / f"{kind}-{number}"
                path, how = fuzz_case(case, seeds, kind, number, seed)
                outcome, detail = check_in_process(path, renderer)
                counts[outcome] = counts.get(outcome, 0) + 1
                if outcome == "FAIL":
                    failures.append(f"{kind} case {number} ({how}, in-process): {detail}")
                if cli_every and kind in CLI_KINDS and number % cli_every == cli_every - 1:
                    cli += 1
                    outcome, detail, rss = check_cli(path, case / "out.png", limit_s=30)
                    cli_peak = max(cli_peak, rss)
                    if outcome == "FAIL":
                        failures.append(f"{kind} case {number} ({how}, glphong render): {detail}")
                shutil.rmtree(case)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"counts": counts, "failures": failures, "cli": cli, "peak_kib": peak, "cli_peak_kib": cli_peak}
