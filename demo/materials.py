"""Material maps in a glTF (GLB) file, drawn from that file by `glphong render`: the README's
picture of a normal-mapped and an alpha-masked model.

    python demo/materials.py [OUT_DIR]    # default docs/: materials.png

The GLB is made here with trimesh: a floor of tiles whose relief is a normal map (a flat
quad), a fence card cut out by its texture's alpha (alphaMode MASK), a glass sphere that blends
(alphaMode BLEND, base colour alpha 0.35) and a glowing knot (emissiveFactor). It is written to
a temporary folder and read back by glphong's glTF reader, as a user's file would be.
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
VIEW = ("--eye", "0.4,2.6,6.4", "--target", "0,0.8,0", "--fov", "38", "--background", "0.16,0.18,0.22")


def tile_normals(size: int = 256, tiles: int = 4) -> Image.Image:
    """A tangent-space normal map of rounded tiles with grooves between them (green is +v)."""
    y, x = np.mgrid[0:size, 0:size] / size * tiles
    fx, fy = x - np.floor(x), y - np.floor(y)
    # Height: a dome per tile, falling into a groove at its edges.
    h = np.minimum(np.minimum(fx, 1 - fx), np.minimum(fy, 1 - fy))
    h = np.clip(h * 8, 0, 1) ** 0.5 + 0.15 * np.sin(np.pi * fx) * np.sin(np.pi * fy)
    dy, dx = np.gradient(h * 6.0)  # slopes per texel, steep in the grooves
    n = np.stack([-dx, dy, np.ones_like(h)], -1)  # image rows run down: +v is -row
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return Image.fromarray(np.rint((n + 1) / 2 * 255).astype(np.uint8), "RGB")


def fence(size: int = 256) -> Image.Image:
    """A lattice of diagonal slats, opaque, with transparent holes between them (RGBA)."""
    y, x = np.mgrid[0:size, 0:size] / size * 6
    slat = (np.abs((x + y) % 1 - 0.5) > 0.32) | (np.abs((x - y) % 1 - 0.5) > 0.32)
    frame = np.minimum(np.minimum(x, 6 - x), np.minimum(y, 6 - y)) < 0.25
    solid = slat | frame
    wood = np.stack([170 + 40 * np.sin(9 * x), 120 + 25 * np.sin(9 * x), 60 + 0 * x], -1)
    rgba = np.concatenate([wood, np.where(solid, 255, 0)[..., None]], -1)
    return Image.fromarray(np.clip(rgba, 0, 255).astype(np.uint8), "RGBA")


def quad(width: float, height: float, uv_scale: float = 1.0):
    """(vertices, faces, uv) of a quad in the plane z = 0 facing +z, centred."""
    w, h = width / 2, height / 2
    vertices = np.array([[-w, -h, 0], [w, -h, 0], [w, h, 0], [-w, h, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) * uv_scale
    return vertices, np.array([[0, 1, 2], [0, 2, 3]]), uv


def build_glb(path: Path) -> Path:
    rotate, translate = glphong.transforms.rotate, glphong.transforms.translate
    scene = trimesh.Scene()
    base = Image.fromarray(np.full((4, 4, 3), (200, 190, 175), np.uint8), "RGB")
    v, f, uv = quad(8.0, 8.0, 3.0)
    floor = trimesh.Trimesh(
        v,
        f,
        visual=trimesh.visual.TextureVisuals(
            uv=uv,
            material=trimesh.visual.material.PBRMaterial(
                baseColorTexture=base, normalTexture=tile_normals(), metallicFactor=0.0, roughnessFactor=0.35
            ),
        ),
        process=False,
    )
    scene.add_geometry(floor, node_name="tiles", transform=rotate(-90, (1, 0, 0)))
    v, f, uv = quad(2.6, 1.6)
    card = trimesh.Trimesh(
        v,
        f,
        visual=trimesh.visual.TextureVisuals(
            uv=uv,
            material=trimesh.visual.material.PBRMaterial(
                baseColorTexture=fence(),
                alphaMode="MASK",
                alphaCutoff=0.5,
                doubleSided=True,
                metallicFactor=0.0,
                roughnessFactor=0.8,
            ),
        ),
        process=False,
    )
    scene.add_geometry(card, node_name="fence", transform=translate(-1.3, 0.8, -0.6) @ rotate(25, (0, 1, 0)))
    glass = trimesh.creation.icosphere(4, radius=0.65)
    glass.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=(0.55, 0.8, 1.0, 0.35), alphaMode="BLEND", metallicFactor=0.0, roughnessFactor=0.1
        )
    )
    scene.add_geometry(glass, node_name="glass", transform=translate(1.3, 0.65, 0.7))
    knot = trefoil_mesh()
    lamp = trimesh.Trimesh(knot.vertices, knot.faces, process=False)
    lamp.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=(0.9, 0.5, 0.2, 1.0),
            emissiveFactor=(0.6, 0.25, 0.05),
            metallicFactor=0.0,
            roughnessFactor=0.5,
        )
    )
    scene.add_geometry(
        lamp, node_name="lamp", transform=translate(1.6, 0.7, -1.6) @ glphong.transforms.scale(0.35)
    )
    path.write_bytes(scene.export(file_type="glb"))
    return path


def main(out_dir: str = "docs") -> None:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    w, h = SIZE
    with tempfile.TemporaryDirectory() as tmp:
        glb = build_glb(Path(tmp) / "materials.glb")
        scene = glphong.load_scene(glb)
        print(", ".join(f"{o.name}: {o.material.alpha_mode}" for o in scene.objects))
        subprocess.run(
            [sys.executable, "-m", "glphong", "render", str(glb), "-o", str(out / "materials.png")]
            + ["--size", f"{w}x{h}", "--samples", "4", *VIEW],
            check=True,
        )
    print(f"wrote {out / 'materials.png'}")


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", nargs="?", default="docs", help="where materials.png go (default docs)")
    main(parser.parse_args().out_dir)
