"""Shadows of directional, spot and point lights (docs/conventions.md section 13): both renderers against
exact ray-cast visibility of spheres above a floor away from the shadow edges, GPU against the
oracle, no self-shadowing on a lit sphere, a resting sphere touching its shadow, objects that
cast none, and the maps kept with the objects (an orbit draws them once)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong.cpu import render_cpu
from glphong.transforms import rotate, translate

from support.analytic import icosphere_mesh
from support.objects import grid_mesh

#: (x, y, z, radius): spheres above the floor y = 0; the last one rests on it.
SPHERES = ((0.0, 1.0, 0.0, 0.7), (1.8, 0.7, 1.2, 0.5), (-1.6, 0.45, 1.4, 0.45))
SUN = (0.6, -1.0, -0.3)
#: Spot lights: (position, direction); cones 40 (inner) and 50 degrees, no attenuation.
SPOTS = (((0.5, 5.0, 0.5), (-0.1, -1.0, -0.05)), ((-2.5, 3.0, -2.0), (0.6, -0.7, 0.5)))
#: Point lights: (position,); no attenuation. The second sits low among the spheres.
POINTS = (((0.3, 2.6, 0.4),), ((0.4, 1.3, 1.0),))


def _scene(direction=SUN, width=256, height=256, camera=None, casts=True, shadow=True, spheres=SPHERES):
    floor = glphong.Object(
        grid_mesh(8, 8.0), glphong.Material(ka=0.3, kd=0.8, ks=0.0), rotate(-90, (1, 0, 0))
    )
    red = glphong.Material(ka=0.3, kd=0.7, ks=0.3, shininess=30, color=(0.9, 0.4, 0.3))
    balls = [
        glphong.Object(icosphere_mesh(4, r), red, translate(x, y, z), casts_shadow=casts)
        for x, y, z, r in spheres
    ]
    # Looking straight down: x to the right, +z down the picture, 8 x 8 world units.
    top = glphong.Camera(
        (0, 10, 0),
        (0, 0, 0),
        (0, 0, -1),
        projection="orthographic",
        height_world=8.0,
        width=width,
        height=height,
    )
    if isinstance(direction[0], tuple) and len(direction) == 1:  # a point light: (position,)
        light = glphong.PointLight(direction[0], 1.0, shadow=shadow)
    elif isinstance(direction[0], tuple):  # a spot light: (position, direction)
        light = glphong.SpotLight(direction[0], direction[1], 1.0, 40, 50, shadow=shadow)
    else:
        light = glphong.DirectionalLight(direction, (1, 1, 1), shadow=shadow)
    return glphong.Scene([floor, *balls], camera or top, [light], ambient=(0.3, 0.3, 0.3))


def _render(backend, gpu_renderer, scene, shading="phong", outputs=None):
    if backend == "cpu":
        return render_cpu(scene, shading, outputs)
    return gpu_renderer.render(scene, shading, outputs=outputs)


def _ray_cast_shadow(direction, width=256, height=256, spheres=SPHERES):
    """(H, W) bool: whether the floor point under each pixel centre of the top view is hidden
    from the light by the true spheres (the segment towards -direction, or to a spot light's
    position, meets one)."""
    x = -4 + (np.arange(width) + 0.5) * 8 / width
    z = -4 + (np.arange(height) + 0.5) * 8 / height
    px, pz = np.meshgrid(x, z)
    p = np.stack([px, np.zeros_like(px), pz], -1)
    if isinstance(direction[0], tuple):
        offset = np.asarray(direction[0], np.float64) - p
        reach = np.linalg.norm(offset, axis=-1)
        to_light = offset / reach[..., None]
    else:
        to_light = np.broadcast_to(-np.asarray(direction, np.float64) / np.linalg.norm(direction), p.shape)
        reach = np.full(px.shape, np.inf)
    shadow = np.zeros(px.shape, bool)
    for cx, cy, cz, r in spheres:
        oc = p - np.array([cx, cy, cz])
        b = np.einsum("...i,...i", oc, to_light)
        c = np.einsum("...i,...i", oc, oc) - r * r
        disc = b * b - c
        # The ray p + t L meets the sphere for t in -b -+ sqrt(disc): in shadow where that
        # interval meets (0, reach).
        root = np.sqrt(np.maximum(disc, 0))
        shadow |= (disc > 0) & (-b + root > 0) & (-b - root < reach)
    return shadow


def _floor_cosine(position, width=256, height=256):
    """(H, W) N.L of the top view's floor points (normal +y) for a light at `position`."""
    x = -4 + (np.arange(width) + 0.5) * 8 / width
    z = -4 + (np.arange(height) + 0.5) * 8 / height
    px, pz = np.meshgrid(x, z)
    ray = np.asarray(position) - np.stack([px, np.zeros_like(px), pz], -1)
    return ray[..., 1] / np.linalg.norm(ray, axis=-1)


