"""The course-compatible API (issue 4): materials and lights, `light` at one point, vertex
normals, `shade_gouraud`/`shade_phong` on the oracle, `render_object` and its framing, and
the course scene: where the dog sits and that Phong shading shows no triangle-edge seams."""

from __future__ import annotations

import math

import numpy as np
import pytest

import glphong
from glphong import course
from glphong.course_files import course_scene
from glphong.images import to_uint8

from support.analytic import phong_reference

# -- materials and lights ----------------------------------------------------------------------


def test_material_and_light_keep_the_course_attribute_names_and_accept_numpy_numbers():
    mat = course.PhongMaterial(np.float32(0.25), np.int64(1), 1, np.array(2.0))
    assert (mat.ka, mat.kd, mat.ks, mat.n) == (0.25, 1.0, 1.0, 2.0)
    assert all(type(x) is float for x in (mat.ka, mat.kd, mat.ks, mat.n))
    lamp = course.PointLight(np.array([1, 2, 3], np.int32), 0.5)
    assert lamp.pos.tolist() == [1.0, 2.0, 3.0] and lamp.intensity.tolist() == [0.5] * 3


@pytest.mark.parametrize(
    "args, error, name",
    [
        (("shiny", 0.5, 0.5, 1), TypeError, "ka"),
        ((0.1, -0.5, 0.5, 1), ValueError, "kd"),
        ((0.1, 0.5, math.nan, 1), ValueError, "ks"),
        ((0.1, 0.5, 0.5, True), TypeError, "n"),
        ((0.1, 0.5, 0.5, None), TypeError, "n"),
    ],
)
def test_material_errors_name_the_argument(args, error, name):
    with pytest.raises(error, match=rf"^{name}: expected"):
        course.PhongMaterial(*args)


@pytest.mark.parametrize(
    "args, error, name",
    [
        (((1, 2), (1, 1, 1)), ValueError, "pos"),
        (("up", (1, 1, 1)), TypeError, "pos"),
        (((0, 0, 1), (1, -1, 1)), ValueError, "intensity"),
    ],
)
def test_light_errors_name_the_argument(args, error, name):
    with pytest.raises(error, match=rf"^{name}: expected"):
        course.PointLight(*args)


# -- light() at one point -------------------------------------------------------------------

MAT = course.PhongMaterial(0.1, 0.5, 0.3, 2)
AMB = (0.2, 0.2, 0.2)


def test_light_equals_the_hand_computed_formula():
    # N = z, L = (0, .6, .8): N.L = .8; R = 2(.8)N - L = (0, -.6, .8); V = z: R.V = .8, ^2 = .64
    value = course.light(
        (0, 0, 0), (0, 0, 2), (1, 0.5, 0.25), (0, 0, 5), MAT, [course.PointLight((0, 3, 4), (1, 1, 1))], AMB
    )
    total = 0.1 * 0.2 + 0.5 * 0.8 + 0.3 * 0.64
    np.testing.assert_allclose(value, [total, total / 2, total / 4], rtol=1e-12)
    # Two coloured lights add: the second at (4, 0, 3), N.L = .6, R = (-.8, 0, .6), R.V = .6
    value = course.light(
        (0, 0, 0),
        (0, 0, 1),
        (1, 1, 1),
        (0, 0, 5),
        MAT,
        [course.PointLight((0, 3, 4), (1, 0, 0)), course.PointLight((4, 0, 3), (0, 0, 1))],
        AMB,
    )
    np.testing.assert_allclose(value, [0.02 + 0.4 + 0.192, 0.02, 0.02 + 0.3 + 0.3 * 0.36])


def test_light_clamps_to_one():
    value = course.light(
        (0, 0, 0), (0, 0, 1), (1, 1, 1), (0, 0, 5), MAT, [course.PointLight((0, 0, 4), (3, 3, 3))], AMB
    )
    assert value.tolist() == [1.0, 1.0, 1.0]


