"""Export a tweaked scene: ``scene.toml`` (the format `glphong.scenefile` reads), the mesh as
``mesh.ply`` beside it, and the edited GLSL in ``shaders/``. A scene of several objects (or one
placed by a transform, or textured) is written as ``[[objects]]``: each object's mesh as an OBJ
in ``meshes/`` (vertices, normals, uv where it is textured, vertex colours; a mesh several
objects share is written once), its transform, its material as edited, and its texture, emissive
texture and normal map as PNGs in ``textures/`` (each image once however many materials use it).

The custom uniforms' values are written into the exported shaders as initialisers
(``uniform float u_warp = 0.3;``), and scene.toml names the shading mode (a mode made on the
page too), so ``glphong render scene.toml --shaders shaders`` draws the picture the page showed.
"""

from __future__ import annotations

import io
import math
import re
import zipfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import GlphongError
from ..output_files import staged_folder
from ..scene import DirectionalLight, Material, Mesh, Scene, SpotLight, Texture


def _toml_string(text: str) -> str:
    """`text` as a TOML basic string: quote, backslash and control characters escaped, every
    other character written as itself (the file is UTF-8). JSON's escapes are not TOML's: JSON
    writes a character outside the Basic Multilingual Plane as a surrogate pair (``\\ud83d\\ude00``),
    which TOML rejects. A lone surrogate (a name decoded with errors escaped) has no UTF-8
    form and becomes U+FFFD."""
    out = ['"']
    for ch in text:
        code = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif code < 0x20 or code == 0x7F:
            out.append(_TOML_ESCAPES.get(ch, f"\\u{code:04X}"))
        elif 0xD800 <= code <= 0xDFFF:
            out.append("\ufffd")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


