import json

import pytest

from drfctl.cli import main

KEYS = {
    "robot",
    "task",
    "method",
    "t_end",
    "t_real",
    "t_ratio",
    "e_max_m",
    "e_mean_m",
    "e_max_rad",
    "e_mean_rad",
    "peak_vel_ratio",
    "peak_acc_ratio",
    "cycles",
    "sample_period",
}


def test_run_json_has_the_documented_keys(capsys):
    assert main(["run", "--task", "pentagon", "--method", "fb", "--t-end", "2.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= KEYS
    assert (out["task"], out["method"], out["t_end"]) == ("pentagon", "fb", 2.5)
    assert out["t_ratio"] == pytest.approx(out["t_real"] / out["t_end"])
    assert out["cycles"] * out["sample_period"] == pytest.approx(out["t_real"])
    assert out["sample_period"] == 0.002


def test_run_human_summary(capsys):
    assert main(["run", "--t-end", "3.0", "--set", "T=0.004"]) == 0
    out = capsys.readouterr().out
    assert "er3a-c60 / circle / drf" in out
    assert "of 4 ms" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--method", "xyz"], "--method: unknown method 'xyz'"),
        (["run", "--t-end", "0"], "--t-end: must be > 0"),
        (["run", "--set", "Ff=0.5"], "--set: Ff: must be a whole number"),
        (["run", "--set", "Ff=0"], "--set: Ff: must be > 0"),
        (["run", "--task", "nope"], "unknown task profile 'nope'"),
        (["run", "--robot", "missing.toml"], "missing.toml: no such file"),
        (["run", "--bogus"], "No such option: --bogus"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("drfctl: error: ")
    assert message in err
    assert "Traceback" not in err
