"""Long runs and failure in the middle (issue 7): many frames with changing meshes, sizes and
shadings stay free of GL errors, flat in memory, and release their GPU objects."""

from __future__ import annotations

import dataclasses
import gc

import moderngl
import numpy as np
import pytest

import glphong

from support.analytic import icosphere_mesh, sphere_scene

FACTORIES = (
    "buffer",
    "vertex_array",
    "program",
    "renderbuffer",
    "depth_renderbuffer",
    "framebuffer",
    "texture",
)


@pytest.fixture
def gl_objects(monkeypatch):
    """Every moderngl object made while the test runs (kept alive here, so a dropped but
    unreleased object still counts as live)."""
    made = []
    for name in FACTORIES:
        original = getattr(moderngl.Context, name)

        def factory(self, *a, _original=original, **k):
            obj = _original(self, *a, **k)
            made.append(obj)
            return obj

        monkeypatch.setattr(moderngl.Context, name, factory)

    def live() -> int:
        return sum(not isinstance(o.mglo, moderngl.InvalidObject) for o in made)

    return live


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    import resource

    return pages * resource.getpagesize() / 2**20


def test_two_thousand_renders_stay_flat(gl_objects):
    r = glphong.Renderer("auto")
    if r.backend == "cpu":
        pytest.skip("no OpenGL backend")
    meshes = [icosphere_mesh(s) for s in (0, 1, 2, 3)]
    shadings = ("phong", "gouraud", "flat")
    sizes = ((32, 24), (48, 48), (64, 40), (24, 64), (80, 60), (40, 32))
    base = sphere_scene(1)
    peak_live = 0
    rss_after_warmup = None
    for i in range(2000):
        if i % 50 == 0:  # a new Mesh object now and then: old buffers must be released
            meshes[i // 50 % 4] = icosphere_mesh(i // 50 % 4)
        w, h = sizes[i % len(sizes)]
        cam = dataclasses.replace(base.camera, width=w, height=h, eye=np.array([np.sin(i), 0.5, 3.0]))
        lights = base.lights[: 1 + i % 2]
        scene = dataclasses.replace(base, mesh=meshes[i % 4], camera=cam, lights=lights)
        image = r.render(scene, shadings[i % 3])
        assert image.shape == (h, w, 3)
        if i == 300:
            gc.collect()
            rss_after_warmup = rss_mb()
            live_after_warmup = gl_objects()
        if i > 300:
            peak_live = max(peak_live, gl_objects())
    gc.collect()
    growth = rss_mb() - rss_after_warmup
    assert growth < 50, f"resident memory grew {growth:.1f} MB after warm-up"
    # Bounded by the caches (meshes, framebuffers, programs), not by the number of frames.
    assert peak_live <= live_after_warmup + 20, (live_after_warmup, peak_live)
    assert r._gpu.ctx.error == "GL_NO_ERROR"
    r.close()
    assert gl_objects() == 0, "objects left after close()"


def test_changing_scenes_of_textured_objects_stay_flat(gl_objects):
    """Scenes of several objects that change every frame (camera, transforms, materials), with
    new meshes and textures now and then: memory and live GL objects stay flat (the mesh and
    texture caches are bounded and release what died)."""
    from glphong.transforms import rotate, translate

    from support.objects import checker_texture, grid_mesh

    r = glphong.Renderer("auto")
    if r.backend == "cpu":
        pytest.skip("no OpenGL backend")
    rng = np.random.default_rng(0)
    base = sphere_scene(1, width=48, height=40)
    meshes = [icosphere_mesh(1), grid_mesh(4, 1.0, (0, 2))]
    textures = [checker_texture("repeat"), checker_texture(("mirror", "clamp"))]
    rss_after_warmup = live_after_warmup = None
    peak_live = 0
    for i in range(800):
        if i % 25 == 0:  # new meshes and textures now and then: the old ones must go
            slot = i // 25 % 2
            meshes[slot] = icosphere_mesh(i // 25 % 3) if slot == 0 else grid_mesh(4 + i // 50 % 3)
            textures[slot] = checker_texture(("repeat", "mirror")[slot])
        objects = [
            glphong.Object(
                meshes[k % 2],
                glphong.Material(ks=0.1 * (i % 7), texture=textures[k % 2], two_sided=bool(k % 2)),
                translate(*rng.uniform(-1, 1, 3)) @ rotate(float(i), (0, 1, 0)),
            )
            for k in range(1 + i % 6)
        ]
        cam = dataclasses.replace(base.camera, eye=np.array([np.sin(i / 9), 0.5, 3.5]))
        scene = glphong.Scene(objects, cam, base.lights[: 1 + i % 2])
        assert r.render(scene, ("phong", "gouraud", "flat")[i % 3]).shape == (40, 48, 3)
        if i == 200:
            gc.collect()
            rss_after_warmup, live_after_warmup = rss_mb(), gl_objects()
        if i > 200:
            peak_live = max(peak_live, gl_objects())
    gc.collect()
    growth = rss_mb() - rss_after_warmup
    assert growth < 40, f"resident memory grew {growth:.1f} MB after warm-up"
    assert peak_live <= live_after_warmup + 20, (live_after_warmup, peak_live)
    counts = r._gpu.object_count()
    assert counts["meshes"] <= 4 and counts["textures"] <= 4, counts
    assert r._gpu.ctx.error == "GL_NO_ERROR"
    r.close()
    assert gl_objects() == 0, "objects left after close()"


def test_two_renderers_alive_at_once():
    a, b = glphong.Renderer("auto"), glphong.Renderer("auto")
    try:
        s1 = sphere_scene(2, width=40, height=40)
        s2 = dataclasses.replace(s1, background=(0, 0, 1))
        for _ in range(3):
            x, y = a.render(s1), b.render(s2)
            assert np.allclose(x[0, 0], 0) and np.allclose(y[0, 0], (0, 0, 1))
        b.close()
        assert a.render(s1).shape == (40, 40, 3)
    finally:
        a.close()
        b.close()


def test_a_renderer_keeps_working_after_an_exception_mid_frame(monkeypatch):
    r = glphong.Renderer("auto")
    if r.backend == "cpu":
        pytest.skip("no OpenGL backend")
    scene = sphere_scene(2, width=48, height=48)
    good = r.render(scene)
    calls = {"n": 0}
    original = moderngl.VertexArray.render

    def flaky(self, *a, **k):
        calls["n"] += 1
        raise RuntimeError("simulated driver failure in the middle of a frame")

    monkeypatch.setattr(moderngl.VertexArray, "render", flaky)
    with pytest.raises(RuntimeError, match="simulated"):
        r.render(scene)
    monkeypatch.setattr(moderngl.VertexArray, "render", original)
    again = r.render(scene)
    assert calls["n"] == 1
    assert np.array_equal(good, again)
    # A caller's uniform that glphong sets itself is refused, and the next frame is fine too.
    with pytest.raises(glphong.InvalidValueError, match="'u_ka' are set from the scene"):
        r.render(scene, uniforms={"u_ka": "not a number"})
    assert np.array_equal(good, r.render(scene))
    r.close()


def test_a_wrong_value_for_a_uniform_of_your_own_is_a_clear_error(tmp_path):
    (tmp_path / "warp.vert").write_text(
        "#version 330 core\nin vec3 in_position;\nuniform mat4 u_mvp;\n"
        "void main() { gl_Position = u_mvp * vec4(in_position, 1.0); }\n"
    )
    (tmp_path / "warp.frag").write_text(
        "#version 330 core\nuniform float u_warp;\nout vec4 f;\n"
        "void main() { f = vec4(u_warp, 0.0, 0.0, 1.0); }\n"
    )
    r = glphong.Renderer("auto", shader_dir=tmp_path)
    if r.backend == "cpu":
        pytest.skip("no OpenGL backend")
    scene = sphere_scene(1, width=16, height=16)
    for bad in ("abc", (1.0, 2.0, 3.0)):
        with pytest.raises(
            glphong.InvalidValueError, match=r"uniforms\['u_warp'\]: expected a value for a float"
        ):
            r.render(scene, "warp", uniforms={"u_warp": bad})
    image = r.render(scene, "warp", uniforms={"u_warp": 0.5})
    assert abs(image[8, 8, 0] - 128 / 255) < 1e-6
    r.close()


def test_degenerate_duplicate_and_unused_geometry_renders_without_nan():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0], [1, 0, 0], [5, 5, 5], [0.5, 0.5, 0]], float)
    f = np.array([[0, 1, 2], [3, 4, 2], [0, 0, 1], [0, 1, 4], [1, 6, 6]])  # duplicates, zero-area
    mesh = glphong.Mesh(v, f)
    assert np.all(np.isfinite(mesh.normals))
    cam = glphong.Camera((0.3, 0.3, 2), (0.3, 0.3, 0), width=40, height=40)
    scene = glphong.Scene(mesh, cam, [glphong.PointLight((0, 0, 3))])
    for backend in ("auto", "cpu"):
        for shading in ("phong", "gouraud", "flat"):
            img = glphong.render(scene, shading, backend=backend)
            assert np.all(np.isfinite(img)) and img.max() > 0.1


