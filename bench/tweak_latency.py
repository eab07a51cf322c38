"""Tweak page latency: from a slider change to its new image decoded in the page.

Runs the real thing: a tweak server on 127.0.0.1 with the course scene (h3.npy, 10k
triangles) at 512x512, Debian's chromium (headless, driven by Playwright), and the page's
own ka slider. The page times each change itself with performance.now(): from sending the
change on the WebSocket to the new image's decode() resolving, through the renderer process
that draws each frame (glphong.tweak.worker). Target: median under 50 ms.

    python bench/tweak_latency.py [--samples 40] [--scene PATH] [--screenshot out/tweak_page.png]

Two figures: single changes (one slider step, then wait for its image), and drags (a burst
of slider steps at 60 Hz; the latency of the last one, which the server renders without
rendering the stale ones first). Exit status 1 when the median misses the target.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
from scenes import COURSE  # noqa: E402  (one place says where the course scene lives)

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
TARGET_MS = 50.0

# One slider step through the page's own handler; resolves with the page's latency figure.
ONE_CHANGE = """async (value) => {
    const t = window.glphongTweak, ka = document.getElementById('ka');
    ka.value = value;
    ka.dispatchEvent(new Event('input', {bubbles: true}));
    const seq = t.sentSeq();
    while (!(t.stats.lastSeq >= seq)) await new Promise(r => setTimeout(r, 1));
    const last = t.stats.latencies[t.stats.latencies.length - 1];
    return {ms: last.seq === seq ? last.ms : null, header: t.stats.lastHeader};
}"""

# A drag: `steps` slider moves 16 ms apart; the latency of the last one.
ONE_DRAG = """async ([start, steps]) => {
    const t = window.glphongTweak, ka = document.getElementById('ka');
    const framesBefore = t.stats.frames;
    for (let i = 0; i < steps; i++) {
        ka.value = start + 0.01 * i;
        ka.dispatchEvent(new Event('input', {bubbles: true}));
        await new Promise(r => setTimeout(r, 16));
    }
    const seq = t.sentSeq();
    while (!(t.stats.lastSeq >= seq)) await new Promise(r => setTimeout(r, 1));
    const last = t.stats.latencies[t.stats.latencies.length - 1];
    return {ms: last.seq === seq ? last.ms : null, frames: t.stats.frames - framesBefore};
}"""


def percentile(values, q):
    values = sorted(values)
    k = (len(values) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(values) - 1)
    return values[lo] + (values[hi] - values[lo]) * (k - lo)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scene", type=Path, default=COURSE, help="default: the course scene h3.npy")
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--drags", type=int, default=10)
    parser.add_argument("--backend", default="auto")
    parser.add_argument("--screenshot", type=Path, default=ROOT / "out" / "tweak_page.png")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)

    from playwright.sync_api import sync_playwright

    import glphong
    from glphong.tweak.server import serve

    if not args.scene.is_file():
        print(
            f"tweak_latency: {args.scene} is missing (the course scene lives in ../shared)", file=sys.stderr
        )
        return 2
    scene = glphong.load_scene(args.scene)
    scene = dataclasses.replace(
        scene, camera=dataclasses.replace(scene.camera, width=args.size, height=args.size)
    )
    with (
        serve(scene, backend=args.backend) as server,
        tempfile.TemporaryDirectory(prefix="glphong-chromium-") as profile,
        sync_playwright() as pw,
    ):
        browser = pw.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            headless=True,
            args=CHROMIUM_FLAGS,
            viewport={"width": 1600, "height": 900},
            bypass_csp=True,
        )
        page = browser.new_page()
        page.goto(server.url)
        page.wait_for_function(
            "window.glphongTweak && window.glphongTweak.ready && window.glphongTweak.stats.frames > 0",
            timeout=30000,
        )
        for i in range(5):  # warm-up: JIT, first JPEG, caches
            page.evaluate(ONE_CHANGE, 0.2 + 0.01 * i)
        singles, draws, encodes = [], [], []
        for i in range(args.samples):
            result = page.evaluate(ONE_CHANGE, 0.05 + 0.4 * ((i * 7) % args.samples) / args.samples)
            if result["ms"] is not None:
                singles.append(result["ms"])
            draws.append(result["header"]["render_ms"])
            encodes.append(result["header"]["encode_ms"])
            page.wait_for_timeout(20)
        drags, drag_frames = [], []
        for i in range(args.drags):
            result = page.evaluate(ONE_DRAG, [0.05 + 0.02 * i, 30])
            if result["ms"] is not None:
                drags.append(result["ms"])
            drag_frames.append(result["frames"])
            page.wait_for_timeout(50)
        args.screenshot.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(args.screenshot))
        info = server.session.backend_name
        browser.close()

    median, p90 = statistics.median(singles), percentile(singles, 0.9)
    figures = {
        "scene": str(args.scene.name),
        "size": args.size,
        "backend": info,
        "single_change_ms": {
            "n": len(singles),
            "median": median,
            "p90": p90,
            "min": min(singles),
            "max": max(singles),
        },
        "server_draw_ms_median": statistics.median(draws),
        "server_jpeg_ms_median": statistics.median(encodes),
        "drag_last_change_ms": {
            "n": len(drags),
            "median": statistics.median(drags),
            "p90": percentile(drags, 0.9),
        },
        "drag_frames_per_30_moves_median": statistics.median(drag_frames),
    }
    print(f"tweak latency, {args.scene.name} at {args.size}x{args.size} on {info}, chromium headless:")
    print(
        f"  slider change -> image decoded in the page: median {median:.1f} ms, p90 {p90:.1f} ms "
        f"(min {min(singles):.1f}, max {max(singles):.1f}, n={len(singles)})"
    )
    print(
        f"  of which on the server: draw + read back median {figures['server_draw_ms_median']:.1f} ms, "
        f"JPEG median {figures['server_jpeg_ms_median']:.1f} ms"
    )
    drag = figures["drag_last_change_ms"]
    print(
        f"  drag (30 moves at 60 Hz), last move -> image: median {drag['median']:.1f} ms, "
        f"p90 {drag['p90']:.1f} ms; "
        f"{figures['drag_frames_per_30_moves_median']:.0f} frames per drag"
    )
    print(f"  target: median under {TARGET_MS:.0f} ms: {'met' if median < TARGET_MS else 'MISSED'}")
    print(f"  screenshot: {args.screenshot}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0 if median < TARGET_MS else 1


if __name__ == "__main__":
    sys.exit(main())
