"""The compiled kernels (drfctl/_kernels.c) against their numpy references, on whole runs.

Every case runs twice in this process, with the kernels and with them switched off (the
numpy implementations beside them), and prints the largest relative difference of the
run's figures (t_real, path errors of Tables I-II, peak ratios, largest delay) and the cycle
counts. The element-wise kernels give numpy's bits; the QP's active-set solve, the tracking
term's gram and the Jacobi SVD sum in another order, so their last bits differ. Then the
median controller step with and without them (circle, t_end 0.85 s, 5 alternations).
Usage: python benchmarks/kernel_agreement.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
from contextlib import contextmanager

from drfctl import limits, linalg, nearest, plan_kernel
from drfctl import stream as streams
from drfctl.limits import compiled as box_compiled
from drfctl.limits import position
from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.runner import run_stream
from drfctl.scaling import drf, envelope, make_controller, qp
from drfctl.scaling.terms import compiled as sum_compiled
from drfctl.scaling.terms import tracking
from drfctl.simulate import simulate
from drfctl.stream import SimulatedStream

#: (module, attribute) of every kernel a run uses
KERNELS = [
    (qp, "_kernel"),
    (limits, "_intersect"),
    (position, "_braking_box"),
    (box_compiled, "_default_box"),  # the three default limits' box in one call
    (tracking, "_residual"),
    (tracking, "_gram"),
    (sum_compiled, "_qp_objective"),  # the default terms' sum in one call
    (envelope, "_path_accel_range"),
    (envelope, "_min_cap"),
    (envelope, "_envelope_bounds"),
    (linalg, "_sigma_min"),
    (drf, "_window_sum"),
    (plan_kernel, "planner_motion"),  # read when a planner is built
    (streams, "_hermite_motion"),  # read when a recorded stream is built
    (nearest, "_nearest_segments"),  # the metrics' path errors and path-miss check
]
FIELDS = [
    "t_real",
    "e_max_m",
    "e_mean_m",
    "e_max_rad",
    "e_mean_rad",
    "peak_vel_ratio",
    "peak_acc_ratio",
    "max_delay_s",
]
CASES = {"circle": [0.85, 0.65, 0.45, 1.5], "pentagon": [1.0, 2.0, 3.0]}


@contextmanager
def numpy_only():
    saved = [getattr(m, name) for m, name in KERNELS]
    for m, name in KERNELS:
        setattr(m, name, None)
    try:
        yield
    finally:
        for (m, name), value in zip(KERNELS, saved, strict=True):
            setattr(m, name, value)


def figures(robot, task, params, method: str, t_end: float) -> dict:
    stream = SimulatedStream(robot, task, params, t_end)
    return run_stream(robot, stream, params, method, task.name).metrics.as_dict()


def step_median_us(robot, task, params, method: str) -> float:
    """The median controller step [us] of one run of the circle at t_end = 0.85 s."""
    stream = SimulatedStream(robot, task, params, 0.85)
    controller = make_controller(method, robot, stream, params)
    step, times = controller.step, []

    def timed(state):
        t0 = time.perf_counter()
        out = step(state)
        times.append(time.perf_counter() - t0)
        return out

    controller.step = timed
    simulate(robot, stream, controller, params)
    return statistics.median(times) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="one t_end per task")
    args = ap.parse_args()
    if any(getattr(m, name) is None for m, name in KERNELS):
        raise SystemExit("the kernels are not built (pip install -e . compiles them)")
    robot, params = load_robot("er3a-c60"), load_scaling("paper")
    print(f"{'task':<9} {'method':<9} {'t_end':>5} {'cycles':>13} {'largest rel. diff':>18}  field")
    worst: dict[str, float] = {}
    for task_name, t_ends in CASES.items():
        task = load_task(task_name)
        for method in ("fb", "drf", "envelope"):
            for t_end in t_ends[:1] if args.quick else t_ends:
                compiled = figures(robot, task, params, method, t_end)
                with numpy_only():
                    reference = figures(robot, task, params, method, t_end)
                diffs = {
                    f: abs(compiled[f] - reference[f]) / max(abs(reference[f]), 1e-300)
                    for f in FIELDS
                }
                field = max(diffs, key=diffs.__getitem__)
                worst[method] = max(worst.get(method, 0.0), diffs[field])
                cycles = f"{reference['cycles']} -> {compiled['cycles']}"
                print(
                    f"{task_name:<9} {method:<9} {t_end:5.2f} {cycles:>13} "
                    f"{diffs[field]:18.2e}  {field}"
                )
    print("largest relative difference by method: " + ", ".join(
        f"{m} {d:.1e}" for m, d in worst.items()
    ))  # fmt: skip
    circle = load_task("circle")
    print("median step [us], circle 0.85 s, 5 alternations: compiled, numpy, numpy / compiled")
    for method in ("fb", "drf", "envelope"):
        pairs = []
        for _ in range(5):
            compiled = step_median_us(robot, circle, params, method)
            with numpy_only():
                pairs.append((compiled, step_median_us(robot, circle, params, method)))
        ratio = statistics.median(b / a for a, b in pairs)
        a, b = (statistics.median(x) for x in zip(*pairs, strict=True))
        print(f"{method:<9} {a:8.1f} {b:8.1f} {ratio:6.2f}")


if __name__ == "__main__":
    main()