@pytest.mark.parametrize("lamp, n", [((0, 0, -3), 2), ((0, 3, -4), 0.5), ((5, 0, -1e-6), 0.5)])
def test_back_lit_points_get_ambient_only_never_negative_or_nan(lamp, n):
    mat = course.PhongMaterial(0.1, 0.5, 0.3, n)  # a fractional n: x**n of a negative is NaN
    value = course.light(
        (0, 0, 0), (0, 0, 1), (1, 0.5, 0.25), (0, 0, 5), mat, [course.PointLight(lamp, (1, 1, 1))], AMB
    )
    assert np.all(np.isfinite(value)) and np.all(value >= 0)
    np.testing.assert_allclose(value, 0.02 * np.array([1, 0.5, 0.25]), atol=1e-9)


def test_a_lit_point_facing_away_from_the_eye_gets_no_negative_specular():
    # N.L = .6 > 0 but R = (-.8, 0, .6) points away from V = x: R.V = -.8, the seed took (-.8)**n
    mat = course.PhongMaterial(0.1, 0.5, 0.3, 0.5)
    value = course.light(
        (0, 0, 0), (0, 0, 1), (1, 1, 1), (5, 0, 0), mat, [course.PointLight((4, 0, 3), (1, 1, 1))], AMB
    )
    np.testing.assert_allclose(value, [0.02 + 0.5 * 0.6] * 3)


def test_light_argument_errors():
    lamp = [course.PointLight((0, 3, 4), (1, 1, 1))]
    with pytest.raises(ValueError, match="^normal: expected shape"):
        course.light((0, 0, 0), (0, 1), (1, 1, 1), (0, 0, 5), MAT, lamp, AMB)
    with pytest.raises(ValueError, match=r"^vcolor: expected values in \[0, 1\]"):
        course.light((0, 0, 0), (0, 0, 1), (255, 0, 0), (0, 0, 5), MAT, lamp, AMB)
    with pytest.raises(TypeError, match="^mat: expected a glphong.course.PhongMaterial"):
        course.light((0, 0, 0), (0, 0, 1), (1, 1, 1), (0, 0, 5), (0.1, 0.5, 0.3, 2), lamp, AMB)
    with pytest.raises(TypeError, match=r"^lights\[1\]: expected a glphong.course.PointLight"):
        course.light((0, 0, 0), (0, 0, 1), (1, 1, 1), (0, 0, 5), MAT, lamp + [(1, 2, 3)], AMB)


# -- calculate_normals -----------------------------------------------------------------------


