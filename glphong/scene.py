"""The scene model: Mesh, Texture, Material, Object, Camera, PointLight, DirectionalLight, Scene.

Plain, immutable data, validated once when built (docs/conventions.md sections 3, 4, 9, 10). Both
renderers read these and nothing else. Use ``dataclasses.replace(obj, field=...)`` for a changed copy.
The mesh, the camera, the lights and the material are defined in `glphong.mesh`,
`glphong.camera`, `glphong.lights` and `glphong.material`, and are part of the scene model here
too.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import bounds as bounds_rule
from . import validate as _v
from .camera import MAX_IMAGE_SIDE, PROJECTIONS, Camera, clip_range
from .errors import InvalidTypeError, InvalidValueError, describe
from .lights import LIGHT_SPACES, DirectionalLight, Light, PointLight, SpotLight, default_lights
from .material import WRAP_MODES, Material, Texture
from .mesh import Mesh, _is_trimesh, as_mesh
from .shadows import MAX_SHADOW_MAP_SIZE, SHADOW_MAP_SIZE
from .value_types import Vec3, _frozen, _ValueEquality

__all__ = [
    "MAX_IMAGE_SIDE",
    "MAX_TRANSFORM_ENTRY",
    "PROJECTIONS",
    "LIGHT_SPACES",
    "WRAP_MODES",
    "Camera",
    "DirectionalLight",
    "Light",
    "Material",
    "Mesh",
    "Object",
    "PointLight",
    "Scene",
    "SpotLight",
    "Texture",
    "Vec3",
    "as_mesh",
    "clip_range",
    "default_lights",
]


#: The largest entry a transform may have: the float32 range the renderers draw in (a larger
#: one cannot be drawn, and its determinant may overflow float64).
MAX_TRANSFORM_ENTRY = float(np.finfo(np.float32).max)


#: The `Object`s of a ``trimesh.Scene``: `glphong.readers.meshes.from_trimesh_scene`, attached by
#: the package's entry (glphong/__init__.py) so that the scene model imports no file reader.
trimesh_scene_objects: Callable[[Any], tuple[Object, ...]] | None = None


def _is_trimesh_scene(value) -> bool:
    return type(value).__name__ == "Scene" and type(value).__module__.startswith("trimesh")


def _transform(value) -> np.ndarray:
    m = _v.as_array("transform", value, (4, 4))
    if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise InvalidValueError(
            f"transform: expected an affine 4x4 matrix whose last row is "
            f"0 0 0 1, got last row {m[3].tolist()}"
        )
    largest = float(np.abs(m).max())
    if largest > MAX_TRANSFORM_ENTRY:
        raise InvalidValueError(
            f"transform: expected entries of at most {MAX_TRANSFORM_ENTRY:.3g} in size (the float32 "
            f"range the renderers draw in), got one of {largest:.3g}"
        )
    linear = m[:3, :3]
    scale = float(np.abs(linear).max())
    if scale == 0 or abs(float(np.linalg.det(linear))) <= 1e-12 * scale**3:
        raise InvalidValueError(
            f"transform: expected an invertible matrix, got one whose 3x3 part "
            f"is singular: {linear.round(6).tolist()}"
        )
    return m


@dataclass(frozen=True, eq=False)
class Object(_ValueEquality):
    """One mesh placed in a scene (docs/conventions.md section 9): `mesh`, its `material`, and `transform`, a
    4x4 affine model matrix (last row 0 0 0 1, invertible; a mirror is allowed) taking the
    mesh's own coordinates to the world's; None means the identity. `name` is for people
    (files give their node names). One Mesh in many Objects is uploaded once. casts_shadow:
    whether it casts shadows from the lights that have `shadow=True` (every object receives
    them; docs/conventions.md section 13)."""

    mesh: Mesh
    material: Material = field(default_factory=Material)
    transform: np.ndarray | None = None
    name: str | None = None
    casts_shadow: bool = True

    def __post_init__(self):
        object.__setattr__(self, "mesh", as_mesh(self.mesh))
        if not isinstance(self.material, Material):
            raise InvalidTypeError(f"material: expected a glphong.Material, got {describe(self.material)}")
        m = np.eye(4) if self.transform is None else _transform(self.transform)
        object.__setattr__(self, "transform", _frozen(m))
        if self.name is not None and not isinstance(self.name, str):
            raise InvalidTypeError(f"name: expected a string or None, got {describe(self.name)}")
        if not isinstance(self.casts_shadow, (bool, np.bool_)):
            raise InvalidTypeError(f"casts_shadow: expected True or False, got {describe(self.casts_shadow)}")
        object.__setattr__(self, "casts_shadow", bool(self.casts_shadow))

    @property
    def normal_matrix(self) -> np.ndarray:
        """3 x 3 ``(M^-1)^T`` of the transform's linear part: takes normals to the world."""
        cached = self.__dict__.get("_normal_matrix")
        if cached is None:
            cached = _frozen(np.linalg.inv(self.transform[:3, :3]).T)  # type: ignore[index]
            object.__setattr__(self, "_normal_matrix", cached)
        return cached

    def world_bounds(self) -> np.ndarray:
        """(2, 3) world box of the object: its mesh's used vertices, transformed (cached)."""
        return bounds_rule.object_boxes([self])[0]

    def __repr__(self) -> str:
        name = f"{self.name!r}, " if self.name else ""
        return f"Object({name}{self.mesh!r})"


