"""The look-ahead speed envelope: TOPP-RA's controllable set, its scaling, its cap in the QP."""

import math
from pathlib import Path

import numpy as np
import pytest

from drfctl.planner import JointTrajectory, Planner, nominal_joint_trajectory, plan_grid
from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.runner import run_case
from drfctl.scaling.base import CycleState
from drfctl.scaling.caps import BelowRequest, SpeedOverrideCap, combine
from drfctl.scaling.envelope import (
    EnvelopeCap,
    SpeedEnvelope,
    compute_envelope,
    envelope_limits,
    planner_envelope,
    stream_envelope,
)
from drfctl.stream import SimulatedStream


@pytest.fixture(scope="module")
def circle_env(robot, circle, params):
    stream = SimulatedStream(robot, circle, params, 0.85)
    return stream, stream_envelope(robot, stream, params.envelope_margin)


def test_acceleration_rows_by_hand():
    # rows: |q'_j gdd + q''_j v0^2| <= A_j, q' = (1, -2), q'' = (0.5, 1), v0 = 2, A = (3, 4):
    # joint 0: gdd + 2 in [-3, 3] -> [-5, 1]; joint 1: -2 gdd + 4 in [-4, 4] -> [0, 4]
    env = SpeedEnvelope(
        1.0,
        np.array([0.0, 1.0]),
        np.array([5.0, 5.0]),
        np.array([[1.0, -2.0], [1.0, -2.0]]),
        np.array([[0.5, 1.0], [0.5, 1.0]]),
        np.array([10.0, 10.0]),
        np.array([3.0, 4.0]),
    )
    assert env.path_accel_range(0.5, 2.0) == pytest.approx((0.0, 1.0))
    # a joint that does not move with gamma (q' = 0) but whose q'' v0^2 exceeds its limit:
    # no gamma_ddot meets the rows
    flat = SpeedEnvelope(
        1.0,
        np.array([0.0, 1.0]),
        np.array([5.0, 5.0]),
        np.array([[0.0, 1.0], [0.0, 1.0]]),
        np.array([[2.0, 0.0], [2.0, 0.0]]),
        np.array([10.0, 10.0]),
        np.array([3.0, 4.0]),
    )
    lo, hi = flat.path_accel_range(0.5, 2.0)  # 2 * 4 = 8 > 3
    assert lo > hi
    assert flat.path_accel_range(0.5, 1.0) == pytest.approx((-4.0, 4.0))  # 2 * 1 <= 3


