"""Scenes of several objects for the tests (docs/conventions.md sections 9 and 10): built here,
shared by the GPU-vs-CPU tests, the tweak page's tests and the long runs."""

from __future__ import annotations

import dataclasses

import numpy as np

import glphong
from glphong.transforms import rotate, scale, translate

from support.analytic import icosphere_mesh


def with_materials(scene: glphong.Scene, **fields) -> glphong.Scene:
    """`scene` with `fields` replaced in every object's material."""
    objects = tuple(
        dataclasses.replace(o, material=dataclasses.replace(o.material, **fields)) for o in scene.objects
    )
    return dataclasses.replace(scene, objects=objects)


def grid_mesh(n: int = 12, size: float = 2.0, uv_range=(0.0, 1.0), colors: bool = False) -> glphong.Mesh:
    """An n x n quad grid in the plane z = 0, side `size`, centred; uv running over `uv_range`
    on both axes (u with x, v with y), counter-clockwise seen from +z."""
    g = np.linspace(-size / 2, size / 2, n + 1)
    gx, gy = np.meshgrid(g, g)
    verts = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], 1)
    lo, hi = uv_range
    uv = np.stack([(gx.ravel() / size + 0.5) * (hi - lo) + lo, (gy.ravel() / size + 0.5) * (hi - lo) + lo], 1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)])
    c = None
    if colors:
        c = np.clip(
            0.6
            + 0.35
            * np.stack([np.sin(2 * gx.ravel()), np.cos(3 * gy.ravel()), np.sin(gx.ravel() + gy.ravel())], 1),
            0,
            1,
        )
    return glphong.Mesh(verts, faces, colors=c, uv=uv)


