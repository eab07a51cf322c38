"""The GPU renderer: one GL context, compiled programs and uploaded meshes, reused per frame.

A frame is drawn from its plan (`glphong.plan`, which the CPU oracle reads too): the object
side cached per set of objects, the camera side computed per frame, then ordered passes over
it (the opaque pass, the resolve of multisampled attachments, the read-back).

The framebuffers and the read-back are `glphong.gpu.targets`'."""

from __future__ import annotations

import functools
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GlphongError, InvalidValueError
from ..frames import Frame
from ..plan import INSTANCE_FLOATS, FrameView, ObjectPlan, mesh_centre, object_key
from ..scene import Scene
from .context import GLContext
from .instances import InstanceBuffer
from .maps import bind_maps, blending, feature_flags, set_map_uniforms
from .programs import (
    available_modes,
    builtin_shader_dir,
    compile_program,
    drop_optional_geometry,
    find_program,
)
from .resources import (
    IDENTITY_UV_UNIFORM,
    SORT_LIMIT,
    MeshBuffers,
    ProgramState,
    ResourceCache,
    TextureObject,
)
from .shadows import ShadowPass
from .targets import (
    EXTRA_CHANNELS,
    TARGET_CACHE_SIZE,
    Recycler,
    _channels,
    _Target,
    channel_words,
    decode_channels,
)
from .uniforms import GL_TYPE_NAMES as _GL_TYPE_NAMES
from .uniforms import caller_uniforms, check_light_count, set_caller_uniform

__all__ = ["GPURenderer", "mesh_centre", "SORT_LIMIT", "INSTANCE_FLOATS"]


#: Meshes kept uploaded at once, at most, and their bytes on the GPU at most; older ones are
#: released (least recently used first; never one the frame being drawn uses).
MESH_CACHE_SIZE = 4096


MESH_CACHE_BYTES = 1 << 30


#: Textures kept uploaded at once: their bytes on the GPU at most (least recently used first).
TEXTURE_CACHE_BYTES = 512 << 20


#: Sets of objects whose object-side plans (and instance data) are kept (least recently used
#: dropped), and their bytes at most.
PLAN_CACHE_SIZE = 8


PLAN_CACHE_BYTES = 256 << 20


#: Compiled programs kept at once (least recently used released): one per shading mode and
#: set of features, so a long run of varied scenes compiles a bounded number.
PROGRAM_CACHE_SIZE = 64


#: The programs' clip space is flipped upside down (y -> -y after the view and projection), so
#: that GL's first row is the picture's top row and frames are read back with no flip.
FLIP_Y = np.diag([1.0, -1.0, 1.0, 1.0])


def _program_key(
    shading: str,
    num_lights: int,
    channels: int = 0,
    flags: tuple[str, ...] = (),
    point_lights=None,
    spot_lights: int = 0,
):
    """Programs are variants by feature, never by value: the shading mode, the light count
    (and how many of them are point lights and spot lights, the rest directional), how many
    words of the channels beyond colour they write (OUTPUT_CHANNELS; 0: none, see
    `channel_words`), and what the frame and the group fix (`flags`: TEXTURED, HAS_COLORS or
    NO_COLORS, ONE_SIDED or TWO_SIDED, NO_EMISSION, EMISSIVE or EMISSIVE_TEXTURED,
    ALPHA_OPAQUE, ALPHA_MASK or ALPHA_BLEND, NORMAL_MAPPED, SPECULAR_MAPPED, SHININESS_MAPPED,
    PERSPECTIVE, NO_ATTENUATION, LIGHT_RANGE; see shaders/lighting.glsl). The material's
    values (the Phong exponent too) are uniforms."""
    return (shading, num_lights, point_lights, spot_lights, int(channels), tuple(flags))


def _plan_dead(dead: list, key: tuple, _ref) -> None:
    dead.append(key)


