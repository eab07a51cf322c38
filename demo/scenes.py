"""A scene of several textured objects written as a glTF (GLB) file, then drawn from that file by
`glphong render` with every channel: the README's pictures of scenes and of their outputs.

    python demo/scenes.py [OUT_DIR]       # default docs/: scene.png and scene_channels.png

The GLB is made here with trimesh (a floor with a checker texture, two crates sharing one
textured mesh, a glossy sphere and the built-in knot), so the picture needs no file from
elsewhere; the GLB itself is written to a temporary folder and read back by glphong's glTF
reader, as a user's file would be.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

import glphong
from glphong.knot import trefoil_mesh

SIZE = (800, 450)
#: The view: from the front right, a little above, onto the middle of the floor.
VIEW = ("--eye", "4.6,3.4,6.2", "--target", "0,0.7,0", "--fov", "38", "--background", "0.16,0.18,0.22")


def checker(n: int = 8, size: int = 256, a=(225, 225, 215), b=(60, 70, 90)) -> Image.Image:
    """An n x n checkerboard of `size` pixels."""
    cells = (np.add.outer(np.arange(size) * n // size, np.arange(size) * n // size) % 2).astype(bool)
    image = np.where(cells[..., None], np.array(a, np.uint8), np.array(b, np.uint8))
    return Image.fromarray(image.astype(np.uint8), "RGB")


def planks(size: int = 256) -> Image.Image:
    """A wooden-crate texture: planks with grain and a dark frame, drawn in NumPy."""
    y, x = np.mgrid[0:size, 0:size] / size
    plank = np.floor(y * 4)
    grain = 0.5 + 0.5 * np.sin(40 * x + 6 * np.sin(7 * y + plank) + plank * 1.7)
    wood = np.stack([150 + 60 * grain, 95 + 40 * grain, 45 + 20 * grain], axis=-1)
    seams = (np.abs(y * 4 - np.round(y * 4)) < 0.02) | (
        np.minimum(np.minimum(x, 1 - x), np.minimum(y, 1 - y)) < 0.06
    )
    wood[seams] = (70, 45, 25)
    return Image.fromarray(np.clip(wood, 0, 255).astype(np.uint8), "RGB")


def textured_box(extent=(1.0, 1.0, 1.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, uv) of a box whose six faces each carry the whole texture."""
    hx, hy, hz = np.asarray(extent, float) / 2
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    vertices, faces, uv = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u_axis, v_axis = [a for a in range(3) if a != axis]
            quad = np.zeros((4, 3))
            quad[:, axis] = sign
            quad[:, u_axis], quad[:, v_axis] = corners[:, 0] * sign, corners[:, 1]
            if axis == 1:  # keep counter-clockwise seen from outside on the y faces too
                quad[:, u_axis] *= -1
            base = len(vertices) * 4
            vertices.append(quad * [hx, hy, hz])
            uv.append((corners + 1) / 2)
            faces.append([[base, base + 1, base + 2], [base, base + 2, base + 3]])
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(uv)


def textured(vertices, faces, uv, image: Image.Image, **pbr) -> trimesh.Trimesh:
    material = trimesh.visual.material.PBRMaterial(baseColorTexture=image, **pbr)
    visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    return trimesh.Trimesh(vertices, faces, visual=visual, process=False)


def coloured(mesh: trimesh.Trimesh, rgba, **pbr) -> trimesh.Trimesh:
    mesh.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(baseColorFactor=rgba, **pbr)
    )
    return mesh


def build_glb(path: Path) -> Path:
    """Write the demo scene as a GLB at `path` (node transforms, one mesh used twice)."""
    scene = trimesh.Scene()
    floor_v, floor_f, floor_uv = textured_box((8.0, 0.2, 8.0))
    floor = textured(floor_v, floor_f, floor_uv * 2, checker(), metallicFactor=0.0, roughnessFactor=0.9)
    scene.add_geometry(floor, node_name="floor", transform=glphong.transforms.translate(0, -0.1, 0))
    crate = textured(*textured_box(), planks(), metallicFactor=0.0, roughnessFactor=0.7)
    scene.add_geometry(
        crate,
        geom_name="crate",
        node_name="crate 1",
        transform=glphong.transforms.translate(-1.6, 0.5, 0.6) @ glphong.transforms.rotate(25, (0, 1, 0)),
    )
    # A second node placing the same mesh: one geometry in the file, one Mesh in glphong.
    scene.graph.update(
        frame_to="crate 2",
        frame_from=scene.graph.base_frame,
        geometry="crate",
        matrix=glphong.transforms.translate(-1.35, 1.45, 0.45)
        @ glphong.transforms.rotate(-10, (0, 1, 0))
        @ glphong.transforms.scale(0.9),
    )
    ball = coloured(
        trimesh.creation.icosphere(4, radius=0.7),
        (0.85, 0.12, 0.1, 1.0),
        metallicFactor=0.0,
        roughnessFactor=0.4,
    )
    scene.add_geometry(ball, node_name="ball", transform=glphong.transforms.translate(1.5, 0.7, 1.0))
    knot = trefoil_mesh()
    knot_tm = coloured(
        trimesh.Trimesh(knot.vertices, knot.faces, process=False),
        (0.95, 0.75, 0.25, 1.0),
        metallicFactor=0.6,
        roughnessFactor=0.35,
    )
    scene.add_geometry(
        knot_tm,
        node_name="knot",
        transform=glphong.transforms.translate(0.3, 1.2, -1.0)
        @ glphong.transforms.rotate(20, (1, 0, 0))
        @ glphong.transforms.scale(0.45),
    )
    path.write_bytes(scene.export(file_type="glb"))
    return path


def run(*args) -> None:
    subprocess.run([sys.executable, "-m", "glphong", *map(str, args)], check=True)


def main(out_dir: str = "docs") -> None:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    w, h = SIZE
    with tempfile.TemporaryDirectory() as tmp:
        glb = build_glb(Path(tmp) / "objects.glb")
        scene = glphong.load_scene(glb)
        print(
            f"{glb.name}: {len(scene.objects)} objects, "
            f"{len({id(o.mesh) for o in scene.objects})} meshes, "
            f"{sum(o.material.texture is not None for o in scene.objects)} textured"
        )
        # The picture: the file as `glphong render` draws it, 4x multisampled.
        run("render", glb, "-o", out / "scene.png", "--size", f"{w}x{h}", "--samples", "4", *VIEW)
        # Its channels, one pass: depth, normals and ids beside the colour.
        small = f"{w // 2}x{h // 2}"
        run(
            "render",
            glb,
            "-o",
            Path(tmp) / "c.png",
            "--size",
            small,
            *VIEW,
            "--depth",
            Path(tmp) / "d.npy",
            "--normals",
            Path(tmp) / "n.png",
            "--ids",
            Path(tmp) / "i.png",
        )
        depth = glphong.load_depth(Path(tmp) / "d.npy")
        normals = np.asarray(Image.open(Path(tmp) / "n.png").convert("RGB"))
        ids = glphong.channels.colorize_ids(glphong.load_ids(Path(tmp) / "i.png"))
        strip = np.concatenate(
            [glphong.images.to_uint8(glphong.colorize(depth)), normals, glphong.images.to_uint8(ids)], axis=1
        )
        glphong.save_png(strip, out / "scene_channels.png")
    print(f"wrote {out / 'scene.png'} and {out / 'scene_channels.png'}")


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "out_dir", nargs="?", default="docs", help="where scene.png and scene_channels.png go (default docs)"
    )
    main(parser.parse_args().out_dir)
