"""The channels beyond colour of one scene of several objects, side by side (the README's picture):
colour over a transparent background (shown on a checkerboard) | depth (glphong.colorize) |
normals ((n + 1) / 2) | object ids (the id PNG's palette).

    python demo/outputs.py [--gltf BoxVertexColors.gltf] [-o docs/outputs.png] [--size 320x240]

The scene: the built-in knot, a sphere through it, two copies of the glTF mesh given (a unit
cube where none is) and a floor. Every channel comes from one render call.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import glphong
from glphong import channels
from glphong.knot import trefoil_mesh
from glphong.transforms import rotate, scale, translate


def scene_of_objects(gltf: Path | None, width: int, height: int) -> glphong.Scene:
    import trimesh

    if gltf is not None:
        cube = glphong.load_scene(gltf).objects[0].mesh
    else:
        box = trimesh.creation.box((1, 1, 1))
        cube = glphong.Mesh(box.vertices + 0.5, box.faces)  # the glTF sample's cube spans 0..1
    ball = trimesh.creation.icosphere(4, radius=0.55)
    floor = glphong.Mesh([(-3, 0, -3), (3, 0, -3), (3, 0, 3), (-3, 0, 3)], [(0, 2, 1), (0, 3, 2)])
    knot = trefoil_mesh()
    lo, hi = knot.vertices.min(axis=0), knot.vertices.max(axis=0)
    k = 1.6 / float(np.max(hi - lo))
    objects = [
        glphong.Object(floor, glphong.Material(color=(0.75, 0.72, 0.68), ks=0.1), name="floor"),
        glphong.Object(
            knot,
            glphong.Material(color=(0.85, 0.35, 0.25), ks=0.6, shininess=40),
            translate(0, 1.0, 0) @ scale(k) @ translate(*(-(lo + hi) / 2)),
            name="knot",
        ),
        glphong.Object(
            glphong.Mesh(ball.vertices, ball.faces),
            glphong.Material(color=(0.3, 0.5, 0.85), ks=0.5, shininess=60),
            translate(0.55, 1.05, 0.1),
            name="sphere",
        ),
        glphong.Object(
            cube, glphong.Material(), translate(-2.2, 0, -0.6) @ rotate(25, (0, 1, 0)), name="cube"
        ),
        glphong.Object(
            cube,
            glphong.Material(),
            translate(1.5, 0, 0.9) @ rotate(-35, (0, 1, 0)) @ scale(0.7),
            name="small cube",
        ),
    ]
    camera = glphong.Camera((1.2, 3.0, 5.2), (0, 0.6, 0), (0, 1, 0), fov_y=38, width=width, height=height)
    return glphong.Scene(objects, camera, background=None)


def sheet(frame: glphong.Frame) -> np.ndarray:
    """(H, 4 W, 3) float32: the four pictures side by side."""
    h, w = frame.shape
    yy, xx = np.mgrid[0:h, 0:w]
    checker = np.where(((yy // 12 + xx // 12) % 2)[..., None] == 0, 0.85, 0.65) * np.ones(3)
    a = frame.alpha[..., None]
    color = frame.color + (1 - a) * checker  # the colour over black is premultiplied
    normals = np.where(frame.normal.any(axis=2, keepdims=True), (frame.normal + 1) / 2, 0.0)
    return np.concatenate(
        [
            np.clip(color, 0, 1),
            glphong.colorize(frame.depth),
            normals,
            channels.colorize_ids(frame.object_id),
        ],
        axis=1,
    ).astype(np.float32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gltf", type=Path, help="a glTF file whose first mesh is placed twice")
    parser.add_argument("-o", "--output", type=Path, default=Path("docs/outputs.png"))
    parser.add_argument("--size", default="320x240", help="WxH of each picture")
    parser.add_argument("--samples", type=int, default=4)
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))
    scene = scene_of_objects(args.gltf, width, height)
    with glphong.Renderer(samples=args.samples) as renderer:
        frame = renderer.render(scene, "phong", outputs=("color", "alpha", "depth", "normal", "object_id"))
    glphong.save_png(sheet(frame), args.output)
    print(f"{args.output}: {len(scene.objects)} objects, {width}x{height} each")


if __name__ == "__main__":
    main()
