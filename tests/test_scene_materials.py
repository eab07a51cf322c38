"""A loaded object keeps its material wherever it goes; the one-mesh path (`Scene(mesh, camera,
lights, material)`) needs no hidden state on its object (issue 19, item 3)."""

from __future__ import annotations

import dataclasses
import textwrap

import numpy as np
import pytest

import glphong

RED = (0.9, 0.1, 0.1)


def _quad() -> glphong.Mesh:
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    return glphong.Mesh(v, np.array([[0, 1, 2], [0, 2, 3]]))


def _camera() -> glphong.Camera:
    return glphong.Camera((0, 0, 4), (0, 0, 0), width=16, height=16, fov_y=40)


@pytest.fixture()
def red_obj(tmp_path):
    (tmp_path / "red.mtl").write_text("newmtl red\nKd 0.9 0.1 0.1\nKs 0 0 0\n")
    (tmp_path / "red.obj").write_text(
        textwrap.dedent("""\
        mtllib red.mtl
        v -1 -1 0
        v 1 -1 0
        v 1 1 0
        v -1 1 0
        usemtl red
        f 1 2 3
        f 1 3 4
        """)
    )
    return tmp_path / "red.obj"


@pytest.fixture()
def red_glb(tmp_path):
    import trimesh

    tm = trimesh.creation.box()
    tm.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=[230, 25, 25, 255], metallicFactor=0.0, roughnessFactor=0.5
        )
    )
    path = tmp_path / "red.glb"
    path.write_bytes(trimesh.Scene(tm).export(file_type="glb"))
    return path


@pytest.mark.parametrize("fixture", ["red_obj", "red_glb"])
def test_objects_of_a_one_object_file_keep_their_material_in_a_new_scene(request, fixture):
    loaded = glphong.load_scene(request.getfixturevalue(fixture))
    assert len(loaded.objects) == 1
    own = loaded.objects[0].material
    assert own.color[0] > 0.8 and own.color[1] < 0.2, own
    for scene in (
        glphong.Scene(list(loaded.objects), _camera()),
        glphong.Scene(loaded.objects, _camera(), lights=[]),
        glphong.Scene(loaded.objects[0], _camera()),
        dataclasses.replace(glphong.Scene(_quad(), _camera()), objects=loaded.objects),
    ):
        assert scene.objects[0].material is own
        assert scene.material is own  # a one-object scene's material is its object's
    image = glphong.render(glphong.Scene(list(loaded.objects), _camera()), backend="cpu")
    centre = image[8, 8]
    assert centre[0] > 2 * centre[1], centre  # red, not the default grey


def test_one_mesh_scene_material_and_replace():
    quad, red = _quad(), glphong.Material(color=RED)
    scene = glphong.Scene(quad, _camera(), [], red)
    assert scene.objects[0].material is red and scene.material is red
    # replace(scene, material=m): the one mesh is drawn with m
    blue = glphong.Material(color=(0.1, 0.1, 0.9))
    swapped = dataclasses.replace(scene, material=blue)
    assert swapped.objects[0].material is blue and swapped.material is blue
    # replace(scene, camera=...) keeps the material; replace(scene, mesh=...) too
    moved = dataclasses.replace(scene, camera=dataclasses.replace(_camera(), eye=(0, 0, 5)))
    assert moved.objects[0].material is red
    other = dataclasses.replace(scene, mesh=_quad())
    assert other.objects[0].material is red and other.mesh is not quad
    # the object a one-mesh scene made carries nothing the next scene reads
    obj = scene.objects[0]
    assert set(vars(obj)) <= {f.name for f in dataclasses.fields(obj)} | {"_normal_matrix"}
    again = glphong.Scene([obj], _camera())
    assert again.objects[0].material is red


def test_a_scene_of_several_objects_keeps_each_material():
    red, blue = glphong.Material(color=RED), glphong.Material(color=(0.1, 0.1, 0.9))
    a = glphong.Object(_quad(), red, glphong.transforms.translate(-2, 0, 0))
    b = glphong.Object(_quad(), blue, glphong.transforms.translate(2, 0, 0))
    scene = glphong.Scene([a, b, _quad()], _camera(), material=glphong.Material(ka=0.3))
    assert [o.material for o in scene.objects[:2]] == [red, blue]
    assert scene.objects[2].material == glphong.Material(ka=0.3)  # a bare mesh gets `material`
