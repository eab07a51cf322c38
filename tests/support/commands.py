"""Running ``glphong`` as a user does (a new process), ``glphong batch`` in this process, and what a
one-line error looks like."""

from __future__ import annotations

import subprocess
import sys


def run(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m glphong ARGS...`` in a new process: its exit status, stdout and stderr."""
    return subprocess.run(
        [sys.executable, "-m", "glphong", *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def run_batch(*args) -> int:
    """``glphong batch ARGS... --quiet`` in this process: its exit status."""
    from glphong.cli import main

    return main(["batch", *map(str, args), "--quiet"])


def one_line_error(r: subprocess.CompletedProcess, message: str) -> None:
    """`r` failed with one line on stderr that holds `message`, and no traceback."""
    assert r.returncode != 0, r.stdout
    assert message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def long_batch_command(models, out, *extra: str) -> list:
    """The command line of a batch long enough to be stopped midway: 1500 views of `models` at
    96x96 into `out` on two worker processes, quiet."""
    return [
        sys.executable,
        "-m",
        "glphong",
        "batch",
        str(models),
        "-o",
        str(out),
        "--orbit",
        "1500",
        "--size",
        "96x96",
        "--workers",
        "2",
        "--quiet",
        *extra,
    ]
