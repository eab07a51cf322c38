"""The GPU renderer (issue 2): accuracy against the analytic sphere, backends agree,
orientation and framing, caching, custom shaders and their errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import glphong
from glphong.compare import compare

from support.analytic import icosphere_mesh, raycast_sphere, sphere_scene
from support.objects import three_objects


def covered(image: np.ndarray, background=(0, 0, 0)) -> np.ndarray:
    return np.any(np.abs(image - np.asarray(background)) > 0.5 / 255, axis=2)


def test_phong_icosphere_matches_analytic_sphere(gpu_renderer, artifacts):
    scene = sphere_scene(4)
    image = gpu_renderer.render(scene, "phong")
    reference, hit = raycast_sphere(scene, (0, 0, 0), 1.0)
    both = hit & covered(image)
    assert both.sum() > 0.9 * hit.sum()  # the icosphere covers (almost) the whole disc
    diff = compare(image, reference, mask=both)
    if diff.psnr < 40:
        glphong.save_png(np.concatenate([image, reference, diff.heatmap()], 1), artifacts / "sphere.png")
    assert diff.psnr >= 40.0, diff.summary()


def test_phong_beats_gouraud_on_a_coarse_sphere_with_a_tight_highlight(gpu_renderer):
    scene = sphere_scene(1, shininess=200.0, ks=0.9)
    reference, hit = raycast_sphere(scene, (0, 0, 0), 1.0)
    scores = {}
    for shading in ("phong", "gouraud"):
        image = gpu_renderer.render(scene, shading)
        scores[shading] = compare(image, reference, mask=hit & covered(image)).psnr
    assert scores["phong"] >= scores["gouraud"] + 3.0, scores


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_egl_and_osmesa_give_the_same_image(egl_renderer, osmesa_renderer, shading):
    scene = sphere_scene(3, width=200, height=150)
    a = egl_renderer.render(scene, shading)
    b = osmesa_renderer.render(scene, shading)
    # Each is really drawn by its own context (a draw landing in the wrong one proves nothing).
    assert egl_renderer.info["backend"] == "egl" and osmesa_renderer.info["backend"] == "osmesa"
    assert covered(a).sum() > 5000
    assert compare(a, b).max_abs <= 1 / 255 + 1e-6


def test_interleaved_backends_each_draw_their_own_scene(egl_renderer, osmesa_renderer):
    red = dataclasses.replace(sphere_scene(2, width=64, height=64), background=(1, 0, 0))
    blue = dataclasses.replace(red, background=(0, 0, 1))
    for _ in range(3):
        a = egl_renderer.render(red)
        b = osmesa_renderer.render(blue)
        assert np.allclose(a[0, 0], (1, 0, 0)) and np.allclose(b[0, 0], (0, 0, 1))


def _blob_centre(image):
    rows, cols = np.nonzero(covered(image))
    return rows.mean(), cols.mean()


def test_orientation_right_and_up_land_right_and_top(gpu_renderer):
    # The camera looks down -z from +z; world +x is the camera's right, +y its up.
    mesh = icosphere_mesh(2, radius=0.3, centre=(1.0, 0.8, 0.0))
    cam = glphong.Camera((0, 0, 5), (0, 0, 0), (0, 1, 0), fov_y=50, width=160, height=120)
    scene = glphong.Scene(mesh, cam, [glphong.PointLight((0, 0, 5))])
    row, col = _blob_centre(gpu_renderer.render(scene))
    assert col > 80 and row < 60, (row, col)
    # Looking from -z instead, world +x is on the image's left.
    cam2 = dataclasses.replace(cam, eye=np.array([0.0, 0.0, -5.0]))
    row, col = _blob_centre(gpu_renderer.render(dataclasses.replace(scene, camera=cam2)))
    assert col < 80 and row < 60, (row, col)


def test_framing_equals_pyvista(gpu_renderer, artifacts):
    pv = pytest.importorskip("pyvista", reason="PyVista is not installed (pip install pyvista)")
    import trimesh

    width, height = 240, 180
    eye, target, up, fov = (1.5, 2.0, 6.0), (0.3, 0.2, 0.0), (0.1, 1.0, 0.0), 38.0
    spheres = [((1.2, 0.9, 0.0), 0.25), ((-1.0, -0.6, 0.5), 0.3), ((0.2, 0.3, -1.0), 0.35)]
    parts = [trimesh.creation.icosphere(3, radius=r).apply_translation(c) for c, r in spheres]
    tm = trimesh.util.concatenate(parts)
    scene = glphong.Scene(
        glphong.Mesh(tm.vertices, tm.faces),
        glphong.Camera(eye, target, up, fov_y=fov, width=width, height=height),
        [glphong.PointLight(eye)],
        glphong.Material(color=(1, 0, 0)),
    )
    ours = covered(gpu_renderer.render(scene))

    plotter = pv.Plotter(off_screen=True, window_size=(width, height))
    plotter.disable_anti_aliasing()
    faces = np.hstack([np.full((len(tm.faces), 1), 3), tm.faces]).ravel()
    plotter.add_mesh(pv.PolyData(np.asarray(tm.vertices), faces), color="red", lighting=False)
    plotter.background_color = "black"
    plotter.camera.position, plotter.camera.focal_point, plotter.camera.up = eye, target, up
    plotter.camera.view_angle = fov
    plotter.camera.clipping_range = (1.0, 20.0)
    shot = plotter.screenshot(return_img=True)
    plotter.close()
    theirs = shot[..., 0].astype(int) > 128
    # VTK's close terminates the EGL display it shares with us; the renderer recovers.
    assert np.array_equal(covered(gpu_renderer.render(scene)), ours)
    iou = (ours & theirs).sum() / (ours | theirs).sum()
    if iou < 0.97:
        glphong.save_png(
            np.concatenate([ours, theirs], 1)[..., None].repeat(3, 2).astype(float), artifacts / "framing.png"
        )
    assert theirs.sum() > 1000
    assert iou >= 0.97, iou


def test_repeated_frames_reuse_programs_buffers_and_targets(gpu_renderer):
    scene = sphere_scene(3, width=128, height=96)
    gpu_renderer.render(scene)
    gpu = gpu_renderer._gpu
    programs = dict(gpu._programs)
    buffers = gpu._meshes[id(scene.mesh)]
    vbo = buffers.position
    for i in range(5):  # another camera, light and material: nothing new is made
        cam = dataclasses.replace(scene.camera, eye=np.array([0.3 * i, 0.5, 3.0]))
        frame = dataclasses.replace(
            scene,
            camera=cam,
            lights=(glphong.PointLight((i, 2, 3)), glphong.PointLight((-2, 1, i))),
            material=glphong.Material(ks=0.1 * i),
        )
        gpu_renderer.render(frame)
    assert gpu._programs == programs
    assert gpu._meshes[id(scene.mesh)] is buffers and buffers.position is vbo
    assert gpu_renderer.info["backend"] in ("egl", "osmesa")


def test_sixteen_lights_in_one_pass_add_up(gpu_renderer):
    # 16 equal lights at one place, each with a 16th of the intensity, light as one light does.
    base = sphere_scene(3, width=128, height=128, lights=(glphong.PointLight((2, 2, 3), (0.8, 0.8, 0.8)),))
    many = dataclasses.replace(
        base, lights=tuple(glphong.PointLight((2, 2, 3), (0.05, 0.05, 0.05)) for _ in range(16))
    )
    one = gpu_renderer.render(base)
    sixteen = gpu_renderer.render(many)
    assert compare(one, sixteen).max_abs <= 1 / 255 + 1e-6
    assert covered(one).sum() > 3000


def test_no_lights_gives_ambient_only(gpu_renderer):
    scene = dataclasses.replace(sphere_scene(3, width=64, height=64), lights=())
    image = gpu_renderer.render(scene)
    expected = np.array((0.85, 0.6, 0.4)) * 0.2 * 0.3  # c * ka * Ia
    assert np.allclose(image[32, 32], expected, atol=0.6 / 255)


def test_gpu_objects_are_released_by_close():
    r = glphong.Renderer("auto")
    if r.backend == "cpu":
        pytest.skip("no OpenGL backend")
    for sub in (1, 2, 3, 2, 1, 0):
        r.render(sphere_scene(sub, width=32 + sub, height=32))
    counts = r._gpu.object_count()
    from glphong.gpu.renderer import MESH_CACHE_SIZE
    from glphong.gpu.targets import TARGET_CACHE_SIZE

    assert counts["meshes"] <= MESH_CACHE_SIZE and counts["framebuffers"] <= TARGET_CACHE_SIZE
    r.close()
    r.close()  # twice is fine
    with pytest.raises(glphong.GlphongError, match="after close"):
        r.render(sphere_scene(1))


def test_image_larger_than_the_gl_limit_is_drawn_in_tiles(gpu_renderer):
    limit = gpu_renderer._gpu.max_size  # read from the context (llvmpipe: 16384)
    assert limit == min(
        int(gpu_renderer.info["max_renderbuffer_size"]), *gpu_renderer.info["max_viewport_dims"]
    )
    if limit >= glphong.scene.MAX_IMAGE_SIDE:  # pragma: no cover - drivers beyond 32768
        pytest.skip(f"this context allows {limit} pixels, the scene model's own bound")
    scene = sphere_scene(1, width=limit + 1, height=8)
    with pytest.raises(ValueError, match=f"width: expected at most {limit} pixels"):
        gpu_renderer._gpu.render(scene)  # one framebuffer cannot hold it
    image = gpu_renderer.render(scene, dtype=np.uint8)  # two tiles of the Renderer
    assert image.shape == (8, limit + 1, 3)
    expected = glphong.images.to_uint8(glphong.render(scene, backend="cpu")).astype(int)
    assert np.count_nonzero(expected.max(axis=2) > 0) > 20  # the sphere is in the picture
    assert np.mean(np.abs(image.astype(int) - expected).max(axis=2) <= 2) >= 0.995


def test_render_from_another_thread_raises_a_clear_error(gpu_renderer):
    import threading

    result = {}

    def work():
        try:
            gpu_renderer.render(sphere_scene(1, width=16, height=16))
        except glphong.GlphongError as exc:
            result["error"] = str(exc)
        # glphong.render makes a renderer for this thread and works.
        result["image"] = glphong.render(sphere_scene(1, width=16, height=16))

        for call in (
            gpu_renderer.reload_shaders,
            gpu_renderer.close,
            lambda: gpu_renderer.program_uniforms("phong", 1),
        ):
            try:
                call()
                result.setdefault("worked", []).append(call)
            except glphong.GlphongError as exc:
                result.setdefault("refused", []).append(str(exc))

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert "thread" in result["error"]
    assert "worked" not in result and len(result["refused"]) == 3
    assert all("thread" in message for message in result["refused"])
    assert gpu_renderer.render(sphere_scene(1, width=16, height=16)).shape == (16, 16, 3)  # still open
    assert result["image"].shape == (16, 16, 3)


def test_uint8_output_is_the_float_image_quantised(gpu_renderer):
    scene = sphere_scene(2, width=40, height=30)
    f = gpu_renderer.render(scene)
    u = gpu_renderer.render(scene, dtype=np.uint8)
    assert u.dtype == np.uint8 and u.shape == (30, 40, 3) and u.flags.c_contiguous
    assert np.array_equal(np.rint(f * 255).astype(np.uint8), u)
    with pytest.raises(ValueError, match="dtype: expected"):
        gpu_renderer.render(scene, dtype=np.float64)


def test_builtin_uniforms_cannot_be_overridden_by_the_caller(gpu_renderer):
    with pytest.raises(ValueError, match="'u_mvp' are set from the scene"):
        gpu_renderer.render(sphere_scene(1, width=16, height=16), uniforms={"u_mvp": b"0" * 64})
    assert gpu_renderer.max_lights >= 16


def test_the_exponent_is_a_uniform_one_program_serves_every_shininess(egl_renderer):
    scene = sphere_scene(3, width=96, height=96, shininess=7.0, ks=1.0)
    seven = egl_renderer.render(scene)
    programs = dict(egl_renderer._gpu._programs)
    for n in (0.0, 7.5, 40.0, 7.0):
        other = dataclasses.replace(scene, material=dataclasses.replace(scene.material, shininess=n))
        image = egl_renderer.render(other)
        assert compare(image, glphong.render(other, backend="cpu")).frac_over(2 / 255) <= 0.005
    assert egl_renderer._gpu._programs.keys() == programs.keys()  # no program per exponent
    assert np.array_equal(image, seven)  # the exponent set again: the same picture


def test_uniforms_follow_the_scene_when_scenes_alternate(gpu_renderer):
    a = sphere_scene(2, width=48, height=48)
    b = dataclasses.replace(
        a,
        material=glphong.Material(ka=1.0, kd=0.0, ks=0.0, color=(0, 1, 0)),
        camera=dataclasses.replace(a.camera, eye=np.array([0.0, 3.0, 0.5])),
    )
    first_a, first_b = gpu_renderer.render(a), gpu_renderer.render(b)
    assert not np.array_equal(first_a, first_b)
    for _ in range(2):
        assert np.array_equal(gpu_renderer.render(a), first_a)
        assert np.array_equal(gpu_renderer.render(b), first_b)


def test_multisampling_smooths_edges_and_leaves_the_inside_alone(gpu_renderer):
    if int(gpu_renderer.info["max_samples"] or 1) < 4:
        pytest.skip("this context has no 4x multisampling")
    scene = dataclasses.replace(sphere_scene(3, width=96, height=96), background=(0, 0, 1))
    plain = gpu_renderer.render(scene)
    with glphong.Renderer(gpu_renderer.backend, samples=4) as r:
        smooth = r.render(scene)
    mask = covered(plain, (0, 0, 1))
    # The silhouette: covered pixels with an uncovered neighbour, and the reverse.
    grown = mask.copy()
    for axis in (0, 1):
        for step in (1, -1):
            grown |= np.roll(mask, step, axis)
    shrunk = mask.copy()
    for axis in (0, 1):
        for step in (1, -1):
            shrunk &= np.roll(mask, step, axis)
    silhouette = grown & ~shrunk
    changed = np.abs(smooth - plain).max(axis=2) > 2 / 255
    assert changed.sum() > 50  # edges are blended with the background
    assert np.all(silhouette[changed])  # and only edges: shading is once a pixel
    blend = smooth[..., 2][changed & ~mask]  # outside pixels now part sphere, part blue
    assert np.all((blend > 0.0) & (blend < 1.0))
    with pytest.raises(
        ValueError,
        match=r"samples: expected one of 1, .*\(what this GL context "
        r"allows\), got 1024",
    ):
        glphong.Renderer(gpu_renderer.backend, samples=1024)


@pytest.mark.parametrize("samples", [1, 4])
def test_channels_attachment_holds_the_words_the_frame_reads(samples):
    """A frame of depth (and ids of several objects) stores one (two) words a pixel, one with
    normals four; a scene of one object reads its ids from the depth word too. The depth and
    ids are the same whichever (sample 0 where multisampled)."""
    r = glphong.Renderer("auto", samples=samples)
    if r.backend == "cpu":
        pytest.skip("no OpenGL backend")
    scene = sphere_scene(2, width=40, height=30)
    several = three_objects(40, 30)
    with r:
        for sc, id_words in ((scene, 1), (several, 2)):
            full = r.render(sc, outputs=("depth", "object_id", "normal"))
            asks = ((("depth",), 1), (("depth", "object_id"), id_words), (("color", "object_id"), id_words))
            for outputs, words in asks:
                frame = r.render(sc, outputs=outputs)
                attachment = r._gpu._targets[(40, 30, words)].draw.color_attachments[1]
                assert attachment.components == words, outputs
                for name in outputs:
                    if name != "color":
                        assert np.array_equal(frame[name], full[name]), (outputs, name)
            assert r._gpu._targets[(40, 30, 4)].draw.color_attachments[1].components == 4
            drawn = np.isfinite(full.depth)
            assert drawn.sum() > 300 and np.array_equal(full.object_id >= 0, drawn)
            assert set(np.unique(full.object_id)) == {-1, *range(len(sc.objects))}
