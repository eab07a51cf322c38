"""Scenes of several objects on both renderers (docs/conventions.md sections 4, 9, 10):
analytic checks of light kinds and texture sampling, camera-fixed lights, orthographic V, and
the GPU's resource handling (instanced draws, caches by identity, nothing re-uploaded)."""

from __future__ import annotations

import dataclasses

import moderngl
import numpy as np
import pytest

import glphong
from glphong.cpu import render_cpu
from glphong.cpu.texture import sample_bilinear, wrap_index
from glphong.transforms import translate

from support.analytic import icosphere_mesh, raycast_sphere, sphere_scene
from support.objects import (
    checker_texture,
    grid_mesh,
    instanced,
    overlapping,
    textured_objects,
    with_materials,
)

# -- light kinds ----------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_directional_light_on_the_analytic_sphere(backend, gpu_renderer):
    """A directional and a point light on the ray-cast sphere: the triangulated picture
    approaches the true one (PSNR >= 40 dB where both cover)."""
    lights = (
        glphong.DirectionalLight((1, -0.8, -1.2), (0.8, 0.75, 0.7)),
        glphong.PointLight((-3, 0.5, 1), (0.2, 0.25, 0.4), attenuation=(1, 0.1, 0.05)),
    )
    scene = sphere_scene(4, lights=lights)
    ref, hit = raycast_sphere(scene, (0, 0, 0), 1.0)
    img = render_cpu(scene, "phong") if backend == "cpu" else gpu_renderer.render(scene, "phong")
    covered = np.any(img != 0, axis=2)
    assert covered.sum() > 0.9 * hit.sum()
    assert glphong.compare(img, ref, mask=hit & covered).psnr >= 40.0
    # The lit side is where the light comes from: it travels right, down and away, so from the upper left.
    lum = img.sum(2)
    assert lum[:100, :100].mean() > 2 * lum[156:, 156:].mean()


def _facing_plane(light, material=None, distance=2.0, width=33, height=33):
    """A large plane z = 0 seen from (0, 0, distance) straight on, lit by `light`."""
    mat = material or glphong.Material(ka=0.0, kd=1.0, ks=0.0, color=(1, 1, 1))
    cam = glphong.Camera((0, 0, distance), (0, 0, 0), (0, 1, 0), fov_y=30, width=width, height=height)
    return glphong.Scene(grid_mesh(8, 4.0), cam, (light,), mat, ambient=(0, 0, 0))


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_point_light_attenuation_follows_the_formula(backend, gpu_renderer):
    """Centre pixel of a plane under a point light at distance d straight above it:
    kd * I / (c + l d + q d^2) (N.L = 1)."""
    d = 3.0
    for att in ((1, 0, 0), (0.5, 0.2, 0.1), (0.2, 0.0, 0.5)):
        scene = _facing_plane(glphong.PointLight((0, 0, d), (1, 1, 1), attenuation=att))
        img = render_cpu(scene) if backend == "cpu" else gpu_renderer.render(scene)
        want = min(1.0, 1.0 / (att[0] + att[1] * d + att[2] * d * d))
        assert abs(img[16, 16, 0] - want) <= 1 / 255, (att, img[16, 16, 0], want)


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_directional_light_is_the_same_everywhere(backend, gpu_renderer):
    """A directional light on a plane lights it evenly: kd * I * cos(angle), at every pixel."""
    light = glphong.DirectionalLight((0, -1, -1), (0.9, 0.9, 0.9))
    scene = _facing_plane(light)
    img = render_cpu(scene) if backend == "cpu" else gpu_renderer.render(scene)
    assert np.allclose(img, 0.9 * np.cos(np.pi / 4), atol=1 / 255)


def test_orthographic_view_vector_is_the_same_for_every_point(gpu_renderer):
    """Orthographic (docs/conventions.md section 4): V is the target-to-eye direction, so a
    mirror-like highlight of a directional light on a flat plane is uniform across it (with a
    perspective camera it is a spot)."""
    light = glphong.DirectionalLight((0, 0, -1), (1, 1, 1))
    mat = glphong.Material(ka=0.0, kd=0.0, ks=1.0, shininess=200, color=(1, 1, 1))
    persp = _facing_plane(light, mat, distance=3.0)
    ortho = dataclasses.replace(
        persp, camera=dataclasses.replace(persp.camera, projection="orthographic", height_world=2.0)
    )
    for render in (render_cpu, gpu_renderer.render):
        o, p = render(ortho), render(persp)
        assert np.allclose(o, 1.0, atol=1 / 255)  # R = V everywhere
        assert p[16, 16, 0] > 0.99 and p[0, 0, 0] < 0.5


