"""``glphong batch`` and ``glphong turntable``: the command line of glphong.batch."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import GlphongError


def shard_arg(text: str) -> tuple:
    try:
        k, n = (int(p) for p in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected K/N such as 0/4, got {text!r}") from None
    if n < 1 or not 0 <= k < n:
        raise argparse.ArgumentTypeError(f"expected 0 <= K < N, got {text!r}")
    return k, n


def count_arg(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a number of views >= 1, got {text!r}")
    return n


def devices_arg(text: str) -> list:
    try:
        values = [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        values = []
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError(f"expected EGL device indices such as 0,1, got {text!r}")
    return values


def _add_look(p: argparse.ArgumentParser, default_size: str) -> None:
    from ..cli_options import light_arg, size_arg, sun_arg

    p.add_argument(
        "--size",
        type=size_arg,
        default=size_arg(default_size),
        metavar="WxH",
        help=f"image size in pixels (default {default_size})",
    )
    p.add_argument(
        "--shading", metavar="MODE", help="phong, gouraud or flat (default: the scene file's, else phong)"
    )
    p.add_argument(
        "--fov",
        type=float,
        metavar="DEG",
        help="vertical field of view in degrees "
        "(default 35); the distance frames each model's bounding sphere in it",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=1,
        metavar="K",
        help="multisample anti-aliasing on the GPU (default 1: off)",
    )
    p.add_argument("--backend", choices=("auto", "egl", "osmesa", "cpu"), default="auto")
    p.add_argument(
        "--light",
        type=light_arg,
        action="append",
        metavar="X,Y,Z[:R,G,B]",
        help="a point light at X,Y,Z in world space (repeat for more); the lights given replace "
        "each model's (default: the model's own, fixed in the world)",
    )
    p.add_argument(
        "--sun",
        type=sun_arg,
        action="append",
        metavar="X,Y,Z[:R,G,B]",
        help="a directional light travelling along X,Y,Z in world space, added to the model's "
        "lights or to --light's (repeat for more)",
    )
    p.add_argument(
        "--shadows",
        action="store_true",
        help="every light casts shadows (docs/conventions.md section 13)",
    )


def _lights(args) -> dict:
    """The lights keywords of --light (they replace the model's) and --sun (added to them)."""
    return {
        "lights": tuple(args.light) if args.light else None,
        "added_lights": tuple(args.sun or ()),
        "shadows": bool(args.shadows),
    }


def register(subparsers) -> None:
    """Add the ``batch`` and ``turntable`` sub-commands to the ``glphong`` argument parser."""
    p = subparsers.add_parser(
        "batch", help="render many views of many models to image files with their cameras (transforms.json)"
    )
    p.add_argument(
        "models",
        nargs="*",
        help="mesh, course .npy or scene .toml files, folders of "
        "them (searched recursively), or .txt files listing paths",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        help="output folder: DIR/<name>/images/00000.png ..., DIR/<name>/transforms.json, DIR/manifest.jsonl",
    )
    views = p.add_mutually_exclusive_group()
    views.add_argument(
        "--orbit", type=count_arg, metavar="N", help="N views evenly spaced around y (the default: 24)"
    )
    views.add_argument("--random", type=count_arg, metavar="N", help="N views uniform on the sphere")
    views.add_argument("--views", metavar="FILE", help="a JSON list of {eye, target, up, fov}")
    p.add_argument(
        "--elevation", type=float, default=20.0, metavar="DEG", help="the orbit's elevation (default 20)"
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="the seed of --random's views, --split's shuffle and --randomize (default 0)",
    )
    p.add_argument("--hemisphere", action="store_true", help="--random views from above only (y >= 0)")
    _add_look(p, "512x512")
    p.add_argument("--shaders", metavar="DIR", help="a folder of your own GLSL programs")
    p.add_argument(
        "--outputs",
        default="color",
        metavar="LIST",
        help="channels to write, comma-separated, from color,alpha,depth,normal,object_id (default "
        "color; colour is written whether named or not): alpha makes images/ RGBA, the others go "
        "to depth/, normals/, ids/",
    )
    p.add_argument(
        "--depth-format",
        choices=("npy", "png"),
        default="npy",
        help="depth files: npy (float32, world units) or png (16-bit, scale in the file; default npy)",
    )
    p.add_argument(
        "--png-level",
        type=int,
        metavar="0-9",
        help="zlib level of the PNGs (default 1, chosen by bench/batch.py --png-levels)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="worker processes, each with its own renderer (default 1)",
    )
    p.add_argument(
        "--model-timeout",
        type=float,
        metavar="SECONDS",
        help="most time one model may take (default: no limit); a model over it is recorded as "
        "failed, its worker replaced, and the others go on",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=0,
        metavar="N",
        help="PNG encoding threads per worker (default: the machine's cores, at most 4)",
    )
    p.add_argument(
        "--devices",
        type=devices_arg,
        metavar="0,1,...",
        help="EGL devices the workers spread over (default: every GPU EGL lists)",
    )
    p.add_argument("--engine", choices=("local", "ray"), default="local")
    p.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="a Ray cluster to join (auto: the running one); default a local Ray",
    )
    p.add_argument(
        "--gather",
        action="store_true",
        help="with --engine ray: send the frames back and write them here (no shared file system needed)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="skip views whose files are complete; refused where a folder was made with other "
        "settings (its batch.json)",
    )
    p.add_argument(
        "--shard",
        type=shard_arg,
        metavar="K/N",
        help="render every N-th model from the K-th (0-based) and write manifest-K-of-N.jsonl",
    )
    p.add_argument(
        "--merge", metavar="DIR", help="join DIR's shard manifests into DIR/manifest.jsonl and stop"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    from .datasets import add_arguments

    add_arguments(p)
    p.set_defaults(func=cmd_batch)

    p = subparsers.add_parser("turntable", help="an orbit of a model as a looping GIF or an MP4")
    p.add_argument("model", help="mesh, course .npy or scene .toml file")
    p.add_argument("-o", "--output", required=True, help="spin.gif or spin.mp4")
    p.add_argument("--frames", type=int, default=120, help="frames in one turn (default 120)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument(
        "--elevation", type=float, default=20.0, metavar="DEG", help="the orbit's elevation (default 20)"
    )
    _add_look(p, "512x512")
    p.set_defaults(func=cmd_turntable)


def _views(args):
    from .views import load_views, orbit, random_views

    if args.views:
        return load_views(args.views)
    if args.random is not None:
        return random_views(args.random, seed=args.seed, hemisphere=args.hemisphere)
    return orbit(24 if args.orbit is None else args.orbit, elevation=args.elevation)


def cmd_batch(args: argparse.Namespace) -> int:
    from .datasets import dataset_options
    from .engine import BatchOptions
    from .models import render_models
    from .views import DEFAULT_FOV
    from .writing import DEFAULT_PNG_LEVEL, merge_manifests

    if args.merge:
        folder = Path(args.merge)
        if not folder.is_dir():
            raise GlphongError(f"--merge: expected an output folder, got {args.merge!r}")
        records = merge_manifests(folder)
        if records is None:
            raise GlphongError(f"--merge: no shard manifests (manifest-K-of-N.jsonl) in {folder}")
        failed = sum(r.get("status") != "ok" for r in records)
        print(f"{folder / 'manifest.jsonl'}: {len(records)} models, {failed} failed")
        return 1 if failed else 0
    if not args.models:
        raise GlphongError("models: expected at least one model file, folder or list")
    if not args.output:
        raise GlphongError("-o/--output: expected the output folder")
    if args.gather and args.engine != "ray":
        raise GlphongError("--gather: only with --engine ray")
    w, h = args.size
    options = BatchOptions(
        width=w,
        height=h,
        shading=args.shading,
        fov=args.fov or DEFAULT_FOV,
        samples=args.samples,
        backend=args.backend,
        shader_dir=args.shaders,
        outputs=tuple(o.strip() for o in args.outputs.split(",")),
        depth_format=args.depth_format,
        png_level=DEFAULT_PNG_LEVEL if args.png_level is None else args.png_level,
        resume=args.resume,
        threads=args.threads,
        **_lights(args),
        **dataset_options(args),
    )
    result = render_models(
        args.models,
        args.output,
        _views(args),
        options,
        workers=args.workers,
        devices=args.devices,
        engine=args.engine,
        shard=args.shard,
        ray_address=args.ray_address,
        gather=args.gather,
        quiet=args.quiet,
        model_timeout=args.model_timeout,
    )
    if not args.quiet:
        print(f"glphong batch: {result.summary()} -> {args.output}")
    failed = result.failed
    if failed:
        first = failed[0]
        error = (
            first["error"]
            if first["error"].startswith(first["input"])
            else f"{first['input']}: {first['error']}"
        )
        print(
            f"glphong batch: {len(failed)} of {len(result.records)} models failed (see "
            f"{Path(args.output) / 'manifest.jsonl'}); first: {error}",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_turntable(args: argparse.Namespace) -> int:
    from .turntable import turntable
    from .views import DEFAULT_FOV

    w, h = args.size
    path = turntable(
        args.model,
        args.output,
        frames=args.frames,
        fps=args.fps,
        width=w,
        height=h,
        elevation=args.elevation,
        shading=args.shading,
        fov=args.fov or DEFAULT_FOV,
        samples=args.samples,
        backend=args.backend,
        **_lights(args),
    )
    print(f"{path}: {args.frames} frames {w}x{h} at {args.fps:g} fps")
    return 0
