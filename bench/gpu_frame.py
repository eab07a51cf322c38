"""GPU steady frame time against the fixed floor, measured in one run.

    python bench/gpu_frame.py [--scene PATH] [--size 512x512] [--frames 30] [--backend egl]

- glphong: Renderer.render(scene) -> (H, W, 3) float32, median of N frames.
- floor: the bare moderngl frame of bench/floor.py (one Phong program written once, the light
  count a constant, triangles nearest first, the projection flipped, read straight into
  float32) at the same camera: fixed code, so it does not grow with glphong's programs
  (docs/conventions.md section 16).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from floor import BareFrame  # noqa: E402

import glphong  # noqa: E402

from scenes import course_or_generated  # noqa: E402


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
    """Figures for `scene`: glphong's frame and the bare floor's, interleaved over `rounds` so
    that machine noise hits both alike (the best round's median of each)."""
    renderer = glphong.Renderer(backend, device_index=device_index)
    renderer.render(scene, shading)  # compile, upload
    floor = BareFrame(scene, backend=backend)
    runs: dict = {"glphong": [], "floor": []}
    for _ in range(rounds):
        runs["glphong"].append(median_ms(lambda: renderer.render(scene, shading), frames))
        runs["floor"].append(median_ms(floor.frame, frames))
    out = {k: min(r["median_ms"] for r in v) for k, v in runs.items()}
    out["ratio_to_floor"] = out["glphong"] / out["floor"]
    out["renderer"] = renderer.info["renderer"]
    out["backend"] = renderer.backend
    floor.release()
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
    ratio = fig["ratio_to_floor"]
    print(f"  bare floor (bench/floor.py)  {fig['floor']:8.2f} ms   glphong/floor = {ratio:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
