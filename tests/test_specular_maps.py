"""Specular and shininess maps (docs/conventions.md section 14): ks, and the Phong exponent,
times the mean of a texel's RGB, on both renderers in every shading mode, by hand values and
GPU against the oracle; the MTL and scene-file keys that give them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import glphong
from glphong.cpu import render_cpu
from glphong.plan import ObjectPlan
from glphong.transforms import rotate, translate

from support.agreement import SHADINGS, check_agreement
from support.meshfiles import TEXELS, write_obj
from support.objects import grid_mesh, pattern_texture, with_materials

#: Two texels, black on the left (u < 0.5) and white on the right, clamped at the edges.
HALF_BLACK = glphong.Texture(np.array([[[0, 0, 0], [255, 255, 255]]], np.uint8), wrap="clamp")


def _head_on(material: glphong.Material, mesh=None) -> glphong.Scene:
    """A quad filling the picture seen head-on by an orthographic camera, lit by a directional
    light along the view: N.L = 1 and R.V = 1 everywhere, so a point shows kd + ks (white
    colour, no ambient light) whatever the exponent."""
    cam = glphong.Camera(
        (0, 0, 3), (0, 0, 0), (0, 1, 0), width=40, height=40, projection="orthographic", height_world=2.0
    )
    light = glphong.DirectionalLight((0, 0, -1), (1.0, 1.0, 1.0))
    obj = glphong.Object(grid_mesh(8, 2.0) if mesh is None else mesh, material)
    return glphong.Scene([obj], cam, [light], ambient=(0, 0, 0), background=(0, 0, 0))


def _both(gpu_renderer, scene, shading):
    return gpu_renderer.render(scene, shading), render_cpu(scene, shading)


@pytest.mark.parametrize("shading", SHADINGS)
def test_a_half_black_specular_map_removes_the_highlight_on_that_half(gpu_renderer, shading):
    """kd 0.2 + ks 0.5 on the white half, kd 0.2 alone on the black half (the columns near the
    edges, away from where bilinear filtering blends the two texels); without the map, 0.7 on
    both halves."""
    material = glphong.Material(ka=0.0, kd=0.2, ks=0.5, shininess=20, color=(1, 1, 1))
    mapped = _head_on(dataclasses.replace(material, specular_texture=HALF_BLACK))
    for image in _both(gpu_renderer, mapped, shading):
        np.testing.assert_allclose(image[:, :4], 0.2, atol=1.5 / 255)
        np.testing.assert_allclose(image[:, -4:], 0.7, atol=1.5 / 255)
    for image in _both(gpu_renderer, _head_on(material), shading):
        np.testing.assert_allclose(image[:, :4], 0.7, atol=1.5 / 255)


def _spot_lit(material: glphong.Material) -> glphong.Scene:
    """A quad under a point light near the eye: R.V varies, so the exponent shows."""
    cam = glphong.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0), fov_y=40, width=48, height=48)
    light = glphong.PointLight((0.4, 0.3, 2.5), (1.0, 1.0, 1.0))
    obj = glphong.Object(grid_mesh(16, 2.0), material)
    return glphong.Scene([obj], cam, [light], ambient=(0, 0, 0), background=(0, 0, 0))


@pytest.mark.parametrize("shading", SHADINGS)
@pytest.mark.parametrize("key", ["ks", "shininess"])
def test_a_uniform_map_scales_the_value_by_the_mean_of_its_texel(gpu_renderer, shading, key):
    """A one-texel map (51, 102, 153), mean 0.4, draws as the material with ks (or shininess)
    times 0.4, on both renderers; and that is not the material without the map."""
    texel = np.array([[[51, 102, 153]]], np.uint8)
    material = glphong.Material(ka=0.0, kd=0.3, ks=0.6, shininess=40, color=(1.0, 0.9, 0.8))
    field = "specular_texture" if key == "ks" else "shininess_texture"
    mapped = _spot_lit(dataclasses.replace(material, **{field: texel}))
    scaled = _spot_lit(dataclasses.replace(material, **{key: getattr(material, key) * 0.4}))
    plain = _spot_lit(material)
    for render in (lambda s: gpu_renderer.render(s, shading), lambda s: render_cpu(s, shading)):
        want = render(scaled)
        assert glphong.compare(render(mapped), want).max_abs < 2 / 255
        assert glphong.compare(render(plain), want).max_abs > 0.1


@pytest.mark.parametrize("shading", SHADINGS)
def test_maps_on_a_mesh_without_uv_are_not_drawn(gpu_renderer, shading):
    """A specular and a shininess map need uv: on a mesh without, the material's own values."""
    quad = grid_mesh(8, 2.0)
    bare = glphong.Mesh(quad.vertices, quad.faces)
    material = glphong.Material(ka=0.0, kd=0.2, ks=0.5, color=(1, 1, 1))
    mapped = dataclasses.replace(material, specular_texture=HALF_BLACK, shininess_texture=HALF_BLACK)
    assert not ObjectPlan([glphong.Object(bare, mapped)]).groups[0].specular_mapped
    for image in _both(gpu_renderer, _head_on(mapped, bare), shading):
        np.testing.assert_allclose(image[:, :4], 0.7, atol=1.5 / 255)


