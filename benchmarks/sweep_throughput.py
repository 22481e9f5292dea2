"""Sweep throughput: runs per second of a 200-case spec, local pool and Ray, 1 and 2 workers.

The spec (written to a temporary folder) is DRF and FB on the circle at T = 8 ms (about
300 control cycles per run, every run a real one) over 10 K x 10 Kf values; each
configuration runs the whole spec into a fresh results folder, Ray with a local Ray
started and shut down by the engine (its start is part of the wall time, as for a user).
Prints a Markdown table: wall time [s], runs/s, the time to the first row [s] (pool or
Ray start plus one run) and the speed-up over the local pool with 1 worker; a
configuration given twice is run twice, the faster run shown.

    python benchmarks/sweep_throughput.py [--cases 200] [--configs local:1,local:2,ray:1,ray:2]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("RERUN_ANALYTICS", "0")


def spec_text(cases: int) -> str:
    """A grid of about ``cases`` cases: 2 methods x n K x n Kf (n = sqrt(cases / 2))."""
    n = max(1, round((cases / 2) ** 0.5))
    ks = ", ".join(f"{0.02 * 1.6**i:.4g}" for i in range(n))
    kfs = ", ".join(f"{10 * 1.5**i:.4g}" for i in range(n))
    return f"""name = "throughput"
[fixed]
task = "circle"
T = 0.008
t_end = 2.4
[[grid]]
method = ["drf", "fb"]
K = [{ks}]
Kf = [{kfs}]
"""


def measure(spec_path: Path, engine: str, workers: int, out: Path) -> dict[str, float]:
    from drfctl.sweep.runner import plan_sweep, run_sweep
    from drfctl.sweep.spec import load_spec

    spec = load_spec(spec_path)
    first: list[float] = []
    t0 = time.perf_counter()

    def progress(done: int, total: int, failed: int) -> None:
        if not first:
            first.append(time.perf_counter() - t0)

    plan = plan_sweep(spec, out)
    run = run_sweep(plan, engine, workers, None, False, progress)
    wall = time.perf_counter() - t0
    if run.failed:
        raise SystemExit(f"{engine}:{workers}: {run.failed} cases failed")
    return {"runs": run.ran, "wall": wall, "rate": run.ran / wall, "first": first[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--configs", default="local:1,local:2,ray:1,ray:2")
    args = ap.parse_args()
    configs = [(c.split(":")[0], int(c.split(":")[1])) for c in args.configs.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / "throughput.toml"
        spec_path.write_text(spec_text(args.cases))
        results: dict[tuple[str, int], list[dict[str, float]]] = {}
        for i, (engine, workers) in enumerate(configs):
            r = measure(spec_path, engine, workers, Path(tmp) / f"{i}_{engine}{workers}")
            results.setdefault((engine, workers), []).append(r)
            print(f"  {engine}:{workers} {r['runs']} runs in {r['wall']:.1f} s", flush=True)
    best = {k: max(rs, key=lambda r: r["rate"]) for k, rs in results.items()}  # best of repeats
    base = best.get(("local", 1))
    print(f"\n{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} CPUs\n")
    print("| engine | workers | runs | wall [s] | runs/s | first row [s] | vs local x1 |")
    print("|---|---|---|---|---|---|---|")
    for (engine, workers), r in best.items():
        ratio = f"{r['rate'] / base['rate']:.2f}" if base else "-"
        print(
            f"| {engine} | {workers} | {r['runs']} | {r['wall']:.1f} | {r['rate']:.2f} | "
            f"{r['first']:.1f} | {ratio} |"
        )


if __name__ == "__main__":
    main()
