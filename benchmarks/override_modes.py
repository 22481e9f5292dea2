"""The envelope method under a speed override, in its two modes (hard cap / feasible decel).

    python benchmarks/override_modes.py

For the circle at t_end 0.85 and 2.6 s and the pentagon at 1.0 s, with the bundled
overrides step-0.3 and stop-and-go: t_real [s], e_max [m] and [rad], how long gamma_dot
stayed above the override [ms] and by how much at most, and the peak acceleration ratio.
"""

from __future__ import annotations

from dataclasses import replace

from drfctl.profiles import load_override, load_robot, load_scaling, load_task
from drfctl.runner import run_stream
from drfctl.stream import SimulatedStream

CASES = (("circle", 0.85), ("circle", 2.6), ("pentagon", 1.0))


def main() -> None:
    robot, params = load_robot("er3a-c60"), load_scaling("paper")
    print(
        f"{'task':<9} {'t_end':>5} {'override':<12} {'mode':<6} {'t_real':>7} {'e_max_m':>9} "
        f"{'e_max_rad':>9} {'above_ms':>8} {'excess':>6} {'acc':>7}"
    )
    for task_name, t_end in CASES:
        task = load_task(task_name)
        for name in ("step-0.3", "stop-and-go"):
            for decel in (0, 1):
                p = replace(params, envelope_override_decel=decel)
                stream = SimulatedStream(robot, task, p, t_end, load_override(name))
                result = run_stream(robot, stream, p, "envelope", task_name)
                tr, m = result.trace, result.metrics
                capped = tr.override < 1.0
                excess = tr.gamma_dot[capped] - tr.override[capped]
                above_ms = float((excess > 1e-12).sum() * p.T * 1e3)
                print(
                    f"{task_name:<9} {t_end:5.2f} {name:<12} {'decel' if decel else 'hard':<6} "
                    f"{m.t_real:7.3f} {m.e_max_m:9.2e} {m.e_max_rad:9.2e} {above_ms:8.0f} "
                    f"{max(excess.max(initial=0.0), 0.0):6.3f} {m.peak_acc_ratio:7.4f}"
                )


if __name__ == "__main__":
    main()
