import shutil
from pathlib import Path

import numpy as np
import pytest

from drfctl.errors import ProfileError, UnknownProfileError
from drfctl.path import Path as GeoPath
from drfctl.profiles import (
    bundled,
    load_robot,
    load_scaling,
    load_task,
    parse_set,
    profiles_dir,
)


def test_bundled_profiles_are_listed():
    assert set(bundled("robot")) == {"er3a-c60", "panda"}
    assert {"circle", "pentagon", "panda-circle"} <= set(bundled("task"))
    assert "paper" in bundled("scaling")


def test_paper_defaults_of_section_iv():
    p = load_scaling("paper")
    assert (p.K, p.Kf, p.Ff) == (0.1, 100.0, 125)
    assert p.T == 0.002
    assert p.gamma_dot_max > 1.0


def test_tasks_are_the_papers_poses(circle, pentagon):
    assert list(circle.poses) == ["X1", "X2", "X3", "X4", "X5"]
    assert [m.kind for m in circle.moves] == ["arc", "arc"]
    assert [(m.via, m.to) for m in circle.moves] == [("X2", "X3"), ("X4", "X5")]
    assert [m.kind for m in pentagon.moves] == ["line"] * 5
    assert list(pentagon.poses["X3"].position) == [0.311, 0.075, 0.368]


def test_every_task_pose_is_reachable_inside_the_limits(robot, circle, pentagon):
    for task in (circle, pentagon):
        for pose in task.poses.values():
            import pinocchio as pin

            res = robot.ik(pin.SE3(pose.rotation, pose.position))
            assert res.converged, pose.name


@pytest.fixture
def robot_copy(tmp_path):
    src = profiles_dir()
    shutil.copy(src / "er3a-c60.toml", tmp_path / "r.toml")
    (tmp_path / "urdf").mkdir()
    shutil.copy(src / "urdf" / "er3a-c60.urdf", tmp_path / "urdf" / "er3a-c60.urdf")
    return tmp_path / "r.toml"


def edit(path: Path, old: str, new: str) -> Path:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "key", "reason"),
    [
        ('tool_frame = "tool0"', 'tool_frame = "tool0"\ncolour = "red"', "colour", "unknown key"),
        ('tool_frame = "tool0"\n', "", "tool_frame", "missing"),
        ("qdot_max = [4.0,", "qdot_max = [-4.0,", "limits.qdot_max", "values must be > 0"),
        ("q_max = [2.91,", "q_max = [-3.0,", "limits.q_min", "joint_1: q_min -2.91 >= q_max"),
        ('urdf = "urdf/er3a-c60.urdf"', 'urdf = "urdf/nope.urdf"', "urdf", "file not found"),
        ('"joint_6"]', '"joint_7"]', "joints", "'joint_7' is not a movable joint of the URDF"),
        ('"joint_5", "joint_6"]', '"joint_6", "joint_5"]', "joints", "kinematic order"),
        ("q_seed = [", "locked = { joint_9 = 0.0 }\nq_seed = [", "locked.joint_9", "not a movable"),
        (
            "qddot_max = [20.0, 20.0, 22.0, 28.0, 28.0, 36.0]",
            "",
            "limits.qddot_max",
            "the URDF format has no such limit",
        ),
        ('tool_frame = "tool0"', 'tool_frame = "tool9"', "tool_frame", "not in the URDF"),
        ("q_seed = [0.0,", 'q_seed = ["a",', "q_seed", "must be a list of numbers"),
        ("qddot_max = [20.0, 20.0,", "qddot_max = [20.0,", "limits.qddot_max", "must have 6"),
    ],
)
def test_bad_robot_profiles_name_the_key(robot_copy, old, new, key, reason):
    edit(robot_copy, old, new)
    with pytest.raises(ProfileError) as info:
        load_robot(robot_copy)
    assert info.value.key == key
    assert reason in info.value.reason
    assert str(robot_copy) in str(info.value)


def test_malformed_toml_is_reported_with_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ProfileError, match="malformed TOML"):
        load_task(bad)


def test_unknown_profile_name_lists_the_bundled_ones():
    with pytest.raises(UnknownProfileError, match="circle, pentagon"):
        load_task("hexagon")


@pytest.fixture
def task_copy(tmp_path):
    dst = tmp_path / "t.toml"
    shutil.copy(profiles_dir() / "tasks" / "circle.toml", dst)
    return dst


@pytest.mark.parametrize(
    ("old", "new", "key", "reason"),
    [
        ('via = "X2"', 'via = "X9"', "moves[0].via", "unknown pose 'X9'"),
        ('type = "arc"', 'type = "spline"', "moves[0].type", "must be 'line' or 'arc'"),
        ('start = "X1"', 'start = "X0"', "start", "unknown pose"),
        (
            "X2 = [0.4, 0.2, 0.5, 5.0, -175.0, 5.0]",
            "X2 = [0.4, 0.2, 0.5]",
            "poses.X2",
            "must have 6 values",
        ),
        ('plane = "xy"', 'plane = "xw"', "plane", "must be one of"),
    ],
)
def test_bad_task_profiles_name_the_key(task_copy, old, new, key, reason):
    edit(task_copy, old, new)
    with pytest.raises(ProfileError) as info:
        load_task(task_copy)
    assert info.value.key == key
    assert reason in info.value.reason


