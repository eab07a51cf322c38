"""The GPU renderer: one GL context, compiled programs and uploaded meshes, reused per frame."""

from __future__ import annotations

import sys
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GlphongError, InvalidValueError, ShaderError
from ..frames import Frame
from ..scene import DirectionalLight, Mesh, Scene, Texture
from .context import GLContext
from .programs import available_modes, builtin_shader_dir, compile_program, find_program

#: Meshes kept uploaded at once, at most, and their bytes on the GPU at most; older ones are
#: released (least recently used first; never one the frame being drawn uses).
MESH_CACHE_SIZE = 4096
MESH_CACHE_BYTES = 1 << 30
#: Textures kept uploaded at once: their bytes on the GPU at most (least recently used first).
TEXTURE_CACHE_BYTES = 512 << 20
#: Scenes whose draw lists (groups and instance matrices) are kept, by identity.
PLAN_CACHE_SIZE = 4
#: Framebuffers kept at once, one per image size.
TARGET_CACHE_SIZE = 4
#: Meshes up to this many triangles are drawn front to back (see `sort_front_to_back`).
SORT_LIMIT = 60_000
#: Floats per instance: the model matrix (mat4) and the normal matrix (mat3), column-major, and
#: the object's index in the scene (for the object_id channel).
INSTANCE_FLOATS = 16 + 9 + 1

#: Uniforms glphong sets from the scene (a caller's `uniforms` may not set them).
BUILTIN_UNIFORMS = frozenset(
    {
        "u_mvp",
        "u_view_projection",
        "u_eye",
        "u_view_dir",
        "u_orthographic",
        "u_light_pos",
        "u_light_intensity",
        "u_light_attenuation",
        "u_ambient",
        "u_ka",
        "u_kd",
        "u_ks",
        "u_shininess",
        "u_has_colors",
        "u_base_color",
        "u_two_sided",
        "u_has_texture",
        "u_texture",
        "u_uv_scale",
    }
)


_GL_TYPE_NAMES = {
    0x1406: "float",
    0x1404: "int",
    0x1405: "uint",
    0x8B56: "bool",
    0x8B50: "vec2",
    0x8B51: "vec3",
    0x8B52: "vec4",
    0x8B53: "ivec2",
    0x8B54: "ivec3",
    0x8B55: "ivec4",
    0x8B5A: "mat2",
    0x8B5B: "mat3",
    0x8B5C: "mat4",
}


def _program_key(
    shading: str,
    num_lights: int,
    shininess: float | None,
    channels: bool = False,
    flags: tuple[str, ...] = (),
):
    """Programs are specialised on the light count, on the Phong exponent where it is a
    whole number in [0, 255] (a common case: it turns pow into a few multiplications), on
    whether they write the channels beyond colour (OUTPUT_CHANNELS), and on what the frame
    fixes (`flags`: TEXTURED, ONE_SIDED or TWO_SIDED, PERSPECTIVE, NO_ATTENUATION; see
    shaders/lighting.glsl)."""
    n = (
        int(shininess)
        if shininess is not None and float(shininess).is_integer() and 0 <= shininess <= 255
        else None
    )
    return (shading, num_lights, n, bool(channels), tuple(flags))


def mesh_centre(mesh: Mesh) -> np.ndarray:
    """(3,) float64 centre of the mesh's bounding box: its vertices go to the GPU relative to
    it, so float32 keeps their precision however far the mesh is from its origin."""
    lo, hi = mesh.bounds
    return (lo + hi) / 2


