"""The GPU renderer: one GL context, compiled programs and uploaded meshes, reused per frame."""

from __future__ import annotations

import weakref
from pathlib import Path
from typing import TYPE_CHECKING, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import GlphongError, InvalidValueError, ShaderError
from ..scene import Mesh, Scene
from .context import GLContext
from .programs import available_modes, builtin_shader_dir, compile_program, find_program

if TYPE_CHECKING:
    import moderngl

#: Meshes kept uploaded at once; older ones are released (least recently used first).
MESH_CACHE_SIZE = 4
#: Framebuffers kept at once, one per image size.
TARGET_CACHE_SIZE = 4
#: Meshes up to this many triangles are drawn front to back (see `sort_front_to_back`).
SORT_LIMIT = 60_000


_GL_TYPE_NAMES = {0x1406: "float", 0x1404: "int", 0x1405: "uint", 0x8B56: "bool",
                  0x8B50: "vec2", 0x8B51: "vec3", 0x8B52: "vec4", 0x8B53: "ivec2", 0x8B54: "ivec3",
                  0x8B55: "ivec4", 0x8B5A: "mat2", 0x8B5B: "mat3", 0x8B5C: "mat4"}


def _program_key(shading: str, num_lights: int, shininess: Optional[float]):
    """Programs are specialised on the light count, and on the Phong exponent where it is a
    whole number in [0, 255] (a common case: it turns pow into a few multiplications)."""
    n = shininess if shininess is not None and float(shininess).is_integer() and 0 <= shininess <= 255 else None
    return (shading, num_lights, None if n is None else int(n))


class _MeshBuffers:
    """A mesh's vertex and index buffers, and one vertex array per program using them."""

    def __init__(self, ctx, mesh: Mesh):
        self.mesh_ref = weakref.ref(mesh)
        self.ctx = ctx
        self.position = ctx.buffer(mesh.vertices.astype("f4"))
        self.normal = ctx.buffer(mesh.normals.astype("f4"))
        self.color = None if mesh.colors is None else ctx.buffer(mesh.colors.astype("f4"))
        self.faces = mesh.faces.astype("u4")
        self.index = ctx.buffer(self.faces)
        self.vaos: Dict[int, moderngl.VertexArray] = {}
        self._centroids: Optional[np.ndarray] = None
        self._sorted_for: Optional[tuple] = None

    def sort_front_to_back(self, eye: np.ndarray) -> None:
        """Reorder the index buffer nearest triangle first, for this eye position.

        The depth test then rejects hidden fragments before they are shaded (early depth),
        which on llvmpipe saves about a third of a Phong frame. Only the order of draws
        changes, not what is visible. Done once per eye position, and only for meshes small
        enough that the sort costs less than it saves.
        """
        key = tuple(eye)
        if key == self._sorted_for or len(self.faces) > SORT_LIMIT:
            return
        if self._centroids is None:
            mesh = self.mesh_ref()
            assert mesh is not None, "sorted while drawing the mesh, so it is alive"
            self._centroids = mesh.vertices[mesh.faces].mean(axis=1).astype("f4")
        d = self._centroids - np.asarray(eye, dtype="f4")
        order = np.argsort(np.einsum("ij,ij->i", d, d), kind="stable")
        self.index.write(self.faces[order])
        self._sorted_for = key

    def vao(self, program):
        vao = self.vaos.get(id(program))
        if vao is None:
            names = set(program)  # active attributes and uniforms
            if "in_position" not in names:
                raise ShaderError("the program's vertex stage uses no `in vec3 in_position;` "
                                  "attribute: glphong feeds vertex positions through it")
            content = [(self.position, "3f", "in_position")]
            if "in_normal" in names:
                content.append((self.normal, "3f", "in_normal"))
            if self.color is not None and "in_color" in names:
                content.append((self.color, "3f", "in_color"))
            vao = self.ctx.vertex_array(program, content, index_buffer=self.index, index_element_size=4)
            self.vaos[id(program)] = vao
        return vao

    def release(self):
        for vao in self.vaos.values():
            vao.release()
        for buf in (self.position, self.normal, self.color, self.index):
            if buf is not None:
                buf.release()
        self.vaos.clear()


class _Target:
    """Where a frame is drawn (RGBA8 + 24-bit depth, multisampled when samples > 1) and the
    single-sampled framebuffer it is read back from (the same one without multisampling)."""

    def __init__(self, ctx, width: int, height: int, samples: int):
        size = (width, height)
        self.ctx = ctx
        n = samples if samples > 1 else 0  # GL: 0 is a plain buffer, 1 a one-sample multisampled one
        self.draw = ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, 4, samples=n)],
                                    depth_attachment=ctx.depth_renderbuffer(size, samples=n))
        self.read = self.draw if samples == 1 else ctx.framebuffer(
            color_attachments=[ctx.renderbuffer(size, 4)])

    def resolve(self) -> None:
        if self.read is not self.draw:
            self.ctx.copy_framebuffer(self.read, self.draw)  # averages the samples

    def release(self) -> None:
        for fbo in {id(self.draw): self.draw, id(self.read): self.read}.values():
            for attachment in (*fbo.color_attachments, fbo.depth_attachment):
                if attachment is not None:
                    attachment.release()
            fbo.release()


