"""The GPU programs against the NumPy oracle (docs/conventions.md section 6) on scenes built here.

Every scene, every shading mode: at least 99.5% of pixels within 2/255. A failing scene writes
GPU | CPU | heat map into the `artifacts` folder.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import glphong
from glphong.cpu import rasterize, render_cpu

from support.agreement import SHADINGS, check_agreement
from support.analytic import icosphere_mesh

# -- scenes ---------------------------------------------------------------------------------------


def _lights(count: int, centre, radius: float, seed: int = 0):
    """`count` lights around `centre` at 1.5 to 3 radii, dimmer the more there are."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = np.abs(d[:, 2])  # on the camera's side, mostly
    pos = np.asarray(centre) + d * radius * rng.uniform(1.5, 3.0, size=(count, 1))
    scale = 1.2 / np.sqrt(count)
    return tuple(glphong.PointLight(p, np.clip(scale * rng.uniform(0.4, 1.0, 3), 0, None)) for p in pos)


def _bumpy_sphere(subdivisions: int, radius: float, seed: int = 1) -> glphong.Mesh:
    """An icosphere with smooth bumps and smoothly varying vertex colours."""
    base = icosphere_mesh(subdivisions)
    v = np.asarray(base.vertices)
    bump = 1 + 0.08 * np.sin(5 * v[:, 0]) * np.cos(4 * v[:, 1]) + 0.05 * np.sin(7 * v[:, 2])
    colors = np.clip(
        0.5 + 0.45 * np.stack([np.sin(3 * v[:, 0] + seed), np.cos(2 * v[:, 1]), np.sin(4 * v[:, 2])], 1), 0, 1
    )
    return glphong.Mesh(v * bump[:, None] * radius, base.faces, colors=colors)


def smooth_closed(width=240, height=180, lights=3):
    mesh = _bumpy_sphere(4, 1.0)
    cam = glphong.Camera((1.2, 0.8, 3.0), (0, 0, 0), (0, 1, 0), fov_y=40, width=width, height=height)
    mat = glphong.Material(ka=0.15, kd=0.7, ks=0.6, shininess=40)
    return glphong.Scene(
        mesh, cam, _lights(lights, (0, 0, 0), 1.0), mat, ambient=(0.3, 0.3, 0.3), background=(0.05, 0.05, 0.1)
    )


def trefoil(width=200, height=260):
    from glphong.knot import default_scene

    return default_scene(width, height)


def course_like(width=256, height=192):
    """A statue-sized object far away through a long lens, lights close to it (as h3.npy)."""
    mesh = _bumpy_sphere(4, 1300.0, seed=3)
    cam = glphong.Camera.pinhole(
        (0, 0, 15000),
        (0, 0, 0),
        (0, 1, 0),
        focal=70.0,
        sensor_width=15.0 * width / height,
        sensor_height=15.0,
        width=width,
        height=height,
    )
    lights = (
        glphong.PointLight((1500, 1200, 2500), (0.9, 0.8, 0.7)),
        glphong.PointLight((-2000, 300, 1800), (0.3, 0.4, 0.6)),
        glphong.PointLight((0, 2500, 500), (0.5, 0.5, 0.5)),
    )
    mat = glphong.Material(ka=0.2, kd=0.6, ks=0.4, shininess=20)
    return glphong.Scene(mesh, cam, lights, mat, ambient=(0.4, 0.4, 0.4), background=(1, 1, 1))


def triangle_soup(width=220, height=200, count=300, seed=5):
    """Random triangles in a cube: they overlap, interpenetrate, show back faces."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1, 1, size=(count, 1, 3))
    verts = (centres + rng.normal(scale=0.35, size=(count, 3, 3))).reshape(-1, 3)
    faces = np.arange(3 * count).reshape(-1, 3)
    colors = rng.uniform(0.2, 1.0, size=(3 * count, 3))
    mesh = glphong.Mesh(verts, faces, colors=colors)
    cam = glphong.Camera((0.5, 0.6, 4.2), (0, 0, 0), (0, 1, 0), fov_y=45, width=width, height=height)
    mat = glphong.Material(ka=0.25, kd=0.7, ks=0.3, shininess=16)
    return glphong.Scene(mesh, cam, _lights(2, (0, 0, 0), 1.5, seed), mat, ambient=(0.3, 0.3, 0.3))


def coincident_copies(seed=11, copies=120):
    """A soup whose first triangles are drawn again, exactly, in other colours: equal depths,
    where GL's LESS keeps the first one drawn."""
    base = triangle_soup(seed=seed)
    m = base.mesh
    rng = np.random.default_rng(seed)
    verts = np.concatenate([m.vertices, m.vertices[: 3 * copies]])
    faces = np.concatenate([m.faces, len(m.vertices) + np.arange(3 * copies).reshape(-1, 3)])
    colors = np.concatenate([m.colors, rng.uniform(0, 1, size=(3 * copies, 3))])
    return replace(base, mesh=glphong.Mesh(verts, faces, colors=colors))


