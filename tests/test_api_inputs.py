"""What a new user meets at the edges of the API: dtype names, shading in any case, trimesh
scenes everywhere a trimesh mesh goes (issue 19, rough edges)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import glphong


@pytest.fixture(scope="module")
def scene():
    import trimesh

    tm = trimesh.creation.icosphere(2)
    return glphong.Scene(tm, *glphong.default_view(tm, 24, 16))


@pytest.fixture(scope="module")
def cpu():
    with glphong.Renderer("cpu") as renderer:
        yield renderer


# -- dtype and shading ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["uint8", "u1", np.dtype("uint8"), "B"])
def test_dtype_names_give_uint8(cpu, scene, name):
    expected = cpu.render(scene, dtype=np.uint8)
    got = cpu.render(scene, dtype=name)
    assert got.dtype == np.uint8 and np.array_equal(got, expected)


@pytest.mark.parametrize("name", ["float32", "f4", np.dtype(np.float32)])
def test_dtype_names_give_float32(cpu, scene, name):
    got = cpu.render(scene, dtype=name)
    assert got.dtype == np.float32 and np.array_equal(got, cpu.render(scene))


@pytest.mark.parametrize("bad", ["float64", "int16", np.float64, "nonsense", None, True, 3])
def test_other_dtypes_are_refused_in_one_line(cpu, scene, bad):
    with pytest.raises(glphong.InvalidValueError) as caught:
        cpu.render(scene, dtype=bad)
    message = str(caught.value)
    assert message.startswith("dtype: expected numpy.float32 or numpy.uint8") and "\n" not in message
    assert message.endswith(f"got {bad!r}")


def test_render_function_takes_a_dtype(scene):
    u = glphong.render(scene, backend="cpu", dtype="uint8")
    assert u.dtype == np.uint8
    assert np.array_equal(u, glphong.images.to_uint8(glphong.render(scene, backend="cpu")))
    frame = glphong.render(scene, backend="cpu", outputs="color,depth", dtype=np.uint8)
    assert frame.color.dtype == np.uint8
    with pytest.raises(glphong.InvalidValueError, match="^dtype: expected"):
        glphong.render(scene, backend="cpu", dtype="float64")


@pytest.mark.parametrize("given, mode", [("Phong", "phong"), ("GOURAUD", "gouraud"), ("Flat", "flat")])
def test_shading_is_matched_in_any_case(cpu, scene, given, mode):
    assert np.array_equal(cpu.render(scene, given), cpu.render(scene, mode))
    assert np.array_equal(glphong.render(scene, given, backend="cpu"), cpu.render(scene, mode))


def test_an_unknown_shading_is_still_refused(cpu, scene):
    with pytest.raises(glphong.InvalidValueError, match="shading: expected one of 'phong'.*got 'Phongg'"):
        cpu.render(scene, "Phongg")


# -- trimesh scenes ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tm_scene():
    """A trimesh.Scene of two nodes: a box at x = -3 and a ball at x = +3."""
    import trimesh

    s = trimesh.Scene()
    shift = trimesh.transformations.translation_matrix
    s.add_geometry(trimesh.creation.box(), node_name="box", transform=shift([-3, 0, 0]))
    s.add_geometry(trimesh.creation.icosphere(2), node_name="ball", transform=shift([3, 0, 0]))
    return s


def test_from_trimesh_scene_is_at_the_top_level(tm_scene):
    assert "from_trimesh_scene" in glphong.__all__
    objects = glphong.from_trimesh_scene(tm_scene)
    assert sorted(o.name for o in objects) == ["ball", "box"]


def test_scene_takes_a_trimesh_scene(tm_scene):
    camera = glphong.Camera((0, 0, 12), (0, 0, 0), width=32, height=16)
    scene = glphong.Scene(tm_scene, camera)
    assert sorted(o.name for o in scene.objects) == ["ball", "box"]
    centres = sorted(float(o.transform[0, 3]) for o in scene.objects)
    assert centres == [-3.0, 3.0]


def test_frame_takes_a_trimesh_scene_and_sees_all_of_it(tm_scene):
    camera, lights = glphong.default_view(tm_scene, 64, 32)
    scene = glphong.Scene(tm_scene, camera, lights)
    ids = glphong.render(scene, backend="cpu", outputs="object_id").object_id
    assert set(np.unique(ids)) == {-1, 0, 1}  # both nodes drawn
    rows, cols = np.nonzero(ids >= 0)
    assert cols.min() > 0 and cols.max() < 63 and rows.min() > 0 and rows.max() < 31  # none cut off


def test_render_takes_a_trimesh_scene(tm_scene):
    image = glphong.render(tm_scene, backend="cpu", dtype="uint8")
    assert image.shape == (512, 512, 3)
    expected = glphong.render(
        glphong.framing.framed_scene(glphong.from_trimesh_scene(tm_scene)), backend="cpu"
    )
    assert np.array_equal(image, glphong.images.to_uint8(expected))
    with glphong.Renderer("cpu") as r:
        assert np.array_equal(r.render(tm_scene, dtype=np.uint8), image)


def test_the_refusal_names_trimesh_scene_and_from_trimesh_scene():
    with pytest.raises(glphong.InvalidTypeError, match="trimesh.Scene.*glphong.from_trimesh_scene"):
        glphong.render("model.glb", backend="cpu")


def test_show_takes_a_trimesh_scene(tm_scene):
    pytest.importorskip("IPython", reason="IPython is in the test extra")
    import base64
    import io

    from IPython.core.interactiveshell import InteractiveShell
    from IPython.utils.capture import capture_output

    InteractiveShell.instance()
    with capture_output() as captured:
        glphong.show(tm_scene)
    assert len(captured.outputs) == 1
    data = captured.outputs[0].data["image/png"]
    shown = np.asarray(Image.open(io.BytesIO(base64.b64decode(data) if isinstance(data, str) else data)))
    assert shown.shape == (512, 512, 3) and shown.any()
