"""The hot path against the fixed floor (bench/floor.py), in one process.

    python bench/hotpath.py [--rounds 7] [--frames 40] [--json out.json]

Any build of glphong can be measured with this same file (the floor does not change with it):
``cd /tmp/rel1 && PYTHONPATH=/tmp/rel1 python /path/to/bench/hotpath.py`` measures the first
release. Rows, on the course scene (../shared/data/h3.npy, else a generated stand-in), 512 x
512, its 3 point lights, Phong, read back as float32:

- default frame: ``Renderer.render(scene)`` of one Scene again and again, against the bare
  frame at the same camera (target: at most 1.1x);
- orbit frame: a new Scene per camera (``dataclasses.replace(scene, camera=c)``), 240 views on
  a circle around the target (1.5 degrees apart, as a batch turntable), against the bare frame
  at the same views (target: at most 1.15x);
- 100 objects: the orbit frame of 100 objects x 1,000 triangles against its still-camera frame
  (target: at most 1.3x; builds with scenes of several objects only).

Each row is timed in blocks of `frames` frames, the rows' blocks alternating, `rounds` times;
a row's figure is its best block (the least disturbed by other load on the machine).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from floor import BareFrame  # noqa: E402

import glphong  # noqa: E402

import scenes  # noqa: E402

VIEWS = 240


def orbit(camera, views: int = VIEWS) -> list:
    """`views` cameras on the circle around `camera.target` through `camera.eye`, about the
    camera's up axis."""
    import numpy as np

    eye, target = np.asarray(camera.eye, float), np.asarray(camera.target, float)
    up = np.asarray(camera.up, float)
    up = up / np.linalg.norm(up)
    rel = eye - target
    along = np.dot(rel, up) * up
    radial = rel - along
    side = np.cross(up, radial)
    out = []
    for k in range(views):
        a = 2 * math.pi * k / views
        e = target + along + math.cos(a) * radial + math.sin(a) * side
        out.append(dataclasses.replace(camera, eye=e))
    return out


class Row:
    """A block of frames: `step(i)` draws frame i; the best block's wall time per frame (ms)
    and, separately, its best process CPU time per frame (every llvmpipe thread counted: what
    other load on a shared machine disturbs least)."""

    def __init__(self, name, step):
        self.name, self.step, self.i = name, step, 0
        self.best, self.best_cpu = math.inf, math.inf

    def block(self, frames: int) -> None:
        t, c = time.perf_counter(), time.process_time()
        for _ in range(frames):
            self.step(self.i)
            self.i += 1
        self.best = min(self.best, (time.perf_counter() - t) / frames * 1000)
        self.best_cpu = min(self.best_cpu, (time.process_time() - c) / frames * 1000)


def time_rows(rows: list, rounds: int, frames: int) -> dict:
    """Each row warmed (three frames: compile, upload), then `rounds` rounds of one block of
    `frames` frames per row, the rows alternating; {name: best block's ms per frame}."""
    for row in rows:
        for _ in range(3):
            row.step(0)
    for _ in range(rounds):
        for row in rows:
            row.block(frames)
    return {row.name: row.best for row in rows}


def measure(rounds: int = 7, frames: int = 40) -> dict:
    course, name = scenes.course_or_generated()
    cams = orbit(course.camera)
    floor = BareFrame(course, [course.camera, *cams])
    renderer = glphong.Renderer("egl")
    rows = [
        Row("floor", lambda i: floor.frame(0)),
        Row("default", lambda i: renderer.render(course)),
        Row("floor_orbit", lambda i: floor.frame(1 + i % VIEWS)),
        # A new Scene each frame, made as a turntable makes it (the replace is timed too).
        Row("orbit", lambda i: renderer.render(dataclasses.replace(course, camera=cams[i % VIEWS]))),
    ]
    try:
        objs, _ = scenes.objects_and_their_union(100, 1000, distinct_meshes=True)
    except (AttributeError, ImportError):  # a build without scenes of several objects
        objs = None
    if objs is not None:
        obj_cams = orbit(objs.camera)
        rows += [
            Row("objects_still", lambda i: renderer.render(objs)),
            Row(
                "objects_orbit",
                lambda i: renderer.render(dataclasses.replace(objs, camera=obj_cams[i % VIEWS])),
            ),
        ]
    best = time_rows(rows, rounds, frames)
    out = {
        "scene": name,
        "glphong": str(Path(glphong.__file__).resolve().parent),
        "renderer": renderer.info["renderer"],
        "ms": best,
        "default_vs_floor": best["default"] / best["floor"],
        "orbit_vs_floor": best["orbit"] / best["floor"],
        "orbit_vs_floor_orbit": best["orbit"] / best["floor_orbit"],
    }
    if objs is not None:
        out["objects_orbit_vs_still"] = best["objects_orbit"] / best["objects_still"]
    renderer.close()
    floor.release()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--json", help="also write the figures here")
    args = p.parse_args(argv)
    fig = measure(args.rounds, args.frames)
    ms = fig["ms"]
    print(f"glphong at {fig['glphong']} on {fig['renderer']}; {fig['scene']}, 512x512, 3 lights, phong")
    rows = (
        ("bare floor (bench/floor.py)", ms["floor"], ""),
        ("default frame", ms["default"], f"{fig['default_vs_floor']:.2f}x the floor"),
        ("bare floor at the orbit's views", ms["floor_orbit"], ""),
        (
            "orbit frame (a new Scene a view)",
            ms["orbit"],
            f"{fig['orbit_vs_floor_orbit']:.2f}x the floor there",
        ),
    )
    for label, value, ratio in rows:
        print(f"  {label:<36} {value:6.2f} ms   {ratio}")
    if "objects_orbit_vs_still" in fig:
        print(
            f"  100 objects: orbit {ms['objects_orbit']:6.2f} ms vs still {ms['objects_still']:6.2f} ms"
            f"   {fig['objects_orbit_vs_still']:.2f}x"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
