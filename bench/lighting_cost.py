"""How much of the gap between the Phong frame and the unlit floor the lighting needs.

    python bench/lighting_cost.py [--scene PATH] [--frames 30]

Draws the course scene with variants of shaders/lighting.glsl (through Renderer(shader_dir=))
in one run, interleaved: the real formula (light count and whole-number exponent compiled in);
pow for the exponent instead; pow without its n == 0 guard; no specular term; the light count
as a uniform instead of a compile-time constant; ambient only (no light loop). The unlit
pass-through floor is printed beside them.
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


def variants(source: str) -> dict:
    assert SPECULAR in source and "#ifdef SHININESS" in source, (
        "lighting.glsl changed: update bench/lighting_cost.py"
    )
    return {
        "formula (as shipped)": source,
        "pow always (exponent not specialised)": source.replace("#ifdef SHININESS", "#ifdef SHININESS_OFF"),
        "pow without the n == 0 guard": source.replace("#ifdef SHININESS", "#ifdef SHININESS_OFF").replace(
            "u_shininess == 0.0 ? 1.0 : pow(x, u_shininess)", "pow(x, u_shininess)"
        ),
        "no specular term": source.replace(SPECULAR, "specular = 0.0;"),
        "light count as uniform": source.replace(
            "uniform vec3 u_eye;", "uniform vec3 u_eye;\nuniform int u_count;"
        ).replace("i < NUM_LIGHTS;", "i < u_count;"),
        "ambient only (no loop)": source.replace(
            "for (int i = 0; i < NUM_LIGHTS; ++i)", "for (int i = 0; i < 0; ++i)"
        ),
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
        print(f"  {'unlit floor':<40} {floor['unlit_floor']:7.2f} ms")
        for r in renderers.values():
            r.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
