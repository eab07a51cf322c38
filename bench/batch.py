"""Batch rendering to disk: glphong batch against a PyVista loop and glphong's own draw, in one run.

    python bench/batch.py [--scene PATH] [--size 512x512] [--orbit 240] [--rounds 2]
                          [--memory-views 10000] [--no-ray] [--no-pyvista] [--json FILE]

The course scene (../shared/data/h3.npy, else a generated stand-in saved as a course file),
its orbit of N views, colour PNGs on disk. Contenders, interleaved over --rounds (the best
round of each is reported, so machine noise hits all alike):

- draw only: one warm Renderer drawing and reading back each view (uint8), nothing written:
  glphong's own steady frame over these very cameras.
- batch: `glphong.batch.render_models` on the scene file, from the call to the return
  (loading the file, every PNG and transforms.json on disk), drawing on a Renderer that has
  drawn the scene once before the clock starts, as the PyVista plotter has.
- batch, cold: the same with the renderer started inside the call (what `glphong batch` does).
- PyVista: one off-screen plotter (built and rendered once before the clock starts), then for
  each view the camera set, `render()` and `screenshot(filename)`.
- Ray: the same batch with engine="ray" on a local Ray started before the clock starts; the
  first round starts the actors ("Ray, cold"), later rounds find them warm ("Ray").

Then the PNG settings (encode time and size per zlib level, and Pillow's), and memory over
--memory-views views (RSS every 1000 views, one process).
"""

from __future__ import annotations

import argparse
import io
import json
import os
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


def _scene_file(path, tmp: Path):
    if path:
        return Path(path), Path(path).name
    if COURSE.is_file():
        return COURSE, "course h3.npy"
    file = tmp / "standin.npy"
    save_course_npy(generated_like_course(), file)
    return file, "generated 10k-triangle stand-in (no ../shared)"


def draw_only(scene, cameras) -> float:
    with glphong.Renderer() as r:
        for cam in cameras[:5]:
            r.render(replace(scene, camera=cam), dtype=np.uint8)
        t = time.perf_counter()
        for cam in cameras:
            r.render(replace(scene, camera=cam), dtype=np.uint8)
        return len(cameras) / (time.perf_counter() - t)


def warm_renderer(scene, camera):
    """A Renderer that has drawn `scene` once (context made, program compiled), as the PyVista
    plotter has before its clock starts."""
    r = glphong.Renderer()
    r.render(replace(scene, camera=camera), dtype=np.uint8)
    return r


def glphong_batch(path, views, options, out: Path, **kw) -> float:
    t = time.perf_counter()
    result = batch.render_models([path], out, views, options, **kw)
    elapsed = time.perf_counter() - t
    assert not result.failed, result.failed
    return len(views) / elapsed


def pyvista_loop(scene, cameras, out: Path):
    try:
        import peers

        pl = peers.pyvista_plotter(replace(scene, camera=cameras[0]))
    except ImportError:
        return None
    try:
        out.mkdir(parents=True, exist_ok=True)
        pl.render()
        t = time.perf_counter()
        for k, cam in enumerate(cameras):
            pl.camera.position, pl.camera.focal_point, pl.camera.up = (
                tuple(cam.eye),
                tuple(cam.target),
                tuple(cam.up),
            )
            pl.camera.view_angle = cam.fov_y
            pl.render()
            pl.screenshot(str(out / f"{k:05d}.png"))
        return len(cameras) / (time.perf_counter() - t)
    finally:
        pl.close()


