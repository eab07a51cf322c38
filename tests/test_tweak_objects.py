"""The tweak page with scenes of several objects (issue 10): the object list in the init
message, selecting an object, material changes that reach one object only, validation of the
object index, textures that reach the renderer process once and show, and the export of a
scene of objects that `glphong.load_scene` reads back."""

from __future__ import annotations

import dataclasses
import io
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette", reason="the tweak extra (starlette) is not installed")
pytest.importorskip("uvicorn", reason="the tweak extra (uvicorn) is not installed")
pytest.importorskip("websockets.sync.client", reason="the tweak extra (websockets >= 12) is not installed")

import glphong
from glphong.transforms import translate
from glphong.tweak.export import export_files, one_mesh
from glphong.tweak.state import object_list, page_lights

from support.objects import grid_mesh, pattern_texture, three_objects
from support.tweak import Page, decode

BOX_TEXTURED = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "gltf" / "BoxTextured.gltf"


@pytest.fixture
def tweak_scene():
    """The scene of this module's `server` and `page` (tests/conftest.py)."""
    return three_objects()


def test_init_lists_the_objects_with_their_sizes_textures_and_materials(page):
    objects = page.init["objects"]
    assert [o["name"] for o in objects] == ["object 1", "object 2", "object 3", "card"]
    assert [o["texture"] for o in objects] == [None, None, None, [7, 9]]
    assert objects[1]["material"]["shininess"] == 60 and objects[1]["material"]["color"] == pytest.approx(
        [0.3, 0.5, 0.9]
    )
    assert objects[0]["vertices"] == 642 and objects[0]["triangles"] == 1280
    assert objects[0]["vertex_colors"] and not objects[1]["vertex_colors"]
    state = page.init["state"]
    assert state["object"] == 0 and state["shininess"] == 24  # the first object's material


def test_a_material_change_for_object_1_changes_only_object_1s_pixels(server, page):
    _, before = page.frame()
    seq = page.send(type="set", object=1, kd=0.0, ks=0.0, color=[1.0, 0.0, 0.0])
    _, after = page.frame(seq=seq)
    changed = np.abs(after - before).max(axis=2) > 12 / 255  # JPEG noise stays below this
    scene = server.session.snapshot()[0]
    assert scene.objects[1].material.kd == 0.0 and scene.objects[1].material.color.tolist() == [1, 0, 0]
    assert [o.material for o in scene.objects[::2]] == [o.material for o in three_objects().objects[::2]]
    ids = glphong.render(scene, backend="cpu", outputs="object_id").object_id
    object1 = ids == 1
    assert changed[object1].mean() > 0.5, "object 1's pixels barely changed"
    far = ~_grown(object1, 3)  # JPEG blocks spill a little past the object's edges
    assert changed[far].mean() < 0.002, f"{changed[far].sum()} pixels of the other objects changed"
    state = page.quiet_until_pong()  # the sender is not told its own change
    assert not [m for m in state if m.get("type") == "state"]


def _grown(mask: np.ndarray, n: int) -> np.ndarray:
    out = mask.copy()
    for _ in range(n):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


def test_selecting_an_object_is_shared_with_every_page_and_brings_its_material(server, page):
    other = Page(server)
    try:
        page.send(type="set", object=2)
        state = other.expect("state")["state"]
        assert state["object"] == 2 and state["ka"] == 0.3 and state["ks"] == 0.0
        assert state["color"] == pytest.approx([0.9, 0.4, 0.2])
        page.send(type="set", ka=0.05)  # without an index: the selected object
        state = other.expect("state")["state"]
        assert state["object"] == 2 and state["ka"] == 0.05
        scene = server.session.snapshot()[0]
        assert scene.objects[2].material.ka == 0.05 and scene.objects[0].material.ka == 0.2
        late = Page(server)  # a page opened now lists the edited material
        assert late.init["objects"][2]["material"]["ka"] == 0.05 and late.init["state"]["object"] == 2
        late.close()
    finally:
        other.close()


