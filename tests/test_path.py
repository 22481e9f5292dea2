import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drfctl.path import Arc, Line, OrientationSpline, Polyline, motion_of
from drfctl.rotations import rot_x, rot_z

P0 = np.array([0.5, 0.0, 0.5])
P1 = np.array([0.4, 0.2, 0.5])
P2 = np.array([0.3, 0.0, 0.5])


def test_arc_through_three_points():
    arc = Arc.through(P0, P1, P2)
    # circumcentre of (0.5,0), (0.4,0.2), (0.3,0): (0.4, 0.075), radius 0.125
    np.testing.assert_allclose(arc.center, [0.4, 0.075, 0.5], atol=1e-15)
    assert arc.radius == pytest.approx(0.125)
    np.testing.assert_allclose(arc.position(0.0), P0, atol=1e-15)
    np.testing.assert_allclose(arc.position(arc.via_angle * arc.radius), P1, atol=1e-15)
    np.testing.assert_allclose(arc.position(arc.length), P2, atol=1e-15)
    # counter-clockwise major arc: from -36.87 deg to 216.87 deg
    assert arc.angle == pytest.approx(np.pi + 2 * np.arctan2(0.075, 0.1))
    assert arc.angle > np.pi


def test_arc_rejects_collinear_points():
    with pytest.raises(ValueError, match="collinear"):
        Arc.through(P0, (P0 + P2) / 2, P2)


@pytest.mark.parametrize("curve", [Arc.through(P0, P1, P2), Line(P0, P1)])
def test_tangent_and_curvature_match_finite_differences(curve):
    h = 1e-6
    for ell in np.linspace(0.01, curve.length - 0.01, 7):
        fd1 = (curve.position(ell + h) - curve.position(ell - h)) / (2 * h)
        np.testing.assert_allclose(curve.tangent(ell), fd1, atol=1e-8)
        assert np.linalg.norm(curve.tangent(ell)) == pytest.approx(1.0)
        fd2 = (curve.position(ell + h) - 2 * curve.position(ell) + curve.position(ell - h)) / h**2
        np.testing.assert_allclose(curve.curvature_vector(ell), fd2, atol=1e-3)


def test_line_closest_point_known_answers():
    line = Line(np.zeros(3), np.array([1.0, 0.0, 0.0]))
    pts = np.array([[0.5, 0.3, 0.4], [-1.0, 0.0, 0.0], [2.0, 1.0, 0.0]])
    ell, d = line.closest(pts)
    np.testing.assert_allclose(ell, [0.5, 0.0, 1.0])
    np.testing.assert_allclose(d, [0.5, 1.0, np.sqrt(2.0)])


def test_arc_closest_point_known_answers():
    # quarter circle of radius 1 in the xy plane from (1,0,0) through 45 deg to (0,1,0)
    s = np.sqrt(0.5)
    arc = Arc.through(np.array([1.0, 0, 0]), np.array([s, s, 0]), np.array([0.0, 1, 0]))
    pts = np.array(
        [
            [2 * s, 2 * s, 0.0],  # radially outside the middle: 1 from the arc
            [0.5 * s, 0.5 * s, 0.3],  # inside and above: hypot(0.5, 0.3)
            [0.0, -1.0, 0.0],  # outside the angular range: closest is the start (1,0,0)
            [0.0, 0.0, 0.0],  # the centre: every arc point is 1 away
        ]
    )
    ell, d = arc.closest(pts)
    np.testing.assert_allclose(d, [1.0, np.hypot(0.5, 0.3), np.sqrt(2.0), 1.0], atol=1e-14)
    assert ell[0] == pytest.approx(np.pi / 4)
    assert ell[2] == 0.0


