"""End to end: the closed loop on the paper's tasks."""

import numpy as np
import pytest

from drfctl.runner import run_case
from drfctl.stream import SimulatedStream

TOL = 1e-9


@pytest.fixture(scope="module")
def t_plan(robot, circle, params):
    return SimulatedStream(robot, circle, params, 1.0).plan_check.t_plan


@pytest.fixture(scope="module")
def easy_runs(robot, circle, params, t_plan):
    """The least demanding case: the nominal trajectory is feasible (t_end = 1.1 t_plan)."""
    return {m: run_case(robot, circle, params, m, 1.1 * t_plan) for m in ("drf", "fb")}


@pytest.mark.parametrize("method", ["drf", "fb"])
def test_least_demanding_case_follows_the_path(easy_runs, method):
    m = easy_runs[method].metrics
    assert m.e_max_m < 1e-4  # sub-millimetre, in fact below 0.1 mm
    assert m.e_max_rad < 1e-4
    assert m.t_ratio == pytest.approx(1.0, abs=0.01)
    assert m.peak_acc_ratio < 1.0  # nothing saturated


def test_drf_stays_with_fb_when_nothing_saturates(easy_runs):
    # with no limit active the QP still trades a hair of speed (gamma_dot ~ 1 - 1e-4)
    # against the linearisation error; DRF's fly-wheel (7) integrates that gamma_dot - u
    # and lags by at most a couple of cycles. Same path, same time, to a cycle or two.
    # (the lag while on the path: once gamma is at t_end, t - gamma grows by T a cycle while
    # the arm settles at the final pose, 5 cycles here)
    a, b = easy_runs["drf"], easy_runs["fb"]
    on_path = a.trace.gamma < a.trace.t_end
    assert np.max(a.trace.e_gamma[on_path]) < 2.5 * a.trace.T
    assert abs(a.trace.cycles - b.trace.cycles) <= 2
    assert a.metrics.e_max_m == pytest.approx(b.metrics.e_max_m, abs=1e-6)
    assert a.metrics.e_mean_m == pytest.approx(b.metrics.e_mean_m, abs=1e-6)


def assert_within_limits(robot, trace):
    lim = robot.limits
    assert np.all(np.abs(trace.qdot) <= lim.qdot_max + TOL)
    assert np.all(np.abs(trace.qddot) <= lim.qddot_max + TOL)
    q = trace.q_all
    assert np.all(q >= lim.q_min - TOL) and np.all(q <= lim.q_max + TOL)


@pytest.mark.parametrize("method", ["drf", "fb", "none"])
@pytest.mark.parametrize(("task", "t_end"), [("circle", 0.65), ("pentagon", 1.0)])
def test_limits_are_never_exceeded(robot, params, circle, pentagon, method, task, t_end):
    task_profile = circle if task == "circle" else pentagon
    result = run_case(robot, task_profile, params, method, t_end)
    assert_within_limits(robot, result.trace)
    m = result.metrics
    assert m.peak_vel_ratio <= 1 + TOL and m.peak_acc_ratio <= 1 + TOL
    assert result.trace.gamma_final == result.stream.t_end
    # the run ended at rest at the end of the path
    assert np.max(np.abs(result.trace.qdot[-1])) <= params.rest_qdot
    # demanding: the nominal trajectory exceeds the limits, so the scaling slowed it down
    assert m.t_ratio > 1.2


def test_trace_is_consistent(easy_runs, params):
    tr = easy_runs["drf"].trace
    np.testing.assert_allclose(np.diff(tr.t), params.T)
    # the robot model integrates the command exactly
    np.testing.assert_allclose(tr.q[1:], tr.q[:-1] + tr.qdot[:-1] * params.T, atol=1e-15)
    np.testing.assert_allclose(
        tr.gamma[1:], np.minimum(tr.gamma[:-1] + tr.gamma_dot[:-1] * params.T, tr.t_end), atol=1e-15
    )
    np.testing.assert_allclose(tr.e_gamma, tr.t - tr.gamma, atol=1e-15)
    assert tr.t_real == pytest.approx(tr.cycles * params.T)


