import warnings

import numpy as np
import pinocchio as pin
import pytest

from drfctl.metrics import path_errors
from drfctl.rotations import rot_x


def test_path_errors_on_known_offsets(robot, circle_path):
    move = circle_path.moves[0]
    configs, expected_d, expected_a = [], [], []
    q = robot.q_seed
    for ell, dz, angle in [(0.05, 0.0, 0.0), (0.2, 0.002, 0.0), (0.4, -0.001, 0.01)]:
        X = move.pose(ell)
        # offset normal to the path plane (z) and rotate about the tool x axis
        target = pin.SE3(X.rotation @ rot_x(angle), X.translation + np.array([0, 0, dz]))
        res = robot.ik(target, q)
        assert res.converged
        q = res.q
        configs.append(q)
        expected_d.append(abs(dz))
        expected_a.append(angle)
    err = path_errors(robot, circle_path, np.array(configs))
    np.testing.assert_allclose(err.translation_m, expected_d, atol=1e-9)
    np.testing.assert_allclose(err.angle_rad, expected_a, atol=1e-9)


def test_translation_error_is_to_the_closest_point_not_the_setpoint(robot, circle_path):
    # a tool exactly on the path but far from where the timing law is: zero path error
    X = circle_path.moves[1].pose(0.3)
    res = robot.ik(X)
    err = path_errors(robot, circle_path, res.q[None, :])
    assert err.translation_m[0] == pytest.approx(0.0, abs=1e-9)


def test_the_median_is_numpys():
    from hypothesis import given
    from hypothesis import strategies as st

    from drfctl.metrics import median

    @given(st.lists(st.floats(allow_infinity=True, allow_nan=True, width=64), max_size=40))
    def same(values):
        a = np.array(values, dtype=float)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # numpy's mean of nothing
            want = np.median(a)
        got = median(a)
        assert (np.isnan(want) and np.isnan(got)) or (got == want and type(got) is float)

    same()
