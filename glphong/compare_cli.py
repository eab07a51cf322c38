"""``glphong compare``: one scene rendered on the GPU and by the CPU oracle, the figures
printed and GPU | CPU | heat map written side by side (docs/conventions.md section 6); the channels beyond
colour (alpha, depth, normal, object id) are measured against docs/conventions.md section 11 too."""

from __future__ import annotations

import argparse
import math
import time
from typing import TYPE_CHECKING, cast

import numpy as np

from .compare import Diff, heat_colors
from .renderer import GL_BACKENDS

if TYPE_CHECKING:
    from .compare import ChannelAgreement
    from .frames import Frame
    from .scene import Scene

#: docs/conventions.md section 6: at least 99.5% of pixels within 2/255.
DEFAULT_TOL_STEPS = 2.0
DEFAULT_MAX_FRAC = 0.005


def register(subparsers) -> None:
    """Add the ``compare`` sub-command to the ``glphong`` argument parser."""
    from .cli_options import add_scene_options, output_arg
    from .renderer import SHADINGS

    p = subparsers.add_parser(
        "compare", help="render on the GPU and on the CPU oracle and report how far apart they are"
    )
    p.add_argument(
        "input", nargs="?", help="mesh, course .npy or scene .toml; the built-in model when omitted"
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        type=output_arg,
        metavar="FILE",
        help="image to write (.png, .jpg, .webp): GPU | CPU | heat map, labelled, with "
        "the heat map's colour scale",
    )
    p.add_argument("--shading", choices=SHADINGS, help="default: phong (or the scene file's)")
    p.add_argument(
        "--backend",
        choices=("auto",) + GL_BACKENDS,
        default="auto",
        help="the GL backend for the GPU side (auto: EGL, then OSMesa)",
    )
    p.add_argument(
        "--tol",
        type=_tolerance,
        default=DEFAULT_TOL_STEPS,
        metavar="STEPS",
        help="per-pixel tolerance in 1/255 steps, >= 0 (default 2)",
    )
    p.add_argument(
        "--max-frac",
        type=_fraction,
        default=DEFAULT_MAX_FRAC,
        metavar="F",
        help="largest fraction of pixels allowed over the tolerance, in [0, 1] (default 0.005)",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=1,
        metavar="N",
        help="samples a pixel on both sides (1 or 4: the oracle reproduces the GPU's 4x)",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="exit with status 1 when more pixels than --max-frac are over --tol, or "
        "over a channel's tolerance",
    )
    add_scene_options(p)
    p.set_defaults(func=cmd_compare)