@pytest.mark.parametrize(
    "value, expected",
    [
        (4, "object: expected an index from 0 to 3 (the scene holds 4 objects), got 4"),
        (-1, "object: expected the index of an object"),
        (1.5, "object: expected the index of an object"),
        (True, "object: expected the index of an object"),
        ("1", "object: expected the index of an object"),
        (10**9, "object: expected the index of an object"),
    ],
)
def test_an_object_index_out_of_range_or_not_whole_is_refused_and_nothing_changes(
    server, page, value, expected
):
    before = server.session.snapshot()[0]
    seq = page.send(type="set", object=value, kd=0.0)
    reply = page.expect("error", seq=seq)
    assert reply["message"].startswith(expected), reply["message"]
    assert server.session.snapshot()[0] is before


def test_a_colour_outside_0_1_is_refused(page):
    seq = page.send(type="set", color=[1.5, 0, 0])
    assert "color[0]: expected a number in [0, 1]" in page.expect("error", seq=seq)["message"]


def test_textures_reach_the_renderer_process_once_not_every_frame(server, page):
    page.frame()
    worker = server.session.worker
    texture = server.session.snapshot()[0].objects[3].material.texture
    assert any(obj is texture for _, obj in worker._meshes)
    for i in range(3):
        seq = page.send(type="set", object=i, ka=0.1 + 0.1 * i)
        page.frame(seq=seq)
        assert worker.sent == 0  # the meshes and the texture are named by their tokens


def test_the_textured_object_shows_its_texture_as_glphong_render_draws_it(server, page):
    import httpx

    page.frame()
    r = httpx.get(f"http://127.0.0.1:{server.port}/snapshot.png?token={server.token}", timeout=20)
    shown = decode(r.content)
    scene = server.session.snapshot()[0]
    with glphong.Renderer(server.session.backend_name) as renderer:
        expected = renderer.render(scene, "phong")
    diff = glphong.compare(shown, expected)
    assert diff.frac_over(2 / 255) < 0.002, diff.summary()
    untextured = dataclasses.replace(
        scene,
        objects=scene.objects[:3]
        + (dataclasses.replace(scene.objects[3], material=glphong.Material(ka=0.3)),),
    )
    assert glphong.compare(shown, glphong.render(untextured, backend="cpu")).frac_over(0.1) > 0.01


@pytest.mark.skipif(not BOX_TEXTURED.is_file(), reason=f"{BOX_TEXTURED} is absent (a Khronos glTF sample)")
def test_a_textured_gltf_shows_its_texture_on_the_page(gpu_renderer):
    import httpx

    from glphong.tweak.server import serve

    scene = glphong.load_scene(BOX_TEXTURED, width=128, height=128)
    assert scene.objects[0].material.texture is not None
    with serve(scene, backend=gpu_renderer.backend) as srv:
        p = Page(srv)
        try:
            assert p.init["objects"][0]["texture"] == [211, 211]
            p.frame()
            shown = decode(
                httpx.get(f"{srv.url.split('?')[0]}snapshot.png?token={srv.token}", timeout=20).content
            )
        finally:
            p.close()
        lit = srv.session.snapshot()[0]
    expected = glphong.render(page_lights(scene), backend=gpu_renderer.backend)
    assert glphong.compare(shown, expected).frac_over(2 / 255) < 0.002
    grey = glphong.render(
        dataclasses.replace(lit, objects=(dataclasses.replace(lit.objects[0], material=glphong.Material()),)),
        backend=gpu_renderer.backend,
    )
    assert glphong.compare(shown, grey).frac_over(0.1) > 0.05  # the texture shows, not a plain box


def test_a_scene_lit_by_the_camera_fixed_rig_gets_world_point_lights(gpu_renderer):
    from glphong.tweak.server import serve

    scene = dataclasses.replace(three_objects(), lights=glphong.scene.default_lights())
    with serve(scene, backend=gpu_renderer.backend) as srv:
        p = Page(srv)
        try:
            lights = p.init["state"]["lights"]
            assert len(lights) == 3 and all(light["type"] == "point" for light in lights)
            p.frame()
        finally:
            p.close()
        assert all(isinstance(light, glphong.PointLight) for light in srv.session.snapshot()[0].lights)


# -- the export ---------------------------------------------------------------------------------------


