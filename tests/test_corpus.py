"""The bad-input corpus of tests/data: each file one fault, each with its message.

Every case exits with code 2 and one line naming the file and the field or message at
fault, never a traceback. Regenerate the files with ``python tests/data/make_corpus.py``.
"""

from pathlib import Path

import pytest

from drfctl.cli import main

DATA = Path(__file__).parent / "data"
P, S = DATA / "profiles", DATA / "streams"

ROBOT_CASES = {
    "robot_malformed.toml": "malformed TOML: Illegal character",
    "robot_unknown_key.toml": "colour: unknown key",
    "robot_misspelt_key.toml": "limits.qdot_mx: unknown key (did you mean 'qdot_max'?)",
    "robot_missing_key.toml": "tool_frame: missing",
    "robot_wrong_type.toml": "joints: must be a non-empty list of joint names",
    "robot_negative_limit.toml": "limits.qdot_max: values must be > 0, got [-4.0",
    "robot_zero_limit.toml": "limits.qddot_max: values must be > 0, got [0.0",
    "robot_lower_above_upper.toml": "limits.q_min: joint_2: q_min 1.6 >= q_max 1.57",
    "robot_urdf_missing.toml": "urdf: file not found",
    "robot_urdf_broken.toml": "broken.urdf is not valid XML: mismatched tag: line 1",
    "robot_joint_names.toml": "joints: 'wrist_roll' is not a movable joint of the URDF",
}
TASK_CASES = {
    "task_malformed.toml": "malformed TOML: Invalid value",
    "task_unknown_pose.toml": "moves[0].to: unknown pose 'X9'",
    "task_unknown_key.toml": "speed: unknown key",
    "task_short_pose.toml": "poses.X2: must have 6 values, got 3",
    "task_outside_workspace.toml": "pose X2 is out of reach of robot er3a-c60",
    "task_outside_joint_limits.toml": "pose X4 is out of reach of robot er3a-c60",
    "task_collinear_arc.toml": "moves[0]: arc: the three points are collinear",
}
STREAM_CASES = {
    "not_mcap.mcap": "not an MCAP file",
    "empty.mcap": "empty file",
    "nan.mcap": "/rp1/setpoint message 3: non-finite value in position: [nan,",
    "infinite.mcap": "/rp1/setpoint message 8: non-finite value in q:",
    "non_monotonic.mcap": "/rp1/setpoint message 7: gamma 0.01 s is not after the previous "
    "0.012 s (non-monotonic time)",
    "duplicated.mcap": "/rp1/setpoint message 9: gamma 0.016 s is not after the previous "
    "0.016 s (duplicated time)",
    "wrong_joints.mcap": "/rp1/setpoint message 4: q has 5 values, the robot has 6 joints",
    "missing_channel.mcap": "no /rp1/setpoint channel; channels are /camera/image",
}


def one_line_error(capsys, argv: list[str], message: str, path: Path) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("drfctl: error: ") and "Traceback" not in err
    assert message in err, err
    assert path.name in err


def test_the_corpus_is_complete():
    on_disk = {p.name for p in P.glob("*.toml")} | {p.name for p in S.glob("*.mcap")}
    covered = set(ROBOT_CASES) | set(TASK_CASES) | set(STREAM_CASES) | {"truncated.mcap"}
    assert on_disk == covered


@pytest.mark.parametrize(("name", "message"), ROBOT_CASES.items())
def test_bad_robot_profiles(capsys, name, message):
    one_line_error(capsys, ["run", "--robot", str(P / name)], message, P / name)


@pytest.mark.parametrize(("name", "message"), TASK_CASES.items())
def test_bad_task_profiles(capsys, name, message):
    one_line_error(capsys, ["run", "--task", str(P / name), "--t-end", "2"], message, P / name)


@pytest.mark.parametrize(("name", "message"), STREAM_CASES.items())
def test_bad_streams(capsys, name, message):
    one_line_error(capsys, ["replay", str(S / name), "--method", "fb"], message, S / name)
    if name not in ("not_mcap.mcap", "empty.mcap"):
        assert main(["inspect", str(S / name)]) == 0  # still describable
        capsys.readouterr()


