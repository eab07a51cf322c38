"""``glphong compare``: one scene rendered on the GPU and by the CPU oracle, the figures
printed and GPU | CPU | heat map written side by side (CONVENTIONS 6); the channels beyond
colour (alpha, depth, normal, object id) are measured against CONVENTIONS 11 too."""

from __future__ import annotations

import argparse
import time
from typing import TYPE_CHECKING, cast

from .gpu.context import GL_BACKENDS

if TYPE_CHECKING:
    from .compare import ChannelAgreement
    from .frame import Frame
    from .scene import Scene

#: CONVENTIONS 6: at least 99.5% of pixels within 2/255.
DEFAULT_TOL_STEPS = 2.0
DEFAULT_MAX_FRAC = 0.005


def register(subparsers) -> None:
    """Add the ``compare`` sub-command to the ``glphong`` argument parser."""
    from .cli import add_scene_options
    from .renderer import SHADINGS

    p = subparsers.add_parser("compare", help="render on the GPU and on the CPU oracle and "
                              "report how far apart they are")
    p.add_argument("input", nargs="?", help="mesh, course .npy or scene .toml; the built-in "
                   "model when omitted")
    p.add_argument("-o", "--output", required=True, help="PNG file to write: GPU | CPU | heat map")
    p.add_argument("--shading", choices=SHADINGS, help="default: phong (or the scene file's)")
    p.add_argument("--backend", choices=("auto",) + GL_BACKENDS, default="auto",
                   help="the GL backend for the GPU side (auto: EGL, then OSMesa)")
    p.add_argument("--tol", type=float, default=DEFAULT_TOL_STEPS, metavar="STEPS",
                   help="per-pixel tolerance in 1/255 steps (default 2)")
    p.add_argument("--max-frac", type=float, default=DEFAULT_MAX_FRAC, metavar="F",
                   help="largest fraction of pixels allowed over the tolerance (default 0.005)")
    p.add_argument("--check", action="store_true",
                   help="exit with status 1 when more pixels than --max-frac are over --tol, or "
                   "over a channel's tolerance")
    add_scene_options(p)
    p.set_defaults(func=cmd_compare)


def cmd_compare(args: argparse.Namespace) -> int:
    from .cli import input_scene
    from .compare import compare, side_by_side
    from .cpu import render_cpu
    from .io import save_png

    scene, file_shading = input_scene(args)
    shading = args.shading or file_shading or "phong"
    from .renderer import Renderer

    # Never the CPU fallback for the GPU side: that would compare the oracle with itself.
    with Renderer(args.backend, cpu_fallback=False) as renderer:
        start = time.perf_counter()
        gpu = renderer.render(scene, shading)
        gpu_s = time.perf_counter() - start
        info = renderer.info
    start = time.perf_counter()
    cpu = render_cpu(scene, shading)
    cpu_s = time.perf_counter() - start
    diff = compare(gpu, cpu)
    save_png(side_by_side(gpu, cpu, diff), args.output)

    tol = args.tol / 255
    frac = diff.frac_over(tol)
    ok = frac <= args.max_frac
    h, w = gpu.shape[:2]
    print(f"{args.output}: GPU | CPU | heat map, {w}x{h} {shading}")
    print(f"GPU  {info.get('backend')}: {info.get('renderer')}  {gpu_s * 1000:.0f} ms")
    print(f"CPU  NumPy oracle  {cpu_s * 1000:.0f} ms")
    print(f"max_abs   {diff.max_abs:.5f} ({diff.max_abs * 255:.1f}/255)")
    print(f"mean_abs  {diff.mean_abs:.6f} ({diff.mean_abs * 255:.3f}/255)")
    print(f"psnr      {diff.psnr:.2f} dB")
    print(f"over {args.tol:g}/255: {100 * frac:.3f}% of pixels (limit {100 * args.max_frac:.2f}%): "
          f"{'within' if ok else 'OVER'}")
    for name, agreement in channel_agreement(scene, shading, args.backend).items():
        within = agreement.ok(1 - args.max_frac)
        ok = ok and within
        print(f"{name:<9} {agreement.summary()} (limit {100 * (1 - args.max_frac):.2f}%): "
              f"{'within' if within else 'OVER'}")
    return 0 if ok or not args.check else 1


def channel_agreement(scene: Scene, shading: str, backend: str = "auto") -> dict[str, ChannelAgreement]:
    """{channel: `glphong.compare.ChannelAgreement`} of alpha, depth, normal and object id of
    `scene` drawn by the GL `backend` against the oracle (CONVENTIONS 11). One sample a pixel,
    where the oracle defines those channels, whatever the colour comparison uses; a pass of
    its own on each side, so the colour figures are those of the plain colour render."""
    from .compare import compare_channels
    from .renderer import Renderer

    outputs = ("alpha", "depth", "normal", "object_id")
    with Renderer(backend, cpu_fallback=False) as renderer:
        gpu = renderer.render(scene, shading, outputs=outputs)
    with Renderer("cpu") as oracle:
        cpu = oracle.render(scene, shading, outputs=outputs)
    return compare_channels(cast("Frame", gpu), cast("Frame", cpu))