_TOML_ESCAPES = {"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}

#: The material's images, each written as a PNG and named by the scene file key of its name.
MAP_KEYS = ("texture", "emissive_texture", "normal_texture", "specular_texture", "shininess_texture")


def one_mesh(scene: Scene) -> bool:
    """Whether `scene` is written as one mesh with a [material] (else as [[objects]]): one
    object, untransformed and untextured."""
    if len(scene.objects) != 1:
        return False
    obj = scene.objects[0]
    plain = all(getattr(obj.material, k) is None for k in MAP_KEYS) and obj.casts_shadow
    return plain and np.array_equal(np.asarray(obj.transform), np.eye(4))


def scene_toml(
    scene: Scene, shading: str, mesh_name: str = "mesh.ply", shader_folder: str = "shaders"
) -> str:
    """The TOML text of `scene` for `glphong.load_scene`: a one-mesh scene (`one_mesh`) with its
    mesh at `mesh_name` beside it, any other as [[objects]] naming the files of `object_files`."""
    cam = scene.camera
    lines = [
        "# A glphong scene exported by `glphong tweak`.",
        f"# Render it with its edited shaders:  glphong render scene.toml --shaders {shader_folder}"
        " -o out.png",
    ]
    single = one_mesh(scene)
    if single:
        lines.append(f"mesh = {_toml_string(mesh_name)}")
    lines.append(f"shading = {_toml_string(shading)}")
    lines += [
        f"size = [{cam.width}, {cam.height}]",
        f"ambient = {_array(scene.ambient)}",
        f"background = {_array(scene.background)}",
    ]
    if not scene.lights:  # no [[lights]] at all would mean the default rig
        lines.append("lights = []")
    lines += [
        "",
        "[camera]",
        f"eye = {_array(cam.eye)}",
        f"target = {_array(cam.target)}",
        f"up = {_array(cam.up)}",
    ]
    if cam.orthographic:
        lines += ['projection = "orthographic"', f"height = {_number(cam.height_world)}"]
    elif cam.fov_x is None:
        lines.append(f"fov = {_number(cam.fov_y)}")
    else:  # a pinhole with its own horizontal view: focal 1 and the sensor that gives both angles
        lines += [
            "focal = 1.0",
            f"sensor_width = {_number(2 * math.tan(math.radians(cam.fov_x) / 2))}",
            f"sensor_height = {_number(2 * math.tan(math.radians(cam.fov_y) / 2))}",
        ]
    for name in ("near", "far"):
        if getattr(cam, name) is not None:
            lines.append(f"{name} = {_number(getattr(cam, name))}")
    if single:
        lines += ["", "[material]"] + _material_lines(scene.objects[0].material, None)
    else:
        meshes, textures = _file_names(scene)
        for obj in scene.objects:
            lines += ["", "[[objects]]"]
            if obj.name is not None:
                lines.append(f"name = {_toml_string(obj.name)}")
            lines.append(f"mesh = {_toml_string(meshes[id(obj.mesh)][0])}")
            if not np.array_equal(np.asarray(obj.transform), np.eye(4)):
                rows = ", ".join(_array(row) for row in np.asarray(obj.transform))
                lines.append(f"transform = [{rows}]")
            if not obj.casts_shadow:
                lines.append("casts_shadow = false")
            lines += ["[objects.material]"] + _material_lines(obj.material, textures)
    for light in scene.lights:
        lines += ["", "[[lights]]"] + _light_lines(light)
    return "\n".join(lines) + "\n"


def _material_lines(mat: Material, textures: dict | None) -> list:
    """The keys of a [material] table, naming the PNG of each of its maps (`MAP_KEYS`) that
    `textures` ({id(texture): (path, texture)} of `_file_names`) holds."""
    lines = [f"{k} = {_number(getattr(mat, k))}" for k in ("ka", "kd", "ks", "shininess")]
    lines += [f"color = {_array(mat.color)}", f"two_sided = {'true' if mat.two_sided else 'false'}"]
    paths = {i: path for i, (path, _) in (textures or {}).items()}
    maps = {k: getattr(mat, k) for k in MAP_KEYS if id(getattr(mat, k)) in paths}
    wrap = _one_wrap(maps)
    for key, tex in maps.items():
        lines.append(f"{key} = {_toml_string(paths[id(tex)])}")
    if maps:  # a scene file's wrap, mipmaps and uv keys apply to every map of the table
        lines.append(f"wrap = {_toml_string(wrap)}")
        mipmaps, matrix = _one_sampling(maps)
        if not mipmaps:
            lines.append("mipmaps = false")
        if matrix is not None:
            lines.append(f"uv_transform = [{', '.join(_array(row) for row in matrix)}]")
    if "normal_texture" in maps:
        lines.append(f"normal_scale = {_number(mat.normal_scale)}")
    if mat.emits or "emissive_texture" in maps:  # a map without emissive would read back as 1
        lines.append(f"emissive = {_array(mat.emissive)}")
    if mat.alpha_mode != "opaque" or mat.opacity != 1:
        lines += [
            f"opacity = {_number(mat.opacity)}",
            f"alpha_mode = {_toml_string(mat.alpha_mode)}",
            f"alpha_cutoff = {_number(mat.alpha_cutoff)}",
        ]
    return lines


def _one_sampling(maps: dict) -> tuple[bool, np.ndarray | None]:
    """The one `mipmaps` and uv transform (None: the identity) of a material's maps, which a
    scene file's keys give all of them; `GlphongError` where they differ."""
    kinds = {(tex.mipmaps, tex.uv_transform.tobytes() if tex.transformed else None) for tex in maps.values()}
    if len(kinds) > 1:
        raise GlphongError(
            f"cannot export a material whose maps ({', '.join(maps)}) differ in mipmaps or uv "
            f"transform: a scene file gives all of a material's maps the same ones"
        )
    tex = next(iter(maps.values()))
    return tex.mipmaps, (tex.uv_transform if tex.transformed else None)


def _one_wrap(maps: dict) -> str:
    """The one wrap of a material's maps, which a scene file's `wrap` gives all of them
    ("repeat" for none); `GlphongError` otherwise."""
    wraps = {key: tex.wrap for key, tex in maps.items()}
    for key, (wrap_s, wrap_t) in wraps.items():
        if wrap_s != wrap_t:
            what = "a texture" if key == "texture" else f"a {key.replace('_', ' ')}"
            raise GlphongError(
                f"cannot export {what} whose wrap differs between u and v ({wrap_s!r}, "
                f"{wrap_t!r}): a scene file's wrap applies to both"
            )
    if len({wrap_s for wrap_s, _ in wraps.values()}) > 1:
        raise GlphongError(
            "cannot export a material whose maps wrap differently ("
            + ", ".join(f"{key.replace('_', ' ')} {wrap_s!r}" for key, (wrap_s, _) in wraps.items())
            + "): a scene file's wrap applies to all of its maps"
        )
    return next(iter(wraps.values()))[0] if wraps else "repeat"


def _file_names(scene: Scene) -> tuple[dict, dict]:
    """({id(mesh): (path, mesh, textured)}, {id(texture): (path, texture)}) of the files an
    [[objects]] export writes, each mesh and texture once however many objects use it. A mesh
    is written with its uv when a textured object uses it."""
    meshes: dict[int, tuple[str, Mesh, bool]] = {}
    textures: dict[int, tuple[str, Texture]] = {}
    for obj in scene.objects:
        maps = [getattr(obj.material, k) for k in MAP_KEYS if getattr(obj.material, k) is not None]
        textured = bool(maps) and obj.mesh.uv is not None
        if id(obj.mesh) not in meshes:
            meshes[id(obj.mesh)] = (f"meshes/mesh-{len(meshes) + 1}.obj", obj.mesh, textured)
        elif textured and not meshes[id(obj.mesh)][2]:
            meshes[id(obj.mesh)] = meshes[id(obj.mesh)][:2] + (True,)
        for tex in maps:
            if id(tex) not in textures:
                textures[id(tex)] = (f"textures/texture-{len(textures) + 1}.png", tex)
    return meshes, textures


def mesh_obj(mesh: Mesh, uv: bool = True) -> bytes:
    """`mesh` as Wavefront OBJ text without a material library: ``v`` lines (with the vertex
    colours after the position where it has them), ``vt`` lines (its uv, bottom-left origin as
    OBJ has it: CONVENTIONS 10) when `uv` and it has them, ``vn`` lines (its vertex normals, so
    it is read back unsmoothed), and the triangles as ``f v/vt/vn``."""
    buf = io.StringIO()
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    if mesh.colors is not None:
        np.savetxt(
            buf, np.hstack([vertices, np.asarray(mesh.colors, dtype=np.float64)]), fmt="v" + " %.17g" * 6
        )
    else:
        np.savetxt(buf, vertices, fmt="v %.17g %.17g %.17g")
    with_uv = uv and mesh.uv is not None
    if with_uv:
        np.savetxt(buf, np.asarray(mesh.uv, dtype=np.float64), fmt="vt %.17g %.17g")
    np.savetxt(buf, np.asarray(mesh.normals, dtype=np.float64), fmt="vn %.17g %.17g %.17g")
    corner = "%d/%d/%d" if with_uv else "%d//%d"
    faces = np.asarray(mesh.faces, dtype=np.int64) + 1
    np.savetxt(buf, np.repeat(faces, 3 if with_uv else 2, axis=1), fmt="f " + " ".join([corner] * 3))
    return buf.getvalue().encode("ascii")


def texture_png(texture: Texture) -> bytes:
    """The texels of `texture` as an 8-bit RGB PNG, RGBA where it has alpha (float texels
    rounded to 8 bits)."""
    from ..images import encode_png

    image = texture.image
    if image.dtype != np.uint8:
        image = np.rint(np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)
    if texture.has_alpha:
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(image), "RGBA").save(buf, format="PNG")
        return buf.getvalue()
    return encode_png(np.ascontiguousarray(image))


