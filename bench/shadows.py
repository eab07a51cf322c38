"""What shadows cost: an orbit with a shadowed light against the same orbit unshadowed, in one run.

    python bench/shadows.py [--rounds 5] [--frames 40] [--size 512x512] [--map-size 1024]
                            [--json FILE]

The scene: four spheres (1,280 triangles each) around a fifth on a floor, lit by one light of
each kind in turn (a point light among the spheres, a spot light above them pointing down, a
sun from the side), Phong, 512 x 512, read back as float32. For each kind:

- orbit: a new Scene per camera (``dataclasses.replace(scene, camera=c)``, as a turntable and a
  batch make them), 240 views on a circle, with the light's ``shadow=False`` and ``shadow=True``
  (target of docs/performance.md: the shadowed orbit at most 1.3x the unshadowed one). The
  lights and objects do not change, so the shadow maps are drawn once and every later frame
  reuses them;
- first frame: a frame whose light is new (so its maps are drawn), less a steady frame: what
  drawing that kind's maps costs (a point light draws six).

Blocks of `frames` frames alternate between the rows, `rounds` times; a row's figure is its
best block (the least disturbed by other load on the machine).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from hotpath import VIEWS, Row, orbit, time_rows  # noqa: E402

import glphong  # noqa: E402
from glphong.transforms import translate  # noqa: E402


def spheres_on_a_floor(width: int, height: int, map_size: int) -> tuple[list, glphong.Camera]:
    import trimesh

    ball = trimesh.creation.icosphere(3, radius=0.5)
    ball_mesh = glphong.Mesh(np.asarray(ball.vertices), np.asarray(ball.faces))
    floor = glphong.Mesh(
        np.array([[-4.0, 0, -4], [4, 0, -4], [4, 0, 4], [-4, 0, 4]]), np.array([[0, 2, 1], [0, 3, 2]])
    )
    objects = [glphong.Object(floor, glphong.Material(color=(0.8, 0.8, 0.8)))]
    for x, z, colour in (
        (1.6, 0, (0.9, 0.3, 0.2)),
        (-1.6, 0, (0.2, 0.7, 0.3)),
        (0, 1.6, (0.2, 0.4, 0.9)),
        (0, -1.6, (0.9, 0.8, 0.2)),
        (0, 0, (0.7, 0.7, 0.7)),
    ):
        y = 1.5 if (x, z) == (0, 0) else 0.5
        objects.append(glphong.Object(ball_mesh, glphong.Material(color=colour), translate(x, y, z)))
    camera = glphong.Camera((0.0, 4.0, 7.0), (0, 0.5, 0), (0, 1, 0), fov_y=45, width=width, height=height)
    return objects, camera


def light_of(kind: str, shadow: bool, nudge: float = 0.0):
    """The light of `kind`; `nudge` moves it a little (a new light: new maps)."""
    if kind == "point":
        return glphong.PointLight((nudge, 0.8, 0.0), (1.0, 1.0, 1.0), shadow=shadow)
    if kind == "spot":
        return glphong.SpotLight(
            (nudge, 5.0, 0.5), (0, -1, -0.1), (1.0, 1.0, 1.0), inner_cone=25, outer_cone=35, shadow=shadow
        )
    return glphong.DirectionalLight((-1.0, -1.2, -0.4 + nudge), (1.0, 1.0, 1.0), shadow=shadow)


KINDS = ("point", "spot", "sun")


def measure(
    rounds: int = 5, frames: int = 40, size: str = "512x512", map_size: int = 1024, kinds=KINDS
) -> dict:
    width, height = (int(x) for x in size.lower().split("x"))
    objects, camera = spheres_on_a_floor(width, height, map_size)
    cams = orbit(camera)
    renderer = glphong.Renderer("egl")
    rows, scenes = [], {}
    for kind in kinds:
        for shadow in (False, True):
            scene = glphong.Scene(
                objects,
                camera,
                [light_of(kind, shadow)],
                ambient=0.15,
                background=(1, 1, 1),
                shadow_map_size=map_size,
            )
            scenes[kind, shadow] = scene
            name = f"{kind}_{'shadowed' if shadow else 'plain'}"
            rows.append(
                Row(name, lambda i, s=scene: renderer.render(dataclasses.replace(s, camera=cams[i % VIEWS])))
            )
    for row in rows:  # programs compiled, meshes uploaded, before a first frame is timed
        row.step(0)
    first: dict[str, float] = {}
    for kind in kinds:  # a new light: its maps are drawn in this frame
        steady, fresh = math.inf, math.inf
        for k in range(3):
            new = dataclasses.replace(scenes[kind, True], lights=[light_of(kind, True, 0.01 * (k + 1))])
            t = time.perf_counter()
            renderer.render(new)
            fresh = min(fresh, time.perf_counter() - t)
            t = time.perf_counter()
            renderer.render(new)  # its maps kept
            steady = min(steady, time.perf_counter() - t)
        first[kind] = (fresh - steady) * 1000
    best = time_rows(rows, rounds, frames)
    out = {
        "glphong": str(Path(glphong.__file__).resolve().parent),
        "renderer": renderer.info["renderer"],
        "size": size,
        "map_size": map_size,
        "ms": best,
        "maps_first_frame_ms": first,
        "ratio": {kind: best[f"{kind}_shadowed"] / best[f"{kind}_plain"] for kind in kinds},
    }
    renderer.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--size", default="512x512")
    p.add_argument("--map-size", type=int, default=1024)
    p.add_argument("--kinds", default=",".join(KINDS), help="the kinds of light measured (point,spot,sun)")
    p.add_argument("--json", help="write the figures to this file")
    args = p.parse_args(argv)
    kinds = tuple(k for k in args.kinds.split(",") if k)
    if not kinds or any(k not in KINDS for k in kinds):
        p.error(f"--kinds: expected names from {','.join(KINDS)}, got {args.kinds!r}")
    fig = measure(args.rounds, args.frames, args.size, args.map_size, kinds)
    print(
        f"glphong at {fig['glphong']} on {fig['renderer']}; 5 spheres on a floor, {args.size}, "
        f"shadow maps {args.map_size}^2, orbit of {VIEWS} views, phong"
    )
    for kind in kinds:
        plain, shadowed = fig["ms"][f"{kind}_plain"], fig["ms"][f"{kind}_shadowed"]
        print(
            f"  {kind:<6} orbit {plain:6.2f} ms, shadowed {shadowed:6.2f} ms   {fig['ratio'][kind]:.2f}x "
            f"(target <= 1.3x)   maps drawn in a first frame: +{fig['maps_first_frame_ms'][kind]:.1f} ms"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
