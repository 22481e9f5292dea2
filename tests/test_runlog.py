"""Run logs: every cycle on MCAP, enough metadata to re-run, safe on interruption."""

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import log_a_run, log_records, rewrite_cycles, run_rerun_mcap_check

from drfctl.inspection import inspect_file
from drfctl.mcapio.cycles import CYCLE_SCHEMA, CYCLE_TOPIC
from drfctl.mcapio.framing import McapWriter, read_mcap
from drfctl.mcapio.logwriter import WriterThread
from drfctl.mcapio.runlog import (
    JOINT_STATES_TOPIC,
    NOMINAL_PATH_TOPIC,
    POSE_EVERY,
    ROBOT_DESCRIPTION_TOPIC,
    STATUS_COMPLETED,
    TF_TOPIC,
    TOOL_POSE_TOPIC,
    RunLogger,
)
from drfctl.mcapio.source import RunSource
from drfctl.outputs import OutputWriteError
from drfctl.profiles import load_scaling, profiles_dir
from drfctl.replay import rerun_log
from drfctl.runner import run_logged, run_stream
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
    # log times: the run's wall-clock start plus the run time of the cycle
    origin = int(c.metadata["drfctl"]["log_time_origin_ns"])
    assert abs(origin - time.time_ns()) < 600e9  # written within the last 10 minutes
    times = [t - origin for t, _ in c.messages[CYCLE_TOPIC]]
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
    tampered = rewrite_cycles(
        c, tmp_path / "t.mcap", lambda i, m: m | {"gamma": m["gamma"] + 1e-12} if i == 200 else m
    )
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
        ROBOT_DESCRIPTION_TOPIC,
        TF_TOPIC,
        JOINT_STATES_TOPIC,
    }
    assert report["sample_period_s"] == pytest.approx(0.002)


def _start_long_run(out: Path, new_session: bool = False) -> subprocess.Popen:
    # a slow task: 60 s of simulated motion, 30001 cycles, a few seconds of wall time (the
    # signal comes well before its end)
    return subprocess.Popen(
        [sys.executable, "-m", "drfctl.cli", "run", "--t-end", "60", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=new_session,
    )


def _partial(out: Path, proc: subprocess.Popen) -> Path:
    """Where a running writer writes ``out`` until it is complete."""
    return out.with_name(f".{out.name}.partial-{proc.pid}")


def _settled(path: Path, quiet_s: float = 0.5, timeout_s: float = 30.0) -> None:
    """Wait until ``path`` has not grown for ``quiet_s`` [s]: a killed run's writer process
    ends at the end of the batch it is writing."""
    t0, size, since = time.monotonic(), -1, time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        now = path.stat().st_size
        if now != size:
            size, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} still grows")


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