def _in_inner_cone(spot, width=256, height=256):
    """(H, W) bool: floor points of the top view inside a spot's inner cone (40 degrees)."""
    x = -4 + (np.arange(width) + 0.5) * 8 / width
    z = -4 + (np.arange(height) + 0.5) * 8 / height
    px, pz = np.meshgrid(x, z)
    ray = np.stack([px, np.zeros_like(px), pz], -1) - np.asarray(spot[0])
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    axis = np.asarray(spot[1]) / np.linalg.norm(spot[1])
    return ray @ axis > np.cos(np.radians(40))


def _away_from_edges(mask: np.ndarray, band: int = 2) -> np.ndarray:
    """Pixels whose neighbours within `band` pixels all share their value."""
    keep = np.ones(mask.shape, bool)
    padded = np.pad(mask, band, mode="edge")
    h, w = mask.shape
    for dy in range(-band, band + 1):
        for dx in range(-band, band + 1):
            keep &= padded[band + dy : band + dy + h, band + dx : band + dx + w] == mask
    return keep


@pytest.mark.parametrize("backend", ["cpu", "gpu", "osmesa"])
@pytest.mark.parametrize("direction", [SUN, (-0.4, -1.0, 0.5), (-0.9, -1.0, -0.6), *SPOTS, *POINTS])
def test_shadows_on_the_floor_match_ray_cast_visibility(backend, direction, request):
    """On >= 99% of the floor's pixels away from the shadow edges, a pixel is darkened exactly
    where the segment from its floor point towards the light meets a sphere (the oracle, EGL
    and OSMesa)."""
    gpu_renderer = None
    if backend != "cpu":
        gpu_renderer = request.getfixturevalue("osmesa_renderer" if backend == "osmesa" else "gpu_renderer")
    scene = _scene(direction)
    lit = _render(backend, gpu_renderer, scene, outputs=("color", "object_id"))
    unshadowed = _render(backend, gpu_renderer, _scene(direction, shadow=False))
    darkened = (unshadowed - lit.color).sum(2) > 0.1
    truth = _ray_cast_shadow(direction)
    floor = (lit.object_id == 0) & _away_from_edges(lit.object_id == 0)
    judged = floor & _away_from_edges(truth)
    if isinstance(direction[0], tuple) and len(direction) == 2:  # where the spot lights the floor fully
        judged &= _in_inner_cone(direction)
    elif isinstance(direction[0], tuple):  # where the point light lights the floor well (N.L > 0.2)
        judged &= _floor_cosine(direction[0]) > 0.2
    assert truth[judged].mean() > 0.01  # there are shadows to judge
    agree = (darkened == truth)[judged].mean()
    assert agree >= 0.99, agree
    # The shadows fall the way the light travels: from each sphere's foot along +direction.
    assert darkened[floor].mean() == pytest.approx(truth[floor].mean(), abs=0.01)


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
@pytest.mark.parametrize("view", ["top", "perspective"])
@pytest.mark.parametrize("light", ["sun", "spot", "point"])
def test_gpu_matches_the_oracle_with_shadows(gpu_renderer, artifacts, shading, view, light):
    camera = (
        None if view == "top" else glphong.Camera((2, 6, 7), (0, 0.5, 0), fov_y=45, width=240, height=180)
    )
    scene = _scene({"sun": SUN, "spot": SPOTS[1], "point": POINTS[1]}[light], camera=camera)
    gpu = gpu_renderer.render(scene, shading)
    cpu = render_cpu(scene, shading)
    diff = glphong.compare(gpu, cpu)
    if diff.frac_over(2 / 255) > 0.005:
        from glphong.compare import side_by_side

        path = artifacts / f"shadows-{light}-{view}-{shading}.png"
        glphong.save_png(side_by_side(gpu, cpu, diff), path)
        pytest.fail(f"shadows {view} {shading}: {diff.summary()}; picture: {path}")


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
@pytest.mark.parametrize("direction", [SUN, (1.0, -0.3, 0.2), (0.0, -1.0, 0.0), *SPOTS, *POINTS])
def test_a_lit_sphere_does_not_shadow_itself(backend, direction, gpu_renderer):
    """Where N.L > 0.05 on a sphere above the floor, shadows change nothing (no acne): the
    pictures with and without shadows are equal there."""
    camera = glphong.Camera((3, 4, 5), (0, 0.8, 0), fov_y=30, width=200, height=200)
    one = SPHERES[:1]
    with_shadows = _render(
        backend,
        gpu_renderer,
        _scene(direction, camera=camera, spheres=one),
        outputs=("color", "normal", "object_id"),
    )
    without = _render(backend, gpu_renderer, _scene(direction, camera=camera, shadow=False, spheres=one))
    if isinstance(
        direction[0], tuple
    ):  # from the sphere's centre (0, 1, 0): N.L > 0.15 keeps to its lit side
        to_light = np.asarray(direction[0]) - np.array([0.0, 1.0, 0.0])
        to_light /= np.linalg.norm(to_light)
    else:
        to_light = -np.asarray(direction) / np.linalg.norm(direction)
    facing = (with_shadows.normal @ to_light > 0.15) & (with_shadows.object_id == 1)
    assert facing.mean() > 0.02
    assert np.abs(with_shadows.color - without)[facing].max() <= 1 / 255


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_a_sphere_resting_on_the_floor_touches_its_shadow(backend, gpu_renderer):
    """Seen from above, the resting sphere's shadow starts at its silhouette: walking from its
    centre the way the light travels (and 30 degrees either side), the first floor pixel after
    the sphere is in shadow (no gap between an object and its shadow)."""
    frame = _render(backend, gpu_renderer, _scene(), outputs=("color", "object_id"))
    unshadowed = _render(backend, gpu_renderer, _scene(shadow=False))
    darkened = (unshadowed - frame.color).sum(2) > 0.1
    x, _, z, _ = SPHERES[2]
    centre = np.array([(z + 4) * 32 - 0.5, (x + 4) * 32 - 0.5])  # (row, col) of the top view
    assert frame.object_id[int(centre[0]), int(centre[1])] == 3
    travel = np.array([SUN[2], SUN[0]]) / np.hypot(SUN[2], SUN[0])  # (rows, cols) per step
    for turn in np.radians([-30, -15, 0, 15, 30]):
        c, s_ = np.cos(turn), np.sin(turn)
        step = np.array([c * travel[0] - s_ * travel[1], s_ * travel[0] + c * travel[1]])
        for k in range(1, 100):
            i, j = np.round(centre + k * step).astype(int)
            if frame.object_id[i, j] == 0:
                assert darkened[i, j], (np.degrees(turn), k)
                break


