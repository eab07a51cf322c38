"""The ``glphong`` command line.

Every glphong error becomes one line on stderr and exit status 1 (``--debug``, anywhere on
the line, shows the traceback); output files are written atomically (`glphong.io.write_file`),
so a failed command leaves none behind.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Sequence, Tuple

import numpy as np

from . import __version__
from .errors import GlphongError
from .io import DEFAULT_CREASE_ANGLE as DEFAULT_CREASE
from .io import MESH_SUFFIXES

if TYPE_CHECKING:
    from .scene import Scene

from .renderer import BACKENDS as BACKEND_CHOICES  # noqa: E402  (one list, in renderer.py)


# -- argument types --------------------------------------------------------------------------------

def _floats(text: str, count: int, what: str) -> tuple:
    parts = text.replace(" ", "").split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != count:
        raise argparse.ArgumentTypeError(f"expected {what} as {count} comma-separated numbers, got {text!r}")
    return values


def vec3_arg(text: str) -> tuple:
    return _floats(text, 3, "x,y,z")


def size_arg(text: str) -> tuple:
    try:
        w, h = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"expected positive sizes, got {text!r}")
    return w, h


def light_arg(text: str):
    from .scene import PointLight

    pos, colon, color = text.partition(":")
    position = _floats(pos, 3, "a light position x,y,z")
    if colon and not color.strip():
        raise argparse.ArgumentTypeError(f"expected a light colour r,g,b after ':', got {text!r}")
    intensity = _floats(color, 3, "a light colour r,g,b") if colon else (1.0, 1.0, 1.0)
    try:
        return PointLight(position, intensity)
    except GlphongError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def output_arg(text: str) -> str:
    """-o: a file name (not empty, not a folder) whose suffix names an image format."""
    from .io import image_format, output_path

    try:
        output_path(text, "-o")
        image_format(text, "-o")
    except GlphongError as exc:
        raise argparse.ArgumentTypeError(str(exc).replace("-o: ", "", 1)) from None
    return text


def crease_arg(text: str) -> float | None:
    """--crease: degrees in [0, 180], or "off"."""
    if text.strip().lower() in ("off", "none"):
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value <= 180:
        raise argparse.ArgumentTypeError(f"expected an angle in degrees from 0 to 180, or off, got {text!r}")
    return value


def quality_arg(text: str) -> int:
    """--quality: a whole number from 1 to 100."""
    if not text.strip().isdigit() or not 1 <= int(text) <= 100:
        raise argparse.ArgumentTypeError(f"expected a whole number from 1 to 100, got {text!r}")
    return int(text)


def positive_arg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def add_scene_options(p: argparse.ArgumentParser) -> None:
    """The flags that override what a scene input gives (shared by render, compare, ...)."""
    p.add_argument("--size", type=size_arg, metavar="WxH", help="image size in pixels")
    p.add_argument("--eye", type=vec3_arg, metavar="X,Y,Z", help="camera position")
    p.add_argument("--target", type=vec3_arg, metavar="X,Y,Z", help="point the camera looks at")
    p.add_argument("--up", type=vec3_arg, metavar="X,Y,Z", help="camera up direction")
    p.add_argument("--fov", type=float, metavar="DEG", help="vertical field of view in degrees")
    p.add_argument("--light", type=light_arg, action="append", metavar="X,Y,Z[:R,G,B]",
                   help="a point light (repeat for more); replaces the input's lights")
    p.add_argument("--near", type=positive_arg, metavar="D", help="near clip distance (default: "
                   "from the scene's bounds)")
    p.add_argument("--far", type=positive_arg, metavar="D", help="far clip distance (default: from "
                   "the scene's bounds)")
    for name in ("ka", "kd", "ks", "shininess"):
        p.add_argument(f"--{name}", type=float, help=f"material {name}")
    p.add_argument("--color", type=vec3_arg, metavar="R,G,B", help="material colour in [0, 1], where "
                   "the mesh has no vertex colours")
    p.add_argument("--ambient", type=vec3_arg, metavar="R,G,B", help="ambient light intensity (Ia)")
    p.add_argument("--background", type=vec3_arg, metavar="R,G,B", help="background colour in [0, 1]")
    p.add_argument("--crease", type=crease_arg, default=DEFAULT_CREASE, metavar="DEG|off",
                   help="mesh files: split vertices where faces meet at more than DEG degrees, so "
                   f"hard edges stay hard (default {DEFAULT_CREASE:g}; off: smooth everywhere)")


def input_scene(args) -> Tuple["Scene", Optional[str]]:
    """(the scene of args.input, or the built-in model, with the override flags applied;
    the shading the input names, or None). A scene file is read once, mesh and all."""
    from .io import load_scene

    shading = None
    if args.input is None:
        from .model import default_scene
        scene = default_scene()
    elif str(args.input).lower().endswith(".toml"):
        from .scenefile import read_scene_file
        read = read_scene_file(args.input)
        scene, shading = read.scene, read.shading
    else:
        scene = load_scene(args.input, crease_angle=getattr(args, "crease", DEFAULT_CREASE))
        if Path(args.input).suffix.lower() in MESH_SUFFIXES:
            scene = _reframed(scene, args)
    return apply_overrides(scene, args), shading


def _reframed(scene, args):
    """A mesh file's scene framed for the size and field of view the flags ask for (so the
    object fits the final picture, as a scene file's framing does)."""
    from .io import default_camera

    size, fov = getattr(args, "size", None), getattr(args, "fov", None)
    if size is None and fov is None:
        return scene
    width, height = size or (scene.camera.width, scene.camera.height)
    camera = default_camera(scene.mesh, width, height, fov if fov is not None else scene.camera.fov_y)
    return replace(scene, camera=camera)


