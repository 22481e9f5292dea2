"""Whole commands as a user runs them: CPU time (user + system) and wall time, median of RUNS.

Each command runs as its own process from the installed ``drfctl`` (in a temporary folder,
its outputs discarded), RUNS times, interleaved; the CPU time is the child's own
(``resource.getrusage(RUSAGE_CHILDREN)`` before and after), so other processes on a shared
machine inflate the wall time more than the CPU time. ``drfctl run`` is the default run as
the quick start runs it (no log written); the other runs and the replay write their run log.
``--paper`` adds the default ``drfctl paper --workers 2 --no-rerun`` sweep (a minute or so
per run). The disk cache (``drfctl.cache``) is a folder of the benchmark's own, filled by
each command's warm-up run: the rows marked "(cache off)" run with ``DRFCTL_CACHE_DIR=off``,
as a first run on a new machine (or after a change of code or inputs) does.
Usage: python benchmarks/command_times.py [--runs 5] [--paper]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def drfctl() -> str:
    found = Path(sys.executable).parent / "drfctl"
    return str(found) if found.exists() else (shutil.which("drfctl") or "drfctl")


def timed(argv: list[str], cwd: Path, cache: str) -> tuple[float, float]:
    """CPU [s] (user + system of the child) and wall [s] of one run of ``argv`` with the
    disk cache ``cache`` (a folder, or "off")."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    env = dict(os.environ, RERUN_ANALYTICS="0", DRFCTL_CACHE_DIR=cache)
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)}: exit {done.returncode}: {done.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--paper", action="store_true", help="also time the default paper sweep")
    args = ap.parse_args()
    exe = drfctl()
    recording = str(ROOT / "recordings" / "circle_0.85.mcap")
    envelope = [exe, "run", "--method", "envelope", "--out", "env.mcap", "--force"]
    commands = {
        "drfctl --help": [exe, "--help"],
        "drfctl --version": [exe, "--version"],
        "drfctl run": [exe, "run"],
        "drfctl run (cache off)": [exe, "run"],
        "drfctl run --out run.mcap": [exe, "run", "--out", "run.mcap", "--force"],
        "drfctl run --method fb": [exe, "run", "--method", "fb", "--out", "fb.mcap", "--force"],
        "drfctl run --method envelope": envelope,
        "drfctl run --method envelope (cache off)": envelope,
        "drfctl replay circle_0.85.mcap": [
            exe,
            "replay",
            recording,
            "--out",
            "replay.mcap",
            "--force",
        ],
    }
    if args.paper:
        commands["drfctl paper --workers 2"] = [
            exe,
            "paper",
            "--out-dir",
            "paper",
            "--workers",
            "2",
            "--no-rerun",
            "--force",
        ]
    results: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
    with tempfile.TemporaryDirectory() as tmp:
        folder = str(Path(tmp) / "cache")
        caches = {name: "off" if name.endswith("(cache off)") else folder for name in commands}
        for name, argv in commands.items():  # one warm-up run each (file and disk caches)
            timed(argv, Path(tmp), caches[name])
        for _ in range(args.runs):
            for name, argv in commands.items():
                results[name].append(timed(argv, Path(tmp), caches[name]))
    print(
        f"whole commands, median of {args.runs} runs, interleaved (python {sys.version.split()[0]})"
    )
    print(f"{'command':<42} {'CPU [s]':>8} {'wall [s]':>9}")
    for name, rows in results.items():
        cpu, wall = np.median(np.array(rows), axis=0)
        print(f"{name:<42} {cpu:8.3f} {wall:9.3f}")


if __name__ == "__main__":
    main()
