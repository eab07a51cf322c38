"""GPU steady frame time against two floors, measured in one run on one context.

    python bench/gpu_frame.py [--scene PATH] [--size 512x512] [--frames 30] [--backend egl]

- glphong: Renderer.render(scene) -> (H, W, 3) float32, median of N frames.
- same-program floor: bare moderngl drawing the same buffers with the same compiled GLSL
  program (uniforms set once), reading back the same RGB8 bytes: what glphong's own
  overhead is measured against.
- unlit floor: a pass-through program (position in, colour out) on the same buffers: what
  rasterising and reading back cost without lighting.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import glphong  # noqa: E402

from scenes import course_or_generated  # noqa: E402

UNLIT_VERT = """#version 330 core
in vec3 in_position;
in vec3 in_color;
uniform mat4 u_mvp;
out vec3 v_color;
void main() { v_color = in_color; gl_Position = u_mvp * vec4(in_position, 1.0); }
"""
UNLIT_FRAG = """#version 330 core
in vec3 v_color;
out vec4 f_color;
void main() { f_color = vec4(v_color, 1.0); }
"""


def median_ms(fn, frames: int, warmup: int = 3) -> dict:
    """Median (and p10, p90) wall time of `fn()` in ms over `frames` calls after `warmup`."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1000)
    times.sort()
    return {
        "median_ms": statistics.median(times),
        "p10_ms": times[len(times) // 10],
        "p90_ms": times[(9 * len(times)) // 10],
    }


def measure(
    scene: glphong.Scene,
    shading: str = "phong",
    frames: int = 30,
    backend: str = "egl",
    device_index=None,
    rounds: int = 3,
) -> dict:
    """Figures for `scene`: glphong's frame and both floors, interleaved over `rounds` so that
    machine noise hits all three alike."""
    renderer = glphong.Renderer(backend, device_index=device_index)
    gpu = renderer._gpu
    renderer.render(scene, shading)  # compile, upload
    cam = scene.camera
    ctx = gpu.ctx
    with gpu.gl.current():
        fbo = gpu._target(cam.width, cam.height).draw  # glphong draws with samples=1 here
        plan = gpu._plan(scene)  # the uniforms are set: glphong just drew this scene
        prog, buffers, _ = gpu._group_program(plan, plan.groups[0], shading, False)  # glphong's own
        vao = buffers.vao(prog)
        gpu._bind_instances(vao, gpu._uniform_members(prog), plan.groups[0].first)
        unlit = ctx.program(vertex_shader=UNLIT_VERT, fragment_shader=UNLIT_FRAG)
        unlit["u_mvp"].write((plan.view_projection @ plan.model[0]).T.astype("f4").tobytes())
        content = [(buffers.position, "3f", "in_position")]
        if buffers.color is not None:
            content.append((buffers.color, "3f", "in_color"))
        unlit_vao = ctx.vertex_array(unlit, content, index_buffer=buffers.index, index_element_size=4)

    def floor(v):
        def draw():
            with gpu.gl.current():
                fbo.use()
                fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
                ctx.enable_only(ctx.DEPTH_TEST)
                v.render(instances=1)
                return fbo.read(components=3, alignment=1)  # the same readback as glphong's

        return draw

    runs = {"glphong": [], "same_program_floor": [], "unlit_floor": []}
    for _ in range(rounds):
        runs["glphong"].append(median_ms(lambda: renderer.render(scene, shading), frames))
        runs["same_program_floor"].append(median_ms(floor(vao), frames))
        runs["unlit_floor"].append(median_ms(floor(unlit_vao), frames))
    out = {k: min(r["median_ms"] for r in v) for k, v in runs.items()}
    out["ratio_to_same_program_floor"] = out["glphong"] / out["same_program_floor"]
    out["ratio_to_unlit_floor"] = out["glphong"] / out["unlit_floor"]
    out["renderer"] = renderer.info["renderer"]
    out["backend"] = renderer.backend
    with gpu.gl.current():
        unlit_vao.release()
        unlit.release()
    renderer.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", help="scene or mesh file (default: the course scene, else a generated one)")
    p.add_argument("--size", default=None, help="WxH (default: the scene's)")
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--backend", default="egl")
    p.add_argument("--device-index", type=int, default=None)
    p.add_argument("--shading", default="phong")
    p.add_argument("--json", help="also write the figures here")
    args = p.parse_args(argv)
    scene, name = course_or_generated(args.scene, args.size)
    fig = measure(scene, args.shading, args.frames, args.backend, args.device_index)
    print(
        f"scene: {name}, {len(scene.mesh.faces)} triangles, {scene.camera.width}x{scene.camera.height}, "
        f"{len(scene.lights)} lights, {args.shading}, {fig['backend']} ({fig['renderer']})"
    )
    print(f"  glphong Renderer.render      {fig['glphong']:8.2f} ms")
    print(
        f"  same-program floor (bare)    {fig['same_program_floor']:8.2f} ms   glphong/floor = "
        f"{fig['ratio_to_same_program_floor']:.3f}"
    )
    print(
        f"  unlit pass-through floor     {fig['unlit_floor']:8.2f} ms   glphong/unlit = "
        f"{fig['ratio_to_unlit_floor']:.3f}"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