def scene_from_args(args) -> "Scene":
    """The scene part of `input_scene`."""
    return input_scene(args)[0]


def apply_overrides(scene, args):
    """`scene` with the camera, lights, material and background flags of `args` applied."""
    cam = scene.camera
    changes = {}
    if getattr(args, "size", None):
        changes["width"], changes["height"] = args.size
        if cam.fov_x is not None:  # a pinhole camera: keep its vertical view, follow the new aspect
            changes["fov_x"] = None
    for flag, field in (("eye", "eye"), ("target", "target"), ("up", "up"), ("fov", "fov_y"),
                        ("near", "near"), ("far", "far")):
        value = getattr(args, flag, None)
        if value is not None:
            changes[field] = value
            if field == "fov_y":
                changes["fov_x"] = None
    if changes:
        cam = replace(cam, **changes)
    material = scene.material
    mat_changes = {k: getattr(args, k) for k in ("ka", "kd", "ks", "shininess", "color")
                   if getattr(args, k, None) is not None}
    if mat_changes:
        material = replace(material, **mat_changes)
    lights = tuple(args.light) if getattr(args, "light", None) else scene.lights
    background = args.background if getattr(args, "background", None) else scene.background
    ambient = args.ambient if getattr(args, "ambient", None) else scene.ambient
    return replace(scene, camera=cam, material=material, lights=lights, background=background,
                   ambient=ambient)


# -- commands ---------------------------------------------------------------------------------------

def cmd_render(args) -> int:
    from .io import image_format, save_image
    from .renderer import Renderer

    if args.quality is not None and image_format(args.output) == "PNG":
        raise GlphongError("--quality: applies to .jpg, .jpeg and .webp output, not to a PNG")
    scene, file_shading = input_scene(args)
    shading = args.shading or file_shading or "phong"
    start = time.perf_counter()
    with Renderer(args.backend, shader_dir=args.shaders, samples=args.samples) as renderer:
        # Every output format is 8-bit: read back bytes, never a float frame 4x their size.
        image = checked_render(renderer, scene, shading, args.allow_empty, dtype=np.uint8)
        backend = renderer.backend
    elapsed = time.perf_counter() - start
    if args.course_framing:
        mirror_in_place(image)  # CONVENTIONS 4: the course's mirror image
    save_image(image, args.output, quality=args.quality)
    h, w = image.shape[:2]
    print(f"{args.output}: {w}x{h} {shading} on {backend} in {elapsed * 1000:.0f} ms")
    return 0


def mirror_in_place(image: np.ndarray, rows: int = 256) -> None:
    """Flip `image` ((H, W, C)) left to right in place, `rows` rows at a time (no copy of
    the whole frame)."""
    for r in range(0, image.shape[0], rows):
        image[r:r + rows] = image[r:r + rows, ::-1].copy()


