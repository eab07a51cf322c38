"""Material maps and transparency (docs/conventions.md section 14): emission, on both renderers,
by hand values and GPU against the oracle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_gpu_vs_cpu import SHADINGS, check_agreement

import glphong
from glphong.cpu import render_cpu
from glphong.transforms import rotate, translate

from support.objects import grid_mesh, pattern_texture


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
    dark = dataclasses.replace(
        scene,
        objects=tuple(
            dataclasses.replace(o, material=dataclasses.replace(o.material, emissive=(0, 0, 0)))
            for o in scene.objects
        ),
    )
    assert gpu_renderer.render(scene, shading).mean() > gpu_renderer.render(dark, shading).mean() + 0.05


# -- emission in files ---------------------------------------------------------------------------


def test_gltf_emissive_factor_and_texture_are_read(tmp_path):
    from test_gltf import write_gltf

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
    from test_obj_mtl import write_obj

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
