"""Per-cycle wall time of the scaling step (kinematics + QP + outer loop) against its floor.

Circle task at t_end = 0.85 s. Each method runs RUNS times, interleaved, in this process;
every controller step is timed. The *floor* is what the step cannot do without, measured
in the same process right after each run on that run's own cycles: piqp's dense solver
(set up once, then update + solve) on the run's recorded QPs, pinocchio's tool Jacobian
and placement at the run's configurations, and the two log3 of the pose errors. Prints
median, p99 and max [us], step / floor, DRF/FB and ENVELOPE/FB, the real-time factor
T / p99, and the share of cycles the warm start solved without piqp. ``--parts`` adds a
run with part timers (piqp, pinocchio, outer loop, setpoints).
Usage: python benchmarks/step_timing.py [--runs 5] [--t-end 0.85] [--methods fb,drf,envelope]
       [--parts]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
import pinocchio as pin
import piqp

from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.scaling import make_controller
from drfctl.simulate import simulate
from drfctl.stream import SimulatedStream


class Clock:
    """Accumulates the time spent in wrapped callables during one controller step."""

    def __init__(self) -> None:
        self.spent: dict[str, float] = defaultdict(float)

    def wrap(self, label: str, fn):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.spent[label] += time.perf_counter() - t0

        return timed


class TimedSolver:
    """piqp's DenseSolver with its setup, update and solve calls timed."""

    def __init__(self, solver, clock: Clock) -> None:
        self._solver = solver
        self.settings = solver.settings
        self.setup = clock.wrap("piqp", solver.setup)
        self.update = clock.wrap("piqp", solver.update)
        self.solve = clock.wrap("piqp", solver.solve)

    @property
    def result(self):
        return self._solver.result


class TimedRobot:
    """The robot as the scaler sees it, with its pinocchio calls timed."""

    def __init__(self, robot, clock: Clock) -> None:
        self.dof = robot.dof
        self.fk_and_jacobian = clock.wrap("pinocchio", robot.fk_and_jacobian)


class TimedScaler:
    """The QP scaler with its step timed (the rest of a controller step is the outer loop)."""

    def __init__(self, scaler, clock: Clock) -> None:
        self.step = clock.wrap("scaler", scaler.step)


class TimedController:
    """The controller of a run, with every step and its parts timed."""

    def __init__(self, inner, clock: Clock) -> None:
        self.inner, self.clock = inner, clock
        self.rows: list[tuple[float, float, float]] = []

    def step(self, state):
        self.clock.spent.clear()
        t0 = time.perf_counter()
        cmd = self.inner.step(state)
        total = time.perf_counter() - t0
        spent = self.clock.spent
        self.rows.append(
            (total, spent["piqp"], spent["pinocchio"], total - spent["scaler"], spent["setpoint"])
        )
        return cmd


def plain_run(robot, task, params, method: str, t_end: float) -> np.ndarray:
    """Only the whole step timed: the figures without the parts' timer overhead."""
    stream = SimulatedStream(robot, task, params, t_end)
    timed = TimedController(make_controller(method, robot, stream, params), Clock())
    simulate(robot, stream, timed, params)
    return np.array(timed.rows[1:])[:, 0] * 1e6


class Capture:
    """The scaler's build, wrapped: keeps every cycle's QP and configuration."""

    def __init__(self, scaler) -> None:
        self.build = scaler.build
        self.problems: list = []
        self.qs: list[np.ndarray] = []

    def __call__(self, state, u):
        problem = self.build(state, u)
        self.problems.append(problem)
        self.qs.append(state.q)
        return problem


def captured_run(robot, task, params, method: str, t_end: float):
    """A run with every QP kept, and its scaler's warm-start counts."""
    stream = SimulatedStream(robot, task, params, t_end)
    controller = make_controller(method, robot, stream, params)
    scaler = controller.scaler.inner
    capture = Capture(scaler)
    scaler.build = capture
    simulate(robot, stream, controller, params)
    return capture, scaler.warm_hits, scaler.piqp_solves


def floor_times(robot, capture: Capture) -> np.ndarray:
    """[us] per cycle: piqp update + solve on the cycle's QP, pinocchio kinematics at its q,
    two log3 (the pose errors), each timed alone."""
    model, data, fid = robot.model, robot.data, robot.frame_id
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    solver = piqp.DenseSolver()
    solver.settings.verbose = False
    solver.settings.eps_abs = solver.settings.eps_rel = 1e-10
    first = capture.problems[0]
    solver.setup(first.P, first.c, None, None, None, None, None, first.x_l, first.x_u)
    solver.solve()
    R = pin.exp3(np.array([0.1, -0.2, 0.3]))
    out = np.empty(len(capture.problems) - 1)
    perf = time.perf_counter
    for i, (problem, q) in enumerate(zip(capture.problems[1:], capture.qs[1:], strict=True)):
        t0 = perf()
        solver.update(P=problem.P, c=problem.c, x_l=problem.x_l, x_u=problem.x_u)
        solver.solve()
        pin.computeFrameJacobian(model, data, q, fid, lwa)
        pin.updateFramePlacement(model, data, fid)
        pin.log3(R)
        pin.log3(R)
        out[i] = (perf() - t0) * 1e6
    return out


