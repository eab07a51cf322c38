"""The NumPy oracle on its own: against the analytic sphere, and stage by stage against
geometry worked out by hand (perspective-correct weights, clipping, depth, batching)."""

from __future__ import annotations

import io
import sys

import numpy as np
import pytest

import glphong
from glphong.cpu import DepthBuffer, clip_triangles, rasterize, render_cpu, resolve_depth, transform, viewport
from glphong.cpu import render as cpu_render

from support.analytic import raycast_sphere, sphere_scene


def _unlit(mesh, camera, background=(0, 0, 0)):
    """A scene whose picture is the interpolated vertex colour itself (ka = Ia = 1, no lights)."""
    mat = glphong.Material(ka=1.0, kd=0.0, ks=0.0)
    return glphong.Scene(mesh, camera, (), mat, ambient=(1, 1, 1), background=background)


# -- against the analytic sphere ----------------------------------------------------------------


@pytest.mark.parametrize("shading", ["phong", "gouraud"])
def test_sphere_psnr(shading):
    scene = sphere_scene(4)
    ref, hit = raycast_sphere(scene, (0, 0, 0), 1.0)
    img = render_cpu(scene, shading)
    covered = np.any(img != 0, axis=2)
    diff = glphong.compare(img, ref, mask=hit & covered)
    assert diff.psnr >= 40.0, diff.summary()
    # The polygon's silhouette lies inside the sphere's: only a thin ring differs.
    assert np.count_nonzero(hit != covered) < 0.01 * hit.sum()


def test_sphere_converges_with_tessellation():
    psnr = []
    for subdivisions in (2, 3, 4):
        scene = sphere_scene(subdivisions, width=128, height=128)
        ref, hit = raycast_sphere(scene, (0, 0, 0), 1.0)
        img = render_cpu(scene, "phong")
        psnr.append(glphong.compare(img, ref, mask=hit & np.any(img != 0, axis=2)).psnr)
    assert psnr[0] < psnr[1] < psnr[2], psnr


# -- image conventions --------------------------------------------------------------------------


def test_image_type_orientation_and_background():
    """Float32 in [0, 1], height x width, row 0 on top, x to the right, background elsewhere:
    a red triangle up and to the right of the view centre lands top right."""
    mesh = glphong.Mesh([[0.2, 0.2, 0], [0.9, 0.2, 0], [0.5, 0.8, 0]], [[0, 1, 2]], colors=[[1, 0, 0]] * 3)
    cam = glphong.Camera((0, 0, 3), (0, 0, 0), fov_y=40, width=90, height=60)
    img = render_cpu(_unlit(mesh, cam, background=(0, 0, 0.5)), "phong")
    assert img.shape == (60, 90, 3) and img.dtype == np.float32
    red = img[..., 0] > 0.5
    rows, cols = np.nonzero(red)
    assert rows.max() < 30 and cols.min() >= 45
    np.testing.assert_allclose(img[~red], [[0, 0, 0.5]] * np.count_nonzero(~red), atol=1e-7)
    np.testing.assert_allclose(img[red], [[1, 0, 0]] * np.count_nonzero(red), atol=1e-6)


def test_perspective_correct_interpolation():
    """A tilted quad whose colour is linear in world position: every pixel shows the colour
    of the world point its centre ray hits (screen-affine weights would miss by ~0.1)."""
    corners = np.array([[-2.0, -1.0, 1.0], [2.0, -1.0, 1.0], [2.0, 1.0, -6.0], [-2.0, 1.0, -6.0]])

    def color(p):
        return np.stack([(p[..., 0] + 2) / 4, (p[..., 2] + 6) / 7, (p[..., 1] + 1) / 2], -1)

    mesh = glphong.Mesh(corners, [[0, 1, 2], [0, 2, 3]], colors=color(corners))
    cam = glphong.Camera((0, 0, 3), (0, 0, 0), fov_y=60, width=80, height=64, near=0.5, far=20)
    img = render_cpu(_unlit(mesh, cam), "gouraud").astype(np.float64)
    # The corners are snapped to 1/256 pixel, as on the GPU: that moves colours by < 1e-3.
    # Ray through each pixel centre, intersected with the quad's plane.
    j, i = np.meshgrid(np.arange(80) + 0.5, np.arange(64) + 0.5)
    t = np.tan(np.radians(30))
    d = np.stack([(j / 80 * 2 - 1) * t * 80 / 64, (1 - i / 64 * 2) * t, -np.ones_like(j)], -1)
    normal = np.cross(corners[1] - corners[0], corners[3] - corners[0])
    s = ((corners[0] - cam.eye) @ normal) / (d @ normal)
    hit = cam.eye + s[..., None] * d
    inside = (np.abs(hit[..., 0]) < 1.98) & (hit[..., 2] > -5.9) & (hit[..., 2] < 0.9)
    assert inside.sum() > 1000
    np.testing.assert_allclose(img[inside], color(hit)[inside], atol=1e-3)


