"""The default framing of a mesh or scene: the camera that shows all of it (docs/conventions.md
section 4), the world point-light rig around it, and `default_view`, camera and lights as a
`DefaultView`."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .bounds import framing_distance
from .readers.meshes import from_trimesh_scene
from .scene import Camera, Material, Mesh, Object, PointLight, Scene, _is_trimesh_scene, as_mesh
from .scene import default_lights as camera_lights


class DefaultView(NamedTuple):
    """The default view of a mesh: a `Camera` and the lights that go with it."""

    camera: Camera
    lights: tuple


def framing_sphere(mesh: Mesh | Scene) -> tuple[np.ndarray, float]:
    """(centre, radius) of a mesh, or of all of a scene's objects in world space: the one
    bounds rule of `glphong.bounds` (the vertices faces use, transformed; a stray unused vertex
    neither shrinks nor moves the frame; any scale frames alike)."""
    return mesh.bounding_sphere()


def default_camera(mesh: Mesh | Scene, width: int = 512, height: int = 512, fov_y: float = 35.0) -> Camera:
    """A camera that frames the bounding sphere (`framing_sphere`) of a mesh, or of a scene's
    objects, from the front (+z),
    a little above, for a `width` x `height` image: the sphere fits the narrower side."""
    centre, radius = framing_sphere(mesh)
    distance = framing_distance(radius, fov_y, width, height)
    direction = np.array([0.35, 0.45, 1.0])
    direction /= np.linalg.norm(direction)
    return Camera(centre + direction * distance, centre, (0, 1, 0), fov_y=fov_y, width=width, height=height)


def point_light_rig(mesh: Mesh | Scene) -> tuple:
    """World point lights around a mesh's or a scene's bounding sphere: a key light above
    right, a dimmer fill from the left, a rim light behind (for the tweak page, whose sliders
    move point lights). Scenes without lights, mesh files and scene files without [[lights]]
    get the camera-fixed `glphong.scene.default_lights` instead."""
    centre, radius = framing_sphere(mesh)
    return (
        PointLight(centre + radius * np.array([2.5, 3.0, 3.5]), (0.85, 0.85, 0.8)),
        PointLight(centre + radius * np.array([-3.5, 1.0, 2.0]), (0.3, 0.32, 0.4)),
        PointLight(centre + radius * np.array([0.0, 2.0, -4.0]), (0.25, 0.25, 0.25)),
    )


def framed_scene(
    mesh,
    width: int = 512,
    height: int = 512,
    *,
    lights=None,
    material: Material | None = None,
    fov_y: float = 35.0,
) -> Scene:
    """`mesh` (a `Mesh`, a sequence of `Object`s, or a ``trimesh.Trimesh`` or
    ``trimesh.Scene``) with `default_camera` framing all of it (vertical field of view
    `fov_y` degrees), `lights` (default: the camera-fixed rig `glphong.scene.default_lights`)
    and `material` (default `Material()`; a bare Mesh's)."""
    if _is_trimesh_scene(mesh):
        mesh = from_trimesh_scene(mesh)
    elif not isinstance(mesh, (Mesh, Object, list, tuple)):
        mesh = as_mesh(mesh)
    probe = Scene(mesh, _PROBE_CAMERA, (), material)
    return Scene(
        probe.objects,
        default_camera(probe, width, height, fov_y),
        camera_lights() if lights is None else lights,
        probe.material,
        ambient=(0.2, 0.2, 0.2),
        background=(0.0, 0.0, 0.0),
    )


#: Stands in for the camera while the bounds of a scene to be framed are taken.
_PROBE_CAMERA = Camera((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


def default_view(mesh_or_scene, width: int = 512, height: int = 512, *, fov_y: float = 35.0) -> DefaultView:
    """The default framing that mesh files get, for a mesh made in code: (camera, the
    camera-fixed light rig `glphong.scene.default_lights`),
    the camera for a `width` x `height` image with vertical field of view `fov_y` degrees.
    Takes a `Mesh`, a ``trimesh.Trimesh``, a ``trimesh.Scene`` (all its nodes) or a `Scene`
    (its mesh); use as ``Scene(mesh, *glphong.default_view(mesh, 640, 480))``."""
    if isinstance(mesh_or_scene, Scene):
        target: Mesh | Scene = mesh_or_scene
    elif _is_trimesh_scene(mesh_or_scene):
        target = Scene(from_trimesh_scene(mesh_or_scene), _PROBE_CAMERA, ())
    else:
        target = as_mesh(mesh_or_scene)
    return DefaultView(default_camera(target, width, height, fov_y), camera_lights())