def test_truncated_stream_replays_what_is_intact_and_says_so(capsys):
    path = S / "truncated.mcap"
    assert main(["replay", str(path), "--method", "fb", "--json"]) == 0
    err = capsys.readouterr().err
    assert "is truncated; replayed the 350 intact setpoints" in err
    assert main(["inspect", str(path)]) == 0
    assert "TRUNCATED: 700 messages recovered" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--t-end", "0"], "--t-end: must be > 0, got 0.0"),
        (["run", "--t-end", "-0.5"], "--t-end: must be > 0, got -0.5"),
        (["run", "--set", "Ff=0"], "--set: Ff: must be a whole number >= 1, got '0'"),
        (["run", "--set", "Ff=0.5"], "--set: Ff: must be a whole number >= 1, got '0.5'"),
        (["run", "--set", "T=0"], "--set: T: must be a finite number > 0, got '0'"),
        (["run", "--set", "T=-0.002"], "--set: T: must be a finite number > 0, got '-0.002'"),
        (["run", "--method", "magic"], "--method: unknown method 'magic'; methods are drf"),
        (
            [
                "replay",
                str(DATA.parent.parent / "recordings" / "circle_0.85.mcap"),
                "--method",
                "magic",
            ],
            "--method: unknown method 'magic'",
        ),
    ],
)
def test_bad_command_lines(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


# ------------------------------------------------------------------ shipped data, not stale
def test_make_corpus_writes_exactly_the_tracked_corpus(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_corpus", DATA / "make_corpus.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(tmp_path)
    made = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert len(made) >= 25
    stale = [str(p) for p in made if (tmp_path / p).read_bytes() != (DATA / p).read_bytes()]
    assert not stale, f"run python tests/data/make_corpus.py: {stale} differ"


def _round_off_equal(a: object, b: object, tol: float = 1e-12) -> bool:
    """Whether two decoded messages are the same structure, their strings, integers and
    booleans equal and their floats within ``tol`` (relative, or absolute near zero)."""
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= tol * max(1.0, abs(a), abs(b))
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_round_off_equal(a[k], b[k], tol) for k in a)
    if isinstance(a, list | tuple):
        pairs = zip(a, b, strict=True) if len(a) == len(b) else None
        return pairs is not None and all(_round_off_equal(x, y, tol) for x, y in pairs)
    return a == b


def test_round_off_equal_tells_last_bits_from_a_change():
    msg = {"sample": 3, "q": [0.7611203596183337, -0.585583185534915], "status": "ok"}
    ulp = {"sample": 3, "q": [0.7611203596183338, -0.5855831855349148], "status": "ok"}
    assert _round_off_equal([(0, msg)], [(0, ulp)])
    assert not _round_off_equal(msg, {**msg, "q": [0.7611203596, -0.585583185534915]})
    assert not _round_off_equal(msg, {**msg, "sample": 4})
    assert not _round_off_equal(msg, {**msg, "status": "late"})
    assert not _round_off_equal(msg, {**msg, "q": msg["q"][:1]})
    assert not _round_off_equal(msg, {**msg, "sample": 3.0})


def test_a_shipped_recording_is_what_record_writes_today(tmp_path, capsys):
    from drfctl.mcapio.framing import read_mcap

    shipped = DATA.parent.parent / "recordings" / "pentagon_1.00.mcap"
    out = tmp_path / "p.mcap"
    assert main(["record", "--task", "pentagon", "--t-end", "1.00", "-o", str(out)]) == 0
    capsys.readouterr()
    a, b = read_mcap(shipped), read_mcap(out)
    assert a.messages.keys() == b.messages.keys() and a.attachments == b.attachments
    for topic in a.messages:
        # the same messages, their numbers to round-off: another machine or library build
        # moves the IK's last bits (one ulp of q on an AMD EPYC host, with numpy 2.4.5 or
        # 2.4.6 and pin 4.0.0 or 4.1.0), which is not a stale recording; a changed planner,
        # stream or schema is
        assert _round_off_equal(a.messages[topic], b.messages[topic]), (
            f"{shipped} is stale ({topic}): regenerate recordings/ with drfctl record (README)"
        )
    for name in a.metadata:
        old, new = dict(a.metadata[name]), dict(b.metadata[name])
        if name == "drfctl":  # how and by which version it was made
            for key in ("command_line", "version"):
                old.pop(key, None), new.pop(key, None)
        assert old == new, name
