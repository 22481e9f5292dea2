"""Per-cycle wall time of a DRF step by robot: 6 vs 7 joints, without and with jerk limits.

Four configurations, each on its own robot's circle task at that task's default t_end, run
RUNS times interleaved in this process: the ER3A-C60 (6 joints), the same with jerk limits
(ramp 20 ms), the Panda without its jerk limits, and the Panda as bundled (Franka's jerk
limits). Prints the median and p99 of the whole controller step [us] and the ratios of the
medians to the ER3A-C60's, measured in the same run.
Usage: python benchmarks/robot_timing.py [--runs 3]
"""

from __future__ import annotations

import argparse
import copy
from dataclasses import replace

import numpy as np
from step_timing import plain_run

from drfctl.profiles import load_robot, load_scaling, load_task


def with_jerk(robot, qdddot_max):
    out = copy.copy(robot)
    out.limits = replace(robot.limits, qdddot_max=qdddot_max)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    params = load_scaling("paper")
    er3a, panda = load_robot("er3a-c60"), load_robot("panda")
    circle, panda_circle = load_task("circle"), load_task("panda-circle")
    cases = {
        "er3a-c60 (6 joints)": (er3a, circle),
        "er3a-c60 + jerk (20 ms ramp)": (with_jerk(er3a, er3a.limits.qddot_max / 0.02), circle),
        "panda without jerk limits": (with_jerk(panda, None), panda_circle),
        "panda (7 joints, jerk limits)": (panda, panda_circle),
    }
    samples: dict[str, list[np.ndarray]] = {name: [] for name in cases}
    for _ in range(args.runs):
        for name, (robot, task) in cases.items():
            samples[name].append(plain_run(robot, task, params, "drf", task.t_end))
    print(f"DRF step, T = {params.T * 1e3:g} ms, {args.runs} runs per case, interleaved")
    print(f"{'case':<32} {'cycles':>7} {'median':>8} {'p99':>8} {'x er3a':>7}")
    base = None
    for name, runs in samples.items():
        total = np.concatenate(runs)
        med, p99 = np.median(total), np.percentile(total, 99)
        base = base or med
        print(f"{name:<32} {len(total):>7} {med:8.1f} {p99:8.1f} {med / base:7.2f}")
    print("step time [us]: kinematics, QP assembly and solve, outer loop, limit boxes")


if __name__ == "__main__":
    main()