def cube():
    """A unit cube around the origin, each face split into 4 triangles around its centre, so
    every corner sees its three faces alike: 8 corners + 6 face centres, 24 triangles."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    verts, faces = list(corners), []
    for axis in range(3):
        for side in (-1, 1):
            centre = np.zeros(3)
            centre[axis] = side
            ring = [i for i, c in enumerate(corners) if c[axis] == side]
            u, w = [a for a in range(3) if a != axis]
            ring.sort(key=lambda i: math.atan2(corners[i][w], corners[i][u]))
            c = len(verts)
            verts.append(centre)
            for k in range(4):
                tri = [c, ring[k], ring[(k + 1) % 4]]
                a, b, d = (np.asarray(verts[i]) for i in tri)
                if np.dot(np.cross(b - a, d - a), centre) < 0:
                    tri = tri[::-1]
                faces.append(tri)
    return np.array(verts).T, np.array(faces).T


def test_calculate_normals_of_a_cube_point_along_the_diagonals_and_the_axes():
    verts, faces = cube()
    normals = course.calculate_normals(verts, faces)
    assert normals.shape == (3, 14)
    np.testing.assert_allclose(normals[:, :8], verts[:, :8] / math.sqrt(3), atol=1e-12)
    np.testing.assert_allclose(normals[:, 8:], verts[:, 8:], atol=1e-12)
    # Clockwise faces turn every normal inward.
    np.testing.assert_allclose(course.calculate_normals(verts, faces[::-1]), -normals, atol=1e-12)


def test_calculate_normals_of_a_regular_tetrahedron_point_away_from_its_centre():
    verts = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float).T
    faces = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]).T  # counter-clockwise outside
    normals = course.calculate_normals(verts, faces)
    np.testing.assert_allclose(normals, verts / math.sqrt(3), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=0), 1.0)


def test_calculate_normals_layout_errors():
    verts, faces = cube()
    with pytest.raises(ValueError, match=r"^verts: expected shape \(3, N\), got shape \(14, 3\)"):
        course.calculate_normals(verts.T, faces)
    with pytest.raises(ValueError, match=r"^faces: expected shape \(3, Nt\)"):
        course.calculate_normals(verts, faces.T)
    with pytest.raises(ValueError, match=r"^faces: expected indices in \[0, 13\]"):
        course.calculate_normals(verts, faces + 1)
    with pytest.raises(TypeError, match=r"^faces: expected integer vertex indices of shape \(3, Nt\)"):
        course.calculate_normals(verts, None)
    with pytest.raises(TypeError, match=r"^faces: expected integer vertex indices of shape \(3, Nt\)"):
        course.calculate_normals(verts, faces > 0)
    with pytest.raises(
        ValueError,
        match=r"^faces: expected integer vertex indices of shape \(3, Nt\), "
        r"got something NumPy cannot read",
    ):
        course.calculate_normals(verts, [[0, 1, 2], [0, 1], [1, 2, 3]])


# -- a course-format scene the tests build --------------------------------------------------------


def terrain(n=24):
    """A bumpy, asymmetric height field z = f(x, y) with colours, in the course's layout.
    Seen from the front it hides nothing of itself."""
    u, v = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    z = 0.25 * np.sin(3 * u + 0.5) * np.cos(2 * v) + 0.1 * u
    verts = np.stack([u.ravel(), v.ravel(), z.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = (idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel())
    faces = np.concatenate([np.stack([a, b, c]), np.stack([a, c, d])], axis=1)
    colors = np.stack([0.5 + 0.45 * u.ravel(), 0.5 + 0.4 * v.ravel(), 0.6 + 0.0 * u.ravel()])
    return verts, colors, faces


def terrain_course_dict(M=150, N=200, bg=(0.1, 0.1, 0.1)):
    verts, colors, faces = terrain()
    return {
        "verts": verts,
        "vertex_colors": colors,
        "face_indices": faces,
        "cam_eye": np.array([0.6, 0.3, 4.0]),
        "cam_lookat": np.array([0.1, 0.0, 0.0]),
        "cam_up": np.array([0.2, 1.0, 0.0]),
        "ka": 0.3,
        "kd": 0.6,
        "ks": 0.5,
        "n": 12,
        "light_positions": np.array([[2.0, 1.5, 3.0], [-2.5, -0.5, 1.5]]),
        "light_intensities": np.array([[0.9, 0.8, 0.7], [0.2, 0.3, 0.6]]),
        "Ia": np.array([0.3, 0.3, 0.3]),
        "M": M,
        "N": N,
        "W": 1.6,
        "H": 1.2,
        "bg_color": np.array(bg),
        "focal": 2.0,
    }


def course_args(d, **material):
    """render_object's arguments after the shader, from a course dict."""
    mat = course.PhongMaterial(
        material.get("ka", d["ka"]), material.get("kd", d["kd"]), material.get("ks", d["ks"]), d["n"]
    )
    lights = [course.PointLight(p, i) for p, i in zip(d["light_positions"], d["light_intensities"])]
    return (
        d["focal"],
        d["cam_eye"],
        d["cam_lookat"],
        d["cam_up"],
        d["bg_color"],
        d["M"],
        d["N"],
        d["H"],
        d["W"],
        d["verts"],
        d["vertex_colors"],
        d["face_indices"],
        mat,
        lights,
        d["Ia"],
    )


def assert_same_scene(a: glphong.Scene, b: glphong.Scene):
    """Camera, lights, material, ambient, background and the mesh's arrays alike."""
    assert (a.camera, a.lights, a.material) == (b.camera, b.lights, b.material)
    assert a.ambient.tolist() == b.ambient.tolist() and a.background.tolist() == b.background.tolist()
    for name in ("vertices", "faces", "colors"):
        x, y = getattr(a.mesh, name), getattr(b.mesh, name)
        assert (x is None and y is None) or np.array_equal(x, y), name