def checked_render(renderer, scene, shading: str, allow_empty: bool = False,
                   dtype=np.float32) -> np.ndarray:
    """`renderer.render` (float32, or uint8 by `dtype`), but a frame that shows nothing is
    an error unless `allow_empty`."""
    from .errors import EmptyImageWarning
    from .renderer import empty_image_message, nothing_drawn

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EmptyImageWarning)  # reported below, once
        image = renderer.render(scene, shading, dtype=dtype)
    if not allow_empty and nothing_drawn(image, scene.background):
        raise GlphongError(empty_image_message(scene) + "; --allow-empty writes it anyway")
    return image


def cmd_info(args) -> int:
    from .gpu.context import GL_BACKENDS
    from .renderer import Renderer
    from .errors import BackendUnavailable

    for name in GL_BACKENDS:
        try:
            with Renderer(name) as r:
                info = r.info
            print(f"{name}: {info['renderer']} | OpenGL {info['version']} | "
                  f"vendor {info['vendor']} | max size {info['max_renderbuffer_size']} | "
                  f"max samples {info['max_samples']}")
        except BackendUnavailable as exc:
            print(f"{name}: unavailable: {exc}")
    import numpy
    print(f"cpu: NumPy {numpy.__version__} oracle (always available)")
    return 0


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (and exit status 2), and a value
    that starts with a minus and a digit (``--eye -1,0,0``, ``--size -5x10``) is a value."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="glphong", description="Offscreen Phong/Gouraud rendering "
                           "of triangle meshes (GLSL on EGL/OSMesa, NumPy oracle).")
    parser.add_argument("--debug", action="store_true", help="show tracebacks (anywhere on the line)")
    parser.add_argument("--version", action="version", version=f"glphong {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True

    p = sub.add_parser("render", help="render a mesh or scene to an image file",
                       description="Render a mesh or scene to PNG, JPEG or WebP. Pictures follow the "
                       "main API's camera (OpenGL's look-at: world points to the camera's right are "
                       "on the picture's right). The course's own framing is the mirror image: the "
                       "course scene h3.npy's dog faces left here and right in `glphong demo "
                       "h3.npy`, which frames course files as the course does; --course-framing "
                       "gives the course's picture here too.")
    p.add_argument("input", nargs="?", help="mesh (OBJ, PLY, STL, OFF, GLB), course .npy or scene "
                   ".toml; the built-in model when omitted")
    p.add_argument("-o", "--output", required=True, type=output_arg, metavar="FILE",
                   help="image to write: .png, .jpg / .jpeg or .webp")
    p.add_argument("--quality", type=quality_arg, metavar="1-100",
                   help="JPEG and WebP quality (default 75)")
    p.add_argument("--shading", metavar="MODE", help="phong, gouraud, flat, or a mode of your own in "
                   "--shaders DIR (default: phong, or the scene file's)")
    p.add_argument("--backend", choices=BACKEND_CHOICES, default="auto")
    p.add_argument("--shaders", metavar="DIR", help="a folder of your own GLSL programs")
    p.add_argument("--samples", type=int, default=1, metavar="N",
                   help="multisample anti-aliasing, e.g. 4 (default 1: off); the CPU backend "
                   "reproduces the GPU's 4x sample points")
    p.add_argument("--course-framing", action="store_true", help="mirror left-right as the course's "
                   "framing does (glphong.course, glphong demo of a .npy)")
    p.add_argument("--allow-empty", action="store_true", help="write the image even when nothing "
                   "was drawn (every pixel the background)")
    add_scene_options(p)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("info", help="what each backend gives on this machine")
    p.set_defaults(func=cmd_info)

    # Sub-commands that live beside the features they drive.
    from . import demo, report
    from .tweak import cli as tweak_cli

    for module in (report, demo, tweak_cli):
        module.register(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    end = argv.index("--") if "--" in argv else len(argv)
    debug = "--debug" in argv[:end]  # accepted before or after the sub-command
    args = parser.parse_args([a for a in argv[:end] if a != "--debug"] + argv[end:])
    args.debug = debug
    try:
        return int(args.func(args) or 0)
    except GlphongError as exc:
        if args.debug:
            raise
        print(f"glphong {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"glphong {args.command}: interrupted", file=sys.stderr)
        return 130
    except MemoryError:  # where no size was known to name (a frame's own is an OutOfMemoryError)
        if args.debug:
            raise
        print(f"glphong {args.command}: error: out of memory", file=sys.stderr)
        return 1
    except OSError as exc:
        if args.debug:
            raise
        print(f"glphong {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
