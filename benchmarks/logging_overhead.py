"""Logging overhead: wall time of `drfctl run` with and without `--out`, same process.

Runs each case REPEAT times alternating logged and unlogged runs, and prints the median
wall times and their ratio, and the same for the process CPU time (less disturbed by other
load on a shared machine). Usage: python benchmarks/logging_overhead.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from drfctl.mcapio.source import RunSource
from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.runner import run_logged, run_stream
from drfctl.stream import SimulatedStream


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    robot, params = load_robot("er3a-c60"), load_scaling("paper")
    print(
        f"{'case':<22} {'cycles':>6} {'plain [s]':>10} {'logged [s]':>11} {'overhead':>9} "
        f"{'CPU overhead':>13} {'log size':>9}"
    )
    for task_name, method, t_end in [
        ("circle", "drf", 0.85),
        ("circle", "fb", 1.45),
        ("pentagon", "drf", 1.0),
    ]:
        task = load_task(task_name)
        source = RunSource.of(robot, task)
        plain, logged, plain_cpu, logged_cpu = [], [], [], []
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(args.repeat):
                stream = SimulatedStream(robot, task, params, t_end)
                t0, c0 = time.perf_counter(), time.process_time()
                res = run_stream(robot, stream, params, method, task.name)
                plain.append(time.perf_counter() - t0)
                plain_cpu.append(time.process_time() - c0)
                stream = SimulatedStream(robot, task, params, t_end)
                log = Path(tmp) / f"{i}.mcap"
                t0, c0 = time.perf_counter(), time.process_time()
                run_logged(robot, stream, params, method, task.name, log, source, [])
                logged.append(time.perf_counter() - t0)
                logged_cpu.append(time.process_time() - c0)
            size = log.stat().st_size
        a, b = statistics.median(plain), statistics.median(logged)
        cpu = statistics.median(logged_cpu) / statistics.median(plain_cpu) - 1
        print(
            f"{task_name + ' ' + method + ' ' + str(t_end):<22} {res.trace.cycles:>6} "
            f"{a:10.3f} {b:11.3f} {b / a - 1:9.1%} {cpu:13.1%} {size / 1024:8.0f}K"
        )


if __name__ == "__main__":
    main()