@pytest.fixture(scope="module")
def panda_runs(panda, panda_circle, params):
    """The second bundled robot (7 joints, jerk limits) on its task at the default t_end."""
    return {m: run_case(panda, panda_circle, params, m, 1.0) for m in ("drf", "fb", "none")}


@pytest.mark.parametrize("method", ["drf", "fb", "none"])
def test_panda_keeps_every_limit_including_jerk(panda, panda_runs, method):
    result = panda_runs[method]
    tr, lim = result.trace, panda.limits
    assert_within_limits(panda, tr)
    assert np.all(np.abs(tr.qdddot) <= lim.qdddot_max * (1 + TOL))
    assert np.max(np.abs(tr.qdddot) / lim.qdddot_max) > 0.99  # the jerk limit does bind
    assert tr.gamma_final == result.stream.t_end
    assert np.max(np.abs(tr.qdot[-1])) <= 1e-4


def test_panda_scaling_follows_the_path_and_the_arm_returns_to_its_posture(panda_runs):
    # nominal peaks are 1.7 x qdot_max and 7.7 x qddot_max: without scaling the tool
    # leaves the path by decimetres; with it, by millimetres
    assert panda_runs["none"].metrics.e_max_m > 0.1
    assert panda_runs["drf"].metrics.e_max_m < 5e-3
    assert panda_runs["fb"].metrics.e_max_m < 1.5e-2
    # the task is closed (X5 = X1): the null-space posture term brings the 7th degree
    # of freedom back to where it started instead of letting it drift
    for method in ("drf", "fb"):
        tr, q0 = panda_runs[method].trace, panda_runs[method].stream.q_start
        assert np.max(np.abs(tr.q_final - q0)) < 0.05, method


def test_panda_feasible_case_is_exact(panda, panda_circle, params):
    t_plan = SimulatedStream(panda, panda_circle, params, 1.0).plan_check.t_plan
    m = run_case(panda, panda_circle, params, "drf", 1.1 * t_plan).metrics
    assert m.e_max_m < 5e-5 and m.t_ratio == pytest.approx(1.0, abs=0.01)


# ------------------------------------------------------------------ budget and traversal


def test_the_run_budget_follows_the_feasible_duration(robot, circle, params):
    from drfctl.simulate import cycle_budget, feasible_duration

    assert cycle_budget(params, 0.85) == 4750  # ceil((10 x 0.85 s + 1 s) / 2 ms)
    stream = SimulatedStream(robot, circle, params, 0.05)
    assert feasible_duration(stream) == pytest.approx(2.351, abs=1e-3)  # t_plan
    assert cycle_budget(params, feasible_duration(stream)) == 12256
    # t_plan (a dense IK of the path) is computed only when the budget of t_end runs out
    r = run_case(robot, circle, params, "drf", 0.85)
    assert "_plan" not in r.stream.__dict__
    r = run_case(robot, circle, params, "drf", 0.05)
    # 1252 cycles since the QP's exact optimum every cycle (a6bd1f5; 1255 before)
    assert "_plan" in r.stream.__dict__ and r.metrics.cycles == 1252