class GPURenderer:
    """Renders `Scene`s with the GLSL programs on one `GLContext` (docs/conventions.md sections 2, 4, 5)."""

    def __init__(
        self, gl: GLContext, shader_dirs: Sequence[Path] = (), specialize: bool = True, samples: int = 1
    ):
        self.gl = gl
        self.specialize = specialize  # accepted for compatibility: programs no longer vary by value
        self.ctx = gl.ctx
        self.search_dirs: list[Path] = [Path(d).resolve() for d in shader_dirs] + [builtin_shader_dir()]
        self._programs: dict[tuple, ProgramState] = {}  # _program_key -> state, least recent first
        self._meshes = ResourceCache(
            functools.partial(MeshBuffers, self.ctx), MESH_CACHE_SIZE, MESH_CACHE_BYTES
        )
        self._textures = ResourceCache(
            functools.partial(TextureObject, self.ctx), 1 << 30, TEXTURE_CACHE_BYTES
        )
        self._plans: dict[tuple, ObjectPlan] = {}  # object_key -> plan, least recent first
        self._plan_bytes = 0
        self._dead_plans: list[tuple] = []  # keys of plans one of whose objects died
        self._instances = InstanceBuffer(self.ctx)
        # The last frame's camera side, kept for the same Scene drawn again: (weak references
        # to the plan and the scene, the FrameView).
        self._last_view: tuple | None = None
        self._in_use: set = set()  # ids of the meshes and textures the current frame draws
        self._programs_in_use: set = set()
        self._targets: dict[tuple[int, int, int], _Target] = {}
        self._modes: list[str] | None = None
        self._arrays = Recycler()  # the frames' arrays, once their callers drop them
        self._query: Any = None  # the occlusion query: whether a frame drew anything
        #: Whether the last frame drawn covered any pixel (from the occlusion query).
        self.last_drawn = True
        info = self.ctx.info
        self.max_size = min(
            int(info.get("GL_MAX_RENDERBUFFER_SIZE") or 16384),
            *[int(x) for x in (info.get("GL_MAX_VIEWPORT_DIMS") or (16384, 16384))],
        )
        self.max_lights = max(1, (int(info.get("GL_MAX_FRAGMENT_UNIFORM_COMPONENTS") or 1024) - 64) // 8)
        max_samples = int(info.get("GL_MAX_SAMPLES") or 1)
        if samples > max_samples or not self._samples_supported(samples):
            valid = [n for n in range(1, max_samples + 1) if self._samples_supported(n)]
            raise InvalidValueError(
                f"samples: expected one of {', '.join(map(str, valid))} (what this "
                f"GL context allows), got {samples}"
            )
        self.samples = samples
        self._shadows = ShadowPass(self.ctx)

    def _samples_supported(self, samples: int) -> bool:
        """Whether this context makes multisampled colour and depth buffers of `samples`."""
        if samples == 1:
            return True
        import moderngl

        with self.gl.current():
            try:
                buffers = [
                    self.ctx.renderbuffer((1, 1), 4, samples=samples),
                    self.ctx.depth_renderbuffer((1, 1), samples=samples),
                ]
            except moderngl.Error:
                return False
            for buf in buffers:
                buf.release()
        return True

    # -- resources -----------------------------------------------------------------------------

    def modes(self) -> list[str]:
        """Shading modes in the shader folders (looked up once, and again after a reload)."""
        if self._modes is None:
            self._modes = available_modes(self.search_dirs)
        return self._modes

    def program(self, shading: str, num_lights: int, shininess: float | None = None):
        """The compiled general program of `shading` for `num_lights` lights (compiled on first
        use). `shininess` is accepted for compatibility: the exponent is a uniform."""
        with self.gl.current():
            self.gl.require_bound()
            return self._program(shading, num_lights).prog

    def _program(
        self,
        shading: str,
        num_lights: int,
        channels: int = 0,
        flags: tuple[str, ...] = (),
        point_lights: int | None = None,
        spot_lights: int = 0,
    ) -> ProgramState:  # bound
        key = _program_key(shading, num_lights, channels, flags, point_lights, spot_lights)
        state = self._programs.pop(key, None)
        if state is None:
            stages = find_program(shading, self.search_dirs)
            defines: dict[str, object] = {"NUM_LIGHTS": num_lights}
            if point_lights is not None:
                defines["NUM_POINT_LIGHTS"] = point_lights
                defines["NUM_SPOT_LIGHTS"] = spot_lights
            defines.update((f.partition("=")[0], f.partition("=")[2] or 1) for f in flags)
            if channels:
                frag = stages["fragment_shader"]
                if "write_channels(" not in frag.read_text(encoding="utf-8", errors="replace"):
                    raise InvalidValueError(
                        f"outputs: shading mode {shading!r} ({frag}) writes colour only; depth, normal "
                        f"and object_id need its fragment stage to call write_channels(...) (see "
                        f"shaders/lighting.glsl)"
                    )
                defines["OUTPUT_CHANNELS"] = int(channels)
            stages = drop_optional_geometry(stages, defines)
            state = ProgramState(compile_program(self.ctx, stages, self.search_dirs, defines), key)
        self._programs[key] = state  # most recently used last
        self._programs_in_use.add(id(state))
        return state

    def _trim_programs(self) -> None:
        for key in list(self._programs):
            if len(self._programs) <= PROGRAM_CACHE_SIZE:
                break
            if id(self._programs[key]) not in self._programs_in_use:
                self._forget_program(self._programs.pop(key))
        self._programs_in_use.clear()

    def _forget_program(self, state: ProgramState) -> None:
        for buffers in self._meshes.entries.values():
            buffers.forget_program(state)
        state.release()

    def program_uniforms(self, shading: str, num_lights: int) -> dict[str, dict]:
        import moderngl

        prog = self.program(shading, num_lights)  # the general program: every uniform in use
        out = {}
        for name in prog:
            member = prog[name]
            if isinstance(member, moderngl.Uniform):
                gl_type = getattr(member, "gl_type")  # noqa: B009 - missing from moderngl's stubs
                out[name] = {
                    "type": _GL_TYPE_NAMES.get(gl_type, hex(gl_type)),
                    "array_length": member.array_length,
                }
        return out

    def reload_programs(self) -> None:
        """Forget compiled programs so the next frame recompiles from the files on disk."""
        with self.gl.current():
            for state in self._programs.values():
                self._forget_program(state)
        self._programs.clear()
        self._modes = None

    def _trim_caches(self) -> None:
        """Release what died (its Mesh or Texture is gone) and, least recently used first, what
        is over the caches' bounds, except what the frame just drawn used."""
        self._meshes.trim(self._in_use)
        self._textures.trim(self._in_use)
        self._in_use.clear()
        self._trim_programs()

    def _object_plan(self, scene: Scene) -> ObjectPlan:
        """The object side of the scene's plan, cached per set of objects (an Object never
        changes): a Scene that differs only in its camera, lights or background reuses it."""
        while self._dead_plans:
            key = self._dead_plans.pop()
            if key in self._plans:
                self._drop_plan(self._plans.pop(key))
        objects = scene.objects
        key = object_key(objects)
        plan = self._plans.pop(key, None)
        if plan is None:
            plan = ObjectPlan(objects)
            # The plan keeps no object alive; the death of any of them retires it.
            dead = functools.partial(_plan_dead, self._dead_plans, key)
            plan.refs = [weakref.ref(obj, dead) for obj in objects]  # type: ignore[attr-defined]
            self._plan_bytes += plan.nbytes
        self._plans[key] = plan  # most recently used last
        for old in list(self._plans):
            if len(self._plans) <= PLAN_CACHE_SIZE and self._plan_bytes <= PLAN_CACHE_BYTES:
                break
            if old != key:
                self._drop_plan(self._plans.pop(old))
        return plan

    def _drop_plan(self, plan: ObjectPlan) -> None:
        self._plan_bytes -= plan.nbytes
        self._shadows.forget(plan)
        self._instances.forget(plan)

    def _target(self, width: int, height: int, channels: int = 0) -> _Target:
        key = (width, height, channels)  # channels: the words of the channels attachment
        target = self._targets.pop(key, None)
        if target is None:
            target = _Target(self.ctx, width, height, self.samples, channels)
        self._targets[key] = target  # most recently used last
        while len(self._targets) > TARGET_CACHE_SIZE:
            self._targets.pop(next(iter(self._targets))).release()
        return target

    def object_count(self) -> dict[str, int]:
        """GPU objects held now, and the entries of every cache (for leak checks)."""
        return {
            "programs": len(self._programs),
            "meshes": len(self._meshes),
            "textures": len(self._textures),
            "vertex_arrays": sum(len(b.vaos) for b in self._meshes.entries.values()),
            "framebuffers": len(self._targets),
            "plans": len(self._plans),
        }

    # -- a frame -------------------------------------------------------------------------------

    def check_size(self, width: int, height: int) -> None:
        for name, value in (("width", width), ("height", height)):
            if value > self.max_size:
                raise InvalidValueError(
                    f"{name}: expected at most {self.max_size} pixels (this GL context's limit), got {value}"
                )

    def render(
        self,
        scene: Scene,
        shading: str = "phong",
        uniforms: dict | None = None,
        dtype=np.float32,
        outputs: Sequence[str] | None = None,
    ):
        """Render `scene`; (height, width, 3) float32 in [0, 1] (or uint8, as read), row 0 at
        the top. With `outputs` (channel names, `glphong.frames.CHANNELS`): a `Frame` of them,
        drawn in one pass (docs/conventions.md section 11). Afterwards `last_drawn` says
        whether any fragment passed the depth test (an occlusion query, not a scan)."""
        cam = scene.camera
        self.check_size(cam.width, cam.height)
        check_light_count(scene.lights, self.max_lights)
        names = () if outputs is None else tuple(outputs)
        channels = any(name in names for name in EXTRA_CHANNELS)
        alpha = "alpha" in names
        # Only what is asked is read back: no colour for a frame of depth, normals or ids.
        colour = outputs is None or alpha or "color" in names
        extra: dict[str, np.ndarray] = {}
        with self.gl.current():
            self.gl.require_bound()
            if self._query is None:
                self._query = self.ctx.query(samples=True)
            # The passes of a frame: shadow maps (kept with the plan), opaque and blend (into
            # the target), resolve, read back.
            plan = self._object_plan(scene)
            atlas = self._shadows.prepare(self, plan, scene)
            words = channel_words(names, len(scene.objects)) if channels else 0
            target = self._target(cam.width, cam.height, words)
            target.draw.use()
            target.clear(scene.background, 0.0)  # alpha: coverage (docs/conventions.md section 11)
            self.ctx.enable_only(self.ctx.DEPTH_TEST)
            self.ctx.depth_func = "<"
            try:
                with self._query:
                    self._draw(scene, plan, atlas, shading, uniforms, words, target)
            finally:
                self._trim_caches()
            comps = 4 if alpha else 3
            target.resolve()
            # Rows come back top first (the projection is flipped, `FLIP_Y`). A colour frame is
            # read straight into its array, float32 by the driver (k / 255 exactly, as
            # k * float32(1 / 255)): no NumPy pass over the pixels.
            out = pixels = None
            kind = "f4" if dtype == np.float32 else "f1"
            if outputs is None:
                out = self._arrays.empty((cam.height, cam.width, 3), dtype)
                target.read.read_into(out, components=3, dtype=kind, alignment=1)
            elif colour:  # RGB, or RGBA where alpha is asked for: colour and alpha views of it
                pixels = self._arrays.empty((cam.height, cam.width, comps), dtype)
                target.read.read_into(pixels, components=comps, dtype=kind, alignment=1)
            if "normal" in names and target.scratch is None:
                target.scratch = np.empty((cam.height, cam.width, 4), np.int16)
            if channels:
                extra = decode_channels(target.read_channels(words), names, target.scratch, self._arrays)
            self.last_drawn = self._query.samples > 0  # the pixels are read: no wait here
            error = self.ctx.error
        if error != "GL_NO_ERROR":
            raise GlphongError(f"OpenGL reported {error} while rendering with {shading!r}")
        if out is not None:
            return out
        return Frame(_channels(names, pixels, extra))

    def _draw(
        self,
        scene: Scene,
        plan: ObjectPlan,
        atlas,
        shading: str,
        uniforms: dict | None,
        channels: int,
        target,
    ) -> None:  # bound
        """The frame's passes after the shadow pass (`atlas`, its maps, or None): the opaque
        pass (every group but the blended ones, nearest first: one instanced draw per group, or
        one draw per object for a program without per-instance matrices, u_mvp instead), then
        the blend pass where the frame has blended objects (docs/conventions.md section 14)."""
        last = self._last_view
        if last is not None and last[0]() is plan and last[1]() is scene:
            view = last[2]  # the same Scene again: its camera side is the one made last time
        else:
            view = FrameView(plan, scene)
            view.gpu_view_projection = (FLIP_Y @ view.view_projection).T.astype("f4").tobytes()
            self._last_view = (weakref.ref(plan), weakref.ref(scene), view)
        view.shadow_atlas = atlas
        self._instances.upload(plan, view)
        extra = caller_uniforms(uniforms)
        for g in view.order:
            if plan.groups[g].alpha != "blend":
                self._draw_group(scene, plan, view, g, shading, channels, extra)
        if len(view.blended):
            self._blend_pass(scene, plan, view, shading, channels, extra, target)

    def _blend_pass(self, scene, plan, view, shading, channels, extra, target) -> None:  # bound
        """The blended objects, one draw each, farthest first, each one's triangles farthest
        first, over what the opaque pass drew (`glphong.gpu.maps.blending`)."""
        with blending(self.ctx, target):
            for k in view.blended:
                k = int(k)
                g = int(plan.group_of[k])
                self._draw_group(scene, plan, view, g, shading, channels, extra, blended_object=k)

    def _draw_group(
        self, scene, plan, view, g: int, shading: str, channels: int, extra: dict, blended_object=None
    ) -> None:  # bound
        """Group g's objects in one draw (their slice of the instance data), or only object
        `blended_object` of it, its triangles farthest first."""
        objects = scene.objects
        group = plan.groups[g]
        lead = objects[group.lead]
        mesh, material = lead.mesh, lead.material
        buffers = self._meshes.get(mesh, self._in_use)
        texture = None
        if group.textured:
            texture = self._textures.get(material.texture, self._in_use)
            texture.gl.use(location=0)
        maps = bind_maps(self._textures, self._in_use, group, material)
        state = self._group_program(view, group, shading, channels)
        self._set_frame_uniforms(state, scene, view)
        self._set_material(state, material, buffers, texture)
        set_map_uniforms(state, material, *maps)
        for name, value in extra.items():
            set_caller_uniform(state, name, value)
        slot = buffers.vao(state)
        if blended_object is not None:
            k = blended_object
            first, count = int(view.slot_of[k]), 1
            buffers.sort_back_to_front(view.eye_in_mesh(plan, k), plan.linear[k])
        else:
            first, count = int(view.first[g]), int(view.count[g])
            if group.single_use:
                k = group.lead
                buffers.sort_front_to_back(view.eye_in_mesh(plan, k), plan.linear[k])
            else:
                buffers.restore_order()
        if "in_model" in state.members:
            self._instances.bind(slot, state.members, first)
            slot[0].render(instances=count)
        else:  # a mode of one's own that places vertices with u_mvp: one draw per object
            mvp = state.members.get("u_mvp")
            for k in view.objects_in_order[first : first + count]:
                if mvp is not None:
                    model = np.eye(4)
                    model[:3, :3] = plan.linear[k]
                    model[:3, 3] = view.translation[k]
                    mvp.write((FLIP_Y @ view.view_projection @ model).T.astype("f4").tobytes())
                slot[0].render()
            state.values.pop("u_mvp", None)

    def _group_program(self, view: FrameView, group, shading: str, channels: int) -> ProgramState:  # bound
        """The program compiled for what the frame and the group's features fix (see
        _program_key)."""
        flags = (
            view.flags
            + (("TEXTURED",) if group.textured else ("UNTEXTURED",))
            + (("HAS_COLORS",) if group.has_colors else ("NO_COLORS",))
            + (("TWO_SIDED",) if group.two_sided else ("ONE_SIDED",))
            + feature_flags(group)
        )
        return self._program(shading, view.num_lights, channels, flags, view.point_lights, view.spot_lights)

    def _set_material(self, state: ProgramState, material, buffers: MeshBuffers, texture) -> None:
        """The material's and the mesh's uniforms (each written only where it changed)."""
        state.set("u_ka", float(material.ka))
        state.set("u_kd", float(material.kd))
        state.set("u_ks", float(material.ks))
        state.set("u_shininess", float(material.shininess))
        state.set("u_has_colors", buffers.color is not None)
        state.set("u_base_color", tuple(material.color.tolist()))
        state.set("u_two_sided", material.two_sided)
        state.set("u_has_texture", texture is not None)
        state.set("u_texture", 0)
        state.set("u_uv_transform", IDENTITY_UV_UNIFORM if texture is None else texture.uv_transform)

    def _set_frame_uniforms(self, state: ProgramState, scene: Scene, view: FrameView) -> None:
        """The camera's and the lights' uniforms, in world axes relative to the eye
        (docs/conventions.md section 9 and glphong's precision rule: the eye is the origin)."""
        state.set("u_view_projection", view.gpu_view_projection)
        state.set("u_eye", (0.0, 0.0, 0.0))
        state.set("u_view_dir", view.towards_eye)
        state.set("u_orthographic", scene.camera.orthographic)
        state.set("u_ambient", view.ambient)
        if view.num_lights:
            state.set_array("u_light_pos", view.light_pos, view.num_lights)
            state.set_array("u_light_intensity", view.light_intensity, view.num_lights)
            state.set_array("u_light_attenuation", view.light_attenuation, view.num_lights)
        self._shadows.set_uniforms(state, view)
        if view.spot_lights:
            state.set_array("u_spot_axis", view.spot_axis, view.spot_lights)
            state.set_array("u_spot_scale", view.spot_scale, view.spot_lights)
        if "LIGHT_RANGE" in view.flags:
            state.set_array("u_light_range", view.light_range, view.num_lights)

    def release(self) -> None:
        try:
            with self.gl.current():
                self._meshes.release_all()
                self._textures.release_all()
                self._instances.release()
                for state in self._programs.values():
                    state.release()
                for target in self._targets.values():
                    target.release()
                self._shadows.release(self._plans.values())
        finally:
            self._meshes.entries.clear()
            self._textures.entries.clear()
            self._plans.clear()
            self._programs.clear()
            self._targets.clear()
            self.gl.release()
