"""The envelope method on the paper's relative sweep (T = 2 ms, defaults), beside DRF and FB.

    python benchmarks/envelope_sweep.py [--methods envelope,drf,fb] [--set K=V ...]

Prints per task and lambda: e_max [m], angular e_max [rad], t_real / t_opt and the peak
limit ratios, and the acceptance ratios against the base case (lambda = 1).
"""

from __future__ import annotations

import argparse
import time

from drfctl.paper import PAPER_T_END, T_BASE
from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.runner import run_case
from drfctl.stream import SimulatedStream
from drfctl.topp import time_optimal


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--methods", default="envelope")
    ap.add_argument("--robot", default="er3a-c60")
    ap.add_argument("--tasks", default="circle,pentagon")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    robot = load_robot(args.robot)
    params = load_scaling("paper", args.set)
    print(
        f"{'task':<9} {'method':<9} {'lambda':>6} {'e_max_m':>9} {'e_max_rad':>9} "
        f"{'t/t_opt':>7} {'vel':>7} {'acc':>7} {'e/base':>7} {'wall_s':>6}"
    )
    for task_name in args.tasks.split(","):
        task = load_task(task_name)
        ref = SimulatedStream(robot, task, params, T_BASE[task_name])
        t_plan = ref.plan_check.t_plan
        t_opt = time_optimal(robot, ref.path, ref.q_start).t_opt
        for method in args.methods.split(","):
            base = None
            for paper_t in PAPER_T_END[task_name]:
                lam = paper_t / T_BASE[task_name]
                t0 = time.perf_counter()
                m = run_case(robot, task, params, method, lam * t_plan).metrics
                wall = time.perf_counter() - t0
                base = base or m
                print(
                    f"{task_name:<9} {method:<9} {lam:6.3f} {m.e_max_m:9.2e} "
                    f"{m.e_max_rad:9.2e} {m.t_real / t_opt:7.3f} {m.peak_vel_ratio:7.4f} "
                    f"{m.peak_acc_ratio:7.4f} {m.e_max_m / base.e_max_m:7.2f} {wall:6.2f}"
                )


if __name__ == "__main__":
    main()
