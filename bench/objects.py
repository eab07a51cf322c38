"""Scenes of several objects against one mesh of the same triangles, instancing, textures.

    python bench/objects.py [--frames 20] [--backend egl]

Rows (GPU steady frame, median, read back to NumPy; each pair alternating frame by frame):
- 100 objects x 1,000 triangles (100 meshes) vs one mesh of the same 100,000 triangles
  (target: at most 1.3x);
- 10,000 placements of one 100-triangle mesh vs the concatenated 1M-triangle mesh (target: at
  most 2x: one instanced draw);
- the course scene with a 512x512 texture vs untextured (target: at most 1.15x);
- the course scene with every channel (outputs=CHANNELS) vs colour alone (target: at most 1.3x).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import glphong  # noqa: E402

import scenes  # noqa: E402


def pair_ms(
    a: glphong.Scene, b: glphong.Scene, frames: int, backend: str, shading: str = "phong", outputs_a=None
) -> dict:
    """Steady frames of `a` (with `outputs_a`) and `b` on one renderer, alternating frame by
    frame (so that load on a shared machine hits both alike): median wall time of each, and
    median process CPU time (every thread of llvmpipe counted), which noise disturbs less."""
    import statistics
    import time

    with glphong.Renderer(backend) as r:
        for _ in range(3):
            r.render(a, shading, outputs=outputs_a)
            r.render(b, shading)
        wall: dict = {"a": [], "b": []}
        cpu: dict = {"a": [], "b": []}
        for _ in range(frames):
            for key, scene, outputs in (("a", a, outputs_a), ("b", b, None)):
                t, c = time.perf_counter(), time.process_time()
                r.render(scene, shading, outputs=outputs)
                wall[key].append((time.perf_counter() - t) * 1000)
                cpu[key].append((time.process_time() - c) * 1000)
    out = {
        "a_ms": statistics.median(wall["a"]),
        "b_ms": statistics.median(wall["b"]),
        "a_cpu_ms": statistics.median(cpu["a"]),
        "b_cpu_ms": statistics.median(cpu["b"]),
    }
    out["ratio"] = out["a_ms"] / out["b_ms"]
    out["cpu_ratio"] = out["a_cpu_ms"] / out["b_cpu_ms"]
    return out


def measure(frames: int = 40, backend: str = "egl") -> dict:
    results = {}
    objs, union = scenes.objects_and_their_union(100, 1000, distinct_meshes=True)
    results["objects_100x1000"] = {
        **pair_ms(objs, union, frames, backend),
        "target": 1.3,
        "what": "100 objects x 1,000 triangles vs one 100,000-triangle mesh",
    }
    inst, union = scenes.objects_and_their_union(10_000, 100, distinct_meshes=False)
    results["placements_10000x100"] = {
        **pair_ms(inst, union, max(3, frames // 4), backend),
        "target": 2.0,
        "what": "10,000 placements of a 100-triangle mesh vs the 1M-triangle mesh",
    }
    course, _ = scenes.course_or_generated()
    results["course_textured"] = {
        **pair_ms(scenes.textured(course), course, frames, backend),
        "target": 1.15,
        "what": "course scene with a 512x512 texture vs untextured",
    }
    results["course_all_channels"] = {
        **pair_ms(course, course, frames, backend, outputs_a=tuple(glphong.CHANNELS)),
        "target": 1.3,
        "what": "course scene, every channel (colour, alpha, depth, normal, id) vs colour",
    }
    return results


def print_rows(results: dict) -> None:
    for fig in results.values():
        print(
            f"  {fig['what']:<72} {fig['a_ms']:7.2f} ms vs {fig['b_ms']:7.2f} ms   "
            f"ratio {fig['ratio']:.2f} (CPU time {fig['cpu_ratio']:.2f}; target <= {fig['target']})"
        )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--backend", default="egl")
    args = p.parse_args(argv)
    print_rows(measure(args.frames, args.backend))
    return 0


if __name__ == "__main__":
    sys.exit(main())
