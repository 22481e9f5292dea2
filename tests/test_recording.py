"""Controller stream recordings: write, read back, reject bad streams, replay."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import run_rerun_mcap_check

from drfctl.errors import McapMessageError, McapMetadataError, StreamError
from drfctl.mcapio.framing import McapWriter, read_mcap
from drfctl.mcapio.recording import SETPOINT_SCHEMA, SETPOINT_TOPIC, load_stream, record_stream
from drfctl.mcapio.source import RunSource
from drfctl.replay import replay_stream
from drfctl.runner import run_case
from drfctl.stream import SimulatedStream

RECORDINGS = Path(__file__).parent.parent / "recordings"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, robot, pentagon, params):
    path = tmp_path_factory.mktemp("rec") / "pentagon_2.20.mcap"
    stream = SimulatedStream(robot, pentagon, params, 2.2)
    source = RunSource.of(robot, pentagon)
    n = record_stream(stream, source, params, path, False, ["drfctl", "record"])
    return path, stream, n


def test_recording_round_trip(recorded, robot):
    path, stream, n = recorded
    assert n == 1101  # 0 .. 2.2 s every 2 ms
    loaded = load_stream(path)  # robot from the embedded profile
    rs = loaded.stream
    assert rs.robot.joint_names == robot.joint_names
    assert rs.t_end == pytest.approx(2.2) and rs.sample_period == 0.002
    for g in (0.0, 0.5, 1.234, 2.2):
        a, b = stream.setpoint(g), rs.setpoint(g)
        np.testing.assert_allclose(b.position, a.position, atol=1e-5)
        np.testing.assert_allclose(b.rotation, a.rotation, atol=1e-12)
    # on the samples themselves the stream is exact
    for k in (0, 17, 550, 1100):
        g = k * 0.002
        np.testing.assert_allclose(rs.setpoint(g).position, stream.setpoint(g).position, atol=1e-15)
        np.testing.assert_allclose(rs.joint_setpoint(g), stream.joint_setpoint(g), atol=1e-12)
    meta = loaded.contents.metadata["rp1_stream"]
    assert (meta["robot"], meta["task"], meta["sample_period"]) == ("er3a-c60", "pentagon", "0.002")


def test_rerun_mcap_check_accepts_a_recording(recorded):
    out = run_rerun_mcap_check(recorded[0])
    assert out.returncode == 0, out.stdout + out.stderr


def test_shipped_recordings_are_the_papers_cases():
    names = sorted(p.name for p in RECORDINGS.glob("*.mcap"))
    assert names == sorted(
        [f"circle_{t:.2f}.mcap" for t in (1.45, 1.25, 1.05, 0.85, 0.65)]
        + [f"pentagon_{t:.2f}.mcap" for t in (2.2, 1.6, 1.0)]
    )
    assert sum(p.stat().st_size for p in RECORDINGS.glob("*.mcap")) < 3_000_000
    c = read_mcap(RECORDINGS / "circle_0.85.mcap")
    assert len(c.messages[SETPOINT_TOPIC]) == 426


def write_stream(path: Path, messages: list[dict]) -> Path:
    """A stream as another tool would write it (Python's json: NaN and Infinity tokens)."""
    with McapWriter(path) as w:
        w.channel(SETPOINT_TOPIC, SETPOINT_SCHEMA)
        for i, m in enumerate(messages):
            w.write_encoded(SETPOINT_TOPIC, i * 2_000_000, json.dumps(m).encode())
    return path


def good_messages(stream, n=50, every=1):
    out = []
    for k in range(0, n * every, every):
        sp = stream.setpoint(k * 0.002)
        from drfctl.rotations import quaternions_xyzw

        out.append(
            {
                "gamma": k * 0.002,
                "position": sp.position.tolist(),
                "quaternion": quaternions_xyzw(sp.rotation[None])[0].tolist(),
                "q": stream.joint_setpoint(k * 0.002).tolist(),
            }
        )
    return out


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda ms: ms[3]["position"].__setitem__(1, float("nan")),
            "/rp1/setpoint message 3: non-finite value in position: [0.4",
        ),
        (
            lambda ms: ms[7].__setitem__("gamma", ms[5]["gamma"]),
            "/rp1/setpoint message 7: gamma 0.01 s is not after the previous 0.012 s "
            "(non-monotonic time)",
        ),
        (
            lambda ms: ms[9].__setitem__("gamma", ms[8]["gamma"]),
            "/rp1/setpoint message 9: gamma 0.016 s is not after the previous 0.016 s "
            "(duplicated time)",
        ),
        (
            lambda ms: ms[4].__setitem__("q", ms[4]["q"][:5]),
            "/rp1/setpoint message 4: q has 5 values, the robot has 6 joints",
        ),
        (
            lambda ms: ms[2].__setitem__("quaternion", [0, 0, 1]),
            "/rp1/setpoint message 2: quaternion has 3 values, expected 4",
        ),
        (
            lambda ms: ms[6].pop("gamma"),
            "/rp1/setpoint message 6: gamma must be a number, got None",
        ),
        (
            lambda ms: ms[1].__setitem__("position", [0.0, float("inf"), 0.0]),
            "/rp1/setpoint message 1: non-finite value in position",
        ),
    ],
)
def test_bad_streams_are_rejected_naming_the_message(
    tmp_path, robot, pentagon, params, edit, message
):
    stream = SimulatedStream(robot, pentagon, params, 2.2)
    msgs = good_messages(stream)
    edit(msgs)
    path = write_stream(tmp_path / "bad.mcap", msgs)
    with pytest.raises(StreamError) as info:
        load_stream(path, robot)
    assert message in str(info.value)
    assert str(path) in str(info.value)


