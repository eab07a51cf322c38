"""Material maps and transparency (docs/conventions.md section 14): emission, on both renderers,
by hand values and GPU against the oracle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import glphong
from glphong.cpu import render_cpu
from glphong.transforms import rotate, translate

from support.agreement import SHADINGS, check_agreement
from support.meshfiles import write_gltf, write_obj
from support.objects import grid_mesh, pattern_texture, with_materials


def _facing_quad(material: glphong.Material, width: int = 32, height: int = 32) -> glphong.Scene:
    """A quad filling the middle of the picture, facing the camera, lit head-on by one
    directional light of intensity 1 (N.L = 1 everywhere), no ambient light."""
    cam = glphong.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0), fov_y=40, width=width, height=height)
    light = glphong.DirectionalLight((0, 0, -1), (1.0, 1.0, 1.0))
    return glphong.Scene(
        [glphong.Object(grid_mesh(2, 1.0), material)], cam, [light], ambient=(0, 0, 0), background=(0, 0, 0)
    )


def _both(gpu_renderer, scene, shading):
    return gpu_renderer.render(scene, shading), render_cpu(scene, shading)


# -- emission ----------------------------------------------------------------------------------


@pytest.mark.parametrize("shading", SHADINGS)
def test_emission_adds_after_lighting(gpu_renderer, shading):
    """kd 0.5 of a 0.4 grey under a head-on light of 1 is 0.2; the emission (0.1, 0.3, 0.9)
    adds to it after lighting and the sum is clamped: (0.3, 0.5, 1.0)."""
    material = glphong.Material(ka=0.0, kd=0.5, ks=0.0, color=(0.4, 0.4, 0.4), emissive=(0.1, 0.3, 0.9))
    for image in _both(gpu_renderer, _facing_quad(material), shading):
        np.testing.assert_allclose(image[16, 16], (0.3, 0.5, 1.0), atol=1.5 / 255)
        np.testing.assert_allclose(image[1, 1], (0, 0, 0), atol=0)  # the background: no emission


@pytest.mark.parametrize("shading", SHADINGS)
def test_emissive_texture_multiplies_the_emission(gpu_renderer, shading):
    """A one-texel emissive texture (0.5, 1, 0.25) times emissive (0.4, 0.2, 0.8), on an unlit
    black surface: (0.2, 0.2, 0.2); the base texture does not tint it."""
    texel = np.array([[[128, 255, 64]]], np.uint8)
    material = glphong.Material(
        ka=0.0,
        kd=0.0,
        ks=0.0,
        color=(0, 0, 0),
        texture=np.array([[[0, 255, 0]]], np.uint8),
        emissive=(0.4, 0.2, 0.8),
        emissive_texture=texel,
    )
    for image in _both(gpu_renderer, _facing_quad(material), shading):
        np.testing.assert_allclose(image[16, 16], (0.4 * 128 / 255, 0.2, 0.8 * 64 / 255), atol=1.5 / 255)


def test_emission_is_a_material_value():
    a = glphong.Material(emissive=(0.1, 0.2, 0.3))
    assert a == glphong.Material(emissive=[0.1, 0.2, 0.3]) and a != glphong.Material()
    assert a.emits and not glphong.Material().emits
    assert isinstance(
        glphong.Material(emissive_texture=np.zeros((2, 2, 3))).emissive_texture, glphong.Texture
    )
    with pytest.raises(glphong.InvalidValueError, match=r"emissive: expected values in \[0, 1\]"):
        glphong.Material(emissive=(0, 2, 0))


def emissive_scene() -> glphong.Scene:
    """A textured floor whose emissive texture differs from its base texture, a glowing
    sphere without uv (its emissive texture unused) and a plain one."""
    from support.analytic import icosphere_mesh

    floor = glphong.Object(
        grid_mesh(12, 4.0, uv_range=(-0.5, 1.5)),
        glphong.Material(
            ka=0.2,
            kd=0.7,
            ks=0.3,
            texture=pattern_texture(),
            emissive=(0.5, 0.3, 0.2),
            emissive_texture=glphong.Texture(pattern_texture(9, 7, seed=5).image, wrap="mirror"),
        ),
        rotate(-70, (1, 0, 0)),
    )
    sphere = icosphere_mesh(3)
    glow = glphong.Object(
        sphere,
        glphong.Material(
            ks=0.6, color=(0.2, 0.3, 0.8), emissive=(0.3, 0.1, 0.0), emissive_texture=pattern_texture()
        ),
        translate(-0.6, 0.4, 0.5) @ np.diag([0.5, 0.5, 0.5, 1.0]),
    )
    plain = glphong.Object(
        sphere,
        glphong.Material(color=(0.8, 0.6, 0.2)),
        translate(0.7, 0.3, 0.4) @ np.diag([0.4, 0.4, 0.4, 1.0]),
    )
    cam = glphong.Camera((0.2, 1.2, 4.0), (0, 0, 0), (0, 1, 0), fov_y=45, width=200, height=150)
    lights = (glphong.PointLight((2, 3, 3), (0.8, 0.8, 0.8)),)
    return glphong.Scene(
        [floor, glow, plain], cam, lights, ambient=(0.2, 0.2, 0.2), background=(0.05, 0.05, 0.1)
    )


@pytest.mark.parametrize("shading", SHADINGS)
def test_emission_gpu_matches_cpu(gpu_renderer, artifacts, shading):
    scene = emissive_scene()
    check_agreement(gpu_renderer, scene, shading, artifacts, "emissive")
    # The emission shows: the same scene without it is darker.
    dark = with_materials(scene, emissive=(0, 0, 0))
    assert gpu_renderer.render(scene, shading).mean() > gpu_renderer.render(dark, shading).mean() + 0.05


# -- emission in files ---------------------------------------------------------------------------


def test_gltf_emissive_factor_and_texture_are_read(tmp_path):
    from glphong.mesh_files import load_objects

    material = {
        "name": "lamp",
        "emissiveFactor": [0.5, 0.25, 1.0],
        "emissiveTexture": {"index": 0},
        "pbrMetallicRoughness": {"metallicFactor": 0.0},
    }
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        material=material,
    )
    (obj,), _ = load_objects(path)
    mat = obj.material
    assert mat.emissive.tolist() == [0.5, 0.25, 1.0] and mat.texture is None
    assert mat.emissive_texture is not None and mat.emissive_texture.image[0, 0].tolist() == [255, 0, 0]
    (plain,), _ = load_objects(
        write_gltf(
            tmp_path,
            camera={"type": "perspective", "perspective": {"yfov": 0.5}},
            camera_nodes=[{"translation": [0, 0, 5]}],
            material={"pbrMetallicRoughness": {}},
            name="plain.gltf",
        )
    )
    assert not plain.material.emits and plain.material.emissive_texture is None


def test_mtl_ke_and_map_ke_are_the_emission(tmp_path):
    from glphong.mesh_files import load_objects

    mtl = """\
        newmtl wood
        Kd 1 1 1
        Ke 0.2 0.4 0.6
        map_Ke wood.png

        newmtl shiny
        Kd 0.8 0.1 0.1
        Ke 3 0 0

        newmtl matte
        Kd 0.2 0.4 0.6
    """
    objects, _ = load_objects(write_obj(tmp_path, mtl))
    by_colour = {tuple(o.material.color.round(2).tolist()): o.material for o in objects}
    wood, shiny, matte = by_colour[(1.0, 1.0, 1.0)], by_colour[(0.8, 0.1, 0.1)], by_colour[(0.2, 0.4, 0.6)]
    assert wood.emissive.tolist() == [0.2, 0.4, 0.6] and wood.emissive_texture is not None
    assert wood.texture is None
    assert shiny.emissive.tolist() == [1.0, 0.0, 0.0] and shiny.emissive_texture is None  # clipped
    assert not matte.emits


def test_toml_emissive_keys(tmp_path):
    from PIL import Image

    from glphong.scenefile import load_toml_scene

    Image.fromarray(np.full((2, 2, 3), 200, np.uint8)).save(tmp_path / "glow.png")
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nf 1/1 2/2 3/3\n")
    (tmp_path / "a.toml").write_text(
        'mesh = "quad.obj"\n[material]\nemissive = [0.1, 0.2, 0.3]\nemissive_texture = "glow.png"\n'
    )
    scene = load_toml_scene(tmp_path / "a.toml")
    mat = scene.objects[0].material
    assert mat.emissive.tolist() == [0.1, 0.2, 0.3] and mat.emissive_texture.image[0, 0].tolist() == [200] * 3
    (tmp_path / "b.toml").write_text('mesh = "quad.obj"\n[material]\nemissive_texture = "glow.png"\n')
    assert load_toml_scene(tmp_path / "b.toml").objects[0].material.emissive.tolist() == [1.0] * 3
    (tmp_path / "c.toml").write_text('mesh = "quad.obj"\n[material]\nemissive = [0, 2, 0]\n')
    with pytest.raises(
        glphong.GlphongError, match=r"c\.toml: material\.emissive: expected values in \[0, 1\]"
    ):
        load_toml_scene(tmp_path / "c.toml")


# -- alpha ---------------------------------------------------------------------------------------


def _unlit(color, **kw) -> glphong.Material:
    """A material whose colour is its own: ka 1 under ambient 1, no diffuse or specular."""
    return glphong.Material(ka=1.0, kd=0.0, ks=0.0, color=color, **kw)


def _square(z: float, size: float = 2.0) -> glphong.Mesh:
    mesh = grid_mesh(1, size)
    return glphong.Mesh(np.asarray(mesh.vertices) + [0, 0, z], mesh.faces, uv=mesh.uv)


def _front_view(objects, width=64, height=64, background=(0, 0, 0)) -> glphong.Scene:
    """Looking down -z at squares in planes z = const, orthographic: the 2 x 2 square at the
    centre fills the picture exactly, pixel centres at uv ((j + 0.5) / w, 1 - (i + 0.5) / h)."""
    cam = glphong.Camera(
        (0, 0, 5),
        (0, 0, 0),
        (0, 1, 0),
        width=width,
        height=height,
        projection="orthographic",
        height_world=2.0,
    )
    return glphong.Scene(objects, cam, [], ambient=(1, 1, 1), background=background)


#: An 8 x 8 cut-out: a ring with a bar across it (row 0 on top), alpha 255 inside, 0 outside.
SHAPE = np.array(
    [
        [0, 0, 1, 1, 1, 1, 0, 0],
        [0, 1, 1, 0, 0, 1, 1, 0],
        [1, 1, 0, 0, 0, 0, 1, 1],
        [1, 1, 1, 1, 1, 1, 1, 1],
        [1, 0, 0, 0, 0, 0, 0, 1],
        [1, 1, 0, 0, 0, 0, 1, 1],
        [0, 1, 1, 0, 0, 1, 1, 0],
        [0, 0, 1, 1, 1, 1, 0, 0],
    ],
    bool,
)


def _mask_texture() -> glphong.Texture:
    rgba = np.zeros((8, 8, 4), np.uint8)
    rgba[..., 0] = 255
    rgba[..., 3] = np.where(SHAPE, 255, 0)
    return glphong.Texture(rgba, wrap="clamp")


def _bilinear_alpha(width: int, height: int) -> np.ndarray:
    """The texture's alpha filtered bilinearly at each pixel centre (section 10), by hand."""
    u = (np.arange(width) + 0.5) / width
    v = 1 - (np.arange(height) + 0.5) / height
    alpha = SHAPE[::-1].astype(float)  # rows from the bottom (v up)

    def weights(coord, n):
        x = np.clip(coord * n - 0.5, 0, n - 1)
        i0 = np.floor(x).astype(int)
        i1 = np.minimum(i0 + 1, n - 1)
        return i0, i1, x - i0

    x0, x1, fx = weights(u, 8)
    y0, y1, fy = weights(v, 8)
    top = alpha[y1][:, x0] * (1 - fx) + alpha[y1][:, x1] * fx
    bottom = alpha[y0][:, x0] * (1 - fx) + alpha[y0][:, x1] * fx
    return bottom * (1 - fy[:, None]) + top * fy[:, None]