_NO_MESH = object()


@dataclass(frozen=True, eq=False, init=False)
class Scene(_ValueEquality):
    """Everything one frame needs (docs/conventions.md section 9): objects, camera, lights, ambient intensity
    (RGB, the formula's Ia) and background colour (RGB in [0, 1]).

    objects: a sequence of `Object`s (a bare `Mesh` or ``trimesh.Trimesh`` in it gets
    `material`), a single `Mesh`, or a ``trimesh.Scene`` (its nodes, `glphong.from_trimesh_scene`).
    An `Object` keeps its own material wherever it goes. A scene of one object is the one-mesh
    scene of earlier releases: `scene.material` is its object's material, and a `material`
    given to it (``Scene(mesh, camera, lights, material)``, ``dataclasses.replace(scene,
    material=m)``) is what that object is drawn with; in a scene of several objects `material`
    is only what bare meshes get. lights: `PointLight`s, `SpotLight`s and
    `DirectionalLight`s; None (not given) means `default_lights()`, `[]` means none.
    background: RGB, RGBA, or None for a transparent background (alpha 0 where nothing is
    drawn; the colour there is black); `background_alpha` holds that alpha.
    shadow_map_size: texels on a side of each shadow map of the lights with ``shadow=True``
    (docs/conventions.md section 13; default 1024, at most 8192).
    ``dataclasses.replace(scene, mesh=m)`` swaps the mesh of a one-object scene.
    """

    objects: tuple[Object, ...]
    camera: Camera
    lights: tuple[Light, ...]
    ambient: Vec3
    background: Vec3
    background_alpha: float
    shadow_map_size: int

    def __init__(
        self,
        objects=None,
        camera=None,
        lights=None,
        material=None,
        ambient=(0.2, 0.2, 0.2),
        background=(0.0, 0.0, 0.0),
        background_alpha=None,
        *,
        mesh=_NO_MESH,
        shadow_map_size=SHADOW_MAP_SIZE,
    ):
        if (
            material is None
            and mesh is _NO_MESH
            and _stored_form(objects, camera, lights, ambient, background, background_alpha, shadow_map_size)
        ):
            # Every value as a Scene holds it (what dataclasses.replace passes: every frame of
            # an orbit): nothing to convert, and what the checks below test holds already.
            for name, value in (
                ("objects", objects),
                ("camera", camera),
                ("lights", lights),
                ("_material", None),
                ("ambient", ambient),
                ("background", background),
                ("background_alpha", background_alpha),
                ("shadow_map_size", shadow_map_size),
            ):
                object.__setattr__(self, name, value)
            return
        if material is not None and not isinstance(material, Material):
            raise InvalidTypeError(f"material: expected a glphong.Material, got {describe(material)}")
        given = material
        own_materials = isinstance(objects, tuple) and objects and all(isinstance(o, Object) for o in objects)
        if material is None and not (mesh is _NO_MESH and own_materials):
            material = Material()
        # else: objects that all have their own materials (every dataclasses.replace of a
        # scene): the bare meshes' material is made only when asked for (`material`).
        if mesh is not _NO_MESH:  # the one-mesh keyword of earlier releases, and replace(mesh=)
            mesh = as_mesh(mesh, "mesh")
            if objects is not None:
                current = _objects_tuple(objects, material)
                if len(current) > 1:
                    raise InvalidValueError(
                        "mesh: a scene of several objects has no single mesh to "
                        "replace; give `objects` instead"
                    )
                objects = (dataclasses.replace(current[0], mesh=mesh),)  # its material, transform
            else:
                objects = mesh
        if objects is None:
            raise InvalidTypeError(
                "objects: expected a glphong.Mesh or a sequence of glphong.Object, got None"
            )
        if _is_trimesh_scene(objects) and trimesh_scene_objects is not None:
            objects = trimesh_scene_objects(objects)
        if _is_trimesh(objects):
            objects = as_mesh(objects, "objects")
        objs = (
            (Object(objects, material),) if isinstance(objects, Mesh) else _objects_tuple(objects, material)
        )
        if given is not None and len(objs) == 1 and objs[0].material is not given:
            objs = (dataclasses.replace(objs[0], material=given),)  # the one-object scene's material
        if not isinstance(camera, Camera):
            raise InvalidTypeError(f"camera: expected a glphong.Camera, got {describe(camera)}")
        if lights is None:
            lights = default_lights()
        elif isinstance(lights, (PointLight, SpotLight, DirectionalLight)):
            lights = (lights,)
        else:
            try:
                lights = tuple(lights)
            except TypeError:
                raise InvalidTypeError(
                    f"lights: expected a sequence of glphong.PointLight, glphong.SpotLight "
                    f"or glphong.DirectionalLight, got {describe(lights)}"
                ) from None
        for i, light in enumerate(lights):
            if not isinstance(light, (PointLight, SpotLight, DirectionalLight)):
                raise InvalidTypeError(
                    f"lights[{i}]: expected a glphong.PointLight, glphong.SpotLight or "
                    f"glphong.DirectionalLight, got {describe(light)}"
                )
        if background is None:
            rgb, alpha = np.zeros(3), 0.0
        else:
            arr = np.asarray(background) if isinstance(background, (list, tuple, np.ndarray)) else None
            if arr is not None and arr.shape == (4,):
                alpha = _v.real("background alpha", arr[3], low=0, high=1)
                rgb = _v.vec3("background", arr[:3], unit_range=True)
            else:
                rgb, alpha = _v.vec3("background", background, unit_range=True), 1.0
        if background_alpha is not None:
            alpha = _v.real("background_alpha", background_alpha, low=0, high=1)
        for name, value in (
            ("objects", objs),
            ("camera", camera),
            ("lights", lights),
            ("_material", material),
            ("ambient", _frozen(_v.vec3("ambient", ambient, nonnegative=True))),
            ("background", _frozen(rgb)),
            ("background_alpha", alpha),
            (
                "shadow_map_size",
                _v.integer("shadow_map_size", shadow_map_size, low=16, high=MAX_SHADOW_MAP_SIZE),
            ),
        ):
            object.__setattr__(self, name, value)

    # -- one-object access (earlier releases' Scene held one mesh) --------------------------------

    @property
    def material(self) -> Material:
        """The material of a one-object scene's object; in a scene of several objects, the one
        its bare meshes got (each `Object` has its own)."""
        if len(self.objects) == 1:
            return self.objects[0].material
        material = self.__dict__["_material"]
        if material is None:
            material = Material()
            object.__setattr__(self, "_material", material)
        return material

    @property
    def mesh(self) -> Mesh:
        """The mesh of a one-object scene (a scene of several objects has no single mesh)."""
        return self._only().mesh

    @property
    def transparent(self) -> bool:
        """Whether the background is (partly) transparent, so pictures carry alpha."""
        return self.background_alpha < 1.0

    def _only(self) -> Object:
        if len(self.objects) != 1:
            from .errors import GlphongError

            raise GlphongError(f"this scene holds {len(self.objects)} objects, not one: use scene.objects")
        return self.objects[0]

    # -- derived --------------------------------------------------------------------------------

    def bounds(self) -> np.ndarray:
        """(2, 3) world box of every object (`glphong.bounds`: the used vertices, transformed;
        each object keeps its own box, so a scene with another camera costs a union)."""
        cached = self.__dict__.get("_bounds")
        if cached is None:
            cached = _frozen(bounds_rule.union(bounds_rule.object_boxes(self.objects)))
            object.__setattr__(self, "_bounds", cached)
        return cached

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre, radius) of the sphere around `bounds` (`glphong.bounds.sphere`)."""
        return bounds_rule.sphere(self.bounds())

    def world_lights(self) -> tuple[Light, ...]:
        """The lights with every camera-fixed one turned into world coordinates for this
        camera (docs/conventions.md section 9): what both renderers light with."""
        cached = self.__dict__.get("_world_lights")
        if cached is None:
            to_world = None
            out = []
            for light in self.lights:
                if light.space == "camera":
                    if to_world is None:
                        to_world = self.camera.camera_to_world()
                    if isinstance(light, PointLight):
                        p = to_world[:3, :3] @ light.position + to_world[:3, 3]
                        light = dataclasses.replace(light, position=p, space="world")
                    elif isinstance(light, SpotLight):
                        p = to_world[:3, :3] @ light.position + to_world[:3, 3]
                        d = to_world[:3, :3] @ light.direction
                        light = dataclasses.replace(light, position=p, direction=d, space="world")
                    else:
                        d = to_world[:3, :3] @ light.direction
                        light = dataclasses.replace(light, direction=d, space="world")
                out.append(light)
            cached = tuple(out)
            object.__setattr__(self, "_world_lights", cached)
        return cached

    def clip_range(self) -> tuple[float, float]:
        """(near, far): the camera's own, or a range that encloses the scene's bounding sphere
        as seen along the view direction (with a margin; near > 0 for a perspective camera)."""
        centre, radius = self.bounding_sphere()
        return clip_range(self.camera, centre, radius)

    def mvp(self) -> np.ndarray:
        """4 x 4 world-to-clip matrix (projection @ view); computed once per Scene."""
        cached = self.__dict__.get("_mvp")
        if cached is None:
            near, far = self.clip_range()
            cached = self.camera.projection_matrix(near, far) @ self.camera.view_matrix()
            cached.flags.writeable = False
            object.__setattr__(self, "_mvp", cached)  # a Scene is immutable, so this stays true
        return cached

    def surface_colors(self) -> np.ndarray:
        """(V, 3) per-vertex surface colour of a one-object scene: the mesh's colours, or the
        material colour."""
        obj = self._only()
        if obj.mesh.colors is not None:
            return obj.mesh.colors
        return np.broadcast_to(obj.material.color, obj.mesh.vertices.shape)


_LIGHT_TYPES = (PointLight, SpotLight, DirectionalLight)


def _stored_form(objects, camera, lights, ambient, background, background_alpha, shadow_map_size) -> bool:
    """Whether the arguments are exactly what a Scene stores after its checks: a non-empty
    tuple of `Object`s, a `Camera`, a tuple of lights, ambient and background as read-only
    float64 3-vectors of finite values (ambient >= 0, background in [0, 1]), a float alpha in
    [0, 1] and an int map size in range."""
    if not (
        type(objects) is tuple
        and objects
        and all(type(o) is Object for o in objects)
        and type(camera) is Camera
        and type(lights) is tuple
        and all(type(light) in _LIGHT_TYPES for light in lights)
        and type(background_alpha) is float
        and 0.0 <= background_alpha <= 1.0
        and type(shadow_map_size) is int
        and 16 <= shadow_map_size <= MAX_SHADOW_MAP_SIZE
    ):
        return False
    for value, high in ((ambient, math.inf), (background, 1.0)):
        if not (
            type(value) is np.ndarray
            and value.dtype == np.float64
            and value.shape == (3,)
            and not value.flags.writeable  # a Scene's own (read-only): shared safely
        ):
            return False
        if not all(0.0 <= x <= high and math.isfinite(x) for x in value.tolist()):
            return False
    return True


def _objects_tuple(objects, material: Material | None) -> tuple[Object, ...]:
    if isinstance(objects, Object):
        return (objects,)
    if isinstance(objects, (str, bytes)):
        raise InvalidTypeError(
            f"objects: expected a glphong.Mesh or a sequence of glphong.Object, got {describe(objects)}"
        )
    try:
        items = tuple(objects)
    except TypeError:
        raise InvalidTypeError(
            f"objects: expected a glphong.Mesh or a sequence of glphong.Object, got {describe(objects)}"
        ) from None
    if not items:
        raise InvalidValueError("objects: expected at least one object, got an empty sequence")
    out = []
    for i, item in enumerate(items):
        if _is_trimesh(item):
            item = as_mesh(item, f"objects[{i}]")
        if isinstance(item, Mesh):
            item = Object(item, Material() if material is None else material)
        elif not isinstance(item, Object):
            raise InvalidTypeError(
                f"objects[{i}]: expected a glphong.Object or glphong.Mesh, got {describe(item)}"
            )
        out.append(item)
    return tuple(out)