def _number(text: str, low: float, high: float, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


def _tolerance(text: str) -> float:
    return _number(text, 0.0, 255.0, "a tolerance from 0 to 255 steps of 1/255")


def _fraction(text: str) -> float:
    return _number(text, 0.0, 1.0, "a fraction from 0 to 1")


#: Report picture layout in pixels: the label strip above the panels, the colour bar below.
LABEL_H, BAR_H, BAR_TEXT_H, PAD = 22, 12, 18, 6


def report_picture(
    gpu: np.ndarray, cpu: np.ndarray, diff: Diff, gpu_label: str = "GPU", cpu_label: str = "CPU oracle"
) -> np.ndarray:
    """GPU | CPU | heat map, each labelled above, and under the heat map its colour scale
    (black = equal, white = `Diff.heat_scale` or more, in 1/255 steps): (h, w, 3) uint8."""
    from PIL import Image, ImageDraw

    from .demo import _font
    from .images import to_uint8

    top = diff.heat_scale()
    panels = [np.clip(gpu, 0, 1), np.clip(cpu, 0, 1), diff.heatmap(top)]
    h, w = gpu.shape[:2]
    sheet = Image.new("RGB", (3 * w + 4 * PAD, LABEL_H + h + PAD + BAR_H + BAR_TEXT_H + PAD), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    font = _font(13)
    labels = (gpu_label, cpu_label, "|GPU - CPU|, largest channel")
    for k, (panel, label) in enumerate(zip(panels, labels)):
        x = PAD + k * (w + PAD)
        draw.text((x, 4), label, fill=(0, 0, 0), font=font)
        sheet.paste(Image.fromarray(to_uint8(panel), "RGB"), (x, LABEL_H))
    x0, y0 = PAD + 2 * (w + PAD), LABEL_H + h + PAD
    bar = heat_colors(np.broadcast_to(np.linspace(0, 1, w), (BAR_H, w)))
    sheet.paste(Image.fromarray(to_uint8(bar), "RGB"), (x0, y0))
    draw.rectangle((x0 - 1, y0 - 1, x0 + w, y0 + BAR_H), outline=(120, 120, 120))
    ticks = [(0.0, "0"), (0.5, f"{top * 255 / 2:.3g}"), (1.0, f"{top * 255:.3g}/255+")]
    for t, text in ticks:
        width = draw.textlength(text, font=font)
        x = min(max(x0 + t * w - width / 2, x0), x0 + w - width)
        draw.text((x, y0 + BAR_H + 2), text, fill=(0, 0, 0), font=font)
    return np.asarray(sheet)


def cmd_compare(args: argparse.Namespace) -> int:
    from .cli_options import input_scene
    from .compare import compare
    from .cpu.multisample import render_cpu_multisample, sample_offsets
    from .images import save_image

    scene, file_shading = input_scene(args)
    shading = args.shading or file_shading or "phong"
    from .renderer import Renderer

    # Never the CPU fallback for the GPU side: that would compare the oracle with itself.
    sample_offsets(args.samples)  # a count the oracle reproduces, checked before any drawing
    with Renderer(args.backend, cpu_fallback=False, samples=args.samples) as renderer:
        start = time.perf_counter()
        gpu = renderer.render(scene, shading)
        gpu_s = time.perf_counter() - start
        info = renderer.info
    start = time.perf_counter()
    cpu = render_cpu_multisample(scene, shading, args.samples)
    cpu_s = time.perf_counter() - start
    diff = compare(gpu, cpu)
    gpu_label = f"GPU: {info.get('backend')}, {str(info.get('renderer')).split(' (')[0]}"
    save_image(report_picture(gpu, cpu, diff, gpu_label), args.output)

    tol = args.tol / 255
    frac = diff.frac_over(tol)
    ok = frac <= args.max_frac
    h, w = gpu.shape[:2]
    samples = f", {args.samples} samples a pixel" if args.samples > 1 else ""
    print(f"{args.output}: GPU | CPU | heat map, {w}x{h} {shading}{samples}")
    print(f"GPU  {info.get('backend')}: {info.get('renderer')}  {gpu_s * 1000:.0f} ms")
    print(f"CPU  NumPy oracle  {cpu_s * 1000:.0f} ms")
    print(f"max_abs   {diff.max_abs:.5f} ({diff.max_abs * 255:.1f}/255)")
    print(f"mean_abs  {diff.mean_abs:.6f} ({diff.mean_abs * 255:.3f}/255)")
    print(f"psnr      {diff.psnr:.2f} dB")
    print(f"heat map  white at {diff.heat_scale() * 255:.1f}/255 (99th percentile of the pixels that differ)")
    print(
        f"over {args.tol:g}/255: {100 * frac:.3f}% of pixels (limit {100 * args.max_frac:.2f}%): "
        f"{'within' if ok else 'OVER'}"
    )
    for name, agreement in channel_agreement(scene, shading, args.backend).items():
        within = agreement.ok(1 - args.max_frac)
        ok = ok and within
        print(
            f"{name:<9} {agreement.summary()} (limit {100 * (1 - args.max_frac):.2f}%): "
            f"{'within' if within else 'OVER'}"
        )
    return 0 if ok or not args.check else 1


def channel_agreement(scene: Scene, shading: str, backend: str = "auto") -> dict[str, ChannelAgreement]:
    """{channel: `glphong.compare.ChannelAgreement`} of alpha, depth, normal and object id of
    `scene` drawn by the GL `backend` against the oracle (docs/conventions.md section 11). One sample a pixel,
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