def test_course_scene_of_the_arguments_is_the_course_dicts_scene():
    d = terrain_course_dict()
    assert_same_scene(course.course_scene(*course_args(d)), course_scene(d))
    # uint8 colours are 0..255 in both, as in a Mesh.
    d8 = {**d, "vertex_colors": np.round(d["vertex_colors"] * 255).astype(np.uint8)}
    scene = course.course_scene(*course_args(d8))
    assert_same_scene(scene, course_scene(d8))
    np.testing.assert_allclose(scene.mesh.colors, d8["vertex_colors"].T / 255)
    # No colours: the material's grey, in both.
    assert course.course_scene(*course_args({**d, "vertex_colors": None})).mesh.colors is None
    assert course_scene({**d, "vertex_colors": None}).mesh.colors is None


@pytest.mark.parametrize(
    "change, error, message",
    [
        (lambda a: a.__setitem__(2, a[1]), ValueError, "^eye, lookat: expected two different points"),
        (lambda a: a.__setitem__(3, (0, 0, 0)), ValueError, "^up: expected a non-zero vector"),
        (lambda a: a.__setitem__(11, a[11] + 10_000), ValueError, r"^faces: expected indices in"),
        (lambda a: a.__setitem__(10, a[10][:, :5]), ValueError, r"^vert_colors: expected shape"),
        (lambda a: a.__setitem__(8, -1.0), ValueError, r"^W: expected a value > 0"),
        (lambda a: a.__setitem__(14, -0.5), ValueError, r"^light_amb: expected values >= 0"),
    ],
)
def test_course_scene_errors_name_the_arguments(change, error, message):
    args = list(course_args(terrain_course_dict()))
    change(args)
    with pytest.raises(error, match=message):
        course.course_scene(*args)


@pytest.mark.parametrize("shader", ["phong", "gouraud"])
def test_render_object_is_the_main_render_mirrored_left_right(gpu_renderer, shader, artifacts):
    d = terrain_course_dict()
    image = course.render_object(shader, *course_args(d))
    assert image.shape == (150, 200, 3) and image.dtype == np.float32
    main = gpu_renderer.render(course_scene(d), shader)
    diff = glphong.compare(image, main[:, ::-1])
    if diff.frac_over(2 / 255) > 0.01:
        glphong.save_png(np.concatenate([image, main[:, ::-1], diff.heatmap()], 1), artifacts / "mirror.png")
    assert diff.frac_over(2 / 255) <= 0.01, diff.summary()
    # The scene is not symmetric: unmirrored, most of the object would disagree.
    assert glphong.compare(image, main).frac_over(2 / 255) > 0.2
    # backend= picks the renderer: the oracle gives the same picture (docs/conventions.md section 6).
    oracle = course.render_object(shader, *course_args(d), backend="cpu")
    assert glphong.compare(oracle, image).frac_over(2 / 255) <= 0.005


@pytest.mark.parametrize("shader, shade", [("phong", course.shade_phong), ("gouraud", course.shade_gouraud)])
def test_shade_functions_over_every_triangle_give_render_objects_picture(shader, shade):
    """Another path: the course camera's projection (`project`: its basis cx = cy x cz, taken
    from look_at's) and the oracle's rasteriser, one triangle at a time, against the GPU's
    `render_object` (the main render mirrored)."""
    d = terrain_course_dict()
    args = course_args(d)
    mat, lights = args[12], args[13]
    verts, colors, faces = d["verts"], d["vertex_colors"], d["face_indices"]
    vp, depth = course.project(
        verts, d["focal"], d["cam_eye"], d["cam_lookat"], d["cam_up"], d["M"], d["N"], d["H"], d["W"]
    )
    normals = course.calculate_normals(verts, faces)
    X = np.empty((d["M"], d["N"], 3))
    X[:] = d["bg_color"]
    for f in faces.T:  # the terrain hides nothing of itself, so the order does not matter
        out = shade(
            vp[:, f],
            normals[:, f],
            colors[:, f],
            verts[:, f].mean(1),
            d["cam_eye"],
            mat,
            lights,
            d["Ia"],
            X,
            vertsw=verts[:, f],
            depths=depth[f],
        )
        assert out is X
    reference = course.render_object(shader, *args)
    diff = glphong.compare(X, reference)
    assert diff.frac_over(2 / 255) <= 0.005, diff.summary()
    assert diff.max_abs <= 3 / 255, diff.summary()


