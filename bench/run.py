"""glphong's benchmarks in one run: a table on stdout and the same figures as JSON.

    python bench/run.py [--json bench/results.json] [--quick] [--device-index N] [--no-cpu-million]

Scenes: the course scene (../shared/data/h3.npy, else a generated 10k-triangle stand-in) at
512x512 with its 3 lights; a ~1.3M-triangle mesh at 1920x1080; the course-sized stand-in with
64 lights; scenes of several objects against one mesh of the same triangles, and the course
scene textured (bench/objects.py). For each: GPU steady frame (median, read back to NumPy)
beside the fixed bare floor measured in the same run (bench/floor.py, bench/gpu_frame.py; the
orbit and hot-path rows are bench/hotpath.py), the first frame from a new
process (import, context, compile, upload, render, PNG on disk), the CPU oracle's frame, and
PyVista / pyrender on the same mesh, camera and size where installed (pip install -e '.[bench]').
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import gpu_frame  # noqa: E402
import peers  # noqa: E402
import scenes  # noqa: E402

GLPHONG_COLD = (
    "import sys, glphong; glphong.save_png(glphong.render(glphong.load_scene(sys.argv[1])), sys.argv[2])"
)
PYVISTA_COLD = (
    "import sys; sys.path.insert(0, {here!r}); import glphong, peers; "
    "pl = peers.pyvista_plotter(glphong.load_scene(sys.argv[1])); pl.screenshot(sys.argv[2]); pl.close()"
)
PYRENDER_COLD = (
    "import sys; sys.path.insert(0, {here!r}); import glphong, peers; from PIL import Image; "
    "r, scene, _, _ = peers.pyrender_setup(glphong.load_scene(sys.argv[1])); "
    "Image.fromarray(r.render(scene)[0]).save(sys.argv[2])"
)


def cold_start_s(script: str, scene_file: Path, runs: int = 3):
    """Median wall time of a new Python process that renders `scene_file` to a PNG on disk."""
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            out = Path(tmp) / f"cold{i}.png"
            t = time.perf_counter()
            r = subprocess.run(
                [sys.executable, "-c", script, str(scene_file), str(out)],
                capture_output=True,
                text=True,
                timeout=300,
            )
            elapsed = time.perf_counter() - t
            if r.returncode != 0 or not out.is_file():
                return None
            times.append(elapsed)
    return statistics.median(times)


def cpu_frame_s(scene, frames: int = 3):
    from glphong.cpu import render_cpu

    render_cpu(scene, "phong")
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        render_cpu(scene, "phong")
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def gpu_peak_rss_million(width=1920, height=1080, device_index=None) -> dict:
    """GPU path on the ~1.3M-triangle mesh in a fresh process: time to build, upload and draw,
    steady frame, and peak resident memory."""
    code = f"""
import json, resource, statistics, sys, time
sys.path.insert(0, {str(HERE)!r})
import glphong, scenes
t0 = time.perf_counter(); scene = scenes.million_triangles({width}, {height}); scene.mesh.normals
t1 = time.perf_counter(); r = glphong.Renderer('egl', device_index={device_index!r}); r.render(scene)
t2 = time.perf_counter(); ts = []
for _ in range(5):
    t = time.perf_counter(); r.render(scene); ts.append(time.perf_counter() - t)
