"""glTF 2.0 and GLB files as scenes of objects (issue 10): the node tree with its transforms,
shared meshes, materials (metallic-roughness by the README's rule), textures with their
sampler's wrap modes, COLOR_0, doubleSided, and the file's camera."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import glphong
from glphong.mesh_files import load_mesh, load_objects, mesh_file_scene
from glphong.readers.gltf import read_json
from glphong.readers.materials import phong_from_pbr

from support.meshfiles import write_gltf
from support.renderers import needs_scene_renderer

SAMPLES = Path(__file__).resolve().parents[2] / "shared" / "data" / "gltf"


def sample(name: str) -> Path:
    path = SAMPLES / f"{name}.gltf"
    if not path.is_file():
        pytest.skip(f"the glTF sample {path} is not here (../shared/data/gltf holds Khronos samples)")
    return path


def corners_in_view(scene: glphong.Scene) -> np.ndarray:
    """(8, 2) pixel positions of the corners of the scene's world box."""
    lo, hi = scene.bounds()
    corners = np.array(
        [[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    clip = corners @ scene.mvp().T
    ndc = clip[:, :2] / clip[:, 3:]
    cam = scene.camera
    return np.stack([(ndc[:, 0] + 1) / 2 * cam.width, (1 - ndc[:, 1]) / 2 * cam.height], axis=1)


# -- the Khronos samples ----------------------------------------------------------------------------


def test_box_textured_one_object_its_node_matrix_texture_and_normals():
    import trimesh

    path = sample("BoxTextured")
    (obj,), camera = load_objects(path)
    assert camera is None
    # The node's matrix (a quarter turn about x) is the object's transform.
    np.testing.assert_allclose(obj.transform, glphong.transforms.rotate(-90, (1, 0, 0)), atol=1e-12)
    mesh, mat = obj.mesh, obj.material
    assert mesh.uv is not None and mesh.uv.shape == (24, 2)
    tex = mat.texture
    assert tex is not None and (tex.width, tex.height) == (211, 211) and tex.image.dtype == np.uint8
    assert tex.wrap == ("repeat", "repeat")  # the sampler's 10497
    # Texels as stored (a palette PNG expanded to RGB, no sRGB decode: docs/conventions.md section 10).
    png = trimesh.load(str(path), process=False).geometry["Mesh"].visual.material.baseColorTexture
    assert np.array_equal(tex.image, np.asarray(png.convert("RGB")))
    # No factors: glTF's defaults metallic = roughness = 1 through the rule; one-sided.
    assert mat == phong_from_pbr((1, 1, 1), 1.0, 1.0, texture=tex, double_sided=False)
    assert (mat.kd, mat.ks, mat.shininess, mat.two_sided) == (0.4, 0.0, 1.0, False)
    # The file's NORMALs are used as given (a box: one normal per face's corner).
    geometry = trimesh.load(str(path), process=False).geometry["Mesh"]
    np.testing.assert_allclose(mesh.normals, geometry.vertex_normals, atol=1e-6)


def test_box_vertex_colors_are_read_from_color_0():
    import trimesh

    path = sample("BoxVertexColors")
    (obj,), _ = load_objects(path)
    assert obj.mesh.colors is not None and obj.mesh.uv is None and obj.material.texture is None
    raw = np.asarray(trimesh.load(str(path), process=False).geometry["GLTF"].visual.vertex_colors)
    np.testing.assert_allclose(obj.mesh.colors, raw[:, :3] / 255)
    assert len(np.unique(obj.mesh.colors.round(3), axis=0)) >= 6  # a box of many colours
    # One untransformed object: a one-mesh scene, its material the scene's.
    scene = mesh_file_scene(path)
    assert len(scene.objects) == 1 and scene.mesh.colors is not None
    assert scene.material == obj.material


def test_simple_meshes_one_mesh_two_nodes_stays_one_mesh():
    path = sample("SimpleMeshes")
    objects, _ = load_objects(path)
    assert len(objects) == 2
    assert objects[0].mesh is objects[1].mesh  # one Mesh: uploaded once, drawn per node
    offsets = sorted(o.transform[0, 3] for o in objects)
    assert offsets == [0.0, 1.0]  # the second node's translation [1, 0, 0]
    scene = glphong.load_scene(path)
    assert len(scene.objects) == 2
    np.testing.assert_allclose(scene.bounds(), [[0, 0, 0], [2, 1, 0]], atol=1e-6)
    # The default framing frames both objects, for the size asked for.
    pixels = corners_in_view(scene)
    assert np.all(pixels > 0) and np.all(pixels < 512)
    wide = glphong.load_scene(path, width=320, height=200)
    assert (wide.camera.width, wide.camera.height) == (320, 200)
    pixels = corners_in_view(wide)
    assert np.all(pixels > 0) and np.all(pixels < (320, 200))


def test_texture_coordinate_test_uv_origin_bottom_left_v_up():
    """TextureCoordinateTest: each quad shows the part of the texture where it sits. With uv's
    origin at the texture's bottom-left and v up (docs/conventions.md section 10), the upper quads take the
    texture's upper half (v > 0.5), the lower ones its lower half; u follows the names (the
    model is seen from -z, so its right is -x)."""
    path = sample("TextureCoordinateTest")
    objects, _ = load_objects(path)
    by_name = {o.name: o for o in objects}
    assert set(by_name) == {
        "BackPlaneNode",
        "TopLeftNode",
        "TopRightNode",
        "BottomLeftNode",
        "BottomRightNode",
    }
    for name, obj in by_name.items():
        mat = obj.material
        assert mat.two_sided  # doubleSided: true
        if name == "BackPlaneNode":
            assert obj.mesh.uv is None and mat.texture is None
            assert mat.color.tolist() == [0.5, 0.5, 0.5]
            continue
        y = obj.mesh.vertices[:, 1].mean()
        u, v = obj.mesh.uv.mean(0)
        assert (y > 0) == name.startswith("Top") == (v > 0.5), name
        assert name.endswith("RightNode") == (u > 0.5), name
        assert mat.texture is by_name["TopLeftNode"].material.texture  # one image, one Texture
    # baseColorFactor as written (trimesh keeps 8-bit values: 0.2 would come back as 51/255).
    assert by_name["BottomLeftNode"].material.color.tolist() == [0.0, 0.2, 1.0]
    assert by_name["TopRightNode"].material.color.tolist() == [1.0, 0.1, 0.0]


@pytest.mark.parametrize("name", ["BoxTextured", "BoxVertexColors", "SimpleMeshes", "TextureCoordinateTest"])
def test_every_sample_loads_framed_and_lit_by_the_camera_rig(name):
    scene = glphong.load_scene(sample(name))
    assert scene.lights == glphong.default_lights()  # camera-fixed: stays in front in an orbit
    pixels = corners_in_view(scene)
    assert np.all(pixels > -1) and np.all(pixels < 513)


# -- files made here: node trees, cameras, samplers ----------------------------------------------


def nested_glb(tmp_path: Path) -> tuple:
    """A GLB of a node tree: a parent node (translate, rotate) with two children placing one box
    mesh (scale, translate), and a third placing a sphere at the top level."""
    import trimesh

    scene = trimesh.Scene()
    box = trimesh.creation.box(extents=(1, 2, 3))
    ball = trimesh.creation.icosphere(1)
    parent = glphong.transforms.translate(1, 2, 3) @ glphong.transforms.rotate(30, (0, 1, 0))
    a = glphong.transforms.scale(2, 1, 1)
    b = glphong.transforms.translate(0, 5, 0) @ glphong.transforms.rotate(-45, (1, 0, 0))
    c = glphong.transforms.translate(-4, 0, 0)
    scene.graph.update(frame_from=scene.graph.base_frame, frame_to="parent", matrix=parent)
    scene.add_geometry(box, geom_name="box", node_name="a", parent_node_name="parent", transform=a)
    scene.graph.update(frame_from="parent", frame_to="b", matrix=b, geometry="box")
    scene.add_geometry(ball, geom_name="ball", node_name="c", transform=c)
    path = tmp_path / "tree.glb"
    path.write_bytes(scene.export(file_type="glb"))
    return path, {"a": parent @ a, "b": parent @ b, "c": c}


def test_a_node_tree_composes_transforms_parent_to_child_and_shares_the_mesh(tmp_path):
    path, expected = nested_glb(tmp_path)
    header = read_json(path)
    assert any(n.get("children") for n in header["nodes"])  # the file holds a real tree
    objects, _ = load_objects(path)
    by_name = {o.name: o for o in objects}
    assert {"a", "b", "c"} <= set(by_name)
    for name, matrix in expected.items():
        np.testing.assert_allclose(by_name[name].transform, matrix, atol=1e-6)
    assert by_name["a"].mesh is by_name["b"].mesh and by_name["c"].mesh is not by_name["a"].mesh
    # The default framing takes every object's world box.
    scene = glphong.load_scene(path)
    boxes = np.array([o.world_bounds() for o in scene.objects])
    np.testing.assert_allclose(scene.bounds(), [boxes[:, 0].min(0), boxes[:, 1].max(0)])
    pixels = corners_in_view(scene)
    assert np.all(pixels > 0) and np.all(pixels < 512)
    # load_mesh wants a file of one mesh, and says where the objects are.
    with pytest.raises(glphong.SceneFileError, match=r"tree.glb: holds [34] objects, expected one mesh"):
        load_mesh(path)


def test_a_perspective_camera_under_a_transformed_parent_is_used(tmp_path):
    path = write_gltf(
        tmp_path,
        camera={
            "type": "perspective",
            "perspective": {"yfov": 0.6, "znear": 0.1, "zfar": 100, "aspectRatio": 1.5},
        },
        camera_nodes=[{"translation": [0, 0, 4]}, {"rotation": [0, 0, 0, 1], "translation": [0, 1, 0]}],
    )
    scene = glphong.load_scene(path)
    cam = scene.camera
    np.testing.assert_allclose(cam.eye, [0, 1, 4])  # parent then child
    np.testing.assert_allclose(cam.forward, [0, 0, -1], atol=1e-12)  # a camera looks along its -z
    np.testing.assert_allclose(cam.up, [0, 1, 0], atol=1e-12)
    assert math.isclose(cam.fov_y, math.degrees(0.6)) and (cam.near, cam.far) == (0.1, 100.0)
    assert not cam.orthographic and (cam.width, cam.height) == (512, 341)  # its aspectRatio
    # The quad is in front of it: its corners project inside the picture.
    assert np.all(corners_in_view(scene) > 0)


def test_an_orthographic_camera_and_a_rotated_camera_node(tmp_path):
    half = math.sqrt(0.5)
    path = write_gltf(
        tmp_path,
        camera={
            "type": "orthographic",
            "orthographic": {"xmag": 2.0, "ymag": 1.5, "znear": 0.01, "zfar": 50},
        },
        camera_nodes=[{"translation": [5, 0, 0], "rotation": [0, half, 0, half]}],
    )  # 90 deg about y
    cam = glphong.load_scene(path).camera
    assert cam.orthographic and cam.height_world == 3.0  # ymag is half the height
    assert (cam.width, cam.height) == (512, 384)  # xmag / ymag
    np.testing.assert_allclose(cam.eye, [5, 0, 0])
    np.testing.assert_allclose(cam.forward, [-1, 0, 0], atol=1e-12)  # -z turned to -x
    assert (cam.near, cam.far) == (0.01, 50.0)


@pytest.mark.parametrize(
    "codes, modes",
    [
        ((33071, 33648), ("clamp", "mirror")),
        ((10497, 33071), ("repeat", "clamp")),
        (None, ("repeat", "repeat")),
    ],
)
def test_the_samplers_wrap_modes_are_kept(tmp_path, codes, modes):
    sampler = None if codes is None else {"wrapS": codes[0], "wrapT": codes[1]}
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        sampler=sampler,
    )
    (obj,), _ = load_objects(path)
    assert obj.material.texture.wrap == modes
    # The texture as stored (row 0 on top), and uv flipped to v up: the top-left texel, red,
    # sits at uv (0, 1) and the corner (-1, 1, 0) of the quad.
    assert obj.material.texture.image[0, 0].tolist() == [255, 0, 0]
    corner = int(np.argmin(np.abs(obj.mesh.vertices - [-1, 1, 0]).sum(1)))
    np.testing.assert_allclose(obj.mesh.uv[corner], [0, 1])


def test_the_files_normals_are_used_as_given(tmp_path):
    tilted = np.tile([0.0, 0.6, 0.8], (4, 1))  # not the quad's own normal (0, 0, 1)
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        normals=tilted,
    )
    (obj,), _ = load_objects(path)
    np.testing.assert_allclose(obj.mesh.normals, tilted, atol=1e-7)
    (plain,), _ = load_objects(
        write_gltf(
            tmp_path,
            camera={"type": "perspective", "perspective": {"yfov": 0.5}},
            camera_nodes=[{"translation": [0, 0, 5]}],
            name="plain.gltf",
        )
    )
    np.testing.assert_allclose(plain.mesh.normals, np.tile([0.0, 0.0, 1.0], (4, 1)), atol=1e-12)


def test_metallic_roughness_and_double_sided_by_the_rule(tmp_path):
    material = {
        "pbrMetallicRoughness": {
            "baseColorFactor": [0.25, 0.5, 0.75, 0.5],
            "metallicFactor": 0.0,
            "roughnessFactor": 0.5,
        },
        "doubleSided": True,
    }
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        material=material,
    )
    (obj,), _ = load_objects(path)
    mat = obj.material
    assert mat.color.tolist() == [0.25, 0.5, 0.75] and mat.texture is None and mat.two_sided
    assert (mat.ka, mat.kd) == (0.1, 1.0)
    assert math.isclose(mat.ks, 0.6 * 0.04 * 0.5 * (8 + 2)) and math.isclose(mat.shininess, 0.5**-3)


