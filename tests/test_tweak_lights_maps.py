"""The tweak page's lights of every kind and its material maps (issues 21 and 22): each light
keeps its kind (point, spot, directional) with a shadow switch, a spot light's cone and
direction; the selected object's maps (sizes, thumbnails), its opacity, alpha mode and
emission; every new value validated with a one-line error; and the export of all of them,
read back by `glphong.load_scene`."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest

pytest.importorskip("starlette", reason="the tweak extra (starlette) is not installed")
pytest.importorskip("uvicorn", reason="the tweak extra (uvicorn) is not installed")
pytest.importorskip("websockets.sync.client", reason="the tweak extra (websockets >= 12) is not installed")

import glphong
from glphong.tweak.export import export_files, export_folder
from glphong.tweak.protocol import ProtocolError, parse_message
from glphong.tweak.state import object_list, page_lights, scene_state

from support.objects import grid_mesh, normal_map, pattern_texture, spot_lit_floor
from support.tweak import Page

SIZE = 128


def lit_scene() -> glphong.Scene:
    return spot_lit_floor(SIZE)


def _camera():
    return lit_scene().camera


@pytest.fixture
def tweak_scene():
    """The scene of this module's `server` and `page` (tests/conftest.py)."""
    return lit_scene()


def _lights_msg(page_lights_state: list, **changes) -> list:
    """The init state's lights with `changes` ({index: {field: value}}) applied."""
    out = [dict(x) for x in page_lights_state]
    for i, fields in changes.items():
        out[int(i)].update(fields)
    return out


def _shown_matches(image, scene, backend) -> None:
    want = glphong.render(scene, backend=backend)
    diff = glphong.compare(image, want)
    assert diff.frac_over(0.1) < 0.01, diff.summary()  # JPEG noise stays below 0.1


# -- the lights ---------------------------------------------------------------------------------------


def test_each_light_keeps_its_kind_on_the_page():
    lights = scene_state(page_lights(lit_scene()), "phong", {})["lights"]
    assert [x["type"] for x in lights] == ["point", "spot", "directional"]
    assert lights[0]["attenuation"] == [1.0, 0.05, 0.0] and lights[0]["range"] == 40.0
    assert lights[1]["inner_cone"] == 20 and lights[1]["outer_cone"] == 35
    assert lights[1]["direction"] == pytest.approx([0, 0, -1]) and "position" not in lights[2]
    assert not any(x["shadow"] for x in lights)


def test_camera_fixed_lights_other_than_the_default_rig_are_placed_in_the_world_by_kind():
    scene = dataclasses.replace(
        lit_scene(),
        lights=(
            glphong.SpotLight((0, 0, 0), (0, 0, -1), space="camera", outer_cone=20),
            glphong.DirectionalLight((0, 0, -1), space="camera", shadow=True),
        ),
    )
    page = page_lights(scene)
    assert page.lights == scene.world_lights()
    spot, sun = page.lights
    assert isinstance(spot, glphong.SpotLight) and np.allclose(spot.position, scene.camera.eye)
    assert isinstance(sun, glphong.DirectionalLight) and sun.shadow and sun.space == "world"


def test_a_message_setting_shadow_on_light_1_draws_light_1_shadowed(server, page, gpu_renderer):
    _, before = page.frame()
    lights = _lights_msg(page.init["state"]["lights"], **{"1": {"shadow": True}})
    seq = page.send(type="set", lights=lights)
    _, after = page.frame(seq=seq)
    scene = server.session.snapshot()[0]
    assert [x.shadow for x in scene.lights] == [False, True, False]
    assert isinstance(scene.lights[1], glphong.SpotLight)
    assert scene.lights[0].range == 40.0 and np.allclose(scene.lights[0].attenuation, [1, 0.05, 0])
    _shown_matches(after, scene, gpu_renderer.backend)
    darker = before.mean(axis=2) - after.mean(axis=2) > 0.1  # the ball's shadow on the floor
    assert darker.mean() > 0.01, darker.mean()


