"""The GPU renderer's frame plan and caches: the object side
reused across camera moves, programs varied by feature and never by value, caches bounded and
holding no scene, the empty-frame check from an occlusion query."""

from __future__ import annotations

import dataclasses
import gc
import resource
import warnings
import weakref

import moderngl
import numpy as np
import pytest

import glphong
from glphong.compare import compare

from support.analytic import icosphere_mesh, sphere_scene


@pytest.fixture
def renderer():
    r = glphong.Renderer("auto")
    if r.backend == "cpu":
        pytest.skip("no OpenGL backend")
    yield r
    r.close()


def test_a_camera_move_reuses_the_object_side_of_the_plan(renderer, monkeypatch):
    scene = sphere_scene(3, width=64, height=48)
    renderer.render(scene)
    gpu = renderer._gpu
    (plan,) = gpu._plans.values()
    made = []
    monkeypatch.setattr(
        "glphong.gpu.renderer.ObjectPlan", lambda objects: made.append(objects) or pytest.fail("rebuilt")
    )
    for k in range(5):
        eye = np.array([np.sin(k / 3), 0.3, np.cos(k / 3)]) * 3.2
        moved = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=eye))
        image = renderer.render(moved)
        assert compare(image, glphong.render(moved, backend="cpu")).frac_over(2 / 255) <= 0.005
    assert list(gpu._plans.values()) == [plan] and not made


def test_programs_vary_by_feature_not_by_value_and_every_cache_is_bounded(renderer):
    """Issue 20 item 5: 300 frames of new meshes, each with another shininess, compile a
    handful of programs (one per shading mode and feature set) and keep bounded caches."""
    from glphong.gpu.renderer import PLAN_CACHE_SIZE

    gpu = renderer._gpu
    rng = np.random.default_rng(5)
    base = sphere_scene(1, width=40, height=32)
    counts = []
    rss = []
    for i in range(300):
        mesh = icosphere_mesh(1 + i % 2)
        mesh = glphong.Mesh(mesh.vertices * (1 + 0.001 * i), mesh.faces)  # a new mesh every frame
        # Whole numbers (a program each, before) and fractions in turn.
        n = float(rng.integers(0, 200)) if i % 2 else float(rng.uniform(0, 200))
        material = glphong.Material(ks=0.8, shininess=n)
        scene = glphong.Scene(mesh, base.camera, base.lights, material)
        renderer.render(scene, ("phong", "gouraud", "flat")[i % 3])
        counts.append(gpu.object_count())
        if i in (100, 299):
            gc.collect()
            rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    assert max(c["programs"] for c in counts) == 3  # one per mode: shininess is a uniform
    assert max(c["plans"] for c in counts) <= PLAN_CACHE_SIZE
    assert counts[-1]["meshes"] <= 2  # the dead meshes' buffers were released as they died
    assert max(c["vertex_arrays"] for c in counts) <= 2 * 3
    assert rss[1] - rss[0] < 40, f"peak resident memory grew {rss[1] - rss[0]:.1f} MB over 200 frames"


def test_a_renderer_holds_no_scene_object_or_mesh_it_drew(renderer):
    scene = sphere_scene(2, width=32, height=32)
    moved = dataclasses.replace(
        scene, camera=dataclasses.replace(scene.camera, eye=np.array([0.0, 1.0, 3.0]))
    )
    for s in (scene, moved, scene):
        renderer.render(s, outputs=("color", "depth"))
    refs = [weakref.ref(x) for x in (scene, moved, scene.objects[0], scene.mesh, scene.material)]
    del scene, moved, s
    gc.collect()
    assert [r() for r in refs] == [None] * len(refs)
    renderer.render(sphere_scene(1, width=32, height=32))  # releases what died at its end
    assert renderer._gpu.object_count()["meshes"] == 1 and len(renderer._gpu._plans) == 1


