"""Stream inputs: CSV files and ROS 2 bags (MCAP via mcap-ros2-support, sqlite3 via rosbags)
read, checked with the field at fault named, replayed, and re-run exactly from their logs."""

from pathlib import Path

import numpy as np
import pytest

from drfctl.cli import main
from drfctl.inputs import InputError, load_input
from drfctl.mcapio.recording import load_stream
from drfctl.mcapio.runlog import open_run_log
from drfctl.replay import rerun_log

RECORDING = Path(__file__).parents[1] / "recordings" / "circle_0.85.mcap"


@pytest.fixture(scope="module")
def recorded():
    """The circle at t_end 0.85 s as recorded: joint setpoints and poses every 2 ms."""
    return load_stream(RECORDING).stream


def _write_csv(path: Path, header: list[str], rows) -> Path:
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def _joint_csv(tmp_path, recorded, robot, every=10) -> Path:
    s = recorded.samples
    rows = np.column_stack([s.gamma, s.q])[::every]
    return _write_csv(tmp_path / "plan.csv", ["time", *robot.joint_names], rows)


def test_a_csv_of_joints_is_a_stream_on_the_robot(tmp_path, recorded, robot):
    path = _joint_csv(tmp_path, recorded, robot)
    loaded = load_input(path, robot)
    stream = loaded.stream
    assert loaded.contents.path == path and stream.name == "plan"
    assert stream.sample_period == 0.002 and stream.t_end == pytest.approx(0.84)
    # resampled at 2 ms, linear in joints: the rows' joints at their times, FK poses
    s = recorded.samples
    np.testing.assert_allclose(stream.samples.q[::10], s.q[::10][: len(stream.samples.q[::10])])
    np.testing.assert_allclose(
        stream.samples.position[50], robot.fk(stream.samples.q[50]).translation
    )


def test_a_csv_replays_and_its_log_reruns_exactly(tmp_path, recorded, robot, capsys):
    path = _joint_csv(tmp_path, recorded, robot)
    log = tmp_path / "plan_drf.mcap"
    assert (
        main(["replay", str(path), "--robot", "er3a-c60", "--set", "T=0.008", "--out", str(log)])
        == 0
    )
    run = open_run_log(log)
    assert run.header.stream == "plan.csv" and run.source.stream_mcap == path.read_bytes()
    rep = rerun_log(log)
    assert rep.identical and rep.cycles_logged > 400


