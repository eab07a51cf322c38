"""OBJ files with their MTL materials: `read_obj` gives one object per material group.

trimesh reads the geometry, split by ``usemtl`` (one geometry per material, its uv as OBJ
writes them: bottom-left origin, v up, docs/conventions.md section 10). The MTL files named by ``mtllib`` are
read here for the numbers as written (trimesh rounds colours to 8 bits and fills in values a
file leaves out): Ka, Kd, Ks, Ke, Ns, d, Tr, illum, map_Kd, map_Ke, map_Ks, map_Ns and a
normal map (norm, map_Bump or bump), mapped by
`glphong.readers.materials.phong_from_mtl`. Objects come in the order their ``usemtl`` first
appears.

MTL libraries and textures are read only where `glphong.readers.files` allows: regular files
in the OBJ's folder or below (an MTL's textures: in the MTL's folder or below). Any other
name (absolute, ``../``, a FIFO or device) is not opened; a warning names it.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import InvalidValueError, SceneFileError
from ..scene import Material, Object, Texture
from .files import REASONS, named_file, warn
from .materials import phong_from_mtl
from .meshes import (
    MESH_FILE_MATERIAL,
    from_trimesh_scene,
    material_from_trimesh,
    mesh_from_trimesh,
    texture_from_image,
    warn_maps_without_uv,
)

#: Texture map options (map_Kd and the others) and how many values each takes (the file name
#: follows them).
_MAP_OPTIONS = {
    "-blendu": 1,
    "-blendv": 1,
    "-bm": 1,
    "-boost": 1,
    "-cc": 1,
    "-clamp": 1,
    "-imfchan": 1,
    "-mm": 2,
    "-o": 3,
    "-s": 3,
    "-t": 3,
    "-texres": 1,
    "-type": 1,
}

#: The options whose value is a word (a channel, a kind of map), taken whatever it is.
_WORD_OPTIONS = ("-imfchan", "-type")

#: MTL keys that glphong does not use (a warning names those a file holds).
UNUSED_KEYS = ("map_Ka", "map_d", "disp", "refl")
#: MTL keys of texture maps read as they are (with map_Kd's options).
MAP_KEYS = ("map_Kd", "map_Ke", "map_Ks", "map_Ns")
#: MTL keys of a normal map (the first a file gives is used).
NORMAL_KEYS = ("norm", "map_Bump", "map_bump", "bump")


def parse_mtl(path: Path) -> dict[str, dict]:
    """{material name: {"Ka", "Kd", "Ks", "Ke": (3,) or absent, "Ns", "d", "Tr", "illum",
    "map_Kd", "map_Ke", "map_Ks", "map_Ns", "normal_map": (file path, clamp), "normal_scale",
    "unused": the keys of
    `UNUSED_KEYS` it holds}} of
    an MTL file. Lines it does not use are skipped."""
    materials: dict[str, dict] = {}
    current: dict | None = None
    text = path.read_text(encoding="utf-8", errors="replace")
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, _, rest = line.partition(" ")
        rest = rest.strip()
        if key == "newmtl":
            current = materials.setdefault(rest, {})
            continue
        if current is None:
            continue
        try:
            if key in ("Ka", "Kd", "Ks", "Ke"):
                values = [float(v) for v in rest.split()]
                if len(values) in (1, 3):
                    current[key] = np.array(values * (3 if len(values) == 1 else 1))
            elif key in ("Ns", "d", "Tr"):
                current[key] = float(rest.split()[0])
            elif key == "illum":
                current["illum"] = int(float(rest.split()[0]))
            elif key in MAP_KEYS:
                current[key] = _map_file(rest, path.parent)
                current["folder"] = path.parent
            elif key in NORMAL_KEYS and "normal_map" not in current:
                current["normal_map"] = _map_file(rest, path.parent)
                current["normal_scale"] = _bump_multiplier(rest)
                current["folder"] = path.parent
            elif key in UNUSED_KEYS:
                current.setdefault("unused", []).append(key)
        except (ValueError, IndexError):
            continue  # a malformed value: the default stands
    return materials


def _map_file(rest: str, folder: Path) -> tuple[str, bool]:
    """(the file name as written, clamp) of a map line (map_Kd, ...) after its options."""
    tokens = rest.split()
    clamp = False
    i = 0
    while i < len(tokens) and tokens[i] in _MAP_OPTIONS:
        count = _MAP_OPTIONS[tokens[i]]
        if tokens[i] == "-clamp" and i + 1 < len(tokens):
            clamp = tokens[i + 1].lower() == "on"
        if tokens[i] in _WORD_OPTIONS:  # a word, not a number: -imfchan l, -type sphere
            i += 2
            continue
        i += 1
        while count and i < len(tokens) and re.fullmatch(r"[-+]?[\d.eE+-]+|on|off", tokens[i]):
            i += 1
            count -= 1
    return " ".join(tokens[i:]).replace("\\", "/"), clamp


def _bump_multiplier(rest: str) -> float:
    """The -bm value of a map line (1 where it has none or it is not a number)."""
    m = re.search(r"(?:^|\s)-bm\s+([-+]?[\d.eE+-]+)", rest)
    try:
        return float(m.group(1)) if m else 1.0
    except ValueError:
        return 1.0


def _library_names(text: str, folder: Path) -> list[str]:
    """The MTL file names of the ``mtllib`` lines (a line's whole rest where that names a
    file, else its words, each a file)."""
    names: list[str] = []
    for m in re.finditer(r"^\s*mtllib\s+(.+?)\s*$", text, re.MULTILINE):
        whole = m.group(1)
        names.extend([whole] if named_file(folder, whole)[1] is None else whole.split())
    return list(dict.fromkeys(names))


#: A face index 0 on an ``f`` line (OBJ counts vertices from 1; 0 names none).
_ZERO_INDEX = re.compile(rb"(?m)^[ \t]*f[ \t][^\n]*?(?<=[ \t])[+-]?0+(?=[/ \t\r\n]|$)")


def check_obj_indices(path: Path) -> None:
    """Refuse (SceneFileError naming the line) an OBJ whose faces use the vertex index 0:
    OBJ indices start at 1 (negative ones count back from the last vertex), so a 0 is an
    error in the file, not a degenerate face."""
    try:
        data = path.read_bytes()
    except OSError:
        return  # trimesh's reading says what is wrong
    m = _ZERO_INDEX.search(data)
    if m is not None:
        line = data.count(b"\n", 0, m.start()) + 1
        raise SceneFileError(
            f"{path}: line {line}: face index 0; OBJ vertex indices start at 1 (or are negative, "
            f"counted back from the last vertex)"
        )


def read_obj(path: str | os.PathLike, tm_loaded=None) -> tuple[Object, ...]:
    """The objects of an OBJ file at `path`: one per ``usemtl`` group with its MTL material
    (`phong_from_mtl`), or one object (two-sided, the default material) for a file without
    materials. `tm_loaded`: trimesh's reading of it, if already loaded. A missing MTL or
    texture file is a warning (the object keeps its colour)."""
    path = Path(path)
    text = path.read_text(encoding="utf-8", errors="replace")
    if tm_loaded is None:
        from .files import load_trimesh

        tm_loaded = load_trimesh(path)
    normals = re.search(r"^\s*vn\s", text, re.MULTILINE) is not None
    library: dict[str, dict] = {}
    for name in _library_names(text, path.parent):
        file, reason = named_file(path.parent, name)
        if reason is None:
            unused: list[str] = []
            for material, spec in parse_mtl(file).items():
                library.setdefault(material, spec)
                unused += spec.get("unused", [])
            if unused:
                warn(
                    f"{path}: material library {name!r} holds {', '.join(dict.fromkeys(unused))}, "
                    f"which glphong does not use; drawn without them"
                )
        else:
            warn(
                f"{path}: material library {name!r} {REASONS[reason]}; not read, its materials "
                f"draw in their default colour"
            )
    order = {
        name: i
        for i, name in enumerate(
            dict.fromkeys(
                m.group(1).strip() for m in re.finditer(r"^\s*usemtl\s+(.+?)\s*$", text, re.MULTILINE)
            )
        )
    }
    textures: dict[tuple[str, bool], Texture | None] = {}
    warned: set = set()

    def material_for(name: str, geometry) -> Material:
        mat = getattr(getattr(geometry, "visual", None), "material", None)
        spec = library.get(getattr(mat, "name", None) or "")
        if spec is None:
            return material_from_trimesh(geometry) if mat is not None else MESH_FILE_MATERIAL
        maps: dict[str, Texture | None] = {}
        for which in (*MAP_KEYS, "normal_map"):
            if which in spec:
                name, clamp = spec[which]
                key = (f"{spec['folder']}/{name}", clamp)
                if key not in textures:
                    textures[key] = _texture(path, spec["folder"], name, clamp)
                maps[which] = textures[key]
        material = phong_from_mtl(
            spec.get("Ka"),
            spec.get("Kd"),
            spec.get("Ks"),
            spec.get("Ns"),
            illum=spec.get("illum"),
            texture=maps.get("map_Kd"),
            ke=spec.get("Ke"),
            emissive_texture=maps.get("map_Ke"),
            d=spec.get("d"),
            tr=spec.get("Tr"),
            normal_texture=maps.get("normal_map"),
            normal_scale=spec.get("normal_scale", 1.0),
            specular_texture=maps.get("map_Ks"),
            shininess_texture=maps.get("map_Ns"),
        )
        warn_maps_without_uv(path, material, geometry, warned)
        return material

    def mesh_for(name: str, geometry):
        return mesh_from_trimesh(geometry, normals=normals)

    objects = from_trimesh_scene(tm_loaded, material_for, mesh_for)

    def rank(obj: Object) -> int:
        mat = getattr(getattr(_geometry(tm_loaded, obj), "visual", None), "material", None)
        return order.get(getattr(mat, "name", None) or "", len(order))

    return tuple(sorted(objects, key=rank))


def _geometry(tm_loaded, obj: Object):
    graph = getattr(tm_loaded, "graph", None)
    if graph is None or obj.name is None:
        return tm_loaded
    return tm_loaded.geometry.get(graph[obj.name][1])


def _texture(obj_path: Path, folder: Path, name: str, clamp: bool) -> Texture | None:
    """The texture map `name` (relative to the MTL's `folder`), or None with a warning."""
    from PIL import Image

    file, reason = named_file(folder, name)
    if reason is not None:
        warn(f"{obj_path}: texture {name!r} {REASONS[reason]}; not read, the object draws in its colour")
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # the size is checked
            with Image.open(file) as image:
                return texture_from_image(image, "clamp" if clamp else "repeat")
    except (OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError) as exc:
        detail = str(exc).removeprefix("texture: ") if isinstance(exc, InvalidValueError) else str(exc)
        warn(f"{obj_path}: texture {name!r} cannot be read ({detail}); the object draws in its colour")
        return None