def _light_lines(light) -> list:
    """The keys of one [[lights]] table (a point, spot or directional light)."""
    if isinstance(light, DirectionalLight):
        lines = ['type = "directional"', f"direction = {_array(light.direction)}"]
    elif isinstance(light, SpotLight):
        lines = [
            'type = "spot"',
            f"position = {_array(light.position)}",
            f"direction = {_array(light.direction)}",
        ]
        lines += [f"inner_cone = {float(light.inner_cone)!r}", f"outer_cone = {float(light.outer_cone)!r}"]
        if not np.array_equal(light.attenuation, [1.0, 0.0, 0.0]):
            lines.append(f"attenuation = {_array(light.attenuation)}")
    else:
        lines = [f"position = {_array(light.position)}"]
        if not np.array_equal(light.attenuation, [1.0, 0.0, 0.0]):
            lines.append(f"attenuation = {_array(light.attenuation)}")
    lines.append(f"intensity = {_array(light.intensity)}")
    if getattr(light, "shadow", False):
        lines.append("shadow = true")
    if getattr(light, "range", None) is not None:
        lines.append(f"range = {float(light.range)!r}")
    if light.space != "world":
        lines.append(f"space = {_toml_string(light.space)}")
    return lines


def mesh_ply(scene: Scene) -> bytes:
    """The scene's mesh as binary PLY, with its vertex colours (as 8-bit) where it has them."""
    import trimesh
    from trimesh.exchange.ply import export_ply

    mesh = scene.objects[0].mesh
    colors = None
    if mesh.colors is not None:
        rgb = np.rint(np.asarray(mesh.colors) * 255).astype(np.uint8)
        colors = np.concatenate([rgb, np.full((len(rgb), 1), 255, np.uint8)], axis=1)
    tm = trimesh.Trimesh(
        np.asarray(mesh.vertices), np.asarray(mesh.faces), vertex_colors=colors, process=False
    )
    return export_ply(tm, encoding="binary")  # Trimesh.export's type also allows str and dict