def pattern_texture(h: int = 12, w: int = 16, dtype=np.uint8, seed: int = 3) -> glphong.Texture:
    """A colourful image with both smooth and sharp changes, and no symmetry (so a flip in
    either axis shows)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack(
        [0.5 + 0.5 * np.sin(x / 2.0), 0.5 + 0.5 * np.cos(y / 1.7 + x / 5.0), (x + 2 * y) / (w + 2 * h)], -1
    )
    img[h // 3, :, :] = [1.0, 1.0, 0.2]  # a bright row, a dark column: orientation marks
    img[:, w // 4, :] = [0.1, 0.1, 0.3]
    img = np.clip(img + rng.uniform(-0.05, 0.05, img.shape), 0, 1)
    texels = (img * 255).round().astype(np.uint8) if dtype == np.uint8 else img.astype(np.float32)
    return glphong.Texture(texels)


def checker_texture(wrap="repeat", dtype=np.uint8, mipmaps: bool = True) -> glphong.Texture:
    t = pattern_texture(dtype=dtype)
    return glphong.Texture(t.image, wrap=wrap, mipmaps=mipmaps)


def _bumpy_sphere(subdivisions: int = 3, seed: int = 0) -> glphong.Mesh:
    base = icosphere_mesh(subdivisions)
    v = np.asarray(base.vertices)
    bump = 1 + 0.06 * np.sin(5 * v[:, 0] + seed) * np.cos(4 * v[:, 1])
    colors = np.clip(
        0.55 + 0.4 * np.stack([np.sin(3 * v[:, 0] + seed), np.cos(2 * v[:, 1]), np.sin(4 * v[:, 2])], 1), 0, 1
    )
    return glphong.Mesh(v * bump[:, None], base.faces, colors=colors)


def _camera(eye=(0.6, 1.0, 5.0), target=(0, 0, 0), width=200, height=150, **kw):
    return glphong.Camera(eye, target, (0, 1, 0), fov_y=40, width=width, height=height, **kw)


def _lights():
    return (glphong.PointLight((3, 3, 4), (0.8, 0.75, 0.7)), glphong.PointLight((-3, 1, 2), (0.3, 0.35, 0.5)))


def overlapping(camera=None) -> glphong.Scene:
    """Three objects with different materials overlapping in depth: a coloured bumpy sphere, a
    grey sphere through it (interpenetrating), a shiny box-ish sphere behind both."""
    sphere = icosphere_mesh(3)
    a = glphong.Object(
        _bumpy_sphere(3), glphong.Material(ka=0.2, kd=0.7, ks=0.5, shininess=24), translate(-0.4, 0, 0)
    )
    b = glphong.Object(
        sphere,
        glphong.Material(ka=0.1, kd=0.6, ks=0.9, shininess=60, color=(0.3, 0.5, 0.9)),
        translate(0.5, 0.2, 0.3) @ scale(0.7),
    )
    c = glphong.Object(
        sphere,
        glphong.Material(ka=0.3, kd=0.9, ks=0.0, color=(0.9, 0.4, 0.2)),
        translate(1.1, -0.4, -1.5) @ scale(1.2, 0.8, 1.0),
    )
    return glphong.Scene(
        [a, b, c], camera or _camera(), _lights(), ambient=(0.3, 0.3, 0.3), background=(0.05, 0.05, 0.1)
    )


def scaled_mirrored() -> glphong.Scene:
    """A non-uniformly scaled and mirrored object (negative determinant) beside its plain twin."""
    mesh = _bumpy_sphere(3, seed=2)
    mat = glphong.Material(ka=0.15, kd=0.7, ks=0.6, shininess=30)
    mirror = translate(0.9, 0, 0) @ rotate(30, (0, 1, 1)) @ scale(-1.3, 0.5, 0.8)
    plain = translate(-1.0, 0, 0) @ rotate(-20, (1, 0, 0)) @ scale(0.6, 1.1, 0.7)
    return glphong.Scene(
        [glphong.Object(mesh, mat, mirror), glphong.Object(mesh, mat, plain)],
        _camera(),
        _lights(),
        ambient=(0.3, 0.3, 0.3),
    )


def textured_grazing(wrap="repeat", dtype=np.uint8, mipmaps: bool = False) -> glphong.Scene:
    """A textured floor seen at a grazing angle, uv running beyond [0, 1] so that the wrap mode
    shows, and a textured sphere-cap object above it. Without mipmaps by default: bilinear
    sampling (section 10) agrees pixel by pixel; minified mip levels only on average."""
    floor = grid_mesh(16, 6.0, uv_range=(-1.3, 2.7), colors=True)
    tex = checker_texture(wrap, dtype, mipmaps)
    mat = glphong.Material(ka=0.3, kd=0.8, ks=0.3, shininess=16, texture=tex)
    obj = glphong.Object(floor, mat, rotate(-90, (1, 0, 0)))  # the plane y = 0, facing up
    cam = glphong.Camera((0.3, 0.45, 3.2), (0, 0, -1.5), (0, 1, 0), fov_y=50, width=220, height=140)
    lights = (glphong.PointLight((1, 2, 1), (0.9, 0.9, 0.9)),)
    return glphong.Scene([obj], cam, lights, ambient=(0.4, 0.4, 0.4), background=(0.1, 0.1, 0.1))


def textured_objects() -> glphong.Scene:
    """A textured sphere (uv from its longitude and latitude) and a textured tilted card."""
    base = icosphere_mesh(4)
    v = np.asarray(base.vertices)
    uv = (
        np.stack(
            [
                0.5 + np.arctan2(v[:, 0], v[:, 2]) / (2 * np.pi) * 0.999,
                0.5 + np.arcsin(np.clip(v[:, 1], -1, 1)) / np.pi,
            ],
            1,
        )
        * 2
    )
    sphere = glphong.Mesh(v, base.faces, uv=uv)
    tex = checker_texture(("mirror", "clamp"))
    a = glphong.Object(sphere, glphong.Material(ks=0.4, texture=tex), translate(-0.7, 0, 0))
    card = glphong.Object(
        grid_mesh(6, 1.6, (0.0, 1.0)),
        glphong.Material(ka=0.3, texture=pattern_texture(9, 7)),
        translate(1.0, 0.1, 0.2) @ rotate(-35, (0, 1, 0)) @ rotate(15, (1, 0, 0)),
    )
    return glphong.Scene([a, card], _camera(), _lights(), ambient=(0.3, 0.3, 0.3))


def mixed_lights() -> glphong.Scene:
    """Directional lights and attenuated point lights together."""
    base = overlapping()
    lights = (
        glphong.DirectionalLight((-1, -1, -1), (0.5, 0.45, 0.4)),
        glphong.DirectionalLight((1, 0.2, -0.3), (0.1, 0.2, 0.4)),
        glphong.PointLight((1.5, 1.5, 2), (1.5, 1.4, 1.2), attenuation=(0.5, 0.3, 0.2)),
        glphong.PointLight((-1, -1, 2.5), (0.9, 0.9, 1.2), attenuation=(1, 0, 0.4)),
    )
    return glphong.Scene(
        base.objects, base.camera, lights, ambient=(0.2, 0.2, 0.2), background=base.background
    )


def open_surface(two_sided: bool = True) -> glphong.Scene:
    """A wavy open sheet seen partly from behind, lit from the camera's side."""
    grid = grid_mesh(20, 2.4)
    v = np.asarray(grid.vertices).copy()
    v[:, 2] = 0.35 * np.sin(2.2 * v[:, 0]) * np.cos(1.5 * v[:, 1])
    sheet = glphong.Mesh(v, grid.faces)
    mat = glphong.Material(ka=0.1, kd=0.8, ks=0.5, shininess=20, color=(0.8, 0.7, 0.3), two_sided=two_sided)
    # Turned more than 90 degrees: the camera sees its back (-z) side.
    obj = glphong.Object(sheet, mat, rotate(140, (0, 1, 0)) @ rotate(20, (1, 0, 0)))
    lights = (
        glphong.PointLight((1, 2, 4), (0.9, 0.9, 0.9)),
        glphong.PointLight((-2, -1, 3), (0.3, 0.3, 0.4)),
    )
    return glphong.Scene([obj], _camera((0.4, 0.6, 4.0)), lights, ambient=(0.2, 0.2, 0.2))