def test_project_rejects_a_camera_without_a_view_direction_as_camera_does():
    verts = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    args = (2.0, (0, 0, 5), (0, 0, 0), (0, 1, 0), 10, 10, 1.0, 1.0)  # focal ... W
    vp, depth = course.project(verts, *args)
    assert np.all(np.isfinite(vp)) and depth.tolist() == [5.0, 5.0]
    with pytest.raises(ValueError, match=r"^eye, lookat: expected two different points"):
        course.project(verts, 2.0, (0, 0, 5), (0, 0, 5), *args[3:])
    with pytest.raises(ValueError, match=r"^up: expected a direction not parallel"):
        course.project(verts, 2.0, (0, 0, 5), (0, 0, 0), (0, 0, 3), *args[4:])
    with pytest.raises(ValueError, match=r"^up: expected a non-zero vector"):
        course.project(verts, 2.0, (0, 0, 5), (0, 0, 0), (0, 0, 0), *args[4:])
    with pytest.raises(ValueError, match=r"^W: expected a value > 0"):
        course.project(verts, *args[:7], 0.0)


def test_shade_phong_without_world_positions_lights_every_pixel_at_bcoords():
    """The course's definition: no per-pixel point, so the centroid `bcoords` is lit."""
    X = np.zeros((20, 30, 3))
    vertsp = np.array([[2.0, 27.0, 5.0], [1.0, 4.0, 18.0]])
    normals = np.array([[0, 0, 1], [0.3, 0, 1], [0, 0.4, 1]], float).T
    colors = np.array([[1, 0, 0], [0, 1, 0], [0.2, 0.2, 1]], float).T
    world = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0.5]], float).T
    centroid = world.mean(1)
    lights = [course.PointLight((1, 1, 1.5), (1, 1, 1))]
    course.shade_phong(vertsp, normals, colors, centroid, (0.5, 0.5, 3), MAT, lights, AMB, X)
    covered = np.any(X > 0, axis=2)
    assert 150 < covered.sum() < 300  # about the triangle's area, 212.5 pixels
    # Re-light each covered pixel at the centroid with its interpolated normal and colour.
    Y = np.zeros_like(X)
    course.shade_phong(
        vertsp,
        normals,
        colors,
        centroid,
        (0.5, 0.5, 3),
        MAT,
        lights,
        AMB,
        Y,
        vertsw=np.repeat(centroid[:, None], 3, axis=1),
    )
    np.testing.assert_allclose(X, Y, atol=1e-12)
    # With the corners' own positions the picture changes: the point lit moves per pixel.
    Z = np.zeros_like(X)
    course.shade_phong(vertsp, normals, colors, centroid, (0.5, 0.5, 3), MAT, lights, AMB, Z, vertsw=world)
    assert np.abs(Z - X).max() > 0.05


def test_shade_gouraud_interpolates_the_lit_vertex_colours_over_the_pixels():
    X = np.zeros((40, 40, 3))
    vertsp = np.array([[0.25, 39.75, 3.125], [0.375, 5.25, 39.875]])  # on the 1/256 pixel grid
    normals = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1]], float).T
    colors = np.array([[1, 0.5, 0], [0, 1, 0.5], [0.5, 0, 1]], float).T
    world = np.array([[0, 0, 0], [2, 0, 0], [0, -2, 0]], float).T
    lights = [course.PointLight((1, -1, 2), (1, 1, 1))]
    course.shade_gouraud(vertsp, normals, colors, world.mean(1), (0, 0, 4), MAT, lights, AMB, X, vertsw=world)
    lit = np.array(
        [
            course.light(world[:, k], normals[:, k], colors[:, k], (0, 0, 4), MAT, lights, AMB)
            for k in range(3)
        ]
    )
    rows, cols = np.nonzero(X.any(axis=2))
    assert abs(len(rows) - 773) < 25  # the triangle's area is 773 pixels
    # Screen-space barycentrics of the pixel centres (no depths given: affine interpolation).
    T = np.vstack([vertsp, np.ones(3)])
    bary = np.linalg.solve(T, np.vstack([cols + 0.5, rows + 0.5, np.ones(len(rows))])).T
    assert bary.min() > -1e-9
    np.testing.assert_allclose(X[rows, cols], bary @ lit, atol=1e-9)