def specular_mapped_scene() -> glphong.Scene:
    """A floor whose repeating specular map is minified far away, a sphere (uv from its
    longitude and latitude) with a float shininess map that wraps by mirror, under a
    non-uniform scale, a mirrored two-sided card with both maps (clamped), and a plain sphere
    beside them; a point and a directional light."""
    from support.analytic import icosphere_mesh, uv_sphere_mesh

    floor = glphong.Object(
        grid_mesh(8, 5.0, uv_range=(0, 3)),
        glphong.Material(
            color=(0.7, 0.7, 0.6), ks=0.9, shininess=8, specular_texture=pattern_texture(9, 7, seed=4)
        ),
        rotate(-90, (1, 0, 0)),
    )
    gloss = glphong.Texture(pattern_texture(8, 8, np.float32, seed=9).image, wrap="mirror")
    sphere = glphong.Object(
        uv_sphere_mesh(4, repeat=2),
        glphong.Material(color=(0.3, 0.5, 0.9), ks=0.8, shininess=60, shininess_texture=gloss),
        translate(-0.7, 0.6, 0) @ np.diag([0.6, 0.45, 0.5, 1.0]),
    )
    card = glphong.Object(
        grid_mesh(4, 1.0),
        glphong.Material(
            color=(0.9, 0.5, 0.3),
            ks=0.9,
            shininess=3,
            two_sided=True,
            specular_texture=glphong.Texture(pattern_texture(seed=6).image, wrap="clamp"),
            shininess_texture=glphong.Texture(pattern_texture(5, 6, seed=8).image, wrap="clamp"),
        ),
        translate(0.8, 0.6, 0.2) @ rotate(-25, (0, 1, 0)) @ np.diag([-1.0, 1.0, 1.0, 1.0]),
    )
    plain = glphong.Object(
        icosphere_mesh(4),
        glphong.Material(color=(0.8, 0.6, 0.2), ks=0.6),
        translate(0.1, 0.3, 0.9) @ np.diag([0.3] * 3 + [1]),
    )
    cam = glphong.Camera((0.3, 1.6, 3.6), (0, 0.3, 0), (0, 1, 0), fov_y=45, width=200, height=150)
    lights = (
        glphong.PointLight((0.5, 2.5, -1.5), (0.8, 0.8, 0.8)),
        glphong.DirectionalLight((-0.4, -0.5, -1), (0.4, 0.4, 0.4)),
    )
    return glphong.Scene(
        [floor, sphere, card, plain], cam, lights, ambient=(0.2, 0.2, 0.2), background=(0.05, 0.05, 0.1)
    )


@pytest.mark.parametrize("shading", SHADINGS)
def test_specular_maps_gpu_match_cpu(gpu_renderer, artifacts, shading):
    """Pixel by pixel as section 6; and the maps show: without them the picture differs."""
    scene = specular_mapped_scene()
    check_agreement(gpu_renderer, scene, shading, artifacts, "specular_mapped")
    unmapped = with_materials(scene, specular_texture=None, shininess_texture=None)
    for render in (gpu_renderer.render, render_cpu):
        assert glphong.compare(render(scene, shading), render(unmapped, shading)).frac_over(4 / 255) > 0.05


# -- the material ----------------------------------------------------------------------------


def test_the_maps_are_material_values():
    tex = glphong.Texture(np.ones((2, 2)))
    a = glphong.Material(specular_texture=tex)
    assert a == glphong.Material(specular_texture=tex) and hash(a) == hash(
        glphong.Material(specular_texture=tex)
    )
    assert a != glphong.Material() and a != glphong.Material(shininess_texture=tex)
    made = glphong.Material(shininess_texture=np.zeros((2, 2, 3)))
    assert isinstance(made.shininess_texture, glphong.Texture) and made.specular_texture is None
    # Materials that differ only in a map are drawn apart; equal ones together.
    quad = grid_mesh(2, 1.0)
    plan = ObjectPlan([glphong.Object(quad, a), glphong.Object(quad, glphong.Material())])
    assert [(g.specular_mapped, g.shininess_mapped) for g in plan.groups] == [(True, False), (False, False)]
    plan = ObjectPlan([glphong.Object(quad, a), glphong.Object(quad, glphong.Material(specular_texture=tex))])
    assert len(plan.groups) == 1