def orthographic() -> glphong.Scene:
    """The overlapping objects through an orthographic camera."""
    cam = _camera(projection="orthographic", height_world=3.4)
    return overlapping(cam)


def instanced(count: int = 60, seed: int = 4) -> glphong.Scene:
    """Many placements of one small mesh, in two materials, with rotations and scales."""
    rng = np.random.default_rng(seed)
    mesh = icosphere_mesh(1)
    mats = (
        glphong.Material(color=(0.9, 0.3, 0.3), ks=0.6, shininess=20),
        glphong.Material(color=(0.3, 0.8, 0.4), ks=0.2, shininess=8),
    )
    objs = [
        glphong.Object(
            mesh,
            mats[i % 2],
            translate(*rng.uniform(-1.6, 1.6, 3))
            @ rotate(rng.uniform(0, 360), rng.normal(size=3))
            @ scale(*rng.uniform(0.12, 0.3, 3)),
        )
        for i in range(count)
    ]
    return glphong.Scene(objs, _camera(), _lights(), ambient=(0.3, 0.3, 0.3))


def far_away(offset: float, radius: float = 1.0, subdivisions: int = 3) -> glphong.Scene:
    """An icosphere of `radius` whose mesh vertices lie `offset` from the origin on every axis,
    seen from 3.2 radii away (the eye is far from the origin too), lit by lights near it."""
    centre = np.full(3, offset)
    mesh = icosphere_mesh(subdivisions, radius=radius, centre=centre)
    eye = centre + radius * np.array([0.4, 0.3, 3.2])
    cam = glphong.Camera(eye, centre, (0, 1, 0), fov_y=45, width=128, height=128)
    lights = (
        glphong.PointLight(centre + radius * np.array([2.5, 2.0, 3.0]), (0.9, 0.85, 0.8)),
        glphong.DirectionalLight((1, 0.5, -1), (0.2, 0.25, 0.4)),
    )
    mat = glphong.Material(ka=0.2, kd=0.7, ks=0.5, shininess=32, color=(0.85, 0.6, 0.4))
    return glphong.Scene(mesh, cam, lights, mat, ambient=(0.3, 0.3, 0.3))


