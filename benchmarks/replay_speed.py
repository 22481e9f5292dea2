"""Replay speed: simulated time per wall time, the control loop and the metrics apart.

Replays a recorded RP-1 stream (default recordings/circle_0.85.mcap) in this process:
loading (the recording read, checked, its spline and polyline built, the first pose's
IK), the closed loop, and the metrics (tool poses, path errors, path-miss check). Speed =
cycles x T / wall, median of RUNS. Then the metrics alone on streams recorded from the
same task at 1x, 4x and 16x its length (more cycles and a longer polyline at once):
their time per cycle stays flat where the metrics are linear in the cycles.
Usage: python benchmarks/replay_speed.py [--runs 5] [--method drf] [RECORDING]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from drfctl.mcapio.recording import load_stream, record_stream
from drfctl.mcapio.source import source_from_profiles
from drfctl.metrics import run_metrics
from drfctl.profiles import load_robot, load_scaling, load_task, resolve
from drfctl.record import RunRecord
from drfctl.scaling import make_controller
from drfctl.simulate import simulate
from drfctl.stream import SimulatedStream

ROOT = Path(__file__).resolve().parent.parent


def replay_once(path: Path, method: str, params) -> tuple[int, float, float, float]:
    """cycles, load, loop and metrics wall times [s] of one replay."""
    t0 = time.perf_counter()
    loaded = load_stream(path)
    stream = loaded.stream
    robot = stream.robot
    t1 = time.perf_counter()
    trace = simulate(robot, stream, make_controller(method, robot, stream, params), params)
    t2 = time.perf_counter()
    record = RunRecord.of(robot, stream.path, trace)
    run_metrics(robot, record, stream.name, method, params.singular_sigma, stream.path)
    t3 = time.perf_counter()
    return trace.cycles, t1 - t0, t2 - t1, t3 - t2


def metrics_scaling(method: str, params, runs: int) -> None:
    robot, task = load_robot("er3a-c60"), load_task("circle")
    source = source_from_profiles(resolve("robot", "er3a-c60"), Path(task.source), robot, task.name)
    print(f"metrics alone, circle recorded at 1x / 4x / 16x its length, {method}:")
    print(
        f"{'length':>6} {'t_end [s]':>9} {'cycles':>7} {'segments':>8} {'metrics [ms]':>12} "
        f"{'per cycle [us]':>14}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for factor in (1, 4, 16):
            # a longer stream with the same speeds: the task slowed down by the factor
            t_end = 2.4 * factor
            path = Path(tmp) / f"circle_{factor}x.mcap"
            record_stream(
                SimulatedStream(robot, task, params, t_end), source, params, path, False, []
            )
            stream = load_stream(path).stream
            trace = simulate(robot, stream, make_controller(method, robot, stream, params), params)
            times = []
            for _ in range(runs):
                t0 = time.perf_counter()
                record = RunRecord.of(robot, stream.path, trace)
                run_metrics(robot, record, stream.name, method, params.singular_sigma, stream.path)
                times.append(time.perf_counter() - t0)
            wall = float(np.median(times))
            segments = len(stream.path.moves[0].curve.points) - 1
            print(
                f"{factor:>5}x {t_end:9.1f} {trace.cycles:7d} {segments:8d} "
                f"{wall * 1e3:12.1f} {wall / trace.cycles * 1e6:14.1f}"
            )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording", nargs="?", default=str(ROOT / "recordings/circle_0.85.mcap"))
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--method", default="drf")
    args = ap.parse_args()
    params = load_scaling("paper")
    path = Path(args.recording)
    replay_once(path, args.method, params)  # warm-up: imports, caches
    rows = np.array([replay_once(path, args.method, params) for _ in range(args.runs)])
    cycles = int(rows[0, 0])
    load, loop, metrics = (float(np.median(rows[:, i])) for i in (1, 2, 3))
    sim = cycles * params.T
    print(
        f"replay of {path.name}, {args.method}, {cycles} cycles = {sim:.3f} s simulated, "
        f"median of {args.runs}"
    )
    print(f"{'part':<18} {'wall [ms]':>9} {'x real time':>11}")
    for label, wall in (
        ("load", load),
        ("loop", loop),
        ("metrics", metrics),
        ("loop + metrics", loop + metrics),
        ("all", load + loop + metrics),
    ):
        print(f"{label:<18} {wall * 1e3:9.1f} {sim / wall:11.1f}")
    print(f"loop per cycle: {loop / cycles * 1e6:.1f} us")
    metrics_scaling(args.method, params, args.runs)


if __name__ == "__main__":
    main()
