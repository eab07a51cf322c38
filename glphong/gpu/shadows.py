"""The GPU renderer's shadow pass (docs/conventions.md section 13, `glphong.shadows`): before the
opaque pass, the maps of a frame's shadowed directional and spot lights, drawn side by side into one
24-bit depth texture (the atlas, one `Scene.shadow_map_size` square per map), from the casting
objects only. A map depends on the lights and the objects alone: it is kept with the
object-side plan (`plan.shadows`) and drawn again only when the shadowed lights change, so an
orbit draws it once. The lighting reads it with texelFetch (shaders/lighting.glsl,
`shadow_visibility`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..shadows import ATLAS_COLUMNS, MAX_SHADOW_MAPS, fit_maps, shadow_key, shadowed_lights, world_corners
from .resources import ProgramState

#: The uniforms of the shadow lookup (shaders/lighting.glsl), set by the renderer.
SHADOW_UNIFORMS = frozenset(
    {"u_shadow_atlas", "u_shadow_matrix", "u_shadow_origin", "u_shadow_texel", "u_shadow_depth"}
)

#: The texture unit the atlas is bound to (far from the material's textures).
SHADOW_UNIT = 7

_VERTEX = """#version 330 core
in vec3 in_position;
in mat4 in_model;
uniform mat4 u_light_matrix;
void main() { gl_Position = u_light_matrix * (in_model * vec4(in_position, 1.0)); }
"""
_FRAGMENT = """#version 330 core
void main() {}
"""


class ShadowAtlas:
    """The maps of one set of shadowed lights for one plan: `texture` (the atlas), and per map
    its `glphong.shadows.MapFit` (world coordinates)."""

    def __init__(self, texture, framebuffer, fits: list):
        self.texture, self.framebuffer, self.fits = texture, framebuffer, fits
        # What the programs read of each map, in the world; a frame moves the matrices' and
        # origins' translations to its eye (`uniforms`), the rest does not change.
        self.matrices = np.stack([np.asarray(fit.matrix, dtype=np.float64) for fit in fits])
        self.origins = np.array([fit.origin for fit in fits], dtype=np.float64)
        self.perspective = np.array([float(fit.perspective) for fit in fits])
        self.texels = np.array([[*fit.axis, fit.texel] for fit in fits], "f4").tobytes()
        self.depths = np.array([perspective_depth(fit) for fit in fits], "f4").tobytes()
        self._eye: bytes | None = None
        self._arrays: tuple[bytes, bytes] = (b"", b"")

    def uniforms(self, eye: np.ndarray) -> tuple[bytes, bytes]:
        """float32 bytes of every map's matrix (transposed, for GL) and (origin, perspective)
        for points relative to `eye` (`MapFit.relative_to`, all maps at once; the last eye's
        kept, so the groups of one frame compute them once)."""
        key = np.asarray(eye, dtype=np.float64).tobytes()
        if key != self._eye:
            matrices = self.matrices.copy()
            matrices[:, :, 3] += self.matrices[:, :, :3] @ np.asarray(eye, dtype=np.float64)
            origins = np.concatenate([self.origins - eye, self.perspective[:, None]], axis=1)
            self._arrays = (
                matrices.transpose(0, 2, 1).astype("f4").tobytes(),
                origins.astype("f4").tobytes(),
            )
            self._eye = key
        return self._arrays

    def release(self) -> None:
        self.framebuffer.release()
        self.texture.release()


class ShadowPass:
    """Draws and keeps the shadow maps of the renderer's plans."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self.state: ProgramState | None = None
        self.buffer: Any = None  # the casters' instances
        #: Maps drawn so far (what an orbit must not add to).
        self.drawn = 0

    def prepare(self, renderer, plan, scene) -> ShadowAtlas | None:  # bound
        """The atlas of the scene's shadowed lights (drawn now unless the plan has it: suns,
        spots, then six faces per point light), or None where no light casts shadows. Leaves
        the framebuffer that was bound."""
        lights = shadowed_lights(scene.world_lights())
        if not lights:
            return None
        maps = sum(1 if hasattr(x, "direction") else 6 for x in lights)
        if maps > MAX_SHADOW_MAPS:
            from ..errors import InvalidValueError

            raise InvalidValueError(
                f"lights: expected at most {MAX_SHADOW_MAPS} shadow maps (a point light takes six, "
                f"a directional or spot light one), got {maps}"
            )
        size = scene.shadow_map_size
        widest = int(self.ctx.info.get("GL_MAX_TEXTURE_SIZE") or 16384)
        columns, rows = min(maps, ATLAS_COLUMNS), -(-maps // ATLAS_COLUMNS)
        if size * max(columns, rows) > widest:
            from ..errors import InvalidValueError

            raise InvalidValueError(
                f"shadow_map_size: expected at most {widest // max(columns, rows)} for {maps} shadow "
                f"map(s), {ATLAS_COLUMNS} a row, in this GL context's largest texture ({widest}), "
                f"got {size}"
            )
        cache: dict = plan.__dict__.setdefault("shadows", {})
        key = (size, *(shadow_key(x) for x in lights))
        atlas = cache.get(key)
        if atlas is None:
            while cache:  # one set of lights kept per plan
                cache.pop(next(iter(cache))).release()
            atlas = cache[key] = self._draw(renderer, plan, scene, lights)
        return atlas

    def _draw(self, renderer, plan, scene, lights) -> ShadowAtlas:  # bound
        ctx, size = self.ctx, scene.shadow_map_size
        if self.state is None:
            self.state = ProgramState(
                ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT), ("shadow",)
            )
        corners = world_corners(scene.objects)
        fits = [fit for x in lights for fit in fit_maps(x, corners, size)]
        columns = min(len(fits), ATLAS_COLUMNS)
        texture = ctx.depth_texture((size * columns, size * -(-len(fits) // columns)))
        texture.compare_func = "<="  # the programs' look-up: 1 where lit (shaders/lighting.glsl)
        texture.filter = (ctx.NEAREST, ctx.NEAREST)
        framebuffer = ctx.framebuffer(depth_attachment=texture)
        previous = ctx.fbo
        framebuffer.use()
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        framebuffer.clear(depth=1.0)
        # The casters' instances, relative to the plan's centre (the camera plays no part).
        casting = [g for g in plan.groups if g.casts_shadow]
        data = plan.instances.copy()
        data[:, 12:15] = plan.origin - plan.centre
        members = np.concatenate([g.members for g in casting]) if casting else np.zeros(0, np.int64)
        data = np.ascontiguousarray(data[members])
        if len(data):
            if self.buffer is None or self.buffer.size < data.nbytes:
                if self.buffer is not None:
                    self.buffer.release()
                self.buffer = ctx.buffer(reserve=1 << max(12, (data.nbytes - 1).bit_length()))
            else:
                self.buffer.orphan()
            self.buffer.write(data)
        to_centre = np.eye(4)
        to_centre[:3, 3] = plan.centre
        state = self.state
        for k, fit in enumerate(fits):
            framebuffer.viewport = ((k % ATLAS_COLUMNS) * size, (k // ATLAS_COLUMNS) * size, size, size)
            state.prog["u_light_matrix"].write((fit.matrix @ to_centre).T.astype("f4").tobytes())
            first = 0
            for group in casting:
                buffers = renderer._meshes.get(scene.objects[group.lead].mesh, renderer._in_use)
                slot = buffers.vao(state)
                self._bind(slot, state, first)
                slot[0].render(instances=len(group.members))
                first += len(group.members)
        self.drawn += len(fits)
        if previous is not None:
            previous.use()
        return ShadowAtlas(texture, framebuffer, fits)

    def _bind(self, slot: list, state: ProgramState, first: int) -> None:
        from .instances import point_instances

        point_instances(slot[0], state.members, self.buffer, first)
        slot[1] = None  # the frame's programs bind their own

    def set_uniforms(self, state: ProgramState, view) -> None:
        """The atlas's unit and each map's eye-relative matrix and bias, for a frame's program."""
        atlas = view.shadow_atlas
        if atlas is None:
            return
        atlas.texture.use(location=SHADOW_UNIT)
        # (origin, 1 for a spot's perspective map) and (axis, texel): texel(p) as glphong.shadows says.
        matrices, origins = atlas.uniforms(view.eye)
        count = len(atlas.fits)
        state.set("u_shadow_atlas", SHADOW_UNIT)
        state.set_array("u_shadow_matrix", matrices, count)
        state.set_array("u_shadow_origin", origins, count)
        state.set_array("u_shadow_texel", atlas.texels, count)
        state.set_array("u_shadow_depth", atlas.depths, count)

    @staticmethod
    def forget(plan) -> None:
        """Release the maps kept with `plan` (the renderer drops it)."""
        for atlas in plan.__dict__.pop("shadows", {}).values():
            atlas.release()

    def release(self, plans=()) -> None:
        """Release the pass's program and buffer, and the maps of `plans`."""
        for plan in plans:
            self.forget(plan)
        if self.state is not None:
            self.state.release()
        if self.buffer is not None:
            self.buffer.release()
        self.state = self.buffer = None


def perspective_depth(fit) -> tuple[float, float]:
    """(a, b) with NDC depth ``a + b / m`` at the distance m along a perspective map's axis from
    its light (what a cube's lookup in shaders/lighting.glsl computes in place of the matrix);
    (0, 0) for a directional light's map. From the map's clip matrix: its depth row is
    ``-P22 axis`` in x, y, z, and ``P23`` at the light."""
    if not fit.perspective:
        return (0.0, 0.0)
    row = np.asarray(fit.matrix, dtype=np.float64)[2]
    return (float(row[:3] @ fit.axis), float(row[:3] @ fit.origin + row[3]))
