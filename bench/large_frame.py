"""Peak memory and time of large PNGs from the command line, per pixel.

    python bench/large_frame.py [--sizes 4096x4096,8192x8192,16384x16384,20000x12000]
                                [--backend auto] [--shading phong] [--json FILE] [--keep DIR]

Each size runs ``glphong render -o FILE.png --size WxH`` (the built-in model) in a new
process, started from a new Python process of its own, so that
``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` there is the render's own peak resident
memory (Linux reports it in KiB), not the largest of the sizes before it. Rows: pixels, peak
resident memory (MB and bytes a pixel), wall time of the command, PNG size. The target is at
most 12 bytes a pixel at 16384x16384. 20000x12000 is wider than llvmpipe's 16384-pixel
framebuffer limit, so it is drawn in tiles. Sizes run one after another, never at once:
the largest take about 3 GB each.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_SIZES = "4096x4096,8192x8192,16384x16384,20000x12000"


def measure_one(size: str, backend: str, shading: str, output: str) -> dict:
    """Run the CLI once as this process's only child; its peak RSS and wall time."""
    cmd = [
        sys.executable,
        "-m",
        "glphong",
        "render",
        "-o",
        output,
        "--size",
        size,
        "--backend",
        backend,
        "--shading",
        shading,
    ]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    rss_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {
        "size": size,
        "returncode": proc.returncode,
        "seconds": elapsed,
        "peak_rss_bytes": rss_kib * 1024,
        "stdout": proc.stdout.strip(),
        "stderr": proc.stderr.strip()[-2000:],
        "png_bytes": os.path.getsize(output) if os.path.isfile(output) else None,
    }


def run_case(size: str, backend: str, shading: str, output: str) -> dict:
    """`measure_one` in a fresh Python process (RUSAGE_CHILDREN holds the peak of all
    children a process has waited for, so each size needs a parent of its own)."""
    proc = subprocess.run(
        [
            sys.executable,
            __file__,
            "--one",
            size,
            "--backend",
            backend,
            "--shading",
            shading,
            "--output",
            output,
        ],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise SystemExit(f"large_frame: the measuring process failed: {proc.stderr.strip()}")
    row = json.loads(proc.stdout)
    w, h = (int(p) for p in size.lower().split("x"))
    row["pixels"] = w * h
    row["bytes_per_pixel"] = row["peak_rss_bytes"] / row["pixels"]
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default=DEFAULT_SIZES, help="comma-separated WxH sizes")
    parser.add_argument("--backend", default="auto")
    parser.add_argument("--shading", default="phong")
    parser.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    parser.add_argument("--keep", metavar="DIR", help="keep the PNGs in DIR (default: deleted)")
    parser.add_argument("--one", metavar="WxH", help=argparse.SUPPRESS)
    parser.add_argument("--output", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(measure_one(args.one, args.backend, args.shading, args.output)))
        return 0

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep) if args.keep else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        print(f"{'size':>12} {'pixels':>12} {'peak RSS':>10} {'bytes/px':>9} {'time':>8} {'PNG':>9}")
        for size in [s.strip() for s in args.sizes.split(",") if s.strip()]:
            out = folder / f"large_{size}.png"
            row = run_case(size, args.backend, args.shading, str(out))
            rows.append(row)
            if row["returncode"] != 0:
                print(
                    f"{size:>12} {row['pixels']:>12,} {row['peak_rss_bytes'] / 1e6:>8.0f}MB "
                    f"{row['bytes_per_pixel']:>9.1f} {row['seconds']:>7.1f}s  failed (exit "
                    f"{row['returncode']}): {row['stderr'].splitlines()[-1] if row['stderr'] else ''}"
                )
                continue
            print(
                f"{size:>12} {row['pixels']:>12,} {row['peak_rss_bytes'] / 1e6:>8.0f}MB "
                f"{row['bytes_per_pixel']:>9.1f} {row['seconds']:>7.1f}s "
                f"{row['png_bytes'] / 1e6:>7.1f}MB"
            )
            if not args.keep:
                out.unlink(missing_ok=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0 if all(r["returncode"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