def test_a_run_that_ends_without_traversing_its_path_is_not_done(robot, circle, params):
    from drfctl.errors import PathNotTraversedError

    # below the sample period's resolution (refused by the command line): gamma jumps to
    # t_end in 3 cycles while the tool has not moved, and the closed circle ends where it
    # starts; the metrics alone (e_max 1.5e-5 m) would call this a perfect run
    with pytest.raises(PathNotTraversedError) as info:
        run_case(robot, circle, params, "drf", 0.003)
    assert str(info.value) == (
        "the run reached t_end at rest without traversing its path: the tool stayed 0.250 m "
        "from a point of it (path_miss_m), its path error e_max is 1.55e-05 m"
    )
    # method none sends the nominal trajectory as it is: reported, not refused
    m = run_case(robot, circle, params, "none", 0.03).metrics
    assert (m.traversed, m.cycles) == (False, 33)
    assert m.path_miss_m == pytest.approx(0.25, abs=1e-3) and m.e_max_m < 1e-3
    m = run_case(robot, circle, params, "none", 0.85).metrics
    assert m.traversed and m.path_miss_m == pytest.approx(0.1357, abs=1e-3)


def test_at_rest_needs_velocity_acceleration_and_the_final_pose(robot):
    from drfctl.simulate import REST_ANGLE_RAD, REST_POSITION_M, REST_QDDOT, at_rest

    q = robot.q_seed
    tool = robot.fk(q)
    final = (tool.translation.copy(), tool.rotation.copy())
    zero = np.zeros(robot.dof)
    assert at_rest(robot, q, zero, zero, 1e-4, final)
    # a joint reversing (velocity through zero, braking hard) is not at rest
    swing = zero.copy()
    swing[2] = 5.0 * REST_QDDOT
    assert not at_rest(robot, q, zero, swing, 1e-4, final)
    # nor is a tool at rest beside the final pose
    moved = q.copy()
    moved[0] += 3 * REST_POSITION_M
    assert not at_rest(robot, moved, zero, zero, 1e-4, final)
    turned = q.copy()
    turned[5] += 2 * REST_ANGLE_RAD  # the last joint only turns the tool about its axis
    assert not at_rest(robot, turned, zero, zero, 1e-4, final)
    fast = zero.copy()
    fast[1] = 2e-4
    assert not at_rest(robot, q, fast, zero, 1e-4, final)


def test_every_run_ends_settled_at_the_final_pose(easy_runs):
    from drfctl.simulate import REST_ANGLE_RAD, REST_POSITION_M, REST_QDDOT

    for res in easy_runs.values():
        tr, robot = res.trace, res.robot
        end = res.stream.setpoint(tr.t_end)
        err = robot.pose_error(tr.q_final, end.pose)
        assert np.linalg.norm(err[:3]) <= REST_POSITION_M
        assert np.linalg.norm(err[3:]) <= REST_ANGLE_RAD
        assert np.max(np.abs(tr.qddot[-1])) <= REST_QDDOT


def test_the_trace_keeps_the_scalers_tool_poses_equal_to_the_kinematics(
    robot, panda, easy_runs, panda_runs
):
    """The QP's kinematics pass gives the tool pose at each cycle's q: the trace keeps it,
    and it is the robot's forward kinematics of q to the bit (the record takes it rather
    than computing them again)."""
    assert panda_runs["none"].trace.tool_positions is None  # unscaled: no kinematics pass
    runs = [(robot, r) for r in easy_runs.values()]
    runs += [(panda, panda_runs[m]) for m in ("drf", "fb")]
    for model, run in runs:
        trace = run.trace
        positions, rotations = model.tool_poses(trace.q)
        assert np.array_equal(trace.tool_positions, positions)
        assert np.array_equal(trace.tool_rotations, rotations)
        assert np.array_equal(run.record.tool.positions[:-1], positions)


def test_a_cycle_without_the_scalers_pose_leaves_the_record_to_compute_them(
    robot, circle, params, monkeypatch
):
    """A scaler that does not report the pose in some cycle (a fallback cycle, a scaler of
    another kind): the trace has none, and the record computes every pose itself."""
    from drfctl.record import RunRecord
    from drfctl.scaling import make_controller
    from drfctl.simulate import simulate

    stream = SimulatedStream(robot, circle, params, 1.0)
    controller = make_controller("fb", robot, stream, params)
    step = controller.step

    def without_pose_at_cycle_7(state):
        cmd = step(state)
        if state.k == 7:
            return cmd._replace(step=cmd.step._replace(tool_position=None, tool_rotation=None))
        return cmd

    controller.step = without_pose_at_cycle_7
    trace = simulate(robot, stream, controller, params)
    assert trace.tool_positions is None and trace.tool_rotations is None
    record = RunRecord.of(robot, stream.path, trace)
    positions, rotations = robot.tool_poses(trace.q_all)
    assert np.array_equal(record.tool.positions, positions)
    assert np.array_equal(record.tool.rotations, rotations)