@pytest.mark.parametrize("name", ["specular_texture", "shininess_texture"])
@pytest.mark.parametrize(
    "value, error, message",
    [
        ("spec.png", glphong.InvalidTypeError, r"expected an image array of shape .*, got str 'spec\.png'"),
        (
            np.zeros((2, 2, 2)),
            glphong.InvalidValueError,
            r"expected an image of shape .*, got shape \(2, 2, 2\)",
        ),
        (
            np.full((2, 2), 1.5),
            glphong.InvalidValueError,
            r"expected float texels in \[0, 1\], got values from 1\.5",
        ),
    ],
)
def test_a_bad_map_is_an_error_naming_the_argument(name, value, error, message):
    with pytest.raises(error, match=rf"^{name}: {message}"):
        glphong.Material(**{name: value})


# -- files -----------------------------------------------------------------------------------


def test_mtl_map_ks_and_map_ns_are_read_with_their_options(tmp_path):
    """map_Ks and map_Ns (options skipped, -clamp on honoured) are the specular and shininess
    maps, the texels as the image holds them; they are no longer named as unused; and the
    material draws them (the wood part, seen head-on, against its reading without them)."""
    from glphong.mesh_files import load_objects

    mtl = """\
        newmtl wood
        Kd 1 1 1
        Ks 0.5 0.5 0.5
        Ns 50
        map_Ks -clamp on -s 1 1 1 wood.png
        map_Ns -imfchan l wood.png
        map_d wood.png

        newmtl shiny
        Kd 0.8 0.1 0.1

        newmtl matte
        Kd 0.2 0.4 0.6
    """
    with pytest.warns(RuntimeWarning) as record:
        objects, _ = load_objects(write_obj(tmp_path, mtl))
    messages = " ".join(str(w.message) for w in record)
    assert "holds map_d, which glphong does not use" in messages and "map_Ks" not in messages
    by_colour = {tuple(o.material.color.round(2).tolist()): o for o in objects}
    wood = by_colour[(1.0, 1.0, 1.0)].material
    assert wood.ks == 0.5 and wood.shininess == 50
    assert wood.specular_texture.image.tolist() == TEXELS.tolist()
    assert wood.specular_texture.wrap == ("clamp", "clamp")
    assert wood.shininess_texture.image.tolist() == TEXELS.tolist()
    assert wood.shininess_texture.wrap == ("repeat", "repeat")
    assert by_colour[(0.8, 0.1, 0.1)].material.specular_texture is None


def test_an_mtl_map_ks_that_cannot_be_read_is_a_warning(tmp_path):
    from glphong.mesh_files import load_objects

    mtl = "newmtl wood\nKd 1 1 1\nKs 1 1 1\nmap_Ks missing.png\nnewmtl shiny\nnewmtl matte\n"
    with pytest.warns(RuntimeWarning, match=r"texture 'missing\.png' not found"):
        objects, _ = load_objects(write_obj(tmp_path, mtl))
    assert all(o.material.specular_texture is None for o in objects)


def test_toml_specular_and_shininess_texture_keys(tmp_path):
    from PIL import Image

    from glphong.scenefile import load_toml_scene

    Image.fromarray(np.full((2, 2, 3), 100, np.uint8)).save(tmp_path / "spec.png")
    Image.fromarray(np.full((2, 2), 200, np.uint8)).save(tmp_path / "gloss.png")
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nf 1/1 2/2 3/3\n")
    (tmp_path / "a.toml").write_text(
        'mesh = "quad.obj"\n[material]\nspecular_texture = "spec.png"\n'
        'shininess_texture = "gloss.png"\nwrap = "mirror"\n'
    )
    mat = load_toml_scene(tmp_path / "a.toml").objects[0].material
    assert mat.specular_texture.image[0, 0].tolist() == [100] * 3
    assert mat.shininess_texture.image[0, 0].tolist() == [200] * 3
    assert mat.specular_texture.wrap == mat.shininess_texture.wrap == ("mirror", "mirror")
    (tmp_path / "b.toml").write_text('mesh = "quad.obj"\n[material]\nshininess_texture = "none.png"\n')
    with pytest.raises(glphong.GlphongError, match=r"b\.toml: material\.shininess_texture: "):
        load_toml_scene(tmp_path / "b.toml")
    (tmp_path / "c.toml").write_text('mesh = "quad.obj"\n[material]\nspecular_texture = 3\n')
    with pytest.raises(glphong.GlphongError, match=r"c\.toml: material\.specular_texture: "):
        load_toml_scene(tmp_path / "c.toml")
