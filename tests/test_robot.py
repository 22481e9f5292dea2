from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from drfctl.errors import JointLimitError

DATA = Path(__file__).parent / "data" / "robots"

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


def test_the_tool_placement_alone_is_what_every_frames_kinematics_gives_it(arm, rng):
    # the tool frame's placement alone against framesForwardKinematics over every frame
    data = arm.model.createData()
    for _ in range(20):
        q = random_config(arm, rng)
        pin.framesForwardKinematics(arm.model, data, q)
        want = data.oMf[arm.frame_id]
        got = arm.tool_placement(q)
        np.testing.assert_array_equal(got.translation, want.translation)
        np.testing.assert_array_equal(got.rotation, want.rotation)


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


# ------------------------------------------------------------------ multi-start IK
def test_a_reachable_pose_the_seeds_gauss_newton_misses_is_found(robot, panda):
    from drfctl import ik

    cases = [
        (robot, [0.055, 1.0352, -0.5862, 2.254, -0.5931, -0.7704]),
        (panda, [-0.4209, 0.1399, -2.1901, -0.962, 0.1768, 1.354, 1.3371]),
    ]
    for arm, q in cases:
        target = arm.fk(np.array(q))
        _, err = ik.gauss_newton(arm, target, arm.q_seed, 1e-10, 1e-10, 200, 1e-10)
        assert np.linalg.norm(err) > 1e-6  # the single-seed solve stops short of it
        res = arm.ik(target)
        assert res.converged and res.starts > 1
        assert arm.fk(res.q).isApprox(target, 1e-8) and arm.within_limits(res.q)


def test_ik_keeps_to_the_seeds_branch_and_stays_deterministic(robot, rng):
    q = robot.q_seed + 0.2 * rng.standard_normal(robot.dof)
    res = robot.ik(robot.fk(q), q + 1e-3)
    assert res.converged and res.starts == 1 and np.allclose(res.q, q, atol=1e-8)
    far = pin.SE3(np.eye(3), np.array([2.0, 0.0, 0.5]))
    a, b = robot.ik(far), robot.ik(far)
    assert not a.converged and np.array_equal(a.q, b.q) and a.starts == b.starts > 1


def test_an_out_of_reach_task_pose_names_the_robot_and_the_pose(tmp_path, capsys):
    from drfctl.cli import main
    from drfctl.profiles import profiles_dir

    text = (profiles_dir() / "tasks" / "circle.toml").read_text()
    task = tmp_path / "far.toml"
    task.write_text(text.replace("X3 = [0.3, 0.0, 0.5", "X3 = [2.3, 0.0, 0.5"))
    assert main(["run", "--task", str(task)]) == 2
    err = capsys.readouterr().err
    assert "er3a-c60" in err and "X3" in err and str(task) in err and "residual" in err


# ------------------------------------------------------------------ continuous joints
def _ur5_urdf(tmp_path, continuous: list[str]):
    from drfctl.profiles import load_robot

    ur5 = load_robot(str(DATA / "ur5.toml"))
    xml = ur5.urdf_bytes.decode()
    for name in continuous:
        start = xml.index(f'<joint name="{name}" type="revolute"')
        xml = xml[:start] + xml[start:].replace('type="revolute"', 'type="continuous"', 1)
    (tmp_path / "ur5c.urdf").write_text(xml)
    profile = (DATA / "ur5.toml").read_text()
    profile = profile.replace(
        'urdf = "package://example-robot-data/robots/ur_description/urdf/'
        'ur5_joint_limited_robot.urdf"',
        'urdf = "ur5c.urdf"',
    )
    (tmp_path / "ur5c.toml").write_text(profile)
    return ur5, tmp_path / "ur5c.toml"


def test_continuous_joints_are_unbounded_revolute_joints(tmp_path):
    from drfctl.profiles import load_robot
    from drfctl.robot import CONTINUOUS_LIMIT

    ur5, path = _ur5_urdf(tmp_path, ["wrist_3_joint"])
    arm = load_robot(path)
    assert arm.dof == 6 and arm.model.nq == arm.model.nv == 6
    assert arm.limits.q_max[5] == CONTINUOUS_LIMIT and arm.limits.q_min[5] == -CONTINUOUS_LIMIT
    assert np.array_equal(arm.limits.q_max[:5], ur5.limits.q_max[:5])
    q = ur5.q_seed.copy()
    q[5] = 7.0  # beyond one turn: a continuous joint's angle is not wrapped
    assert arm.within_limits(q) and arm.fk(q).isApprox(ur5.fk(q - [0, 0, 0, 0, 0, 2 * np.pi]))
    res = arm.ik(arm.fk(q), q + 0.01)
    assert res.converged and abs(res.q[5] - 7.0) < 1e-8


def test_a_continuous_joint_left_out_is_locked(tmp_path):
    from drfctl.profiles import load_robot

    ur5, path = _ur5_urdf(tmp_path, [])
    urdf = tmp_path / "ur5c.urdf"
    spindle = (
        '<joint name="spindle" type="continuous"><parent link="tool0"/>'
        '<child link="spindle_link"/><axis xyz="0 0 1"/></joint><link name="spindle_link"/>'
    )
    urdf.write_text(urdf.read_text().replace("</robot>", spindle + "</robot>"))
    path.write_text(
        path.read_text().replace("joints = [", "locked = { spindle = 12.5 }\njoints = [", 1)
    )
    arm = load_robot(path)  # 12.5 rad: inside a continuous joint's (absent) limits
    assert arm.dof == 6 and arm.fk(ur5.q_seed).isApprox(ur5.fk(ur5.q_seed), 1e-12)