def test_missing_channel_and_run_logs_are_not_streams(tmp_path, robot):
    path = tmp_path / "other.mcap"
    with McapWriter(path) as w:
        w.channel("/camera", {"title": "x", "type": "object"})
        w.write("/camera", 0, {"a": 1})
    with pytest.raises(StreamError, match="no /rp1/setpoint channel; channels are /camera"):
        load_stream(path, robot)


def test_external_stream_with_another_period_and_a_gap_replays(tmp_path, robot, pentagon, params):
    # a 4 ms stream of the slow pentagon, 40 ms of samples missing, no joint setpoints
    stream = SimulatedStream(robot, pentagon, params, 2.2)
    msgs = good_messages(stream, n=551, every=2)
    msgs = [{k: v for k, v in m.items() if k != "q"} for m in msgs[:200] + msgs[210:]]
    path = write_stream(tmp_path / "ext.mcap", msgs)
    result, loaded = replay_stream(path, "fb", robot, "paper", [], None, False, [])
    assert loaded.stream.sample_period == pytest.approx(0.004)
    assert pytest.approx(0.004) == result.params.T  # the control period follows the stream
    assert result.metrics.e_max_m < 2e-4
    assert result.metrics.t_ratio == pytest.approx(1.0, abs=0.05)


# Replay against a stream recorded from the simulated controller agrees with the run on
# the same case: within 3 % on e_max, e_mean and t_real/t_end where the scaling is idle or
# mildly saturated, within 5 % on the saturated pentagon at 1.6 s under DRF, whose delay
# loop amplifies the spline-against-planner difference of the stream (3.3 % measured with
# the exact QP solution; other saturated DRF cases differ by 15 % and more:
# benchmarks/replay_agreement.py prints every case).
@pytest.mark.parametrize(
    ("task", "t_end", "method", "rel"),
    [
        ("pentagon", 2.2, "drf", 0.03),
        ("pentagon", 1.6, "fb", 0.03),
        ("pentagon", 1.6, "drf", 0.05),
        ("circle", 1.45, "fb", 0.03),
    ],
)
def test_replay_agrees_with_run(robot, params, circle, pentagon, task, t_end, method, rel):
    task_p = circle if task == "circle" else pentagon
    run = run_case(robot, task_p, params, method, t_end).metrics
    rec = RECORDINGS / f"{task}_{t_end:.2f}.mcap"
    rep = replay_stream(rec, method, robot, "paper", [], None, False, [])[0].metrics
    for key in ("e_max_m", "e_mean_m", "t_ratio"):
        assert getattr(rep, key) == pytest.approx(getattr(run, key), rel=rel), key