def test_near_plane_clipping_keeps_the_visible_part():
    """A triangle with a corner behind the eye is clipped, not dropped: it draws exactly
    what the same triangle cut at the near plane in world space draws."""
    tri = np.array([[-1.5, -1.0, -2.0], [1.5, -0.8, -2.5], [0.1, 0.6, 1.0]])  # corner 2 behind
    colors = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    near = 0.1
    cam = glphong.Camera((0, 0, 0), (0, 0, -1), fov_y=70, width=96, height=72, near=near, far=10)
    whole = render_cpu(_unlit(glphong.Mesh(tri, [[0, 1, 2]], colors=colors), cam), "phong")
    # Cut by hand at z = -near: edges 0-2 and 1-2 cross it.
    t02 = (-near - tri[0, 2]) / (tri[2, 2] - tri[0, 2])
    t12 = (-near - tri[1, 2]) / (tri[2, 2] - tri[1, 2])
    a, b = tri[0] + t02 * (tri[2] - tri[0]), tri[1] + t12 * (tri[2] - tri[1])
    ca, cb = colors[0] + t02 * (colors[2] - colors[0]), colors[1] + t12 * (colors[2] - colors[1])
    quad = glphong.Mesh(
        np.stack([tri[0], tri[1], b, a]) * [1, 1, 1.0000001],  # just inside
        [[0, 1, 2], [0, 2, 3]],
        colors=np.stack([colors[0], colors[1], cb, ca]),
    )
    cut = render_cpu(_unlit(quad, cam), "phong")
    covered = np.any(whole > 0, axis=2)
    assert covered.mean() > 0.3
    diff = glphong.compare(whole, cut)
    assert diff.frac_over(1e-4) < 0.002 and diff.mean_abs < 1e-4, diff.summary()


def test_clip_triangles_pieces():
    """Stage check: inside triangles pass untouched, outside ones go, crossing ones become
    pieces whose corners lie in the clip volume and map back to their parent."""
    cam = glphong.Camera((0, 0, 0), (0, 0, -1), fov_y=60, width=64, height=64, near=1, far=10)
    verts = np.array(
        [
            [0, 0, -3],
            [1, 0, -3],
            [0, 1, -3],  # inside
            [0, 0, 5],
            [1, 0, 5],
            [0, 1, 5],  # behind the eye
            [0, 0, -3],
            [1, 0, -3],
            [0, 0.5, 2.0],
        ]
    )  # crosses near
    scene = _unlit(glphong.Mesh(verts, np.arange(9).reshape(3, 3)), cam)
    clip = transform(verts, scene.mvp())[np.arange(9).reshape(3, 3)]
    pieces = clip_triangles(clip)
    assert list(np.unique(pieces.parent)) == [0, 2]
    assert (np.diff(pieces.parent) >= 0).all()
    z, w = pieces.clip[..., 2], pieces.clip[..., 3]
    assert (z >= -w - 1e-9).all() and (z <= w + 1e-9).all() and (w > 0).all()
    # Each piece corner is its parent's corners blended by `corners`.
    rebuilt = np.einsum("tkj,tjc->tkc", pieces.corners, clip[pieces.parent])
    np.testing.assert_allclose(rebuilt, pieces.clip, atol=1e-12)


def test_depth_buffer_keeps_the_nearest_surface():
    """Two interpenetrating planes: each pixel shows the plane its ray meets first."""
    # Plane A: z = -4 + 0.5 x (red); plane B: z = -4 - 0.5 x (green). They cross at x = 0.
    s = 3.0
    va = np.array(
        [[-s, -s, -4 - 0.5 * s], [s, -s, -4 + 0.5 * s], [s, s, -4 + 0.5 * s], [-s, s, -4 - 0.5 * s]]
    )
    vb = va.copy()
    vb[:, 2] = -4 - 0.5 * vb[:, 0]
    verts = np.concatenate([va, vb])
    faces = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]
    colors = [[1, 0, 0]] * 4 + [[0, 1, 0]] * 4
    cam = glphong.Camera((0, 0, 0), (0, 0, -1), fov_y=50, width=64, height=48, near=1, far=10)
    img = render_cpu(_unlit(glphong.Mesh(verts, faces, colors=colors), cam), "phong")
    # Right of the centre (x > 0) A is nearer the eye (its z is above -4); left of it, B.
    cols = np.arange(64) + 0.5
    left, right = cols < 31, cols > 33
    assert (img[:, right, 0] > 0.99).all() and (img[:, right, 1] < 0.01).all()
    assert (img[:, left, 1] > 0.99).all() and (img[:, left, 0] < 0.01).all()


