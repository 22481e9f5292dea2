"""Solver faults: a failed or late QP is never emitted; the robot decelerates safely."""

import os
import signal
import sys
import time

import numpy as np
import piqp
import pytest
import typer

from drfctl.errors import SolverError
from drfctl.limits import JointBox, default_limits
from drfctl.mcapio.cycles import CYCLE_TOPIC
from drfctl.mcapio.framing import read_mcap
from drfctl.mcapio.source import source_from_profiles
from drfctl.profiles import resolve
from drfctl.runner import run_stream
from drfctl.scaling import DelayRecovery, Feedforward, QPScaler, SafeScaler
from drfctl.simulate import simulate
from drfctl.stream import SimulatedStream


class FailingSolver:
    """piqp's solver, made to fail (status, or NaN result) on chosen calls of solve()."""

    def __init__(self, solver, fail_on: set[int], mode: str = "status") -> None:
        self._solver, self.fail_on, self.mode, self.calls = solver, fail_on, mode, 0
        self.settings = solver.settings
        self.setup, self.update = solver.setup, solver.update

    def solve(self):
        status = self._solver.solve()
        self.calls += 1
        if self.calls - 1 in self.fail_on and self.mode == "status":
            return piqp.PIQP_MAX_ITER_REACHED
        return status

    @property
    def result(self):
        res = self._solver.result
        if self.calls - 1 in self.fail_on and self.mode == "nan":
            return type("R", (), {"x": np.full_like(res.x, np.nan)})()
        return res


def controller(robot, stream, params, method, fail_on, mode="status"):
    """Faults on chosen cycles: piqp solves every cycle (no warm start), call k = cycle k."""
    from dataclasses import replace

    box = JointBox(default_limits(robot.limits))
    qp = QPScaler(robot, stream, replace(params, warm_start=0), box)
    qp.solver = FailingSolver(qp.solver, fail_on, mode)
    safe = SafeScaler(qp, box, robot.limits.qddot_max, params.T)
    if method == "fb":
        return Feedforward(safe)
    return DelayRecovery(safe, params.K, params.Ki, params.Kd, params.Kf, params.Ff, params.T)


class Recorder:
    def __init__(self):
        self.status = []

    def __call__(self, state, cmd):
        self.status.append(cmd.step.status)


def assert_limits(robot, trace, tol=1e-9):
    lim = robot.limits
    assert np.all(np.abs(trace.qdot) <= lim.qdot_max + tol)
    assert np.all(np.abs(trace.qddot) <= lim.qddot_max + tol)
    assert np.all(trace.q_all >= lim.q_min - tol) and np.all(trace.q_all <= lim.q_max + tol)


@pytest.mark.parametrize("mode", ["status", "nan"])
@pytest.mark.parametrize("method", ["drf", "fb"])
def test_injected_faults_fall_back_and_recover(robot, circle, params, method, mode):
    stream = SimulatedStream(robot, circle, params, 1.45)
    fail_on = set(range(100, 130)) | {400, 401, 700}
    rec = Recorder()
    trace = simulate(
        robot, stream, controller(robot, stream, params, method, fail_on, mode), params, rec
    )
    fallback = [k for k, s in enumerate(rec.status) if s.startswith("fallback")]
    assert fallback == sorted(fail_on)
    expected = "PIQP_MAX_ITER_REACHED" if mode == "status" else "non-finite solution"
    assert all(expected in rec.status[k] for k in fallback)
    assert_limits(robot, trace)
    # during a fallback the path speed only goes down
    g = trace.gamma_dot
    assert all(g[k] <= g[k - 1] + 1e-15 for k in range(101, 130))
    # and the run recovers: it ends at the end of the path, at rest
    assert trace.gamma_final == stream.t_end
    assert rec.status[-1] == "solved"


def test_fallback_decelerates_as_fast_as_the_limits_allow(robot, circle, params):
    stream = SimulatedStream(robot, circle, params, 1.45)
    rec = Recorder()
    # from cycle 200 to 269 the QP is gone: the robot stops within the acceleration limits
    ctl = controller(robot, stream, params, "fb", set(range(200, 270)))
    trace = simulate(robot, stream, ctl, params, rec)
    speeds = np.abs(trace.qdot[200:260]).max(axis=1)
    assert speeds[-1] == 0.0
    step = robot.limits.qddot_max * params.T
    ratios = np.abs(trace.qdot[200:260] - trace.qdot[199:259]) / step
    assert ratios.max() <= 1 + 1e-9
    assert np.isclose(ratios.max(axis=1)[:5], 1.0).all()  # the binding joint brakes at a_max
    assert_limits(robot, trace)
    assert rec.status[270] == "solved" and trace.gamma_final == stream.t_end  # recovered