def subpixel_triangles(width=128, height=96):
    """82k triangles on a 128 x 96 image: most cover no pixel centre, or one."""
    mesh = _bumpy_sphere(6, 1.0)
    cam = glphong.Camera((1.2, 0.8, 3.0), (0, 0, 0), (0, 1, 0), fov_y=40, width=width, height=height)
    return glphong.Scene(mesh, cam, _lights(3, (0, 0, 0), 1.0), glphong.Material(ks=0.6, shininess=40))


def near_and_border(width=256, height=160, seed=7):
    """A ground grid running from behind the camera to far ahead, and large random triangles
    around the eye: many cross the near plane (some corners behind the eye) and the border."""
    rng = np.random.default_rng(seed)
    n = 24
    g = np.linspace(-30, 30, n + 1)
    gx, gz = np.meshgrid(g, g)
    ground = np.stack([gx.ravel(), np.full(gx.size, -1.0), gz.ravel()], 1)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (i * (n + 1) + j).ravel()
    quads = np.stack([a, a + n + 1, a + n + 2, a + 1], 1)
    gfaces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    count = 40
    centres = rng.uniform([-3, -1, -8], [3, 2, 1], size=(count, 1, 3))
    big = (centres + rng.normal(scale=2.0, size=(count, 3, 3))).reshape(-1, 3)
    verts = np.concatenate([ground, big])
    faces = np.concatenate([gfaces, len(ground) + np.arange(3 * count).reshape(-1, 3)])
    colors = np.concatenate(
        [np.tile([0.6, 0.7, 0.5], (len(ground), 1)), rng.uniform(0.3, 1.0, size=(3 * count, 3))]
    )
    mesh = glphong.Mesh(verts, faces, colors=colors)
    cam = glphong.Camera(
        (0, 0.5, 0), (0, 0, -10), (0, 1, 0), fov_y=60, width=width, height=height, near=0.5, far=80.0
    )
    lights = (
        glphong.PointLight((2, 4, -3), (0.8, 0.8, 0.7)),
        glphong.PointLight((-3, 1, -6), (0.4, 0.4, 0.6)),
    )
    mat = glphong.Material(ka=0.3, kd=0.6, ks=0.4, shininess=24)
    return glphong.Scene(mesh, cam, lights, mat, ambient=(0.3, 0.3, 0.3), background=(0.1, 0.1, 0.2))


SCENES = {
    "smooth_closed": smooth_closed,
    "trefoil": trefoil,
    "course_like": course_like,
    "soup": triangle_soup,
    "soup_2": lambda: triangle_soup(180, 240, count=500, seed=21),
    "coincident": coincident_copies,
    "subpixel": subpixel_triangles,
    "near_and_border": near_and_border,
    "lights_1": lambda: smooth_closed(160, 160, lights=1),
    "lights_16": lambda: smooth_closed(200, 120, lights=16),
    "tall": lambda: smooth_closed(96, 230, lights=5),
}


@pytest.mark.parametrize("shading", SHADINGS)
@pytest.mark.parametrize("name", sorted(SCENES))
def test_gpu_matches_cpu(gpu_renderer, artifacts, name, shading):
    check_agreement(gpu_renderer, SCENES[name](), shading, artifacts, name)


@pytest.mark.parametrize("shading", ("phong", "gouraud"))
def test_course_scene(gpu_renderer, artifacts, course_path, shading):
    scene = glphong.load_scene(course_path)
    check_agreement(gpu_renderer, scene, shading, artifacts, "h3")


# -- sampling rule ------------------------------------------------------------------------------