def test_uniforms_are_written_only_when_they_change(renderer, monkeypatch):
    scene = sphere_scene(2, width=32, height=32)
    renderer.render(scene)
    writes = []
    original_write = moderngl.Uniform.write

    def counting_write(self, data):  # Uniform.value's setter packs and writes through it too
        writes.append(self.name)
        return original_write(self, data)

    monkeypatch.setattr(moderngl.Uniform, "write", counting_write)
    renderer.render(scene)
    renderer.render(dataclasses.replace(scene))  # a new Scene of the same content
    assert writes == []
    moved = dataclasses.replace(
        scene, camera=dataclasses.replace(scene.camera, eye=np.array([0.0, 1.0, 3.0]))
    )
    renderer.render(moved)
    # The view, and the lights relative to the new eye; not the intensities nor the material.
    assert set(writes) <= {"u_view_projection", "u_light_pos", "u_view_dir"}
    assert {"u_view_projection", "u_light_pos"} <= set(writes)
    writes.clear()
    shinier = dataclasses.replace(moved, material=dataclasses.replace(moved.material, shininess=3.0))
    renderer.render(shinier)
    assert writes == ["u_shininess"]


def test_an_empty_frame_is_told_by_the_occlusion_query_not_by_its_pixels(renderer):
    scene = sphere_scene(2, width=32, height=32)
    away = dataclasses.replace(
        scene, camera=dataclasses.replace(scene.camera, target=2 * np.asarray(scene.camera.eye))
    )
    with pytest.warns(glphong.EmptyImageWarning, match="nothing was drawn"):
        renderer.render(away)
    # Covered pixels that are exactly the background colour: something was drawn.
    black = dataclasses.replace(scene, lights=(), ambient=(0, 0, 0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", glphong.EmptyImageWarning)
        image = renderer.render(black)
    assert not image.any()


def test_the_cpu_tells_an_empty_frame_by_coverage_as_the_gpu_does():
    scene = sphere_scene(2, width=24, height=24)
    black = dataclasses.replace(scene, lights=(), ambient=(0, 0, 0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", glphong.EmptyImageWarning)
        assert not glphong.render(black, backend="cpu").any()
    away = dataclasses.replace(
        scene, camera=dataclasses.replace(scene.camera, target=2 * np.asarray(scene.camera.eye))
    )
    with pytest.warns(glphong.EmptyImageWarning, match="no surface covers one"):
        glphong.render(away, backend="cpu")
    with pytest.warns(glphong.EmptyImageWarning):
        glphong.render(away, backend="cpu", outputs=("color", "alpha"))


def test_the_front_to_back_order_is_kept_while_the_eye_turns_little(renderer):
    scene = sphere_scene(3, width=48, height=48)
    renderer.render(scene)
    (buffers,) = renderer._gpu._meshes.values()
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    sorts = []
    for k in range(1, 13):  # 1.5 degrees a view, about the scene's up axis
        a = np.radians(1.5 * k)
        turned = np.array(
            [eye[0] * np.cos(a) + eye[2] * np.sin(a), eye[1], eye[2] * np.cos(a) - eye[0] * np.sin(a)]
        )
        last = buffers._sorted_for
        renderer.render(dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=turned)))
        sorts.append(buffers._sorted_for is not last)
    assert 2 <= sum(sorts) <= 4  # every fourth view or so, not every view
    last = buffers._sorted_for
    renderer.render(dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=-eye)))
    assert buffers._sorted_for is not last  # a large move sorts again at once
    eye_local, linear = buffers._sorted_for
    d = (buffers._centroids - eye_local.astype("f4")) @ np.asarray(linear, "f4").T
    with renderer._gpu.gl.current():
        drawn = np.frombuffer(buffers.index.read(), np.uint32).reshape(-1, 3)
    order = [np.flatnonzero((buffers.faces == f).all(axis=1))[0] for f in drawn]
    d2 = np.einsum("ij,ij->i", d, d)
    step = np.ptp(d2) / 65535  # the order's resolution (resources.nearest_first)
    assert np.all(np.diff(d2[order]) >= -step)  # nearest first
    assert not np.all(np.diff(d2) >= -step)  # which the mesh's own order is not


