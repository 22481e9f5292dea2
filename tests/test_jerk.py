"""Jerk limits: the jerk box, the jerk-aware velocity and position limits, stop distances."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drfctl.limits import (
    AccelerationLimit,
    JerkLimit,
    JerkPositionLimit,
    JerkVelocityLimit,
    JointBox,
)
from drfctl.limits.jerk import stop_distance

TOL = 1e-9


def simulated_stop(v: float, a: float, A: float, J: float, dt: float = 1e-6) -> float:
    """Distance of the time-optimal jerk-limited stop, by fine explicit integration.

    Bang-bang on the jerk: ramp the acceleration down (to -A at most) while the velocity
    left after ramping it back to zero, v - a^2 / (2 J), is still positive; then ramp up.
    """
    x = 0.0
    while v > 0.0 or a > 0.0:
        releasing = a < 0 and v - a * a / (2 * J) <= 0.0  # the brake ends at v = 0, a = 0
        j = J if releasing else (-J if a > -A else 0.0)
        a = max(a + j * dt, -A)
        v += a * dt
        x += v * dt
    return x


@pytest.mark.parametrize(
    ("v", "a"),
    [(1.0, 0.0), (0.05, 0.0), (1.0, 10.0), (0.5, -5.0), (2.0, -20.0), (0.01, -15.0), (0.0, 8.0)],
)
def test_stop_distance_matches_a_fine_simulation(v, a):
    A, J = 20.0, 400.0
    exact = stop_distance(np.array([v]), np.array([a]), np.array([A]), np.array([J]))[0]
    assert exact == pytest.approx(simulated_stop(v, a, A, J), rel=2e-3, abs=1e-6)


def test_stop_distance_is_zero_moving_away_and_grows_with_speed():
    A, J = np.array([20.0]), np.array([400.0])
    assert stop_distance(np.array([-1.0]), np.array([-3.0]), A, J)[0] == 0.0
    d = [stop_distance(np.array([v]), np.zeros(1), A, J)[0] for v in (0.1, 0.5, 1.0, 2.0)]
    assert all(x < y for x, y in itertools.pairwise(d))


def test_jerk_box_bounds_the_change_of_acceleration():
    T, J = 0.002, np.array([1000.0])
    b = JerkLimit(J).velocity_box(np.zeros(1), np.array([1.0]), T, np.array([5.0]))
    acc = (np.array([b.lower[0], b.upper[0]]) - 1.0) / T
    assert acc == pytest.approx([5.0 - 1000.0 * T, 5.0 + 1000.0 * T])


def test_velocity_limit_leaves_room_to_ramp_the_acceleration_down():
    T, V, J = 0.002, np.array([2.0]), np.array([500.0])
    lim = JerkVelocityLimit(V, J)
    up = lim.velocity_box(np.zeros(1), np.array([1.9]), T).upper[0]
    a = (up - 1.9) / T
    assert up + a * a / (2 * J[0]) == pytest.approx(V[0])
    # ramping a down by J T per cycle from there never exceeds V
    v = up
    while a > 0:
        a = max(a - J[0] * T, 0.0)
        v += a * T
        assert v <= V[0] + 1e-12


def box(q_min, q_max, V, A, J):
    return JointBox(
        [
            JerkPositionLimit(q_min, q_max, V, A, J),
            JerkVelocityLimit(V, J),
            AccelerationLimit(A),
            JerkLimit(J),
        ]
    )


@settings(max_examples=300, deadline=None)
@given(
    q0=st.floats(-0.99, 0.99),
    V=st.floats(0.5, 6.0),
    A=st.floats(5.0, 40.0),
    ramp=st.floats(0.002, 0.2),  # time [s] the jerk limit needs to ramp 0 -> A
    T=st.sampled_from([0.001, 0.002, 0.004, 0.008]),
    steps=st.lists(st.sampled_from([0.0, 1.0, 0.5, 0.9, 0.1]), min_size=1, max_size=500),
)
def test_every_command_in_the_box_keeps_all_four_limits(q0, V, A, ramp, T, steps):
    """From rest anywhere inside the limits, any sequence of commands chosen inside the box
    (including always its upper or lower end) keeps position, velocity, acceleration and jerk
    within their limits, and the box never empties."""
    q_min, q_max = np.array([-1.0]), np.array([1.0])
    Vv, Av, Jv = np.array([V]), np.array([A]), np.array([A / ramp])
    jb = box(q_min, q_max, Vv, Av, Jv)
    q, v, a = np.array([q0]), np.zeros(1), np.zeros(1)
    for frac in steps:
        b = jb.velocity_box(q, v, T, a)
        assert b.lower[0] <= b.upper[0] + TOL
        cmd = b.lower + frac * (b.upper - b.lower)
        acc = (cmd - v) / T
        jerk = (acc - a) / T
        assert abs(cmd[0]) <= V + TOL
        assert abs(acc[0]) <= A * (1 + TOL)
        assert abs(jerk[0]) <= Jv[0] * (1 + TOL)
        q, v, a = q + cmd * T, cmd, acc
        assert q_min[0] - TOL <= q[0] <= q_max[0] + TOL


def test_one_cycles_position_box_is_the_batchs_row_to_the_bit():
    """The jerk-aware position limit of one configuration (no broadcasting) against the
    same states as one batch (broadcast): every row the same bits, far from, near and
    braking against either limit."""
    rng = np.random.default_rng(9)
    n, N, T = 7, 400, 0.002
    q_min, q_max = -rng.uniform(1.5, 2.5, n), rng.uniform(1.5, 2.5, n)
    limit = JerkPositionLimit(
        q_min, q_max, np.full(n, 2.0), rng.uniform(8.0, 15.0, n), rng.uniform(3e3, 8e3, n)
    )
    span = q_max - q_min
    q = q_min + span * rng.choice([0.0005, 0.01, 0.5, 0.99, 0.9995], (N, n))
    qdot_prev = rng.uniform(-2.0, 2.0, (N, n))
    qddot_prev = rng.uniform(-8.0, 8.0, (N, n))
    batch = limit.velocity_box(q, qdot_prev, T, qddot_prev)
    for i in range(N):
        one = limit.velocity_box(q[i], qdot_prev[i], T, qddot_prev[i])
        np.testing.assert_array_equal(one.lower, batch.lower[i])
        np.testing.assert_array_equal(one.upper, batch.upper[i])
    braking = batch.upper < qdot_prev + T * np.minimum(limit.A, qddot_prev + limit.J * T)
    assert braking.any() and (~braking).any()  # both branches taken
