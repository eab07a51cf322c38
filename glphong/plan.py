"""The plan of a frame, read by both renderers (the GPU renderer and the CPU oracle), in two halves.

- `ObjectPlan`: what depends on the objects alone (their transforms, normal matrices, mesh
  centres, the world bounds, the draw groups of one mesh and one material, the instance data
  but its translation). Cached per set of objects (`object_key`), so that a Scene that differs
  only in its camera (``dataclasses.replace(scene, camera=c)``, every frame of an orbit) reuses
  it. It holds no reference to a Scene, an Object, a Mesh or a Material: the frame being
  drawn supplies them (its objects are the ones the key names).
- `FrameView`: what depends on the camera (the eye, the view-projection, the clip range, the
  lights relative to the eye, point lights first, and packed for the programs, the draw order
  nearest first), computed per frame, and `flags`: what the frame fixes, which the GPU
  compiles into its programs as defines and the oracle reads as flags.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import bounds as bounds_rule
from .scene import DirectionalLight, Material, PointLight, Scene, SpotLight, clip_range
from .shadows import ATLAS_COLUMNS, DEPTH_BIAS, NORMAL_OFFSET

#: Floats per instance: the model matrix (mat4) and the normal matrix (mat3), column-major, and
#: the object's index in the scene (for the object_id channel).
INSTANCE_FLOATS = 16 + 9 + 1


def object_key(objects) -> tuple[int, ...]:
    """The key of a set of objects: their identities, in order (an Object never changes)."""
    return tuple(map(id, objects))


def mesh_centre(mesh) -> np.ndarray:
    """(3,) float64 centre of the mesh's bounding box: its vertices go to the GPU relative to
    it, so float32 keeps their precision however far the mesh is from its origin."""
    lo, hi = mesh.bounds
    return (lo + hi) / 2


class DrawGroup:
    """Every placement of one mesh with one material: `members`, object indices in scene
    order; `lead`, the first of them (its Object gives the mesh and the material at draw
    time); the features its programs are compiled for."""

    __slots__ = (
        "members",
        "lead",
        "textured",
        "has_colors",
        "two_sided",
        "single_use",
        "emission",
        "alpha",
        "normal_mapped",
        "specular_mapped",
        "shininess_mapped",
        "casts_shadow",
    )

    def __init__(self, members: np.ndarray, textured: bool, has_colors: bool, two_sided: bool):
        self.members = members
        self.lead = int(members[0])
        self.textured, self.has_colors, self.two_sided = textured, has_colors, two_sided
        self.single_use = False  # the group's mesh is placed once in the whole scene
        #: "none", "constant" (the material's emissive colour) or "textured" (times its
        #: emissive texture, the mesh having uv): docs/conventions.md section 14.
        self.emission = "none"
        #: The material's alpha_mode: "opaque" and "mask" groups are drawn in the opaque pass,
        #: "blend" ones after it, object by object, farthest first (section 14).
        self.alpha = "opaque"
        #: The material has a normal map and the mesh uv (section 14).
        self.normal_mapped = False
        #: The material has a specular map (ks per point), a shininess map (the exponent per
        #: point), and the mesh uv (section 14).
        self.specular_mapped = self.shininess_mapped = False
        self.casts_shadow = True  # its objects cast shadows (the shadow pass draws it)


class ObjectPlan:
    """The object side of a frame of `objects` (see the module's docstring)."""

    def __init__(self, objects) -> None:
        n = len(objects)
        transforms = np.stack([np.asarray(o.transform) for o in objects])
        meshes: dict[int, int] = {}  # id(mesh) -> index into the per-mesh arrays
        mesh_of = np.empty(n, np.int64)
        centres_l: list[np.ndarray] = []
        for k, obj in enumerate(objects):
            m = meshes.get(id(obj.mesh))
            if m is None:
                m = meshes[id(obj.mesh)] = len(centres_l)
                centres_l.append(mesh_centre(obj.mesh))
            mesh_of[k] = m
        centres = np.stack(centres_l)[mesh_of]
        linear = transforms[:, :3, :3]
        #: (n, 3) float64: each object's mesh centre in the world (the translation of its
        #: mesh-space -> world matrix; the eye is subtracted per frame).
        self.origin = transforms[:, :3, 3] + np.einsum("nij,nj->ni", linear, centres)
        # The world box and sphere: the one bounds rule (glphong.bounds), as Scene.bounds has it.
        self.centre, self.radius = bounds_rule.sphere(bounds_rule.union(bounds_rule.object_boxes(objects)))
        #: (n, 3, 3) float64: the inverse of each object's linear part (its eye in mesh space).
        self.inverse_linear = np.linalg.inv(linear)
        normal = self.inverse_linear.transpose(0, 2, 1).copy()
        normal /= np.abs(normal).max(axis=(1, 2), keepdims=True)  # only its direction matters
        #: (n, INSTANCE_FLOATS) float32 in scene order, the translation (floats 12-14) left 0.
        base = np.zeros((n, INSTANCE_FLOATS), "f4")
        base[:, :16] = transforms.transpose(0, 2, 1).reshape(-1, 16)
        base[:, 12:15] = 0.0
        base[:, 16:25] = normal.transpose(0, 2, 1).reshape(-1, 9)
        base[:, 25] = np.arange(n)
        self.instances = base
        self.linear = linear
        # Draw groups: one mesh with one material (equal materials, by value, are one).
        groups: dict[tuple, list[int]] = {}
        canonical: dict[int, Material] = {}
        uses: dict[int, int] = {}
        for k, obj in enumerate(objects):
            material = canonical.get(id(obj.material))
            if material is None:
                material = canonical[id(obj.material)] = obj.material
            groups.setdefault((id(obj.mesh), material, obj.casts_shadow), []).append(k)
            uses[id(obj.mesh)] = uses.get(id(obj.mesh), 0) + 1
        self.groups: list[DrawGroup] = []
        for members in groups.values():
            obj = objects[members[0]]
            group = DrawGroup(
                np.asarray(members, np.int64),
                obj.material.texture is not None and obj.mesh.uv is not None,
                obj.mesh.colors is not None,
                obj.material.two_sided,
            )
            group.single_use = uses[id(obj.mesh)] == 1
            if obj.material.emits:
                textured = obj.material.emissive_texture is not None and obj.mesh.uv is not None
                group.emission = "textured" if textured else "constant"
            group.alpha = obj.material.alpha_mode
            has_uv = obj.mesh.uv is not None
            group.normal_mapped = obj.material.normal_texture is not None and has_uv
            group.specular_mapped = obj.material.specular_texture is not None and has_uv
            group.shininess_mapped = obj.material.shininess_texture is not None and has_uv
            group.casts_shadow = obj.casts_shadow
            self.groups.append(group)
        #: (n,) each object's group index.
        self.group_of = np.empty(n, np.int64)
        for g, group in enumerate(self.groups):
            self.group_of[group.members] = g
        #: Object indices of the blended groups' objects, in scene order.
        self.blended = np.flatnonzero([self.groups[g].alpha == "blend" for g in self.group_of])
        self.members = np.concatenate([g.members for g in self.groups])
        self.starts = np.cumsum([0] + [len(g.members) for g in self.groups])[:-1]
        self.nbytes = base.nbytes + transforms.nbytes * 2
        self.gpu: object | None = None  # the renderer's instance buffer for this plan


_ONE_GROUP = np.zeros(1, np.int64)
_ONE_GROUP.flags.writeable = False
_NO_SLOTS = np.zeros(0, np.int64)
_NO_SLOTS.flags.writeable = False


class LightRig:
    """The lights of a frame packed as the programs read them, all but their positions
    relative to the eye: the same for every frame of an orbit, so kept (`of`) per tuple of
    lights (by identity: a light never changes) and shadow map size.

    `lights` in program order: point lights (`point_lights`), spot lights (`spot_lights`, their
    cones in `spot_axis` and `spot_scale`), then directional ones, the shadowed ones of each
    kind first; float32 bytes of `light_intensity`, `light_attenuation`, `light_range`;
    `flags`, the defines the lights fix; `positions(eye)`, the packed (position, 1) or
    (direction to the light, 0) of each, relative to `eye`."""

    #: Rigs kept (least recently used dropped): a batch of many models has one each.
    KEEP = 16
    _kept: dict[tuple, tuple[tuple, LightRig]] = {}

    @classmethod
    def of(cls, lights: tuple, shadow_map_size: int) -> LightRig:
        key = (*map(id, lights), shadow_map_size)
        found = cls._kept.pop(key, None)
        # The kept tuple holds the lights: their identities cannot have been reused.
        rig = found[1] if found is not None and all(a is b for a, b in zip(found[0], lights)) else None
        if rig is None:
            rig = cls(lights, shadow_map_size)
        cls._kept[key] = (tuple(lights), rig)
        while len(cls._kept) > cls.KEEP:
            cls._kept.pop(next(iter(cls._kept)))
        return rig

    def __init__(self, lights: tuple, shadow_map_size: int) -> None:
        points = [light for light in lights if isinstance(light, PointLight)]
        points.sort(key=lambda point: not point.shadow)  # the shadowed ones first, in their order
        spots = [light for light in lights if isinstance(light, SpotLight)]
        spots.sort(key=lambda spot: not spot.shadow)  # the shadowed ones first, in their order
        suns = [light for light in lights if isinstance(light, DirectionalLight)]
        suns.sort(key=lambda sun: not sun.shadow)  # the shadowed ones first, in their order
        shadowed = sum(sun.shadow for sun in suns)
        self.lights: tuple = (*points, *spots, *suns)
        self.point_lights = len(points)
        self.spot_lights = len(spots)
        pos = np.zeros((len(lights), 4))
        att = np.zeros((len(lights), 3))
        intensity = np.zeros((len(lights), 3))
        placed: list[PointLight | SpotLight] = [*points, *spots]
        for i, light in enumerate(placed):
            pos[i, :3], pos[i, 3], att[i] = light.position, 1.0, light.attenuation
            intensity[i] = light.intensity
        for i, sun in enumerate(suns, start=len(points) + len(spots)):
            pos[i, :3], att[i] = -np.asarray(sun.direction), (1.0, 0.0, 0.0)
            intensity[i] = sun.intensity
        self._pos = pos
        self._placed = len(placed)
        self.light_intensity = intensity.astype("f4").tobytes()
        self.light_attenuation = att.astype("f4").tobytes()
        # 1 / range of each point and spot light with one (0: none), where any has one.
        ranged = any(light.range is not None for light in placed)
        reach = np.zeros(max(len(lights), 1))
        for i, light in enumerate(placed):
            reach[i] = 0.0 if light.range is None else 1.0 / light.range
        self.light_range = reach.astype("f4").tobytes()
        # The spot lights' cones (after the point lights in the arrays above): the axis with
        # cos outer, and 1 / (cos inner - cos outer) (docs/conventions.md section 13).
        axis = np.zeros((max(len(spots), 1), 4))
        scale = np.zeros(max(len(spots), 1))
        for i, spot in enumerate(spots):
            cos_outer, cos_inner = spot.cone_cosines()
            axis[i, :3], axis[i, 3] = spot.direction, cos_outer
            scale[i] = 1.0 / (cos_inner - cos_outer)
        self.spot_axis = axis.astype("f4").tobytes()
        self.spot_scale = scale.astype("f4").tobytes()
        unattenuated = all(tuple(light.attenuation) == (1.0, 0.0, 0.0) for light in placed)
        self.flags: tuple[str, ...] = (("NO_ATTENUATION",) if unattenuated else ()) + (
            ("LIGHT_RANGE",) if ranged else ()
        )
        shadowed_spots = sum(spot.shadow for spot in spots)
        shadowed_points = sum(point.shadow for point in points)
        if shadowed or shadowed_spots or shadowed_points:  # section 13: suns', spots', points' maps
            self.flags += (
                f"NUM_SHADOWED_SUNS={shadowed}",
                f"NUM_SHADOWED_SPOTS={shadowed_spots}",
                f"NUM_SHADOWED_POINTS={shadowed_points}",
                f"SHADOW_MAP_SIZE={shadow_map_size}",
                f"SHADOW_ATLAS_COLUMNS={ATLAS_COLUMNS}",
                f"SHADOW_NORMAL_OFFSET={NORMAL_OFFSET!r}",
                f"SHADOW_DEPTH_BIAS={DEPTH_BIAS!r}",
            )

    def positions(self, eye: np.ndarray) -> bytes:
        """float32 bytes of the packed positions, the point and spot lights' relative to `eye`
        (subtracted in float64, then rounded)."""
        pos = self._pos.copy()
        pos[: self._placed, :3] -= eye
        return pos.astype("f4").tobytes()


class FrameView:
    """The camera side of a frame of `scene` whose objects `plan` describes: `eye`,
        `view_projection` (world relative to the eye -> clip), the lights packed as the programs
        read them (point lights first, `point_lights` of them, then `spot_lights` spot lights with
    their cones in `spot_axis` and `spot_scale`, then the directional ones), `order` (group indices nearest
        first), `first` and `count` (each group's slice of the instance data, in draw order),
        `instances` (the float32 instance data in draw order, translations relative to the eye)."""

    def __init__(self, plan: ObjectPlan, scene: Scene) -> None:
        cam = scene.camera
        eye = np.asarray(cam.eye, dtype=np.float64)
        self.eye = eye
        view = cam.view_matrix()
        view[:3, 3] = 0.0  # rotation only: positions are relative to the eye already
        near, far = clip_range(cam, plan.centre, plan.radius)
        self.view_projection = cam.projection_matrix(near, far) @ view
        self.translation = plan.origin - eye  # (n, 3) float64: mesh centre relative to the eye
        distance = np.einsum("ij,ij->i", self.translation, self.translation)
        if len(plan.groups) == 1:  # one mesh and material (the common case): no order to find
            order = _ONE_GROUP
        else:
            order = np.argsort(np.minimum.reduceat(distance[plan.members], plan.starts), kind="stable")
        self.order = order
        draw: list[np.ndarray] = []
        self.first = np.empty(len(plan.groups), np.int64)
        self.count = np.empty(len(plan.groups), np.int64)
        start = 0
        for g in order:
            members = plan.groups[g].members
            if len(members) > 1:
                members = members[np.argsort(distance[members], kind="stable")]
            self.first[g], self.count[g] = start, len(members)
            start += len(members)
            draw.append(members)
        self.objects_in_order = draw[0] if len(draw) == 1 else np.concatenate(draw)
        #: The blended objects farthest first (by the distance of their bounds' centre to the
        #: eye; equal distances in scene order), and where each object's instance is.
        self.blended = plan.blended
        self.slot_of = _NO_SLOTS
        if len(plan.blended):
            self.blended = plan.blended[np.argsort(-distance[plan.blended], kind="stable")]
            self.slot_of = np.empty(len(distance), np.int64)
            self.slot_of[self.objects_in_order] = np.arange(len(distance))
        rig = LightRig.of(scene.world_lights(), scene.shadow_map_size)
        #: The shadow pass's atlas of the shadowed suns' maps (set by the renderer), or None.
        self.shadow_atlas: object | None = None
        #: The GPU renderer's clip matrix for its programs (set by it: float32 bytes).
        self.gpu_view_projection = b""
        #: The lights in the order the programs read them (point, spot, directional; the
        #: shadowed ones of each kind first), in the world; `lights` has them relative to the
        #: eye, as both renderers light with them.
        self.world_lights: tuple = rig.lights
        self._eye_lights: tuple | None = None
        #: The unit vector from the target towards the eye where V is the same everywhere (an
        #: orthographic camera), else None.
        towards_eye = -cam.forward
        self.view_dir = towards_eye if cam.orthographic else None
        #: The frame's uniforms of the camera and the ambient light, as the GPU sets them.
        self.towards_eye = tuple(towards_eye.tolist())
        self.ambient = tuple(np.asarray(scene.ambient, dtype=np.float64).tolist())
        self._eye_in_mesh: dict[int, np.ndarray] = {}
        self.point_lights = rig.point_lights
        self.spot_lights = rig.spot_lights
        self.num_lights = len(rig.lights)
        self.light_pos = rig.positions(eye)
        self.light_intensity = rig.light_intensity
        self.light_attenuation = rig.light_attenuation
        self.light_range = rig.light_range
        self.spot_axis = rig.spot_axis
        self.spot_scale = rig.spot_scale
        #: What the frame fixes, compiled into its programs as defines.
        self.flags: tuple[str, ...] = (("PERSPECTIVE",) if not cam.orthographic else ()) + rig.flags

    @property
    def lights(self) -> tuple:
        """`world_lights` with the point and spot lights' positions relative to the eye (made
        when first asked for: the oracle lights with them, the GPU reads the packed arrays)."""
        if self._eye_lights is None:
            self._eye_lights = tuple(
                dataclasses.replace(light, position=tuple(np.asarray(light.position) - self.eye))
                if not isinstance(light, DirectionalLight)
                else light
                for light in self.world_lights
            )
        return self._eye_lights

    def instance_data(self, plan: ObjectPlan) -> np.ndarray:
        """(n, INSTANCE_FLOATS) float32: the plan's instances in draw order, each translation
        relative to this frame's eye (computed in float64, then rounded)."""
        order = self.objects_in_order
        data = plan.instances[order]
        data[:, 12:15] = self.translation[order]
        return data

    def eye_in_mesh(self, plan: ObjectPlan, k: int) -> np.ndarray:
        """The eye in object k's mesh space, relative to the mesh's centre (the origin of the
        uploaded positions)."""
        eye = self._eye_in_mesh.get(k)
        if eye is None:
            eye = self._eye_in_mesh[k] = -(plan.inverse_linear[k] @ self.translation[k])
        return eye
