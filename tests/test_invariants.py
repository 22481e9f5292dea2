"""Limit safety searched for counter-examples: random tasks, speeds, gains, periods.

Every commanded joint position, velocity and acceleration stays within the limits (1e-9)
at every cycle, for every method, and every run terminates. Method ``none`` is included:
it is unscaled by design, but its commands are clipped into the same limit box. Half the
examples add a jerk limit (a ramp time qddot_max / qdddot_max of 1 ms to 0.1 s), which
then holds too, and half a random speed override (steps down to 0, back up to 1).

The default run tries a few examples; DRFCTL_LONG=1 selects the long profile
(``pytest tests/test_invariants.py -p no:cacheprovider`` with DRFCTL_LONG=1 and,
optionally, DRFCTL_EXAMPLES=N).
"""

import copy
import itertools
import os
from dataclasses import replace

import numpy as np
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

from drfctl.errors import DrfctlError, RunTimeoutError
from drfctl.override import SpeedOverride
from drfctl.profiles import MoveSpec, Pose, TaskProfile
from drfctl.rotations import euler_xyz_deg
from drfctl.runner import run_stream
from drfctl.stream import SimulatedStream

LONG = os.environ.get("DRFCTL_LONG") == "1"
EXAMPLES = int(os.environ.get("DRFCTL_EXAMPLES", "300" if LONG else "6"))
TOL = 1e-9

coord = st.tuples(st.floats(0.30, 0.50), st.floats(-0.15, 0.15), st.floats(0.37, 0.55))
tilt = st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-20, 20))


@st.composite
def tasks(draw):
    n = draw(st.integers(1, 4))
    points = [np.array(draw(coord)) for _ in range(n + 1)]
    for a, b in itertools.pairwise(points):
        assume(np.linalg.norm(b - a) > 0.02)
    poses, moves = {}, []
    for i, p in enumerate(points):
        d = np.array(draw(tilt))
        poses[f"P{i}"] = Pose(f"P{i}", p, euler_xyz_deg(np.array([5.0, -175.0, 5.0]) + d))
    for i in range(n):
        if draw(st.booleans()):
            moves.append(MoveSpec("line", f"P{i + 1}"))
        else:  # an arc through a point pushed off the chord
            a, b = points[i], points[i + 1]
            normal = np.cross(b - a, [0.0, 0.0, 1.0])
            normal /= np.linalg.norm(normal) or 1.0
            via = (a + b) / 2 + draw(st.floats(0.01, 0.06)) * draw(
                st.sampled_from([-1, 1])
            ) * normal
            poses[f"V{i}"] = Pose(f"V{i}", via, poses[f"P{i + 1}"].rotation)
            moves.append(MoveSpec("arc", f"P{i + 1}", f"V{i}"))
    return TaskProfile("random", "", "er3a-c60", "xy", "P0", poses, tuple(moves), "<random>")


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=not LONG,
    # in the default run a failure is reported as found (shrinking it can take minutes);
    # the long profile shrinks it to a minimal example
    phases=list(Phase) if LONG else [Phase.explicit, Phase.reuse, Phase.generate],
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.filter_too_much,
        HealthCheck.data_too_large,
    ],
)
@given(
    task=tasks(),
    t_end=st.floats(0.15, 4.0),
    method=st.sampled_from(["drf", "fb", "none", "envelope"]),
    K=st.floats(0.0, 2.0),
    Kf=st.floats(0.0, 200.0),
    Ff=st.integers(1, 300),
    T=st.sampled_from([0.001, 0.002, 0.004, 0.008]),
    ramp=st.one_of(st.none(), st.floats(0.001, 0.1)),
    override=st.one_of(
        st.none(),
        st.lists(
            st.tuples(st.floats(0.0, 3.0), st.sampled_from([0.0, 0.1, 0.3, 0.7, 1.0])),
            min_size=1,
            max_size=4,
            unique_by=lambda r: r[0],
        ),
    ),
)
def test_limits_hold_and_runs_terminate(
    robot, params, task, t_end, method, K, Kf, Ff, T, ramp, override
):
    p = replace(params, K=K, envelope_K=10.0 * K, Kf=Kf, Ff=Ff, T=T)
    if ramp is not None:  # the same robot with a jerk limit
        robot = copy.copy(robot)
        robot.limits = replace(robot.limits, qdddot_max=robot.limits.qddot_max / ramp)
    speed = None
    if override is not None:
        rows = [*sorted(override), (max(r[0] for r in override) + 0.5, 1.0)]  # lifted at last
        speed = SpeedOverride(np.array([r[0] for r in rows]), np.array([r[1] for r in rows]))
    try:
        stream = SimulatedStream(robot, task, p, t_end, speed)
        if method == "none":
            stream.joint_trajectory  # noqa: B018  (the nominal joints must exist)
        t_plan = stream.plan_check.t_plan
    except DrfctlError:
        assume(False)  # a random task outside the workspace or the joint limits
    # "terminates": within ten times the longer of t_end and t_plan (the shortest feasible
    # nominal duration), plus the time the override may hold the path, plus 1 s. A jerk-
    # limited robot asked for t_end = t_plan / 7 needs more than ten times t_end (seen:
    # 2.9 s for t_end = 0.15 s, t_plan = 0.99 s).
    held = float(speed.times[-1]) if speed is not None else 0.0
    p = replace(p, timeout_factor=(10.0 * max(t_end, t_plan) + held) / stream.t_end)
    try:
        result = run_stream(robot, stream, p, method, task.name)
    except RunTimeoutError as exc:  # pragma: no cover - this is the failure being searched
        raise AssertionError(f"run did not terminate: {exc}") from None
    tr, lim = result.trace, robot.limits
    assert np.all(np.abs(tr.qdot) <= lim.qdot_max + TOL)
    assert np.all(np.abs(tr.qddot) <= lim.qddot_max + TOL)
    assert np.all(tr.q_all >= lim.q_min - TOL) and np.all(tr.q_all <= lim.q_max + TOL)
    if lim.qdddot_max is not None:
        assert np.all(np.abs(tr.qdddot) <= lim.qdddot_max * (1 + TOL))
    if speed is not None:
        capped = tr.override < 1.0
        assert np.all(tr.gamma_dot[capped] <= tr.override[capped] + 1e-12)
    assert tr.gamma_final == stream.t_end
    assert np.max(np.abs(tr.qdot[-1])) <= p.rest_qdot
