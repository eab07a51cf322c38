"""The tweak page's export of lights of every kind and of material maps (issues 21 and 22),
read back by `glphong.load_scene`."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("starlette", reason="the tweak extra (starlette) is not installed")
pytest.importorskip("uvicorn", reason="the tweak extra (uvicorn) is not installed")
pytest.importorskip("websockets.sync.client", reason="the tweak extra (websockets >= 12) is not installed")

import glphong
from glphong.tweak.export import export_files, export_folder

from support.objects import grid_mesh, normal_map, pattern_texture, spot_lit_floor

SIZE = 128


def lit_scene() -> glphong.Scene:
    return spot_lit_floor(SIZE)


def _camera():
    return lit_scene().camera


# -- the export ---------------------------------------------------------------------------------------


def _read_back(scene, tmp_path):
    path = export_folder(tmp_path / "out", scene, "phong", {}, {})
    return glphong.load_scene(path)


def _same_light(got, want) -> None:
    assert type(got) is type(want)
    for name in ("position", "direction", "intensity", "attenuation"):
        if hasattr(want, name):
            assert np.allclose(getattr(got, name), getattr(want, name)), name
    for name in ("inner_cone", "outer_cone", "range", "shadow", "space"):
        if hasattr(want, name):
            assert getattr(got, name) == getattr(want, name), name


def test_the_export_reads_back_with_every_light_kind_shadows_and_cones(tmp_path):
    scene = lit_scene()
    edited = dataclasses.replace(
        scene,
        lights=(
            dataclasses.replace(scene.lights[0], shadow=True),
            dataclasses.replace(scene.lights[1], inner_cone=4.5, outer_cone=12.25, shadow=True),
            dataclasses.replace(scene.lights[2], shadow=True),
        ),
    )
    back = _read_back(edited, tmp_path)
    assert len(back.lights) == 3
    for got, want in zip(back.lights, edited.lights):
        _same_light(got, want)


def test_the_export_writes_the_normal_and_emissive_maps_and_reads_back_the_same_material(tmp_path):
    scene = lit_scene()
    floor = scene.objects[0].material
    ball = dataclasses.replace(
        scene.objects[1].material, opacity=0.35, alpha_mode="blend", emissive=(0, 0.2, 0.4)
    )
    edited = dataclasses.replace(
        scene,
        objects=(
            dataclasses.replace(scene.objects[0], material=dataclasses.replace(floor, normal_scale=0.7)),
            dataclasses.replace(scene.objects[1], material=ball),
        ),
    )
    files = export_files(edited, "phong", {}, {})
    toml = files["scene.toml"].decode()
    assert 'normal_texture = "textures/' in toml and 'emissive_texture = "textures/' in toml
    assert len([p for p in files if p.startswith("textures/")]) == 3
    back = _read_back(edited, tmp_path)
    for got, want in zip(back.objects, edited.objects):
        g, w = got.material, want.material
        for key in ("ka", "kd", "ks", "shininess", "opacity", "alpha_mode", "alpha_cutoff", "normal_scale"):
            assert getattr(g, key) == getattr(w, key), key
        assert np.allclose(g.emissive, w.emissive) and np.allclose(g.color, w.color)
        for key in ("texture", "normal_texture", "emissive_texture"):
            if getattr(w, key) is None:
                assert getattr(g, key) is None, key
            else:
                assert np.array_equal(getattr(g, key).image, getattr(w, key).image), key


def test_an_emissive_map_with_a_black_emissive_reads_back_black(tmp_path):
    """A scene file's emissive_texture without emissive emits at 1: the export writes the 0."""
    mat = glphong.Material(emissive_texture=pattern_texture(4, 4))
    scene = glphong.Scene([glphong.Object(grid_mesh(2), mat)], _camera(), [])
    back = _read_back(scene, tmp_path)
    assert np.array_equal(back.objects[0].material.emissive, [0, 0, 0])
    assert back.objects[0].material.emissive_texture is not None


def test_maps_whose_wraps_differ_are_refused_with_a_reason_and_nothing_is_written(tmp_path):
    mat = glphong.Material(
        texture=glphong.Texture(pattern_texture(4, 4).image, wrap="clamp"), normal_texture=normal_map()
    )
    scene = glphong.Scene([glphong.Object(grid_mesh(2), mat)], _camera(), [])
    with pytest.raises(
        glphong.GlphongError, match="normal texture wraps 'repeat' and whose texture wraps 'clamp'"
    ):
        export_folder(tmp_path / "out", scene, "phong", {}, {})
    assert not (tmp_path / "out").exists()
