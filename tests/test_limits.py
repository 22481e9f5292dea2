import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from drfctl.limits import AccelerationLimit, JointBox, PositionLimit, VelocityLimit

T = 0.002
Q_MIN, Q_MAX = np.array([-1.0]), np.array([1.0])
A, V = np.array([20.0]), np.array([4.0])


def box():
    return JointBox([PositionLimit(Q_MIN, Q_MAX, A), VelocityLimit(V), AccelerationLimit(A)])


def test_far_from_limits_only_velocity_and_acceleration_bind():
    b = box().velocity_box(np.array([0.0]), np.array([3.99]), T)
    assert b.upper[0] == 4.0  # velocity limit
    assert b.lower[0] == 3.99 - 20.0 * T  # acceleration limit


def test_braking_bound_stops_exactly_at_the_limit():
    # from the bound, braking at the acceleration limit ends within q_max
    lim = PositionLimit(Q_MIN, Q_MAX, A)
    for q0 in (0.0, 0.9, 0.99, 0.9999):
        q = np.array([q0])
        v = lim.velocity_box(q, np.zeros(1), T).upper
        q = q + v * T
        while v[0] > 0:
            v = np.maximum(v - A * T, 0.0)
            q = q + v * T
        assert q[0] <= Q_MAX[0] + 1e-12


def test_near_limit_the_bound_is_tighter_than_the_velocity_limit():
    lim = PositionLimit(Q_MIN, Q_MAX, A)
    near = lim.velocity_box(np.array([0.99]), np.zeros(1), T).upper[0]
    far = lim.velocity_box(np.array([0.0]), np.zeros(1), T).upper[0]
    assert near < 4.0 < far
    # v^2/(2a) + v T = 0.01 at the bound
    assert abs(near**2 / 40.0 + near * T - 0.01) < 1e-12


@settings(max_examples=300, deadline=None)
@given(
    q=st.floats(-1.0, 1.0),
    v=st.floats(-4.0, 4.0),
    steps=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=400),
)
def test_box_is_never_empty_and_keeps_the_joint_inside(q, v, steps):
    """From any admitted state, any command inside the box keeps the next box non-empty."""
    jb = box()
    qv, vv = np.array([q]), np.array([v])
    b = jb.velocity_box(qv, np.zeros(1), T)
    vv = np.clip(vv, b.lower, b.upper)  # an admitted starting command
    qv = qv + vv * T
    for frac in steps:
        b = jb.velocity_box(qv, vv, T)
        assert b.lower[0] <= b.upper[0] + 1e-12
        cmd = b.lower + frac * (b.upper - b.lower)
        assert abs(cmd[0]) <= V[0] + 1e-12
        assert abs(cmd[0] - vv[0]) <= A[0] * T + 1e-12
        vv = cmd
        qv = qv + vv * T
        assert Q_MIN[0] - 1e-12 <= qv[0] <= Q_MAX[0] + 1e-12


def test_active_limits_are_reported_per_limit():
    jb = box()
    q, prev = np.array([0.0]), np.array([1.0])
    act = jb.active(np.array([1.0 + 20.0 * T]), q, prev, T)
    assert act["acceleration"][0] and not act["velocity"][0] and not act["position"][0]
