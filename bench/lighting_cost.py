"""What the parts of the lighting cost in the Phong frame, beside the bare floor.

    python bench/lighting_cost.py [--scene PATH] [--frames 30]

Draws the course scene with variants of shaders/lighting.glsl (through Renderer(shader_dir=))
in one run, interleaved: the real formula (the light count compiled in, the exponent a
uniform); the power written out for n = 1 (the course's exponent, what a program per exponent
would give); pow without its n == 0 guard; no specular term; the light count as a uniform
instead of a compile-time constant; ambient only (no light loop). The bare floor
(bench/floor.py) is printed beside them.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import glphong  # noqa: E402
from glphong.gpu.programs import builtin_shader_dir  # noqa: E402

from scenes import course_or_generated  # noqa: E402

SPECULAR = "specular = u_ks * phong_power(max(dot(r, v), 0.0));"


POWER = "u_shininess == 0.0 ? 1.0 : pow(x, u_shininess)"
POINT_LOOP = "for (int i = 0; i < NUM_POINT_LIGHTS; ++i)"


def variants(source: str) -> dict:
    assert SPECULAR in source and POWER in source and POINT_LOOP in source, (
        "lighting.glsl changed: update bench/lighting_cost.py"
    )
    return {
        "formula (as shipped)": source,
        "the power written out for n = 1": source.replace(POWER, "x"),
        "pow without the n == 0 guard": source.replace(POWER, "pow(x, u_shininess)"),
        "no specular term": source.replace(SPECULAR, "specular = 0.0;"),
        "light count as uniform": source.replace(
            "uniform vec3 u_eye;", "uniform vec3 u_eye;\nuniform int u_count;"
        ).replace("i < NUM_POINT_LIGHTS;", "i < u_count;"),
        "ambient only (no loop)": source.replace(POINT_LOOP, "for (int i = 0; i < 0; ++i)"),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene")
    p.add_argument("--frames", type=int, default=30)
    args = p.parse_args(argv)
    scene, name = course_or_generated(args.scene)
    source = (builtin_shader_dir() / "lighting.glsl").read_text()
    with tempfile.TemporaryDirectory() as tmp:
        renderers = {}
        for label, text in variants(source).items():
            folder = Path(tmp) / str(len(renderers))
            folder.mkdir()
            (folder / "lighting.glsl").write_text(text)
            r = glphong.Renderer("egl", shader_dir=folder)
            r.render(scene, uniforms={"u_count": len(scene.lights)})
            renderers[label] = r
        times = {label: [] for label in renderers}
        for _ in range(3):
            for label, r in renderers.items():
                for _ in range(args.frames):
                    t = time.perf_counter()
                    r.render(scene, uniforms={"u_count": len(scene.lights)})
                    times[label].append((time.perf_counter() - t) * 1000)
        import gpu_frame

        floor = gpu_frame.measure(scene, frames=args.frames)
        print(
            f"scene: {name}, {len(scene.mesh.faces)} triangles, {scene.camera.width}x{scene.camera.height}, "
            f"{len(scene.lights)} lights, phong"
        )
        for label, ts in times.items():
            print(f"  {label:<40} {statistics.median(ts):7.2f} ms")
        print(f"  {'bare floor (bench/floor.py)':<40} {floor['floor']:7.2f} ms")
        for r in renderers.values():
            r.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