def test_camera_fixed_lights_keep_the_lit_side_towards_the_camera(gpu_renderer):
    """An orbit around a sphere under the default, camera-fixed rig: the brightest pixel stays
    at the same place in the picture; with the same lights fixed in the world it moves."""
    base = sphere_scene(4, width=96, height=96)
    world = tuple(dataclasses.replace(light, space="world") for light in glphong.scene.default_lights())
    spots = {"camera": [], "world": []}
    for angle in np.radians([0, 60, 120, 180, 240]):
        eye = 3.2 * np.array([np.sin(angle), 0.2, np.cos(angle)])
        cam = dataclasses.replace(base.camera, eye=eye)
        for kind, lights in (("camera", None), ("world", world)):
            scene = glphong.Scene(base.mesh, cam, lights, base.material, ambient=(0.1, 0.1, 0.1))
            img = gpu_renderer.render(scene).sum(2)
            spots[kind].append(np.unravel_index(np.argmax(img), img.shape))
    camera_spread = np.ptp(np.array(spots["camera"]), axis=0).max()
    world_spread = np.ptp(np.array(spots["world"]), axis=0).max()
    assert camera_spread <= 2, spots["camera"]
    assert world_spread >= 20, spots["world"]


# -- textures -------------------------------------------------------------------------------------


def test_wrap_modes_wrap_texel_indices():
    i = np.array([-3, -1, 0, 3, 4, 5, 8, 9])
    assert wrap_index(i, 4, "repeat").tolist() == [1, 3, 0, 3, 0, 1, 0, 1]
    assert wrap_index(i, 4, "clamp").tolist() == [0, 0, 0, 3, 3, 3, 3, 3]
    assert wrap_index(i, 4, "mirror").tolist() == [2, 0, 0, 3, 3, 2, 0, 1]


def test_bilinear_sampling_at_texel_centres_and_between_them():
    tex = checker_texture().texels()  # (12, 16, 3), row 0 on top
    h, w = tex.shape[:2]
    j, i = np.meshgrid(np.arange(w), np.arange(h))
    uv = np.stack([(j.ravel() + 0.5) / w, (i.ravel() + 0.5) / h], 1)  # i counted from the bottom
    got = sample_bilinear(tex, ("repeat", "repeat"), uv).reshape(h, w, 3)
    np.testing.assert_allclose(got, tex[::-1], atol=1e-12)
    # Halfway between texel columns 2 and 3 of the bottom row: their mean.
    mid = sample_bilinear(tex, ("clamp", "clamp"), [[3.0 / w, 0.5 / h]])
    np.testing.assert_allclose(mid[0], (tex[-1, 2] + tex[-1, 3]) / 2, atol=1e-12)
    # Across the u = 0 seam, repeat blends the first and last columns; clamp keeps the first.
    seam = [[0.0, 0.5 / h]]
    np.testing.assert_allclose(
        sample_bilinear(tex, ("repeat", "clamp"), seam)[0], (tex[-1, 0] + tex[-1, -1]) / 2
    )
    np.testing.assert_allclose(sample_bilinear(tex, ("clamp", "clamp"), seam)[0], tex[-1, 0])
    np.testing.assert_allclose(sample_bilinear(tex, ("mirror", "clamp"), seam)[0], tex[-1, 0])


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_an_unlit_texture_comes_out_as_it_went_in(backend, gpu_renderer):
    """A texture on a quad that fills the view, one texel per pixel: the picture is the image,
    row 0 on top (docs/conventions.md section 10: uv from the bottom-left, texel centres)."""
    w, h = 16, 12
    tex = checker_texture()
    cam = glphong.Camera((0, 0, 0), (0, 0, -1), (0, 1, 0), fov_y=90, width=w, height=h, near=0.5, far=2)
    quad = glphong.Mesh(
        [[-w / h, -1, -1], [w / h, -1, -1], [w / h, 1, -1], [-w / h, 1, -1]],
        [[0, 1, 2], [0, 2, 3]],
        uv=[[0, 0], [1, 0], [1, 1], [0, 1]],
    )
    mat = glphong.Material(ka=1.0, kd=0.0, ks=0.0, color=(1, 1, 1), texture=tex)
    scene = glphong.Scene(quad, cam, (), mat, ambient=(1, 1, 1))
    img = render_cpu(scene) if backend == "cpu" else gpu_renderer.render(scene)
    np.testing.assert_allclose(img, tex.image / 255.0, atol=1 / 255 + 1e-6)


def test_gouraud_modulates_the_lit_colour_by_the_texel():
    """Gouraud with a texture (docs/conventions.md section 10): vertex lit with its base colour,
    clamped, interpolated, times the texel; Phong: texel * base in the formula."""
    scene = textured_objects()
    plain = glphong.Scene(
        with_materials(scene, texture=None).objects,
        scene.camera,
        scene.lights,
        ambient=scene.ambient,
    )
    textured, untextured = render_cpu(scene, "gouraud"), render_cpu(plain, "gouraud")
    covered = np.any(untextured > 0, axis=2)
    assert covered.mean() > 0.1
    # A texel <= 1 can only darken the lit colour, and does somewhere.
    assert np.all(textured[covered] <= untextured[covered] + 1e-6)
    assert (untextured[covered] - textured[covered]).max() > 0.2