def test_path_distance_takes_the_nearest_move(circle_path):
    # every sampled path point is on the path; points pushed off in z are |dz| away
    pts = circle_path.sample_positions(50)
    d, _, _ = circle_path.distance(pts)
    assert d.max() < 1e-12
    d, _, _ = circle_path.distance(pts + np.array([0.0, 0.0, 0.003]))
    np.testing.assert_allclose(d, 0.003, atol=1e-12)
    # the circle task: two arcs, 2 x 0.553 m
    assert circle_path.length == pytest.approx(2 * 0.125 * (np.pi + 2 * np.arctan2(0.075, 0.1)))


def test_orientation_spline_passes_its_knots_and_rate():
    spline = OrientationSpline((0.0, 0.1, 0.3), (rot_z(0.0), rot_z(0.5), rot_z(0.7)))
    np.testing.assert_allclose(spline.rotation(0.1), rot_z(0.5), atol=1e-14)
    np.testing.assert_allclose(spline.angular_rate(0.05), [0, 0, 5.0], atol=1e-12)
    np.testing.assert_allclose(spline.angular_rate(0.2), [0, 0, 1.0], atol=1e-12)


_RATES = st.floats(-50.0, 50.0, allow_nan=False)
_CURVES = [
    Arc.through(P0, P1, P2),
    Arc.through(np.array([0.3, -0.2, 0.9]), np.array([0.1, 0.4, 0.2]), np.array([-0.5, 0.1, 0.4])),
    Line(P0, P1),
    Polyline(np.array([P0, P1, P2, [0.3, 0.3, 0.1]])),
]


@pytest.mark.parametrize("curve", _CURVES, ids=["arc", "tilted-arc", "line", "polyline"])
@given(fraction=st.floats(-0.1, 1.1), ell_dot=_RATES, ell_ddot=_RATES)
def test_motion_is_the_tangent_and_curvature_formula_bit_for_bit(
    curve, fraction, ell_dot, ell_ddot
):
    # what the setpoint computed on evaluate()'s arrays before the scalar form: same bits
    ell = fraction * curve.length
    for got, want in zip(
        curve.motion(ell, ell_dot, ell_ddot),
        motion_of(curve.evaluate(ell), ell_dot, ell_ddot),
        strict=True,
    ):
        np.testing.assert_array_equal(got, want)


@given(ell=st.floats(-0.05, 0.35), ell_dot=_RATES, ell_ddot=_RATES)
def test_orientation_motion_is_the_rate_times_the_arc_speed_bit_for_bit(ell, ell_dot, ell_ddot):
    spline = OrientationSpline((0.0, 0.1, 0.3), (rot_z(0.0), rot_z(0.5), rot_z(0.5) @ rot_z(0.2)))
    rotation, omega, domega = spline.motion(ell, ell_dot, ell_ddot)
    np.testing.assert_array_equal(rotation, spline.rotation(ell))
    np.testing.assert_array_equal(omega, spline.angular_rate(ell) * ell_dot)
    np.testing.assert_array_equal(domega, spline.angular_rate(ell) * ell_ddot)


def test_rotations_at_many_arc_lengths_are_rotation_at_each_bit_for_bit(rng):
    # knots and their neighbours, outside the spline, a piece that does not turn, -0.0
    spline = OrientationSpline(
        (0.0, 0.1, 0.1 + 1e-3, 0.3, 0.7),
        (rot_z(0.0), rot_z(0.5), rot_z(0.5), rot_x(0.2) @ rot_z(0.5), rot_x(0.9)),
    )
    knots = np.array(spline.ells)
    ells = np.concatenate(
        [rng.uniform(-0.1, 0.8, 500), knots, np.nextafter(knots, -1), np.nextafter(knots, 2)]
    )
    ells = np.append(ells, -0.0)
    got = spline.rotations_at(ells)
    np.testing.assert_array_equal(got, [spline.rotation(e) for e in ells])
    assert spline.rotations_at(np.array([])).shape == (0, 3, 3)


