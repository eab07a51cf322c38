"""The measured floor of a colour frame: a bare moderngl frame, written once by hand.

    python bench/floor.py [--frames 30]      # the floor alone, on the course scene

docs/conventions.md section 16: glphong's default frame (one mesh, point lights, Phong, read
back as float32) costs at most 1.1x this frame, and a camera move alone at most 1.15x. It is
fixed code on purpose: it does not use glphong's programs, uniforms, buffers or framebuffers
(only the scene's arrays and its camera matrices), so it does not grow when glphong does, and
the same file measures every release of glphong. What it does, and nothing else:

- one Phong program (the formula of docs/conventions.md section 1: colour times ambient plus
  diffuse plus specular, the highlight only where N.L > 0), the light count a compile-time
  constant, the exponent a uniform, world positions in float32;
- the triangles drawn nearest first (sorted once per camera, before timing: a fixed order per
  view), depth test on, nothing culled;
- the projection flipped upside down, so that GL's first row is the picture's top row;
- the pixels read straight into a float32 (H, W, 3) array (kept and reused, as glphong's
  frames are once dropped), with no NumPy pass over them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

VERTEX = """#version 330 core
in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
uniform mat4 u_mvp;
out vec3 v_position;
out vec3 v_normal;
out vec3 v_color;
void main() {
    v_position = in_position;
    v_normal = in_normal;
    v_color = in_color;
    gl_Position = u_mvp * vec4(in_position, 1.0);
}
"""

FRAGMENT = """#version 330 core
#define NUM_LIGHTS %d
in vec3 v_position;
in vec3 v_normal;
in vec3 v_color;
uniform vec3 u_eye;
uniform vec3 u_light_pos[NUM_LIGHTS];
uniform vec3 u_light_intensity[NUM_LIGHTS];
uniform vec3 u_ambient;
uniform float u_ka;
uniform float u_kd;
uniform float u_ks;
uniform float u_shininess;
out vec4 f_color;
void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(u_eye - v_position);
    vec3 total = u_ka * u_ambient;
    for (int i = 0; i < NUM_LIGHTS; ++i) {
        vec3 l = normalize(u_light_pos[i] - v_position);
        float n_dot_l = dot(n, l);
        float specular = 0.0;
        if (n_dot_l > 0.0) {
            specular = u_ks * pow(max(dot(2.0 * n_dot_l * n - l, v), 0.0), u_shininess);
        }
        total += (u_kd * max(n_dot_l, 0.0) + specular) * u_light_intensity[i];
    }
    f_color = vec4(clamp(v_color * total, 0.0, 1.0), 1.0);
}
"""

#: Row 0 of the picture comes back first: y is flipped in clip space.
FLIP_Y = np.diag([1.0, -1.0, 1.0, 1.0])


class BareFrame:
    """The floor for `scene` (one mesh, point lights in world space, a perspective camera) at
    each of `cameras` (default: the scene's own): ``frame(k)`` draws camera k's view and
    returns the (H, W, 3) float32 picture, row 0 on top. Everything but the draw and the
    read-back (compiling, uploading, sorting, the matrices) happens in the constructor."""

    def __init__(self, scene, cameras: Sequence | None = None, backend: str = "egl"):
        import dataclasses

        import moderngl

        self.ctx = ctx = moderngl.create_standalone_context(backend=backend)
        mesh, material = scene.mesh, scene.material
        cameras = list(cameras) if cameras is not None else [scene.camera]
        width, height = cameras[0].width, cameras[0].height
        positions = np.asarray(mesh.vertices, "f4")
        colors = (
            np.broadcast_to(np.asarray(material.color, "f4"), positions.shape)
            if mesh.colors is None
            else np.asarray(mesh.colors, "f4")
        )
        faces = np.asarray(mesh.faces, "u4")
        centroids = np.asarray(mesh.vertices)[np.asarray(mesh.faces)].mean(axis=1)
        lights = [light for light in scene.lights]
        with ctx:
            self.prog = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT % len(lights))
            vbo = [
                (ctx.buffer(positions), "3f", "in_position"),
                (ctx.buffer(np.asarray(mesh.normals, "f4")), "3f", "in_normal"),
                (ctx.buffer(np.ascontiguousarray(colors)), "3f", "in_color"),
            ]
            self.views = []
            for cam in cameras:
                near, far = dataclasses.replace(scene, camera=cam).clip_range()
                mvp = FLIP_Y @ cam.projection_matrix(near, far) @ cam.view_matrix()
                eye = np.asarray(cam.eye, dtype=np.float64)
                order = np.argsort(np.einsum("ij,ij->i", centroids - eye, centroids - eye), kind="stable")
                index = ctx.buffer(faces[order])
                vao = ctx.vertex_array(self.prog, vbo, index_buffer=index, index_element_size=4)
                self.views.append((vao, mvp.T.astype("f4").tobytes(), eye.astype("f4").tobytes()))
            p = self.prog
            p["u_light_pos"].write(np.array([lt.position for lt in lights], "f4").tobytes())
            p["u_light_intensity"].write(np.array([lt.intensity for lt in lights], "f4").tobytes())
            p["u_ambient"].value = tuple(float(x) for x in scene.ambient)
            p["u_ka"].value, p["u_kd"].value = float(material.ka), float(material.kd)
            p["u_ks"].value, p["u_shininess"].value = float(material.ks), float(material.shininess)
            self.fbo = ctx.framebuffer(
                color_attachments=[ctx.renderbuffer((width, height), 4)],
                depth_attachment=ctx.depth_renderbuffer((width, height)),
            )
        self.background = tuple(float(x) for x in scene.background)
        self.image = np.empty((height, width, 3), np.float32)

    def frame(self, k: int = 0) -> np.ndarray:
        vao, mvp, eye = self.views[k]
        with self.ctx:
            self.fbo.use()
            self.fbo.clear(*self.background, 1.0, depth=1.0)
            self.ctx.enable_only(self.ctx.DEPTH_TEST)
            self.prog["u_mvp"].write(mvp)
            self.prog["u_eye"].write(eye)
            vao.render()
            self.fbo.read_into(self.image, components=3, dtype="f4", alignment=1)
        return self.image

    def release(self) -> None:
        self.ctx.release()


def main(argv=None) -> int:
    import time
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from scenes import course_or_generated

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=30)
    args = p.parse_args(argv)
    scene, name = course_or_generated()
    floor = BareFrame(scene)
    floor.frame()
    times = []
    for _ in range(args.frames):
        t = time.perf_counter()
        floor.frame()
        times.append((time.perf_counter() - t) * 1000)
    print(f"{name}: bare frame {sorted(times)[len(times) // 2]:.2f} ms (median of {args.frames})")
    floor.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