def test_texture_keeps_its_alpha():
    tex = _mask_texture()
    assert tex.has_alpha and tex.image.shape == (8, 8, 4)
    assert tex.texels().shape == (8, 8, 3) and tex.rgba()[0, 0, 3] == 0.0 and tex.rgba()[0, 2, 3] == 1.0
    assert not glphong.Texture(np.zeros((2, 2, 3))).has_alpha


def test_alpha_settings_are_checked():
    with pytest.raises(
        glphong.InvalidValueError, match="alpha_mode: expected one of 'opaque', 'mask', 'blend'"
    ):
        glphong.Material(alpha_mode="glass")
    with pytest.raises(glphong.InvalidValueError, match="opacity"):
        glphong.Material(opacity=1.5)
    with pytest.raises(glphong.InvalidValueError, match="alpha_cutoff"):
        glphong.Material(alpha_cutoff=-0.1)


@pytest.mark.parametrize("shading", SHADINGS)
def test_a_mask_cuts_its_shape_exactly_and_the_channels_follow(gpu_renderer, shading):
    """The cut-out in front of a blue square: red where the filtered alpha is at least the
    cutoff, the blue square (its colour, depth and id) everywhere else, on both renderers."""
    cutout = glphong.Object(_square(0.5), _unlit((1, 1, 1), texture=_mask_texture(), alpha_mode="mask"))
    back = glphong.Object(_square(-0.5), _unlit((0, 0, 1)))
    scene = _front_view([cutout, back])
    expected = _bilinear_alpha(64, 64) >= 0.5
    clear = np.abs(_bilinear_alpha(64, 64) - 0.5) > 1 / 64  # away from a rounding of the filter
    assert clear.mean() > 0.9 and 0.3 < expected.mean() < 0.7
    outputs = ("color", "depth", "object_id")
    for frame in (gpu_renderer.render(scene, shading, outputs=outputs), render_cpu(scene, shading, outputs)):
        red = frame["color"][..., 0] > 0.5
        assert np.array_equal(red[clear], expected[clear])
        np.testing.assert_allclose(
            frame["color"][~expected & clear], [[0, 0, 1]] * int((~expected & clear).sum())
        )
        assert np.array_equal(frame["object_id"][clear], np.where(expected, 0, 1)[clear])
        np.testing.assert_allclose(frame["depth"][clear], np.where(expected, 4.5, 5.5)[clear], rtol=1e-5)


