"""Replay-vs-run agreement: scale each shipped recording and the same simulated case.

Prints, per case and method, the run's and the replay's metrics and their differences.
Usage: python benchmarks/replay_agreement.py [--recordings DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.replay import replay_stream
from drfctl.runner import run_case

CASES = [("circle", t) for t in (1.45, 1.25, 1.05, 0.85, 0.65)] + [
    ("pentagon", t) for t in (2.2, 1.6, 1.0)
]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--recordings", default=str(Path(__file__).parent.parent / "recordings"))
    ap.add_argument("--methods", default="drf,fb")
    args = ap.parse_args()
    robot, params = load_robot("er3a-c60"), load_scaling("paper")
    print(
        f"{'case':<15} {'method':<6} {'e_max run':>10} {'replay':>10} {'rel':>7} "
        f"{'e_mean run':>10} {'replay':>10} {'rel':>7} {'t_ratio run':>11} {'replay':>8} "
        f"{'rel':>7}"
    )
    for task, t_end in CASES:
        rec = Path(args.recordings) / f"{task}_{t_end:.2f}.mcap"
        for method in args.methods.split(","):
            a = run_case(robot, load_task(task), params, method, t_end).metrics
            b = replay_stream(rec, method, robot, "paper", [], None, False, [])[0].metrics
            rel = [
                abs(y - x) / x
                for x, y in (
                    (a.e_max_m, b.e_max_m),
                    (a.e_mean_m, b.e_mean_m),
                    (a.t_ratio, b.t_ratio),
                )
            ]
            print(
                f"{task + ' ' + str(t_end):<15} {method:<6} {a.e_max_m:10.3e} {b.e_max_m:10.3e}"
                f" {rel[0]:7.1%} {a.e_mean_m:10.3e} {b.e_mean_m:10.3e} {rel[1]:7.1%} "
                f"{a.t_ratio:11.3f} {b.t_ratio:8.3f} {rel[2]:7.1%}"
            )


if __name__ == "__main__":
    main()