def png_levels(frames) -> dict:
    from PIL import Image

    def timed(encode):
        encode(frames[0])
        t = time.perf_counter()
        sizes = [len(encode(f)) for f in frames]
        return {"ms": (time.perf_counter() - t) / len(frames) * 1000, "kb": sum(sizes) / len(sizes) / 1024}

    def pillow(level):
        def encode(f):
            buf = io.BytesIO()
            Image.fromarray(f).save(buf, format="PNG", **({} if level is None else {"compress_level": level}))
            return buf.getvalue()

        return encode

    from glphong.batch import writing

    table = {
        f"glphong level {lv} ({'isal' if 1 <= lv <= 3 and writing._isal_compress else 'zlib'})": timed(
            lambda f, lv=lv: batch.encode_png_rgb(f, lv)
        )
        for lv in range(10)
    }
    if writing._isal_compress is not None:
        isal, writing._isal_compress = writing._isal_compress, None
        table["glphong level 1 (zlib)"] = timed(lambda f: batch.encode_png_rgb(f, 1))
        writing._isal_compress = isal
    table["Pillow default (level 6)"] = timed(pillow(None))
    table["Pillow level 1"] = timed(pillow(1))
    return table


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory(path, n: int, options, out: Path) -> dict:
    from concurrent.futures import ThreadPoolExecutor

    samples = []
    done = [0]

    def progress(k):
        done[0] += k
        if done[0] % 1000 == 0:
            samples.append(round(_rss_mb(), 1))

    job = batch.ModelJob(0, str(path), "memory")
    t = time.perf_counter()
    with glphong.Renderer() as r, ThreadPoolExecutor(options.encode_threads) as pool:
        record = batch.render_model(
            job, batch.random_views(n, seed=1), options, r, pool, out_dir=out, progress=progress
        )
    assert record["status"] == "ok", record
    return {
        "views": n,
        "seconds": time.perf_counter() - t,
        "rss_mb_every_1000": samples,
        "growth_after_first_1000_mb": max(samples) - samples[0] if samples else None,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", help="a scene or mesh file (default: the course scene)")
    p.add_argument("--size", default="512x512")
    p.add_argument("--orbit", type=int, default=240)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--memory-views", type=int, default=10000, help="0 to skip")
    p.add_argument("--no-ray", action="store_true")
    p.add_argument("--no-pyvista", action="store_true")
    p.add_argument("--json", help="write the figures here too")
    args = p.parse_args()
    w, h = (int(x) for x in args.size.lower().split("x"))
    results: dict = {"size": args.size, "views": args.orbit, "cpu_count": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        path, name = _scene_file(args.scene, tmp)
        results["scene"] = name
        options = batch.BatchOptions(width=w, height=h)
        views = batch.orbit(args.orbit)
        scene, _ = batch.load_model(path)
        cameras = batch.view_cameras(scene, views, options)
        with glphong.Renderer() as r:
            results["backend"] = f"{r.backend}: {r.info['renderer']}"
        from glphong.batch.writing import deflate_library

        results["png_deflate"] = deflate_library()
        print(
            f"{name}, {len(scene.mesh.faces)} triangles, {args.size}, orbit of {args.orbit} views, "
            f"{results['backend']}, {os.cpu_count()} cores, PNGs deflated by {deflate_library()}"
        )
        ray = None
        if not args.no_ray:
            try:
                import ray

                ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
            except ImportError:
                print("  (ray not installed: pip install 'glphong[ray]')")
        runs: dict = {
            "draw only": [],
            "batch": [],
            "batch, cold": [],
            "PyVista loop": [],
            "Ray": [],
            "Ray, cold": [],
        }
        for k in range(args.rounds):
            runs["draw only"].append(draw_only(scene, cameras))
            with warm_renderer(scene, cameras[0]) as r:
                runs["batch"].append(glphong_batch(path, views, options, tmp / f"batch{k}", renderer=r))
            runs["batch, cold"].append(
                glphong_batch(path, views, options, tmp / f"cold{k}", workers=args.workers)
            )
            if not args.no_pyvista:
                runs["PyVista loop"].append(pyvista_loop(scene, cameras, tmp / f"pyvista{k}"))
            if ray is not None:  # the first run starts the actors; later ones find them warm
                runs["Ray, cold" if k == 0 else "Ray"].append(
                    glphong_batch(path, views, options, tmp / f"ray{k}", engine="ray", workers=args.workers)
                )
        best = {key: max(v) for key, v in runs.items() if v and None not in v}
        results["views_per_s"] = best
        results["views_per_s_rounds"] = runs
        print(f"\nviews/s, best of {args.rounds} interleaved rounds (all rounds in brackets):")
        for key, value in best.items():
            print(f"  {key:14s} {value:7.1f}   [{', '.join(f'{x:.1f}' for x in runs[key])}]")
        b = best["batch"]
        ratios = {"batch / draw only (target >= 0.9)": b / best["draw only"]}
        if "PyVista loop" in best:
            ratios["batch / PyVista loop (target >= 3)"] = b / best["PyVista loop"]
            ratios["batch, cold / PyVista loop"] = best["batch, cold"] / best["PyVista loop"]
        if "Ray" in best:
            ratios["Ray / batch (target >= 0.7)"] = best["Ray"] / b
        if "Ray, cold" in best:
            ratios["Ray, cold / batch, cold"] = best["Ray, cold"] / best["batch, cold"]
        results["ratios"] = ratios
        for key, value in ratios.items():
            print(f"  {key}: {value:.2f}")
        if ray is not None:
            ray.shutdown()

        with glphong.Renderer() as r:
            step = max(1, len(cameras) // 24)
            frames = [r.render(replace(scene, camera=c), dtype=np.uint8) for c in cameras[::step]]
        table = png_levels(frames)
        results["png"] = table
        print(f"\nPNG encoding of {len(frames)} of these frames (ms per frame, one thread; KB per file):")
        for key, v in table.items():
            print(f"  {key:26s} {v['ms']:6.2f} ms  {v['kb']:7.1f} KB")

        if args.memory_views:
            mem = memory(path, args.memory_views, options, tmp / "memory")
            results["memory"] = mem
            rate = mem["views"] / mem["seconds"]
            print(
                f"\nmemory over {mem['views']} views ({rate:.1f} views/s): RSS every "
                f"1000 views {mem['rss_mb_every_1000']} MB; growth after the first 1000: "
                f"{mem['growth_after_first_1000_mb']:.1f} MB"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=float))
        print(f"figures written to {args.json}")


if __name__ == "__main__":
    main()