def test_a_solver_that_never_recovers_ends_the_run_clearly(robot, circle, params, tmp_path):
    stream = SimulatedStream(robot, circle, params, 1.45)
    with pytest.raises(SolverError, match="still failing with the robot stopped"):
        simulate(
            robot, stream, controller(robot, stream, params, "drf", set(range(50, 10**6))), params
        )


def test_a_run_that_fails_part_way_leaves_a_finished_log_marked_failed(
    robot, circle, params, tmp_path, monkeypatch
):
    import drfctl.runner as runner

    def failing(robot_, stream_, params_, method, task_name, on_cycle=None, *_progress):
        ctl = controller(robot_, stream_, params_, method, set(range(50, 10**6)))
        trace = simulate(robot_, stream_, ctl, params_, on_cycle)
        raise AssertionError(f"should have failed, ran {trace.cycles} cycles")

    monkeypatch.setattr(runner, "run_stream", failing)
    stream = SimulatedStream(robot, circle, params, 1.45)
    log = tmp_path / "failed.mcap"
    source = source_from_profiles(
        resolve("robot", "er3a-c60"), __import__("pathlib").Path(circle.source), robot, circle.name
    )
    with pytest.raises(SolverError):
        runner.run_logged(robot, stream, params, "drf", "circle", log, source, [])
    c = read_mcap(log)
    assert not c.truncated
    assert c.metadata["summary"]["status"] == "failed"
    assert "still failing" in c.metadata["summary"]["error"]
    statuses = [m["qp_status"] for _, m in c.messages[CYCLE_TOPIC]]
    assert statuses[:50] == ["solved"] * 50 and all(s.startswith("fallback") for s in statuses[50:])


def test_time_budget_rejects_slow_solutions(robot, pentagon, params):
    from dataclasses import replace

    tight = replace(params, solve_budget_us=1e-3)  # every solve is slower than 1 ns
    stream = SimulatedStream(robot, pentagon, tight, 2.2)
    with pytest.raises(SolverError, match="time budget exceeded"):
        run_stream(robot, stream, tight, "fb", "pentagon")


def test_default_runs_never_fall_back(robot, circle, params):
    rec = Recorder()
    stream = SimulatedStream(robot, circle, params, 0.65)
    run_stream(robot, stream, params, "drf", "circle", rec)
    assert set(rec.status) == {"solved"}


def test_step_stays_bounded_at_a_singular_configuration(robot, circle, params):
    # wrist singularity: q5 = 0 aligns the axes of joints 4 and 6 (the elbow singularity,
    # the arm stretched, lies outside joint 3's limits on this robot)
    q = np.array([0.0, 0.4, 0.3, 0.0, 0.0, 0.0])
    sigma = np.linalg.svd(robot.jacobian(q), compute_uv=False)
    assert sigma[-1] < 1e-6
    stream = SimulatedStream(robot, circle, params, 1.45)
    qp = QPScaler(robot, stream, params)
    # the path is far from this configuration: the QP is asked for a large correction
    from drfctl.scaling.base import CycleState

    state = CycleState(10, 0.02, q, np.zeros(robot.dof), 0.3, 1.0)
    problem = qp.build(state, 1.0)
    n = robot.dof
    assert np.linalg.eigvalsh(problem.P[:n, :n]).min() >= 0.99 * params.singular_damping
    step = qp.step(state, 1.0)
    assert step.sigma_min < params.singular_sigma
    assert np.all(np.isfinite(step.qdot))
    box = JointBox(default_limits(robot.limits)).velocity_box(q, state.qdot_prev, params.T)
    assert np.all(step.qdot >= box.lower - 1e-12) and np.all(step.qdot <= box.upper + 1e-12)


def test_damping_is_unchanged_away_from_singularities(robot, circle, params):
    stream = SimulatedStream(robot, circle, params, 1.45)
    qp = QPScaler(robot, stream, params)
    from drfctl.scaling.base import CycleState

    state = CycleState(0, 0.0, stream.q_start, np.zeros(robot.dof), 0.0, 0.0)
    step = qp.step(state, 1.0)
    assert step.sigma_min > params.singular_sigma  # the circle stays well conditioned
    problem = qp.build(state, 1.0)
    assert problem.objectives["damping"].P[0, 0] == params.damping
    W = qp.term("tracking").W
    assert problem.P[0, 0] == pytest.approx(problem.A[:, 0] @ W @ problem.A[:, 0] + params.damping)


