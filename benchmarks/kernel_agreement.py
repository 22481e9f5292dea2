"""The compiled kernels (drfctl/_kernels.c) against their numpy references, on whole runs.

Every case runs twice in this process, with the kernels and with them switched off (the
numpy implementations beside them), and prints the largest relative difference of the
run's figures (t_real, path errors of Tables I-II, peak ratios, largest delay) and the cycle
counts. The element-wise kernels give numpy's bits; the QP's active-set solve, the tracking
term's gram and the Jacobi SVD sum in another order, so their last bits differ.
Usage: python benchmarks/kernel_agreement.py [--quick]
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager

from drfctl import limits, linalg
from drfctl.limits import position
from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.runner import run_stream
from drfctl.scaling import envelope, qp
from drfctl.scaling.terms import tracking
from drfctl.stream import SimulatedStream

#: (module, attribute) of every kernel a run uses
KERNELS = [
    (qp, "_kernel"),
    (limits, "_intersect"),
    (position, "_braking_box"),
    (tracking, "_residual"),
    (tracking, "_gram"),
    (envelope, "_path_accel_range"),
    (linalg, "_sigma_min"),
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


if __name__ == "__main__":
    main()
