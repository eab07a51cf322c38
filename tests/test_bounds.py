"""The one bounds rule (glphong.bounds): the vertices faces use, transformed exactly, read alike by
render's framing, batch views, clip ranges, the GPU's frame plan and the tweak page."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import glphong
import glphong.bounds
import glphong.transforms
from glphong import batch
from glphong.framing import default_camera, framing_sphere


def _with_stray_vertex(far: float = 1e4) -> glphong.Mesh:
    """A unit square of two triangles, and one vertex no face uses, far away."""
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [far, far, far]], float)
    return glphong.Mesh(v, np.array([[0, 1, 2], [0, 2, 3]]))


def _coverage(scene: glphong.Scene) -> float:
    frame = glphong.render(scene, backend="cpu", outputs=("alpha",))
    return float(frame.alpha.mean())


def test_a_stray_vertex_is_not_framed_by_render_or_by_a_batch_view():
    mesh = _with_stray_vertex()
    assert np.allclose(mesh.bounds, [[-1, -1, 0], [1, 1, 0]])
    assert np.allclose(mesh.bounding_sphere()[0], 0) and mesh.bounding_sphere()[1] == pytest.approx(2**0.5)
    obj = glphong.Object(mesh)
    render_cam = default_camera(mesh, 64, 64)
    view_cam = batch.orbit(1, elevation=0)[0].camera(glphong.Scene([obj], render_cam), 64, 64)
    for cam in (render_cam, view_cam):
        # The square fills a good part of the picture from either camera (it used to be a dot in a
        # batch view, framed around the stray vertex).
        assert _coverage(glphong.Scene([obj], cam)) > 0.2


def test_world_boxes_are_exact_under_rotation_not_the_box_of_a_box():
    # A thin rod along x, turned 45 degrees about z: its world box is the rod's, not the turned box's.
    rod = glphong.Mesh(np.array([[-1, 0, 0], [1, 0, 0], [1, 0.001, 0]], float), np.array([[0, 1, 2]]))
    turn = glphong.transforms.rotate(45, (0, 0, 1))
    obj = glphong.Object(rod, transform=turn)
    world = rod.vertices @ turn[:3, :3].T
    np.testing.assert_allclose(obj.world_bounds(), [world.min(0), world.max(0)], atol=1e-12)


def test_scene_plan_framing_and_views_read_one_sphere():
    rng = np.random.default_rng(1)
    mesh = _with_stray_vertex()
    objects = [
        glphong.Object(
            mesh,
            transform=glphong.transforms.translate(rng.uniform(-5, 5, 3))
            @ glphong.transforms.rotate(a, (0, 1, 0)),
        )
        for a in (0, 30, 60, 90)
    ]
    scene = glphong.Scene(objects, glphong.Camera((0, 0, 30), (0, 0, 0)))
    centre, radius = scene.bounding_sphere()
    assert framing_sphere(scene)[0] == pytest.approx(centre) and framing_sphere(scene)[1] == radius
    from glphong.plan import ObjectPlan

    plan = ObjectPlan(scene.objects)
    np.testing.assert_allclose(plan.centre, centre)
    assert plan.radius == pytest.approx(radius)
    boxes = [o.world_bounds() for o in objects]
    assert radius < 20  # the stray vertices at 1e4 count nowhere
    assert np.allclose(scene.bounds(), [np.min([b[0] for b in boxes], 0), np.max([b[1] for b in boxes], 0)])


def test_a_tiny_model_frames_alike_in_render_and_in_a_batch():
    # 1e-8 across: the floor of the radius is relative to the model's place, not 1e-6 absolute.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float) * 1e-8 + 5e-8
    mesh = glphong.Mesh(v, np.array([[0, 1, 2]]))
    cam = default_camera(mesh, 48, 48)
    view_cam = batch.orbit(1, elevation=20)[0].camera(glphong.Scene([glphong.Object(mesh)], cam), 48, 48)
    obj = glphong.Object(mesh, glphong.Material(two_sided=True))
    a, b = _coverage(glphong.Scene([obj], cam)), _coverage(glphong.Scene([obj], view_cam))
    assert a > 0.02 and b > 0.02


def test_a_new_camera_reuses_every_object_box():
    mesh = glphong.Mesh(np.random.default_rng(0).normal(size=(300, 3)), np.arange(300).reshape(100, 3))
    objects = [glphong.Object(mesh, transform=glphong.transforms.translate((k, 0, 0))) for k in range(50)]
    scene = glphong.Scene(objects, glphong.Camera((0, 0, 80), (25, 0, 0)))
    first = scene.bounds()
    calls = []
    original = glphong.bounds.world_boxes
    glphong.bounds.world_boxes = lambda *a: calls.append(a) or original(*a)
    try:
        moved = dataclasses.replace(scene, camera=glphong.Camera((0, 30, 80), (25, 0, 0)))
        np.testing.assert_array_equal(moved.bounds(), first)
    finally:
        glphong.bounds.world_boxes = original
    assert calls == []
