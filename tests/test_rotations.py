import numpy as np
import pytest

from drfctl.rotations import angle_between, euler_xyz_deg, rot_x, rot_y, rot_z, slerp


def test_euler_xyz_is_intrinsic_x_then_y_then_z():
    R = euler_xyz_deg([30.0, 0.0, 0.0])
    np.testing.assert_allclose(R @ [0, 1, 0], [0, np.cos(np.pi / 6), np.sin(np.pi / 6)])
    a, b, c = np.deg2rad([5.0, -175.0, 5.0])
    np.testing.assert_allclose(euler_xyz_deg([5, -175, 5]), rot_x(a) @ rot_y(b) @ rot_z(c))


def test_paper_orientation_points_the_tool_down():
    # (5, -175, 5) deg of poses (10)-(11): tool z axis close to -z of the base
    z_tool = euler_xyz_deg([5.0, -175.0, 5.0])[:, 2]
    assert z_tool[2] < -0.99


def test_slerp_ends_and_midpoint():
    R0 = rot_z(0.2)
    R1 = rot_z(1.0)
    np.testing.assert_allclose(slerp(R0, R1, 0.0), R0, atol=1e-14)
    np.testing.assert_allclose(slerp(R0, R1, 1.0), R1, atol=1e-14)
    np.testing.assert_allclose(slerp(R0, R1, 0.5), rot_z(0.6), atol=1e-14)


def test_angle_between():
    assert angle_between(rot_x(0.1), rot_x(0.4)) == pytest.approx(0.3)
    assert angle_between(np.eye(3), np.eye(3)) == pytest.approx(0.0, abs=1e-15)