def test_equal_depth_goes_to_the_first_triangle():
    """GL's LESS in draw order: of two coincident triangles the first one drawn stays,
    whichever batch each lands in."""
    tri = np.array([[-1.0, -1.0, -3.0], [1.0, -1.0, -3.0], [0.0, 1.0, -3.0]])
    mesh = glphong.Mesh(
        np.concatenate([tri, tri]), [[0, 1, 2], [3, 4, 5]], colors=[[0, 0, 1]] * 3 + [[1, 1, 0]] * 3
    )
    cam = glphong.Camera((0, 0, 0), (0, 0, -1), fov_y=60, width=40, height=40, near=1, far=10)
    scene = _unlit(mesh, cam)
    img = render_cpu(scene, "phong")
    assert np.any(img[..., 2] > 0.99) and not np.any(img[..., 0] > 0.01)
    pieces = clip_triangles(transform(mesh.vertices, scene.mvp())[mesh.faces])
    screen, inv_w = viewport(pieces.clip, 40, 40)
    small = resolve_depth(rasterize(screen, 40, 40, inv_w, batch_size=50), 40, 40)
    assert set(np.unique(small.tri[small.tri >= 0])) == {0}


def test_batching_does_not_change_the_result():
    """Small batches give the same fragments and the same depth resolve as one big batch,
    and no batch holds more than its budget (or one row)."""
    rng = np.random.default_rng(2)
    screen = np.concatenate(
        [rng.uniform(-10, 110, size=(200, 3, 2)), rng.uniform(0, 1, size=(200, 3, 1))], axis=2
    )
    inv_w = rng.uniform(0.5, 2, size=(200, 3))
    big = list(rasterize(screen, 100, 80, inv_w))
    small = list(rasterize(screen, 100, 80, inv_w, batch_size=500))
    assert len(small) > 10 * len(big)
    assert max(len(f.tri) for f in small) <= 500
    for field in ("tri", "rows", "cols", "bary", "depth"):
        np.testing.assert_array_equal(
            np.concatenate([getattr(f, field) for f in big]),
            np.concatenate([getattr(f, field) for f in small]),
        )
    a = resolve_depth(iter(big), 100, 80)
    b = DepthBuffer(100, 80)
    for f in small:
        b.resolve(f)
    np.testing.assert_array_equal(a.tri, b.tri)
    np.testing.assert_array_equal(a.depth, b.depth)
    # Fragments respect the sampling rule: weights sum to one, inside the triangle.
    frag = big[0]
    assert np.allclose(frag.bary.sum(1), 1) and (frag.bary > -1e-9).all()
    assert (frag.rows >= 0).all() and (frag.rows < 80).all() and (frag.cols < 100).all()


def test_flat_drops_zero_area_faces():
    mesh = glphong.Mesh([[-1, -1, 0], [1, -1, 0], [0, 1, 0], [2, 2, 0]], [[0, 1, 2], [3, 3, 3], [0, 1, 1]])
    cam = glphong.Camera((0, 0, 4), (0, 0, 0), width=48, height=40)
    scene = glphong.Scene(mesh, cam, (glphong.PointLight((1, 1, 3)),))
    for shading in ("flat", "phong", "gouraud"):
        img = render_cpu(scene, shading)
        assert np.isfinite(img).all() and 0.1 < np.any(img > 0, axis=2).mean() < 0.9


def test_shading_modes_differ_where_they_should():
    """Flat shows facets, Gouraud and Phong are smooth: on a coarse sphere flat differs from
    Phong far more than Gouraud does, and Phong is closest to the analytic sphere."""
    scene = sphere_scene(2, width=128, height=128)
    ref, hit = raycast_sphere(scene, (0, 0, 0), 1.0)
    imgs = {s: render_cpu(scene, s) for s in ("phong", "gouraud", "flat")}
    mask = hit & np.any(imgs["phong"] != 0, axis=2)
    err = {s: glphong.compare(img, ref, mask=mask).psnr for s, img in imgs.items()}
    assert err["phong"] > err["gouraud"] > err["flat"], err


def test_unknown_shading_is_refused_by_name():
    scene = sphere_scene(1, width=16, height=16)
    with pytest.raises(glphong.InvalidValueError, match=r"^shading: expected one of .*'bogus'"):
        render_cpu(scene, "bogus")


# -- progress bar -------------------------------------------------------------------------------


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_only_on_a_terminal(monkeypatch):
    scene = sphere_scene(2, width=64, height=64)
    monkeypatch.setattr(cpu_render, "PROGRESS_DELAY_S", 0.0)
    pipe = io.StringIO()
    monkeypatch.setattr(sys, "stderr", pipe)
    render_cpu(scene, "phong")
    assert pipe.getvalue() == ""
    tty = _Terminal()
    monkeypatch.setattr(sys, "stderr", tty)
    render_cpu(scene, "phong")
    assert "glphong cpu" in tty.getvalue()


def test_render_cpu_itself_refuses_a_frame_too_large_for_memory():
    import glphong
    from glphong.cpu import render_cpu

    mesh = glphong.Mesh([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    scene = glphong.Scene(mesh, glphong.Camera((0, 0, 3), (0, 0, 0), width=10000, height=9000))
    with pytest.raises(glphong.InvalidValueError, match="width, height: the CPU renderer draws at most"):
        render_cpu(scene)