def test_ctrl_c_to_the_whole_group_leaves_a_finished_log_marked_interrupted(tmp_path):
    """A terminal's Ctrl-C reaches every process of the group: the writer process (a long
    run's log streams through it) ignores it, and the run finishes its log through it."""
    out = tmp_path / "group.mcap"
    proc = _start_long_run(out, new_session=True)
    _wait_for_cycles(out, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert "interrupted" in err and "Traceback" not in err
    c = read_mcap(out)
    assert not c.truncated and c.metadata["summary"]["status"] == "interrupted"
    cycles = [m["cycle"] for _, m in c.messages[CYCLE_TOPIC]]
    assert cycles == list(range(len(cycles))) and len(cycles) > 100
    assert sorted(p.name for p in tmp_path.iterdir()) == ["group.mcap"]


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
    _settled(out)
    report = inspect_file(out)
    assert report["truncated"] and report["status"] == "unfinished"
    assert "metrics" in report, {k: v for k, v in report.items() if k != "metadata"}
    cycles = report["metrics"]["cycles"]
    assert cycles > 100
    # everything up to the last flush is there: the file holds no more than one flush
    # interval (100 cycles = 0.2 s) of cycles beyond what was recovered
    c = read_mcap(out)
    assert [m["cycle"] for _, m in c.messages[CYCLE_TOPIC]] == list(range(cycles))


def test_rerun_mcap_check_accepts_a_run_log(logged):
    out = run_rerun_mcap_check(logged[0])
    assert out.returncode == 0, out.stdout + out.stderr


# ------------------------------------------------------------ the robot for Foxglove


def test_robot_description_frame_tree_and_joint_states(logged):
    _, result, c = logged
    robot = result.robot
    (desc,) = c.messages[ROBOT_DESCRIPTION_TOPIC]
    assert desc[1]["data"].encode() == robot.urdf_bytes
    root = c.metadata["drfctl"]["frame_root"]
    assert root == "base_link"
    assert c.messages[TOOL_POSE_TOPIC][0][1]["frame_id"] == root
    tfs, joints = c.messages[TF_TOPIC], c.messages[JOINT_STATES_TOPIC]
    assert len(tfs) == len(joints) == -(-result.trace.cycles // POSE_EVERY)
    # the tree: every link of the URDF under the root, each with its URDF parent
    first = tfs[0][1]["transforms"]
    children = [t["child_frame_id"] for t in first]
    assert children == ["link_1", "link_2", "link_3", "link_4", "link_5", "link_6", "tool0"]
    assert first[0]["parent_frame_id"] == root
    # chaining the transforms root -> tool gives the logged tool pose of that cycle
    k = 7  # the 8th message: cycle 35
    parents = {t["child_frame_id"]: t for t in tfs[k][1]["transforms"]}
    pose, frame = pin.SE3.Identity(), robot.tool_frame
    while frame != root:
        t = parents[frame]
        tr, r = t["translation"], t["rotation"]
        quat = pin.Quaternion(r["w"], r["x"], r["y"], r["z"])
        pose = pin.SE3(quat.toRotationMatrix(), np.array([tr["x"], tr["y"], tr["z"]])) * pose
        frame = t["parent_frame_id"]
    cycle = k * POSE_EVERY
    np.testing.assert_allclose(pose.translation, result.record.tool.positions[cycle], atol=1e-12)
    np.testing.assert_allclose(pose.rotation, result.record.tool.rotations[cycle], atol=1e-12)
    # joint states: the names of the robot, the cycle's q and qdot, at the cycle's log time
    t_ns, js = joints[k]
    assert t_ns == tfs[k][0] == c.messages[CYCLE_TOPIC][cycle][0]
    assert js["name"] == robot.joint_names
    np.testing.assert_array_equal(js["position"], result.trace.q[cycle])
    np.testing.assert_array_equal(js["velocity"], result.trace.qdot[cycle])
    stamp = js["header"]["stamp"]
    assert stamp["sec"] * 10**9 + stamp["nsec"] == t_ns


def test_the_foxglove_messages_build_with_the_foxglove_sdk(logged):
    # the official SDK's message types take our JSON's fields and nothing else
    fm = pytest.importorskip("foxglove.messages")
    _, _, c = logged

    def vec(d):
        return fm.Vector3(**d)

    def stamp(d):
        return fm.Timestamp(**d)

    tf = c.messages[TF_TOPIC][3][1]
    built = fm.FrameTransforms(
        transforms=[
            fm.FrameTransform(
                timestamp=stamp(t["timestamp"]),
                parent_frame_id=t["parent_frame_id"],
                child_frame_id=t["child_frame_id"],
                translation=vec(t["translation"]),
                rotation=fm.Quaternion(**t["rotation"]),
            )
            for t in tf["transforms"]
        ]
    )
    assert len(built.encode()) > 100
    p = c.messages[TOOL_POSE_TOPIC][3][1]
    fm.PoseInFrame(
        timestamp=stamp(p["timestamp"]),
        frame_id=p["frame_id"],
        pose=fm.Pose(
            position=vec(p["pose"]["position"]),
            orientation=fm.Quaternion(**p["pose"]["orientation"]),
        ),
    )
    with pytest.raises(TypeError):
        fm.Vector3(x=1.0, y=2.0, z=3.0, w=4.0)


def _logged_bytes(
    robot, task, params, threaded: bool, defer_cycles: int = 30_000, defer_s: float = 0.0
) -> bytes:
    buffer = io.BytesIO()
    writer = McapWriter(buffer)
    options = {"threaded": threaded, "defer_cycles": defer_cycles, "defer_s": defer_s}
    log_a_run(robot, task, params, writer, **options)
    writer.close()
    return buffer.getvalue()


def test_kept_cycles_and_the_writer_thread_write_the_same_log_as_writing_inline(
    robot, circle, monkeypatch
):
    """After the loop (the default), on the writer thread past ``defer_cycles`` (here 200
    of the run's ~320 cycles: both in one run) and inline at every batch: the same log."""
    from drfctl.mcapio import runlog

    kept_at_once = []
    real = runlog.keep_into

    def spy(*args):
        kept_at_once.append(real(*args))
        return kept_at_once[-1]

    monkeypatch.setattr(runlog, "keep_into", spy)
    params = load_scaling("paper", ["T=0.008"])
    inline = log_records(_logged_bytes(robot, circle, params, False))
    assert kept_at_once == []
    after_loop = log_records(_logged_bytes(robot, circle, params, True))
    assert len(kept_at_once) >= 3 and all(kept_at_once)  # each whole batch, in one call
    both = log_records(_logged_bytes(robot, circle, params, True, defer_cycles=200))
    # the first batch kept by wall time (1 ns from it), the thread from the second on
    by_time = log_records(_logged_bytes(robot, circle, params, True, defer_cycles=0, defer_s=1e-9))
    assert len(inline) > 200
    assert after_loop == inline
    assert both == inline
    assert by_time == inline


def _first_streamed_cycle(robot, circle, clock=None, **defer) -> int | None:
    """The cycle at whose hand-over a logger kept ``defer`` (its defer_cycles, defer_s)
    started its writer (the forked process, or the thread where none may be forked), on the
    circle at T = 8 ms (~320 cycles); None: never."""
    params = load_scaling("paper", ["T=0.008"])
    stream = SimulatedStream(robot, circle, params, 0.85)
    writer = McapWriter(io.BytesIO())
    logger = RunLogger(
        writer, robot, stream, params, "drf", RunSource.of(robot, circle), ["x"], **defer
    )  # fmt: skip
    if clock is not None:
        logger.clock = clock
    seen = []

    def hook(state, cmd):
        logger(state, cmd)
        seen.append((state.k, logger._thread is not None or logger._process is not None))

    run_stream(robot, stream, params, "drf", circle.name, hook)
    logger.finish(STATUS_COMPLETED)
    writer.close()
    return next((k for k, threaded in seen if threaded), None)


def test_the_log_goes_to_a_writer_only_past_the_kept_cycles(robot, circle):
    from drfctl.mcapio import runlog

    assert runlog.BATCH == 100
    # the batch that crossed 200 kept cycles
    assert _first_streamed_cycle(robot, circle, defer_cycles=200) == 300 - 1


def test_a_run_log_file_keeps_the_loops_first_wall_time_for_after_it(robot, circle):
    from drfctl.mcapio import runlog

    ticks = iter(np.arange(100) * 0.01)  # [s] a clock 10 ms on at every batch
    # kept at 0 and 10 ms from the first batch; the batch at 20 ms starts the writer
    first = _first_streamed_cycle(robot, circle, lambda: float(next(ticks)), defer_s=0.015)
    assert first == 3 * runlog.BATCH - 1
    # a short run (the default one: its loop within DEFER_S) is written after its loop
    assert _first_streamed_cycle(robot, circle, lambda: 0.0, defer_s=runlog.DEFER_S) is None


def test_a_writer_thread_error_is_raised_in_the_callers_thread_once():
    done = []

    def work(item):
        if item == 3:
            raise OutputWriteError(Path("x.mcap"), "No space left on device")
        done.append(item)

    w = WriterThread(work, depth=2)
    w.submit(1)
    w.submit(2)
    w.wait()
    assert done == [1, 2]
    w.submit(3)
    with pytest.raises(OutputWriteError):
        w.wait()
    w.submit(4)  # dropped: the writer stopped at its error
    w.close()
    assert done == [1, 2]


def test_a_writer_thread_behind_has_its_items_held_not_waited_for():
    """The queue full (the writer busy): submit holds the items and returns; they are
    queued as room comes, done in order; past ``hold`` held items the caller waits."""
    go, done = threading.Event(), []

    def work(item):
        go.wait(20.0)
        done.append(item)

    w = WriterThread(work, depth=2, hold=10)
    for i in range(8):
        w.submit(i)  # would wait from the fourth on without the hold: the writer is stopped
    assert w.held >= 5
    go.set()
    w.wait()
    assert done == list(range(8)) and w.held == 0
    w.close()

    done.clear()
    w = WriterThread(lambda item: (time.sleep(0.002), done.append(item)), depth=1, hold=2)
    most = 0
    for i in range(30):
        w.submit(i)
        most = max(most, w.held)
    w.close()
    assert done == list(range(30)) and 0 < most <= 2


def test_a_writer_thread_error_drops_the_held_items_too():
    go, done = threading.Event(), []

    def work(item):
        go.wait(20.0)
        if item == 1:
            raise OutputWriteError(Path("x.mcap"), "No space left on device")
        done.append(item)

    w = WriterThread(work, depth=1, hold=10)
    for i in range(6):
        w.submit(i)
    go.set()
    with pytest.raises(OutputWriteError):
        w.wait()
    w.close()
    assert done == [0]


def test_the_writer_takes_the_tool_poses_the_scaler_reported(robot, circle, monkeypatch):
    """A QP scaler reports the tool pose of every cycle: the log's writer computes no
    kinematics of its own for them (the same bits; see the process's log, which does)."""
    from drfctl.mcapio.frametree import FrameTree

    def no_kinematics(self, qs):
        raise AssertionError("the writer computed the tool poses again")

    monkeypatch.setattr(FrameTree, "tool_poses", no_kinematics)
    params = load_scaling("paper", ["T=0.008"])
    writer = McapWriter(io.BytesIO())
    result, _ = log_a_run(robot, circle, params, writer, defer_cycles=30_000)
    writer.close()
    assert result.record.tool.positions.shape == (result.trace.cycles + 1, 3)


def test_signals_deferred_raises_each_held_signal_once_after_the_block(another_thread):
    """Within the block a SIGINT and a SIGTERM (twice) run no handler, even with another
    thread waiting; after it each handler runs once, in the order the signals came, and
    the handlers are those of before the block."""
    from drfctl.mcapio.runlog import _signals_deferred

    seen: list[tuple[str, int]] = []
    handlers = {
        s: (lambda signum, frame, s=s: seen.append(("after", signum)))
        for s in (signal.SIGINT, signal.SIGTERM)
    }
    previous = {s: signal.signal(s, h) for s, h in handlers.items()}
    try:
        with _signals_deferred():
            for s in (signal.SIGTERM, signal.SIGINT, signal.SIGTERM):
                os.kill(os.getpid(), s)
                time.sleep(0.01)  # a handler would run here
            seen.append(("inside", 0))
        time.sleep(0.01)
        assert seen == [("inside", 0), ("after", signal.SIGTERM), ("after", signal.SIGINT)]
        assert all(signal.getsignal(s) is h for s, h in handlers.items())
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def test_signals_deferred_keeps_ctrl_c_a_keyboard_interrupt_and_ignored_signals_ignored():
    from drfctl.mcapio.runlog import _signals_deferred

    previous, reached = signal.signal(signal.SIGTERM, signal.SIG_IGN), False
    try:
        with pytest.raises(KeyboardInterrupt), _signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGTERM)  # ignored before, and after
            time.sleep(0.01)
            reached = True
        assert reached
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_signals_deferred_loses_no_later_signal_when_an_earlier_one_raises():
    """A held Ctrl-C raises KeyboardInterrupt after the block; a SIGTERM that came after it
    still reaches its own handler (as it would have without the block)."""
    from drfctl.mcapio.runlog import _signals_deferred

    seen: list[int] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        with pytest.raises(KeyboardInterrupt), _signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
            assert seen == []
        time.sleep(0.01)
        assert seen == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, previous)
