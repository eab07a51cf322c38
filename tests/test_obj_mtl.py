"""OBJ with MTL (issue 10): one object per `usemtl` group, in the file's order, with Ka, Kd, Ks,
Ns, illum and map_Kd mapped by the README's rule; PLY/STL/OFF and OBJ without materials are one
object, two-sided (issue 13 item 9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import glphong
from glphong.mesh_files import load_objects, mesh_file_scene
from glphong.readers.materials import phong_from_mtl

from support.meshfiles import TEXELS, write_obj

MTL = """\
    # three materials
    newmtl wood
    Kd 1 1 1
    map_Kd -clamp on wood.png

    newmtl shiny
    Ka 0.1 0.0 0.0
    Kd 0.8 0.1 0.1
    Ks 0.5 0.25 0.75
    Ns 50
    illum 2

    newmtl matte
    Ka 0.05 0.05 0.05
    Kd 0.2 0.4 0.6
    Ks 1 1 1
    Ns 10
    illum 1
"""


def test_each_usemtl_group_is_an_object_with_its_mtl_material(tmp_path):
    objects, camera = load_objects(write_obj(tmp_path, MTL))
    assert camera is None
    assert [o.name for o in objects] == ["shiny", "wood", "matte"]  # the order of usemtl
    shiny, wood, matte = (o.material for o in objects)
    # color = Kd, kd = 1, ka = |Ka| / |Kd|, ks = mean(Ks), shininess = Ns, two-sided.
    assert shiny.color.tolist() == [0.8, 0.1, 0.1] and shiny.kd == 1.0 and shiny.two_sided
    assert math.isclose(shiny.ka, 0.1 / math.sqrt(0.8**2 + 0.1**2 + 0.1**2))
    assert math.isclose(shiny.ks, 0.5) and shiny.shininess == 50.0 and shiny.texture is None
    assert matte.ks == 0.0  # illum 1: no highlight
    assert wood.ka == 0.1 and wood.ks == 0.0 and wood.shininess == 32.0  # what the MTL leaves out
    tex = wood.texture
    assert tex is not None and np.array_equal(tex.image, TEXELS) and tex.wrap == ("clamp", "clamp")
    # The geometry of each group, its uv as the OBJ writes them (bottom-left origin, v up).
    assert [len(o.mesh.faces) for o in objects] == [2, 1, 1]
    assert objects[0].mesh.uv is None
    np.testing.assert_allclose(objects[1].mesh.uv, [[0, 0], [1, 0], [1, 1]])
    np.testing.assert_allclose(objects[1].mesh.vertices, [[2, 0, 0], [3, 0, 0], [3, 1, 0]])
    # The scene frames all three.
    scene = glphong.load_scene(tmp_path / "parts.obj")
    assert len(scene.objects) == 3 and scene.lights == glphong.default_lights()
    np.testing.assert_allclose(scene.bounds(), [[0, 0, -1], [3, 1, 0]])


def test_the_mtl_rule():
    m = phong_from_mtl((0.2, 0.2, 0.2), (0.5, 0.5, 0.5), (0.3, 0.3, 0.3), 2000)
    assert (m.ka, m.kd, m.ks, m.shininess) == (pytest.approx(0.4), 1.0, pytest.approx(0.3), 1000.0)
    assert phong_from_mtl(ka=(1, 1, 1), kd=(0.1, 0.1, 0.1)).ka == 1.0  # clipped to [0, 1]
    assert phong_from_mtl(ka=(1, 1, 1), kd=(0, 0, 0)).ka == 0.0
    assert phong_from_mtl(ns=0).shininess == 1.0
    default = phong_from_mtl()
    assert default.color.tolist() == [0.8, 0.8, 0.8] and default.two_sided


def test_missing_mtl_and_texture_files_warn_and_keep_the_objects(tmp_path):
    path = write_obj(tmp_path, MTL.replace("wood.png", "gone.png"))
    with pytest.warns(RuntimeWarning, match="gone.png"):
        objects, _ = load_objects(path)
    assert objects[1].material.texture is None and len(objects) == 3
    (tmp_path / "parts.mtl").unlink()
    with pytest.warns(RuntimeWarning, match="parts.mtl' not found"):
        objects, _ = load_objects(path)
    assert len(objects) == 3


def test_an_obj_without_materials_and_a_ply_are_one_two_sided_mesh(tmp_path):
    import trimesh

    (tmp_path / "plain.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    trimesh.creation.icosphere(1).export(tmp_path / "ball.ply")
    trimesh.creation.box().export(tmp_path / "box.stl")
    for name in ("plain.obj", "ball.ply", "box.stl"):
        scene = mesh_file_scene(tmp_path / name)
        assert len(scene.objects) == 1 and scene.material.two_sided, name
        assert scene.objects[0].material is scene.material  # a one-mesh scene: --ka etc. apply
        assert scene.lights == glphong.default_lights()