@pytest.mark.parametrize("backend", ["cpu", "gpu"])
def test_a_point_lights_shadows_fall_on_every_side_of_it(backend, gpu_renderer):
    """Four spheres around a point light 1.2 above the floor: each throws its shadow outwards,
    away from the light (+x, -x, +z, -z), as ray-cast visibility says, on >= 99% of the floor
    pixels away from the edges."""
    ring = ((1.5, 0.5, 0.0, 0.4), (-1.5, 0.5, 0.0, 0.4), (0.0, 0.5, 1.5, 0.4), (0.0, 0.5, -1.5, 0.4))
    light = ((0.0, 1.2, 0.0),)
    scene = _scene(light, spheres=ring)
    lit = _render(backend, gpu_renderer, scene, outputs=("color", "object_id"))
    unshadowed = _render(backend, gpu_renderer, _scene(light, shadow=False, spheres=ring))
    darkened = (unshadowed - lit.color).sum(2) > 0.05
    truth = _ray_cast_shadow(light, spheres=ring)
    floor = (lit.object_id == 0) & _away_from_edges(lit.object_id == 0)
    judged = floor & _away_from_edges(truth) & (_floor_cosine(light[0]) > 0.1)
    assert (darkened == truth)[judged].mean() >= 0.99
    # Outside each sphere, 2.6 from the light's foot, the floor is in shadow; between them, lit.
    for x, z in ((2.6, 0.0), (-2.6, 0.0), (0.0, 2.6), (0.0, -2.6)):
        i, j = int((z + 4) * 32), int((x + 4) * 32)
        assert floor[i, j] and truth[i, j] and darkened[i, j], (x, z)
    for x, z in ((1.84, 1.84), (-1.84, 1.84), (1.84, -1.84), (-1.84, -1.84)):
        i, j = int((z + 4) * 32), int((x + 4) * 32)
        assert floor[i, j] and not truth[i, j] and not darkened[i, j], (x, z)