def test_a_texture_on_another_uv_set_is_left_out_with_a_warning(tmp_path):
    material = {"name": "second", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 1}}}
    path = write_gltf(
        tmp_path,
        camera={"type": "perspective", "perspective": {"yfov": 0.5}},
        camera_nodes=[{"translation": [0, 0, 5]}],
        material=material,
    )
    with pytest.warns(RuntimeWarning, match="'second'.*TEXCOORD_1; only TEXCOORD_0 is read"):
        (obj,), _ = load_objects(path)
    assert obj.material.texture is None


def test_the_rule_at_its_ends():
    smooth_metal = phong_from_pbr((1, 0.8, 0.2), metallic=1.0, roughness=0.0)
    assert (smooth_metal.kd, smooth_metal.ks, smooth_metal.shininess) == (0.0, 16.0, 1000.0)
    rough_plastic = phong_from_pbr((0.2, 0.2, 0.2), metallic=0.0, roughness=1.0)
    assert (rough_plastic.kd, rough_plastic.ks, rough_plastic.shininess) == (1.0, 0.0, 1.0)
    rough_metal = phong_from_pbr((0.2, 0.2, 0.2))  # glTF's defaults: metallic 1, roughness 1
    assert (rough_metal.kd, rough_metal.ks, rough_metal.shininess) == (0.4, 0.0, 1.0)
    # Out-of-range factors are clipped to glTF's [0, 1].
    assert phong_from_pbr((2, -1, 0.5), metallic=3, roughness=-1).color.tolist() == [1.0, 0.0, 0.5]