def test_the_loop_keeps_nothing_the_garbage_collector_walks_cycle_by_cycle(robot, circle, params):
    """What the closed loop keeps of each cycle (q, qdot, the signals, the reported tool
    poses) is arrays and plain tuples, which the collector does not track: the objects it
    tracks do not grow with the cycles (a kept ScalerStep, a NamedTuple, stays tracked, and
    each full collection walked them all: 10-42 ms stalls in a 100 s loop)."""
    import gc

    from drfctl.runner import run_stream

    tracked = {}

    def hook(state, cmd):
        if state.k in (500, 2500):
            gc.collect()  # plain tuples of untracked values are untracked here
            tracked[state.k] = len(gc.get_objects())

    stream = SimulatedStream(robot, circle, params, 6.0)  # ~3000 cycles
    result = run_stream(robot, stream, params, "drf", circle.name, hook)
    assert result.trace.cycles > 2500
    assert tracked[2500] - tracked[500] < 100  # not one (or more) a cycle over 2000 cycles
    assert result.trace.tool_positions is not None  # the reported poses were kept
    start = robot.fk(stream.q_start).translation
    np.testing.assert_allclose(result.trace.tool_positions[0], start, rtol=0, atol=1e-12)


def test_the_loop_leaves_the_objects_made_before_it_out_of_the_collector_s_passes(
    robot, circle, params
):
    """While the loop runs, what existed before it is frozen (a full collection then walks
    only the loop's own objects) and thawed after it; a caller's own freeze, and a
    collector switched off, are left as they are."""
    import gc

    from drfctl.runner import run_stream

    def frozen_at_cycle_10():
        seen = []

        def hook(state, cmd):
            if state.k == 10:
                seen.append(gc.get_freeze_count())

        run_stream(robot, SimulatedStream(robot, circle, params, 0.85), params, "fb", "c", hook)
        return seen[0]

    before = gc.get_freeze_count()
    if before:
        pytest.skip("objects frozen by someone else in this process")
    assert frozen_at_cycle_10() > 1000 and gc.get_freeze_count() == 0
    gc.freeze()
    try:
        theirs = gc.get_freeze_count()
        # not frozen again, nor thawed (a frozen object that dies still counts down)
        assert theirs - 100 <= frozen_at_cycle_10() <= theirs
        assert theirs - 100 <= gc.get_freeze_count() <= theirs
    finally:
        gc.unfreeze()
    gc.disable()
    try:
        assert frozen_at_cycle_10() == 0
    finally:
        gc.enable()


def test_the_loop_without_the_compiled_integration_is_the_same_run(
    robot, circle, params, monkeypatch
):
    """simulate.integrate's numpy expressions (where drfctl/_kernels.c is not built) and
    the compiled call give the same run to the bit."""
    from drfctl import simulate as sim
    from drfctl.scaling import make_controller

    def trace():
        stream = SimulatedStream(robot, circle, params, 0.85)
        return sim.simulate(robot, stream, make_controller("drf", robot, stream, params), params)

    compiled = trace()
    monkeypatch.setattr(sim, "_integrate", None)
    plain = trace()
    assert plain.cycles == compiled.cycles
    for name in ("q", "qdot", "qddot", "gamma", "gamma_dot", "u"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(compiled, name))
    np.testing.assert_array_equal(plain.q_final, compiled.q_final)
