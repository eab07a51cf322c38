"""The same scene, camera, size and readback in PyVista (interpolation="phong") and pyrender,
where they are installed (``pip install -e '.[bench]'``). Each returns the median steady frame
time in ms, or None when the library is missing or cannot render here."""

from __future__ import annotations

import os

import numpy as np

import glphong


def _median_ms(step, frames: int, warmup: int = 3) -> float:
    from gpu_frame import median_ms

    counter = iter(range(10**9))
    return median_ms(lambda: step(next(counter)), frames, warmup)["median_ms"]


def pyvista_plotter(scene: glphong.Scene):
    """A PyVista off-screen plotter showing `scene` (Phong interpolation, the same lights)."""
    import pyvista as pv

    mesh = scene.mesh
    faces = np.hstack([np.full((len(mesh.faces), 1), 3), mesh.faces]).ravel()
    poly = pv.PolyData(np.asarray(mesh.vertices), faces)
    poly.point_data["Normals"] = np.asarray(mesh.normals)
    cam = scene.camera
    pl = pv.Plotter(off_screen=True, window_size=(cam.width, cam.height), lighting="none")
    pl.disable_anti_aliasing()
    mat = scene.material
    kw = dict(
        interpolation="phong",
        ambient=mat.ka,
        diffuse=mat.kd,
        specular=mat.ks,
        specular_power=max(mat.shininess, 1.0),
        smooth_shading=True,
    )
    if mesh.colors is not None:
        poly.point_data["rgb"] = (np.asarray(mesh.colors) * 255).astype(np.uint8)
        pl.add_mesh(poly, scalars="rgb", rgb=True, **kw)
    else:
        pl.add_mesh(poly, color=tuple(mat.color), **kw)
    for light in scene.lights:
        pl.add_light(
            pv.Light(
                position=tuple(light.position),
                color=tuple(np.clip(light.intensity, 0, 1)),
                positional=True,
                cone_angle=180,
                light_type="scene light",
            )
        )
    pl.background_color = tuple(scene.background)
    pl.camera.position, pl.camera.focal_point, pl.camera.up = (
        tuple(cam.eye),
        tuple(cam.target),
        tuple(cam.up),
    )
    pl.camera.view_angle = cam.fov_y
    return pl


def pyvista_frame_ms(scene: glphong.Scene, frames: int = 20):
    try:
        import pyvista  # noqa: F401
    except ImportError:
        return None
    pl = pyvista_plotter(scene)
    cam = pl.camera
    base = cam.position

    def step(i):
        # A tiny camera change makes VTK draw the frame again; then read it back to NumPy.
        cam.position = (base[0] + 1e-6 * (i % 2), base[1], base[2])
        pl.render()
        pl.screenshot(return_img=True)

    try:
        return _median_ms(step, frames)
    finally:
        pl.close()


def pyrender_setup(scene: glphong.Scene):
    """(renderer, pyrender scene, camera node, camera pose) showing `scene` in pyrender."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pyrender
    import trimesh

    mesh = scene.mesh
    tm = trimesh.Trimesh(
        mesh.vertices,
        mesh.faces,
        vertex_normals=mesh.normals,
        process=False,
        vertex_colors=None if mesh.colors is None else (np.asarray(mesh.colors) * 255).astype(np.uint8),
    )
    cam = scene.camera
    pr_scene = pyrender.Scene(bg_color=tuple(scene.background) + (1.0,), ambient_light=tuple(scene.ambient))
    pr_scene.add(pyrender.Mesh.from_trimesh(tm, smooth=True))
    pose = np.linalg.inv(cam.view_matrix())
    near, far = scene.clip_range()
    node = pr_scene.add(
        pyrender.PerspectiveCamera(yfov=np.radians(cam.fov_y), aspectRatio=cam.aspect, znear=near, zfar=far),
        pose=pose,
    )
    for light in scene.lights:
        lp = np.eye(4)
        lp[:3, 3] = light.position
        pr_scene.add(pyrender.PointLight(color=np.clip(light.intensity, 0, 1), intensity=1.0), pose=lp)
    return pyrender.OffscreenRenderer(cam.width, cam.height), pr_scene, node, pose


def pyrender_frame_ms(scene: glphong.Scene, frames: int = 20):
    try:
        r, pr_scene, node, pose = pyrender_setup(scene)
    except ImportError:
        return None
    except Exception as exc:  # no EGL for PyOpenGL, old PyOpenGL, ...
        print(f"  (pyrender could not start: {type(exc).__name__}: {exc})")
        return None

    def step(i):
        pose2 = pose.copy()
        pose2[0, 3] += 1e-6 * (i % 2)
        pr_scene.set_pose(node, pose2)
        r.render(pr_scene)

    try:
        return _median_ms(step, frames)
    finally:
        r.delete()