class _MeshBuffers:
    """A mesh's vertex and index buffers (positions relative to `mesh_centre`, float32), and
    one vertex array per program using them."""

    def __init__(self, ctx, mesh: Mesh):
        self.mesh_ref = weakref.ref(mesh)
        self.ctx = ctx
        self.centre = mesh_centre(mesh)
        self.local = (mesh.vertices - self.centre).astype("f4")  # float64 subtraction first
        self.position = ctx.buffer(self.local)
        self.normal = ctx.buffer(mesh.normals.astype("f4"))
        self.color = None if mesh.colors is None else ctx.buffer(mesh.colors.astype("f4"))
        self.uv = None if mesh.uv is None else ctx.buffer(mesh.uv.astype("f4"))
        self.faces = mesh.faces.astype("u4")
        self.index = ctx.buffer(self.faces)
        self.nbytes = sum(
            b.size for b in (self.position, self.normal, self.color, self.uv, self.index) if b is not None
        )
        self.vaos: dict[int, Any] = {}
        self._centroids: np.ndarray | None = None
        self._sorted_for: tuple | None = None

    def sort_front_to_back(self, eye_local: np.ndarray, linear: np.ndarray) -> None:
        """Reorder the index buffer nearest triangle first, for an eye at `eye_local` (mesh
        space, relative to the centre) and the object's 3x3 `linear` part (distances are
        measured in the world).

        The depth test then rejects hidden fragments before they are shaded (early depth),
        which on llvmpipe saves about a third of a Phong frame. Only the order of draws
        changes, not what is visible. Done once per eye position, and only for meshes small
        enough that the sort costs less than it saves.
        """
        key = (*np.asarray(eye_local, "f4").tolist(), *np.asarray(linear, "f4").ravel().tolist())
        if key == self._sorted_for or len(self.faces) > SORT_LIMIT:
            return
        if self._centroids is None:
            self._centroids = self.local[self.faces].mean(axis=1)
        d = (self._centroids - np.asarray(eye_local, dtype="f4")) @ np.asarray(linear, "f4").T
        order = np.argsort(np.einsum("ij,ij->i", d, d), kind="stable")
        self.index.write(self.faces[order])
        self._sorted_for = key

    def vao(self, program):
        vao = self.vaos.get(id(program))
        if vao is None:
            names = set(program)  # active attributes and uniforms
            if "in_position" not in names:
                raise ShaderError(
                    "the program's vertex stage uses no `in vec3 in_position;` "
                    "attribute: glphong feeds vertex positions through it"
                )
            content = [(self.position, "3f", "in_position")]
            if "in_normal" in names:
                content.append((self.normal, "3f", "in_normal"))
            if self.color is not None and "in_color" in names:
                content.append((self.color, "3f", "in_color"))
            if self.uv is not None and "in_uv" in names:
                content.append((self.uv, "2f", "in_uv"))
            vao = self.ctx.vertex_array(program, content, index_buffer=self.index, index_element_size=4)
            self.vaos[id(program)] = vao
        return vao

    def release(self):
        for vao in self.vaos.values():
            vao.release()
        for buf in (self.position, self.normal, self.color, self.uv, self.index):
            if buf is not None:
                buf.release()
        self.vaos.clear()


class _TextureObject:
    """A `Texture` on the GPU: filter LINEAR, LINEAR (no mipmaps), repeat or clamp-to-edge per
    axis; an axis that wraps by mirror is stored twice, mirrored, and sampled at half its
    coordinate with repeat (what GL_MIRRORED_REPEAT gives, which moderngl does not expose)."""

    def __init__(self, ctx, texture: Texture):
        import moderngl

        self.texture_ref = weakref.ref(texture)
        image = texture.image[::-1]  # GL's first row is the bottom one (v = 0)
        wrap_s, wrap_t = texture.wrap
        if wrap_s == "mirror":
            image = np.concatenate([image, image[:, ::-1]], axis=1)
        if wrap_t == "mirror":
            image = np.concatenate([image, image[::-1]], axis=0)
        image = np.ascontiguousarray(image)
        limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE") or 16384)
        if max(image.shape[:2]) > limit:
            raise InvalidValueError(
                f"texture: expected at most {limit} texels a side on this GL context (an axis that "
                f"wraps by mirror is stored twice), got {texture.width}x{texture.height} with wrap "
                f"{texture.wrap}"
            )
        dtype = "f1" if image.dtype == np.uint8 else "f4"
        self.gl = ctx.texture((image.shape[1], image.shape[0]), 3, image.tobytes(), alignment=1, dtype=dtype)
        self.gl.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.gl.repeat_x = wrap_s != "clamp"
        self.gl.repeat_y = wrap_t != "clamp"
        self.uv_scale = (0.5 if wrap_s == "mirror" else 1.0, 0.5 if wrap_t == "mirror" else 1.0)
        self.nbytes = image.nbytes

    def release(self):
        self.gl.release()


class _Group:
    """One draw: every placement of one mesh with one material, `count` instances from
    `first` in the instance buffer (nearest first), and their objects' indices."""

    __slots__ = ("mesh", "material", "first", "count", "objects", "distance")

    def __init__(self, mesh, material, objects, distance):
        self.mesh, self.material, self.objects, self.distance = mesh, material, objects, distance
        self.first = self.count = 0