class GPURenderer:
    """Renders `Scene`s with the GLSL programs on one `GLContext` (CONVENTIONS 2, 4, 5)."""

    def __init__(self, gl: GLContext, shader_dirs: Sequence[Path] = (), specialize: bool = True,
                 samples: int = 1):
        self.gl = gl
        self.specialize = specialize
        self.ctx = gl.ctx
        self.search_dirs: List[Path] = [Path(d).resolve() for d in shader_dirs] + [builtin_shader_dir()]
        # (mode, lights, exponent) -> program
        self._programs: Dict[Tuple[str, int, Optional[int]], moderngl.Program] = {}
        self._meshes: Dict[int, _MeshBuffers] = {}
        self._targets: Dict[Tuple[int, int], _Target] = {}
        self._modes: Optional[List[str]] = None
        self._uniforms_of: Dict[int, Optional[Scene]] = {}  # program id -> scene last set
        self._read_buffer = bytearray()
        info = self.ctx.info
        self.max_size = min(int(info.get("GL_MAX_RENDERBUFFER_SIZE") or 16384),
                            *[int(x) for x in (info.get("GL_MAX_VIEWPORT_DIMS") or (16384, 16384))])
        self.max_lights = max(1, (int(info.get("GL_MAX_FRAGMENT_UNIFORM_COMPONENTS") or 1024) - 64) // 8)
        max_samples = int(info.get("GL_MAX_SAMPLES") or 1)
        if samples > max_samples or not self._samples_supported(samples):
            valid = [n for n in range(1, max_samples + 1) if self._samples_supported(n)]
            raise InvalidValueError(f"samples: expected one of {', '.join(map(str, valid))} (what this "
                                    f"GL context allows), got {samples}")
        self.samples = samples

    def _samples_supported(self, samples: int) -> bool:
        """Whether this context makes multisampled colour and depth buffers of `samples`."""
        if samples == 1:
            return True
        import moderngl

        with self.gl.current():
            try:
                buffers = [self.ctx.renderbuffer((1, 1), 4, samples=samples),
                           self.ctx.depth_renderbuffer((1, 1), samples=samples)]
            except moderngl.Error:
                return False
            for buf in buffers:
                buf.release()
        return True

    # -- resources -----------------------------------------------------------------------------

    def modes(self) -> List[str]:
        """Shading modes in the shader folders (looked up once, and again after a reload)."""
        if self._modes is None:
            self._modes = available_modes(self.search_dirs)
        return self._modes

    def program(self, shading: str, num_lights: int, shininess: Optional[float] = None):
        """The compiled program of `shading` for `num_lights` lights, specialised for
        `shininess` where that is a small whole number (compiled on first use)."""
        with self.gl.current():
            self.gl.require_bound()
            return self._program(shading, num_lights, shininess)

    def _program(self, shading: str, num_lights: int, shininess: Optional[float]):  # bound
        key = _program_key(shading, num_lights, shininess)
        prog = self._programs.get(key)
        if prog is None:
            stages = find_program(shading, self.search_dirs)
            defines = {"NUM_LIGHTS": num_lights}
            if key[2] is not None:
                defines["SHININESS"] = key[2]
            prog = compile_program(self.ctx, stages, self.search_dirs, defines)
            self._programs[key] = prog
        return prog

    def program_uniforms(self, shading: str, num_lights: int) -> Dict[str, dict]:
        import moderngl

        prog = self.program(shading, num_lights)  # the general program: every uniform in use
        out = {}
        for name in prog:
            member = prog[name]
            if isinstance(member, moderngl.Uniform):
                gl_type = member.gl_type  # type: ignore[attr-defined]  # missing from moderngl's stubs
                out[name] = {"type": _GL_TYPE_NAMES.get(gl_type, hex(gl_type)),
                             "array_length": member.array_length}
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
        self._modes = None

    def _mesh_buffers(self, mesh: Mesh) -> _MeshBuffers:
        buffers = self._meshes.pop(id(mesh), None)
        if buffers is not None and buffers.mesh_ref() is not mesh:  # id reused by a new mesh
            buffers.release()
            buffers = None
        for key in [k for k, b in self._meshes.items() if b.mesh_ref() is None]:
            self._meshes.pop(key).release()
        if buffers is None:
            buffers = _MeshBuffers(self.ctx, mesh)
        self._meshes[id(mesh)] = buffers  # most recently used last
        while len(self._meshes) > MESH_CACHE_SIZE:
            self._meshes.pop(next(iter(self._meshes))).release()
        return buffers

    def _readback(self, size: int) -> bytearray:
        """A reused buffer for the pixels read back (one allocation per image size)."""
        if len(self._read_buffer) != size:
            self._read_buffer = bytearray(size)
        return self._read_buffer

    def _target(self, width: int, height: int) -> "_Target":
        key = (width, height)
        target = self._targets.pop(key, None)
        if target is None:
            target = _Target(self.ctx, width, height, self.samples)
        self._targets[key] = target  # most recently used last
        while len(self._targets) > TARGET_CACHE_SIZE:
            self._targets.pop(next(iter(self._targets))).release()
        return target

    def object_count(self) -> Dict[str, int]:
        """GPU objects held now (for leak checks)."""
        return {"programs": len(self._programs), "meshes": len(self._meshes),
                "vertex_arrays": sum(len(b.vaos) for b in self._meshes.values()),
                "framebuffers": len(self._targets)}

    # -- a frame -------------------------------------------------------------------------------

    def check_size(self, width: int, height: int) -> None:
        for name, value in (("width", width), ("height", height)):
            if value > self.max_size:
                raise InvalidValueError(f"{name}: expected at most {self.max_size} pixels (this GL "
                                        f"context's limit), got {value}")

    def render(self, scene: Scene, shading: str = "phong", uniforms: Optional[dict] = None,
               dtype=np.float32) -> np.ndarray:
        """Render `scene`; (height, width, 3) float32 in [0, 1] (or uint8, as read), row 0 at
        the top."""
        cam = scene.camera
        self.check_size(cam.width, cam.height)
        if len(scene.lights) > self.max_lights:
            raise InvalidValueError(f"lights: expected at most {self.max_lights} lights for this GL "
                                    f"context, got {len(scene.lights)}")
        with self.gl.current():
            self.gl.require_bound()
            prog = self._program(shading, len(scene.lights),
                                 scene.material.shininess if self.specialize else None)
            buffers = self._mesh_buffers(scene.mesh)
            target = self._target(cam.width, cam.height)
            self._set_uniforms(prog, scene, uniforms)
            vao = buffers.vao(prog)
            buffers.sort_front_to_back(np.asarray(scene.camera.eye))
            target.draw.use()
            bg = scene.background
            target.draw.clear(float(bg[0]), float(bg[1]), float(bg[2]), 1.0, depth=1.0)
            self.ctx.enable_only(self.ctx.DEPTH_TEST)
            self.ctx.depth_func = "<"
            vao.render()
            data = self._readback(cam.width * cam.height * 3)
            target.resolve()
            target.read.read_into(data, components=3, alignment=1)
            error = self.ctx.error
        if error != "GL_NO_ERROR":
            raise GlphongError(f"OpenGL reported {error} while rendering with {shading!r}")
        # RGB8 read by the driver, then one contiguous multiply (a strided RGBA slice would
        # cost 5x more in NumPy than the driver's packing does).
        image = np.frombuffer(data, dtype=np.uint8).reshape(cam.height, cam.width, 3)[::-1]
        if dtype == np.uint8:
            out = image.copy()
        else:
            out = np.multiply(image, np.float32(1 / 255), dtype=np.float32)
        return out

    def _set_uniforms(self, prog, scene: Scene, extra: Optional[dict]) -> None:
        # A program keeps its uniforms between frames, and a Scene never changes: the same
        # scene drawn again with the same program needs no uniform set at all.
        if not extra and self._uniforms_of.get(id(prog)) is scene:
            return
        self._uniforms_of[id(prog)] = None if extra else scene
        mat = scene.material
        values = {
            "u_mvp": scene.mvp().T.astype("f4").tobytes(),
            "u_eye": scene.camera.eye,
            "u_ambient": scene.ambient,
            "u_ka": mat.ka, "u_kd": mat.kd, "u_ks": mat.ks, "u_shininess": mat.shininess,
            "u_has_colors": scene.mesh.colors is not None,
            "u_base_color": mat.color,
        }
        if scene.lights:
            values["u_light_pos"] = np.array([l.position for l in scene.lights], "f4").tobytes()
            values["u_light_intensity"] = np.array([l.intensity for l in scene.lights], "f4").tobytes()
        if extra:
            taken = sorted(set(extra) & set(values) | ({"u_light_pos", "u_light_intensity"} & set(extra)))
            if taken:
                raise InvalidValueError(f"uniforms: {', '.join(map(repr, taken))} are set from the scene "
                                        f"by glphong; change the scene instead")
            # The caller's values: moderngl packs them for each uniform's own type.
            values.update({k: tuple(np.ravel(v).tolist()) if isinstance(v, (np.ndarray, list)) else v
                           for k, v in extra.items()})
        for name, value in values.items():
            try:
                member = prog[name]
            except KeyError:  # optimised away, or not used by this mode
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
                    kind = _GL_TYPE_NAMES.get(getattr(member, "gl_type", -1), "its type")
                    raise InvalidValueError(f"uniforms[{name!r}]: expected a value for a {kind} "
                                            f"uniform, got {value!r} ({exc})") from None

    def release(self) -> None:
        try:
            with self.gl.current():
                for buffers in self._meshes.values():
                    buffers.release()
                for prog in self._programs.values():
                    prog.release()
                for target in self._targets.values():
                    target.release()
        finally:
            self._meshes.clear()
            self._programs.clear()
            self._uniforms_of.clear()
            self._targets.clear()
            self.gl.release()
