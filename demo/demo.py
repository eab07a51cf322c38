"""The assignment's demo with glphong's course-compatible API.

Renders an object with Gouraud and with Phong shading, each with the ambient, the diffuse and
the specular term alone and with all three: 8 pictures, written as PNG files.

    python demo/demo.py                      # the built-in model
    python demo/demo.py path/to/h3.npy out/  # the course's scene: the course's pictures

(`glphong demo [INPUT] -o DIR` does the same and adds a labelled contact sheet.)
"""

from pathlib import Path

from glphong import save_png
from glphong.course import PhongMaterial, PointLight, read_course_file, render_object
from glphong.knot import course_dict

# Which of ka, kd, ks each picture keeps.
TERMS = {"ambient": (1, 0, 0), "diffuse": (0, 1, 0), "specular": (0, 0, 1), "all": (1, 1, 1)}


def main(scene_file=None, out_dir="demo-out"):
    # A course scene is a dict saved with np.save (read without running anything stored in it);
    # without one, the built-in model in that layout.
    data = read_course_file(scene_file) if scene_file else course_dict()
    lights = [
        PointLight(pos, intensity)
        for pos, intensity in zip(data["light_positions"], data["light_intensities"])
    ]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for shader in ("gouraud", "phong"):
        for term, (a, d, s) in TERMS.items():
            mat = PhongMaterial(a * data["ka"], d * data["kd"], s * data["ks"], data["n"])
            image = render_object(
                shader,
                data["focal"],
                data["cam_eye"],
                data["cam_lookat"],
                data["cam_up"],
                data["bg_color"],
                data["M"],
                data["N"],
                data["H"],
                data["W"],
                data["verts"],
                data["vertex_colors"],
                data["face_indices"],
                mat,
                lights,
                data["Ia"],
            )
            save_png(image, out / f"{shader}_{term}.png")
            print(out / f"{shader}_{term}.png")


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", help="a course .npy or mesh file (default: the built-in model)")
    parser.add_argument(
        "out", nargs="?", default="demo-out", help="the folder for the 8 PNGs (default demo-out)"
    )
    args = parser.parse_args()
    main(args.scene, args.out)