# -- several objects ------------------------------------------------------------------------------


def test_objects_are_placed_by_their_transforms():
    """One mesh moved right by its transform lands right in the picture, and an object
    scene equals the one-mesh scene whose vertices were moved instead."""
    mesh = icosphere_mesh(2, radius=0.5)
    cam = glphong.Camera((0, 0, 4), (0, 0, 0), (0, 1, 0), fov_y=40, width=64, height=48)
    lights = (glphong.PointLight((2, 2, 3)),)
    moved = glphong.Scene([glphong.Object(mesh, transform=translate(0.8, 0, 0))], cam, lights)
    baked = glphong.Scene(
        glphong.Mesh(mesh.vertices + [0.8, 0, 0], mesh.faces, normals=mesh.normals), cam, lights
    )
    a, b = render_cpu(moved), render_cpu(baked)
    assert np.allclose(a, b, atol=1e-6)
    cols = np.flatnonzero(a.sum(2).sum(0))
    assert cols.min() > 32


def test_object_order_does_not_change_the_picture(gpu_renderer):
    scene = overlapping()
    rev = dataclasses.replace(scene, objects=scene.objects[::-1])
    for render in (render_cpu, gpu_renderer.render):
        assert glphong.compare(render(scene), render(rev)).frac_over(1 / 255) < 0.001


# -- GPU resources --------------------------------------------------------------------------------


@pytest.fixture
def gl_calls(monkeypatch):
    """Counts of draw calls, buffer writes and GL objects made while the test runs."""
    counts = {"draws": 0, "writes": 0, "made": 0}

    def counting(cls, name, key):
        original = getattr(cls, name)

        def wrapper(self, *a, _original=original, **k):
            counts[key] += 1
            return _original(self, *a, **k)

        monkeypatch.setattr(cls, name, wrapper)

    counting(moderngl.VertexArray, "render", "draws")
    counting(moderngl.Buffer, "write", "writes")
    counting(moderngl.Texture, "write", "writes")
    for name in ("buffer", "vertex_array", "texture", "program", "renderbuffer", "framebuffer"):
        counting(moderngl.Context, name, "made")
    return counts


def test_many_placements_of_one_mesh_are_one_draw_per_material(gpu_renderer, gl_calls):
    scene = instanced(60)  # one mesh, two materials
    gpu_renderer.render(scene)
    before = dict(gl_calls)
    gpu_renderer.render(scene)
    assert gl_calls["draws"] - before["draws"] == 2
    gpu = gpu_renderer._gpu
    assert len([b for b in gpu._meshes.values() if b.mesh_ref() is scene.objects[0].mesh]) == 1


def test_repeated_frames_of_a_scene_upload_nothing(gpu_renderer, gl_calls):
    scene = textured_objects()
    gpu_renderer.render(scene)
    gpu_renderer.render(scene)
    before = dict(gl_calls)
    for _ in range(3):
        gpu_renderer.render(scene)
    assert gl_calls["made"] == before["made"] and gl_calls["writes"] == before["writes"], (before, gl_calls)
    # Another camera: only the instance matrices (and a sort) are written, nothing is made.
    moved = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=(0.2, 1.0, 5.0)))
    gpu_renderer.render(moved)
    assert gl_calls["made"] == before["made"]
    assert gpu_renderer._gpu.object_count()["textures"] >= 2


def test_a_texture_larger_than_the_context_allows_is_a_clear_error(gpu_renderer):
    limit = int(gpu_renderer._gpu.ctx.info["GL_MAX_TEXTURE_SIZE"])
    if limit > 16384:  # pragma: no cover - a texture that size is too big to make here
        pytest.skip(f"this context allows {limit}-texel textures")
    tex = glphong.Texture(np.zeros((2, limit // 2 + 1, 3), np.uint8), wrap=("mirror", "clamp"))
    scene = textured_objects()
    objs = (dataclasses.replace(scene.objects[0], material=glphong.Material(texture=tex)),)
    with pytest.raises(glphong.InvalidValueError, match=rf"^texture: expected at most {limit} texels a side"):
        gpu_renderer.render(dataclasses.replace(scene, objects=objs))
    assert gpu_renderer.render(scene).max() > 0  # and the renderer goes on


def test_a_mesh_too_large_for_the_sort_is_drawn_as_it_is(gpu_renderer, monkeypatch):
    """Front-to-back sorting of one object's triangles changes no pixel."""
    import glphong.gpu.renderer as gr

    scene = overlapping()
    sorted_img = gpu_renderer.render(scene)
    monkeypatch.setattr(gr, "SORT_LIMIT", 0)
    fresh = dataclasses.replace(
        scene,
        objects=tuple(
            dataclasses.replace(
                o, mesh=glphong.Mesh(o.mesh.vertices, o.mesh.faces, o.mesh.colors, o.mesh.normals)
            )
            for o in scene.objects
        ),
    )
    assert glphong.compare(gpu_renderer.render(fresh), sorted_img).max_abs <= 1 / 255