def test_shade_argument_errors():
    p = np.array([[0.0, 10, 0], [0, 0, 10]])
    n = np.array([[0, 0, 1]] * 3, float).T
    c = np.full((3, 3), 0.5)
    lights = [course.PointLight((0, 0, 5), 1)]
    with pytest.raises(ValueError, match=r"^vertsp: expected shape \(2, 3\)"):
        course.shade_phong(p.T, n, c, (0, 0, 0), (0, 0, 5), MAT, lights, AMB, np.zeros((9, 9, 3)))
    with pytest.raises(
        ValueError, match=r"^vertsc: expected RGB values in \[0, 1\], got values from 0.5 to 255"
    ):
        course.shade_phong(
            p, n, np.where(np.eye(3) > 0, 255, c), (0, 0, 0), (0, 0, 5), MAT, lights, AMB, np.zeros((9, 9, 3))
        )
    with pytest.raises(TypeError, match=r"^X: expected a writable float image"):
        course.shade_phong(p, n, c, (0, 0, 0), (0, 0, 5), MAT, lights, AMB, np.zeros((9, 9, 3), np.uint8))
    with pytest.raises(ValueError, match="^depths: expected positive depths"):
        course.shade_gouraud(
            p, n, c, (0, 0, 0), (0, 0, 5), MAT, lights, AMB, np.zeros((9, 9, 3)), depths=(1, -1, 1)
        )


def test_the_lighting_terms_add_up_to_the_all_terms_image():
    d = terrain_course_dict(bg=(0, 0, 0))
    for shader in ("gouraud", "phong"):
        parts = [
            course.render_object(shader, *course_args(d, **terms))
            for terms in (dict(kd=0, ks=0), dict(ka=0, ks=0), dict(ka=0, kd=0))
        ]
        everything = course.render_object(shader, *course_args(d)).astype(np.float64)
        total = np.sum(parts, axis=0, dtype=np.float64)
        unclipped = everything < 254.5 / 255  # per channel: where the clamp did nothing
        assert unclipped.mean() > 0.9
        assert all(p.max() > 0.05 for p in parts)  # each term is visible on its own
        # Each image is rounded to 1/255: three parts and the total differ by <= 2/255.
        assert np.abs(total - everything)[unclipped].max() <= 2 / 255 + 1e-6


def test_render_object_argument_errors():
    d = terrain_course_dict()
    args = list(course_args(d))
    with pytest.raises(ValueError, match="^shader: expected one of 'gouraud', 'phong'"):
        course.render_object("toon", *args)
    bad = list(args)
    bad[9] = d["verts"].T  # verts given a row per vertex
    with pytest.raises(ValueError, match=r"^verts: expected shape \(3, N\)"):
        course.render_object("phong", *bad)
    bad = list(args)
    bad[10] = d["vertex_colors"] * 255
    with pytest.raises(ValueError, match=r"^vert_colors: expected RGB values in \[0, 1\]"):
        course.render_object("phong", *bad)
    bad = list(args)
    bad[5] = 150.5
    with pytest.raises(TypeError, match="^M: expected an integer"):
        course.render_object("phong", *bad)


# -- the course scene ----------------------------------------------------------------------------