def test_broken_gltf_files_name_the_file(tmp_path):
    bad = tmp_path / "bad.gltf"
    bad.write_text("{ not json")
    with pytest.raises(glphong.SceneFileError, match="bad.gltf"):
        glphong.load_scene(bad)
    short = tmp_path / "short.glb"
    short.write_bytes(b"glTF\x02\x00\x00\x00")
    with pytest.raises(glphong.SceneFileError, match="short.glb"):
        glphong.load_scene(short)


def test_from_trimesh_scene_and_framed_scene_take_trimesh_objects():
    import trimesh

    tm = trimesh.Scene()
    box = trimesh.creation.box()
    tm.add_geometry(box, node_name="left", transform=glphong.transforms.translate(-2, 0, 0))
    tm.add_geometry(
        box, node_name="right", geom_name="box_again", transform=glphong.transforms.translate(2, 0, 0)
    )
    objects = glphong.readers.meshes.from_trimesh_scene(tm)
    assert sorted(o.name for o in objects) == ["left", "right"]
    scene = glphong.framing.framed_scene(tm)
    np.testing.assert_allclose(scene.bounds(), [[-2.5, -0.5, -0.5], [2.5, 0.5, 0.5]])
    # A node scaled to nothing (a hidden one) is not drawn.
    tm.graph.update(
        frame_from=tm.graph.base_frame,
        frame_to="hidden",
        geometry="box_again",
        matrix=np.diag([0.0, 1, 1, 1]),
    )
    assert sorted(o.name for o in glphong.readers.meshes.from_trimesh_scene(tm)) == ["left", "right"]
    one = glphong.framing.framed_scene(box)
    assert len(one.objects) == 1 and one.mesh.faces.shape == (12, 3)
    with pytest.raises(glphong.InvalidTypeError, match="scene: expected a trimesh.Scene"):
        glphong.readers.meshes.from_trimesh_scene(object())


