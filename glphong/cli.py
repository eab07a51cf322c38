"""The ``glphong`` command line.

Every glphong error becomes one line on stderr and exit status 1 (``--debug``, anywhere on
the line, shows the traceback); output files are written atomically (`glphong.output_files.write_file`),
so a failed command leaves none behind.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import re
import signal
import sys
import threading
import time
import warnings
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, cast

import numpy as np

from . import __version__
from .cli_options import (  # noqa: F401
    BACKEND_CHOICES,
    add_scene_options,
    apply_overrides,
    crease_arg,
    flags_named,
    input_scene,
    light_arg,
    output_arg,
    positive_arg,
    quality_arg,
    scene_from_args,
    size_arg,
    sun_arg,
    vec3_arg,
)
from .errors import GlphongError

if TYPE_CHECKING:
    from .frames import Frame
    from .scene import Scene


def add_output_options(p: argparse.ArgumentParser) -> None:
    """The flags of the channels beyond colour (docs/conventions.md section 11)."""
    g = p.add_argument_group("channels beyond colour (rendered in the same pass)")
    g.add_argument(
        "--transparent",
        action="store_true",
        help="transparent background: an RGBA PNG, alpha 0 where nothing is drawn",
    )
    g.add_argument(
        "--depth",
        metavar="FILE",
        help="write the depth map: .npy (float32 world units, "
        "inf where nothing), .png (16-bit, scale in the file), or .exr",
    )
    g.add_argument(
        "--normals",
        metavar="FILE",
        help="write the world normals: .png ((n + 1) / 2, black where nothing) or .npy",
    )
    g.add_argument(
        "--ids", metavar="FILE", help="write the object ids: .png (indexed, id + 1, 0 where nothing) or .npy"
    )


def output_channels(scene: Scene, args) -> tuple[Scene, tuple[str, ...] | None]:
    """(`scene`, transparent where --transparent asks, and the channels to render: None for
    colour alone). Every output name is checked before anything is rendered."""
    from .channels import DEPTH_SUFFIXES, ID_SUFFIXES, NORMAL_SUFFIXES, check_suffix

    if args.transparent:
        if args.background is not None:
            raise GlphongError(
                "--background: expected no background colour with --transparent "
                "(the background is left transparent), got one"
            )
        scene = replace(scene, background=np.zeros(3), background_alpha=0.0)
    names = ["color"] + (["alpha"] if scene.transparent else [])
    if scene.transparent:
        from .images import image_format

        if image_format(args.output) != "PNG":
            raise GlphongError(
                f"-o: a transparent picture is written as an RGBA PNG, got "
                f"{str(args.output)!r} (JPEG keeps no alpha; use .png)"
            )
    for flag, channel, suffixes in (
        ("depth", "depth", DEPTH_SUFFIXES),
        ("normals", "normal", NORMAL_SUFFIXES),
        ("ids", "object_id", ID_SUFFIXES),
    ):
        if getattr(args, flag) is not None:
            check_suffix(getattr(args, flag), suffixes, f"--{flag}")
            names.append(channel)
    return scene, None if names == ["color"] else tuple(names)


# -- commands ---------------------------------------------------------------------------------------


def cmd_render(args) -> int:
    from .images import image_format, save_image
    from .renderer import Renderer

    if args.quality is not None and image_format(args.output) == "PNG":
        raise GlphongError("--quality: applies to .jpg, .jpeg and .webp output, not to a PNG")
    scene, file_shading = input_scene(args)
    shading = args.shading or file_shading or "phong"
    scene, outputs = output_channels(scene, args)
    from .output_files import check_writable, remove_stale_temporaries_of

    for flag, value in (
        ("-o", args.output),
        ("--depth", args.depth),
        ("--normals", args.normals),
        ("--ids", args.ids),
    ):
        if value is not None:  # all of them before anything is drawn or written
            check_writable(value, flag)
    start = time.perf_counter()
    named = flags_named(args, ("shaders", "samples"))  # their errors name --shaders, --samples
    with named, Renderer(args.backend, shader_dir=args.shaders, samples=args.samples) as renderer:
        # Every output format is 8-bit: read back bytes, never a float frame 4x their size.
        result = checked_render(renderer, scene, shading, args.allow_empty, outputs, dtype=np.uint8)
        backend = renderer.backend
    elapsed = time.perf_counter() - start
    if args.course_framing:  # docs/conventions.md section 4: the course's mirror image
        result = _mirrored(result)
    written: Sequence = [args.output]
    if outputs is None:
        image = result
        save_image(image, args.output, quality=args.quality)
    else:
        from .channels import save_frame

        frame = cast("Frame", result)
        image = frame.color
        with_alpha = "alpha" in frame
        if with_alpha and scene.background_alpha > 0:  # a partly transparent background
            from .frames import Frame

            a = frame["alpha"]
            frame = Frame({**frame, "alpha": a + (1 - a) * np.float32(scene.background_alpha)})
        # Every file name is checked before the first is written; a colour picture without
        # alpha goes through save_image like any other (its suffix picks the format).
        written = save_frame(
            frame,
            args.output if with_alpha else None,
            depth=args.depth,
            normals=args.normals,
            ids=args.ids,
            premultiplied=not np.any(scene.background),
        )  # over black: premultiplied
        if not with_alpha:
            save_image(image, args.output, quality=args.quality)
            written = (args.output, *written)
    for path in written:  # what a render killed while writing these left beside them
        remove_stale_temporaries_of(path)
    h, w = image.shape[:2]
    print(f"{', '.join(map(str, written))}: {w}x{h} {shading} on {backend} in {elapsed * 1000:.0f} ms")
    return 0


def mirror_in_place(image: np.ndarray, rows: int = 256) -> None:
    """Flip `image` ((H, W) or (H, W, C)) left to right in place, `rows` rows at a time (no
    copy of the whole frame)."""
    for r in range(0, image.shape[0], rows):
        image[r : r + rows] = image[r : r + rows, ::-1].copy()


def checked_render(
    renderer,
    scene,
    shading: str,
    allow_empty: bool = False,
    outputs: Sequence[str] | None = None,
    dtype=np.float32,
):
    """`renderer.render` (a colour array, float32 or uint8 by `dtype`, or a Frame of
    `outputs`), but a frame that shows nothing is an error unless `allow_empty`."""
    from .errors import EmptyImageWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", EmptyImageWarning)  # reported below, once
        result = renderer.render(scene, shading, outputs=outputs, dtype=dtype)
    empty = [w for w in caught if issubclass(w.category, EmptyImageWarning)]
    if empty and not allow_empty:
        raise GlphongError(f"{empty[0].message}; --allow-empty writes it anyway")
    return result


def _mirrored(result):
    """A colour array or a Frame mirrored left-right (the course's framing)."""
    from .frames import Frame

    if isinstance(result, Frame):
        return Frame({name: np.ascontiguousarray(a[:, ::-1]) for name, a in result.items()})
    mirror_in_place(result)
    return result


def cmd_info(args) -> int:
    from .errors import BackendUnavailable
    from .renderer import GL_BACKENDS, Renderer

    for name in GL_BACKENDS:
        try:
            with Renderer(name) as r:
                info = r.info
            print(
                f"{name}: {info['renderer']} | OpenGL {info['version']} | "
                f"vendor {info['vendor']} | max size {info['max_renderbuffer_size']} | "
                f"max samples {info['max_samples']}"
            )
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

    def parse_args(self, args=None, namespace=None):
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            self.unrecognized(parsed, extras)
        return parsed

    def unrecognized(self, parsed, extras: Sequence[str]) -> None:
        """A usage error for `extras`, from the sub-command's parser where there is one (so
        that it points at ``glphong render --help``), suggesting the option nearest each
        misspelled one ("--shadding": did you mean --shading?)."""
        parser: argparse.ArgumentParser = self
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                parser = action.choices.get(str(getattr(parsed, action.dest, None)), self)
        options = [s for a in parser._actions for s in a.option_strings if s.startswith("--")]
        hints = []
        for extra in extras:
            if extra.startswith("--"):
                near = difflib.get_close_matches(extra.split("=", 1)[0], options, n=1)
                hints += [f"did you mean {near[0]}?"] if near else []
        parser.error(f"unrecognized arguments: {' '.join(extras)}" + "".join(f"; {h}" for h in hints))


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="glphong",
        description="Offscreen Phong/Gouraud rendering "
        "of triangle meshes (GLSL on EGL/OSMesa, NumPy oracle).",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks (anywhere on the line)")
    parser.add_argument("--version", action="version", version=f"glphong {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True

    p = sub.add_parser(
        "render",
        help="render a mesh or scene to an image file",
        description="Render a mesh or scene to PNG, JPEG or WebP. Pictures follow the "
        "main API's camera (OpenGL's look-at: world points to the camera's right are "
        "on the picture's right). The course's own framing is the mirror image: the "
        "course scene h3.npy's dog faces left here and right in `glphong demo "
        "h3.npy`, which frames course files as the course does; --course-framing "
        "gives the course's picture here too.",
    )
    p.add_argument(
        "input",
        nargs="?",
        help="mesh (OBJ, PLY, STL, OFF, GLB), course .npy or scene .toml; the built-in model when omitted",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        type=output_arg,
        metavar="FILE",
        help="image to write: .png, .jpg / .jpeg or .webp",
    )
    p.add_argument("--quality", type=quality_arg, metavar="1-100", help="JPEG and WebP quality (default 75)")
    p.add_argument(
        "--shading",
        metavar="MODE",
        help="phong, gouraud, flat, or a mode of your own in "
        "--shaders DIR (default: phong, or the scene file's)",
    )
    p.add_argument("--backend", choices=BACKEND_CHOICES, default="auto")
    p.add_argument("--shaders", metavar="DIR", help="a folder of your own GLSL programs")
    p.add_argument(
        "--samples",
        type=int,
        default=1,
        metavar="N",
        help="multisample anti-aliasing, e.g. 4 (default 1: off); the CPU backend "
        "reproduces the GPU's 4x sample points",
    )
    p.add_argument(
        "--course-framing",
        action="store_true",
        help="mirror left-right as the course's framing does (glphong.course, glphong demo of a .npy)",
    )
    p.add_argument(
        "--allow-empty",
        action="store_true",
        help="write the image even when nothing was drawn (every pixel the background)",
    )
    add_scene_options(p)
    add_output_options(p)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("info", help="what each backend gives on this machine")
    p.set_defaults(func=cmd_info)

    # Sub-commands that live beside the features they drive.
    from . import compare_cli, demo
    from .batch import cli as batch_cli
    from .tweak import cli as tweak_cli

    for module in (compare_cli, demo, tweak_cli, batch_cli):
        module.register(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (``kill``, ``timeout``, systemd, Slurm): the command stops as on Ctrl-C,
    leaving only whole files, and exits with status 143 (128 + SIGTERM)."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated


@contextlib.contextmanager
def _sigterm_stops():
    """SIGTERM raises `Terminated` in the main thread while the command runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    end = argv.index("--") if "--" in argv else len(argv)
    debug = "--debug" in argv[:end]  # accepted before or after the sub-command
    args = parser.parse_args([a for a in argv[:end] if a != "--debug"] + argv[end:])
    args.debug = debug
    shown = warnings.showwarning
    warnings.showwarning = _one_line_warnings(args.command)
    try:
        with _sigterm_stops():
            return int(args.func(args) or 0)
    except GlphongError as exc:
        if args.debug:
            raise
        print(f"glphong {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except Terminated:
        print(f"glphong {args.command}: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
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
    finally:
        warnings.showwarning = shown


def _one_line_warnings(command: str):
    """A `warnings.showwarning` that prints each warning once, as one line
    ``glphong COMMAND: warning: MESSAGE`` (no category, source file or code line)."""
    seen: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        if text in seen:
            return
        seen.add(text)
        print(f"glphong {command}: warning: {text}", file=file or sys.stderr)

    return show


if __name__ == "__main__":
    sys.exit(main())
