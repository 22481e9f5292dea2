import numpy as np
import pinocchio as pin
import pytest

from drfctl.planner import Planner, TimingLaw, Trapezoid, check_plan, start_configuration


def test_trapezoid_reaches_the_length_at_rest():
    tr = Trapezoid.plan(0.3, 0.5, 2.5)
    assert tr.t_acc == pytest.approx(0.2)
    assert tr.t_total == pytest.approx(0.3 / 0.5 + 0.2)
    assert tr.at(tr.t_total) == (0.3, 0.0, 0.0)
    ell, v, a = tr.at(tr.t_total / 2)
    assert (ell, v, a) == (pytest.approx(0.15), pytest.approx(0.5), 0.0)
    # continuity of position and speed at the phase switches
    for t in (tr.t_acc, tr.t_total - tr.t_acc):
        lo, hi = tr.at(t - 1e-9), tr.at(t + 1e-9)
        assert lo[0] == pytest.approx(hi[0], abs=1e-8)
        assert lo[1] == pytest.approx(hi[1], abs=1e-7)


def test_short_move_is_triangular():
    tr = Trapezoid.plan(0.05, 0.5, 2.5)  # 0.05 < v^2/a = 0.1
    assert tr.t_total == pytest.approx(2 * np.sqrt(0.05 / 2.5))
    assert tr.v_peak == pytest.approx(np.sqrt(0.05 * 2.5))


def test_timing_law_derivatives_match_finite_differences(circle_path):
    law = TimingLaw(circle_path, 1.0, 0.5, 2.5)
    h = 1e-6
    for g in np.linspace(0.01, 0.99, 23):
        p0, p1, pm = law.at(g), law.at(g + h), law.at(g - h)
        if p0.move != p1.move or p0.move != pm.move:
            continue
        assert (p1.ell - pm.ell) / (2 * h) == pytest.approx(p0.ell_dot, abs=1e-6)


def test_shrinking_t_end_scales_speed_and_acceleration_as_eq_9(circle_path):
    # eq. (9): v_m2 = v_m1 / lambda, a_m2 = a_m1 / lambda^2
    slow = TimingLaw(circle_path, 2.0, 0.5, 2.5)
    fast = TimingLaw(circle_path, 1.2, 0.5, 2.5)
    lam = 1.2 / 2.0
    for a, b in zip(slow.profiles, fast.profiles, strict=True):
        assert b.v_peak == pytest.approx(a.v_peak / lam)
        assert b.accel == pytest.approx(a.accel / lam**2)
    assert fast.t_end == 1.2
    np.testing.assert_allclose(fast.stop_times, [0.6, 1.2])