def test_the_mesh_cache_counts_the_tangent_buffer_a_normal_map_adds(gpu_renderer):
    """The mesh cache's bytes are the sum of its buffers', the tangents (made on the first
    normal-mapped draw) included, and go back to 0 when the mesh dies."""
    from support.objects import grid_mesh

    gpu = gpu_renderer._gpu
    gpu._meshes.trim(set())
    start = gpu._meshes.nbytes
    mesh = grid_mesh(5, 1.0)
    bumps = np.full((4, 4, 3), (128, 128, 255), np.uint8)
    cam = glphong.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0), width=16, height=16)
    plain = glphong.Scene([glphong.Object(mesh)], cam, [glphong.PointLight((0, 0, 3))])
    gpu_renderer.render(plain, "phong")
    buffers = gpu._meshes[id(mesh)]
    assert buffers.tangent is None and gpu._meshes.nbytes - start == buffers.nbytes
    untangled = buffers.nbytes
    mapped = dataclasses.replace(
        plain, objects=[glphong.Object(mesh, glphong.Material(normal_texture=bumps))]
    )
    gpu_renderer.render(mapped, "phong")
    assert buffers.tangent is not None and buffers.tangent.size == 16 * len(mesh.vertices)
    sizes = [b.size for b in (buffers.position, buffers.normal, buffers.uv, buffers.tangent, buffers.index)]
    assert buffers.nbytes == sum(sizes) == untangled + buffers.tangent.size
    assert gpu._meshes.nbytes - start == buffers.nbytes
    del plain, mapped, mesh, buffers
    gc.collect()
    gpu._meshes.trim(set())
    assert gpu._meshes.nbytes == start