def test_degenerate_arc_names_the_move(task_copy):
    edit(task_copy, "X2 = [0.4, 0.2, 0.5,", "X2 = [0.4, 0.0, 0.5,")  # collinear with X1, X3
    with pytest.raises(ProfileError, match=r"moves\[0\]: arc: the three points are collinear"):
        GeoPath.from_task(load_task(task_copy))


def test_scaling_overrides_are_checked():
    assert load_scaling("paper", ["K=0.3", "Ff=50"]).K == 0.3
    for bad, message in [
        (["Kx=1"], "unknown key"),
        (["T=0"], "must be > 0"),
        (["Ff=2.5"], "whole number"),
        (["K"], "expected key=value"),
        (["gamma_dot_max=0.5"], "must be >= 1"),
        (["Kf=-1"], "must be >= 0"),
    ]:
        with pytest.raises(ProfileError, match=message):
            load_scaling("paper", bad)
    assert parse_set(" Kf = 50") == ("Kf", 50.0)


def test_unknown_key_in_scaling_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("T = 0.002\nKff = 3\n")
    with pytest.raises(ProfileError) as info:
        load_scaling(f)
    assert info.value.key == "Kff"


def test_limits_left_out_are_taken_from_the_urdf(robot_copy, robot):
    text = robot_copy.read_text()
    for key in ("q_max", "q_min", "qdot_max"):
        text = "\n".join(line for line in text.splitlines() if not line.startswith(key))
    robot_copy.write_text(text)
    from_urdf = load_robot(robot_copy)
    np.testing.assert_array_equal(from_urdf.limits.q_min, robot.limits.q_min)
    np.testing.assert_array_equal(from_urdf.limits.q_max, robot.limits.q_max)
    np.testing.assert_array_equal(from_urdf.limits.qdot_max, robot.limits.qdot_max)
    assert from_urdf.limits.qdddot_max is None


def test_a_limit_neither_in_the_profile_nor_the_urdf_is_named(robot_copy):
    urdf = robot_copy.parent / "urdf" / "er3a-c60.urdf"
    # joint_3's velocity limit 0: urdfdom requires the attribute, 0 states no limit
    urdf.write_text(urdf.read_text().replace(' velocity="4.3"', ' velocity="0"'))
    edit(robot_copy, "qdot_max = [4.0, 4.0, 4.3, 5.5, 5.5, 7.3]", "")
    with pytest.raises(ProfileError) as info:
        load_robot(robot_copy)
    assert info.value.key == "limits.qdot_max"
    assert "the URDF has none for joint_3" in info.value.reason


def test_jerk_limits_are_read_and_checked(robot_copy):
    edit(robot_copy, "[limits]\n", "[limits]\nqdddot_max = [500, 500, 500, 500, 500, 500]\n")
    assert load_robot(robot_copy).limits.qdddot_max.tolist() == [500.0] * 6
    edit(robot_copy, "qdddot_max = [500,", "qdddot_max = [-500,")
    with pytest.raises(ProfileError, match=r"limits\.qdddot_max: values must be > 0"):
        load_robot(robot_copy)


def test_package_urdf_is_found_inside_the_installed_wheel(panda):
    import importlib.metadata

    dist = importlib.metadata.distribution("example-robot-data")
    assert panda.urdf_path.is_file()
    assert panda.urdf_path.is_relative_to(Path(str(dist.locate_file(""))))
    assert panda.urdf_path.name == "panda.urdf"


@pytest.mark.parametrize(
    ("ref", "reason"),
    [
        ("package://no-such-dist/robots/x.urdf", "package 'no-such-dist' is not installed"),
        ("package://example-robot-data/robots/nope.urdf", "no file 'robots/nope.urdf'"),
    ],
)
def test_bad_package_urdf_is_named(tmp_path, ref, reason):
    text = (profiles_dir() / "panda.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text(
        text.replace("package://example-robot-data/robots/panda_description/urdf/panda.urdf", ref)
    )
    with pytest.raises(ProfileError) as info:
        load_robot(path)
    assert info.value.key == "urdf" and reason in info.value.reason


def test_joints_left_out_are_locked_where_the_profile_says(tmp_path, panda):
    text = (profiles_dir() / "panda.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text(text.replace("panda_finger_joint1 = 0.0", "panda_finger_joint1 = 0.04"))
    # the finger is not in the tool's chain: the hand TCP does not move, the model has 7 dof
    opened = load_robot(path)
    assert opened.dof == 7 and opened.joint_names == panda.joint_names
    q = panda.q_seed
    assert opened.fk(q).isApprox(panda.fk(q), 1e-12)
    path.write_text(text.replace("panda_finger_joint1 = 0.0", "panda_joint7 = 0.0"))
    with pytest.raises(ProfileError, match=r"locked\.panda_joint7: not a movable joint left out"):
        load_robot(path)


def test_locked_values_outside_the_urdf_limits_and_too_few_joints_are_refused(tmp_path):
    text = (profiles_dir() / "panda.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text(text.replace("panda_finger_joint1 = 0.0", "panda_finger_joint1 = 0.5"))
    with pytest.raises(ProfileError, match=r"locked\.panda_finger_joint1: 0\.5 is outside"):
        load_robot(path)
    five = text.replace('"panda_joint5", "panda_joint6", "panda_joint7",', '"panda_joint5",')
    path.write_text(five)
    with pytest.raises(ProfileError, match="5 joints: tracking a tool pose"):
        load_robot(path)