def _stack(order, opacity=0.5, background=(0, 0, 0)):
    red = glphong.Object(_square(0.5), _unlit((1, 0, 0), opacity=opacity, alpha_mode="blend"))
    blue = glphong.Object(_square(-0.5, 1.0), _unlit((0, 0, 1)))  # covers the middle half
    objects = [red, blue] if order == "red first" else [blue, red]
    return _front_view(objects, background=background), objects.index(blue)


@pytest.mark.parametrize("order", ["red first", "blue first"])
@pytest.mark.parametrize("shading", SHADINGS)
def test_half_transparent_red_over_opaque_blue_mixes_in_any_order(gpu_renderer, shading, order):
    scene, blue = _stack(order, background=(0, 1, 0))
    outputs = ("color", "alpha", "depth", "object_id")
    for frame in (gpu_renderer.render(scene, shading, outputs=outputs), render_cpu(scene, shading, outputs)):
        np.testing.assert_allclose(frame["color"][32, 32], (0.5, 0, 0.5), atol=1 / 255)
        np.testing.assert_allclose(frame["color"][2, 2], (0.5, 0.5, 0), atol=1 / 255)  # over the background
        assert frame["alpha"][32, 32] == pytest.approx(1.0) and frame["alpha"][2, 2] == pytest.approx(
            0.5, abs=1 / 255
        )
        # The channels keep the nearest opaque surface: the blue square, nothing at the corner.
        assert frame["object_id"][32, 32] == blue and frame["object_id"][2, 2] == -1
        assert frame["depth"][32, 32] == pytest.approx(5.5, rel=1e-5) and np.isinf(frame["depth"][2, 2])