def test_a_spot_lights_cone_and_direction_are_set_from_the_page(server, page, gpu_renderer):
    _, wide = page.frame()
    lights = _lights_msg(
        page.init["state"]["lights"],
        **{"1": {"inner_cone": 2.0, "outer_cone": 8.0, "direction": [0.2, 0, -1]}},
    )
    seq = page.send(type="set", lights=lights)
    _, narrow = page.frame(seq=seq)
    spot = server.session.snapshot()[0].lights[1]
    assert (spot.inner_cone, spot.outer_cone) == (2.0, 8.0)
    assert np.allclose(spot.direction, np.array([0.2, 0, -1]) / np.linalg.norm([0.2, 0, -1]))
    _shown_matches(narrow, server.session.snapshot()[0], gpu_renderer.backend)
    assert narrow.mean() < wide.mean() - 0.01  # a narrower cone lights less of the floor
    other = Page(server)  # a page opened now shows the cone
    try:
        assert other.init["state"]["lights"][1]["outer_cone"] == 8.0
    finally:
        other.close()


BAD_LIGHTS = [
    (
        {"type": "spot", "position": [0, 0, 1], "direction": [0, 0, -1], "inner_cone": 30, "outer_cone": 30},
        "lights[0].inner_cone: expected less than outer_cone (30 degrees), got 30",
    ),
    (
        {"type": "spot", "position": [0, 0, 1], "direction": [0, 0, -1], "outer_cone": 95},
        "lights[0].outer_cone: expected a number in [0, 90], got 95",
    ),
    (
        {"type": "spot", "position": [0, 0, 1], "direction": [0, 0, 0]},
        "lights[0].direction: expected a non-zero vector",
    ),
    ({"type": "spot", "position": [0, 0, 1]}, 'lights[0]: missing "direction"'),
    (
        {"type": "directional", "position": [0, 0, 1], "direction": [0, 0, -1]},
        'lights[0]: unknown field "position" for a directional light',
    ),
    (
        {"type": "point", "position": [0, 0, 1], "inner_cone": 3},
        'lights[0]: unknown field "inner_cone" for a point light',
    ),
    (
        {"type": "area", "position": [0, 0, 1]},
        "lights[0].type: expected one of 'point', 'spot', 'directional'",
    ),
    ({"position": [0, 0, 1], "shadow": 1}, "lights[0].shadow: expected true or false, got 1"),
    ({"position": [0, 0, 1], "attenuation": [0, 0, 0]}, "lights[0].attenuation: expected (c, l, q) >= 0"),
    ({"position": [0, 0, 1], "range": 0}, "lights[0].range: expected a distance above 0 or null"),
]


@pytest.mark.parametrize("light, expected", BAD_LIGHTS)
def test_a_bad_light_is_refused_with_a_one_line_error(light, expected):
    import json

    with pytest.raises(ProtocolError) as info:
        parse_message(json.dumps({"type": "set", "lights": [light]}))
    assert str(info.value).startswith(expected), str(info.value)
    assert "\n" not in str(info.value)


def test_bad_lights_from_the_page_change_nothing_and_the_server_lives_on(server, page):
    before = server.session.snapshot()[0]
    seq = page.send(type="set", lights=[dict(BAD_LIGHTS[0][0])])
    assert page.expect("error", seq=seq)["message"].startswith(BAD_LIGHTS[0][1])
    # Five shadowed point lights need 30 shadow maps: the scene refuses, and the page is sent
    # back the state that is drawn.
    many = [{"type": "point", "position": [0, 0, 3 + i], "shadow": True} for i in range(5)]
    seq = page.send(type="set", lights=many)
    message = page.expect("error", seq=seq)["message"]
    assert message.startswith("lights: expected at most 24 shadow maps") and message.endswith("got 30")
    assert [x["type"] for x in page.expect("state")["state"]["lights"]] == ["point", "spot", "directional"]
    assert server.session.snapshot()[0] is before
    seq = page.send(type="set", ka=0.3)
    header, _ = page.frame(seq=seq)
    assert header["seq"] == seq


# -- the material: maps, opacity, emission ------------------------------------------------------------


