"""The ``glphong`` command line.

Every glphong error becomes one line on stderr and exit status 1 (``--debug`` shows the
traceback); output files are written atomically, so a failed command leaves none behind.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from typing import TYPE_CHECKING, Optional, Sequence, Tuple, cast

from .errors import GlphongError

if TYPE_CHECKING:
    from .frame import Frame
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

    pos, _, color = text.partition(":")
    position = _floats(pos, 3, "a light position x,y,z")
    intensity = _floats(color, 3, "a light colour r,g,b") if color else (1.0, 1.0, 1.0)
    try:
        return PointLight(position, intensity)
    except GlphongError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_scene_options(p: argparse.ArgumentParser) -> None:
    """The flags that override what a scene input gives (shared by render, compare, ...)."""
    p.add_argument("--size", type=size_arg, metavar="WxH", help="image size in pixels")
    p.add_argument("--eye", type=vec3_arg, metavar="X,Y,Z", help="camera position")
    p.add_argument("--target", type=vec3_arg, metavar="X,Y,Z", help="point the camera looks at")
    p.add_argument("--up", type=vec3_arg, metavar="X,Y,Z", help="camera up direction")
    p.add_argument("--fov", type=float, metavar="DEG", help="vertical field of view in degrees")
    p.add_argument("--light", type=light_arg, action="append", metavar="X,Y,Z[:R,G,B]",
                   help="a point light (repeat for more); replaces the input's lights")
    for name in ("ka", "kd", "ks", "shininess"):
        p.add_argument(f"--{name}", type=float, help=f"material {name}")
    p.add_argument("--background", type=vec3_arg, metavar="R,G,B", help="background colour in [0, 1]")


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
        scene = load_scene(args.input)
    return apply_overrides(scene, args), shading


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
    for flag, field in (("eye", "eye"), ("target", "target"), ("up", "up"), ("fov", "fov_y")):
        value = getattr(args, flag, None)
        if value is not None:
            changes[field] = value
            if field == "fov_y":
                changes["fov_x"] = None
    if changes:
        cam = replace(cam, **changes)
    material = scene.material
    mat_changes = {k: getattr(args, k) for k in ("ka", "kd", "ks", "shininess")
                   if getattr(args, k, None) is not None}
    if mat_changes:
        material = replace(material, **mat_changes)
    lights = tuple(args.light) if getattr(args, "light", None) else scene.lights
    background = args.background if getattr(args, "background", None) else scene.background
    return replace(scene, camera=cam, material=material, lights=lights, background=background)


def add_output_options(p: argparse.ArgumentParser) -> None:
    """The flags of the channels beyond colour (docs/conventions.md section 11)."""
    g = p.add_argument_group("channels beyond colour (rendered in the same pass)")
    g.add_argument("--transparent", action="store_true",
                   help="transparent background: an RGBA PNG, alpha 0 where nothing is drawn")
    g.add_argument("--depth", metavar="FILE", help="write the depth map: .npy (float32 world units, "
                   "inf where nothing), .png (16-bit, scale in the file), or .exr")
    g.add_argument("--normals", metavar="FILE", help="write the world normals: .png ((n + 1) / 2, "
                   "black where nothing) or .npy")
    g.add_argument("--ids", metavar="FILE", help="write the object ids: .png (indexed, id + 1, 0 "
                   "where nothing) or .npy")


def output_channels(scene: Scene, args) -> tuple[Scene, tuple[str, ...] | None]:
    """(`scene`, transparent where --transparent asks, and the channels to render: None for
    colour alone). Every output name is checked before anything is rendered."""
    import numpy as np

    from .channels import DEPTH_SUFFIXES, ID_SUFFIXES, NORMAL_SUFFIXES, check_suffix

    if args.transparent:
        if args.background is not None:
            raise GlphongError("--background: expected no background colour with --transparent "
                               "(the background is left transparent), got one")
        scene = replace(scene, background=np.zeros(3), background_alpha=0.0)
    names = ["color"] + (["alpha"] if scene.transparent else [])
    for flag, channel, suffixes in (("depth", "depth", DEPTH_SUFFIXES),
                                    ("normals", "normal", NORMAL_SUFFIXES),
                                    ("ids", "object_id", ID_SUFFIXES)):
        if getattr(args, flag) is not None:
            check_suffix(getattr(args, flag), suffixes, f"--{flag}")
            names.append(channel)
    return scene, None if names == ["color"] else tuple(names)


# -- commands ---------------------------------------------------------------------------------------

def cmd_render(args) -> int:
    from .io import save_png
    from .renderer import Renderer

    scene, file_shading = input_scene(args)
    shading = args.shading or file_shading or "phong"
    scene, outputs = output_channels(scene, args)
    start = time.perf_counter()
    with Renderer(args.backend, shader_dir=args.shaders, samples=args.samples) as renderer:
        if outputs is None:
            image = renderer.render(scene, shading)
        else:
            frame = cast("Frame", renderer.render(scene, shading, outputs=outputs))
        backend = renderer.backend
    elapsed = time.perf_counter() - start
    written: Sequence = [args.output]
    if outputs is None:
        save_png(image, args.output)
    else:
        from .channels import save_frame
        written = save_frame(frame, args.output, depth=args.depth, normals=args.normals, ids=args.ids,
                             premultiplied=not scene.background.any())  # over black: premultiplied
        image = frame.color
    h, w = image.shape[:2]
    print(f"{', '.join(map(str, written))}: {w}x{h} {shading} on {backend} in {elapsed * 1000:.0f} ms")
    return 0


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
    """argparse, but a usage error is one line on stderr (and exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="glphong", description="Offscreen Phong/Gouraud rendering "
                           "of triangle meshes (GLSL on EGL/OSMesa, NumPy oracle).")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True

    p = sub.add_parser("render", help="render a mesh or scene to PNG")
    p.add_argument("input", nargs="?", help="mesh (OBJ, PLY, STL, OFF, GLB), course .npy or scene "
                   ".toml; the built-in model when omitted")
    p.add_argument("-o", "--output", required=True, help="PNG file to write")
    p.add_argument("--shading", metavar="MODE", help="phong, gouraud, flat, or a mode of your own in "
                   "--shaders DIR (default: phong, or the scene file's)")
    p.add_argument("--backend", choices=BACKEND_CHOICES, default="auto")
    p.add_argument("--shaders", metavar="DIR", help="a folder of your own GLSL programs")
    p.add_argument("--samples", type=int, default=1, metavar="N",
                   help="multisample anti-aliasing on the GPU, e.g. 4 (default 1: off)")
    add_scene_options(p)
    add_output_options(p)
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
    args = parser.parse_args(argv)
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
    except OSError as exc:
        if args.debug:
            raise
        print(f"glphong {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
