"""Property-based tests (issue 7): random valid scenes render without raising and the GPU
agrees with the CPU oracle; random invalid input raises only glphong errors; save_png never
leaves a file behind when it fails."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import glphong
from glphong.compare import compare

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
vec = st.tuples(finite, finite, finite)


@st.composite
def valid_scenes(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kind = draw(st.sampled_from(["soup", "blob"]))
    if kind == "soup":
        n = draw(st.integers(1, 40))
        centres = rng.uniform(-1, 1, (n, 1, 3))
        verts = (centres + rng.normal(0, 0.5, (n, 3, 3))).reshape(-1, 3)
        faces = np.arange(3 * n).reshape(n, 3)
    else:
        import trimesh

        sphere = trimesh.creation.icosphere(draw(st.integers(0, 3)))
        verts = np.asarray(sphere.vertices) * rng.uniform(0.5, 1.5, 3) + rng.normal(
            0, 0.05, sphere.vertices.shape
        )
        faces = np.asarray(sphere.faces)
    colors = rng.uniform(0, 1, (len(verts), 3)) if draw(st.booleans()) else None
    mesh = glphong.Mesh(verts, faces, colors=colors)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    distance = draw(st.floats(2.5, 8))
    eye = direction * distance
    up = rng.normal(size=3)
    assume(np.linalg.norm(np.cross(up / np.linalg.norm(up), direction)) > 0.05)
    cam = glphong.Camera(
        eye,
        rng.uniform(-0.3, 0.3, 3),
        up,
        fov_y=draw(st.floats(20, 90)),
        width=draw(st.integers(48, 112)),
        height=draw(st.integers(48, 112)),
    )
    lights = tuple(
        glphong.PointLight(rng.uniform(-6, 6, 3), rng.uniform(0, 1, 3))
        for _ in range(draw(st.integers(0, 5)))
    )
    mat = glphong.Material(
        ka=draw(st.floats(0, 1)),
        kd=draw(st.floats(0, 1)),
        ks=draw(st.floats(0, 1)),
        shininess=draw(st.floats(1, 100)),
        color=tuple(rng.uniform(0, 1, 3)),
    )
    return glphong.Scene(
        mesh, cam, lights, mat, ambient=tuple(rng.uniform(0, 0.5, 3)), background=tuple(rng.uniform(0, 1, 3))
    )


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much]
)
@given(scene=valid_scenes(), shading=st.sampled_from(["phong", "gouraud", "flat"]))
# A random camera may see nothing of a random mesh: that frame is compared all the same.
@pytest.mark.filterwarnings("ignore::glphong.EmptyImageWarning")
def test_random_valid_scenes_render_and_gpu_agrees_with_cpu(gpu_renderer, scene, shading):
    gpu = gpu_renderer.render(scene, shading)
    cpu = glphong.render(scene, shading, backend="cpu")
    assert gpu.shape == cpu.shape == (scene.camera.height, scene.camera.width, 3)
    assert np.all(np.isfinite(cpu)) and cpu.min() >= 0 and cpu.max() <= 1
    diff = compare(gpu, cpu)
    assert diff.frac_over(2 / 255) <= 0.005, diff.summary()


# Values that are wrong wherever a vector, an array or a coefficient is expected.
ragged = st.lists(st.lists(st.integers(-3, 6), min_size=1, max_size=3), min_size=2, max_size=4).filter(
    lambda rows: len({len(r) for r in rows}) > 1
)
junk = st.one_of(
    st.none(),
    st.text(max_size=5),
    st.just(object()),
    st.sampled_from([float("nan"), float("inf"), -float("inf")]),
    st.builds(lambda s: np.full(s, np.nan), st.sampled_from([(3,), (2, 3), (3, 3)])),
    st.just(np.zeros((0, 3))),
    ragged,
)


@settings(max_examples=150, deadline=None)
@given(
    which=st.sampled_from(["mesh_v", "mesh_f", "mesh_c", "camera", "light", "material", "scene"]), value=junk
)
def test_random_invalid_input_raises_a_glphong_error(which, value):
    assume(not (which == "mesh_c" and value is None))  # no colours at all is valid
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    f = np.array([[0, 1, 2]])
    make = {
        "mesh_v": lambda: glphong.Mesh(value, f),
        "mesh_f": lambda: glphong.Mesh(v, value),
        "mesh_c": lambda: glphong.Mesh(v, f, colors=value),
        "camera": lambda: glphong.Camera(value, (0, 0, 0)),
        "light": lambda: glphong.PointLight(value),
        "material": lambda: glphong.Material(ka=value),
        "scene": lambda: glphong.Scene(
            glphong.Mesh(v, f), glphong.Camera((0, 0, 3), (0, 0, 0)), ambient=value
        ),
    }[which]
    with pytest.raises(glphong.GlphongError):  # raised, and of no other kind
        make()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    shape=st.sampled_from([(4, 4, 3), (4, 4), (0, 4, 3), (2, 2, 4), (3, 5, 3)]),
    fill=st.sampled_from([0.5, -0.1, 1.5, np.nan, np.inf, 1.0]),
    dtype=st.sampled_from([np.float32, np.float64, np.uint8]),
)
def test_save_png_writes_a_whole_file_or_nothing(tmp_path_factory, shape, fill, dtype):
    folder = tmp_path_factory.mktemp("png")
    with np.errstate(invalid="ignore"):
        image = (
            np.full(shape, fill).astype(dtype)
            if dtype != np.uint8 or np.isfinite(fill)
            else np.zeros(shape, dtype)
        )
    target = folder / "out.png"
    try:
        glphong.save_png(image, target)
    except glphong.GlphongError:
        assert os.listdir(folder) == []
    else:
        from PIL import Image

        assert os.listdir(folder) == ["out.png"]
        assert np.asarray(Image.open(target)).shape == image.shape
