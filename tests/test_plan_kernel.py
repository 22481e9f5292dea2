"""The compiled planner setpoint (planner_motion) against the planner's own objects, to the bit."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drfctl.path import Arc, CartesianPath, Line, Move, OrientationSpline, Polyline
from drfctl.plan_kernel import flatten, planner_motion
from drfctl.planner import Planner

pytestmark = pytest.mark.skipif(planner_motion is None, reason="drfctl/_kernels.c not built")

_POINTS = st.lists(st.floats(-0.8, 0.8, allow_nan=False), min_size=3, max_size=3)
_TURNS = st.lists(st.floats(-2.5, 2.5, allow_nan=False), min_size=3, max_size=3)


def _path(points: list, turns: list, kinds: list[bool]) -> CartesianPath:
    """Moves through ``points`` (a line where ``kinds`` says False, else an arc through the
    next point), each end pose turned by the next rotation vector of ``turns``."""
    moves, i = [], 0
    rotation = pin.exp3(np.array(turns[0]))
    for k, arc in enumerate(kinds):
        start = np.array(points[i])
        if arc and i + 2 < len(points):
            via, end = np.array(points[i + 1]), np.array(points[i + 2])
            try:
                curve = Arc.through(start, via, end)
            except ValueError:
                continue
            R_via = rotation @ pin.exp3(np.array(turns[(k + 1) % len(turns)]) * 0.5)
            R_end = R_via @ pin.exp3(np.array(turns[(k + 2) % len(turns)]) * 0.5)
            orient = OrientationSpline(
                (0.0, curve.via_angle * curve.radius, curve.length), (rotation, R_via, R_end)
            )
            i += 2
        elif i + 1 < len(points):
            end = np.array(points[i + 1])
            if np.linalg.norm(end - start) < 1e-3:
                i += 1
                continue
            curve = Line(start, end)
            # every other line keeps its orientation (a piece that does not turn)
            R_end = rotation if k % 2 else rotation @ pin.exp3(np.array(turns[k % len(turns)]))
            orient = OrientationSpline((0.0, curve.length), (rotation, R_end))
            i += 1
        else:
            break
        if curve.length < 1e-3:
            continue
        moves.append(Move(curve, orient, f"p{k}", f"p{k + 1}"))
        rotation = orient.rotations[-1]
    return CartesianPath(moves)


def _assert_same(got, want) -> None:
    for a, b in zip(got, want, strict=True):
        a, b = np.asarray(a), np.asarray(b)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(np.signbit(a), np.signbit(b))  # -0.0 kept


def _gammas(planner: Planner, rng: np.random.Generator) -> list[float]:
    """Random nominal times, the move starts, each with its two neighbouring floats, the
    ends, NaN, infinities and the smallest float."""
    t_end = planner.t_end
    knots = list(planner.timing.starts)
    gammas = [*rng.uniform(-0.05 * t_end, 1.05 * t_end, 120).tolist(), 0.0, -0.0, t_end]
    gammas += [float("nan"), float("inf"), -float("inf"), 5e-324]  # taken as Python takes them
    for g in knots:
        gammas += [g, float(np.nextafter(g, -1.0)), float(np.nextafter(g, 2.0 * t_end + 1.0))]
    return gammas


@settings(max_examples=40, deadline=None)
@given(
    points=st.lists(_POINTS, min_size=3, max_size=7),
    turns=st.lists(_TURNS, min_size=1, max_size=4),
    kinds=st.lists(st.booleans(), min_size=1, max_size=5),
    t_end=st.floats(0.05, 20.0),
    v_max=st.floats(0.05, 3.0),
    a_max=st.floats(0.1, 30.0),
)
def test_the_compiled_setpoint_is_the_paths_own_to_the_bit(
    points, turns, kinds, t_end, v_max, a_max
):
    path = _path(points, turns, kinds)
    if not path.moves:
        return
    planner = Planner(path, t_end, v_max, a_max)
    assert planner.flat is not None
    rng = np.random.default_rng(len(points) * 31 + len(kinds))
    for gamma in _gammas(planner, rng):
        g = min(max(gamma, 0.0), planner.t_end)
        _assert_same(planner.setpoint(gamma), planner.setpoint_of(g))
        _assert_same(planner.pose(gamma), planner.pose_of(g))


def test_the_circle_and_pentagon_setpoints_are_the_paths_own(circle_path, rng):
    from drfctl.profiles import load_task

    for path in (circle_path, CartesianPath.from_task(load_task("pentagon"))):
        for t_end in (0.45, 0.85, 2.2):
            planner = Planner(path, t_end, 0.5, 2.0)
            for gamma in _gammas(planner, rng):
                g = min(max(gamma, 0.0), t_end)
                _assert_same(planner.setpoint(gamma), planner.setpoint_of(g))


def test_a_rotation_that_does_not_turn_is_the_paths_own_array():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # R^T R = I exactly
    line = Line(np.zeros(3), np.array([0.3, 0.1, 0.0]))
    planner = Planner(
        CartesianPath([Move(line, OrientationSpline((0.0, line.length), (R, R)), "a", "b")]),
        1.0,
        0.5,
        2.0,
    )
    assert not planner.path.moves[0].orientation.piece_log(0)[1]  # the piece does not turn
    assert planner.setpoint(0.4).rotation is R and planner.pose(0.7).rotation is R


def test_a_path_with_a_polyline_stays_in_python():
    poly = Polyline(np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.2, 0.0]]))
    orient = OrientationSpline(tuple(poly.knots.tolist()), (np.eye(3),) * 3)
    planner = Planner(CartesianPath([Move(poly, orient, "a", "b")]), 1.0, 0.5, 2.0)
    assert planner.flat is None
    _assert_same(planner.setpoint(0.3), planner.setpoint_of(0.3))


def test_a_plan_that_is_not_one_is_refused_not_read(circle_path):
    flat = flatten(
        circle_path,
        Planner(circle_path, 1.0, 0.5, 2.0).timing._starts,
        Planner(circle_path, 1.0, 0.5, 2.0).timing.profiles,
    )
    out = [np.empty(3) for _ in range(6)]
    for data in (
        flat.data[:5],  # cut short
        np.concatenate([[np.nan], flat.data[1:]]),  # no move count
        np.concatenate([[1e9], flat.data[1:]]),  # more moves than the array holds
        np.where(np.arange(len(flat.data)) == 4, 1e9, flat.data),  # an offset past the end
    ):
        with pytest.raises(ValueError, match="plan"):
            planner_motion(data, 0.3, *out)
    with pytest.raises(ValueError, match="dpos"):
        planner_motion(flat.data, 0.3, out[0], out[1], np.empty(2), *out[3:])
    with pytest.raises(TypeError):
        planner_motion(flat.data, 0.3, out[0])
