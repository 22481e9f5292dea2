import numpy as np
import pytest

from drfctl.stream import SimulatedStream
from drfctl.topp import joint_path, min_time_rest_to_rest, time_optimal


def test_straight_joint_path_matches_the_bang_bang_trapezoid():
    # q(s) = s d, joint 1 binding: L = 1 rad, v = 1 rad/s, a = 2 rad/s^2 -> L/v + v/a = 1.5 s
    ss = np.linspace(0.0, 1.0, 50)
    qs = ss[:, None] * np.array([1.0, 0.5])
    t = min_time_rest_to_rest(ss, qs, np.array([1.0, 1.0]), np.array([2.0, 2.0]))
    assert t == pytest.approx(1.5, rel=1e-4)
    # too short to cruise: triangle 2 sqrt(L / a)
    t = min_time_rest_to_rest(ss * 0.2, qs * 0.2, np.array([1.0, 1.0]), np.array([2.0, 2.0]))
    assert t == pytest.approx(2 * np.sqrt(0.2 / 2.0), rel=1e-3)


@pytest.mark.parametrize("task_name", ["circle", "pentagon"])
def test_t_opt_is_below_the_planners_feasible_time(robot, params, circle, pentagon, task_name):
    task = circle if task_name == "circle" else pentagon
    stream = SimulatedStream(robot, task, params, 1.0)
    opt = time_optimal(robot, stream.path, stream.q_start)
    assert len(opt.per_move) == len(task.moves)
    assert sum(opt.per_move) == pytest.approx(opt.t_opt)
    # the nominal timing law at t_plan is feasible, so it cannot beat the optimum
    assert 0.5 * stream.plan_check.t_plan < opt.t_opt <= stream.plan_check.t_plan


def test_joint_path_follows_the_cartesian_path(robot, params, pentagon):
    stream = SimulatedStream(robot, pentagon, params, 2.0)
    (ss, qs), *_ = joint_path(robot, stream.path, stream.q_start, samples=20)
    move = stream.path.moves[0]
    for ell, q in zip(ss, qs, strict=True):
        np.testing.assert_allclose(robot.fk(q).translation, move.curve.position(ell), atol=1e-9)