class _Plan:
    """A scene's draw list: groups nearest first, the instance data (float32, INSTANCE_FLOATS
    per object, in draw order), each object's float64 mesh-space -> world-relative-to-eye
    matrix, and the view-projection of the eye-relative frame."""

    def __init__(self, scene: Scene):
        self.scene_ref = weakref.ref(scene)
        cam = scene.camera
        eye = np.asarray(cam.eye, dtype=np.float64)
        objs = scene.objects
        transforms = np.stack([np.asarray(o.transform) for o in objs])
        centres = np.stack([mesh_centre(o.mesh) for o in objs])
        linear = transforms[:, :3, :3]
        rel = transforms.copy()
        # Centre, model transform and minus the eye folded into one float64 matrix per object.
        rel[:, :3, 3] = transforms[:, :3, 3] + np.einsum("nij,nj->ni", linear, centres) - eye
        self.model = rel
        normal = np.linalg.inv(linear).transpose(0, 2, 1)
        normal /= np.abs(normal).max(axis=(1, 2), keepdims=True)  # only its direction matters
        distance = np.linalg.norm(rel[:, :3, 3], axis=1)
        groups: dict[tuple, _Group] = {}
        canonical: dict[int, Any] = {}
        uses: dict[int, int] = {}
        for k, obj in enumerate(objs):
            material = canonical.get(id(obj.material))
            if material is None:
                material = canonical[id(obj.material)] = obj.material
            key = (id(obj.mesh), material)
            group = groups.get(key)
            if group is None:
                group = groups[key] = _Group(obj.mesh, obj.material, [], distance[k])
            group.objects.append(k)
            group.distance = min(group.distance, distance[k])
            uses[id(obj.mesh)] = uses.get(id(obj.mesh), 0) + 1
        self.groups = sorted(groups.values(), key=lambda g: g.distance)
        order: list[int] = []
        for g in self.groups:
            members = np.asarray(g.objects)
            members = members[np.argsort(distance[members], kind="stable")]
            g.objects = members.tolist()
            g.first, g.count = len(order), len(members)
            order.extend(g.objects)
        order_arr = np.asarray(order)
        data = np.empty((len(objs), INSTANCE_FLOATS), "f4")
        data[:, :16] = rel[order_arr].transpose(0, 2, 1).reshape(-1, 16)  # column-major
        data[:, 16:25] = normal[order_arr].transpose(0, 2, 1).reshape(-1, 9)
        data[:, 25] = order_arr
        self.instances = data.tobytes()
        self.single_use = {m for m, n in uses.items() if n == 1}
        view = cam.view_matrix()
        view[:3, 3] = 0.0  # rotation only: positions are relative to the eye already
        near, far = scene.clip_range()
        self.view_projection = cam.projection_matrix(near, far) @ view
        self.lights = scene.world_lights()
        self.eye = eye
        # What the whole frame fixes, compiled into its programs (see _program_key).
        self.flags: tuple[str, ...] = (("PERSPECTIVE",) if not cam.orthographic else ()) + (
            ("NO_ATTENUATION",)
            if all(
                isinstance(light, DirectionalLight) or tuple(light.attenuation) == (1.0, 0.0, 0.0)
                for light in self.lights
            )
            else ()
        )

    def eye_in_mesh(self, k: int) -> np.ndarray:
        """The eye in object k's mesh space, relative to the mesh's centre (the origin of the
        uploaded positions)."""
        m = self.model[k]
        return np.linalg.solve(m[:3, :3], -m[:3, 3])


#: The channels beyond colour: one RGBA32UI colour attachment (1) holds them all, packed by
#: shaders/lighting.glsl's write_channels (1 / depth, id + 1, normal in 16-bit fractions).
EXTRA_CHANNELS = ("depth", "normal", "object_id")