@pytest.mark.parametrize("kind", ["identity", "turned and scaled", "stretched"])
def test_the_sort_keys_order_triangles_by_their_world_distance(renderer, kind):
    """`MeshBuffers._distances`: under a rotation times a uniform scale the keys are the
    mesh-space |c|^2 - 2 c.e (their order the world distances' order, a constant apart), under
    any other linear part the world distances themselves."""
    from glphong.transforms import rotate

    scene = sphere_scene(3, width=48, height=48)
    renderer.render(scene)
    (buffers,) = renderer._gpu._meshes.values()
    linear = {
        "identity": np.eye(3),
        "turned and scaled": 2.5 * rotate(37.0, (1, 2, 3))[:3, :3],
        "stretched": np.diag([1.0, 3.0, 0.5]) @ rotate(20.0, (0, 1, 0))[:3, :3],
    }[kind]
    eye = np.array([0.3, -2.0, 4.0])
    keys = buffers._distances(eye, linear)
    centroids = buffers.local[buffers.faces].mean(axis=1).astype(np.float64)
    world = np.einsum("ij,ij->i", (centroids - eye) @ linear.T, (centroids - eye) @ linear.T)
    order = np.argsort(keys, kind="stable")
    assert np.all(np.diff(world[order]) >= -1e-5 * np.ptp(world))  # nearest first in the world


def test_nearest_first_is_a_stable_order_to_a_65535th_of_the_range():
    from glphong.gpu.resources import nearest_first

    rng = np.random.default_rng(3)
    d = rng.uniform(2.0, 9.0, 5000)
    d[100:110] = d[7]  # coincident triangles: kept in the mesh's order
    order = nearest_first(d)
    assert sorted(order.tolist()) == list(range(5000))
    assert np.all(np.diff(d[order]) >= -np.ptp(d) / 65535)
    ties = [k for k in order if d[k] == d[7]]
    assert ties == sorted(ties)
    assert nearest_first(np.full(4, 2.5)).tolist() == [0, 1, 2, 3]
    assert nearest_first(np.empty(0)).tolist() == []


def test_buffers_a_frame_drew_from_get_new_storage_before_they_are_written(renderer, monkeypatch):
    """On llvmpipe a write into the storage the last frame drew from waits about 2 ms; an
    orbit rewrites the instance data every view and the triangle order every few."""
    scene = sphere_scene(3, width=48, height=48)
    renderer.render(scene)
    calls = []
    for name in ("orphan", "write"):
        original = getattr(moderngl.Buffer, name)

        def recording(self, *args, _name=name, _original=original, **kwargs):
            calls.append((_name, id(self)))
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(moderngl.Buffer, name, recording)
    moved = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=-scene.camera.eye))
    renderer.render(moved)
    writes = [k for k, (name, _) in enumerate(calls) if name == "write"]
    assert len(writes) == 2  # the instance data, the index buffer re-sorted
    for k in writes:
        assert k > 0 and calls[k - 1] == ("orphan", calls[k][1])


def test_the_same_scene_drawn_again_reuses_its_camera_side_and_keeps_no_scene(renderer):
    import gc
    import weakref

    scene = sphere_scene(2, width=32, height=32)
    first = renderer.render(scene)
    view = renderer._gpu._last_view[2]
    assert np.array_equal(renderer.render(scene), first)
    assert renderer._gpu._last_view[2] is view  # not made again
    other = dataclasses.replace(scene, camera=scene.camera)
    assert np.array_equal(renderer.render(other), first)
    assert renderer._gpu._last_view[2] is not view  # another Scene: its own
    gone = weakref.ref(other)
    del other
    gc.collect()
    assert gone() is None  # what is kept holds no scene
