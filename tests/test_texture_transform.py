"""Texture uv transforms (docs/conventions.md section 14): `uv_matrix` and glTF's
KHR_texture_transform by hand values, what a transform does to the picture on both renderers,
GPU against the oracle, and the glTF file's errors and warnings."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

import glphong
from glphong.cpu import render_cpu
from glphong.material import uv_matrix
from glphong.mesh_files import load_objects
from glphong.readers.gltf import gltf_uv_matrix

from support.agreement import SHADINGS, check_agreement
from support.meshfiles import write_gltf
from support.objects import grid_mesh

RED, BLUE = (255, 0, 0), (0, 0, 255)
EXT = "KHR_texture_transform"


def test_uv_matrix_is_translate_rotate_scale_in_glphong_uv():
    assert uv_matrix().tolist() == [[1, 0, 0], [0, 1, 0]]
    assert uv_matrix(offset=(0.5, -0.25)).tolist() == [[1, 0, 0.5], [0, 1, -0.25]]
    assert uv_matrix(scale=2).tolist() == [[2, 0, 0], [0, 2, 0]]
    assert uv_matrix(scale=(2, 3)).tolist() == [[2, 0, 0], [0, 3, 0]]
    # 90 degrees counter-clockwise, v up: (1, 0) -> (0, 1), (0, 1) -> (-1, 0)
    assert np.allclose(uv_matrix(rotation=90), [[0, -1, 0], [1, 0, 0]], atol=1e-15)
    # T @ R @ S: scaled first, then turned, then moved
    m = uv_matrix(offset=(1, 2), rotation=90, scale=(2, 3))
    assert np.allclose(m @ [1, 1, 1], [1 - 3, 2 + 2])
    with pytest.raises(glphong.GlphongError, match=r"uv scale: expected .*shape \(2,\)"):
        uv_matrix(scale=(1, 2, 3))


def test_gltf_transform_in_glphong_uv_by_hand():
    # glTF's uv is glphong's with v flipped (v_gltf = 1 - v): an offset down the image is
    # one to lower v here, a scale is about the image's top-left corner, the rotation's
    # sense is the same on the picture.
    assert gltf_uv_matrix(offset=(0.5, 0)).tolist() == [[1, 0, 0.5], [0, 1, 0]]
    assert gltf_uv_matrix(offset=(0, 0.25)).tolist() == [[1, 0, 0], [0, 1, -0.25]]
    assert gltf_uv_matrix(scale=(2, 3)).tolist() == [[2, 0, 0], [0, 3, -2]]
    # glTF [[c, s], [-s, c]] at pi/2: (u, v_g) -> (v_g, -u); here (u, v) -> (1 - v, 1 + u)
    assert np.allclose(gltf_uv_matrix(rotation=math.pi / 2), [[0, -1, 1], [1, 0, 1]], atol=1e-15)
    # Every combination: the flip of the extension's own matrix, point by point.
    offset, rotation, scale = (0.1, 0.3), 0.5, (2.0, 1.5)
    c, s = math.cos(rotation), math.sin(rotation)
    m = gltf_uv_matrix(offset, rotation, scale)
    for u, v in [(0, 0), (1, 0), (0.25, 0.75), (-2, 3)]:
        ug, vg = u, 1 - v
        su, sv = scale[0] * ug, scale[1] * vg
        ug2, vg2 = c * su + s * sv + offset[0], -s * su + c * sv + offset[1]
        assert np.allclose(m @ [u, v, 1], [ug2, 1 - vg2])


def test_texture_checks_its_uv_transform():
    image = np.zeros((2, 2, 3), np.uint8)
    assert glphong.Texture(image).uv_transform.tolist() == [[1, 0, 0], [0, 1, 0]]
    assert not glphong.Texture(image).transformed
    tex = glphong.Texture(image, uv_transform=uv_matrix(offset=(0.5, 0)))
    assert tex.transformed and not tex.uv_transform.flags.writeable
    assert tex.transform_uv(np.array([[0.25, 0.5]])).tolist() == [[0.75, 0.5]]
    with pytest.raises(glphong.GlphongError, match=r"texture uv_transform: expected shape \(2, 3\)"):
        glphong.Texture(image, uv_transform=np.eye(3))
    with pytest.raises(glphong.GlphongError, match="texture uv_transform: expected finite numbers"):
        glphong.Texture(image, uv_transform=[[1, 0, np.nan], [0, 1, 0]])


# -- the picture ----------------------------------------------------------------------------------


def _halves(top_bottom: bool = False, size: int = 16) -> np.ndarray:
    """A size x size image, red on the left and blue on the right (or red on top)."""
    texels = np.zeros((size, size, 3), np.uint8)
    if top_bottom:
        texels[: size // 2], texels[size // 2 :] = RED, BLUE
    else:
        texels[:, : size // 2], texels[:, size // 2 :] = RED, BLUE
    return texels


def _gltf(tmp_path, texels, transform=None, name="made.gltf", **info):
    texture_info = {"index": 0, **info}
    if transform is not None:
        texture_info["extensions"] = {EXT: transform}
    return write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        material={"pbrMetallicRoughness": {"baseColorTexture": texture_info}},
        texels=texels,
        name=name,
        extra={"extensionsUsed": [EXT]},
    )


def _unlit_front(objects, size: int = 64, lights=(), **material) -> glphong.Scene:
    """The file's quad seen head-on, filling most of the picture: its material unlit (the
    texel as it is) unless `lights` are given."""
    if not lights:
        material = {"ka": 1.0, "kd": 0.0, "ks": 0.0, "color": (1.0, 1.0, 1.0), **material}
    objects = [dataclasses.replace(o, material=dataclasses.replace(o.material, **material)) for o in objects]
    cam = glphong.Camera((0, 0, 2.6), (0, 0, 0), (0, 1, 0), fov_y=45, width=size, height=size)
    return glphong.Scene(objects, cam, list(lights), ambient=(1.0, 1.0, 1.0) if not lights else (0.1,) * 3)


def _colours(frame: np.ndarray) -> dict:
    """The colour at the quad's left, right, top and bottom (a quarter in from its edges)."""
    h, w = frame.shape[:2]
    return {
        "left": frame[h // 2, w // 4],
        "right": frame[h // 2, 3 * w // 4],
        "top": frame[h // 4, w // 2],
        "bottom": frame[3 * h // 4, w // 2],
    }


def _load_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # KHR_texture_transform is read: no warning about it
        objects, _ = load_objects(path)
    return objects


@pytest.mark.parametrize("renderer", ["gpu", "cpu"])
def test_a_gltf_offset_moves_the_texture(gpu_renderer, tmp_path, renderer):
    plain = _unlit_front(_load_quietly(_gltf(tmp_path, _halves())))
    moved = _unlit_front(_load_quietly(_gltf(tmp_path, _halves(), {"offset": [0.5, 0]}, name="moved.gltf")))
    draw = gpu_renderer.render if renderer == "gpu" else render_cpu
    before, after = _colours(draw(plain, "phong")), _colours(draw(moved, "phong"))
    assert np.allclose(before["left"], (1, 0, 0)) and np.allclose(before["right"], (0, 0, 1))
    # uv + 0.5 reads the right half on the left (repeat wraps the rest round)
    assert np.allclose(after["left"], (0, 0, 1)) and np.allclose(after["right"], (1, 0, 0))


@pytest.mark.parametrize("renderer", ["gpu", "cpu"])
def test_a_gltf_rotation_of_90_degrees_turns_the_texture(gpu_renderer, tmp_path, renderer):
    path = _gltf(tmp_path, _halves(top_bottom=True), {"rotation": math.pi / 2})
    draw = gpu_renderer.render if renderer == "gpu" else render_cpu
    plain_path = _gltf(tmp_path, _halves(top_bottom=True), name="plain.gltf")
    plain = _colours(draw(_unlit_front(_load_quietly(plain_path)), "phong"))
    assert np.allclose(plain["top"], (1, 0, 0)) and np.allclose(plain["bottom"], (0, 0, 1))
    turned = _colours(draw(_unlit_front(_load_quietly(path)), "phong"))
    # By the extension's matrix (glTF uv, v down): (u, v) -> (v, -u), so v' = 1 - u after the
    # repeat: the quad's left reads the image's bottom (blue), its right the top (red). The
    # picture turns a quarter clockwise, as glTF viewers show it.
    assert np.allclose(turned["left"], (0, 0, 1)) and np.allclose(turned["right"], (1, 0, 0))


def _checker(n: int = 8, cell: int = 2) -> np.ndarray:
    ij = np.indices((n * cell, n * cell)) // cell
    texels = np.where(((ij[0] + ij[1]) % 2 == 0)[:, :, None], (230, 40, 20), (20, 60, 220))
    texels[: cell * 2, : cell * 2] = (250, 250, 40)  # one corner marks the orientation
    return texels.astype(np.uint8)


@pytest.mark.parametrize("shading", SHADINGS)
def test_a_gltf_transform_gpu_matches_cpu(gpu_renderer, artifacts, tmp_path, shading):
    transform = {"offset": [0.1, 0.3], "rotation": 0.5, "scale": [2.0, 1.5]}
    path = _gltf(tmp_path, _checker(), transform, sampler=None)
    objects = _load_quietly(path)
    tex = objects[0].material.texture
    assert tex is not None and np.allclose(tex.uv_transform, gltf_uv_matrix((0.1, 0.3), 0.5, (2.0, 1.5)))
    light = glphong.PointLight((0.5, 0.8, 3.0), (0.9, 0.9, 0.9))
    scene = _unlit_front(objects, size=96, lights=[light], kd=0.9, ka=0.2, ks=0.3)
    check_agreement(gpu_renderer, scene, shading, artifacts, "gltf-texture-transform")
    # The transform shows: without it the picture differs.
    plain = dataclasses.replace(
        scene,
        objects=[
            dataclasses.replace(
                o, material=dataclasses.replace(o.material, texture=glphong.Texture(tex.image, tex.wrap))
            )
            for o in scene.objects
        ],
    )
    assert np.abs(gpu_renderer.render(plain, shading) - gpu_renderer.render(scene, shading)).mean() > 0.05


def _maps_scene(offset: bool) -> glphong.Scene:
    """A lit quad whose colour, emissive and normal textures are each moved by half their
    width (`offset`), or the same textures rolled by half their width."""
    rng = np.random.default_rng(5)
    colour = rng.integers(0, 256, (8, 16, 3), dtype=np.uint8)
    glow = rng.integers(0, 120, (8, 16, 3), dtype=np.uint8)
    xy = rng.uniform(-0.5, 0.5, (8, 16, 2))
    bumps = np.concatenate([xy, np.sqrt(1 - (xy**2).sum(axis=2, keepdims=True))], axis=2)
    bumps = np.rint((bumps + 1) / 2 * 255).astype(np.uint8)
    half = uv_matrix(offset=(0.5, 0.0))

    def texture(image):
        if offset:
            return glphong.Texture(image, mipmaps=False, uv_transform=half)
        return glphong.Texture(np.roll(image, -8, axis=1), mipmaps=False)

    material = glphong.Material(
        ka=0.2,
        kd=0.8,
        ks=0.4,
        texture=texture(colour),
        emissive=(0.6, 0.6, 0.6),
        emissive_texture=texture(glow),
        normal_texture=texture(bumps),
    )
    cam = glphong.Camera((0, 0, 2.4), (0, 0, 0), (0, 1, 0), fov_y=45, width=64, height=64)
    light = glphong.PointLight((0.5, 0.8, 2.0), (0.8, 0.8, 0.8))
    return glphong.Scene([glphong.Object(grid_mesh(6, 2.0), material)], cam, [light], ambient=(0.2, 0.2, 0.2))


@pytest.mark.parametrize("shading", SHADINGS)
def test_every_map_is_sampled_through_its_transform(gpu_renderer, shading):
    # An offset of half the width reads what the texture rolled by half its width holds at
    # the same uv: colour, emission and normal map alike, on both renderers.
    moved, rolled = _maps_scene(offset=True), _maps_scene(offset=False)
    for draw in (gpu_renderer.render, render_cpu):
        a, b = draw(moved, shading), draw(rolled, shading)
        assert np.abs(a - b).max() < 3 / 255, (draw, np.abs(a - b).max())
    untransformed = dataclasses.replace(
        moved,
        objects=[
            dataclasses.replace(
                o,
                material=dataclasses.replace(
                    o.material, normal_texture=glphong.Texture(o.material.normal_texture.image)
                ),
            )
            for o in moved.objects
        ],
    )
    # The normal map's transform matters on its own (the test would pass if it were ignored
    # and the picture did not depend on it).
    change = gpu_renderer.render(untransformed, shading) - gpu_renderer.render(moved, shading)
    assert np.abs(change).max() > 0.05


# -- the file -------------------------------------------------------------------------------------


def test_a_texcoord_override_other_than_0_drops_the_map_with_a_warning(tmp_path):
    path = _gltf(tmp_path, _halves(), {"offset": [0.5, 0], "texCoord": 1})
    with pytest.warns(
        RuntimeWarning,
        match=r"made\.gltf: material 0: its baseColorTexture uses TEXCOORD_1 "
        r"\(KHR_texture_transform's texCoord\); only TEXCOORD_0 is read",
    ):
        (obj,), _ = load_objects(path)
    assert obj.material.texture is None
    # An override of 0 on a texture info of TEXCOORD_1 reads TEXCOORD_0, transformed.
    path = _gltf(tmp_path, _halves(), {"offset": [0.5, 0], "texCoord": 0}, name="zero.gltf", texCoord=1)
    tex = _load_quietly(path)[0].material.texture
    assert tex is not None and tex.uv_transform.tolist() == [[1, 0, 0.5], [0, 1, 0]]


@pytest.mark.parametrize(
    "transform, message",
    [
        ({"offset": [0.5]}, r"offset: expected 2 numbers, got list \[0\.5\]"),
        ({"offset": "up"}, r"offset: expected 2 numbers, got str 'up'"),
        ({"rotation": [1]}, r"rotation: expected a number \(radians\), got list \[1\]"),
        ({"scale": [1, True]}, r"scale: expected 2 numbers, got list \[1, True\]"),
        ({"offset": list(range(100))}, r"offset: expected 2 numbers, got list \[0, 1, 2, .*\.\.\.$"),
        ([0.5, 0], r"expected an object, got list \[0\.5, 0\]"),
    ],
)
def test_a_broken_transform_is_a_one_line_error(tmp_path, transform, message):
    path = _gltf(tmp_path, _halves(), transform)
    with pytest.raises(glphong.GlphongError, match=rf"baseColorTexture's {EXT}.*{message}") as err:
        load_objects(path)
    assert "\n" not in str(err.value)


def test_the_same_image_with_two_transforms_is_two_textures_and_one_without_is_shared(tmp_path):
    transform = {EXT: {"offset": [0.5, 0]}}
    material = {
        "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}},
        "emissiveTexture": {"index": 0, "extensions": transform},
        "emissiveFactor": [1, 1, 1],
        "normalTexture": {"index": 0, "extensions": {EXT: {"offset": [0, 0]}}},
    }
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        material=material,
        extra={"extensionsUsed": [EXT]},
    )
    mat = _load_quietly(path)[0].material
    assert mat.emissive_texture is not mat.texture and mat.emissive_texture.transformed
    assert mat.normal_texture is mat.texture and not mat.texture.transformed  # the identity is none


@pytest.mark.parametrize("shading", SHADINGS)
def test_a_scaled_uv_picks_the_mip_level_of_the_scaled_uv(gpu_renderer, shading):
    # Scaling the uv by 4 in the texture is scaling the mesh's uv by 4: the same texels, the
    # same (minified) mip levels, on both renderers.
    texels = _checker(n=16, cell=2)  # 32 x 32 texels, 4 x 4 of them per pixel below

    def scene(uv_range, transform):
        mesh = grid_mesh(4, 2.0, uv_range=uv_range)
        texture = glphong.Texture(texels, uv_transform=transform)
        material = glphong.Material(ka=1.0, kd=0.0, ks=0.0, texture=texture)
        cam = glphong.Camera((0, 0, 2.6), (0, 0, 0), (0, 1, 0), fov_y=45, width=32, height=32)
        return glphong.Scene([glphong.Object(mesh, material)], cam, [], ambient=(1.0, 1.0, 1.0))

    scaled, wide = scene((0.0, 1.0), uv_matrix(scale=4)), scene((0.0, 4.0), None)
    for draw in (gpu_renderer.render, render_cpu):
        a, b = draw(scaled, shading), draw(wide, shading)
        assert np.abs(a - b).max() < 2 / 255
    # minified: the checker averages towards its mean colour rather than showing its cells
    cpu = render_cpu(scaled, shading)[8:24, 8:24]
    assert cpu.std(axis=(0, 1)).max() < 0.2


# -- scene files ----------------------------------------------------------------------------------


def _toml_quad(tmp_path, material: str, name: str = "a.toml"):
    from PIL import Image

    from glphong.scenefile import load_toml_scene

    Image.fromarray(_halves()).save(tmp_path / "halves.png")
    if not (tmp_path / "quad.obj").exists():
        (tmp_path / "quad.obj").write_text(
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nf 1/1 2/2 3/3\n"
        )
    (tmp_path / name).write_text(f'mesh = "quad.obj"\n[material]\n{material}\n')
    return load_toml_scene(tmp_path / name).objects[0].material


def test_toml_mipmaps_and_uv_keys(tmp_path):
    mat = _toml_quad(tmp_path, 'texture = "halves.png"')
    assert mat.texture.mipmaps and not mat.texture.transformed
    mat = _toml_quad(tmp_path, 'texture = "halves.png"\nmipmaps = false\nuv_offset = [0.5, 0]')
    assert not mat.texture.mipmaps and mat.texture.uv_transform.tolist() == [[1, 0, 0.5], [0, 1, 0]]
    mat = _toml_quad(
        tmp_path, 'texture = "halves.png"\nuv_rotate = 90\nuv_scale = [2, 3]\nuv_offset = [1, 2]'
    )
    assert np.allclose(mat.texture.uv_transform, uv_matrix((1, 2), 90, (2, 3)))
    mat = _toml_quad(
        tmp_path,
        'texture = "halves.png"\nemissive_texture = "halves.png"\nnormal_texture = "halves.png"\n'
        "uv_transform = [[2, 0, 0.25], [0, 1, 0.5]]\nmipmaps = false",
    )
    for tex in (mat.texture, mat.emissive_texture, mat.normal_texture):  # every texture of the table
        assert tex.uv_transform.tolist() == [[2, 0, 0.25], [0, 1, 0.5]] and not tex.mipmaps


@pytest.mark.parametrize(
    "material, message",
    [
        ("mipmaps = 0", r"material\.mipmaps: expected true or false, got integer 0"),
        ("uv_offset = 0.5", r"material\.uv_offset: expected \[du, dv\] such as \[0\.5, 0\], got number 0\.5"),
        ("uv_scale = [1, 2, 3]", r"material\.uv_scale: expected s or \[su, sv\]"),
        ('uv_rotate = "90"', r"material\.uv_rotate: expected a number, got string '90'"),
        ("uv_offset = [inf, 0]", r"material\.uv_offset: expected finite numbers"),
        ("uv_transform = [[1, 0], [0, 1]]", r"material\.uv_transform: expected 2 rows of 3 numbers"),
        ("uv_transform = [[1, 0, nan], [0, 1, 0]]", r"material\.uv_transform: expected finite numbers"),
        (
            "uv_transform = [[1, 0, 0], [0, 1, 0]]\nuv_scale = 2",
            r"material\.uv_transform, material\.uv_scale: expected either a uv_transform matrix or",
        ),
        ("uv_transfrom = [[1, 0, 0], [0, 1, 0]]", r"material\.uv_transfrom: unknown key"),
    ],
)
def test_toml_uv_keys_are_checked(tmp_path, material, message):
    with pytest.raises(glphong.GlphongError, match=r"a\.toml: " + message) as err:
        _toml_quad(tmp_path, 'texture = "halves.png"\n' + material)
    assert "\n" not in str(err.value)


def test_toml_settings_apply_to_a_mesh_files_textures_and_need_one(tmp_path):
    from glphong.scenefile import load_toml_scene

    path = _gltf(tmp_path, _halves(), {"offset": [0.5, 0]})
    (tmp_path / "a.toml").write_text(f'mesh = "{path.name}"\n[material]\nmipmaps = false\n')
    tex = load_toml_scene(tmp_path / "a.toml").objects[0].material.texture
    assert not tex.mipmaps and tex.uv_transform.tolist() == [[1, 0, 0.5], [0, 1, 0]]  # the file's kept
    (tmp_path / "b.toml").write_text(f'mesh = "{path.name}"\n[material]\nuv_scale = 2\nwrap = "clamp"\n')
    tex = load_toml_scene(tmp_path / "b.toml").objects[0].material.texture
    assert (
        tex.wrap == ("clamp", "clamp") and tex.mipmaps and tex.uv_transform.tolist() == [[2, 0, 0], [0, 2, 0]]
    )
    (tmp_path / "plain.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    (tmp_path / "c.toml").write_text('mesh = "plain.obj"\n[material]\nuv_rotate = 30\n')
    with pytest.raises(
        glphong.GlphongError, match=r"material\.uv_rotate: applies to a texture, and this material has none"
    ):
        load_toml_scene(tmp_path / "c.toml")


def test_the_tweak_export_keeps_a_textures_transform_and_mipmaps(tmp_path):
    from glphong.tweak.export import export_files

    tex = glphong.Texture(_halves(), mipmaps=False, uv_transform=uv_matrix((0.5, 0.25), 30, (2, 1)))
    scene = glphong.Scene(
        [
            glphong.Object(grid_mesh(2, 1.0), glphong.Material(texture=tex)),
            glphong.Object(grid_mesh(2, 1.0), glphong.Material(texture=_halves())),
        ],
        glphong.Camera((0, 0, 3), (0, 0, 0)),
        [],
    )
    for path, data in export_files(scene, "phong", {}, {}).items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_bytes(data)
    a, b = (o.material.texture for o in glphong.load_scene(tmp_path / "scene.toml").objects)
    assert not a.mipmaps and np.allclose(a.uv_transform, tex.uv_transform, atol=1e-6)
    assert b.mipmaps and not b.transformed