def test_objects_that_cast_no_shadow_leave_none():
    with_casters = render_cpu(_scene())
    without = render_cpu(_scene(casts=False))
    no_shadow = render_cpu(_scene(shadow=False))
    assert np.abs(without - no_shadow).max() == 0
    assert np.abs(with_casters - no_shadow).max() > 0.2


def test_an_orbit_draws_the_maps_once(gpu_renderer):
    """A map depends on the lights and the objects only: camera moves reuse it; a new light
    direction draws it again."""
    scene = _scene()
    gpu = gpu_renderer._gpu
    gpu_renderer.render(scene)
    drawn = gpu._shadows.drawn
    for angle in range(0, 360, 45):
        eye = (6 * np.cos(np.radians(angle)), 5, 6 * np.sin(np.radians(angle)))
        cam = glphong.Camera(eye, (0, 0.5, 0), fov_y=45, width=96, height=96)
        image = gpu_renderer.render(dataclasses.replace(scene, camera=cam))
        assert image.max() > 0
    assert gpu._shadows.drawn == drawn
    gpu_renderer.render(
        dataclasses.replace(scene, lights=[glphong.DirectionalLight((0, -1, 0.3), shadow=True)])
    )
    assert gpu._shadows.drawn == drawn + 1


def test_shadow_flags_are_checked():
    with pytest.raises(glphong.InvalidValueError, match="shadow: expected True or False, got 'yes'"):
        glphong.DirectionalLight((0, -1, 0), shadow="yes")
    with pytest.raises(glphong.InvalidTypeError, match="casts_shadow: expected True or False"):
        glphong.Object(grid_mesh(2), casts_shadow=1)
    camera_sun = glphong.DirectionalLight((0, 0, -1), shadow=True, space="camera")
    scene = dataclasses.replace(_scene(), lights=[camera_sun])
    assert scene.world_lights()[0].shadow is True


# -- scene files and the command line -------------------------------------------------------------

SCENE_TOML = """
size = [96, 96]
[camera]
eye = [2, 6, 7]
target = [0, 0.5, 0]
[[objects]]
mesh = "floor.ply"
[[objects]]
mesh = "ball.ply"
translate = [0, 1, 0]
[[lights]]
type = "directional"
direction = [0.6, -1, -0.3]
{extra}
"""


def _scene_files(tmp_path, extra=""):
    import trimesh

    trimesh.creation.box((8, 0.01, 8)).export(tmp_path / "floor.ply")
    trimesh.creation.icosphere(3, radius=0.7).export(tmp_path / "ball.ply")
    path = tmp_path / "scene.toml"
    path.write_text(SCENE_TOML.format(extra=extra))
    return path


def test_a_scene_file_light_may_cast_shadows(tmp_path):
    (sun,) = glphong.load_scene(_scene_files(tmp_path, "shadow = true")).lights
    assert sun.shadow is True
    spot = '[[lights]]\ntype = "spot"\nposition = [0, 3, 0]\ndirection = [0, -1, 0]\nshadow = true'
    assert glphong.load_scene(_scene_files(tmp_path, spot)).lights[1].shadow is True
    point = "[[lights]]\nposition = [0, 3, 0]\nshadow = true"
    assert glphong.load_scene(_scene_files(tmp_path, point)).lights[1].shadow is True
    (plain,) = glphong.load_scene(_scene_files(tmp_path)).lights
    assert plain.shadow is False


@pytest.mark.parametrize(
    "extra, message",
    [
        ('shadow = "yes"', "lights[0].shadow: expected true or false"),
        ("shadow = 1", "lights[0].shadow: expected true or false"),
    ],
)
def test_a_scene_files_shadow_mistakes_are_named(tmp_path, extra, message):
    with pytest.raises(glphong.GlphongError) as info:
        glphong.load_scene(_scene_files(tmp_path, extra))
    assert message in str(info.value) and "\n" not in str(info.value)


