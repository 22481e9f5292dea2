"""drfctl import (CSV, ROS 2 bags -> stream recordings that replay and re-run exactly),
drfctl export (a run log's cycles as CSV / Parquet, read back) and inspect --layout (a
Foxglove layout naming the log's own topics)."""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from test_inputs import _joint_csv, _joint_states, _moveit_plan

from drfctl.cli import main
from drfctl.mcapio.cycles import CYCLE_TOPIC
from drfctl.mcapio.framing import read_mcap
from drfctl.mcapio.recording import load_stream
from drfctl.mcapio.runlog import open_run_log

RECORDING = Path(__file__).parents[1] / "recordings" / "circle_0.85.mcap"


@pytest.fixture(scope="module")
def recorded():
    return load_stream(RECORDING).stream


def _two_topic_bag(tmp_path: Path, recorded, robot) -> tuple[Path, np.ndarray, np.ndarray]:
    """A ROS 2 MCAP bag with a MoveIt plan on /plan and joint states on /joint_states."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    plan, q_points, t_points = _moveit_plan(recorded, robot)
    folder = tmp_path / "moveit"
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        for topic, msgtype, messages in (
            ("/plan", "trajectory_msgs/msg/JointTrajectory", plan),
            ("/joint_states", "sensor_msgs/msg/JointState", _joint_states(recorded, robot)),
        ):
            conn = w.add_connection(topic, msgtype, typestore=ts)
            for t_ns, msg in messages(ts):
                w.write(conn, t_ns, ts.serialize_cdr(msg, msgtype))
    return next(folder.glob("*.mcap")), q_points, t_points


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    return err


def test_a_moveit_bag_imports_and_its_drf_replay_reruns_exactly(tmp_path, recorded, robot, capsys):
    bag, q_points, t_points = _two_topic_bag(tmp_path, recorded, robot)
    out = tmp_path / "plan.mcap"
    # two candidate topics: the choice is the user's, the error names both
    assert main(["import", str(bag), "--robot", "er3a-c60", "-o", str(out)]) == 2
    err = _error(capsys)
    assert "/joint_states (sensor_msgs/msg/JointState)" in err and "/plan (trajectory_msgs" in err
    assert err.endswith("; choose one with --topic TOPIC") and not out.exists()
    assert (
        main(["import", str(bag), "--robot", "er3a-c60", "--topic", "/nope", "-o", str(out)]) == 2
    )
    assert f"{bag}: --topic /nope: no such topic" in _error(capsys)
    assert (
        main(["import", str(bag), "--robot", "er3a-c60", "--topic", "/plan", "-o", str(out)]) == 0
    )
    printed = capsys.readouterr().out
    assert printed.startswith(f"{out}: ") and "on er3a-c60" in printed
    loaded = load_stream(out)  # a drfctl recording with the robot embedded
    assert loaded.stream.robot.name == "er3a-c60" and loaded.stream.sample_period == 0.002
    at = np.rint(t_points / 0.002).astype(int)
    np.testing.assert_allclose(loaded.stream.samples.q[at], q_points, atol=1e-12)
    log = tmp_path / "plan_drf.mcap"
    assert main(["replay", str(out), "--set", "T=0.008", "--out", str(log)]) == 0
    assert "er3a-c60 / plan.mcap / drf" in capsys.readouterr().out
    assert main(["replay", str(log)]) == 0
    assert "reproduced exactly" in capsys.readouterr().out
    # replay takes the topic directly; its log embeds the topic imported, and re-runs
    direct = tmp_path / "direct_drf.mcap"
    argv = ["replay", str(bag), "--robot", "er3a-c60", "--set", "T=0.008"]
    assert main(argv) == 2 and "choose one with --topic" in _error(capsys)
    assert main([*argv, "--topic", "/plan", "--out", str(direct)]) == 0
    assert main(["replay", str(direct)]) == 0
    assert "reproduced exactly" in capsys.readouterr().out
    run, imported = open_run_log(direct), open_run_log(log)
    assert run.header.stream == bag.name  # the embedded stream is the import, not the bag
    embedded = load_stream(run.source.stream_mcap, name="embedded").stream.samples
    np.testing.assert_array_equal(embedded.q, loaded.stream.samples.q)
    np.testing.assert_array_equal(run.cycles.q, imported.cycles.q)
    assert main(["replay", str(direct), "--topic", "/plan"]) == 2
    assert _error(capsys) == "drfctl: error: --topic: a run log is re-run on the stream it embeds"
    # the other topic of the same bag
    js = tmp_path / "js.mcap"
    assert (
        main(["import", str(bag), "--robot", "er3a-c60", "--topic", "/joint_states", "-o", str(js)])
        == 0
    )
    assert load_stream(js).stream.t_end == pytest.approx(recorded.samples.gamma[::5][-1])


def test_a_csv_imports_and_its_drf_replay_reruns_exactly(tmp_path, recorded, robot, capsys):
    path = _joint_csv(tmp_path, recorded, robot)
    out = tmp_path / "from_csv.mcap"
    assert main(["import", str(path), "--robot", "er3a-c60", "-o", str(out)]) == 0
    assert f"{out}: 421 setpoints of plan.csv on er3a-c60, t_end 0.84 s" in capsys.readouterr().out
    direct = load_stream(out).stream
    # the channels, metadata and attachments of a file `drfctl record` writes
    mine, recorded_file = read_mcap(out), read_mcap(RECORDING)
    for part in ("messages", "metadata", "attachments"):
        assert sorted(getattr(mine, part)) == sorted(getattr(recorded_file, part))
    assert len(mine.messages["/rp1/pose"]) == len(direct.samples.gamma)
    np.testing.assert_allclose(direct.samples.q[::10], recorded.samples.q[::10][:43], atol=1e-12)
    log = tmp_path / "csv_drf.mcap"
    assert main(["replay", str(out), "--method", "drf", "--set", "T=0.008", "-o", str(log)]) == 0
    capsys.readouterr()
    assert main(["replay", str(log)]) == 0
    assert "reproduced exactly" in capsys.readouterr().out
    assert main(["import", str(path), "--robot", "er3a-c60", "-o", str(out)]) == 2
    assert _error(capsys) == f"drfctl: error: {out}: exists; use --force to overwrite it"
    assert main(["import", str(path), "-o", str(tmp_path / "y.mcap")]) == 2
    assert _error(capsys) == (
        f"drfctl: error: {path}: a CSV file names no robot: give --robot NAME|FILE.toml"
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--robot", "er3a-c60", "--topic", "/p"], "{src}: --topic /p: a CSV file has no topics"),
        (["--robot", "panda"], "{src}: joint 'panda_joint1' of robot panda is missing"),
    ],
)
def test_import_errors_name_the_file_and_field(tmp_path, recorded, robot, capsys, args, message):
    src = _joint_csv(tmp_path, recorded, robot)
    out = tmp_path / "x.mcap"
    assert main(["import", str(src), *args, "-o", str(out)]) == 2
    assert _error(capsys).startswith("drfctl: error: " + message.format(src=src))
    assert not out.exists() and not list(tmp_path.glob(".x.mcap.partial*"))


def test_import_refuses_what_is_not_an_input(tmp_path, capsys):
    x = str(tmp_path / "x.mcap")
    assert main(["import", str(RECORDING), "--robot", "er3a-c60", "-o", x]) == 2
    assert _error(capsys) == (
        f"drfctl: error: {RECORDING}: not a CSV file (.csv) or a ROS 2 bag (.mcap of profile "
        "ros2, .db3)"
    )
    assert main(["import", str(tmp_path / "none.csv"), "--robot", "er3a-c60", "-o", x]) == 2
    assert "none.csv: cannot read: No such file or directory" in _error(capsys)


# ------------------------------------------------------------------ export, layout


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "log.mcap"
    argv = ["run", "--task", "pentagon", "--t-end", "3", "--set", "T=0.008", "--method", "fb"]
    assert main([*argv, "-o", str(path)]) == 0
    return path


def _float(text: str) -> float:
    return float(text) if text else math.nan


def test_export_csv_round_trips_every_cycle(tmp_path, run_log, capsys):
    capsys.readouterr()
    out = tmp_path / "cycles.csv"
    assert main(["export", str(run_log), "-o", str(out)]) == 0
    run = open_run_log(run_log)
    cycles, joints = run.cycles, run.robot.joint_names
    assert capsys.readouterr().out.startswith(f"{out}: {len(cycles)} cycles, ")
    with out.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(cycles) == 378
    assert [int(r["cycle"]) for r in rows] == list(range(378))
    for key in ("t", "gamma", "gamma_dot", "u", "gamma_dot_cap", "e_translation_m"):
        np.testing.assert_array_equal([_float(r[key]) for r in rows], getattr(cycles, key))
    for key in ("q", "qdot", "qddot"):
        got = np.array([[float(r[f"{key}_{j}"]) for j in joints] for r in rows])
        np.testing.assert_array_equal(got, getattr(cycles, key))
    np.testing.assert_array_equal(
        [float(r["tool_pose_qw"]) for r in rows], cycles.tool_pose["quaternion"][:, 3]
    )
    assert [r["qp_status"] for r in rows] == cycles.qp_status
    assert {r["active_velocity_joint_1"] for r in rows} <= {"true", "false"}
    assert all(r["envelope_cap"] == "" for r in rows)  # fb has no envelope: no value


def test_export_parquet_round_trips_every_cycle(tmp_path, run_log, capsys):
    import pyarrow.parquet as pq

    out = tmp_path / "cycles.parquet"
    assert main(["export", str(run_log), "-o", str(out)]) == 0
    table = pq.read_table(out)
    cycles = open_run_log(run_log).cycles
    assert table.num_rows == len(cycles) == 378
    np.testing.assert_array_equal(table["t"].to_numpy(), cycles.t)
    np.testing.assert_array_equal(table["q_joint_6"].to_numpy(), cycles.q[:, 5])
    assert table["envelope_cap"].null_count == 378
    assert table["near_singular"].type == "bool" and table["cycle"].type == "int64"
    assert table["qp_status"].to_pylist() == cycles.qp_status


def test_export_errors(tmp_path, run_log, capsys):
    assert main(["export", str(run_log), "-o", str(tmp_path / "c.xlsx")]) == 2
    assert _error(capsys).endswith("give a file ending in .csv or .parquet (the table's format)")
    assert main(["export", str(RECORDING), "-o", str(tmp_path / "c.csv")]) == 2
    assert _error(capsys) == f"drfctl: error: {RECORDING}: not a drfctl run log"
    assert not (tmp_path / "c.csv").exists()


def test_inspect_writes_a_foxglove_layout_of_the_logs_topics(tmp_path, run_log, capsys):
    out = tmp_path / "layout.json"
    assert main(["inspect", str(run_log), "--layout", str(out)]) == 0
    assert "Foxglove layout: " in capsys.readouterr().out
    layout = json.loads(out.read_text())
    panels = layout["configById"]
    assert set(panels) == {"3D!drfctl", "Plot!scaling", "Plot!joints", "RawMessages!joints"}
    assert {"first", "second", "direction"} <= set(layout["layout"])
    contents = read_mcap(run_log)
    three_d = panels["3D!drfctl"]
    urdf = three_d["layers"]["urdf"]
    assert urdf["layerId"] == "foxglove.Urdf" and urdf["sourceType"] == "topic"
    assert three_d["followTf"] == contents.messages["/tf"][0][1]["transforms"][0]["parent_frame_id"]
    used = {urdf["topic"], panels["RawMessages!joints"]["topicPath"], *three_d["topics"]}
    assert used == {
        "/robot_description",
        "/tf",
        "/joint_states",
        "/drf/tool_pose",
        "/drf/nominal_path",
    }
    assert used <= set(contents.messages)
    plotted = [p["value"] for p in panels["Plot!scaling"]["paths"]]
    assert plotted == [
        f"{CYCLE_TOPIC}.u",
        f"{CYCLE_TOPIC}.gamma_dot",
        f"{CYCLE_TOPIC}.gamma_dot_cap",
    ]
    first_cycle = contents.messages[CYCLE_TOPIC][0][1]
    assert all(p.split(".", 1)[1] in first_cycle for p in plotted)
    joints = [p["value"] for p in panels["Plot!joints"]["paths"]]
    assert joints == [f"/joint_states.position[{i}]" for i in range(6)]
    assert main(["inspect", str(RECORDING), "--layout", str(tmp_path / "l.json")]) == 2
    assert "not a drfctl run log (a layout is for run logs)" in _error(capsys)