# -- rendering (several objects, directional lights: after the renderers draw them) ----------------


@needs_scene_renderer
@pytest.mark.parametrize("name", ["BoxTextured", "BoxVertexColors", "SimpleMeshes", "TextureCoordinateTest"])
def test_every_sample_renders_alike_on_the_gpu_and_the_oracle(name, gpu_renderer):
    from glphong.cpu import render_cpu

    scene = glphong.load_scene(sample(name))
    scene = glphong.Scene(
        scene.objects,
        glphong.framing.default_camera(scene, 160, 120),
        scene.lights,
        scene.material,
        scene.ambient,
        scene.background,
    )
    for shading in ("phong", "gouraud", "flat"):
        gpu = gpu_renderer.render(scene, shading)
        cpu = render_cpu(scene, shading)
        diff = glphong.compare(gpu, cpu)
        assert diff.frac_over(2 / 255) <= 0.005, (name, shading, diff)
        assert np.mean(np.any(gpu > 0.02, axis=2)) > 0.05  # something lit is in the picture


@needs_scene_renderer
def test_texture_coordinate_test_shows_its_quadrants_where_they_are(gpu_renderer):
    """Seen from -z (the sample's intended view: image right is world -x) under ambient light
    only, each quad shows its material's colour times its texels where its name says."""
    scene = glphong.load_scene(sample("TextureCoordinateTest"))
    lo, hi = scene.bounds()
    centre = (lo + hi) / 2
    camera = glphong.Camera(centre + (0, 0, -6), centre, (0, 1, 0), fov_y=30, width=128, height=128)
    objects = [
        glphong.Object(o.mesh, dataclasses.replace(o.material, ka=1.0), o.transform, o.name)
        for o in scene.objects
    ]
    image = gpu_renderer.render(glphong.Scene(objects, camera, lights=[], ambient=(1, 1, 1)), "phong")

    def median(rows, cols):
        return np.median(image[rows, cols].reshape(-1, 3), axis=0)

    top, bottom, left, right = slice(24, 48), slice(80, 104), slice(24, 48), slice(80, 104)
    r, g, b = median(top, left)  # TopLeft: yellow (1, 1, 0)
    assert r > 0.2 and g > 0.2 and b < 0.02
    r, g, b = median(top, right)  # TopRight: red (1, 0.1, 0)
    assert r > 0.2 and g < 0.5 * r and b < 0.02
    r, g, b = median(bottom, left)  # BottomLeft: blue (0, 0.2, 1)
    assert b > 0.2 and r < 0.02
    r, g, b = median(bottom, right)  # BottomRight: green (0, 1, 0)
    assert g > 0.2 and r < 0.02 and b < 0.02