def test_the_object_list_names_each_material_map_and_its_size(page):
    floor, ball = page.init["objects"]
    assert floor["maps"] == {
        "texture": [16, 12],
        "normal_texture": [6, 8],
        "emissive_texture": [4, 5],
        "specular_texture": None,
        "shininess_texture": None,
    }
    assert ball["maps"] == dict.fromkeys(floor["maps"])
    material = floor["material"]
    assert material["emissive"] == pytest.approx([0.1, 0.05, 0.0])
    assert (material["opacity"], material["alpha_mode"], material["alpha_cutoff"]) == (1.0, "opaque", 0.5)


def test_each_map_has_a_png_thumbnail_and_a_missing_one_is_not_found(server):
    import httpx
    from PIL import Image

    base = f"http://127.0.0.1:{server.port}"
    r = httpx.get(f"{base}/map/0/normal_texture.png?token={server.token}", timeout=10)
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    with Image.open(io.BytesIO(r.content)) as img:
        got = np.asarray(img.convert("RGB"))
    assert got.shape == (8, 6, 3) and np.array_equal(got, normal_map().image)  # small: not scaled
    for target in ("/map/1/texture.png", "/map/2/texture.png", "/map/0/specular.png", "/map/x/texture.png"):
        r = httpx.get(f"{base}{target}?token={server.token}", timeout=10)
        assert r.status_code == 404, target
    assert httpx.get(f"{base}/map/0/texture.png", timeout=10).status_code == 403  # the token


def test_a_large_map_is_scaled_down_to_its_thumbnail():
    from PIL import Image

    from glphong.tweak.state import THUMBNAIL_SIDE, map_thumbnail

    tex = glphong.Texture(np.zeros((300, 600, 3), np.uint8))
    scene = glphong.Scene([glphong.Object(grid_mesh(2), glphong.Material(texture=tex))], _camera(), [])
    with Image.open(io.BytesIO(map_thumbnail(scene, 0, "texture"))) as img:
        assert img.size == (THUMBNAIL_SIDE, THUMBNAIL_SIDE // 2)


def test_specular_and_shininess_maps_are_listed_with_thumbnails():
    from PIL import Image

    from glphong.tweak.state import map_thumbnail

    image = pattern_texture(8, 4).image
    mat = glphong.Material(
        specular_texture=glphong.Texture(image), shininess_texture=glphong.Texture(image[:2])
    )
    scene = glphong.Scene([glphong.Object(grid_mesh(2), mat)], _camera(), [])
    maps = object_list(scene)[0]["maps"]
    height, width = image.shape[:2]
    assert maps["specular_texture"] == [width, height] and maps["shininess_texture"] == [width, 2]
    with Image.open(io.BytesIO(map_thumbnail(scene, 0, "shininess_texture"))) as img:
        assert np.array_equal(np.asarray(img.convert("RGB")), image[:2])


def test_opacity_alpha_mode_and_emission_are_set_from_the_page(server, page, gpu_renderer):
    page.frame()
    seq = page.send(type="set", object=1, opacity=0.4, alpha_mode="blend", emissive=[0.0, 0.3, 0.6])
    _, image = page.frame(seq=seq)
    scene = server.session.snapshot()[0]
    ball = scene.objects[1].material
    assert (ball.opacity, ball.alpha_mode) == (0.4, "blend")
    assert np.allclose(ball.emissive, [0, 0.3, 0.6])
    assert (scene.objects[0].material.opacity, scene.objects[0].material.alpha_mode) == (1.0, "opaque")
    _shown_matches(image, scene, gpu_renderer.backend)
    seq = page.send(type="set", alpha_mode="mask", alpha_cutoff=0.6)  # the selected object: the ball
    _, masked = page.frame(seq=seq)
    ball = server.session.snapshot()[0].objects[1].material
    assert (ball.alpha_mode, ball.alpha_cutoff) == ("mask", 0.6)  # a = 0.4 < 0.6: the ball is cut out
    _shown_matches(masked, server.session.snapshot()[0], gpu_renderer.backend)


@pytest.mark.parametrize(
    "fields, expected",
    [
        ({"opacity": 1.5}, "opacity: expected a number in [0, 1], got 1.5"),
        ({"opacity": "half"}, 'opacity: expected a number in [0, 1], got "half"'),
        ({"alpha_mode": "glass"}, "alpha_mode: expected one of 'opaque', 'mask', 'blend', got \"glass\""),
        ({"alpha_cutoff": -0.1}, "alpha_cutoff: expected a number in [0, 1]"),
        ({"emissive": [2, 0, 0]}, "emissive[0]: expected a number in [0, 1], got 2"),
        ({"emissive": [0, 0]}, "emissive: expected a list of 3 numbers"),
    ],
)
def test_bad_material_values_are_refused_with_a_one_line_error(server, page, fields, expected):
    before = server.session.snapshot()[0]
    seq = page.send(type="set", **fields)
    message = page.expect("error", seq=seq)["message"]
    assert message.startswith(expected) and "\n" not in message, message
    assert server.session.snapshot()[0] is before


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
    assert object_list(back)[0]["maps"] == object_list(edited)[0]["maps"]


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
        glphong.GlphongError, match=r"maps wrap differently \(texture 'clamp', normal texture 'repeat'\)"
    ):
        export_folder(tmp_path / "out", scene, "phong", {}, {})
    assert not (tmp_path / "out").exists()