def test_render_shadows_flag_makes_every_light_cast_shadows(tmp_path):
    import subprocess
    import sys

    from PIL import Image

    path = _scene_files(tmp_path)
    for lights in ((), ("--light", "0.5,4,0.5")):  # the file's sun; a point light instead
        pictures = []
        for flags in ((), ("--shadows",)):
            out = tmp_path / f"out{len(flags)}.png"
            command = [
                sys.executable,
                "-m",
                "glphong",
                "render",
                str(path),
                "-o",
                str(out),
                "--backend",
                "cpu",
            ]
            r = subprocess.run(command + [*lights, *flags], capture_output=True, text=True, timeout=120)
            assert r.returncode == 0, r.stderr
            pictures.append(np.asarray(Image.open(out)).astype(int))
        darker = (pictures[0] - pictures[1]).sum(2) > 30
        assert darker.mean() > 0.01 and (pictures[1] - pictures[0]).max() <= 0, lights


def test_a_scene_files_object_may_cast_no_shadow_and_an_export_keeps_it(tmp_path):
    from glphong.tweak.export import scene_toml

    path = _scene_files(tmp_path, "shadow = true")
    text = path.read_text().replace(
        "translate = [0, 1, 0]\n", "translate = [0, 1, 0]\ncasts_shadow = false\n"
    )
    path.write_text(text)
    scene = glphong.load_scene(path)
    assert [o.casts_shadow for o in scene.objects] == [True, False]
    assert (
        np.abs(
            render_cpu(scene)
            - render_cpu(
                dataclasses.replace(scene, lights=[dataclasses.replace(scene.lights[0], shadow=False)])
            )
        ).max()
        == 0
    )  # the ball casts none
    (tmp_path / "again.toml").write_text(scene_toml(scene, "phong"))
    assert "casts_shadow = false" in (tmp_path / "again.toml").read_text()
    path.write_text(text.replace("casts_shadow = false", 'casts_shadow = "no"'))
    with pytest.raises(glphong.GlphongError, match=r"objects\[1\]\.casts_shadow: expected true or false"):
        glphong.load_scene(path)


def test_the_shadow_map_size_is_a_scene_setting(gpu_renderer):
    """Scene(shadow_map_size=...): both renderers draw maps of that many texels a side (a
    coarser map moves the edges, and the two still agree); out of range is a one-line error,
    and so is a frame whose maps do not fit the GL context's largest texture side by side."""
    fine = _scene()
    coarse = dataclasses.replace(fine, shadow_map_size=64)
    assert fine.shadow_map_size == 1024 and coarse.shadow_map_size == 64
    cpu_fine, cpu_coarse = render_cpu(fine), render_cpu(coarse)
    assert np.abs(cpu_fine - cpu_coarse).max() > 0.1  # the edges moved
    diff = glphong.compare(gpu_renderer.render(coarse), cpu_coarse)
    assert diff.frac_over(2 / 255) <= 0.005, diff.summary()
    for bad in (8, 10000, 1.5):
        with pytest.raises((glphong.InvalidValueError, glphong.InvalidTypeError), match="shadow_map_size"):
            dataclasses.replace(fine, shadow_map_size=bad)
    points = [glphong.PointLight((0, 3, 0), shadow=True), glphong.PointLight((1, 3, 0), shadow=True)]
    huge = dataclasses.replace(fine, lights=points, shadow_map_size=8192)
    with pytest.raises(
        glphong.InvalidValueError, match=r"^shadow_map_size: expected at most \d+ for 12 shadow map"
    ):
        gpu_renderer.render(huge)


