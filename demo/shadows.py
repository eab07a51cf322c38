"""Shadows in a scene file, drawn by `glphong render --shadows`: the README's picture of a point
light's shadows falling four ways and of a spot light's.

    python demo/shadows.py [OUT_DIR]    # default docs/: shadows.png

The meshes (a floor, crates, a sphere) are written here with trimesh and placed by two TOML
scene files, read back by glphong as a user's files would be: on the left a point light stands
among four crates, so their shadows fall away from it on every side; on the right a spot light
shines down past a sphere (its cone's edge and the sphere's shadow on the floor).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

SIZE = "480x360"

#: The camera, the background and the floor both pictures share.
FLOOR = """
shading = "phong"
background = [0.16, 0.18, 0.22]
ambient = [0.12, 0.12, 0.14]

[camera]
eye = [0, 6.5, 7.5]
target = [0, 0, 0]
fov = 40

[[objects]]
mesh = "floor.ply"
material = { ka = 0.8, kd = 0.9, ks = 0.1, color = [0.82, 0.8, 0.74] }
"""

POINT_SCENE = """

{crates}

[[lights]]
type = "point"
position = [0, 1.6, 0]
intensity = [1.0, 0.95, 0.85]
attenuation = [1, 0, 0.08]
"""

CRATE = """
[[objects]]
mesh = "crate.ply"
translate = [{x}, 0.5, {z}]
material = {{ ka = 0.8, kd = 0.85, ks = 0.25, shininess = 24, color = [0.72, 0.45, 0.22] }}
"""

SPOT_SCENE = """

[[objects]]
mesh = "sphere.ply"
translate = [0, 1.0, 0]
material = { ka = 0.8, kd = 0.8, ks = 0.6, shininess = 48, color = [0.25, 0.45, 0.85] }

[[lights]]
type = "spot"
position = [-2.5, 5, -1.5]
direction = [0.5, -1, 0.3]
inner_cone = 22
outer_cone = 30
intensity = [1.0, 1.0, 0.95]
"""


def write_meshes(folder: Path) -> None:
    floor = trimesh.Trimesh(
        vertices=[[-6, 0, -6], [6, 0, -6], [6, 0, 6], [-6, 0, 6]], faces=[[0, 2, 1], [0, 3, 2]], process=False
    )
    floor.export(folder / "floor.ply")
    trimesh.creation.box((1, 1, 1)).export(folder / "crate.ply")
    trimesh.creation.icosphere(4, radius=1.0).export(folder / "sphere.ply")


def main(out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_meshes(folder)
        crates = "".join(CRATE.format(x=x, z=z) for x, z in ((2, 0), (-2, 0), (0, 2), (0, -2)))
        (folder / "point.toml").write_text(FLOOR + POINT_SCENE.replace("{crates}", crates))
        (folder / "spot.toml").write_text(FLOOR + SPOT_SCENE)
        panels = []
        for name in ("point", "spot"):
            png = folder / f"{name}.png"
            cmd = [sys.executable, "-m", "glphong", "render", str(folder / f"{name}.toml"), "-o", str(png)]
            subprocess.run([*cmd, "--size", SIZE, "--shadows", "--samples", "4"], check=True)
            panels.append(np.asarray(Image.open(png).convert("RGB")))
    out = out_dir / "shadows.png"
    Image.fromarray(np.concatenate(panels, axis=1)).save(out)
    return out


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", nargs="?", type=Path, help="where shadows.png goes (default: docs/)")
    args = parser.parse_args()
    print(main(args.out_dir or Path(__file__).resolve().parent.parent / "docs"))