def with_uniform_values(text: str, values: dict[str, object]) -> str:
    """`text` with the declarations of the uniforms in `values` given those values as
    initialisers (float, int, bool, vec3 only)."""
    for name, value in values.items():
        pattern = re.compile(
            r"(\buniform\s+(?:(?:lowp|mediump|highp)\s+)?(float|int|bool|vec3)\s+"
            + re.escape(name)
            + r")\s*(?:=\s*[^;]*)?;"
        )

        def initialise(m, value=value):
            literal = _glsl_literal(m.group(2), value)
            return m.group(0) if literal is None else f"{m.group(1)} = {literal};"

        text = pattern.sub(initialise, text)
    return text


def _glsl_literal(gtype: str, value):
    vector = isinstance(value, (tuple, list))
    if gtype == "vec3" and vector:
        return "vec3(" + ", ".join(_glsl_float(v) for v in value) + ")"
    if vector:
        return None
    if gtype == "bool":
        return "true" if value else "false"
    if gtype == "int":
        return str(int(round(float(value))))
    return _glsl_float(value)


def _glsl_float(v) -> str:
    text = repr(float(v))
    return text if ("." in text or "e" in text) else text + ".0"


def export_files(
    scene: Scene, shading: str, sources: dict[str, str], uniforms: dict[str, object]
) -> dict[str, bytes]:
    """{relative path: contents} of the export: scene.toml, shaders/NAME, and mesh.ply (one
    mesh) or meshes/mesh-N.obj and textures/texture-N.png (objects)."""
    files = {"scene.toml": scene_toml(scene, shading).encode("utf-8")}
    if one_mesh(scene):
        files["mesh.ply"] = mesh_ply(scene)
    else:
        meshes, textures = _file_names(scene)
        for path, mesh, textured in meshes.values():
            files[path] = mesh_obj(mesh, uv=textured)
        for path, texture in textures.values():
            files[path] = texture_png(texture)
    for name, text in sorted(sources.items()):
        files[f"shaders/{name}"] = with_uniform_values(text, uniforms).encode("utf-8")
    return files


def export_zip(scene: Scene, shading: str, sources: dict[str, str], uniforms: dict[str, object]) -> bytes:
    """`export_files` as a zip archive (what the page's "Export scene" downloads)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for path, data in export_files(scene, shading, sources, uniforms).items():
            zf.writestr(path, data)
    return buf.getvalue()


def export_folder(
    folder: str | Path, scene: Scene, shading: str, sources: dict[str, str], uniforms: dict[str, object]
) -> Path:
    """Write `export_files` into `folder` (created if needed), all or nothing (`staged_folder`);
    returns the scene.toml path."""
    folder = Path(folder)
    files = export_files(scene, shading, sources, uniforms)
    try:
        with staged_folder(folder) as stage:
            for path, data in files.items():
                target = stage / path
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
    except OSError as exc:
        raise GlphongError(f"{folder}: cannot export the scene: {exc.strerror or exc}") from None
    return folder / "scene.toml"


def _number(v) -> str:
    v = float(v)
    if not math.isfinite(v):
        raise GlphongError(f"cannot write {v} in a scene file")
    return repr(v)


def _array(values: Iterable[float]) -> str:
    return "[" + ", ".join(_number(v) for v in np.asarray(values, dtype=float).ravel()) + "]"