def test_one_computation_serves_every_t_end(robot, circle, params):
    """eq. (9): cap_lambda(gamma) = lambda cap_1(gamma / lambda), checked against a direct
    TOPP-RA computation on the planner at t_end = 2 s."""
    stream = SimulatedStream(robot, circle, params, 2.0)
    scaled = planner_envelope(robot, stream.planner, stream.q_start, 0.02, ("test", 1))
    grid = plan_grid(stream.planner)
    traj = nominal_joint_trajectory(robot, stream.planner.setpoint, grid, stream.q_start)
    direct = compute_envelope(traj, *envelope_limits(robot.limits, 0.02), 2.0)
    np.testing.assert_allclose(scaled.gamma, direct.gamma, rtol=1e-12)
    # TOPP-RA's absolute tolerances show where the speed is small (the final braking)
    np.testing.assert_allclose(scaled.v_max, direct.v_max, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(scaled.ddq, direct.ddq, rtol=1e-6, atol=1e-9)
    # served from the cache the second time
    again = planner_envelope(robot, stream.planner, stream.q_start, 0.02, ("test", 1))
    assert again.build_s == 0.0 and scaled.build_s > 0.0


def test_braking_from_the_envelope_stays_within_the_limits(circle_env):
    """A second formulation of the controllable set: from the envelope's speed at any grid
    point, braking forward at the largest deceleration the acceleration rows allow keeps
    the joint velocities and accelerations within the envelope's limits to the end."""
    _, env = circle_env
    h = 1e-4  # [s] integration step in gamma
    for start in np.linspace(0.0, env.t_end * 0.95, 9):
        g, v = float(start), env.cap_at(float(start))
        while g < env.t_end - h and v > 1e-6:
            lo, hi = env.path_accel_range(g, v)
            assert lo <= hi + 1e-9, f"no feasible gamma_ddot at gamma {g:.4f} s, v {v:.4f}"
            dq, _ = env.derivatives(g)
            assert np.all(np.abs(dq * v) <= env.qdot_max * (1 + 1e-3))
            # v^2 decreases by 2 lo h along the step (lo < 0 when braking)
            v = math.sqrt(max(v * v + 2.0 * min(lo, 0.0) * h, 0.0))
            g += h
            assert v <= env.cap_at(g) * (1 + 1e-2) + 1e-3


def test_the_lift_may_hold_gamma_dot_above_u_but_not_above_a_hard_cap(circle_env, params):
    stream, env = circle_env
    cap = EnvelopeCap(env, params.T, params.gamma_dot_max)
    T, n = params.T, len(stream.q_start)
    # inside the envelope, where the acceleration rows do not let gamma brake to 0 at once
    found = None
    for g in np.linspace(0.0, env.t_end, 2001)[1:-1]:
        v0 = 0.99 * env.cap_at(g)
        lo, hi = env.path_accel_range(g, v0)
        if lo <= hi and v0 + T * lo > 0.05:
            found = (float(g), v0, lo)
            break
    assert found is not None
    g, v0, lo = found
    state = CycleState(0, 0.0, stream.q_start, np.zeros(n), g, v0)
    b = cap.bounds(state, 0.0)
    assert b.lower == pytest.approx(v0 + T * lo) and b.lower <= b.upper
    combined = combine([BelowRequest(), SpeedOverrideCap(), cap], state, 0.0)
    assert combined.lift == b.lower
    assert combined.upper == pytest.approx(b.lower)  # u = 0 yields to the lift
    held = CycleState(0, 0.0, stream.q_start, np.zeros(n), g, v0, None, 0.01)
    hard = combine([BelowRequest(), SpeedOverrideCap(), cap], held, 0.0)
    assert hard.upper == 0.01  # the override (hard by default) rules
    soft = combine([BelowRequest(), SpeedOverrideCap(hard=False), cap], held, 0.0)
    assert soft.upper == pytest.approx(b.lower)  # ... or yields to the lift, if asked


def test_envelope_end_state_is_not_padded_to_rest():
    # a straight joint path that ends moving (q' != 0): TOPP-RA's final stage is bounded
    # by the velocity rows, not forced to gamma_dot = 0
    s = np.linspace(0.0, 1.0, 101)
    q = np.outer(s, [0.5, -0.25])
    traj = JointTrajectory(s, q, np.tile([0.5, -0.25], (101, 1)), np.zeros((101, 2)))
    env = compute_envelope(traj, np.array([1.0, 1.0]), np.array([2.0, 2.0]), 1.0)
    np.testing.assert_allclose(env.v_max, 2.0, rtol=1e-6)  # qdot_max / |q'| = 1 / 0.5


def test_envelope_run_keeps_the_path_and_the_limits(robot, circle, params):
    fb = run_case(robot, circle, params, "fb", 0.85).metrics
    env = run_case(robot, circle, params, "envelope", 0.85).metrics
    assert env.peak_vel_ratio <= 1 + 1e-9 and env.peak_acc_ratio <= 1 + 1e-9
    assert env.e_max_m < fb.e_max_m / 100  # the path kept where FB leaves it
    assert env.t_real < fb.t_real


def test_unit_planner_matches_itself(robot, circle, params):
    stream = SimulatedStream(robot, circle, params, 1.0)
    unit = Planner(stream.planner.path, 1.0, stream.planner.v_max, stream.planner.a_max)
    for g in (0.1, 0.37, 0.9):
        np.testing.assert_allclose(unit.setpoint(g).position, stream.setpoint(g).position)


DATA = Path(__file__).parent / "data" / "robots"


@pytest.mark.parametrize(
    ("robot_name", "task_name", "t_end"),
    [
        ("panda", "panda-circle", 1.0),  # 7 joints, jerk limits
        (str(DATA / "ur5.toml"), str(DATA / "ur5-circle.toml"), 1.2),  # not bundled
    ],
)
def test_other_robots_keep_the_path_within_3_times_their_base_case(robot_name, task_name, t_end):
    """Issue 12: e_max <= 3 x the base case (t_end = t_plan) and every limit held, on the
    redundant, jerk-limited Panda and on a 6-joint URDF robot nobody tuned for."""
    robot, task = load_robot(robot_name), load_task(task_name)
    params = load_scaling("paper")
    t_plan = SimulatedStream(robot, task, params, t_end).plan_check.t_plan
    base = run_case(robot, task, params, "envelope", t_plan).metrics
    fast = run_case(robot, task, params, "envelope", t_end).metrics
    assert fast.e_max_m <= 3 * base.e_max_m
    assert fast.e_max_rad <= 3 * base.e_max_rad + 1e-4
    lim = robot.limits
    for m in (base, fast):
        assert m.peak_vel_ratio <= 1 + 1e-9 and m.peak_acc_ratio <= 1 + 1e-9
        if lim.qdddot_max is not None:
            assert m.peak_jerk_ratio <= 1 + 1e-9
    assert fast.t_real < 1.2 * t_plan  # far faster than the nominal's feasible duration


RECORDINGS = Path(__file__).parent.parent / "recordings"


def test_a_recorded_stream_gets_its_envelope_from_its_own_joint_path(robot, params):
    """replay: the envelope comes from the recording's joint setpoints, or from IK of its
    poses where it has none; both keep the path and the limits, and agree."""
    from dataclasses import replace

    from drfctl.mcapio.recording import load_stream
    from drfctl.runner import run_stream
    from drfctl.stream import RecordedStream

    recorded = load_stream(RECORDINGS / "circle_0.85.mcap").stream
    poses_only = RecordedStream(
        recorded.robot,
        replace(recorded.samples, q=None),
        recorded.sample_period,
        recorded.name,
    )
    base = run_case(robot, load_task("circle"), params, "envelope", 2.351).metrics
    runs = [
        run_stream(robot, s, params, "envelope", "circle").metrics for s in (recorded, poses_only)
    ]
    for m in runs:
        assert m.peak_vel_ratio <= 1 + 1e-9 and m.peak_acc_ratio <= 1 + 1e-9
        assert m.e_max_m <= 3 * base.e_max_m
    assert runs[0].t_real == pytest.approx(runs[1].t_real, rel=0.02)