def test_course_scene_framing_puts_the_head_on_the_right(course_dict, gpu_renderer):
    d = course_dict
    image = course.render_object("phong", *course_args(d))
    assert image.shape == (d["M"], d["N"], 3)
    mask = np.any(np.abs(image - d["bg_color"]) > 1.5 / 255, axis=2)
    verts = d["verts"].astype(np.float64)
    vp, depth = course.project(
        verts, d["focal"], d["cam_eye"], d["cam_lookat"], d["cam_up"], d["M"], d["N"], d["H"], d["W"]
    )
    # The picture's extent is the projected vertices' extent (pixel centres inside it).
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    assert abs(cols.min() + 0.5 - vp[0].min()) <= 1 and abs(cols.max() + 0.5 - vp[0].max()) <= 1
    assert abs(rows.min() + 0.5 - vp[1].min()) <= 1 and abs(rows.max() + 0.5 - vp[1].max()) <= 1
    # The head: of the vertices above the base (upper half in world y), the one furthest to
    # world -x (the nose). The course's framing puts it on the right of the picture, and the
    # dog ends there in the picture's row through it.
    y = verts[1]
    upper = np.flatnonzero(y > (y.min() + y.max()) / 2)
    nose = upper[np.argmin(verts[0, upper])]
    col, row = vp[:, nose]
    assert col > 0.85 * d["N"]
    assert abs(np.flatnonzero(mask[int(row)]).max() + 0.5 - col) <= 1.5
    # The main API frames the same camera the other way round: the head on the left.
    main = gpu_renderer.render(course_scene(d), "phong")
    main_mask = np.any(np.abs(main - d["bg_color"]) > 1.5 / 255, axis=2)
    assert np.flatnonzero(main_mask[int(row)]).min() + 0.5 < 0.15 * d["N"]
    assert glphong.compare(image, main[:, ::-1]).frac_over(2 / 255) <= 0.01


def triangle_id_buffer(d):
    """(M, N) index of the triangle seen at each pixel (-1: background) in the course's
    framing, from the oracle's rasteriser and depth buffer; also the pixels' barycentrics."""
    from glphong.cpu.raster import rasterize, resolve_depth

    verts, faces = d["verts"].astype(np.float64), d["face_indices"].T
    M, N = int(d["M"]), int(d["N"])
    vp, depth = course.project(
        verts, d["focal"], d["cam_eye"], d["cam_lookat"], d["cam_up"], M, N, d["H"], d["W"]
    )
    inv = 1.0 / depth
    near, far = inv.max() * 1.001, inv.min() * 0.999
    z = (near - inv) / (near - far)  # in (0, 1), affine in screen space as GL's depth is
    screen = np.stack([vp[0], vp[1], z], axis=-1)[faces]
    buffer = resolve_depth(rasterize(screen, N, M, inv[faces]), N, M)
    pixel, tri, bary = buffer.visible()
    ids = np.full(M * N, -1)
    ids[pixel] = tri
    return ids.reshape(M, N), pixel, tri, bary


def centroid_lit_image(d, pixel, tri, bary):
    """The seed's Phong shading: normal and colour interpolated per pixel, but every pixel lit
    at its triangle's centroid. (M, N, 3) uint8."""
    verts, faces = d["verts"].astype(np.float64).T, d["face_indices"].T
    colors = d["vertex_colors"].astype(np.float64).T
    normals = course.calculate_normals(verts.T, faces.T).T

    def interp(attr):
        return np.einsum("pk,pkc->pc", bary, attr[faces[tri]])

    centroid = verts[faces].mean(axis=1)[tri]
    lights = [glphong.PointLight(p, i) for p, i in zip(d["light_positions"], d["light_intensities"])]
    lit = phong_reference(
        centroid,
        interp(normals),
        interp(colors),
        d["cam_eye"],
        lights,
        float(d["ka"]),
        float(d["kd"]),
        float(d["ks"]),
        float(d["n"]),
        d["Ia"],
    )
    image = np.empty((int(d["M"]) * int(d["N"]), 3))
    image[:] = d["bg_color"]
    image[pixel] = lit
    return to_uint8(image.reshape(int(d["M"]), int(d["N"]), 3))