def test_rotations_at_in_one_stacked_product_are_each_points_own_to_the_bit(rng):
    # many turning pieces of random rotations: R_i exp3(tau log_i) formed for the whole
    # stack at once must be R_i.dot(exp3(...)) of each point alone
    rotations = [pin.exp3(rng.normal(size=3)) for _ in range(300)]
    spline = OrientationSpline(tuple(np.sort(rng.uniform(0, 2, 300)).tolist()), tuple(rotations))
    ells = rng.uniform(-0.1, 2.1, 3000)
    np.testing.assert_array_equal(spline.rotations_at(ells), [spline.rotation(e) for e in ells])


def test_rotations_at_take_the_logs_of_the_pieces_they_fall_on_only():
    # a recorded path's spline has thousands of pieces; its path errors ask for a few
    angles = np.linspace(0.0, 3.0, 2001)
    spline = OrientationSpline(
        tuple(np.linspace(0.0, 1.0, 2001).tolist()), tuple(rot_z(a) for a in angles)
    )
    ells = np.array([0.1, 0.10001, 0.5, 0.9])
    got = spline.rotations_at(ells)
    assert len(spline._piece_logs) == 3  # the first two share a piece
    np.testing.assert_array_equal(got, [spline.rotation(e) for e in ells])
    assert len(spline._piece_logs) == 2000  # rotation() takes them all, the same ones


def test_the_pieces_logs_are_log3_of_each_pieces_own_product_to_the_bit(rng):
    # the products are formed for the whole stack at once; each must be R_i^T @ R_i+1
    rotations = [pin.exp3(rng.normal(size=3)) for _ in range(400)]
    spline = OrientationSpline(tuple(np.linspace(0.0, 1.0, 400).tolist()), tuple(rotations))
    for i in range(399):
        log, turns = spline.piece_log(i)
        np.testing.assert_array_equal(log, pin.log3(rotations[i].T @ rotations[i + 1]))
        assert turns
    still = OrientationSpline((0.0, 1.0), (np.eye(3), np.eye(3)))
    assert not still.piece_log(0)[1]


@pytest.mark.parametrize("curve", _CURVES, ids=["arc", "tilted-arc", "line", "polyline"])
def test_positions_are_position_at_each_arc_length_bit_for_bit(curve, rng):
    ells = np.concatenate([rng.uniform(-0.1, curve.length + 0.1, 400), [0.0, -0.0, curve.length]])
    if isinstance(curve, Polyline):  # its knots and their neighbours
        ells = np.concatenate([ells, curve.knots, np.nextafter(curve.knots, -1.0)])
    got = curve.positions(ells)
    want = np.array([curve.position(e) for e in ells])
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))


def test_a_spline_of_a_stack_is_the_spline_of_its_rows(rng):
    rotations = np.array([pin.exp3(rng.normal(size=3)) for _ in range(50)])
    ells = tuple(np.sort(rng.uniform(0, 1, 50)).tolist())
    stacked = OrientationSpline.of_stack(ells, rotations)
    rows = OrientationSpline(ells, tuple(r.copy() for r in rotations))
    assert all(np.array_equal(a, b) for a, b in zip(stacked.rotations, rows.rotations, strict=True))
    ell = rng.uniform(-0.1, 1.1, 500)
    np.testing.assert_array_equal(stacked.rotations_at(ell), rows.rotations_at(ell))
    np.testing.assert_array_equal(stacked.rotations_at(ell), [rows.rotation(e) for e in ell])


def test_a_stacked_product_is_each_matrix_product_to_the_bit(rng):
    # what the recorded path's knot rotations R_k exp3(s log_k) rely on: one stacked matmul
    # gives R_k.dot(E_k) of each pair alone
    R = np.array([pin.exp3(rng.normal(size=3)) for _ in range(2000)])
    E = np.array([pin.exp3(rng.normal(size=3) * 1e-3) for _ in range(2000)])
    stacked = R @ E
    for k in range(2000):
        assert np.array_equal(stacked[k], R[k].dot(E[k]))
