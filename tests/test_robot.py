import numpy as np
import pinocchio as pin
import pytest

from drfctl.errors import JointLimitError

# eq. (8) of the paper
Q_MAX = [2.91, 1.57, 1.76, 3.14, 1.97, 6.28]
Q_MIN = [-2.91, -2.26, -1.23, -3.14, -1.97, -6.28]
QDOT_MAX = [4.0, 4.0, 4.3, 5.5, 5.5, 7.3]
QDDOT_MAX = [20, 20, 22, 28, 28, 36]


@pytest.fixture(params=["er3a-c60", "panda"])
def arm(request):
    """Both bundled robots: the paper's 6-joint arm and the 7-joint Panda."""
    return request.getfixturevalue("robot" if request.param == "er3a-c60" else "panda")


def test_limits_are_those_of_eq_8(robot):
    np.testing.assert_array_equal(robot.limits.q_max, Q_MAX)
    np.testing.assert_array_equal(robot.limits.q_min, Q_MIN)
    np.testing.assert_array_equal(robot.limits.qdot_max, QDOT_MAX)
    np.testing.assert_array_equal(robot.limits.qddot_max, QDDOT_MAX)
    # and the URDF agrees with the profile
    np.testing.assert_array_equal(robot.model.upperPositionLimit, Q_MAX)
    np.testing.assert_array_equal(robot.model.lowerPositionLimit, Q_MIN)
    np.testing.assert_array_equal(robot.model.velocityLimit, QDOT_MAX)


def test_zero_configuration_matches_the_documented_dimensions(robot):
    # d1 = 0.40, a1 = 0.03, a2 = 0.27, a3 = 0.025, d4 = 0.29, d6 = 0.07 (profiles/er3a-c60.toml)
    q = np.zeros(robot.dof)
    pin.forwardKinematics(robot.model, robot.data, q)
    wrist = robot.data.oMi[robot.model.getJointId("joint_5")].translation
    np.testing.assert_allclose(wrist, [0.03 + 0.29, 0.0, 0.40 + 0.27 + 0.025], atol=1e-12)
    flange = robot.fk(q)
    np.testing.assert_allclose(flange.translation, [0.03 + 0.29 + 0.07, 0.0, 0.695], atol=1e-12)
    # the tool z axis is the approach direction, along +x at zero
    np.testing.assert_allclose(flange.rotation[:, 2], [1.0, 0.0, 0.0], atol=1e-12)


def random_config(robot, rng):
    lo, hi = robot.limits.q_min, robot.limits.q_max
    return lo + (hi - lo) * rng.uniform(0.1, 0.9, size=robot.dof)


def test_jacobian_matches_finite_differences(arm, rng):
    robot = arm
    for _ in range(5):
        q = random_config(robot, rng)
        J = robot.jacobian(q)
        h = 1e-7
        X0 = robot.fk(q)
        for i in range(robot.dof):
            dq = np.zeros(robot.dof)
            dq[i] = h
            X1 = robot.fk(q + dq)
            dp = (X1.translation - X0.translation) / h
            dw = pin.log3(X1.rotation @ X0.rotation.T) / h
            np.testing.assert_allclose(J[:3, i], dp, atol=1e-6)
            np.testing.assert_allclose(J[3:, i], dw, atol=1e-6)


def test_jacobian_dot_matches_finite_differences(arm, rng):
    robot = arm
    q = random_config(robot, rng)
    qdot = rng.normal(size=robot.dof)
    h = 1e-7
    Jd_fd = (robot.jacobian(q + h * qdot) - robot.jacobian(q - h * qdot)) / (2 * h)
    np.testing.assert_allclose(robot.jacobian_dot(q, qdot), Jd_fd, atol=1e-6)


def test_fk_ik_round_trip(arm, rng):
    robot = arm
    for _ in range(5):
        q = random_config(robot, rng)
        target = robot.fk(q)
        res = robot.ik(target, q + rng.normal(scale=0.05, size=robot.dof))
        assert res.converged
        X = robot.fk(res.q)
        assert np.linalg.norm(X.translation - target.translation) < 1e-9
        assert np.linalg.norm(pin.log3(X.rotation.T @ target.rotation)) < 1e-9


def test_ik_reports_unreachable(robot):
    far = pin.SE3(np.eye(3), np.array([2.0, 0.0, 0.5]))
    res = robot.ik(far)
    assert not res.converged
    assert res.position_error_m > 1.0


def test_pose_error_is_zero_at_target_and_signed(robot):
    q = robot.q_seed
    X = robot.fk(q)
    np.testing.assert_allclose(robot.pose_error(q, X), np.zeros(6), atol=1e-14)
    shifted = pin.SE3(X.rotation, X.translation + np.array([0.01, 0.0, 0.0]))
    np.testing.assert_allclose(robot.pose_error(q, shifted)[:3], [0.01, 0.0, 0.0], atol=1e-14)


def test_joint_limit_error_keeps_the_data(robot):
    q = robot.q_seed.copy()
    q[2] = 2.0
    with pytest.raises(JointLimitError) as info:
        robot.check_within_limits(q, "test")
    assert info.value.joint == "joint_3"
    assert info.value.value == 2.0
    assert (info.value.lower, info.value.upper) == (-1.23, 1.76)


def test_batch_tool_poses_match_fk(robot, rng):
    qs = np.array([random_config(robot, rng) for _ in range(5)])
    positions, rotations = robot.tool_poses(qs)
    for q, p, R in zip(qs, positions, rotations, strict=True):
        X = robot.fk(q)
        np.testing.assert_array_equal(p, X.translation)
        np.testing.assert_array_equal(R, X.rotation)


def test_panda_model_keeps_the_arm_and_locks_the_fingers(panda):
    assert panda.dof == 7 and panda.model.nq == 7
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert panda.tool_frame == "panda_hand_tcp"
    # Franka's ready pose: the hand 0.307 m in front of the base, pointing down
    X = panda.fk(panda.q_seed)
    np.testing.assert_allclose(X.translation, [0.307, 0.0, 0.487], atol=1e-3)
    assert X.rotation[2, 2] == pytest.approx(-1.0, abs=1e-6)
    # a 7-joint Jacobian has rank 6 away from singularities: one self-motion direction
    assert np.linalg.matrix_rank(panda.jacobian(panda.q_seed)) == 6


def test_urdf_parsed_in_memory_is_the_file_parsed_by_pinocchio(arm, rng):
    # load_model parses the bytes; pinocchio's own file reader must give the same model
    from drfctl.robot import load_model

    from_file = pin.buildModelFromUrdf(str(arm.urdf_path))
    lock = [from_file.getJointId(n) for n in from_file.names[1:] if n not in arm.joint_names]
    ref = pin.neutral(from_file)
    reduced = pin.buildReducedModel(from_file, lock, ref) if lock else from_file
    model, stated = load_model(arm.urdf_bytes, arm.joint_names, {}, label=arm.urdf_name)
    assert list(model.names) == list(reduced.names)
    np.testing.assert_array_equal(stated.q_min, reduced.lowerPositionLimit)
    np.testing.assert_array_equal(stated.qdot_max, reduced.velocityLimit)
    data, data_ref = model.createData(), reduced.createData()
    for _ in range(5):
        q = random_config(arm, rng)
        pin.forwardKinematics(model, data, q)
        pin.forwardKinematics(reduced, data_ref, q)
        for a, b in zip(data.oMi, data_ref.oMi, strict=True):
            np.testing.assert_allclose(a.homogeneous, b.homogeneous, rtol=0, atol=1e-12)