def test_the_export_of_objects_reads_back_with_meshes_transforms_materials_and_textures(
    server, page, tmp_path
):
    import httpx

    seq = page.send(type="set", object=3, ka=0.45, kd=0.6, color=[0.9, 0.8, 0.7])
    page.frame(seq=seq)
    png = decode(
        httpx.get(f"http://127.0.0.1:{server.port}/snapshot.png?token={server.token}", timeout=20).content
    )
    r = httpx.get(f"http://127.0.0.1:{server.port}/export.zip?token={server.token}", timeout=20)
    assert r.status_code == 200
    names = zipfile.ZipFile(io.BytesIO(r.content)).namelist()
    # objects 2 and 3 share one sphere mesh: it is written once
    assert {"meshes/mesh-1.obj", "meshes/mesh-2.obj", "meshes/mesh-3.obj", "textures/texture-1.png"} <= set(
        names
    )
    assert "meshes/mesh-4.obj" not in names and "mesh.ply" not in names
    zipfile.ZipFile(io.BytesIO(r.content)).extractall(tmp_path)
    edited = server.session.snapshot()[0]
    back = glphong.load_scene(tmp_path / "scene.toml")
    assert len(back.objects) == 4 and back.objects[3].name == "card"
    assert back.objects[1].mesh is back.objects[2].mesh
    for got, want in zip(back.objects, edited.objects):
        assert np.allclose(got.transform, want.transform)
        assert np.allclose(got.mesh.vertices, want.mesh.vertices) and np.array_equal(
            got.mesh.faces, want.mesh.faces
        )
        for key in ("ka", "kd", "ks", "shininess", "two_sided"):
            assert getattr(got.material, key) == getattr(want.material, key)
        assert np.allclose(got.material.color, want.material.color)
    assert back.objects[3].material.ka == 0.45
    assert np.array_equal(back.objects[3].material.texture.image, edited.objects[3].material.texture.image)
    assert np.allclose(back.objects[3].mesh.uv, edited.objects[3].mesh.uv)
    with glphong.Renderer(server.session.backend_name) as renderer:
        again = renderer.render(back, "phong")
    diff = glphong.compare(again, png)
    assert diff.frac_over(2 / 255) < 0.005, diff.summary()  # vertex colours went through 8-bit OBJ


def test_a_one_mesh_scene_still_exports_as_mesh_ply():
    scene = page_lights(glphong.Scene(grid_mesh(3), glphong.Camera((0, 0, 3), (0, 0, 0))))
    assert one_mesh(scene)
    files = export_files(scene, "phong", {}, {})
    assert set(files) == {"scene.toml", "mesh.ply"} and b"[material]" in files["scene.toml"]


@pytest.mark.parametrize(
    "name", ["emoji \U0001f600", 'quote " back \\ slash', "tab\tnew\nline \x01", "lone \udc80"]
)
def test_object_names_outside_ascii_export_as_toml_that_reads_back(tmp_path, name):
    objects = [
        glphong.Object(grid_mesh(2), name=name),
        glphong.Object(grid_mesh(2), transform=translate(0.5, 0, 0), name="plain"),
    ]
    scene = glphong.Scene(objects, glphong.Camera((0, 0, 3), (0, 0, 0)), [])
    files = export_files(scene, "phong", {}, {})
    for path, data in files.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_bytes(data)
    back = glphong.load_scene(tmp_path / "scene.toml")
    want = name.replace("\udc80", "\ufffd")  # a lone surrogate has no UTF-8 form
    assert [obj.name for obj in back.objects] == [want, "plain"]


def test_a_texture_with_a_different_wrap_per_direction_is_refused_with_a_reason():
    tex = glphong.Texture(pattern_texture(4, 4).image, wrap=("repeat", "clamp"))
    obj = glphong.Object(grid_mesh(2), glphong.Material(texture=tex))
    scene = glphong.Scene([obj], glphong.Camera((0, 0, 3), (0, 0, 0)), [])
    with pytest.raises(glphong.GlphongError, match="wrap differs between u and v"):
        export_files(scene, "phong", {}, {})


def test_the_object_list_names_unnamed_objects_by_their_place():
    listed = object_list(three_objects())
    assert [o["name"] for o in listed][:2] == ["object 1", "object 2"]