def test_a_csv_of_poses(tmp_path, recorded, robot):
    from drfctl.rotations import quaternions_xyzw

    s = recorded.samples
    rows = np.column_stack([s.gamma, s.position, quaternions_xyzw(s.rotation)])[::5]
    path = _write_csv(tmp_path / "tool.csv", ["time", "x", "y", "z", "qx", "qy", "qz", "qw"], rows)
    stream = load_input(path, robot).stream
    assert stream.samples.q is None and len(stream.samples.gamma) == len(rows)
    np.testing.assert_allclose(stream.samples.rotation, s.rotation[::5], atol=1e-12)
    assert stream.sample_period == pytest.approx(0.010)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "time,joint_1\n0,1\n1,2\n",
            "joint 'joint_2' of robot er3a-c60 is missing (the input has joint_1)",
        ),
        ("t,a,b\n0,1,2\n0.1,x,2\n", "row 3: a: not a number: 'x'"),
        ("time,a\n0,1\n0,2\n", "time sample 1: time 0.0 s is not after 0.0 s"),
        ("when,a\n0,1\n", "header: the first column must be 'time', got ['when']"),
        ("time,a\n0,1,2\n", "row 2: 3 values, the header has 2"),
        ("time,a\n0,nan\n1,2\n", "row 2: a: not a finite number: 'nan'"),
        ("time,a\n0,1\n", "time: 1 sample(s); at least 2 are needed"),
    ],
)
def test_a_bad_csv_is_named(tmp_path, robot, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_input(path, robot)
    assert str(err.value) == f"{path}: {message}"


def test_an_input_without_a_robot_is_refused(tmp_path, capsys, recorded, robot):
    path = _joint_csv(tmp_path, recorded, robot)
    assert main(["replay", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"drfctl: error: {path}: a CSV file names no robot: give --robot NAME|FILE.toml"


# ------------------------------------------------------------------ ROS 2 bags


def _bag(tmp_path: Path, name: str, storage: str, topic: str, msgtype: str, messages) -> Path:
    """A bag written by rosbags; returns its one storage file (.mcap or .db3)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    folder = tmp_path / name
    with Writer(folder, version=9, storage_plugin=plugin) as w:
        conn = w.add_connection(topic, msgtype, typestore=ts)
        for t_ns, msg in messages(ts):
            w.write(conn, t_ns, ts.serialize_cdr(msg, msgtype))
    return next(folder.glob(f"*.{storage if storage == 'mcap' else 'db3'}"))


def _moveit_plan(recorded, robot, every=40):
    """A MoveIt-style plan: sparse waypoints with velocities, times from the start."""
    s = recorded.samples
    qdot = np.gradient(s.q, s.gamma, axis=0)
    idx = [*range(0, len(s.gamma) - 1, every), len(s.gamma) - 1]

    def messages(ts):
        T = ts.types
        Dur, Time = T["builtin_interfaces/msg/Duration"], T["builtin_interfaces/msg/Time"]
        Hdr, JTP = T["std_msgs/msg/Header"], T["trajectory_msgs/msg/JointTrajectoryPoint"]
        empty = np.array([], dtype=float)
        points = [
            JTP(
                positions=np.append(s.q[i], 0.04),  # the gripper's opening
                velocities=np.append(qdot[i], 0.0),
                accelerations=empty,
                effort=empty,
                time_from_start=Dur(sec=int(s.gamma[i]), nanosec=round(s.gamma[i] % 1 * 1e9)),
            )
            for i in idx
        ]
        msg = T["trajectory_msgs/msg/JointTrajectory"](
            header=Hdr(stamp=Time(sec=0, nanosec=0), frame_id=""),
            joint_names=[*robot.joint_names, "gripper"],  # an extra joint is dropped
            points=points,
        )
        yield 1_000, msg

    return messages, s.q[idx], s.gamma[idx]


def test_a_moveit_plan_in_a_ros2_mcap_bag_replays_exactly(tmp_path, recorded, robot, capsys):
    messages, q_points, t_points = _moveit_plan(recorded, robot)
    bag = _bag(tmp_path, "plan", "mcap", "/plan", "trajectory_msgs/msg/JointTrajectory", messages)
    stream = load_input(bag, robot).stream
    # the cubic through the waypoints passes through every one of them
    at = np.rint(t_points / 0.002).astype(int)
    np.testing.assert_allclose(stream.samples.q[at], q_points, atol=1e-12)
    log = tmp_path / "plan_fb.mcap"
    argv = ["replay", str(bag), "--robot", "er3a-c60", "--method", "fb", "--set", "T=0.008"]
    assert main([*argv, "--out", str(log)]) == 0
    capsys.readouterr()
    assert main(["replay", str(log)]) == 0
    assert "reproduced exactly" in capsys.readouterr().out


def _joint_states(recorded, robot, every=5):
    s = recorded.samples

    def messages(ts):
        T = ts.types
        for i in range(0, len(s.gamma), every):
            stamp = T["builtin_interfaces/msg/Time"](sec=100, nanosec=round(s.gamma[i] * 1e9))
            yield (
                100 * 10**9 + round(s.gamma[i] * 1e9),
                T["sensor_msgs/msg/JointState"](
                    header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=""),
                    name=list(robot.joint_names),
                    position=s.q[i],
                    velocity=np.array([], dtype=float),
                    effort=np.array([], dtype=float),
                ),
            )

    return messages


def test_joint_states_in_a_sqlite_bag(tmp_path, recorded, robot):
    bag = _bag(
        tmp_path,
        "js",
        "sqlite3",
        "/joint_states",
        "sensor_msgs/msg/JointState",
        _joint_states(recorded, robot),
    )
    assert bag.suffix == ".db3"
    (bag.parent / "metadata.yaml").unlink()  # the .db3 file alone is enough
    stream = load_input(bag, robot).stream
    s = recorded.samples
    assert stream.t_end == pytest.approx(s.gamma[::5][-1])
    np.testing.assert_allclose(stream.samples.q[::5], s.q[::5], atol=1e-12)


def test_poses_in_a_bag_and_errors_naming_the_message(tmp_path, recorded, robot):
    from drfctl.rotations import quaternions_xyzw

    s = recorded.samples
    quats = quaternions_xyzw(s.rotation)

    def poses(bad_at=None):
        def messages(ts):
            T = ts.types
            for k, i in enumerate(range(0, len(s.gamma), 10)):
                x, y, z, w = (0.0, 0.0, 0.0, 0.0) if k == bad_at else quats[i]
                pose = T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](
                        x=s.position[i][0], y=s.position[i][1], z=s.position[i][2]
                    ),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
                )
                stamp = T["builtin_interfaces/msg/Time"](sec=0, nanosec=round(s.gamma[i] * 1e9))
                yield (
                    round(s.gamma[i] * 1e9) + 1,
                    T["geometry_msgs/msg/PoseStamped"](
                        header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="base_link"),
                        pose=pose,
                    ),
                )

        return messages

    ps = "geometry_msgs/msg/PoseStamped"
    bag = _bag(tmp_path, "tool", "mcap", "/tool", ps, poses())
    stream = load_input(bag, robot).stream
    assert stream.samples.q is None
    np.testing.assert_allclose(stream.samples.position, s.position[::10], atol=1e-12)
    bad = _bag(tmp_path, "bad", "mcap", "/tool", ps, poses(bad_at=3))
    with pytest.raises(InputError, match=r"/tool message 3: pose.orientation has zero norm"):
        load_input(bad, robot)
    other = _bag(
        tmp_path,
        "other",
        "mcap",
        "/chatter",
        "std_msgs/msg/String",
        lambda ts: [(1, ts.types["std_msgs/msg/String"](data="hi"))],
    )
    with pytest.raises(InputError, match=r"the bag has /chatter \(std_msgs/msg/String\)"):
        load_input(other, robot)


def test_the_topic_is_chosen_explicitly_where_several_could_be():
    from drfctl.inputs.ros_messages import choose_topic

    topics = {
        "/plan": "trajectory_msgs/msg/JointTrajectory",
        "/joint_states": "sensor_msgs/msg/JointState",
        "/chatter": "std_msgs/msg/String",
    }
    bag = Path("b.mcap")
    with pytest.raises(InputError) as err:
        choose_topic(bag, topics)
    assert str(err.value) == (
        "b.mcap: several topics could be the stream: /joint_states (sensor_msgs/msg/JointState),"
        " /plan (trajectory_msgs/msg/JointTrajectory); choose one with --topic TOPIC"
    )
    assert choose_topic(bag, topics, "/joint_states") == ("/joint_states", topics["/joint_states"])
    assert choose_topic(bag, {"/plan": topics["/plan"], "/chatter": topics["/chatter"]}) == (
        "/plan",
        topics["/plan"],
    )
    with pytest.raises(
        InputError, match=r"^b.mcap: --topic /chatter: is a std_msgs/msg/String, not"
    ):
        choose_topic(bag, topics, "/chatter")
