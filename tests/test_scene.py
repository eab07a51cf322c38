"""The scene model: vertex normals, and clear errors for bad input (issue 2)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import glphong

TRI_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
TRI_F = np.array([[0, 1, 2]])


def cam(**kw):
    args = dict(eye=(0, 0, 3), target=(0, 0, 0), up=(0, 1, 0))
    args.update(kw)
    return glphong.Camera(**args)


def test_vertex_normals_of_a_cube_point_along_the_diagonals():
    import trimesh

    box = trimesh.creation.box()
    n = glphong.vertex_normals(box.vertices, box.faces)
    expected = np.sign(box.vertices) / np.sqrt(3)
    # Area-weighted: each corner touches three faces with equal area of incident triangles...
    # trimesh's box splits each face in two, so a corner touches 1 or 2 triangles per face:
    # the sum still points outward into the corner's octant.
    assert np.all(np.sign(n) == np.sign(box.vertices))
    assert np.allclose(np.linalg.norm(n, axis=1), 1)
    assert np.min(np.einsum("ij,ij->i", n, expected)) > 0.8


def test_vertex_normals_are_area_weighted_and_defined_everywhere():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0], [5, 5, 5], [0, -1, 0]], float)
    # face 0 in the xy plane (normal +z, area 0.5); face 1 tilted, larger; face 2 degenerate.
    f = np.array([[0, 1, 2], [0, 5, 1], [0, 3, 0]])
    v[5] = [0, -2, 2]
    n = glphong.vertex_normals(v, f)
    fn0 = np.cross(v[1] - v[0], v[2] - v[0])
    fn1 = np.cross(v[5] - v[0], v[1] - v[0])
    expected = (fn0 + fn1) / np.linalg.norm(fn0 + fn1)
    assert np.allclose(n[0], expected)
    assert np.allclose(n[4], (0, 0, 1))  # unused vertex: a defined normal, not NaN
    assert np.all(np.isfinite(n))


def test_mesh_is_immutable_and_caches_its_normals():
    mesh = glphong.Mesh(TRI_V, TRI_F)
    assert mesh.normals is mesh.normals
    with pytest.raises(ValueError):
        mesh.vertices[0, 0] = 5
    src = TRI_V.copy()
    m2 = glphong.Mesh(src, TRI_F)
    src[0, 0] = 9  # the mesh copied its input
    assert m2.vertices[0, 0] == 0


BAD_INPUT = [
    (
        lambda: glphong.Mesh([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], TRI_F),
        ValueError,
        "vertices: expected finite",
    ),
    (
        lambda: glphong.Mesh([[0, 0, np.inf], [1, 0, 0], [0, 1, 0]], TRI_F),
        ValueError,
        "vertices: expected finite",
    ),
    (
        lambda: glphong.Mesh(np.zeros((3, 2)), TRI_F),
        ValueError,
        r"vertices: expected shape \(N, 3\), got shape \(3, 2\)",
    ),
    (lambda: glphong.Mesh("abc", TRI_F), TypeError, "vertices"),
    (
        lambda: glphong.Mesh(np.zeros((0, 3)), np.zeros((0, 3), int)),
        ValueError,
        "vertices: expected at least one",
    ),
    (lambda: glphong.Mesh(TRI_V, np.zeros((0, 3), int)), ValueError, "faces: expected at least one"),
    (lambda: glphong.Mesh(TRI_V, [[0, 1, 3]]), ValueError, r"faces: expected indices in \[0, 2\]"),
    (lambda: glphong.Mesh(TRI_V, [[0, -1, 2]]), ValueError, "faces: expected indices"),
    (lambda: glphong.Mesh(TRI_V, [[0, 1.5, 2]]), ValueError, "faces: expected whole-number"),
    (lambda: glphong.Mesh(TRI_V, [[0, 1]]), ValueError, r"faces: expected shape \(F, 3\)"),
    (
        lambda: glphong.Mesh(TRI_V, TRI_F, colors=np.ones((2, 3))),
        ValueError,
        r"colors: expected shape \(3, 3\)",
    ),
    (
        lambda: glphong.Mesh(TRI_V, TRI_F, colors=np.full((3, 3), 1.5)),
        ValueError,
        r"colors: expected RGB values in \[0, 1\]",
    ),
    (lambda: cam(eye=(1, 2, 3), target=(1, 2, 3)), ValueError, "eye, target: expected two different points"),
    (lambda: cam(up=(0, 0, 1)), ValueError, "up: expected a direction not parallel"),
    (lambda: cam(fov_y=0), ValueError, "fov_y: expected a value > 0"),
    (lambda: cam(fov_y=180), ValueError, "fov_y: expected a value < 180"),
    (lambda: cam(width=0), ValueError, "width: expected an integer >= 1, got 0"),
    (lambda: cam(height=-5), ValueError, "height: expected an integer >= 1"),
    (lambda: cam(width=100000), ValueError, "width: expected an integer <= 32768"),
    (lambda: cam(width=12.5), TypeError, "width: expected an integer"),
    (lambda: cam(eye=(0, 0, "a")), TypeError, "eye"),
    (lambda: glphong.Material(ka=-0.1), ValueError, "ka: expected a value >= 0, got -0.1"),
    (lambda: glphong.Material(shininess=-1), ValueError, "shininess: expected a value >= 0"),
    (lambda: glphong.Material(kd=float("nan")), ValueError, "kd: expected a finite number"),
    (lambda: glphong.Material(color=(1, 2, 0)), ValueError, r"color: expected values in \[0, 1\]"),
    (lambda: glphong.PointLight((0, np.inf, 0)), ValueError, "light position: expected finite"),
    (lambda: glphong.PointLight((0, 0, 0), (1, -1, 1)), ValueError, "light intensity: expected values >= 0"),
    (lambda: glphong.Scene("mesh", cam()), TypeError, "objects: expected a glphong.Mesh"),
    (lambda: glphong.Scene(glphong.Mesh(TRI_V, TRI_F), cam(), lights=[(0, 0, 1)]), TypeError, r"lights\[0\]"),
    (
        lambda: glphong.Scene(glphong.Mesh(TRI_V, TRI_F), cam(), background=(2, 0, 0)),
        ValueError,
        "background",
    ),
    (lambda: glphong.Scene(glphong.Mesh(TRI_V, TRI_F), cam(), ambient=(-1, 0, 0)), ValueError, "ambient"),
    (
        lambda: glphong.render(glphong.Scene(glphong.Mesh(TRI_V, TRI_F), cam()), shading="toon"),
        ValueError,
        "shading: expected one of",
    ),
    (
        lambda: glphong.render(glphong.Scene(glphong.Mesh(TRI_V, TRI_F), cam()), backend="vulkan"),
        ValueError,
        "backend: expected one of",
    ),
    (lambda: glphong.Renderer("metal"), ValueError, "backend: expected one of"),
    (
        lambda: glphong.render(
            glphong.Scene(glphong.Mesh(TRI_V, TRI_F), cam(width=10000, height=9000)), backend="cpu"
        ),
        ValueError,
        "width, height: the CPU renderer draws at most",
    ),
    (lambda: glphong.render("scene"), TypeError, "scene: expected a glphong.Scene"),
]


@pytest.mark.parametrize("make, kind, message", BAD_INPUT, ids=[m for _, _, m in BAD_INPUT])
def test_bad_input_raises_a_clear_error(make, kind, message):
    with pytest.raises(kind, match=message) as info:
        make()
    assert isinstance(info.value, glphong.GlphongError)


def test_integers_and_numpy_scalars_are_accepted():
    m = glphong.Material(ka=np.float32(0.1), kd=1, ks=np.int64(0), shininess=np.array(5.0))
    assert m.kd == 1.0 and isinstance(m.ks, float) and m.shininess == 5.0
    c = glphong.Camera((0, 0, 3), (0, 0, 0), width=np.int32(64), height=48)
    assert c.width == 64 and isinstance(c.width, int)


def test_clip_range_encloses_the_mesh_and_near_is_positive():
    mesh = glphong.Mesh(TRI_V * 10, TRI_F)
    near, far = glphong.Scene(mesh, cam(eye=(0, 0, 50))).clip_range()
    r = np.hypot(10, 10) / 2
    assert 0 < near < 50 - r and far > 50 + r
    # Camera inside the bounding sphere: near stays positive.
    near, far = glphong.Scene(mesh, cam(eye=(1, 1, 0.5))).clip_range()
    assert near > 0 and far > near


def test_pinhole_camera_matches_its_fields_of_view():
    c = glphong.Camera.pinhole(
        (0, 0, 10), (0, 0, 0), (0, 1, 0), focal=70, sensor_width=15, sensor_height=10, width=300, height=200
    )
    p = c.projection_matrix(1, 100)
    assert np.isclose(p[0, 0], 2 * 70 / 15) and np.isclose(p[1, 1], 2 * 70 / 10)


def test_scene_parts_compare_and_hash_by_value():
    a = glphong.Material(ka=0.2, color=(1, 0, 0))
    assert a == glphong.Material(ka=0.2, color=[1.0, 0.0, 0.0]) and a != glphong.Material(ka=0.3)
    assert hash(a) == hash(glphong.Material(ka=0.2, color=(1, 0, 0)))
    assert cam() == cam() and cam() != cam(fov_y=30)
    assert glphong.PointLight((1, 2, 3)) in {glphong.PointLight((1, 2, 3))}
    mesh = glphong.Mesh(TRI_V, TRI_F)
    s1 = glphong.Scene(mesh, cam(), [glphong.PointLight((1, 2, 3))])
    assert s1 == dataclasses.replace(s1) and s1 != dataclasses.replace(s1, mesh=glphong.Mesh(TRI_V, TRI_F))


def test_a_new_camera_keeps_the_checked_values_and_bad_ones_are_still_refused():
    """dataclasses.replace(scene, camera=c) (every frame of an orbit) takes the scene's own
    checked values as they are, while a value given anew is checked as ever."""
    mesh = glphong.Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    scene = glphong.Scene(mesh, glphong.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0)), ambient=(0.1, 0.2, 0.3))
    moved = dataclasses.replace(scene, camera=glphong.Camera((1, 0, 3), (0, 0, 0), (0, 1, 0)))
    assert moved.ambient is scene.ambient and moved.objects is scene.objects
    assert not moved.ambient.flags.writeable and not moved.background.flags.writeable
    with pytest.raises(glphong.InvalidValueError, match="^ambient"):
        dataclasses.replace(scene, ambient=np.array([-1.0, 0.0, 0.0]))
    with pytest.raises(glphong.InvalidValueError, match="^background"):
        dataclasses.replace(scene, background=np.array([2.0, 0.0, 0.0]))
    frozen_nan = np.array([np.nan, 0.0, 0.0])
    frozen_nan.flags.writeable = False
    with pytest.raises(glphong.InvalidValueError, match="^ambient"):
        dataclasses.replace(scene, ambient=frozen_nan)
    with pytest.raises(glphong.InvalidTypeError, match="^lights"):
        dataclasses.replace(scene, lights=("a light",))
    with pytest.raises(glphong.InvalidValueError, match="^shadow_map_size"):
        dataclasses.replace(scene, shadow_map_size=8)
