"""The course demo: an object shaded with Gouraud and with Phong shading, each with the ambient,
the diffuse and the specular term alone and with all three: 8 images and a labelled contact
sheet (``glphong demo [INPUT] -o DIR``).

A course ``.npy`` scene is framed as the course frames it (`glphong.course`, mirrored left-right
against the main API, docs/conventions.md section 4); any other input, and the built-in model, as the main API
frames it. The term images add up to the all-terms image wherever nothing clips, because the
formula is a sum before its clamp (docs/conventions.md section 1).
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .errors import GlphongError
from .scene import Material, Scene

SHADERS = ("gouraud", "phong")
TERMS = ("ambient", "diffuse", "specular", "all")
TERM_LABELS = {
    "ambient": "ambient only",
    "diffuse": "diffuse only",
    "specular": "specular only",
    "all": "all three",
}
SHEET_NAME = "contact_sheet.png"
#: Contact-sheet layout in pixels: the gap between tiles, the height of the label strip above
#: the tiles (and of the title strip, when there is a title), the width of the row labels.
SHEET_PAD, SHEET_LABEL_H, SHEET_ROW_LABEL_W = 8, 24, 84

Images = dict[tuple[str, str], np.ndarray]


def term_material(material: Material, term: str) -> Material:
    """`material` with every lighting term but `term` switched off ("all" keeps all three)."""
    if term == "all":
        return material
    keep = {"ambient": "ka", "diffuse": "kd", "specular": "ks"}[term]
    ka, kd, ks = (getattr(material, k) if k == keep else 0.0 for k in ("ka", "kd", "ks"))
    return replace(material, ka=ka, kd=kd, ks=ks)


def image_name(shader: str, term: str) -> str:
    """The file name of one demo image, e.g. ``phong_diffuse.png``."""
    return f"{shader}_{term}.png"


def demo_images(scene: Scene, *, course_framing: bool = False, backend: str = "auto") -> Images:
    """The 8 demo images of `scene`: {(shader, term): (H, W, 3) float32}, for shader in
    `SHADERS` and term in `TERMS`. course_framing: mirror as `glphong.course.render_object`
    does (docs/conventions.md section 4)."""
    from .course import render_course_framed
    from .renderer import render

    images: Images = {}
    for shader in SHADERS:
        for term in TERMS:
            # Each object keeps its own material, with only the term's coefficients left on.
            objects = tuple(replace(o, material=term_material(o.material, term)) for o in scene.objects)
            lit = replace(scene, objects=objects)
            images[shader, term] = (
                render_course_framed(lit, shader, backend) if course_framing else render(lit, shader, backend)
            )
    return images


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)  # Pillow >= 10.1: a scalable default font
    except TypeError:
        return ImageFont.load_default()


def contact_sheet(images: Images, *, tile: int = 320, title: str | None = None) -> np.ndarray:
    """The demo images on one labelled sheet, (h, w, 3) uint8: a row a shader, a column a
    term, each image scaled to at most `tile` pixels on its longer side."""
    from PIL import Image, ImageDraw

    from .images import to_uint8

    first = next(iter(images.values()))
    h, w = first.shape[:2]
    scale = min(1.0, tile / max(h, w))
    tw, th = max(1, round(w * scale)), max(1, round(h * scale))
    pad, label_h, row_label_w = SHEET_PAD, SHEET_LABEL_H, SHEET_ROW_LABEL_W
    title_h = label_h if title else 0
    sheet = Image.new(
        "RGB",
        (row_label_w + len(TERMS) * (tw + pad) + pad, title_h + label_h + len(SHADERS) * (th + pad) + pad),
        (255, 255, 255),
    )
    draw = ImageDraw.Draw(sheet)
    font = _font(16)
    if title:
        draw.text((pad, 4), title, fill=(0, 0, 0), font=font)
    for c, term in enumerate(TERMS):
        x = row_label_w + pad + c * (tw + pad)
        draw.text((x, title_h + 4), TERM_LABELS[term], fill=(0, 0, 0), font=font)
    for r, shader in enumerate(SHADERS):
        y = title_h + label_h + r * (th + pad)
        draw.text((pad, y + th // 2 - 8), shader.capitalize(), fill=(0, 0, 0), font=font)
        for c, term in enumerate(TERMS):
            x = row_label_w + pad + c * (tw + pad)
            tile_img = Image.fromarray(to_uint8(images[shader, term]), "RGB")
            if (tw, th) != (w, h):
                tile_img = tile_img.resize((tw, th), Image.Resampling.LANCZOS)
            sheet.paste(tile_img, (x, y))
            draw.rectangle((x - 1, y - 1, x + tw, y + th), outline=(160, 160, 160))
    return np.asarray(sheet)


def write_demo(images: Images, out_dir: str | os.PathLike, *, title: str | None = None) -> list[Path]:
    """Write the 8 images and the contact sheet into `out_dir` (created if missing), all or
    nothing: a failure leaves no file behind. The paths written, the sheet last."""
    from .images import save_png
    from .output_files import staged_folder

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise GlphongError(f"{out}: expected a folder for the demo images, got a file")
    sheet = contact_sheet(images, title=title)  # everything computed before anything is written
    pictures = {image_name(shader, term): img for (shader, term), img in images.items()}
    pictures[SHEET_NAME] = sheet
    with staged_folder(out) as stage:
        for name, img in pictures.items():
            save_png(img, stage / name)
    return [out / name for name in pictures]


def cmd_demo(args) -> int:
    from .cli_options import input_scene

    scene = input_scene(args)[0]  # the flags applied, a mesh file framed for --size
    if args.input is None:
        course_framing, title = False, "built-in model"
    else:
        course_framing = Path(args.input).suffix.lower() == ".npy"
        title = Path(args.input).name + (" (course framing)" if course_framing else "")
    start = time.perf_counter()
    images = demo_images(scene, course_framing=course_framing, backend=args.backend)
    elapsed = time.perf_counter() - start
    written = write_demo(images, args.output, title=title)
    h, w = scene.camera.height, scene.camera.width
    print(
        f"{args.output}: {len(written) - 1} images {w}x{h} and {SHEET_NAME} "
        f"(rendered in {elapsed * 1000:.0f} ms)"
    )
    return 0


def folder_arg(text: str) -> str:
    """-o of the demo: a folder name, not empty, not an existing file."""
    import argparse

    if text == "":
        raise argparse.ArgumentTypeError("expected a folder name, got an empty string")
    if os.path.exists(text) and not os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"expected a folder, got {text!r}, which exists and is not one")
    return text


def register(subparsers) -> None:
    """Add the ``demo`` sub-command to the ``glphong`` command line."""
    from .cli_options import BACKEND_CHOICES, add_scene_options

    p = subparsers.add_parser(
        "demo",
        help="the course demo: Gouraud and Phong, each lighting "
        "term alone and all three (8 images + a contact sheet)",
        description="Render an object with Gouraud and with Phong shading, "
        "each with the ambient, diffuse and specular term alone and all three: "
        "8 PNG images and a labelled contact sheet. A course .npy scene is "
        "framed as the course frames it, the mirror image of `glphong render` "
        "(the course scene h3.npy's dog faces right here, left in `glphong "
        "render`, whose --course-framing matches this); other inputs as "
        "`glphong render` frames them.",
    )
    p.add_argument(
        "input", nargs="?", help="mesh, course .npy or scene .toml; the built-in model when omitted"
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        type=folder_arg,
        metavar="DIR",
        help="folder to write into (made if missing)",
    )
    p.add_argument("--backend", choices=BACKEND_CHOICES, default="auto")
    add_scene_options(p)
    p.set_defaults(func=cmd_demo)