def test_near_singular_cycles_are_logged(robot, params, tmp_path):
    from drfctl.profiles import MoveSpec, Pose, TaskProfile, profiles_dir

    # a line in the forearm's plane through the wrist singularity (q5 crosses 0 on the way)
    X = robot.fk(np.array([0.0, 0.4, 0.3, 0.0, 0.0, 0.0]))
    dx = np.array([0.04, 0.0, 0.0])
    a, b = X.translation - dx, X.translation + dx
    task = TaskProfile(
        "wrist",
        "",
        "er3a-c60",
        "xz",
        "A",
        {"A": Pose("A", a, X.rotation), "B": Pose("B", b, X.rotation)},
        (MoveSpec("line", "B"),),
        "<wrist>",
    )
    stream = SimulatedStream(robot, task, params, 3.0)
    log = tmp_path / "wrist.mcap"
    # the log embeds some task profile text; the run itself uses the in-memory task
    source = source_from_profiles(
        resolve("robot", "er3a-c60"), profiles_dir() / "tasks" / "circle.toml", robot, "wrist"
    )
    result = runner_logged(robot, stream, params, "fb", "wrist", log, source)
    flags = [m["near_singular"] for _, m in read_mcap(log).messages[CYCLE_TOPIC]]
    assert any(flags) and result.metrics.near_singular_cycles == sum(flags)
    assert_limits(robot, result.trace)


def runner_logged(robot, stream, params, method, name, log, source):
    from drfctl.runner import run_logged

    return run_logged(robot, stream, params, method, name, log, source, [])


# ------------------------------------------------------------------ exit codes and the log


def _status(path):
    return read_mcap(path).metadata["summary"]["status"]


def _run(tmp_path, capsys, name):
    from drfctl.cli import main

    out = tmp_path / name
    code = main(["run", "--task", "pentagon", "--set", "T=0.008", "-o", str(out)])
    return code, out, capsys.readouterr().err


@pytest.mark.parametrize(
    ("raise_", "status", "exit_code", "message"),
    [
        (KeyboardInterrupt, "interrupted", 2, "interrupted; the log"),
        (lambda: SolverError(3, "max iterations"), "failed", 2, "QP failed at cycle 3"),
    ],
)
def test_an_interrupted_or_failed_run_exits_non_zero_and_its_log_says_so(
    tmp_path, capsys, monkeypatch, raise_, status, exit_code, message
):
    import drfctl.runner

    real = drfctl.runner.run_stream

    def stopping(robot, stream, params, method, task, hook, progress=None):
        def on_cycle(state, cmd):
            hook(state, cmd)
            if state.k == 50:
                raise raise_()

        return real(robot, stream, params, method, task, on_cycle, progress)

    monkeypatch.setattr(drfctl.runner, "run_stream", stopping)
    code, out, err = _run(tmp_path, capsys, "stop.mcap")
    assert (code, _status(out)) == (exit_code, status)
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_completed_run_exits_zero_even_if_interrupted_after_its_log_is_in_place(
    tmp_path, capsys, monkeypatch
):
    import drfctl.cli

    def interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C
        time.sleep(1)  # the handler raises here

    code, out, err = _run(tmp_path, capsys, "ok.mcap")
    assert (code, _status(out), err) == (0, "completed", "")
    # Ctrl-C while the summary is printed: the log is complete, so is the command
    monkeypatch.setattr(drfctl.cli.typer, "echo", interrupted)
    code, out, err = _run(tmp_path, capsys, "late.mcap")
    assert (code, _status(out)) == (0, "completed")
    assert err.strip() == f"drfctl: interrupted after {out} was complete"


def test_ctrl_c_in_a_command_without_outputs_is_one_line_and_130(capsys, monkeypatch):
    import drfctl.inspection
    from drfctl.cli import main

    def interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)

    monkeypatch.setattr(drfctl.inspection, "inspect_file", interrupted)
    assert main(["inspect", "recordings/circle_0.85.mcap"]) == 130
    assert capsys.readouterr().err == "drfctl: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored

    # a command that handles the signal itself and says so (paper, sweep): its line only
    def stopped(*args, **kwargs):
        print("drfctl: stopped by SIGINT: ...", file=sys.stderr)
        raise typer.Exit(130)

    monkeypatch.setattr(drfctl.inspection, "inspect_file", stopped)
    assert main(["inspect", "recordings/circle_0.85.mcap"]) == 130
    assert capsys.readouterr().err == "drfctl: stopped by SIGINT: ...\n"


def test_an_override_time_no_log_can_hold_is_refused(tmp_path, capsys):
    from drfctl.cli import main

    csv = tmp_path / "ov.csv"
    csv.write_text("time,value\n0.2,0.5\n1e308,1\n")
    argv = ["record", "--task", "pentagon", "--set", "T=0.008", "--override", str(csv)]
    assert main([*argv, "-o", str(tmp_path / "s.mcap")]) == 2
    err = capsys.readouterr().err
    assert err == f"drfctl: error: {csv}: row 3: time must be <= 1e6 s, got 1e+308 s\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ov.csv"]
