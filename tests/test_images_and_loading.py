"""PNG output and scene loading (issue 2)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong.course_files import course_dict, course_scene
from glphong.images import to_uint8

from support.course import small_course_dict
from support.renderers import needs_scene_renderer


def test_png_is_8_bit_rgb_with_round_255_i(tmp_path):
    image = np.zeros((2, 3, 3), np.float32)
    image[0, 0] = (0.5, 1 / 255 * 0.49, 1 / 255 * 0.51)
    image[1, 2] = (1.0, 0.2, 0.999)
    path = glphong.save_png(image, tmp_path / "x.png")
    back = np.asarray(Image.open(path))
    assert back.dtype == np.uint8 and back.shape == (2, 3, 3)
    assert back[0, 0].tolist() == [128, 0, 1] and back[1, 2].tolist() == [255, 51, 255]
    assert Image.open(path).mode == "RGB"
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's private 0600


def test_png_failure_leaves_nothing_behind(tmp_path):
    target = tmp_path / "out.png"
    with pytest.raises(ValueError, match="image"):
        glphong.save_png(np.full((4, 4, 3), np.nan), target)
    with pytest.raises(ValueError, match=r"image: expected values in \[0, 1\]"):
        glphong.save_png(np.full((4, 4, 3), 2.0), target)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        glphong.save_png(np.zeros((4, 4, 3)), tmp_path / "no" / "such" / "dir.png")
    assert os.listdir(tmp_path) == []


def test_png_replaces_an_existing_file_only_when_complete(tmp_path, monkeypatch):
    target = tmp_path / "out.png"
    glphong.save_png(np.zeros((4, 4, 3)), target)
    before = target.read_bytes()

    from PIL import Image as PILImage

    def boom(self, fp, *a, **k):
        fp.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(PILImage.Image, "save", boom)
    with pytest.raises(glphong.GlphongError, match="No space left"):
        glphong.save_png(np.ones((4, 4, 3)), target)
    assert target.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["out.png"]


def test_to_uint8_checks_shape():
    with pytest.raises(ValueError, match=r"image: expected shape \(H, W, 3\)"):
        to_uint8(np.zeros((4, 4)))


def test_course_npy_becomes_a_pinhole_scene(tmp_path):
    d = small_course_dict()
    path = tmp_path / "scene.npy"
    np.save(path, d, allow_pickle=True)
    scene = glphong.load_scene(path)
    assert (scene.camera.width, scene.camera.height) == (160, 120)
    assert np.isclose(np.tan(np.radians(scene.camera.fov_y) / 2), 6 / 70)
    assert np.isclose(np.tan(np.radians(scene.camera.fov_x) / 2), 8 / 70)
    assert len(scene.lights) == 2 and scene.lights[1].intensity.tolist() == [1, 0, 0]
    assert scene.material.shininess == 1.0 and scene.mesh.vertices.shape == (162, 3)
    assert scene.background.tolist() == [1, 1, 1]


def assert_course_round_trip(scene: glphong.Scene):
    back = course_scene(course_dict(scene))
    a, b = scene.camera, back.camera
    assert (a.eye.tolist(), a.target.tolist(), a.up.tolist(), a.width, a.height) == (
        b.eye.tolist(),
        b.target.tolist(),
        b.up.tolist(),
        b.width,
        b.height,
    )
    np.testing.assert_allclose(b.projection_matrix(1, 10), a.projection_matrix(1, 10), rtol=1e-12)
    assert back.lights == scene.lights and back.material == scene.material
    assert back.ambient.tolist() == scene.ambient.tolist()
    assert back.background.tolist() == scene.background.tolist()
    assert np.array_equal(back.mesh.vertices, scene.mesh.vertices)
    assert np.array_equal(back.mesh.faces, scene.mesh.faces)
    np.testing.assert_allclose(back.surface_colors(), scene.surface_colors(), rtol=0, atol=1e-15)
    return back


def test_course_dict_is_the_inverse_of_course_scene(tmp_path):
    import trimesh

    sphere = trimesh.creation.icosphere(1, radius=2.0)
    v = np.asarray(sphere.vertices)
    mesh = glphong.Mesh(v, np.asarray(sphere.faces), colors=0.5 + 0.4 * v / 2)
    lights = (glphong.PointLight((3, 4, 5), (0.9, 0.8, 0.7)), glphong.PointLight((-4, 1, 2), 0.25))
    material = glphong.Material(0.3, 0.6, 0.4, 17.0)
    # A camera by vertical field of view (fov_x from the aspect) on a wide image ...
    camera = glphong.Camera((1, 2, 9), (0.5, 0, 0), (0.1, 1, 0), fov_y=33.0, width=160, height=90)
    scene = glphong.Scene(mesh, camera, lights, material, (0.1, 0.2, 0.3), (0.9, 0.8, 0.7))
    back = assert_course_round_trip(scene)
    assert back.mesh.colors is not None
    # ... and a pinhole, whose fields of view come back as they were.
    pinhole = glphong.Camera.pinhole((0, 0, 12), (0, 0, 0), (0, 1, 0), 50, 20, 10, 120, 90)
    back = assert_course_round_trip(glphong.Scene(mesh, pinhole, lights[:1], material))
    assert np.isclose(back.camera.fov_x, pinhole.fov_x) and np.isclose(back.camera.fov_y, pinhole.fov_y)
    # A mesh without colours: its surface colours (the material's) are the file's colours.
    plain = glphong.Scene(
        glphong.Mesh(v, np.asarray(sphere.faces)), camera, (), glphong.Material(color=(0.2, 0.4, 0.6))
    )
    assert course_dict(plain)["vertex_colors"].shape == (3, len(v))
    np.testing.assert_allclose(
        course_scene(course_dict(plain)).mesh.colors, np.broadcast_to((0.2, 0.4, 0.6), v.shape)
    )
    # It is a course file: the keys of docs/conventions.md section 7, and load_scene reads it back.
    path = tmp_path / "scene.npy"
    np.save(path, course_dict(scene), allow_pickle=True)
    assert sorted(np.load(path, allow_pickle=True).item()) == sorted(glphong.course_files.COURSE_KEYS)
    assert glphong.load_scene(path).camera.width == 160


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.pop("focal"), "missing key.*focal"),
        (lambda d: d.update(verts=d["verts"].T), r"verts: expected shape \(3, Nv\)"),
        (
            lambda d: d.update(verts=[[1.0, 2.0], [3.0]]),
            r": verts: expected numbers of shape \(3, Nv\), "
            r"got something NumPy cannot read",
        ),
        (lambda d: d.update(face_indices=d["face_indices"] > 0), r": face_indices: expected numbers"),
        (lambda d: d.update(face_indices=d["face_indices"] + 10_000), "face"),
        (lambda d: d.update(M=12.5), "M: expected a whole number"),
        (lambda d: d.update(light_intensities=np.ones((3, 3))), "light_positions, light_intensities"),
        # Errors of the camera, the lights, the material and the scene name the file's keys too.
        (lambda d: d.update(cam_lookat=d["cam_eye"]), ": cam_eye, cam_lookat: expected two different"),
        (lambda d: d.update(cam_up=np.array([0, 0, 2.0])), ": cam_up: expected a direction not parallel"),
        (lambda d: d.update(M=0), r": M: expected an integer >= 1"),
        (lambda d: d.update(N=glphong.scene.MAX_IMAGE_SIDE + 1), r": N: expected an integer <= "),
        (lambda d: d.update(W=0.0), r": W: expected a value > 0"),
        (lambda d: d.update(n=-1), r": n: expected a value >= 0"),
        (
            lambda d: d["light_intensities"].__setitem__((1, 0), -1),
            r": light_intensities: expected values >= 0",
        ),
        (lambda d: d.update(Ia=-d["Ia"]), r": Ia: expected values >= 0"),
        (lambda d: d.update(bg_color=d["bg_color"] * 2), r": bg_color: expected values in \[0, 1\]"),
    ],
)
def test_bad_course_files_name_the_file_and_the_key(tmp_path, change, message):
    d = small_course_dict()
    change(d)
    path = tmp_path / "bad.npy"
    np.save(path, d, allow_pickle=True)
    with pytest.raises(glphong.SceneFileError, match=message) as info:
        glphong.load_scene(path)
    assert str(path) in str(info.value)


def test_unreadable_and_missing_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        glphong.load_scene(tmp_path / "nothing.obj")
    corrupt = tmp_path / "corrupt.npy"
    corrupt.write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(glphong.SceneFileError, match="corrupt.npy: not a readable .npy"):
        glphong.load_scene(corrupt)
    (tmp_path / "notes.txt").write_text("hi")
    with pytest.raises(glphong.SceneFileError, match="unknown file type '.txt'"):
        glphong.load_scene(tmp_path / "notes.txt")
    bad_obj = tmp_path / "bad.obj"
    bad_obj.write_text("this is not an obj file\n")
    with pytest.raises(glphong.SceneFileError, match="bad.obj"):
        glphong.load_scene(bad_obj)


@needs_scene_renderer  # mesh files are lit by the camera-fixed directional rig
def test_a_mesh_file_is_framed_and_lit(tmp_path):
    import trimesh

    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(2, 1, 1)).export(path)
    scene = glphong.load_scene(path)
    image = glphong.render(scene)
    lit = np.any(image > 0.5 / 255, axis=2)
    rows, cols = np.nonzero(lit)
    # Framed: the object is in view, roughly centred, and neither tiny nor cut off.
    assert 0.05 < lit.mean() < 0.8
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < 511 and cols.max() < 511
    assert abs(cols.mean() - 256) < 60 and abs(rows.mean() - 256) < 60
    assert len(scene.lights) >= 2


def test_course_scene_file_renders(course_path):
    scene = glphong.load_scene(course_path)
    assert scene.mesh.faces.shape == (9999, 3)
    image = glphong.render(scene)
    assert image.shape == (512, 512, 3)
    assert np.mean(np.all(image == 1.0, axis=2)) > 0.3  # white background around the dog


def test_gamma_encodes_float_and_uint8_images_alike(tmp_path):
    f = np.full((2, 2, 3), 0.25)
    u = np.full((2, 2, 3), 64, np.uint8)  # 64/255 = 0.251
    a = np.asarray(Image.open(glphong.save_png(f, tmp_path / "f.png", gamma=2.0)))
    b = np.asarray(Image.open(glphong.save_png(u, tmp_path / "u.png", gamma=2.0)))
    assert a[0, 0, 0] == round(255 * 0.25**0.5) and abs(int(b[0, 0, 0]) - int(a[0, 0, 0])) <= 1
    with pytest.raises(glphong.GlphongError, match="image"):
        glphong.save_png([[1, 2], [3]], tmp_path / "bad.png", gamma=2.0)


def test_course_dict_takes_camera_fixed_point_lights_and_refuses_other_kinds():
    import dataclasses

    import trimesh

    ball = glphong.Mesh(trimesh.creation.icosphere(1).vertices, trimesh.creation.icosphere(1).faces)
    camera = glphong.Camera((0, 0, 5), (0, 0, 0))
    fixed = glphong.Scene(ball, camera, [glphong.PointLight((1, 0, 0), space="camera")])
    assert course_dict(fixed)["light_positions"].tolist() == [[1, 0, 5]]  # placed for the camera
    for light in (glphong.DirectionalLight((0, 0, -1)), glphong.PointLight((1, 1, 1), 1, (1, 0, 0.1))):
        with pytest.raises(
            glphong.InvalidValueError,
            match=r"^lights\[0\]: the course layout holds "
            r"point lights without attenuation",
        ):
            course_dict(dataclasses.replace(fixed, lights=[light]))
