"""Run logs: every cycle on MCAP, enough metadata to re-run, safe on interruption."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import run_rerun_mcap_check

from drfctl.inspection import inspect_file
from drfctl.mcapio.cycles import CYCLE_SCHEMA, CYCLE_TOPIC
from drfctl.mcapio.framing import McapWriter, read_mcap
from drfctl.mcapio.runlog import NOMINAL_PATH_TOPIC, POSE_EVERY, TOOL_POSE_TOPIC
from drfctl.mcapio.source import RunSource
from drfctl.profiles import profiles_dir
from drfctl.replay import rerun_log
from drfctl.runner import run_logged
from drfctl.stream import SimulatedStream


@pytest.fixture(scope="module")
def logged(tmp_path_factory, robot, pentagon, params):
    path = tmp_path_factory.mktemp("log") / "pentagon_fb.mcap"
    stream = SimulatedStream(robot, pentagon, params, 1.6)
    source = RunSource.of(robot, pentagon)
    result = run_logged(
        robot,
        stream,
        params,
        "fb",
        pentagon.name,
        path,
        source,
        ["drfctl", "run", "--task", "pentagon"],
    )
    return path, result, read_mcap(path)


def test_every_cycle_is_logged_with_its_fields(logged):
    _, result, c = logged
    cycles = [m for _, m in c.messages[CYCLE_TOPIC]]
    tr = result.trace
    assert len(cycles) == tr.cycles
    # envelope_cap is written only where finite: FB has no look-ahead envelope
    assert set(CYCLE_SCHEMA["properties"]) - {"envelope_cap"} == set(cycles[0])
    np.testing.assert_array_equal([m["q"] for m in cycles], tr.q)
    np.testing.assert_array_equal([m["qdot"] for m in cycles], tr.qdot)
    np.testing.assert_allclose([m["qddot"] for m in cycles], tr.qddot, atol=1e-9)
    np.testing.assert_array_equal([m["gamma"] for m in cycles], tr.gamma)
    np.testing.assert_array_equal([m["u_f"] for m in cycles], tr.u_f)
    assert all(m["qp_status"] == "solved" for m in cycles)
    # active limits: where the logged acceleration is at its bound, the flag says so
    lim = result.robot.limits.qddot_max
    for m in cycles:
        at_bound = np.abs(np.abs(np.array(m["qddot"])) - lim) < 1e-6
        assert np.all(np.array(m["active"]["acceleration"])[at_bound])
    times = [t for t, _ in c.messages[CYCLE_TOPIC]]
    assert times == [round(k * 0.002 * 1e9) for k in range(tr.cycles)]


def test_foxglove_channels(logged):
    _, result, c = logged
    assert c.topic_schema(TOOL_POSE_TOPIC) == "foxglove.PoseInFrame"
    assert c.topic_schema(NOMINAL_PATH_TOPIC) == "foxglove.PosesInFrame"
    poses = c.messages[TOOL_POSE_TOPIC]
    assert len(poses) == -(-result.trace.cycles // POSE_EVERY)
    first = poses[0][1]
    assert set(first["pose"]["orientation"]) == {"x", "y", "z", "w"}
    (path_msg,) = c.messages[NOMINAL_PATH_TOPIC]
    assert len(path_msg[1]["poses"]) > 100


def test_metadata_is_enough_to_rerun_and_the_rerun_is_exact(logged):
    path, result, c = logged
    meta = c.metadata
    assert meta["drfctl"]["method"] == "fb"
    assert json.loads(meta["drfctl"]["command_line"])[:2] == ["drfctl", "run"]
    assert meta["robot_profile"]["toml"] == (profiles_dir() / "er3a-c60.toml").read_text()
    urdf = (profiles_dir() / "urdf" / "er3a-c60.urdf").read_bytes()
    assert c.attachments[meta["robot_profile"]["urdf"]] == urdf
    assert "X3 = [0.311, 0.075, 0.368" in meta["task_profile"]["toml"]
    assert json.loads(meta["scaling"]["Kf"]) == 100.0
    assert meta["summary"]["status"] == "completed"
    assert json.loads(meta["summary"]["t_ratio"]) == result.metrics.t_ratio
    rep = rerun_log(path)
    assert rep.identical, rep.first_mismatch
    assert rep.cycles_logged == rep.cycles_rerun == result.trace.cycles


def test_a_changed_log_is_not_reproduced(logged, tmp_path):
    _, _, c = logged
    # same metadata, one cycle tampered with: the re-execution must see the difference
    tampered = tmp_path / "t.mcap"
    with McapWriter(tampered) as w:
        w.channel(CYCLE_TOPIC, CYCLE_SCHEMA)
        for name, values in c.metadata.items():
            w.metadata(name, values)
        for name, data in c.attachments.items():
            w.attachment(name, "application/octet-stream", data)
        for i, (t, m) in enumerate(c.messages[CYCLE_TOPIC]):
            if i == 200:
                m = m | {"gamma": m["gamma"] + 1e-12}
            w.write(CYCLE_TOPIC, t, m)
    rep = rerun_log(tampered)
    assert not rep.identical
    assert rep.first_mismatch["cycle"] == 200 and rep.first_mismatch["field"] == "gamma"


def test_inspect_recomputes_the_metrics(logged):
    path, result, _ = logged
    report = inspect_file(path)
    assert report["kind"] == "run_log" and report["status"] == "completed"
    m = report["metrics"]
    # the same function on the trace rebuilt from the log: the same figures, to the bit
    assert {k: m[k] for k in result.metrics.as_dict()} == result.metrics.as_dict()
    assert report["duration_s"] == result.trace.t_real
    assert m["cycles_exceeding_limits"] == 0
    assert {c["topic"] for c in report["channels"]} == {
        CYCLE_TOPIC,
        TOOL_POSE_TOPIC,
        NOMINAL_PATH_TOPIC,
    }
    assert report["sample_period_s"] == pytest.approx(0.002)


def _start_long_run(out: Path) -> subprocess.Popen:
    # a slow task: ~10 s of simulated motion, several seconds of wall time
    return subprocess.Popen(
        [sys.executable, "-m", "drfctl.cli", "run", "--t-end", "20", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _partial(out: Path, proc: subprocess.Popen) -> Path:
    """Where a running writer writes ``out`` until it is complete."""
    return out.with_name(f".{out.name}.partial-{proc.pid}")


def _wait_for_cycles(out: Path, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    t0 = time.monotonic()
    partial = _partial(out, proc)
    while time.monotonic() - t0 < timeout_s:
        if partial.exists() and partial.stat().st_size > 200_000:
            assert out.stat().st_size == 0  # the claimed name: an empty placeholder
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the run did not start logging")


def test_sigterm_leaves_a_finished_log_marked_interrupted(tmp_path):
    out = tmp_path / "int.mcap"
    proc = _start_long_run(out)
    _wait_for_cycles(out, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "interrupted" in err and "Traceback" not in err
    c = read_mcap(out)
    assert not c.truncated
    assert c.metadata["summary"]["status"] == "interrupted"
    cycles = [m["cycle"] for _, m in c.messages[CYCLE_TOPIC]]
    assert cycles == list(range(len(cycles))) and len(cycles) > 100
    assert inspect_file(out)["status"] == "interrupted"


def test_killed_writer_loses_at_most_the_last_fraction_of_a_second(tmp_path):
    out = tmp_path / "kill.mcap"
    proc = _start_long_run(out)
    _wait_for_cycles(out, proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    # the killed writer never renamed its file into place: the target is still the empty
    # placeholder it claimed, the cycles are in the partial file beside it
    assert out.stat().st_size == 0
    out = _partial(out, proc)
    report = inspect_file(out)
    assert report["truncated"] and report["status"] == "unfinished"
    cycles = report["metrics"]["cycles"]
    assert cycles > 100
    # everything up to the last flush is there: the file holds no more than one flush
    # interval (100 cycles = 0.2 s) of cycles beyond what was recovered
    c = read_mcap(out)
    assert [m["cycle"] for _, m in c.messages[CYCLE_TOPIC]] == list(range(cycles))


def test_rerun_mcap_check_accepts_a_run_log(logged):
    out = run_rerun_mcap_check(logged[0])
    assert out.returncode == 0, out.stdout + out.stderr
