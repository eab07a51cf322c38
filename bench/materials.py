"""What material maps cost: the course scene textured and normal-mapped against untextured.

    python bench/materials.py [--rounds 7] [--frames 40] [--normal-size 512] [--json out.json]

Rows, in one process, on the course scene (../shared/data/h3.npy, else a generated stand-in),
512 x 512, its 3 point lights, Phong, read back as float32:

- untextured: ``Renderer.render(scene)`` of the scene as it is;
- base: with a 512 x 512 base texture (bench/scenes.py `textured`: uv from x and y, three
  tiles across), mipmapped (trilinear) and with ``mipmaps=False`` (bilinear);
- base + normal: the same with a tangent-space normal map of round bumps
  (`scenes.bumps_normal_map`, uint8, `--normal-size` a side, at the same uv), both maps
  mipmapped, and both with ``mipmaps=False`` (target: at most 1.2x untextured; mipmaps free
  after upload: trilinear about as fast as bilinear); and both maps as float32 texels (x / 255,
  `scenes.float_texels`: what an array computed by a program gives);
- orbit: untextured and base + normal with a new Scene per camera
  (``dataclasses.replace(scene, camera=c)``), 240 views on a circle around the target, as
  bench/hotpath.py's orbit row.

Each row is timed in blocks of `frames` frames, the rows' blocks alternating, `rounds` times;
a row's figure is its best block (the least disturbed by other load on the machine), in wall
time and, beside it, in the process's CPU time (llvmpipe's threads counted), which other
load on a shared machine disturbs less.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from hotpath import VIEWS, Row, orbit, time_rows  # noqa: E402

import glphong  # noqa: E402

import scenes  # noqa: E402

#: (row, row it is compared with, target or None, what the ratio means)
RATIOS = (
    ("base", "untextured", None, "base texture / untextured"),
    ("base_bilinear", "untextured", None, "base texture, no mipmaps / untextured"),
    ("normal", "untextured", 1.2, "base + normal map / untextured"),
    ("normal_bilinear", "untextured", None, "base + normal map, no mipmaps / untextured"),
    ("normal_float", "untextured", None, "base + normal map, float32 texels / untextured"),
    ("base", "base_bilinear", 1.0, "base: trilinear / bilinear"),
    ("normal", "normal_bilinear", 1.0, "base + normal: trilinear / bilinear"),
    ("normal_orbit", "orbit", 1.2, "orbit: base + normal / untextured"),
)


def measure(rounds: int = 7, frames: int = 40, normal_size: int = 512) -> dict:
    course, name = scenes.course_or_generated()
    base = scenes.textured(course)
    normal = scenes.normal_mapped(course, normal_size)
    cams = orbit(course.camera)
    variants = {
        "untextured": course,
        "base": base,
        "base_bilinear": scenes.without_mipmaps(base),
        "normal": normal,
        "normal_bilinear": scenes.without_mipmaps(normal),
        "normal_float": scenes.float_texels(normal),
    }
    renderer = glphong.Renderer("egl")

    def still(scene):
        return lambda i: renderer.render(scene)

    def turning(scene):
        # A new Scene each frame, made as a turntable makes it (the replace is timed too).
        return lambda i: renderer.render(dataclasses.replace(scene, camera=cams[i % VIEWS]))

    rows = [Row(key, still(scene)) for key, scene in variants.items()]
    rows += [Row("orbit", turning(course)), Row("normal_orbit", turning(normal))]
    best = time_rows(rows, rounds, frames)
    cpu = {row.name: row.best_cpu for row in rows}
    out = {
        "scene": name,
        "glphong": str(Path(glphong.__file__).resolve().parent),
        "renderer": renderer.info["renderer"],
        "normal_size": normal_size,
        "ms": best,
        "cpu_ms": cpu,
        "ratios": {f"{a}/{b}": best[a] / best[b] for a, b, _, _ in RATIOS},
        "cpu_ratios": {f"{a}/{b}": cpu[a] / cpu[b] for a, b, _, _ in RATIOS},
    }
    renderer.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--normal-size", type=int, default=512, help="the normal map's side in texels")
    p.add_argument("--json", help="also write the figures here")
    args = p.parse_args(argv)
    flags = (("--rounds", args.rounds), ("--frames", args.frames), ("--normal-size", args.normal_size))
    for flag, value in flags:
        if value < 1:
            p.error(f"{flag}: expected a whole number of at least 1, got {value}")
    fig = measure(args.rounds, args.frames, args.normal_size)
    ms, cpu = fig["ms"], fig["cpu_ms"]
    print(
        f"glphong at {fig['glphong']} on {fig['renderer']}; {fig['scene']}, 512x512, 3 lights, "
        f"phong; normal map {fig['normal_size']}^2"
    )
    print(f"  {'row':<18} {'wall':>9} {'CPU':>9}")
    for key, value in ms.items():
        print(f"  {key:<18} {value:6.2f} ms {cpu[key]:6.2f} ms")
    print(f"  {'ratio':<48} {'wall':>5} {'CPU':>6}")
    for a, b, target, what in RATIOS:
        goal = f"(target <= {target})" if target else ""
        if target == 1.0:
            goal = "(target: about 1, free after upload)"
        key = f"{a}/{b}"
        print(f"  {what:<48} {fig['ratios'][key]:.2f}x {fig['cpu_ratios'][key]:.2f}x {goal}")
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
