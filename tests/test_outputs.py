"""Channels beyond colour (docs/conventions.md section 11): alpha, depth, normals and object
ids from `Renderer.render(..., outputs=...)` on every backend, the GPU against the oracle, and
both against analytic spheres."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest

import glphong
from glphong.cpu import render_cpu
from glphong.frames import CHANNELS
from glphong.transforms import translate

from support.agreement import SHADINGS
from support.analytic import icosphere_mesh
from support.objects import SCENES

ALL = tuple(CHANNELS)


def _agreement(gpu: glphong.Frame, cpu: glphong.Frame) -> dict:
    covered = (cpu.object_id >= 0) & (gpu.object_id >= 0)
    rel = np.abs(gpu.depth[covered] - cpu.depth[covered]) / np.abs(cpu.depth[covered])
    normal = np.abs(gpu.normal[covered] - cpu.normal[covered]).max(axis=1)
    return {
        "object_id": (gpu.object_id == cpu.object_id).mean(),
        "alpha": (gpu.alpha == cpu.alpha).mean(),
        "depth": (rel <= 1e-4).mean(),
        "normal": (normal <= 1e-3).mean(),
        "covered": covered.mean(),
        "color": 1 - glphong.compare(gpu.color, cpu.color).frac_over(2 / 255),
    }


@pytest.mark.parametrize("shading", SHADINGS)
@pytest.mark.parametrize(
    "name",
    ["overlapping", "scaled_mirrored", "open_two_sided", "orthographic", "instanced", "textured_objects"],
)
def test_gpu_channels_match_the_oracle(gpu_renderer, name, shading):
    scene = SCENES[name]()
    gpu = gpu_renderer.render(scene, shading, outputs=ALL)
    cpu = render_cpu(scene, shading, outputs=ALL)
    assert isinstance(gpu, glphong.Frame) and tuple(gpu) == ALL
    for channel, dtype in (
        ("color", np.float32),
        ("alpha", np.float32),
        ("depth", np.float32),
        ("normal", np.float32),
        ("object_id", np.int32),
    ):
        assert gpu[channel].dtype == cpu[channel].dtype == dtype
        assert gpu[channel].shape == cpu[channel].shape
    fig = _agreement(gpu, cpu)
    assert fig["covered"] > 0.05, fig
    assert min(fig["object_id"], fig["alpha"], fig["depth"], fig["normal"], fig["color"]) >= 0.995, fig


def test_osmesa_channels_match_the_oracle(osmesa_renderer):
    scene = SCENES["overlapping"]()
    fig = _agreement(osmesa_renderer.render(scene, outputs=ALL), render_cpu(scene, outputs=ALL))
    assert min(fig["object_id"], fig["alpha"], fig["depth"], fig["normal"], fig["color"]) >= 0.995, fig


def test_colour_alone_is_the_same_array_as_without_outputs(gpu_renderer):
    scene = SCENES["overlapping"]()
    for render in (gpu_renderer.render, lambda s, **k: glphong.render(s, backend="cpu", **k)):
        plain = render(scene)
        assert isinstance(plain, np.ndarray)
        np.testing.assert_array_equal(render(scene, outputs="color").color, plain)
        np.testing.assert_array_equal(render(scene, outputs=ALL).color, plain)
    frame = gpu_renderer.render(scene, outputs=("depth",))
    assert tuple(frame) == ("depth",)
    with pytest.raises(AttributeError, match="'normal' was not asked for"):
        _ = frame.normal


@pytest.mark.parametrize(
    "outputs",
    [
        ("depth",),
        ("object_id",),
        ("depth", "object_id"),
        ("normal",),
        ("alpha",),
        ("color", "alpha"),
        ("alpha", "normal"),
    ],
)
@pytest.mark.parametrize("dtype", [np.float32, np.uint8])
def test_a_frame_of_some_channels_equals_those_of_the_frame_of_all(gpu_renderer, outputs, dtype):
    # Only what is asked is read back (one word of the channel attachment for depth alone, no
    # colour without colour or alpha): the same values as when everything is asked for.
    scene = SCENES["overlapping"]()
    every = gpu_renderer.render(scene, outputs=ALL, dtype=dtype)
    some = gpu_renderer.render(scene, outputs=outputs, dtype=dtype)
    assert tuple(some) == outputs
    for name in outputs:
        assert some[name].dtype == every[name].dtype and some[name].shape == every[name].shape
        np.testing.assert_array_equal(some[name], every[name])
    if "color" in outputs and dtype == np.uint8:
        some.color[0, 0] = 7  # its own memory, not the renderer's read-back buffer
        again = gpu_renderer.render(scene, outputs=outputs, dtype=dtype)
        np.testing.assert_array_equal(again.color, every.color)


def test_alpha_alone_draws_without_the_channel_attachment(gpu_renderer):
    gpu = getattr(gpu_renderer, "_gpu", None)
    if gpu is None:
        pytest.skip("a GPU renderer's internals")
    scene = SCENES["overlapping"]()
    cam = scene.camera
    gpu_renderer.render(scene, outputs=("color", "alpha"))
    assert list(gpu._targets)[-1] == (cam.width, cam.height, False)
    gpu_renderer.render(scene, outputs=("color", "depth"))
    assert list(gpu._targets)[-1] == (cam.width, cam.height, True)


def test_a_frame_the_caller_holds_is_never_written_again_and_a_dropped_one_is_reused(gpu_renderer):
    """The GPU hands a frame's arrays out again only once nobody holds them (glphong.gpu.renderer
    .Recycler): a kept frame, or one channel or view kept from it, stays as it was."""
    if getattr(gpu_renderer, "_gpu", None) is None:
        pytest.skip("a GPU renderer's internals")
    scene = SCENES["overlapping"]()
    moved = glphong.Scene(
        scene.objects,
        glphong.Camera((0.3, 2.5, 4.0), (0, 0, 0), width=scene.camera.width, height=scene.camera.height),
        scene.lights,
    )
    kept = gpu_renderer.render(scene, outputs=ALL)
    copies = {name: np.array(kept[name]) for name in ALL}
    alpha_only = gpu_renderer.render(scene, outputs=ALL).alpha  # a view: it holds its base
    alpha_copy = alpha_only.copy()
    for _ in range(3):
        gpu_renderer.render(moved, outputs=ALL)  # dropped at once: its arrays go round again
    for name in ALL:
        assert np.array_equal(kept[name], copies[name]), name
    assert np.array_equal(alpha_only, alpha_copy)
    # A frame nobody holds gives its arrays to the next: same memory, new contents.
    first = gpu_renderer.render(moved, outputs=("depth",)).depth
    address = first.__array_interface__["data"][0]
    del first
    again = gpu_renderer.render(scene, outputs=("depth",)).depth
    assert again.__array_interface__["data"][0] == address
    assert np.array_equal(again, copies["depth"], equal_nan=True)


def test_outputs_are_checked_by_name(gpu_renderer):
    scene = SCENES["overlapping"]()
    with pytest.raises(glphong.InvalidValueError, match=r"^outputs: expected channel names .* got 'dpeth'"):
        gpu_renderer.render(scene, outputs=("color", "dpeth"))
    with pytest.raises(glphong.InvalidValueError, match="^outputs: "):
        glphong.render(scene, backend="cpu", outputs=())


def test_a_mode_of_ones_own_that_writes_colour_only_refuses_other_channels(tmp_path):
    (tmp_path / "plain.vert").write_text(
        "#version 330 core\nin vec3 in_position;\nuniform mat4 u_mvp;\n"
        "void main() { gl_Position = u_mvp * vec4(in_position, 1.0); }\n"
    )
    (tmp_path / "plain.frag").write_text("#version 330 core\nout vec4 f;\nvoid main() { f = vec4(1.0); }\n")
    try:
        r = glphong.Renderer("auto", shader_dir=tmp_path, cpu_fallback=False)
    except glphong.BackendUnavailable as exc:
        pytest.skip(str(exc))
    with r:
        scene = SCENES["overlapping"]()
        frame = r.render(scene, "plain", outputs=("color", "alpha"))  # colour and alpha: fine
        assert frame.alpha.max() == 1 and frame.color.max() == 1
        with pytest.raises(
            glphong.InvalidValueError, match="^outputs: shading mode 'plain' .* write_channels"
        ):
            r.render(scene, "plain", outputs=("depth",))


# -- against analytic spheres -------------------------------------------------------------------


def _rays(cam: glphong.Camera):
    """(origin (3,), unit directions (H, W, 3)) through the pixel centres (perspective)."""
    sy = 1.0 / math.tan(math.radians(cam.fov_y) / 2)
    sx = sy / cam.aspect
    j, i = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    d_cam = np.stack([(j / cam.width * 2 - 1) / sx, (1 - i / cam.height * 2) / sy, -np.ones_like(j)], -1)
    d = d_cam @ cam.view_matrix()[:3, :3]
    return np.asarray(cam.eye, float), d / np.linalg.norm(d, axis=-1, keepdims=True)


def _hit(origin, d, centre, radius):
    """(t (H, W), hit mask) of the rays against a sphere (nearest intersection)."""
    o = origin - np.asarray(centre, float)
    b = d @ o
    disc = b * b - (o @ o - radius**2)
    hit = disc >= 0
    return np.where(hit, -b - np.sqrt(np.where(hit, disc, 0)), np.inf), hit


def _sphere_scene(width=160, height=120):
    mesh = icosphere_mesh(5)
    cam = glphong.Camera((0.4, 0.3, 3.2), (0, 0, 0), (0, 1, 0), fov_y=45, width=width, height=height)
    return glphong.Scene(mesh, cam, (glphong.PointLight((2, 2, 3)),))


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_depth_and_normals_of_a_sphere_match_the_ray_cast_one(backend, gpu_renderer):
    """Depth is the distance along the viewing axis (within 1e-3 relative), normals the
    sphere's (within 0.01), on the covered pixels away from the very silhouette, where a ray
    grazes the sphere and its polygon at different points."""
    scene = _sphere_scene()
    frame = render_cpu(scene, outputs=ALL) if backend == "cpu" else gpu_renderer.render(scene, outputs=ALL)
    origin, d = _rays(scene.camera)
    t, hit = _hit(origin, d, (0, 0, 0), 1.0)
    points = origin + np.where(hit, t, 0)[..., None] * d
    want_depth = (points - origin) @ scene.camera.forward
    want_normal = points  # unit sphere at the origin
    covered = frame.object_id >= 0
    assert np.count_nonzero(covered != hit) < 0.02 * hit.sum()
    facing = hit & covered & (np.einsum("hwc,hwc->hw", want_normal, -d) > 0.25)
    rel = np.abs(frame.depth - want_depth)[facing] / want_depth[facing]
    assert rel.max() <= 1e-3, rel.max()
    assert np.abs(frame.normal - want_normal)[facing].max() <= 0.01
    np.testing.assert_allclose(np.linalg.norm(frame.normal[covered], axis=1), 1, atol=1e-4)
    assert np.all(np.isinf(frame.depth[~covered])) and np.all(frame.normal[~covered] == 0)


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_ids_of_interpenetrating_spheres_are_right_on_both_sides_of_their_intersection(backend, gpu_renderer):
    mesh = icosphere_mesh(5)
    objs = [
        glphong.Object(mesh, transform=translate(-0.45, 0, 0)),
        glphong.Object(mesh, glphong.Material(color=(0.2, 0.4, 0.9)), translate(0.45, 0.1, -0.2)),
    ]
    cam = glphong.Camera((0.3, 0.4, 3.6), (0, 0, 0), (0, 1, 0), fov_y=50, width=160, height=120)
    scene = glphong.Scene(objs, cam, (glphong.PointLight((2, 2, 3)),))
    ids = (
        render_cpu(scene, outputs="object_id")
        if backend == "cpu"
        else gpu_renderer.render(scene, outputs="object_id")
    ).object_id
    origin, d = _rays(cam)
    t0, _ = _hit(origin, d, (-0.45, 0, 0), 1.0)
    t1, _ = _hit(origin, d, (0.45, 0.1, -0.2), 1.0)
    want = np.where(np.isinf(t0) & np.isinf(t1), -1, np.where(t0 <= t1, 0, 1))
    # Where both spheres are hit with clearly different depths (0.5% of the depth: far more
    # than the polygons' deviation from the spheres), the nearer one's id, on both sides of
    # the intersection curve, and pixels right next to the curve.
    both = np.isfinite(t0) & np.isfinite(t1)
    with np.errstate(invalid="ignore"):
        margin = np.where(both, np.abs(t0 - t1) / np.minimum(t0, t1), 0)
    decided = both & (margin > 0.005)
    assert np.array_equal(ids[decided], want[decided])
    near_curve = decided & (margin < 0.03)
    assert np.count_nonzero(near_curve & (want == 0)) > 10 and np.count_nonzero(near_curve & (want == 1)) > 10
    assert set(np.unique(ids)) == {-1, 0, 1}


# -- alpha --------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_a_transparent_background_has_alpha_zero_exactly_where_nothing_is_drawn(backend, gpu_renderer):
    from PIL import Image

    base = SCENES["overlapping"]()
    scene = glphong.Scene(base.objects, base.camera, base.lights, background=None)
    assert scene.transparent
    frame = (
        render_cpu(scene, outputs=("color", "alpha", "object_id"))
        if backend == "cpu"
        else gpu_renderer.render(scene, outputs=("color", "alpha", "object_id"))
    )
    drawn = frame.object_id >= 0
    assert np.all(frame.alpha[~drawn] == 0) and np.all(frame.alpha[drawn] == 1)
    assert 0.05 < drawn.mean() < 0.95
    rgba = np.dstack([frame.color, frame.alpha])
    buf = io.BytesIO()
    Image.fromarray(np.rint(rgba * 255).astype(np.uint8), "RGBA").save(buf, "PNG")
    back = np.asarray(Image.open(io.BytesIO(buf.getvalue())))
    assert back.shape[2] == 4 and np.array_equal(back[..., 3] == 0, ~drawn)
    # An opaque background: alpha is still coverage (docs/conventions.md section 11), on both sides.
    for name in ("cpu", "gpu"):
        opaque = (
            render_cpu(base, outputs=("alpha", "object_id"))
            if name == "cpu"
            else gpu_renderer.render(base, outputs=("alpha", "object_id"))
        )
        assert np.array_equal(opaque.alpha == 1, opaque.object_id >= 0) and not np.any(opaque.alpha[~drawn])


def test_multisampled_channels_average_colour_and_alpha_but_never_ids():
    try:
        r = glphong.Renderer("auto", samples=4, cpu_fallback=False)
    except glphong.BackendUnavailable as exc:
        pytest.skip(str(exc))
    with r:
        base = SCENES["overlapping"]()
        scene = glphong.Scene(base.objects, base.camera, base.lights, background=None)
        frame = r.render(scene, outputs=ALL)
        single = render_cpu(scene, outputs=ALL)
    edge = (frame.alpha > 0) & (frame.alpha < 1)
    assert edge.sum() > 50  # the silhouette is anti-aliased in alpha
    assert set(np.unique(frame.object_id)) <= {-1, 0, 1, 2}
    assert np.array_equal(frame.object_id >= 0, np.isfinite(frame.depth))
    # Depth, normal and id come from one sample (a fraction of a pixel off the centre): inside
    # the objects, nearly everywhere the oracle's; only steep depth slopes differ more.
    inner = (single.object_id >= 0) & (frame.object_id == single.object_id) & ~edge
    assert inner.sum() > 0.9 * np.count_nonzero(single.object_id >= 0)
    rel = np.abs(frame.depth[inner] - single.depth[inner]) / single.depth[inner]
    assert np.mean(rel <= 1e-3) > 0.95


def test_the_recycler_keeps_a_bounded_number_of_arrays():
    from glphong.gpu.targets import Recycler

    pool = Recycler()
    held = [pool.empty((4, 4 + i), np.float32) for i in range(3 * Recycler.KEEP)]
    assert len(pool._kept) == Recycler.KEEP
    last = (4, 4 + 3 * Recycler.KEEP - 1)
    # An array still held is never handed out again; one dropped is.
    again = pool.empty(last, np.float32)
    assert again is not held[-1]
    address = again.ctypes.data
    del again
    assert pool.empty(last, np.float32).ctypes.data == address


def test_the_recycler_serves_a_shape_again_while_later_arrays_are_held():
    """A batch holds several frames while they are written: an older array of the shape,
    dropped, is handed out again though newer ones are held; at most PER_SHAPE are kept."""
    from glphong.gpu.targets import Recycler

    pool = Recycler()
    held = [pool.empty((8, 8), np.uint8) for _ in range(Recycler.PER_SHAPE + 3)]
    assert len({a.ctypes.data for a in held}) == len(held)  # every one held: all new
    assert len(pool._kept[((8, 8), "|u1")]) == Recycler.PER_SHAPE
    oldest_kept = held[3]  # the first three were dropped from the pool when it was full
    address = oldest_kept.ctypes.data
    del held[3], oldest_kept
    again = pool.empty((8, 8), np.uint8)
    assert again.ctypes.data == address and all(a is not again for a in held)
    view = again[..., :4]  # a view holds its base: not handed out
    del again
    assert pool.empty((8, 8), np.uint8).ctypes.data != address
    del view