@pytest.mark.parametrize("shading", SHADINGS)
def test_blended_layers_composite_farthest_first_whatever_the_list_order(gpu_renderer, shading):
    """Red (a = 0.5) in front of green (a = 0.5) in front of opaque blue: green over blue is
    (0, 0.5, 0.5), red over that (0.5, 0.25, 0.25); listed in any order."""
    red = glphong.Object(_square(0.8), _unlit((1, 0, 0), opacity=0.5, alpha_mode="blend"))
    green = glphong.Object(_square(0.2), _unlit((0, 1, 0), opacity=0.5, alpha_mode="blend"))
    blue = glphong.Object(_square(-0.5), _unlit((0, 0, 1)))
    for objects in ([red, green, blue], [green, red, blue], [blue, red, green]):
        scene = _front_view(objects)
        for image in _both(gpu_renderer, scene, shading):
            np.testing.assert_allclose(image[32, 32], (0.5, 0.25, 0.25), atol=1.5 / 255)


def alpha_scene() -> glphong.Scene:
    """A perspective view of a textured floor, a masked textured card standing on it, a
    half-transparent sphere (its far side seen through its near side) and a blended card
    whose texture's alpha varies, over an opaque sphere."""
    from support.analytic import icosphere_mesh

    rng = np.random.default_rng(7)
    rgba = np.concatenate(
        [pattern_texture().image, (rng.uniform(0, 1, (12, 16, 1)) * 255).astype(np.uint8)], axis=2
    )
    floor = glphong.Object(
        grid_mesh(8, 5.0, uv_range=(0, 2)),
        glphong.Material(texture=pattern_texture()),
        rotate(-90, (1, 0, 0)),
    )
    card = glphong.Object(
        grid_mesh(4, 1.2),
        glphong.Material(texture=_mask_texture(), alpha_mode="mask", two_sided=True),
        translate(-0.9, 0.7, 0.2) @ rotate(20, (0, 1, 0)),
    )
    sphere = icosphere_mesh(3)
    glass = glphong.Object(
        sphere,
        glphong.Material(color=(0.3, 0.7, 0.9), ks=0.8, opacity=0.4, alpha_mode="blend"),
        translate(0.7, 0.6, 0.3) @ np.diag([0.5, 0.5, 0.5, 1.0]),
    )
    solid = glphong.Object(
        sphere,
        glphong.Material(color=(0.9, 0.5, 0.2)),
        translate(0.2, 0.35, -0.8) @ np.diag([0.35] * 3 + [1.0]),
    )
    veil = glphong.Object(
        grid_mesh(4, 1.0),
        glphong.Material(texture=glphong.Texture(rgba), alpha_mode="blend", two_sided=True),
        translate(0.1, 0.5, -0.2),
    )
    cam = glphong.Camera((0.3, 1.4, 3.6), (0, 0.3, 0), (0, 1, 0), fov_y=45, width=200, height=150)
    lights = (
        glphong.PointLight((2, 3, 3), (0.8, 0.8, 0.8)),
        glphong.DirectionalLight((0.3, -1, -0.5), (0.3, 0.3, 0.3)),
    )
    return glphong.Scene(
        [glass, veil, floor, card, solid], cam, lights, ambient=(0.3, 0.3, 0.3), background=(0.05, 0.05, 0.1)
    )


@pytest.mark.parametrize("shading", SHADINGS)
def test_alpha_gpu_matches_cpu(gpu_renderer, artifacts, shading):
    check_agreement(gpu_renderer, alpha_scene(), shading, artifacts, "alpha")


# -- alpha in files ------------------------------------------------------------------------------


