"""What the dataset files cost: a plain batch against the same batch with splits, COCO and BOP
annotations and randomisation, in one run.

    python bench/datasets.py [--scene PATH] [--size 256x256] [--orbit 48] [--rounds 3] [--json FILE]
                             [--only NAME ...]

The course scene (../shared/data/h3.npy, else a generated stand-in saved as a course file),
an orbit of N views, colour PNGs on disk, `glphong.batch.render_models` on one warm Renderer
(drawn once before the clock starts) for each contender, interleaved over --rounds; the best
round of each is reported with its ratio to the plain batch (the target is at most 1.2x), and
the median over rounds of each round's ratio to that round's plain batch ("paired": the
steadier on a shared machine), in wall-clock seconds and in the process's CPU seconds (every
thread's, the GL driver's too), with the megabytes of files each writes (a hard-linked file
once).
--only NAME (again for more): that contender alone, named as the table prints it (the plain
batch is always run).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import numpy as np  # noqa: E402

import glphong  # noqa: E402
from glphong import batch  # noqa: E402

from scenes import COURSE, generated_like_course, save_course_npy  # noqa: E402

CONTENDERS = {
    "plain": {},
    "split": {"split": (0.8, 0.1, 0.1)},
    "coco": {"annotations": ("coco",)},
    "bop": {"annotations": ("bop",)},
    "coco,bop": {"annotations": ("coco", "bop")},
    "randomize lights,materials": {"randomize": ("lights", "materials")},
    "randomize background (colour)": {"randomize": ("background",)},
    "randomize background (image)": {"randomize": ("background",), "backgrounds": "BACKGROUNDS"},
    "randomize background (noise image)": {"randomize": ("background",), "backgrounds": "NOISE"},
    "all of them": {
        "split": (0.8, 0.1, 0.1),
        "annotations": ("coco", "bop"),
        "randomize": ("lights", "materials", "background"),
    },
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", help="a model file (default: the course scene)")
    ap.add_argument("--size", default="256x256")
    ap.add_argument("--orbit", type=int, default=48)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", help="write the figures here too")
    ap.add_argument("--only", action="append", help="a contender alone, as the table names it (repeatable)")
    args = ap.parse_args()
    contenders = dict(CONTENDERS)
    if args.only:
        names = args.only
        unknown = [repr(n) for n in names if n not in CONTENDERS]
        if unknown:
            ap.error(f"--only: expected names from {'; '.join(CONTENDERS)}, got {', '.join(unknown)}")
        contenders = {n: f for n, f in CONTENDERS.items() if n == "plain" or n in names}
    w, h = (int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        if args.scene:
            scene_file, label = Path(args.scene), Path(args.scene).name
        elif COURSE.is_file():
            scene_file, label = COURSE, "course h3.npy"
        else:
            scene_file, label = tmp / "standin.npy", "generated stand-in (no ../shared)"
            save_course_npy(generated_like_course(), scene_file)
        # Background images: photo-like ones (smooth shapes and shading with a little grain, as
        # a photograph's PNG compresses), and white noise, the worst case for the PNGs written.
        backgrounds, noise = tmp / "backgrounds", tmp / "noise"
        backgrounds.mkdir()
        noise.mkdir()
        from PIL import Image

        rng = np.random.default_rng(0)
        for k in range(4):
            coarse = Image.fromarray((rng.random((6, 6, 3)) * 255).astype(np.uint8))
            smooth = np.asarray(coarse.resize((w // 2, h // 2), Image.BICUBIC), np.float32)
            light = np.linspace(1.15, 0.6, h // 2, dtype=np.float32)[:, None, None]  # lit from above
            smooth = 40 + 0.6 * smooth * light
            grain = rng.normal(0, 2, smooth.shape)
            Image.fromarray(np.clip(smooth + grain, 0, 255).astype(np.uint8)).save(backgrounds / f"{k}.png")
            Image.fromarray((rng.random((h // 2, w // 2, 3)) * 255).astype(np.uint8)).save(noise / f"{k}.png")
        views = batch.orbit(args.orbit)
        best: dict[str, float] = dict.fromkeys(contenders, np.inf)
        rounds: dict[str, list[float]] = {name: [] for name in contenders}  # every round's seconds
        cpu: dict[str, float] = dict.fromkeys(contenders, np.inf)
        written: dict[str, float] = dict.fromkeys(contenders, 0.0)
        with glphong.Renderer() as renderer:
            scene, _ = batch.load_model(scene_file)
            camera = batch.view_cameras(scene, views[:1], batch.BatchOptions(w, h))[0]
            renderer.render(replace(scene, camera=camera))  # warm: programs compiled, mesh uploaded
            for r in range(args.rounds):
                order = list(contenders.items())
                for name, fields in order if r % 2 == 0 else order[::-1]:  # noise spread over all
                    folders = {"BACKGROUNDS": str(backgrounds), "NOISE": str(noise)}
                    fields = {k: folders.get(v, v) if isinstance(v, str) else v for k, v in fields.items()}
                    options = batch.BatchOptions(width=w, height=h, **fields)
                    out = tmp / "out"
                    start, start_cpu = time.perf_counter(), time.process_time()
                    result = batch.render_models([scene_file], out, views, options, renderer=renderer)
                    seconds = time.perf_counter() - start
                    cpu[name] = min(cpu[name], time.process_time() - start_cpu)
                    assert not result.failed, result.failed
                    best[name] = min(best[name], seconds)
                    rounds[name].append(seconds)
                    files = {
                        (st.st_dev, st.st_ino): st.st_size
                        for p in out.rglob("*")
                        if p.is_file()
                        for st in [p.stat()]
                    }
                    written[name] = sum(files.values()) / 1e6
                    shutil.rmtree(out)
    plain, plain_cpu = best["plain"], cpu["plain"]
    # Each round's ratio to the plain batch of the same round: the machine's slow spells hit
    # both, so their median is steadier than the ratio of the best rounds.
    paired = {n: float(np.median(np.divide(t, rounds["plain"]))) for n, t in rounds.items()}
    print(f"{label}, {args.orbit} views at {w}x{h}, best of {args.rounds} rounds, one process")
    print("(cpu: the process's CPU seconds, every thread's, the driver's included; MB: the files written)")
    print(
        f"{'contender':32s} {'seconds':>8s} {'views/s':>8s} {'x plain':>8s} {'paired':>7s} {'cpu s':>8s}"
        f" {'x plain':>8s} {'MB':>7s}"
    )
    for name, seconds in best.items():
        print(
            f"{name:32s} {seconds:8.3f} {args.orbit / seconds:8.1f} {seconds / plain:8.2f}"
            f" {paired[name]:7.2f} {cpu[name]:8.3f} {cpu[name] / plain_cpu:8.2f} {written[name]:7.1f}"
        )
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "scene": label,
                    "size": [w, h],
                    "views": args.orbit,
                    "seconds": best,
                    "paired_ratio": paired,
                    "cpu_seconds": cpu,
                    "megabytes": written,
                },
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
