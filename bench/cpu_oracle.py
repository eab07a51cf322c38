"""CPU oracle frame time and memory (a script that prints figures, not a timed test).

    python bench/cpu_oracle.py [--scene PATH] [--size 512x512] [--frames 10] [--no-million]

1. The course scene (../shared/data/h3.npy; a generated 10k-triangle stand-in when absent)
   at 512x512 on the CPU: median frame time per shading mode. Target: at most 1.0 s a
   frame on a 2-core machine, aim 0.3 s.
2. 1920x1080 of a ~1M-triangle mesh (bench/scenes.million_triangles), in a fresh process:
   frame time, peak resident memory of that process (getrusage maxrss, everything included:
   Python, NumPy, the mesh) and the render's own peak allocation (tracemalloc, a second
   frame). Requirement: under 2 GB.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from glphong.cpu import render_cpu  # noqa: E402

from scenes import course_or_generated, million_triangles  # noqa: E402


def frame_times(scene, shading: str, frames: int) -> list:
    render_cpu(scene, shading)  # warm-up: vertex normals, caches
    times = []
    for _ in range(frames):
        start = time.perf_counter()
        render_cpu(scene, shading)
        times.append(time.perf_counter() - start)
    return times


def million_child(width: int, height: int) -> None:
    """Runs in its own process so that maxrss is this frame's alone."""
    import tracemalloc

    scene = million_triangles(width, height)
    _ = scene.mesh.normals  # built once with the mesh, as any renderer needs them
    base_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    image = render_cpu(scene, "phong")
    seconds = time.perf_counter() - start
    peak_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    tracemalloc.start()
    render_cpu(scene, "phong")
    _, traced = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(
        json.dumps(
            {
                "triangles": len(scene.mesh.faces),
                "vertices": len(scene.mesh.vertices),
                "seconds": seconds,
                "maxrss_mb": peak_rss,
                "before_render_rss_mb": base_rss,
                "render_peak_alloc_mb": traced / 2**20,
                "covered": float((image != image[0, 0]).any(axis=2).mean()),
            }
        )
    )


def run_million_child(width: int, height: int) -> dict:
    """`million_child` in a fresh process; its figures as a dict."""
    done = subprocess.run(
        [sys.executable, __file__, "--million-child", "--million-size", f"{width}x{height}"],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise RuntimeError(done.stderr)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", help="a scene file instead of the course scene")
    p.add_argument("--size", default="512x512", help="image size for the course scene (WxH)")
    p.add_argument("--frames", type=int, default=10)
    p.add_argument("--no-million", action="store_true", help="skip the 1M-triangle 1080p frame")
    p.add_argument("--million-size", default="1920x1080")
    p.add_argument("--million-child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    mw, mh = (int(x) for x in args.million_size.lower().split("x"))
    if args.million_child:
        million_child(mw, mh)
        return 0

    scene, name = course_or_generated(args.scene, args.size)
    cam = scene.camera
    print(
        f"CPU oracle, {name}: {len(scene.mesh.faces)} triangles, {cam.width}x{cam.height}, "
        f"{len(scene.lights)} lights, median of {args.frames} frames"
    )
    for shading in ("phong", "gouraud", "flat"):
        t = frame_times(scene, shading, args.frames)
        print(
            f"  {shading:8s} median {statistics.median(t) * 1000:7.1f} ms   "
            f"min {min(t) * 1000:7.1f} ms   max {max(t) * 1000:7.1f} ms"
        )

    if not args.no_million:
        try:
            m = run_million_child(mw, mh)
        except RuntimeError as exc:
            print(exc, file=sys.stderr)
            return 1
        print(
            f"CPU oracle, {m['triangles']:,} triangles ({m['vertices']:,} vertices) at "
            f"{mw}x{mh}, phong, {100 * m['covered']:.0f}% of pixels covered:"
        )
        print(f"  frame {m['seconds']:.2f} s")
        print(
            f"  peak resident memory {m['maxrss_mb']:.0f} MB (process, all included; "
            f"{m['before_render_rss_mb']:.0f} MB before the frame)"
        )
        print(f"  peak allocated by the frame {m['render_peak_alloc_mb']:.0f} MB (tracemalloc)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