_RESOLVE_VERT = """#version 330 core
void main() {  // one triangle over the whole viewport
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""
_RESOLVE_FRAG = """#version 330 core
uniform usampler2DMS u_channels;
layout(location = 0) out uvec4 o_channels;
void main() {  // one sample, never an average (an average of two ids is no id)
    o_channels = texelFetch(u_channels, ivec2(gl_FragCoord.xy), 0);
}
"""


def channel_words(names: Sequence[str]) -> int:
    """How many words of the channels attachment a frame asking for `names` reads: 1 for
    depth alone, 2 with the id, 4 with the normal (words 2 and 3)."""
    if "normal" in names:
        return 4
    return 2 if "object_id" in names else 1


class Recycler:
    """Whole-frame output arrays handed out again once nobody holds them.

    A frame of every channel returns about 10 MB of new arrays at 512 x 512; glibc gives
    blocks that size back to the system when they are freed and faults them in again page by
    page in the next frame, which costs more than filling them. The recycler keeps the last
    array of each shape and dtype, and hands it out again only when its own reference is the
    only one left (the caller dropped the frame, and every view of it: a view holds its
    base), so an array a caller still holds is never written."""

    #: Shapes and dtypes kept at once (least recently used dropped): a frame of every channel
    #: uses four, so two image sizes in turn are still served.
    KEEP = 8

    def __init__(self) -> None:
        self._kept: dict[tuple, np.ndarray] = {}

    def empty(self, shape: tuple, dtype) -> np.ndarray:
        key = (tuple(shape), np.dtype(dtype).str)
        arr = self._kept.pop(key, None)
        # References: `arr`'s and getrefcount's argument (popped from the dict): nobody else's.
        if arr is None or sys.getrefcount(arr) != 2:
            arr = np.empty(shape, dtype)
        self._kept[key] = arr  # most recently used last
        while len(self._kept) > self.KEEP:
            self._kept.pop(next(iter(self._kept)))
        return arr


def decode_channels(
    packed: np.ndarray,
    names: Sequence[str],
    scratch: np.ndarray | None = None,
    arrays: Recycler | None = None,
) -> dict[str, np.ndarray]:
    """depth (H, W) float32 (inf where nothing), normal (H, W, 3) float32 (0 there) and
    object_id (H, W) int32 (-1 there), those of them in `names`, from the (H, W, k) uint32
    channels attachment (its first k = `channel_words(names)` words, packed as
    shaders/lighting.glsl's write_channels says). Every array returned is new (the normal a
    view of the first three of four components): `packed` may be reused after. `scratch`: an
    (H, W, 4) int16 array to use for the normal's halves (reused frame after frame, it saves
    the page faults of a new one). `arrays`: where the returned arrays come from (a
    `Recycler`; new ones without)."""
    out: dict[str, np.ndarray] = {}
    new = arrays.empty if arrays is not None else np.empty
    hw = packed.shape[:2]
    if "depth" in names:
        inv = packed[..., 0].view(np.float32)
        with np.errstate(divide="ignore"):
            out["depth"] = np.divide(np.float32(1), inv, out=new(hw, np.float32))
    if "object_id" in names:
        out["object_id"] = np.subtract(packed[..., 1].view(np.int32), np.int32(1), out=new(hw, np.int32))
    if "normal" in names:
        # Words 2 and 3 are x, y, z, 0 as little-endian int16 halves: copied together (one
        # 8-byte move a pixel), one contiguous multiply to float32, and the normal is a view of
        # the first three of the four (a copy of 3 of 4 would cost twice the rest).
        shape = packed.shape[:2] + (4,)
        q = scratch if scratch is not None and scratch.shape == shape else np.empty(shape, np.int16)
        q.view(np.uint64)[..., 0] = packed.view(np.uint64)[..., 1]
        out["normal"] = np.multiply(q, np.float32(1 / 32767), out=new(shape, np.float32))[..., :3]
    return out


class _Target:
    """Where a frame is drawn (RGBA8 + 24-bit depth, multisampled when samples > 1) and the
    single-sampled framebuffer it is read back from (the same one without multisampling).

    With `channels`, colour attachment 1 (RGBA32UI) holds depth, object id and normal, packed
    by the same fragment program (see shaders/lighting.glsl). Multisampled, colour and alpha
    resolve by averaging the samples; depth, normal and id take sample 0: the standard 4x
    pattern (llvmpipe's, as
    Direct3D's) has no sample at the pixel centre and all four at the same distance from it,
    so sample 0 is as near the centre as any."""

    def __init__(self, ctx, width: int, height: int, samples: int, channels: bool = False):
        size = (width, height)
        self.ctx = ctx
        self.channels = channels
        n = samples if samples > 1 else 0  # GL: 0 is a plain buffer, 1 a one-sample multisampled one
        extra_draw = []
        extra_read = []
        if channels:
            if n:
                extra_draw.append(ctx.texture(size, 4, samples=n, dtype="u4"))
                extra_read.append(ctx.renderbuffer(size, 4, dtype="u4"))
            else:
                extra_draw.append(ctx.renderbuffer(size, 4, dtype="u4"))
        self.draw = ctx.framebuffer(
            color_attachments=[ctx.renderbuffer(size, 4, samples=n), *extra_draw],
            depth_attachment=ctx.depth_renderbuffer(size, samples=n),
        )
        # The blit that averages the colour samples wants as many attachments on both sides;
        # the extra ones are then overwritten with sample 0 by the resolve pass.
        self.read = (
            self.draw
            if samples == 1
            else ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, 4), *extra_read])
        )
        self.extra_read = None
        self._channel_buffer = bytearray()
        self.scratch: np.ndarray | None = None  # the normal's halves, made on the first normal frame
        self._resolve_prog: Any = None
        self._resolve_vao: Any = None
        if extra_read:
            self.extra_read = ctx.framebuffer(color_attachments=extra_read)
            self._resolve_prog = ctx.program(vertex_shader=_RESOLVE_VERT, fragment_shader=_RESOLVE_FRAG)
            self._resolve_prog["u_channels"].value = 0
            self._resolve_vao = ctx.vertex_array(self._resolve_prog, [])

    def clear(self, background, alpha: float) -> None:
        """Colour to the background (alpha: its alpha), depth to 1, and the channels to 0
        (id 0: nothing drawn): one clear per attachment, each masked to it (moderngl clears
        every attachment with one value, as floats; 0.0 is 0 in an integer one too)."""
        fbo = self.draw
        if self.channels:
            off, on = (False,) * 4, (True,) * 4
            fbo.color_mask = [off, on]
            fbo.depth_mask = False  # the depth buffer is cleared once, below
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            fbo.depth_mask = True
            fbo.color_mask = [on, off]
        fbo.clear(float(background[0]), float(background[1]), float(background[2]), float(alpha), depth=1.0)
        if self.channels:
            fbo.color_mask = [(True,) * 4] * 2

    def resolve(self) -> None:
        if self.read is not self.draw:
            self.ctx.copy_framebuffer(self.read, self.draw)  # averages the samples
        if self.extra_read is not None:
            for unit, tex in enumerate(self.draw.color_attachments[1:]):
                tex.use(location=unit)
            self.extra_read.use()
            self.ctx.disable(self.ctx.DEPTH_TEST)
            self._resolve_vao.render(vertices=3)

    def read_channels(self, words: int = 4) -> np.ndarray:
        """(height, width, words) uint32: the first `words` (1, 2 or 4) words of the packed
        channels attachment, row 0 at the top; a view of a buffer the next read overwrites."""
        fbo = self.extra_read if self.extra_read is not None else self.draw
        w, h = fbo.size
        if len(self._channel_buffer) != w * h * 4 * words:
            self._channel_buffer = bytearray(w * h * 4 * words)
        fbo.read_into(
            self._channel_buffer,
            attachment=0 if self.extra_read is not None else 1,
            components=words,
            dtype="u4",
            alignment=1,
        )
        return np.frombuffer(self._channel_buffer, np.uint32).reshape(h, w, words)[::-1]

    def release(self) -> None:
        fbos = {id(f): f for f in (self.draw, self.read, self.extra_read) if f is not None}
        attachments = {
            id(a): a
            for fbo in fbos.values()
            for a in (*fbo.color_attachments, fbo.depth_attachment)
            if a is not None
        }
        for attachment in attachments.values():
            attachment.release()
        for fbo in fbos.values():
            fbo.release()
        for obj in (self._resolve_vao, self._resolve_prog):
            if obj is not None:
                obj.release()


def _channels(
    names: Sequence[str], image: np.ndarray, extra: dict[str, np.ndarray], dtype, arrays: Recycler
) -> dict[str, np.ndarray]:
    """The asked channels from what was read back: image (H, W, 3 or 4) uint8, row 0 on top
    (a view of a buffer the next frame reuses); extra: the decoded depth, normal and
    object_id (`decode_channels`). Where RGBA was read (alpha asked for), colour and alpha are
    views of one (H, W, 4) array: copying 3 of 4 components out costs more than the rest."""
    out: dict[str, np.ndarray] = {}
    # The attachments were cleared to the values of uncovered pixels.
    if dtype == np.uint8:
        if "color" in names:
            out["color"] = image.copy()[..., :3]
        if "alpha" in names:
            out["alpha"] = np.multiply(image[..., 3], np.float32(1 / 255), dtype=np.float32)
    elif "color" in names or "alpha" in names:
        pixels = np.multiply(image, np.float32(1 / 255), out=arrays.empty(image.shape, np.float32))
        if "color" in names:
            out["color"] = pixels[..., :3]
        if "alpha" in names:
            out["alpha"] = pixels[..., 3]
    out.update((name, extra[name]) for name in names if name in extra)
    return {name: out[name] for name in names}


class GPURenderer:
    """Renders `Scene`s with the GLSL programs on one `GLContext` (docs/conventions.md sections 2, 4, 5)."""

    def __init__(
        self, gl: GLContext, shader_dirs: Sequence[Path] = (), specialize: bool = True, samples: int = 1
    ):
        self.gl = gl
        self.specialize = specialize
        self.ctx = gl.ctx
        self.search_dirs: list[Path] = [Path(d).resolve() for d in shader_dirs] + [builtin_shader_dir()]
        self._programs: dict[tuple, Any] = {}  # (mode, lights, n, channels, flags)
        self._meshes: dict[int, _MeshBuffers] = {}
        self._textures: dict[int, _TextureObject] = {}
        self._plans: dict[int, _Plan] = {}
        self._instance_buffer: Any = None
        self._instances_of: _Plan | None = None  # the plan whose instances the buffer holds
        self._in_use: set = set()  # ids of the meshes and textures the current frame draws
        self._members: dict[int, dict[str, Any]] = {}  # program id -> its uniforms by name
        self._material_of: dict[int, Any] = {}  # program id -> (material, mesh) last set
        self._targets: dict[tuple[int, int, bool], _Target] = {}
        self._modes: list[str] | None = None
        self._uniforms_of: dict[int, Scene | None] = {}  # program id -> scene last set
        self._read_buffer = bytearray()
        self._arrays = Recycler()  # the frames' arrays, once their callers drop them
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
        """The compiled program of `shading` for `num_lights` lights, specialised for
        `shininess` where that is a small whole number (compiled on first use)."""
        with self.gl.current():
            self.gl.require_bound()
            return self._program(shading, num_lights, shininess)

    def _program(
        self,
        shading: str,
        num_lights: int,
        shininess: float | None,
        channels: bool = False,
        flags: tuple[str, ...] = (),
    ):  # bound
        key = _program_key(shading, num_lights, shininess, channels, flags)
        prog = self._programs.get(key)
        if prog is None:
            stages = find_program(shading, self.search_dirs)
            defines: dict[str, object] = {"NUM_LIGHTS": num_lights}
            if key[2] is not None:
                defines["SHININESS"] = key[2]
            defines.update({flag: 1 for flag in flags})
            if channels:
                frag = stages["fragment_shader"]
                if "write_channels(" not in frag.read_text(encoding="utf-8", errors="replace"):
                    raise InvalidValueError(
                        f"outputs: shading mode {shading!r} ({frag}) writes colour only; depth, normal "
                        f"and object_id need its fragment stage to call write_channels(...) (see "
                        f"shaders/lighting.glsl)"
                    )
                defines["OUTPUT_CHANNELS"] = 1
            prog = compile_program(self.ctx, stages, self.search_dirs, defines)
            self._programs[key] = prog
        return prog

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
            for prog in self._programs.values():
                prog.release()
            for buffers in self._meshes.values():
                for vao in buffers.vaos.values():
                    vao.release()
                buffers.vaos.clear()
        self._programs.clear()
        self._uniforms_of.clear()
        self._members.clear()
        self._material_of.clear()
        self._modes = None

    def _mesh_buffers(self, mesh: Mesh) -> _MeshBuffers:
        buffers = self._meshes.pop(id(mesh), None)
        if buffers is not None and buffers.mesh_ref() is not mesh:  # id reused by a new mesh
            buffers.release()
            buffers = None
        if buffers is None:
            buffers = _MeshBuffers(self.ctx, mesh)
        self._meshes[id(mesh)] = buffers  # most recently used last
        self._in_use.add(id(buffers))
        return buffers

    def _texture(self, texture: Texture) -> _TextureObject:
        tex = self._textures.pop(id(texture), None)
        if tex is not None and tex.texture_ref() is not texture:
            tex.release()
            tex = None
        if tex is None:
            tex = _TextureObject(self.ctx, texture)
        self._textures[id(texture)] = tex
        self._in_use.add(id(tex))
        return tex

    def _trim_caches(self) -> None:
        """Release what died (its Mesh or Texture is gone) and, least recently used first, what
        is over the caches' bounds, except what the frame just drawn used."""
        for cache in (self._meshes, self._textures):
            for key in [
                k
                for k, b in cache.items()
                if (b.mesh_ref() if isinstance(b, _MeshBuffers) else b.texture_ref()) is None
            ]:
                cache.pop(key).release()
        for cache, max_count, max_bytes in (
            (self._meshes, MESH_CACHE_SIZE, MESH_CACHE_BYTES),
            (self._textures, 1 << 30, TEXTURE_CACHE_BYTES),
        ):
            total = sum(b.nbytes for b in cache.values())
            for key in list(cache):
                if len(cache) <= max_count and total <= max_bytes:
                    break
                entry = cache[key]
                if id(entry) in self._in_use:
                    continue
                total -= entry.nbytes
                cache.pop(key).release()
        self._in_use.clear()

    def _plan(self, scene: Scene) -> _Plan:
        """The scene's draw list (cached by identity: a Scene never changes)."""
        plan = self._plans.pop(id(scene), None)
        if plan is None or plan.scene_ref() is not scene:
            plan = _Plan(scene)
        self._plans[id(scene)] = plan
        for key in [k for k, p in self._plans.items() if p.scene_ref() is None]:
            del self._plans[key]
        while len(self._plans) > PLAN_CACHE_SIZE:
            self._plans.pop(next(iter(self._plans)))
        return plan

    def _upload_instances(self, plan: _Plan) -> None:
        """The plan's instance matrices into the one instance buffer (written only when another
        scene was drawn last; grown, never shrunk, so a long run makes no new buffers)."""
        if self._instances_of is plan:
            return
        data = plan.instances
        if self._instance_buffer is None or self._instance_buffer.size < len(data):
            if self._instance_buffer is not None:
                self._instance_buffer.release()
            size = 1 << max(12, (len(data) - 1).bit_length())
            self._instance_buffer = self.ctx.buffer(reserve=size)
        self._instance_buffer.write(data)
        self._instances_of = plan

    def _readback(self, size: int) -> bytearray:
        """A reused buffer for the pixels read back (one allocation per image size)."""
        if len(self._read_buffer) != size:
            self._read_buffer = bytearray(size)
        return self._read_buffer

    def _target(self, width: int, height: int, channels: bool = False) -> _Target:
        key = (width, height, channels)
        target = self._targets.pop(key, None)
        if target is None:
            target = _Target(self.ctx, width, height, self.samples, channels)
        self._targets[key] = target  # most recently used last
        while len(self._targets) > TARGET_CACHE_SIZE:
            self._targets.pop(next(iter(self._targets))).release()
        return target

    def object_count(self) -> dict[str, int]:
        """GPU objects held now (for leak checks)."""
        return {
            "programs": len(self._programs),
            "meshes": len(self._meshes),
            "textures": len(self._textures),
            "vertex_arrays": sum(len(b.vaos) for b in self._meshes.values()),
            "framebuffers": len(self._targets),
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
        drawn in one pass (docs/conventions.md section 11)."""
        cam = scene.camera
        self.check_size(cam.width, cam.height)
        if len(scene.lights) > self.max_lights:
            raise InvalidValueError(
                f"lights: expected at most {self.max_lights} lights for this GL "
                f"context, got {len(scene.lights)}"
            )
        names = () if outputs is None else tuple(outputs)
        channels = any(name in names for name in EXTRA_CHANNELS)
        alpha = "alpha" in names
        # Only what is asked is read back: no colour for a frame of depth, normals or ids.
        colour = outputs is None or alpha or "color" in names
        extra: dict[str, np.ndarray] = {}
        with self.gl.current():
            self.gl.require_bound()
            target = self._target(cam.width, cam.height, channels)
            target.draw.use()
            target.clear(scene.background, 0.0)  # alpha: coverage (docs/conventions.md section 11)
            self.ctx.enable_only(self.ctx.DEPTH_TEST)
            self.ctx.depth_func = "<"
            try:
                self._draw(scene, shading, uniforms, channels)
            finally:
                self._trim_caches()
            comps = 4 if alpha else 3
            data = self._readback(cam.width * cam.height * comps) if colour else bytearray()
            target.resolve()
            if colour:
                target.read.read_into(data, components=comps, alignment=1)
            if "normal" in names and target.scratch is None:
                target.scratch = np.empty((cam.height, cam.width, 4), np.int16)
            if channels:
                extra = decode_channels(
                    target.read_channels(channel_words(names)), names, target.scratch, self._arrays
                )
            error = self.ctx.error
        if error != "GL_NO_ERROR":
            raise GlphongError(f"OpenGL reported {error} while rendering with {shading!r}")
        # RGB8 read by the driver, then one contiguous multiply (a strided RGBA slice would
        # cost 5x more in NumPy than the driver's packing does).
        comps = comps if colour else 0
        image = np.frombuffer(data, dtype=np.uint8).reshape(cam.height, cam.width, comps)[::-1]
        if outputs is None:
            out = self._arrays.empty(image.shape, dtype)
            if dtype == np.uint8:
                np.copyto(out, image)
                return out
            return np.multiply(image, np.float32(1 / 255), out=out)
        return Frame(_channels(names, image, extra, dtype, self._arrays))

    def _draw(self, scene: Scene, shading: str, uniforms: dict | None, channels: bool) -> None:  # bound
        """Every group of the scene's plan, nearest first: one instanced draw per group, or
        one draw per object for a program without per-instance matrices (u_mvp instead)."""
        plan = self._plan(scene)
        self._upload_instances(plan)
        for group in plan.groups:
            prog, buffers, texture = self._group_program(plan, group, shading, channels)
            if texture is not None:
                texture.gl.use(location=0)
            self._set_uniforms(prog, scene, plan, uniforms)
            self._set_material(prog, group, buffers, texture)
            vao = buffers.vao(prog)
            if group.count == 1 and id(group.mesh) in plan.single_use:
                k = group.objects[0]
                buffers.sort_front_to_back(plan.eye_in_mesh(k), plan.model[k][:3, :3])
            members = self._uniform_members(prog)
            if "in_model" in members:
                self._bind_instances(vao, members, group.first)
                vao.render(instances=group.count)
            else:  # a mode of one's own that places vertices with u_mvp: one draw per object
                mvp = members.get("u_mvp")
                for k in group.objects:
                    if mvp is not None:
                        mvp.write((plan.view_projection @ plan.model[k]).T.astype("f4").tobytes())
                    vao.render()

    def _group_program(self, plan: _Plan, group: _Group, shading: str, channels: bool):  # bound
        """(program, mesh buffers, texture or None) that draw `group`: the program compiled
        for what the frame and the group's material fix (see _program_key)."""
        material = group.material
        buffers = self._mesh_buffers(group.mesh)
        texture = None
        if material.texture is not None and buffers.uv is not None:
            texture = self._texture(material.texture)
        flags = (
            plan.flags
            + (("TEXTURED",) if texture is not None else ())
            + (("TWO_SIDED",) if material.two_sided else ("ONE_SIDED",))
        )
        prog = self._program(
            shading, len(plan.lights), material.shininess if self.specialize else None, channels, flags
        )
        return prog, buffers, texture

    def _uniform_members(self, prog) -> dict[str, Any]:
        members = self._members.get(id(prog))
        if members is None:
            members = self._members[id(prog)] = {name: prog[name] for name in prog}
        return members

    def _bind_instances(self, vao, members, first: int) -> None:
        """Point the per-instance attributes (in_model: 4 columns, in_normal_matrix: 3) at the
        group's instances in the instance buffer."""
        stride = 4 * INSTANCE_FLOATS
        base = first * stride
        loc = members["in_model"].location
        for c in range(4):
            vao.bind(
                loc + c, "f", self._instance_buffer, "4f", offset=base + 16 * c, stride=stride, divisor=1
            )
        normal = members.get("in_normal_matrix")
        if normal is not None:
            for c in range(3):
                vao.bind(
                    normal.location + c,
                    "f",
                    self._instance_buffer,
                    "3f",
                    offset=base + 64 + 12 * c,
                    stride=stride,
                    divisor=1,
                )
        object_id = members.get("in_object_id")
        if object_id is not None:
            vao.bind(
                object_id.location,
                "f",
                self._instance_buffer,
                "1f",
                offset=base + 100,
                stride=stride,
                divisor=1,
            )

    def _set_material(self, prog, group: _Group, buffers: _MeshBuffers, texture) -> None:
        """The group's material and mesh uniforms (skipped when the program has them already)."""
        key = (group.material, buffers.color is not None, None if texture is None else texture.uv_scale)
        if self._material_of.get(id(prog)) == key:
            return
        self._material_of[id(prog)] = key
        mat = group.material
        values = {
            "u_ka": mat.ka,
            "u_kd": mat.kd,
            "u_ks": mat.ks,
            "u_shininess": mat.shininess,
            "u_has_colors": buffers.color is not None,
            "u_base_color": tuple(mat.color),
            "u_two_sided": mat.two_sided,
            "u_has_texture": texture is not None,
            "u_texture": 0,
            "u_uv_scale": (1.0, 1.0) if texture is None else texture.uv_scale,
        }
        members = self._uniform_members(prog)
        for name, value in values.items():
            member = members.get(name)
            if member is not None:
                member.value = value

    def _set_uniforms(self, prog, scene: Scene, plan: _Plan, extra: dict | None) -> None:
        # A program keeps its uniforms between frames, and a Scene never changes: the same
        # scene drawn again with the same program needs no uniform set at all.
        if not extra and self._uniforms_of.get(id(prog)) is scene:
            return
        self._uniforms_of[id(prog)] = None if extra else scene
        cam = scene.camera
        # Everything in world axes relative to the eye (docs/conventions.md section 9 and
        # glphong's precision rule): the eye is the origin.
        values = {
            "u_view_projection": plan.view_projection.T.astype("f4").tobytes(),
            "u_eye": (0.0, 0.0, 0.0),
            "u_view_dir": tuple(-cam.forward),
            "u_orthographic": cam.orthographic,
            "u_ambient": scene.ambient,
        }
        if plan.lights:
            pos = np.zeros((len(plan.lights), 4))
            att = np.zeros((len(plan.lights), 3))
            for i, light in enumerate(plan.lights):
                if isinstance(light, DirectionalLight):
                    pos[i, :3], att[i] = -np.asarray(light.direction), (1.0, 0.0, 0.0)
                else:
                    pos[i, :3], pos[i, 3], att[i] = light.position - plan.eye, 1.0, light.attenuation
            values["u_light_pos"] = pos.astype("f4").tobytes()
            values["u_light_intensity"] = np.array([light.intensity for light in plan.lights], "f4").tobytes()
            values["u_light_attenuation"] = att.astype("f4").tobytes()
        if extra:
            taken = sorted(set(extra) & BUILTIN_UNIFORMS)
            if taken:
                raise InvalidValueError(
                    f"uniforms: {', '.join(map(repr, taken))} are set from the scene "
                    f"by glphong; change the scene instead"
                )
            # The caller's values: moderngl packs them for each uniform's own type.
            values.update(
                {
                    k: tuple(np.ravel(v).tolist()) if isinstance(v, (np.ndarray, list)) else v
                    for k, v in extra.items()
                }
            )
        members = self._uniform_members(prog)
        for name, value in values.items():
            member = members.get(name)
            if member is None:  # optimised away, or not used by this mode
                continue
            if isinstance(value, bytes):
                member.write(value)
            elif isinstance(value, np.ndarray):  # glphong's own vec3s
                member.write(value.astype("f4").tobytes())
            else:
                try:
                    member.value = value
                except Exception as exc:  # struct.error, TypeError: the caller's value
                    self._uniforms_of.pop(id(prog), None)
                    kind = _GL_TYPE_NAMES.get(int(getattr(member, "gl_type", 0)), "its type")
                    raise InvalidValueError(
                        f"uniforms[{name!r}]: expected a value for a {kind} uniform, got {value!r} ({exc})"
                    ) from None

    def release(self) -> None:
        try:
            with self.gl.current():
                for buffers in self._meshes.values():
                    buffers.release()
                for tex in self._textures.values():
                    tex.release()
                if self._instance_buffer is not None:
                    self._instance_buffer.release()
                for prog in self._programs.values():
                    prog.release()
                for target in self._targets.values():
                    target.release()
        finally:
            self._meshes.clear()
            self._textures.clear()
            self._plans.clear()
            self._instance_buffer = self._instances_of = None
            self._programs.clear()
            self._uniforms_of.clear()
            self._targets.clear()
            self.gl.release()