def three_objects(width=160, height=120) -> glphong.Scene:
    """Three spheres of different materials overlapping in depth, one textured card in front."""
    scene = overlapping(
        glphong.Camera((0.6, 1.0, 5.0), (0, 0, 0), (0, 1, 0), fov_y=40, width=width, height=height)
    )
    card = glphong.Object(
        grid_mesh(6, 1.2),
        glphong.Material(ka=0.3, kd=0.8, ks=0.2, texture=pattern_texture(9, 7)),
        translate(-1.2, -0.7, 1.0) @ rotate(-25, (0, 1, 0)),
        name="card",
    )
    return dataclasses.replace(scene, objects=scene.objects + (card,))


SCENES = {
    "overlapping": overlapping,
    "scaled_mirrored": scaled_mirrored,
    "grazing_repeat": lambda: textured_grazing("repeat"),
    "grazing_clamp": lambda: textured_grazing("clamp"),
    "grazing_mirror": lambda: textured_grazing("mirror"),
    "grazing_float_mixed": lambda: textured_grazing(("mirror", "repeat"), np.float32),
    "textured_objects": textured_objects,
    "mixed_lights": mixed_lights,
    "open_two_sided": open_surface,
    "open_one_sided": lambda: open_surface(False),
    "orthographic": orthographic,
    "instanced": instanced,
}


def normal_map() -> glphong.Texture:
    """A small tangent-space normal map of slanted stripes (never the flat (0.5, 0.5, 1))."""
    y, x = np.mgrid[0:8, 0:6]
    n = np.stack([0.5 + 0.3 * np.sin(x + y), 0.5 + 0.3 * np.cos(x), np.full(x.shape, 0.9)], -1)
    return glphong.Texture((n * 255).round().astype(np.uint8))


def spot_lit_floor(size: int = 128) -> glphong.Scene:
    """A floor (z = 0, "floor") with a ball above it, lit by a point light (attenuated, with a
    range), a spot light straight down onto the ball (light 1, cone 20 and 35 degrees) and a dim
    sun; the floor carries a texture (16x12), a normal map (6x8) and an emissive map (4x5), the
    ball none. A `size` x `size` picture."""
    floor_mat = glphong.Material(
        ka=0.2,
        kd=0.8,
        ks=0.2,
        texture=pattern_texture(12, 16),
        normal_texture=normal_map(),
        emissive_texture=pattern_texture(5, 4, seed=9),
        emissive=(0.1, 0.05, 0.0),
    )
    objects = [
        glphong.Object(grid_mesh(12, size=4.0), floor_mat, name="floor"),
        glphong.Object(
            icosphere_mesh(2), glphong.Material(color=(0.9, 0.5, 0.3)), translate(0, 0, 0.8) @ scale(0.45)
        ),
    ]
    lights = (
        glphong.PointLight((-2.0, -1.0, 3.0), (0.3, 0.3, 0.3), attenuation=(1.0, 0.05, 0.0), range=40.0),
        glphong.SpotLight((0.2, 0.0, 3.0), (0, 0, -1), (0.9, 0.9, 0.9), inner_cone=20, outer_cone=35),
        glphong.DirectionalLight((0.3, 0.2, -1.0), (0.15, 0.15, 0.15)),
    )
    camera = glphong.Camera((0.0, -2.2, 4.0), (0, 0, 0), (0, 1, 0), fov_y=45, width=size, height=size)
    return glphong.Scene(objects, camera, lights, ambient=(0.1, 0.1, 0.1))