def instrumented_run(robot, task, params, method: str, t_end: float) -> np.ndarray:
    stream = SimulatedStream(robot, task, params, t_end)
    clock = Clock()
    controller = make_controller(method, robot, stream, params)
    safe = controller.scaler  # the solver-fault fallback around the QP scaler
    scaler = safe.inner
    solver = scaler.solver
    # time the piqp calls and the pinocchio calls made by this run's scaler only
    scaler.solver = TimedSolver(solver, clock)
    scaler.robot = TimedRobot(robot, clock)
    stream.setpoint = clock.wrap("setpoint", stream.setpoint)
    safe.inner = TimedScaler(scaler, clock)
    timed = TimedController(controller, clock)
    simulate(robot, stream, timed, params)
    return np.array(timed.rows[1:]) * 1e6  # [us]; cycle 0 includes the solver setup


def _spread(values) -> str:
    return f"{np.median(values):.2f} ({np.min(values):.2f} - {np.max(values):.2f})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--t-end", type=float, default=0.85)
    ap.add_argument("--methods", default="fb,drf,envelope", help="FB first: the reference")
    ap.add_argument("--parts", action="store_true", help="also time the step's parts")
    args = ap.parse_args()
    methods = args.methods.split(",")
    robot, params, task = load_robot("er3a-c60"), load_scaling("paper"), load_task("circle")
    plain: dict[str, list[np.ndarray]] = {m: [] for m in methods}
    floors: dict[str, list[np.ndarray]] = {m: [] for m in methods}
    warm: dict[str, list[tuple[int, int]]] = {m: [] for m in methods}
    samples: dict[str, list[np.ndarray]] = {m: [] for m in methods}
    for _ in range(args.runs):
        for method in methods:
            plain[method].append(plain_run(robot, task, params, method, args.t_end))
            capture, hits, solves = captured_run(robot, task, params, method, args.t_end)
            floors[method].append(floor_times(robot, capture))
            warm[method].append((hits, solves))
            if args.parts:
                samples[method].append(instrumented_run(robot, task, params, method, args.t_end))
    print(
        f"circle, t_end {args.t_end} s, T = {params.T * 1e3:g} ms, {args.runs} runs per "
        "method, interleaved"
    )
    print(
        f"{'method':<8} {'cycles':>7} {'median':>8} {'p99':>8} {'max':>8} {'T/p99':>7} "
        f"{'floor':>7} {'step/floor':>10} {'warm':>6}"
    )
    stats = {}
    for method in methods:
        total = np.concatenate(plain[method])
        floor = np.median(np.concatenate(floors[method]))
        hits = sum(h for h, _ in warm[method])
        solves = sum(s for _, s in warm[method])
        med, p99 = np.median(total), np.percentile(total, 99)
        stats[method] = (med, p99)
        print(
            f"{method.upper():<8} {len(total):>7} {med:8.1f} {p99:8.1f} {total.max():8.1f} "
            f"{params.T * 1e6 / p99:7.1f} {floor:7.1f} {med / floor:10.2f} "
            f"{hits / max(hits + solves, 1):6.1%}"
        )
    ref = methods[0]
    for method in methods[1:]:
        print(
            f"{method.upper()} / {ref.upper()}: median {stats[method][0] / stats[ref][0]:.3f}, "
            f"p99 {stats[method][1] / stats[ref][1]:.3f}"
        )
    # the same ratios run by run (a run's step against the floor measured right after it,
    # a method's run against FB's of the same round): robust to the machine's drift
    print("run by run, median (min - max) over the runs:")
    for method in methods:
        steps = [np.median(t) for t in plain[method]]
        per_floor = [a / np.median(f) for a, f in zip(steps, floors[method], strict=True)]
        line = f"  {method.upper():<8} step/floor {_spread(per_floor)}"
        if method != ref:
            refs = [np.median(t) for t in plain[ref]]
            line += f"   {method.upper()} / {ref.upper()} {_spread(np.divide(steps, refs))}"
        print(line)
    print("columns: step = one controller step [us] (kinematics, QP, outer loop); floor =")
    print("piqp update + solve on the same run's QPs + pinocchio kinematics + 2 log3 [us],")
    print("median; warm = cycles solved on the previous active set (no piqp call)")
    if not args.parts:
        return
    print("with part timers (their overhead included):")
    print(
        f"{'method':<8} {'cycles':>7} {'median':>8} {'p99':>8} {'max':>8} {'T/p99':>7} "
        f"{'piqp':>6} {'pinocchio':>9} {'glue':>6} {'outer loop':>10} {'setpoints':>9}"
    )
    for method, runs in samples.items():
        rows = np.vstack(runs)
        total, piqp_t, pino, outer, setp = (rows[:, i] for i in range(5))
        med, p99, mx = np.median(total), np.percentile(total, 99), total.max()
        share_q = np.median(piqp_t / total)
        share_p = np.median(pino / total)
        print(
            f"{method.upper():<8} {len(total):>7} {med:8.1f} {p99:8.1f} {mx:8.1f} "
            f"{params.T * 1e6 / p99:7.1f} {share_q:6.0%} {share_p:9.0%} "
            f"{1 - share_q - share_p:6.0%} {np.median(outer):8.1f}us "
            f"{np.median(setp):7.1f}us"
        )
    print("piqp (update + solve calls), pinocchio (kinematics + Jacobian) and the rest as")
    print("shares of each step (median); outer loop = step minus the QP scaler's step;")
    print("setpoints = time in the stream's x_d(gamma) queries (memoised per gamma)")


if __name__ == "__main__":
    main()