def test_batch_and_turntable_take_shadows(tmp_path):
    """glphong batch --shadows: every light of the model casts shadows in every view, the folder's
    batch.json says so, and --resume refuses a folder made without it; turntable takes it too."""
    import json

    from glphong import batch
    from glphong.cli import main

    model = _scene_files(tmp_path)
    out = tmp_path / "out"
    args = [model, "-o", out, "--orbit", "2", "--size", "64x64", "--backend", "cpu", "--quiet"]
    assert main(["batch", *map(str, args)]) == 0
    plain = np.asarray(Image.open(out / "scene" / "images" / "00000.png")).astype(int)
    shaded_out = tmp_path / "shaded"
    assert main(["batch", *map(str, [model, "-o", shaded_out, *args[3:]]), "--shadows"]) == 0
    shaded = np.asarray(Image.open(shaded_out / "scene" / "images" / "00000.png")).astype(int)
    assert ((plain - shaded).sum(2) > 30).mean() > 0.002 and (shaded - plain).max() <= 0
    assert json.loads((shaded_out / "scene" / "batch.json").read_text())["shadows"] is True
    assert "shadows" not in json.loads((out / "scene" / "batch.json").read_text())
    options = batch.BatchOptions(width=64, height=64, backend="cpu", resume=True)
    with pytest.raises(glphong.GlphongError, match="--shadows"):
        batch.render_models([model], shaded_out, batch.orbit(2), options)
    pytest.importorskip("imageio")
    gif = tmp_path / "turn.gif"
    turn = ["turntable", str(model), "-o", str(gif), "--frames", "2", "--size", "32x32", "--backend", "cpu"]
    assert main([*turn, "--shadows"]) == 0 and gif.stat().st_size > 0
    with pytest.raises(glphong.InvalidValueError, match="shadows"):
        batch.BatchOptions(shadows="yes")


def test_three_shadowed_point_lights_and_a_sun_fill_rows_of_the_atlas(gpu_renderer, artifacts):
    """19 maps (three cubes and a sun's) lie in four rows of the GPU's atlas, six to a row: the
    GPU still agrees with the oracle, which keeps its maps apart; and the built-in model, lit by
    three point lights, renders with --shadows (18 maps)."""
    from glphong.cli import main

    base = _scene(POINTS[0], camera=glphong.Camera((2, 6, 7), (0, 0.5, 0), fov_y=45, width=200, height=150))
    lights = [
        glphong.PointLight((0.3, 2.6, 0.4), 0.4, shadow=True),
        glphong.PointLight((0.4, 1.3, 1.0), 0.4, shadow=True),
        glphong.PointLight((-1.5, 2.0, -1.0), 0.4, shadow=True),
        glphong.DirectionalLight(SUN, (0.4, 0.4, 0.4), shadow=True),
    ]
    scene = dataclasses.replace(base, lights=lights)
    gpu, cpu = gpu_renderer.render(scene), render_cpu(scene)
    diff = glphong.compare(gpu, cpu)
    if diff.frac_over(2 / 255) > 0.005:
        from glphong.compare import side_by_side

        path = artifacts / "shadows-atlas-rows.png"
        glphong.save_png(side_by_side(gpu, cpu, diff), path)
        pytest.fail(f"19 maps: {diff.summary()}; picture: {path}")
    unshadowed = render_cpu(
        dataclasses.replace(scene, lights=[dataclasses.replace(x, shadow=False) for x in lights])
    )
    assert (unshadowed - cpu).sum(2).max() > 0.1  # the maps darken something
    out = artifacts / "knot-shadows.png"
    assert main(["render", "-o", str(out), "--size", "96x96", "--shadows"]) == 0


def test_a_cube_faces_projection_is_the_one_the_shader_writes_out():
    """shaders/lighting.glsl's cube look-up projects without the face's matrix: across the
    face (x, y) / m from the components listed for each face, depth a + b / m
    (`perspective_depth`). Both agree with the matrices the maps are drawn with."""
    from glphong.gpu.shadows import perspective_depth
    from glphong.shadows import CUBE_FACES, fit_maps

    light = glphong.PointLight((0.3, 0.8, -0.2), (1, 1, 1), shadow=True)
    corners = np.random.default_rng(0).uniform(-4, 4, (40, 3))
    across = [
        lambda d: (d[2], d[1]),
        lambda d: (-d[2], d[1]),
        lambda d: (-d[0], -d[2]),
        lambda d: (-d[0], d[2]),
        lambda d: (-d[0], d[1]),
        lambda d: (d[0], d[1]),
    ]
    rng = np.random.default_rng(1)
    fits = [fit.relative_to(np.array([1.0, 2.0, 3.0])) for fit in fit_maps(light, corners, 1024)]
    assert len(fits) == len(CUBE_FACES) == 6
    for k, fit in enumerate(fits):
        a, b = perspective_depth(fit)
        axis = np.array(CUBE_FACES[k][0])
        for _ in range(20):
            d = axis * rng.uniform(0.5, 3) + rng.uniform(-0.4, 0.4, 3)
            q = fit.matrix @ np.r_[fit.origin + d, 1.0]
            m = d @ axis
            np.testing.assert_allclose(q[:3] / q[3], [*np.divide(across[k](d), m), a + b / m], atol=1e-12)