print(json.dumps({{"triangles": len(scene.mesh.faces), "mesh_and_normals_s": t1 - t0,
                  "first_frame_s": t2 - t1,
                  "steady_ms": statistics.median(ts) * 1000,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        return {"error": r.stderr.strip().splitlines()[-1:]}
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=str(HERE / "results.json"))
    p.add_argument("--quick", action="store_true", help="fewer frames, no peers' cold starts")
    p.add_argument("--device-index", type=int, default=None, help="EGL device (GPU) index")
    p.add_argument("--no-cpu-million", action="store_true", help="skip the CPU oracle at 1M triangles")
    p.add_argument("--no-peers", action="store_true")
    args = p.parse_args(argv)
    frames = 10 if args.quick else 30
    results = {
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "cpus": __import__("os").cpu_count(),
        },
        "scenes": {},
    }

    course, course_name = scenes.course_or_generated()
    with tempfile.TemporaryDirectory() as tmp:
        course_file = scenes.COURSE if scenes.COURSE.is_file() else Path(tmp) / "standin.npy"
        if not scenes.COURSE.is_file():
            scenes.save_course_npy(course, course_file)

        print(f"== {course_name}: {len(course.mesh.faces)} triangles, 512x512, 3 lights, phong")
        fig = gpu_frame.measure(course, frames=frames, device_index=args.device_index)
        results["machine"]["gl_renderer"] = fig["renderer"]
        fig["cold_start_s"] = cold_start_s(GLPHONG_COLD, course_file)
        fig["cpu_oracle_s"] = cpu_frame_s(course)
        if not args.no_peers:
            fig["pyvista_ms"] = peers.pyvista_frame_ms(course, frames)
            fig["pyrender_ms"] = peers.pyrender_frame_ms(course, frames)
            if not args.quick:
                fig["pyvista_cold_start_s"] = cold_start_s(PYVISTA_COLD.format(here=str(HERE)), course_file)
                fig["pyrender_cold_start_s"] = cold_start_s(PYRENDER_COLD.format(here=str(HERE)), course_file)
        results["scenes"]["course"] = fig
        _print_scene(fig)

    print("== 64 lights: the 10k-triangle stand-in, 512x512, phong")
    many = scenes.many_lights(64)
    fig = gpu_frame.measure(many, frames=frames, device_index=args.device_index)
    fig["cpu_oracle_s"] = cpu_frame_s(many, 1)
    if not args.no_peers:
        fig["pyvista_ms"] = peers.pyvista_frame_ms(many, frames)
    results["scenes"]["lights64"] = fig
    _print_scene(fig)

    print("== ~1.3M triangles at 1920x1080, phong (GPU path in a fresh process)")
    fig = gpu_peak_rss_million(device_index=args.device_index)
    big = scenes.million_triangles()
    floors = gpu_frame.measure(big, frames=3, rounds=1, device_index=args.device_index)
    fig.update({k: floors[k] for k in ("floor", "glphong")})
    if not args.no_peers:
        fig["pyvista_ms"] = peers.pyvista_frame_ms(big, 3)
    if not args.no_cpu_million:
        import cpu_oracle

        m = cpu_oracle.run_million_child(1920, 1080)
        fig["cpu_oracle_s"] = m["seconds"]
        fig["cpu_oracle_peak_rss_mb"] = m["maxrss_mb"]
    results["scenes"]["million_1080p"] = fig
    _print_scene(fig)

    print("== scenes of several objects, instancing, a texture (512x512, phong; ratio to the single mesh)")
    import objects

    rows = objects.measure(frames)
    results["scenes"].update(rows)
    objects.print_rows(rows)

    Path(args.json).write_text(json.dumps(results, indent=2, default=float))
    print(f"figures written to {args.json}")
    return 0


def _print_scene(fig: dict) -> None:
    def ms(key):
        v = fig.get(key)
        return "n/a" if v is None else f"{v:.2f} ms"

    print(f"  GPU steady frame (glphong)   {ms('glphong')}")
    print(
        f"  bare floor (bench/floor.py)  {ms('floor')}"
        + (f"   ratio {fig['glphong'] / fig['floor']:.3f}" if fig.get("floor") else "")
    )
    for key, label in (("pyvista_ms", "PyVista (phong)"), ("pyrender_ms", "pyrender")):
        if key in fig:
            print(f"  {label:<28} {ms(key)}")
    for key, label in (
        ("cold_start_s", "new process -> PNG"),
        ("pyvista_cold_start_s", "PyVista new process -> PNG"),
        ("pyrender_cold_start_s", "pyrender new process -> PNG"),
        ("cpu_oracle_s", "CPU oracle frame"),
    ):
        if fig.get(key) is not None:
            print(f"  {label:<28} {fig[key]:.3f} s")
    for key in (
        "triangles",
        "mesh_and_normals_s",
        "first_frame_s",
        "steady_ms",
        "peak_rss_mb",
        "cpu_oracle_peak_rss_mb",
        "error",
    ):
        if key in fig:
            print(f"  {key:<28} {fig[key]}")


if __name__ == "__main__":
    sys.exit(main())