def test_recorded_joint_setpoints_give_the_nominal_derivatives(recorded):
    path, stream, _ = recorded
    rec = load_stream(path).stream.joint_trajectory
    sim = stream.joint_trajectory
    # central differences of the 2 ms samples against the analytic J^-1 derivatives: tight
    # almost everywhere, within |qddot| h where the trapezoid's acceleration jumps
    h = 0.002
    err = np.abs(rec.qdot - sim.qdot)
    assert np.median(err) < 1e-5
    assert err.max() <= np.abs(sim.qddot).max() * h
    assert np.median(np.abs(rec.qddot - sim.qddot)) < 1e-2 * np.abs(sim.qddot).max()


def test_huge_integers_and_sample_gaps_are_refused_naming_the_message(
    tmp_path, robot, pentagon, params
):
    stream = SimulatedStream(robot, pentagon, params, 2.2)
    msgs = [m | {"sample": k} for k, m in enumerate(good_messages(stream))]
    bad = [dict(m) for m in msgs]
    bad[5]["position"] = [10**400, 0, 0]
    with pytest.raises(StreamError, match="message 5: position must be a list of numbers"):
        load_stream(write_stream(tmp_path / "a.mcap", bad), robot)
    bad = [dict(m) for m in msgs]
    bad[7]["gamma"] = 10**400
    with pytest.raises(StreamError, match="message 7: gamma must be a number"):
        load_stream(write_stream(tmp_path / "b.mcap", bad), robot)
    gap = msgs[:20] + msgs[25:]  # five samples lost (a chunk deleted), times still increasing
    with pytest.raises(
        StreamError, match=r"message 20: sample 25 where 20 belongs \(samples missing"
    ):
        load_stream(write_stream(tmp_path / "c.mcap", gap), robot)


@pytest.mark.parametrize(
    ("record", "key", "value", "message"),
    [
        (
            "rp1_stream",
            "sample_period",
            "nan",
            "rp1_stream metadata 'sample_period': must be a finite",
        ),
        ("rp1_stream", "sample_period", "-0.002", "must be a finite number > 0, got '-0.002'"),
        ("rp1_stream", "joint_names", "[" * 3000, "rp1_stream metadata 'joint_names': not JSON"),
        ("rp1_stream", "joint_names", '["a", 1]', "'joint_names': [1]: must be a string"),
        ("drfctl", "kind", "other", "drfctl metadata 'kind': must be one of run_log, rp1_stream"),
        ("drfctl", "command_line", '{"a": 1}', "'command_line': must be an array"),
    ],
)
def test_crafted_metadata_is_refused_naming_record_and_key(tmp_path, record, key, value, message):
    src = read_mcap(RECORDINGS / "pentagon_1.00.mcap")
    path = tmp_path / "m.mcap"
    with McapWriter(path) as w:
        w.channel(SETPOINT_TOPIC, SETPOINT_SCHEMA)
        for name, values in src.metadata.items():
            w.metadata(name, values | {key: value} if name == record else values)
        for t, m in src.messages[SETPOINT_TOPIC]:
            w.write(SETPOINT_TOPIC, t, m)
    with pytest.raises(McapMetadataError) as info:
        load_stream(path)
    assert message in str(info.value) and str(info.value).startswith(f"{path}: ")
    assert (info.value.record, info.value.key) == (record, key)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            b'{"t": [0.5], "value": 1}',
            "/rp1/override message 0 (sequence 0, log time 0.000000 s): t",
        ),
        (b'{"t": ' + b"[" * 1000 + b"]" * 1000 + b', "value": 1}', "JSON nested more than 8 deep"),
    ],
)
def test_override_messages_are_checked_on_read(tmp_path, data, message):
    src = read_mcap(RECORDINGS / "pentagon_1.00.mcap")
    path = tmp_path / "ov.mcap"
    with McapWriter(path) as w:
        w.channel(SETPOINT_TOPIC, SETPOINT_SCHEMA)
        w.channel("/rp1/override", {"title": "drfctl.SpeedOverride"})
        for name, values in src.metadata.items():
            w.metadata(name, values)
        for name, blob in src.attachments.items():
            w.attachment(name, "application/octet-stream", blob)
        for t, m in src.messages[SETPOINT_TOPIC]:
            w.write(SETPOINT_TOPIC, t, m)
        w.write_encoded("/rp1/override", 0, data)
    with pytest.raises(McapMessageError, match=re.escape(message)):
        load_stream(path)