def _screen_scene(verts_win, faces, width, height):
    """Triangles given in window pixels (x right, y down) drawn as a white unlit surface:
    the camera at the origin looks down -z at the plane z = -1 through a 90 degree view, so
    window coordinates map to world ones exactly (in float32 as in float64)."""
    verts_win = np.asarray(verts_win, float)
    x = verts_win[:, 0] / width * 2 - 1
    y = 1 - verts_win[:, 1] / height * 2
    world = np.stack([x * width / height, y, -np.ones_like(x)], 1)
    mesh = glphong.Mesh(world, faces)
    cam = glphong.Camera(
        (0, 0, 0), (0, 0, -1), (0, 1, 0), fov_y=90, width=width, height=height, near=0.5, far=2.0
    )
    mat = glphong.Material(ka=1.0, kd=0.0, ks=0.0, color=(1, 1, 1))
    return glphong.Scene(mesh, cam, (), mat, ambient=(1, 1, 1), background=(0, 0, 0))


def _grid(n_x, n_y, step, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(n_x + 1) * step, np.arange(n_y + 1) * step)
    verts = np.stack([gx.ravel(), gy.ravel()], 1).astype(float)
    inner = (gx.ravel() > 0) & (gx.ravel() < n_x * step) & (gy.ravel() > 0) & (gy.ravel() < n_y * step)
    verts[inner] += rng.uniform(-jitter, jitter, size=(inner.sum(), 2))
    i, j = np.meshgrid(np.arange(n_y), np.arange(n_x), indexing="ij")
    a = (i * (n_x + 1) + j).ravel()
    quads = np.stack([a, a + 1, a + n_x + 2, a + n_x + 1], 1)
    flip = rng.random(len(a)) < 0.5  # both diagonals, both windings
    tri1 = np.where(flip[:, None], quads[:, [0, 1, 2]], quads[:, [1, 2, 3]])
    tri2 = np.where(flip[:, None], quads[:, [0, 3, 2]], quads[:, [1, 0, 3]])
    return verts, np.concatenate([tri1, tri2])


@pytest.mark.parametrize("jitter", [0.0, 1.7])
def test_fill_rule_covers_each_pixel_once(jitter):
    """A triangulated grid tiles its rectangle: every pixel centre inside is drawn exactly
    once, none twice, none missed, whether edges run through pixel centres or not."""
    width, height = 64, 48
    verts, faces = _grid(8, 6, 5.0, jitter, seed=3)
    verts = verts + [8.5, 6.5]  # corners on pixel centres: edges through rows of centres
    screen = np.concatenate([verts[faces], np.full((len(faces), 3, 1), 0.5)], axis=2)
    count = np.zeros(width * height, int)
    for frags in rasterize(screen, width, height):
        count += np.bincount(frags.rows * width + frags.cols, minlength=width * height)
        assert np.allclose(frags.bary.sum(1), 1) and (frags.bary >= -1e-12).all()
    count = count.reshape(height, width)
    cols, rows = np.arange(width) + 0.5, np.arange(height) + 0.5
    # The rectangle [8.5, 48.5] x [6.5, 36.5]: its left and top (in the picture) edges own
    # their centres, its right and bottom edges do not.
    want = (cols[None, :] >= 8.5) & (cols[None, :] < 48.5) & (rows[:, None] >= 6.5) & (rows[:, None] < 36.5)
    assert count.max() == 1, "a pixel was drawn twice"
    np.testing.assert_array_equal(count == 1, want)


@pytest.mark.parametrize("jitter", [0.0, 1.7])
def test_fill_rule_matches_gpu(gpu_renderer, jitter):
    """Coverage of triangles whose edges run exactly through pixel centres (horizontal,
    vertical, diagonal, both windings) is identical on the GPU and in the oracle."""
    width, height = 64, 48
    verts, faces = _grid(8, 6, 5.0, jitter, seed=4)
    verts = verts + [8.5, 6.5]
    # A few loose triangles with horizontal edges above and below their interiors.
    extra = np.array([[52.5, 2.5], [60.5, 2.5], [56.5, 10.5], [52.5, 20.5], [60.5, 20.5], [56.5, 12.5]])
    faces = np.concatenate([faces, len(verts) + np.array([[0, 1, 2], [3, 5, 4]])])
    verts = np.concatenate([verts, extra])
    scene = _screen_scene(verts, faces, width, height)
    gpu = gpu_renderer.render(scene, "phong")[..., 0] > 0.5
    cpu = render_cpu(scene, "phong")[..., 0] > 0.5
    np.testing.assert_array_equal(cpu, gpu)
    assert 1000 < cpu.sum() < width * height