def edge_pairs(faces):
    """Sorted keys t1 * T + t2 (t1 < t2) of the triangle pairs that share an edge."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    t = np.tile(np.arange(len(faces)), 3)
    key = e[:, 0] * (faces.max() + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, t = key[order], t[order]
    same = np.flatnonzero(key[1:] == key[:-1])
    lo, hi = np.minimum(t[same], t[same + 1]), np.maximum(t[same], t[same + 1])
    return np.unique(lo * len(faces) + hi)


def seam_energy(image, ids, pairs, n_tris):
    """(mean step excess across shared triangle edges, the same inside triangles), in 8-bit
    levels per channel.

    Along every row and column, take runs of four pixels a b | c e with a, b in one triangle
    and c, e in one triangle. The step c - b is compared with the slopes beside it, s1 = b - a
    and s2 = e - c: a continuous picture (even with a kink at the edge, as interpolated
    normals give) steps by something between s1 and s2; the excess beyond that interval is
    the jump a seam adds. Runs across an edge that two mesh-adjacent triangles share are the
    "edge" sample; runs inside one triangle, the reference. Channels that touch 0 or 255 in the
    run are left out (the clamp hides both jumps and slopes).
    """
    image = image.astype(np.float64)
    sums = {"edge": [], "inside": []}
    for img, tid in ((image, ids), (image.transpose(1, 0, 2), ids.T)):
        a, b, c, e = img[:, :-3], img[:, 1:-2], img[:, 2:-1], img[:, 3:]
        ta, tb, tc, te = tid[:, :-3], tid[:, 1:-2], tid[:, 2:-1], tid[:, 3:]
        ok = (ta >= 0) & (ta == tb) & (tc == te) & (tc >= 0)
        s1, s2, step = b - a, e - c, c - b
        excess = np.maximum(0.0, np.maximum(step - np.maximum(s1, s2), np.minimum(s1, s2) - step))
        unclipped = np.all([(x > 0) & (x < 255) for x in (a, b, c, e)], axis=0)
        key = np.minimum(tb, tc) * n_tris + np.maximum(tb, tc)
        shared = np.isin(key, pairs)
        for name, where in (("edge", ok & (tb != tc) & shared), ("inside", ok & (tb == tc))):
            sums[name].append(excess[where][unclipped[where]])
    edge, inside = np.concatenate(sums["edge"]), np.concatenate(sums["inside"])
    assert len(edge) > 10000 and len(inside) > 10000
    return float(edge.mean()), float(inside.mean())


def test_course_scene_phong_shows_no_triangle_edge_seams(course_dict, artifacts):
    d = course_dict
    ids, pixel, tri, bary = triangle_id_buffer(d)
    pairs = edge_pairs(d["face_indices"].T)
    n_tris = d["face_indices"].shape[1]
    phong = to_uint8(course.render_object("phong", *course_args(d)))
    seed = centroid_lit_image(d, pixel, tri, bary)
    not_background = np.any(phong != to_uint8(np.asarray(d["bg_color"])[None, None]), axis=2)
    assert (ids[not_background] >= 0).mean() > 0.995  # the oracle's coverage is the GPU's
    phong_edge, phong_inside = seam_energy(phong, ids, pairs, n_tris)
    seed_edge, seed_inside = seam_energy(seed, ids, pairs, n_tris)
    report = (
        f"phong: edge {phong_edge:.3f} inside {phong_inside:.3f}; centroid-lit: edge "
        f"{seed_edge:.3f} inside {seed_inside:.3f}"
    )
    glphong.save_png(np.concatenate([phong, seed], axis=1), artifacts / "phong_vs_centroid_lit.png")
    (artifacts / "seams.txt").write_text(report + "\n")
    # Measured: phong 0.47 vs 0.33 (ratio 1.4: the kinks of interpolated normals);
    # centroid-lit 0.95 vs 0.33 (ratio 2.8).
    assert phong_edge < 1.7 * phong_inside, report
    assert seed_edge > 2.2 * seed_inside, report
    assert seed_edge - seed_inside > 3 * (phong_edge - phong_inside), report