def test_gltf_alpha_mode_cutoff_and_base_colour_alpha(tmp_path):
    from glphong.mesh_files import load_objects

    def material_of(spec, name):
        path = write_gltf(
            tmp_path,
            camera={"type": "perspective", "perspective": {"yfov": 0.5}},
            camera_nodes=[{"translation": [0, 0, 5]}],
            material=spec,
            name=name,
        )
        (obj,), _ = load_objects(path)
        return obj.material

    mask = material_of({"alphaMode": "MASK", "alphaCutoff": 0.3, "pbrMetallicRoughness": {}}, "mask.gltf")
    assert (mask.alpha_mode, mask.alpha_cutoff, mask.opacity) == ("mask", 0.3, 1.0)
    glass = material_of(
        {"alphaMode": "BLEND", "pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 0.25]}}, "blend.gltf"
    )
    assert (glass.alpha_mode, glass.opacity, glass.color.tolist()) == ("blend", 0.25, [1.0, 0.0, 0.0])
    plain = material_of({"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 0.5]}}, "plain.gltf")
    assert plain.alpha_mode == "opaque" and plain.opacity == 0.5  # OPAQUE ignores the alpha


def test_a_texture_image_keeps_its_alpha(tmp_path):
    from PIL import Image

    from glphong.readers.meshes import texture_from_image

    rgba = np.zeros((2, 3, 4), np.uint8)
    rgba[..., 3] = [[0, 128, 255], [255, 128, 0]]
    Image.fromarray(rgba).save(tmp_path / "a.png")
    with Image.open(tmp_path / "a.png") as image:
        tex = texture_from_image(image)
    assert tex.has_alpha and tex.image[..., 3].tolist() == rgba[..., 3].tolist()
    Image.fromarray(rgba[..., :3]).save(tmp_path / "b.png")
    with Image.open(tmp_path / "b.png") as image:
        assert not texture_from_image(image).has_alpha


def test_mtl_d_and_tr_are_the_opacity(tmp_path):
    from glphong.mesh_files import load_objects

    mtl = """\
        newmtl wood
        Kd 1 1 1
        d 0.25

        newmtl shiny
        Kd 0.8 0.1 0.1
        Tr 0.6

        newmtl matte
        Kd 0.2 0.4 0.6
        d 1
    """
    objects, _ = load_objects(write_obj(tmp_path, mtl))
    by_colour = {tuple(o.material.color.round(2).tolist()): o.material for o in objects}
    wood, shiny, matte = by_colour[(1.0, 1.0, 1.0)], by_colour[(0.8, 0.1, 0.1)], by_colour[(0.2, 0.4, 0.6)]
    assert (wood.opacity, wood.alpha_mode) == (0.25, "blend")
    assert shiny.opacity == pytest.approx(0.4) and shiny.alpha_mode == "blend"
    assert (matte.opacity, matte.alpha_mode) == (1.0, "opaque")


def test_toml_alpha_keys(tmp_path):
    from glphong.scenefile import load_toml_scene

    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")

    def material(text, name):
        (tmp_path / name).write_text('mesh = "quad.obj"\n[material]\n' + text)
        return load_toml_scene(tmp_path / name).objects[0].material

    m = material('opacity = 0.5\nalpha_mode = "mask"\nalpha_cutoff = 0.25\n', "a.toml")
    assert (m.opacity, m.alpha_mode, m.alpha_cutoff) == (0.5, "mask", 0.25)
    assert material("opacity = 0.5\n", "b.toml").alpha_mode == "blend"
    with pytest.raises(
        glphong.GlphongError, match=r"c\.toml: material\.alpha_mode: expected one of 'opaque'"
    ):
        material('alpha_mode = "glass"\n', "c.toml")
    with pytest.raises(glphong.GlphongError, match=r"d\.toml: material\.opacity"):
        material("opacity = 2\n", "d.toml")


def test_material_maps_glphong_does_not_use_are_named_in_one_warning(tmp_path):
    from glphong.mesh_files import load_objects

    spec = {
        "occlusionTexture": {"index": 0},
        "pbrMetallicRoughness": {"metallicRoughnessTexture": {"index": 0}},
    }
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        material=spec,
    )
    with pytest.warns(
        RuntimeWarning, match=r"made\.gltf: its materials hold occlusionTexture, metallicRough"
    ):
        load_objects(path)
    mtl = "newmtl wood\nKd 1 1 1\nmap_Ka wood.png\nmap_d wood.png\nnewmtl shiny\nmap_Ka wood.png\n"
    with pytest.warns(
        RuntimeWarning, match=r"parts\.obj: material library 'parts\.mtl' holds map_Ka, map_d,"
    ):
        load_objects(write_obj(tmp_path, mtl))


def test_the_tweak_export_keeps_emission_alpha_and_a_texture_alpha(tmp_path):
    from glphong.tweak.export import export_files

    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[..., 3] = [[0, 255], [255, 0]]
    glass = _unlit((1, 0, 0), opacity=0.5, alpha_mode="blend", emissive=(0.1, 0.2, 0.3))
    cut = _unlit((1, 1, 1), texture=rgba, alpha_mode="mask", alpha_cutoff=0.25)
    scene = glphong.Scene(
        [glphong.Object(_square(0.5), glass), glphong.Object(_square(0), cut)],
        glphong.Camera((0, 0, 3), (0, 0, 0)),
        [],
    )
    for path, data in export_files(scene, "phong", {}, {}).items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_bytes(data)
    back = glphong.load_scene(tmp_path / "scene.toml")
    a, b = (o.material for o in back.objects)
    assert (a.opacity, a.alpha_mode, a.emissive.tolist()) == (0.5, "blend", [0.1, 0.2, 0.3])
    assert (b.alpha_mode, b.alpha_cutoff) == ("mask", 0.25) and b.texture.image[..., 3].tolist() == [
        [0, 255],
        [255, 0],
    ]


# -- mipmaps -------------------------------------------------------------------------------------


def test_the_mip_pyramid_halves_by_2x2_box_means():
    image = np.arange(5 * 6 * 3).reshape(5, 6, 3).astype(np.uint8)
    levels = glphong.Texture(image).pyramid()
    assert [lv.shape for lv in levels] == [(5, 6, 3), (2, 3, 3), (1, 1, 3)]  # GL's sizes, to 1 x 1
    assert (
        levels[1][0, 0, 0] == np.rint((0 + 3 + 18 + 21) / 4)
        and levels[1][1, 2, 0] == (48 + 51 + 66 + 69) // 4
    )
    floats = glphong.Texture(np.full((4, 4, 4), 0.25, np.float32)).pyramid()
    assert len(floats) == 3 and floats[2].dtype == np.float32 and floats[2][0, 0, 3] == 0.25


def checker_floor(mipmaps: bool = True) -> glphong.Scene:
    """A floor 40 units long seen from 1 unit above it, unlit, textured with a checker of one
    texel a cell repeated 40 times: far away a pixel covers many cells."""
    cells = (np.indices((8, 8)).sum(axis=0) % 2 * 255).astype(np.uint8)
    floor = glphong.Object(
        grid_mesh(8, 40.0, uv_range=(0, 40)),
        _unlit((1, 1, 1), texture=glphong.Texture(cells, mipmaps=mipmaps)),
        rotate(-90, (1, 0, 0)),
    )
    cam = glphong.Camera((0, 1.0, 18), (0, 0, 0), (0, 1, 0), fov_y=45, width=160, height=100)
    return glphong.Scene([floor], cam, [], ambient=(1, 1, 1), background=(0, 0, 0))


@pytest.mark.parametrize("shading", SHADINGS)
def test_a_fine_checker_far_away_averages_to_grey(gpu_renderer, shading):
    """Beyond 12 units the checker is grey (its mean, 128/255, at a level of 2 x 2 means), on
    both renderers; without mipmaps the same pixels alias (moire)."""
    outputs = ("color", "depth")
    for mipmaps in (True, False):
        scene = checker_floor(mipmaps)
        for frame in (
            gpu_renderer.render(scene, shading, outputs=outputs),
            render_cpu(scene, shading, outputs),
        ):
            far = np.isfinite(frame["depth"]) & (frame["depth"] > 12)
            assert far.sum() > 500
            grey = frame["color"][far]
            if mipmaps:
                np.testing.assert_allclose(grey, 128 / 255, atol=2 / 255)
            else:
                assert grey.std() > 0.1


@pytest.mark.parametrize("shading", SHADINGS)
@pytest.mark.parametrize(
    "wrap, dtype", [("repeat", np.uint8), ("clamp", np.uint8), (("mirror", "repeat"), np.float32)]
)
def test_minified_textures_gpu_matches_cpu_on_average(gpu_renderer, artifacts, shading, wrap, dtype):
    """A textured floor receding from the eye, mipmapped: the GPU picks its level per 2 x 2
    quad from finite differences, the oracle per pixel from the analytic derivatives, so they
    differ by a fraction of a level at places (section 14): the mean error is within 1/255,
    99.5% of the pixels within 8/255."""
    from glphong.compare import side_by_side

    from support.objects import textured_grazing

    scene = textured_grazing(wrap, dtype, mipmaps=True)
    gpu, cpu = gpu_renderer.render(scene, shading), render_cpu(scene, shading)
    diff = glphong.compare(gpu, cpu)
    if diff.mean_abs > 1 / 255 or diff.frac_over(8 / 255) > 0.005:
        path = artifacts / f"minified-{shading}.png"
        glphong.save_png(side_by_side(gpu, cpu, diff), path)
        pytest.fail(f"minified {shading}: {diff.summary()}; picture: {path}")
    # The levels are used: without mipmaps the picture is not the same.
    plain = gpu_renderer.render(textured_grazing(wrap, dtype, mipmaps=False), shading)
    assert glphong.compare(gpu, plain).frac_over(4 / 255) > 0.01


def test_float_rgb_textures_are_uploaded_with_an_alpha_of_one(gpu_renderer):
    """A float RGB texture goes to the GPU as RGBA32F, alpha 1 (llvmpipe samples it faster than
    RGB32F), every level, its cache bytes counting the four channels; it draws as the same
    texture given with an alpha of 1 does. uint8 RGB stays three channels."""
    from support.objects import textured_grazing

    scene = textured_grazing("repeat", np.float32, mipmaps=True)
    (obj,) = scene.objects
    tex = obj.material.texture
    rgba = glphong.Texture(np.concatenate([tex.image, np.ones(tex.image.shape[:2] + (1,), np.float32)], 2))
    with_alpha = dataclasses.replace(
        scene, objects=[dataclasses.replace(obj, material=dataclasses.replace(obj.material, texture=rgba))]
    )
    picture = gpu_renderer.render(scene)
    uploaded = gpu_renderer._gpu._textures[id(tex)]
    assert (uploaded.gl.components, uploaded.gl.dtype) == (4, "f4")
    assert uploaded.nbytes == sum(level.nbytes for level in tex.pyramid()) * 4 // 3
    assert np.array_equal(picture, gpu_renderer.render(with_alpha))
    eight_bit = textured_grazing("repeat", np.uint8, mipmaps=True)
    gpu_renderer.render(eight_bit)
    (obj,) = eight_bit.objects
    assert gpu_renderer._gpu._textures[id(obj.material.texture)].gl.components == 3


@pytest.mark.parametrize("min_filter, mipmaps", [(9729, False), (9728, False), (9987, True), (None, True)])
def test_gltf_samplers_without_mipmaps_get_none(tmp_path, min_filter, mipmaps):
    from glphong.mesh_files import load_objects

    sampler = {"wrapS": 10497} if min_filter is None else {"minFilter": min_filter}
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        sampler=sampler,
    )
    (obj,), _ = load_objects(path)
    assert obj.material.texture.mipmaps is mipmaps


# -- normal maps ---------------------------------------------------------------------------------


def test_tangents_follow_u_and_v():
    quad = grid_mesh(2, 2.0)
    np.testing.assert_allclose(quad.tangents, np.tile([1.0, 0, 0, 1], (9, 1)), atol=1e-12)
    mirrored = glphong.Mesh(quad.vertices, quad.faces, uv=np.asarray(quad.uv) * [-1, 1])
    np.testing.assert_allclose(mirrored.tangents, np.tile([-1.0, 0, 0, -1], (9, 1)), atol=1e-12)
    assert mirrored.tangents is mirrored.tangents  # cached, like the normals
    assert glphong.Mesh(quad.vertices, quad.faces).tangents is None
    given = glphong.Mesh(quad.vertices, quad.faces, uv=quad.uv, tangents=np.tile([0, 2.0, 0, -3], (9, 1)))
    np.testing.assert_allclose(given.tangents[0], [0, 1, 0, -1])
    with pytest.raises(glphong.InvalidValueError, match="tangents: expected None for a mesh without uv"):
        glphong.Mesh(quad.vertices, quad.faces, tangents=np.zeros((9, 4)))


def _bump_normals(xy: np.ndarray) -> np.ndarray:
    """Unit normals of the height field z = 0.15 sin(2 x) cos(3 y)."""
    x, y = xy[..., 0], xy[..., 1]
    dzdx = 0.3 * np.cos(2 * x) * np.cos(3 * y)
    dzdy = -0.45 * np.sin(2 * x) * np.sin(3 * y)
    n = np.stack([-dzdx, -dzdy, np.ones_like(x)], -1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _bump_map(size: int = 96) -> glphong.Texture:
    """The bump field's normals over the quad [-1, 1]^2 as a tangent-space map (T = +x, B = +y:
    the quad's +u and +v), float texels (n + 1) / 2, row 0 on top."""
    centres = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(centres, centres[::-1])
    return glphong.Texture(((_bump_normals(np.stack([x, y], -1)) + 1) / 2).astype(np.float32), wrap="clamp")


def _lit_view(objects) -> glphong.Scene:
    cam = glphong.Camera(
        (0, 0, 5), (0, 0, 0), (0, 1, 0), width=96, height=96, projection="orthographic", height_world=2.0
    )
    light = glphong.DirectionalLight((-0.6, -0.4, -0.7), (0.9, 0.9, 0.9))
    return glphong.Scene(objects, cam, [light], ambient=(0.2, 0.2, 0.2), background=(0, 0, 0))


def test_a_normal_mapped_flat_quad_shades_like_the_geometry_it_encodes(gpu_renderer):
    """The flat quad with the bump field's normal map against a fine flat grid whose vertex
    normals are the bump field's own (orthographic view, directional light: only the normal
    decides), in Phong shading on both renderers; and the map does change the picture."""
    material = glphong.Material(ka=0.2, kd=0.8, ks=0.4, shininess=20, color=(0.9, 0.8, 0.7))
    fine = grid_mesh(96, 2.0)
    bumped = glphong.Mesh(fine.vertices, fine.faces, normals=_bump_normals(np.asarray(fine.vertices)[:, :2]))
    reference = _lit_view([glphong.Object(bumped, material)])
    mapped = _lit_view(
        [glphong.Object(grid_mesh(1, 2.0), dataclasses.replace(material, normal_texture=_bump_map()))]
    )
    plain = _lit_view([glphong.Object(grid_mesh(1, 2.0), material)])
    for render in (gpu_renderer.render, render_cpu):
        want, got = render(reference, "phong"), render(mapped, "phong")
        diff = glphong.compare(got, want)
        assert diff.mean_abs < 1 / 255 and diff.frac_over(4 / 255) < 0.01, diff.summary()
        assert glphong.compare(render(plain, "phong"), want).frac_over(10 / 255) > 0.3


def test_normal_scale_flattens_the_map(gpu_renderer):
    """normal_scale 0 keeps only the map's z: the quad shades as if it had no map."""
    material = glphong.Material(ka=0.2, kd=0.8, ks=0.4, color=(0.9, 0.8, 0.7))
    flat = _lit_view([glphong.Object(grid_mesh(1, 2.0), material)])
    scaled = _lit_view(
        [
            glphong.Object(
                grid_mesh(1, 2.0), dataclasses.replace(material, normal_texture=_bump_map(), normal_scale=0.0)
            )
        ]
    )
    for render in (gpu_renderer.render, render_cpu):
        assert glphong.compare(render(scaled, "phong"), render(flat, "phong")).max_abs < 2 / 255


def normal_mapped_scene() -> glphong.Scene:
    """Normal-mapped objects: a floor with a repeating 8-bit map, a sphere (its tangents from its
    uv) under a non-uniform scale, a mirrored card, lit by a point and a directional light."""
    from support.analytic import uv_sphere_mesh

    rng = np.random.default_rng(11)
    bumps = rng.normal(size=(16, 16, 2)) * 0.35
    n = np.concatenate([bumps, np.ones((16, 16, 1))], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    tile = glphong.Texture(np.rint((n + 1) / 2 * 255).astype(np.uint8))
    floor = glphong.Object(
        grid_mesh(8, 5.0, uv_range=(0, 3)),
        glphong.Material(color=(0.7, 0.7, 0.6), ks=0.6, normal_texture=tile),
        rotate(-90, (1, 0, 0)),
    )
    sphere = glphong.Object(
        uv_sphere_mesh(4, repeat=2),
        glphong.Material(color=(0.3, 0.5, 0.9), ks=0.7, normal_texture=_bump_map(32), normal_scale=1.5),
        translate(-0.7, 0.6, 0) @ np.diag([0.6, 0.45, 0.5, 1.0]),
    )
    card = glphong.Object(
        grid_mesh(4, 1.0),
        glphong.Material(color=(0.9, 0.5, 0.3), ks=0.5, normal_texture=tile, two_sided=True),
        translate(0.8, 0.6, 0.2) @ rotate(-25, (0, 1, 0)) @ np.diag([-1.0, 1.0, 1.0, 1.0]),
    )
    cam = glphong.Camera((0.3, 1.6, 3.6), (0, 0.3, 0), (0, 1, 0), fov_y=45, width=200, height=150)
    lights = (
        glphong.PointLight((2, 3, 3), (0.8, 0.8, 0.8)),
        glphong.DirectionalLight((0.3, -1, -0.5), (0.3, 0.3, 0.3)),
    )
    return glphong.Scene(
        [floor, sphere, card], cam, lights, ambient=(0.2, 0.2, 0.2), background=(0.05, 0.05, 0.1)
    )


@pytest.mark.parametrize("shading", SHADINGS)
def test_normal_maps_gpu_match_cpu(gpu_renderer, artifacts, shading):
    """Pixel by pixel as section 6; and the normal channel agrees too, within 0.03 on 99% of
    the covered pixels (llvmpipe filters 8-bit texels in 8-bit arithmetic, so a filtered
    texel is off by up to 1/255, which 2 texel - 1 doubles; the far floor is minified)."""
    scene = normal_mapped_scene()
    check_agreement(gpu_renderer, scene, shading, artifacts, "normal_mapped")
    gpu = gpu_renderer.render(scene, shading, outputs=("normal",))["normal"]
    cpu = render_cpu(scene, shading, ("normal",))["normal"]
    covered = np.any(cpu != 0, axis=-1)
    close = np.linalg.norm(gpu - cpu, axis=-1)[covered] < 0.03
    assert close.mean() > 0.99


def test_gltf_normal_texture_its_scale_and_tangent_are_read(tmp_path):
    import base64
    import json

    from glphong.mesh_files import load_objects

    spec = {"normalTexture": {"index": 0, "scale": 0.5}, "pbrMetallicRoughness": {}}
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        material=spec,
    )
    (obj,), _ = load_objects(path)
    assert obj.material.normal_texture is not None and obj.material.normal_scale == 0.5
    np.testing.assert_allclose(obj.mesh.tangents[:, :3], np.tile([1.0, 0, 0], (4, 1)), atol=1e-12)
    # A TANGENT accessor (interleaved after 4 floats of padding) is the mesh's tangents.
    header = json.loads(path.read_text())
    blob = base64.b64decode(header["buffers"][0]["uri"].split(",", 1)[1])
    rows = np.zeros((4, 8), np.float32)
    rows[:, 4:] = [0, 1, 0, -1]
    extra = rows.tobytes()
    header["buffers"][0] = {
        "byteLength": len(blob) + len(extra),
        "uri": "data:application/octet-stream;base64," + base64.b64encode(blob + extra).decode(),
    }
    header["bufferViews"].append(
        {"buffer": 0, "byteOffset": len(blob), "byteLength": len(extra), "byteStride": 32}
    )
    header["accessors"].append(
        {
            "bufferView": len(header["bufferViews"]) - 1,
            "byteOffset": 16,
            "componentType": 5126,
            "count": 4,
            "type": "VEC4",
        }
    )
    header["meshes"][0]["primitives"][0]["attributes"]["TANGENT"] = len(header["accessors"]) - 1
    path.write_text(json.dumps(header))
    (obj,), _ = load_objects(path)
    np.testing.assert_allclose(obj.mesh.tangents, np.tile([0, 1.0, 0, -1], (4, 1)))


def test_mtl_norm_and_map_bump_are_normal_maps(tmp_path):
    from glphong.mesh_files import load_objects

    mtl = """\
        newmtl wood
        Kd 1 1 1
        map_Bump -bm 0.5 wood.png

        newmtl shiny
        Kd 0.8 0.1 0.1
        norm wood.png

        newmtl matte
        Kd 0.2 0.4 0.6
    """
    # (shiny's faces have no uv: its map is not drawn, and a warning says so)
    with pytest.warns(RuntimeWarning, match="a textured material is on a mesh without texture"):
        objects, _ = load_objects(write_obj(tmp_path, mtl))
    by_colour = {tuple(o.material.color.round(2).tolist()): o.material for o in objects}
    wood, shiny, matte = by_colour[(1.0, 1.0, 1.0)], by_colour[(0.8, 0.1, 0.1)], by_colour[(0.2, 0.4, 0.6)]
    assert wood.normal_texture is not None and wood.normal_scale == 0.5
    assert shiny.normal_texture is not None and shiny.normal_scale == 1.0
    assert matte.normal_texture is None


def test_toml_normal_map_keys(tmp_path):
    from PIL import Image

    from glphong.scenefile import load_toml_scene

    Image.fromarray(np.full((2, 2, 3), (128, 128, 255), np.uint8)).save(tmp_path / "n.png")
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nf 1/1 2/2 3/3\n")
    (tmp_path / "a.toml").write_text(
        'mesh = "quad.obj"\n[material]\nnormal_texture = "n.png"\nnormal_scale = 2\n'
    )
    mat = load_toml_scene(tmp_path / "a.toml").objects[0].material
    assert mat.normal_texture.image[0, 0].tolist() == [128, 128, 255] and mat.normal_scale == 2.0


def test_a_scene_files_wrap_keeps_a_textures_mipmaps_setting(tmp_path):
    from glphong.scenefile import load_toml_scene

    write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        sampler={"minFilter": 9729},
    )
    (tmp_path / "a.toml").write_text('mesh = "made.gltf"\n[material]\nwrap = "clamp"\n')
    texture = load_toml_scene(tmp_path / "a.toml").objects[0].material.texture
    assert texture.wrap == ("clamp", "clamp") and texture.mipmaps is False


def test_a_gltf_texture_on_a_mesh_without_uv_is_named_in_a_warning(tmp_path):
    import json

    from glphong.mesh_files import load_objects

    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
    )
    header = json.loads(path.read_text())
    del header["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]
    path.write_text(json.dumps(header))
    with pytest.warns(RuntimeWarning, match=r"made\.gltf: a textured material is on a mesh without texture"):
        (obj,), _ = load_objects(path)
    assert obj.mesh.uv is None and obj.material.texture is None


def test_an_mtl_texture_on_faces_without_uv_is_named_in_a_warning(tmp_path):
    from glphong.mesh_files import load_objects

    mtl = "newmtl matte\nKd 0.2 0.4 0.6\nmap_Kd wood.png\nnewmtl wood\nKd 1 1 1\nnewmtl shiny\nKd 1 0 0\n"
    with pytest.warns(RuntimeWarning, match=r"parts\.obj: a textured material is on a mesh without texture"):
        load_objects(write_obj(tmp_path, mtl))