def test_setpoint_derivatives_match_finite_differences(circle_path):
    pl = Planner(circle_path, 1.0, 0.5, 2.5)
    h = 1e-6
    for g in (0.05, 0.2, 0.37, 0.7, 0.93):
        sp, sp1, sp0 = pl.setpoint(g), pl.setpoint(g + h), pl.setpoint(g - h)
        np.testing.assert_allclose(sp.dpos, (sp1.position - sp0.position) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(sp.ddpos, (sp1.dpos - sp0.dpos) / (2 * h), atol=1e-4)
        omega_fd = pin.log3(sp1.rotation @ sp0.rotation.T) / (2 * h)
        np.testing.assert_allclose(sp.omega, omega_fd, atol=1e-6)


def test_setpoint_starts_and_stops(circle, circle_path):
    pl = Planner(circle_path, 0.85, 0.5, 2.5)
    for g, name in ((0.0, "X1"), (0.425, "X3"), (0.85, "X5")):
        np.testing.assert_allclose(pl.setpoint(g).position, circle.poses[name].position, atol=1e-15)
    for g in (0.0, 0.425, 0.85):
        np.testing.assert_allclose(pl.setpoint(g).dpos, 0.0, atol=1e-12)


def test_t_plan_is_where_the_nominal_trajectory_touches_a_limit(robot, circle_path):
    pl = Planner(circle_path, 1.0, 0.5, 2.5)
    q0 = start_configuration(robot, pl, "X1")
    check, _ = check_plan(robot, pl, q0)
    at_plan = Planner(circle_path, check.t_plan, 0.5, 2.5)
    check2, traj = check_plan(robot, at_plan, q0)
    assert max(check2.peak_vel_ratio, check2.peak_acc_ratio) == pytest.approx(1.0, abs=1e-9)
    assert check2.t_plan == pytest.approx(check.t_plan, rel=1e-9)
    # the analytic joint velocities agree with finite differences of the IK solutions
    k = len(traj.gamma) // 3
    dg = traj.gamma[k + 1] - traj.gamma[k - 1]
    np.testing.assert_allclose(
        traj.qdot[k], (traj.q[k + 1] - traj.q[k - 1]) / dg, rtol=2e-3, atol=1e-4
    )


def test_an_unreachable_path_sample_names_the_robot(robot, circle, params):
    """The IK along the path fails at a sample out of reach: the error names the sample,
    the robot and the residual."""
    from drfctl.errors import UnreachablePoseError
    from drfctl.planner import nominal_joint_trajectory
    from drfctl.stream import SimulatedStream

    stream = SimulatedStream(robot, circle, params, 2.0)
    sp = stream.setpoint(1.0)
    far = sp._replace(position=sp.position + np.array([2.0, 0.0, 0.0]))  # 2 m out of reach
    with pytest.raises(UnreachablePoseError, match=r"of robot er3a-c60 \(best IK residual"):
        nominal_joint_trajectory(robot, lambda g: far, np.array([0.0]), stream.q_start)


def test_the_plan_is_solved_once_per_task_and_scaled_whatever_the_order(
    robot, circle, params, tmp_path, monkeypatch
):
    """eq. (9): one IK of the path at t_end = 1 s serves every t_end of the task; the same
    numbers to the bit whichever t_end asks first (computed, then kept in the process, then
    read from the disk cache); equal to the direct computation at the t_end itself (IK of
    that timing law) to round-off."""
    from drfctl import planner as planner_module
    from drfctl.planner import nominal_joint_trajectory, plan_grid
    from drfctl.stream import SimulatedStream

    monkeypatch.setenv("DRFCTL_CACHE_DIR", str(tmp_path))  # empty: the first one computes

    calls = []
    real = planner_module.nominal_joint_trajectory

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    def checks(t_ends):
        planner_module._UNIT_PATHS.clear()
        return {t: SimulatedStream(robot, circle, params, t).plan_check for t in t_ends}

    try:
        planner_module.nominal_joint_trajectory = counting
        forward = checks([0.65, 0.85, 1.5])
        assert len(calls) == 1
        backward = checks([1.5, 0.85, 0.65])
    finally:
        planner_module.nominal_joint_trajectory = real
    assert forward == backward
    assert len({c.t_plan for c in forward.values()}) == 1  # t_plan is the task's (eq. 9)
    stream = SimulatedStream(robot, circle, params, 0.85)
    direct = nominal_joint_trajectory(
        robot, stream.planner.setpoint, plan_grid(stream.planner), stream.q_start
    )
    scaled = stream.plan_trajectory
    np.testing.assert_allclose(scaled.gamma, direct.gamma, rtol=1e-14)
    np.testing.assert_allclose(scaled.q, direct.q, atol=1e-9)
    np.testing.assert_allclose(scaled.qdot, direct.qdot, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(scaled.qddot, direct.qddot, rtol=1e-6, atol=1e-7)
    vr, ar = direct.peak_ratios(robot)
    assert forward[0.85].peak_vel_ratio == pytest.approx(vr, rel=1e-9)
    assert forward[0.85].peak_acc_ratio == pytest.approx(ar, rel=1e-9)


def test_a_nominal_sample_outside_the_limits_is_named_with_its_gamma(robot, circle_path):
    """The plan check's position-limit check names the first sample outside, at its t_end."""
    from drfctl import planner as planner_module
    from drfctl.errors import JointLimitError

    pl = Planner(circle_path, 2.0, 0.5, 2.5)
    q0 = start_configuration(robot, pl, "X1")
    unit = planner_module.unit_joint_path(robot, pl, q0)
    q = unit.q.copy()
    q[[100, 200], 2] = robot.limits.q_max[2] + 0.1  # samples 100 and 200 outside joint 3
    outside = planner_module.JointTrajectory(unit.gamma, q, unit.qdot, unit.qddot)
    real = planner_module.unit_joint_path
    planner_module.unit_joint_path = lambda *args, **kwargs: outside
    try:
        with pytest.raises(JointLimitError) as info:
            check_plan(robot, pl, q0)
    finally:
        planner_module.unit_joint_path = real
    assert f"gamma = {unit.gamma[100] * 2.0:.4f} s" in str(info.value)
    assert robot.joint_names[2] in str(info.value)
