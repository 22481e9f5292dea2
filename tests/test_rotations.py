import numpy as np
import pinocchio as pin
import pytest

from drfctl.rotations import (
    angle_between,
    angles_between,
    euler_xyz_deg,
    quaternions_xyzw,
    rot_x,
    rot_y,
    rot_z,
    slerp,
)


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


def test_vectorised_angles_match_log3_down_to_tiny_angles(rng):
    R0 = np.array([pin.exp3(rng.normal(size=3)) for _ in range(50)])
    small = np.array([pin.exp3(a * rng.normal(size=3) / 3) for a in np.logspace(-9, 0.4, 50)])
    R1 = np.einsum("nij,njk->nik", R0, small)
    expected = [angle_between(a, b) for a, b in zip(R0, R1, strict=True)]
    np.testing.assert_allclose(angles_between(R0, R1), expected, rtol=1e-7, atol=1e-15)


def test_batch_quaternions_match_pinocchio(rng):
    # random rotations plus the four branches' extremes (near pi about x, y, z, identity)
    Rs = [pin.exp3(rng.normal(size=3)) for _ in range(200)]
    Rs += [pin.exp3(np.pi * 0.999 * ax) for ax in np.eye(3)] + [np.eye(3)]
    q = quaternions_xyzw(np.array(Rs))
    for R, qi in zip(Rs, q, strict=True):
        ref = pin.Quaternion(R).coeffs()
        ref = ref if ref[3] >= 0 else -ref
        np.testing.assert_allclose(qi, ref, atol=1e-12)
