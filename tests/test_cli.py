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


def test_run_json_of_the_envelope_has_t_opt_and_its_build_time(capsys):
    assert main(["run", "--task", "pentagon", "--method", "envelope", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= KEYS | {"t_opt", "envelope_build_s"}
    assert out["t_opt"] == pytest.approx(1.586, abs=2e-3)  # README, TOPP-RA on this model
    assert out["t_opt"] < out["t_real"] < 1.2 * out["t_opt"]
    assert out["envelope_build_s"] > 0.0
    assert main(["run", "--task", "pentagon", "--method", "fb", "--json"]) == 0
    assert "t_opt" not in json.loads(capsys.readouterr().out)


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


def test_run_out_record_replay_inspect(tmp_path, capsys):
    log_dir = tmp_path / "runs"
    assert (
        main(["run", "--task", "pentagon", "--t-end", "2.2", "--out", f"{log_dir}/", "--json"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    log = log_dir / "pentagon_drf_2.20.mcap"
    assert out["log"] == str(log) and log.is_file()
    # no clobbering without --force
    assert main(["run", "--task", "pentagon", "--t-end", "2.2", "--out", str(log)]) == 2
    assert "exists; use --force" in capsys.readouterr().err
    assert main(["replay", str(log)]) == 0
    assert "cycles reproduced exactly" in capsys.readouterr().out
    assert main(["inspect", str(log), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["kind"] == "run_log" and report["metrics"]["cycles"] == out["cycles"]

    rec = tmp_path / "rec.mcap"
    assert main(["record", "--task", "pentagon", "--t-end", "2.2", "-o", str(rec)]) == 0
    assert "1101 setpoints" in capsys.readouterr().out
    assert main(["replay", str(rec), "--method", "fb", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["e_max_m"] < 1e-4 and rep["stream"] == str(rec)
    assert main(["inspect", str(rec)]) == 0
    text = capsys.readouterr().out
    assert "rp1_stream" in text and "1101 samples" in text


def test_inspect_says_truncated(tmp_path, capsys):
    rec = tmp_path / "rec.mcap"
    assert main(["record", "--task", "circle", "--t-end", "1.45", "-o", str(rec)]) == 0
    data = rec.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    capsys.readouterr()
    assert main(["inspect", str(cut)]) == 0
    out = capsys.readouterr().out
    assert "TRUNCATED" in out and "messages recovered" in out


@pytest.mark.parametrize(
    ("content", "message"),
    [(b"", "empty file"), (b"hello world, not mcap" * 20, "not an MCAP file")],
)
def test_bad_files_are_one_line_errors(tmp_path, capsys, content, message):
    f = tmp_path / "f.mcap"
    f.write_bytes(content)
    for cmd in (["inspect", str(f)], ["replay", str(f)]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err and str(f) in err


def test_a_users_own_urdf_robot_runs_records_replays_inspects_and_views(tmp_path, capsys):
    """A robot profile of the user's, beside its own URDF file: every command takes it."""
    import shutil

    from drfctl.profiles import load_robot, profiles_dir

    panda = load_robot("panda")
    (tmp_path / "urdf").mkdir()
    shutil.copy(panda.urdf_path, tmp_path / "urdf" / "my_arm.urdf")
    text = (profiles_dir() / "panda.toml").read_text()
    profile = tmp_path / "my_arm.toml"
    profile.write_text(
        text.replace(
            "package://example-robot-data/robots/panda_description/urdf/panda.urdf",
            "urdf/my_arm.urdf",
        ).replace('name = "panda"', 'name = "my-arm"')
    )
    task = str(profiles_dir() / "tasks" / "panda-circle.toml")
    log, rec, rrd = tmp_path / "run.mcap", tmp_path / "rec.mcap", tmp_path / "v.rrd"
    assert main(["run", "--robot", str(profile), "--task", task, "-o", str(log), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["robot"] == "my-arm" and out["peak_vel_ratio"] <= 1 + 1e-9
    assert main(["record", "--robot", str(profile), "--task", task, "-o", str(rec)]) == 0
    assert main(["replay", str(rec), "--json"]) == 0  # the embedded profile and URDF
    capsys.readouterr()
    assert main(["replay", str(log)]) == 0
    assert "reproduced exactly" in capsys.readouterr().out
    assert main(["inspect", str(log)]) == 0
    assert "robot profile: my-arm (embedded)" in capsys.readouterr().out
    assert main(["view", str(log), str(rec), "--save", str(rrd)]) == 0
    assert rrd.stat().st_size > 0