def test_the_page_export_after_edits_reads_back_with_the_edited_lights_and_material(server, page, tmp_path):
    import zipfile

    import httpx

    lights = _lights_msg(page.init["state"]["lights"], **{"1": {"shadow": True, "outer_cone": 50.0}})
    page.send(type="set", lights=lights)
    seq = page.send(type="set", object=0, opacity=0.5, alpha_mode="mask", emissive=[0.2, 0.2, 0.0])
    page.frame(seq=seq)
    r = httpx.get(f"http://127.0.0.1:{server.port}/export.zip?token={server.token}", timeout=30)
    assert r.status_code == 200
    zipfile.ZipFile(io.BytesIO(r.content)).extractall(tmp_path)
    back = glphong.load_scene(tmp_path / "scene.toml")
    edited = server.session.snapshot()[0]
    assert back.lights[1].shadow and back.lights[1].outer_cone == 50.0
    for got, want in zip(back.lights, edited.lights):
        _same_light(got, want)
    floor = back.objects[0].material
    assert (floor.opacity, floor.alpha_mode) == (0.5, "mask") and np.allclose(floor.emissive, [0.2, 0.2, 0])
    assert np.array_equal(floor.normal_texture.image, normal_map().image)


def test_specular_and_shininess_maps_export_with_their_shared_sampling_and_read_back(tmp_path):
    """Every map of a material is written (specular and shininess maps too), with the one
    wrap, mipmaps and uv transform a scene file gives them all."""
    from glphong.material import uv_matrix

    matrix = uv_matrix((0.25, 0.0), 30.0, (2.0, 1.0))
    image = pattern_texture(4, 4).image
    maps = {
        key: glphong.Texture(image, wrap="mirror", mipmaps=False, uv_transform=matrix)
        for key in ("texture", "specular_texture", "shininess_texture")
    }
    scene = glphong.Scene([glphong.Object(grid_mesh(2), glphong.Material(**maps))], _camera(), [])
    toml = export_files(scene, "phong", {}, {})["scene.toml"].decode()
    assert 'specular_texture = "textures/' in toml and 'shininess_texture = "textures/' in toml
    back = _read_back(scene, tmp_path).objects[0].material
    for key in maps:
        got = getattr(back, key)
        assert got is not None, key
        assert np.array_equal(got.image, image) and got.wrap == ("mirror", "mirror") and not got.mipmaps, key
        assert np.allclose(got.uv_transform, matrix), key


def test_maps_sampled_differently_are_refused_with_a_reason(tmp_path):
    image = pattern_texture(4, 4).image
    mat = glphong.Material(
        texture=glphong.Texture(image), specular_texture=glphong.Texture(image, mipmaps=False)
    )
    scene = glphong.Scene([glphong.Object(grid_mesh(2), mat)], _camera(), [])
    with pytest.raises(glphong.GlphongError, match="differ in mipmaps or uv transform"):
        export_folder(tmp_path / "out", scene, "phong", {}, {})
    assert not (tmp_path / "out").exists()
