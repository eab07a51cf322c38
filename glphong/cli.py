"""The ``glphong`` command line.

Every glphong error becomes one line on stderr and exit status 1 (``--debug`` shows the
traceback); output files are written atomically, so a failed command leaves none behind.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Optional, Sequence

from .errors import GlphongError
from .options import (BACKEND_CHOICES, add_scene_options, apply_overrides, input_scene,  # noqa: F401
                      light_arg, scene_from_args, size_arg, sun_arg, vec3_arg)


# -- commands ---------------------------------------------------------------------------------------

def cmd_render(args) -> int:
    from .io import save_png
    from .renderer import Renderer

    scene, file_shading = input_scene(args)
    shading = args.shading or file_shading or "phong"
    start = time.perf_counter()
    with Renderer(args.backend, shader_dir=args.shaders, samples=args.samples) as renderer:
        image = renderer.render(scene, shading)
        backend = renderer.backend
    elapsed = time.perf_counter() - start
    save_png(image, args.output)
    h, w = image.shape[:2]
    print(f"{args.output}: {w}x{h} {shading} on {backend} in {elapsed * 1000:.0f} ms")
    return 0


def cmd_info(args) -> int:
    from .errors import BackendUnavailable
    from .renderer import GL_BACKENDS, Renderer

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
