"""Speed override: files and profiles, the cap inside the scaling, recovery, logs, streams."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from drfctl.cli import main
from drfctl.errors import ProfileError
from drfctl.mcapio.cycles import CYCLE_TOPIC
from drfctl.mcapio.framing import read_mcap
from drfctl.mcapio.recording import load_stream, record_stream
from drfctl.mcapio.source import source_from_profiles
from drfctl.override import OverrideError, SpeedOverride, gamma_dot_cap
from drfctl.profiles import load_override, override_from_csv_text, override_from_toml_text
from drfctl.replay import rerun_log
from drfctl.runner import run_logged, run_stream
from drfctl.stream import SimulatedStream

STEP = SpeedOverride(np.array([0.5, 1.5]), np.array([0.3, 1.0]), "step")


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "ov.csv"
    path.write_text(text)
    return path


def test_csv_values_are_held_between_rows_and_one_before_the_first(tmp_path):
    ov = load_override(write(tmp_path, "time,value\n0.2,0.5\n\n0.4,0\n1.0,1\n"))
    assert [ov.at(t) for t in (0.0, 0.19, 0.2, 0.39, 0.4, 0.99, 1.0, 9.0)] == [
        1.0,
        1.0,
        0.5,
        0.5,
        0.0,
        0.0,
        1.0,
        1.0,
    ]


@pytest.mark.parametrize(
    ("text", "row", "reason"),
    [
        ("t,v\n0,1\n", 1, "header must be 'time,value'"),
        ("time,value\n0.1,0.5\n0.3,abc\n", 3, "not a number"),
        ("time,value\n0.1,1.5\n", 2, "must be in [0, 1]"),
        ("time,value\n0.5,0.2\n0.5,0.3\n", 3, "times must increase"),
        ("time,value\n-1,0.2\n", 2, "time must be >= 0"),
        ("time,value\n0.1,0.2,3\n", 2, "expected 2 columns"),
        ("time,value\n0.1,nan\n", 2, "finite"),
    ],
)
def test_bad_csv_names_the_row(tmp_path, text, row, reason):
    with pytest.raises(OverrideError) as info:
        load_override(write(tmp_path, text))
    assert info.value.row == row and reason in info.value.reason


def test_bad_override_is_one_line_on_the_command_line(tmp_path, capsys):
    path = write(tmp_path, "time,value\n0.1,2\n")
    assert main(["run", "--override", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}: row 2: value must be in [0, 1]" in err
    assert main(["run", "--override", "stepp-0.3"]) == 2
    assert "bundled overrides are step-0.3, stop-and-go" in capsys.readouterr().err


def test_named_profiles():
    ov = load_override("step-0.3")
    assert ov.name == "step-0.3" and ov.as_rows() == [(0.5, 0.3), (1.5, 1.0)]
    assert load_override("stop-and-go").at(0.5) == 0.0


def test_csv_text_is_read_like_the_file(tmp_path):
    text = "time,value\n0.2,0.5\n0.4,0\n"
    a, b = load_override(write(tmp_path, text)), override_from_csv_text(text, "ov")
    np.testing.assert_array_equal(a.times, b.times)
    np.testing.assert_array_equal(a.values, [0.5, 0.0])
    assert a.name == str(tmp_path / "ov.csv") and b.name == "ov"
    crlf = override_from_csv_text(text.replace("\n", "\r\n"), "ov")
    np.testing.assert_array_equal(crlf.values, b.values)
    with pytest.raises(OverrideError, match=r"^<override csv>: row 3: value must be in"):
        override_from_csv_text("time,value\n0,1\n1,7\n")


def test_toml_text_errors_name_the_source_and_the_key():
    with pytest.raises(OverrideError, match=r"^sso: points: row 2: times must increase"):
        override_from_toml_text('name = "x"\npoints = [[1, 0.5], [0.5, 1]]\n', "sso")
    with pytest.raises(ProfileError) as info:
        override_from_toml_text('name = "x"\npoints = [[1, 0.5, 3]]\n')
    assert (info.value.source, info.value.key) == ("<override profile>", "points")


def test_a_missing_override_file_is_no_such_file(tmp_path):
    for name in ("gone.csv", "gone.toml"):
        with pytest.raises(ProfileError, match=r"gone\.(csv|toml): no such file$"):
            load_override(str(tmp_path / name))


def test_one_lifts_the_cap_and_below_one_caps():
    assert gamma_dot_cap(0.3) == 0.3 and gamma_dot_cap(0.0) == 0.0
    assert gamma_dot_cap(1.0) == float("inf")


T_SLOW = 4.0  # [s] circle's nominal duration here: no limit binds at nominal speed


@pytest.fixture(scope="module")
def slow_runs(robot, circle, params):
    """circle at t_end = 4 s, with and without the 0.3 step; DRF also with K = 1 /s."""
    out = {}
    for ov in (None, STEP):
        stream = SimulatedStream(robot, circle, params, T_SLOW, ov)
        for method in ("drf", "fb", "none"):
            out[(method, ov is not None)] = run_stream(robot, stream, params, method, "circle")
    fast = replace(params, K=1.0)
    stream = SimulatedStream(robot, circle, fast, T_SLOW, STEP)
    out[("drf K=1", True)] = run_stream(robot, stream, fast, "drf", "circle")
    return out


@pytest.mark.parametrize("method", ["drf", "fb", "none"])
def test_override_caps_gamma_dot_and_the_limits_hold(slow_runs, robot, method):
    tr = slow_runs[(method, True)].trace
    under = (tr.t >= 0.5) & (tr.t < 1.5)
    assert np.all(tr.override[under] == 0.3) and np.all(tr.override[~under] == 1.0)
    assert np.max(tr.gamma_dot[under]) <= 0.3 + 1e-12
    assert np.all(tr.gamma_dot_cap[under] <= 0.3)
    # it really slows down: the path runs at the cap for most of the window
    assert np.median(tr.gamma_dot[under]) > 0.29
    lim = robot.limits
    assert np.all(np.abs(tr.qdot) <= lim.qdot_max + 1e-9)
    assert np.all(np.abs(tr.qddot) <= lim.qddot_max + 1e-9)


def end_of_path(tr) -> int:
    return int(np.searchsorted(tr.gamma, tr.t_end - 1e-9)) - 1


def test_drf_recovers_the_delay_once_the_override_is_lifted(slow_runs):
    drf, fb = slow_runs[("drf", True)].trace, slow_runs[("fb", True)].trace
    lift = int(np.searchsorted(drf.t, 1.5))
    # the override cost both ~0.7 s of nominal time (1 s at 0.3 of nominal speed)
    assert drf.e_gamma[lift] == pytest.approx(0.7, abs=0.03)
    assert fb.e_gamma[lift] == pytest.approx(0.7, abs=0.03)
    # FB keeps its delay to the end; DRF runs above nominal speed and wins some back
    assert fb.e_gamma[end_of_path(fb)] >= fb.e_gamma[lift] - 1e-3
    assert np.max(drf.gamma_dot[lift:]) > 1.05
    peak = np.max(drf.e_gamma)
    assert drf.e_gamma[end_of_path(drf)] < peak - 0.1
    assert drf.t_real < fb.t_real - 0.03
    # with the paper's K = 0.1 /s that is slow (a 10 s time constant); K = 1 /s wins back
    # over 80 % of the 0.7 s: it finishes within 0.14 s of the run without an override
    k1 = slow_runs[("drf K=1", True)].trace
    no_override = slow_runs[("drf", False)].trace
    assert no_override.t_real < T_SLOW + 0.01
    assert k1.t_real - no_override.t_real < 0.2 * 0.7


def test_a_stop_holds_the_path(robot, circle, params):
    stream = SimulatedStream(robot, circle, params, T_SLOW, load_override("stop-and-go"))
    tr = run_stream(robot, stream, params, "drf", "circle").trace
    stopped = (tr.t >= 0.4) & (tr.t < 0.9)
    assert np.all(tr.gamma_dot[stopped] == 0.0)
    assert np.ptp(tr.gamma[stopped]) < 1e-12
    # the joints brake within their limits and are at rest for the rest of the window
    assert np.all(np.abs(tr.qddot) <= robot.limits.qddot_max + 1e-9)
    late = (tr.t >= 0.6) & (tr.t < 0.9)
    assert np.max(np.abs(tr.qdot[late])) < 1e-3


def test_the_log_shows_override_cap_and_recovery_and_replays_exactly(
    tmp_path, robot, circle, params
):
    stream = SimulatedStream(robot, circle, params, 2.6, STEP)
    source = source_from_profiles(Path(robot_path()), Path(circle.source), robot, circle.name)
    log = tmp_path / "run.mcap"
    run_logged(robot, stream, params, "drf", "circle", log, source, ["test"])
    contents = read_mcap(log)
    cycles = [m for _, m in contents.messages[CYCLE_TOPIC]]
    ov = np.array([c["override"] for c in cycles])
    cap = np.array([c["gamma_dot_cap"] for c in cycles])
    t = np.array([c["t"] for c in cycles])
    assert set(ov[(t >= 0.5) & (t < 1.5)]) == {0.3} and np.all(cap[(t >= 0.5) & (t < 1.5)] <= 0.3)
    assert max(c["gamma_dot"] for c in cycles if c["t"] > 1.6) > 1.05  # the recovery
    assert contents.metadata["speed_override"]["name"] == "step"
    assert rerun_log(log).identical


def robot_path():
    from drfctl.profiles import resolve

    return resolve("robot", "er3a-c60")


def test_a_recorded_stream_carries_the_override(tmp_path, robot, circle, params):
    stream = SimulatedStream(robot, circle, params, 2.6, STEP)
    source = source_from_profiles(robot_path(), Path(circle.source), robot, circle.name)
    path = tmp_path / "rec.mcap"
    record_stream(stream, source, params, path, False, ["test"])
    loaded = load_stream(path)
    assert loaded.stream.speed_override.as_rows() == STEP.as_rows()
    assert loaded.stream.override(1.0) == 0.3
    # --override replaces the recorded one
    other = load_stream(path, speed_override=load_override("stop-and-go"))
    assert other.stream.override(1.0) == 1.0 and other.stream.override(0.5) == 0.0
    tr = run_stream(loaded.stream.robot, loaded.stream, params, "fb", "rec").trace
    assert np.max(tr.gamma_dot[(tr.t >= 0.5) & (tr.t < 1.5)]) <= 0.3 + 1e-12


def test_a_bad_override_channel_names_the_message(tmp_path, robot, circle, params):
    from drfctl.errors import McapFileError

    bad = SpeedOverride(np.array([0.5, 1.5]), np.array([0.3, 1.0]), "x")
    stream = SimulatedStream(robot, circle, params, 2.6, bad)
    object.__setattr__(bad, "values", np.array([0.3, 7.0]))  # what a faulty writer might send
    source = source_from_profiles(robot_path(), Path(circle.source), robot, circle.name)
    path = tmp_path / "rec.mcap"
    record_stream(stream, source, params, path, False, ["test"])
    with pytest.raises(McapFileError, match=r"/rp1/override message 1: value must be in \[0, 1\]"):
        load_stream(path)
