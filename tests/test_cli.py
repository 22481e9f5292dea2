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
        (["run", "--set", "Ff=0"], "--set: Ff: must be a whole number >= 1, got '0'"),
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


# ------------------------------------------------------------------ command-line habits
FAST = ["--task", "pentagon", "--t-end", "3", "--set", "T=0.008"]
COMMANDS = [["run"], ["record"], ["replay"], ["view"], ["inspect"], ["paper"], ["profiles"]]


def _help(capsys, argv: list[str]) -> str:
    assert main([*argv, "--help"]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("argv", [[], *COMMANDS, ["profiles", "show"]])
def test_minus_h_is_help_and_options_have_readable_metavars(capsys, argv):
    text = _help(capsys, argv)
    assert main([*argv, "-h"]) == 0
    assert capsys.readouterr().out == text
    options = [line.split() for line in text.splitlines() if line.lstrip().startswith("--")]
    assert options and "--no-force" not in text and "--no-debug" not in text
    for words in options:  # an option's metavar is its second word: none of typer's <type>
        assert len(words) < 2 or not words[1].startswith("<"), words


def test_one_default_per_option(capsys):
    text = _help(capsys, ["paper"])
    robot = text[text.index("--robot") : text.index("--scaling")]
    assert robot.count("default") == 1 and "er3a-c60" in robot


def test_method_help_is_the_registry(capsys):
    from drfctl.cli_options import METHOD_DESCRIPTIONS
    from drfctl.spec import method_descriptions

    assert method_descriptions() == METHOD_DESCRIPTIONS
    assert list(METHOD_DESCRIPTIONS) == list(method_descriptions())


def test_shell_completion_is_offered(capsys, monkeypatch):
    import typer.completion

    assert "--install-completion" in _help(capsys, [])
    # typer takes the shell from the parent process, whatever follows the flag: a suite run
    # from no shell (a detached job) would find none
    monkeypatch.setattr(typer.completion, "_get_shell_name", lambda: "bash")
    with pytest.raises(SystemExit) as exit_:  # typer's completion exits by itself
        main(["--show-completion"])
    assert exit_.value.code == 0
    assert "_DRFCTL_COMPLETE=complete_bash" in capsys.readouterr().out


def test_help_imports_nothing_heavy():
    import subprocess
    import sys

    code = (
        "import sys; from drfctl.cli import main; main(['--help']); "
        "heavy = [m for m in ('numpy', 'pinocchio', 'piqp', 'rerun', 'matplotlib', 'toppra',"
        " 'importlib.metadata') if m in sys.modules]; print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_a_run_without_a_log_imports_none_of_the_logs_modules_nor_plotting(tmp_path):
    import subprocess
    import sys

    code = (
        "import sys; from drfctl.cli import main; main(['run', '--t-end', '1.2', "
        "'--set', 'T=0.008']); "
        "io = sorted(m for m in sys.modules if m.startswith(('drfctl.mcapio', 'drfctl.inputs',"
        " 'mcap', 'importlib.metadata', 'matplotlib', 'toppra', 'rerun', 'scipy', 'pyarrow',"
        " 'numpy.ma.')));"
        " print(io)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path
    )
    assert out.stdout.strip().splitlines()[-1] == "[]"
    assert not list(tmp_path.iterdir())  # and it wrote nothing


def test_method_none_prints_no_qp_time(capsys):
    assert main(["run", *FAST, "--method", "none"]) == 0
    out = capsys.readouterr().out
    assert "QP median" not in out and "peak |qdot|/qdot_max" in out


@pytest.mark.parametrize("name", ["newdir", "newdir/", "deeper/newdir"])
def test_out_without_mcap_suffix_is_a_folder(tmp_path, capsys, name):
    assert main(["run", *FAST, "--out", str(tmp_path / name)]) == 0
    folder = tmp_path / name.rstrip("/")
    assert folder.is_dir() and [p.name for p in folder.iterdir()] == ["pentagon_drf_3.00.mcap"]
    assert f"log: {folder / 'pentagon_drf_3.00.mcap'}" in capsys.readouterr().out
    if name == "newdir":  # a name ending in .mcap is the file
        assert main(["run", *FAST, "--out", str(tmp_path / "x.mcap")]) == 0
        assert (tmp_path / "x.mcap").is_file()


def test_log_names_agree_between_run_record_and_replay(tmp_path, capsys):
    rec = tmp_path / "rec.mcap"
    assert main(["record", *FAST, "-o", str(rec)]) == 0
    assert main(["replay", str(rec), "--method", "fb", "-o", str(tmp_path / "logs")]) == 0
    assert main(["run", *FAST, "--method", "fb", "-o", str(tmp_path / "runs")]) == 0
    capsys.readouterr()
    assert [p.name for p in (tmp_path / "logs").iterdir()] == ["pentagon_fb_3.00.mcap"]
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["pentagon_fb_3.00.mcap"]


def test_progress_lines_on_stderr_for_long_work(capsys, monkeypatch):
    from drfctl.runner import Progress

    p = Progress("run x", after_s=0.0, every_s=0.0, always=True)
    p(12.0, 11.5, 40.0)
    err = capsys.readouterr().err
    assert err.startswith("drfctl: run x: run time 12.0 s, gamma 11.50 of t_end 40.00 s (29 %)")
    quiet = Progress("run x", after_s=0.0, every_s=0.0)  # stderr is not a terminal here
    quiet(1.0, 1.0, 2.0)
    assert capsys.readouterr().err == ""
    # a run calls its hook while it runs: every PROGRESS_EVERY cycles, from the first
    from drfctl.runner import run_profiles  # noqa: F401  (the profiles load as for run)
    from drfctl.spec import RunSpec

    calls = []
    case = RunSpec.from_options("pentagon", None, "paper", ["T=0.008"], 3.0, None).resolve()
    case.run(None, [], False, lambda t, g, te: calls.append((t, g, te)))
    assert len(calls) == 1 and calls[0] == (0.0, 0.0, 3.0)


# ------------------------------------------------------------------ replay what-if
def test_replay_of_a_run_log_with_changes_is_a_what_if(tmp_path, capsys):
    log = tmp_path / "a.mcap"
    assert main(["run", *FAST, "-o", str(log), "--json"]) == 0
    ran = json.loads(capsys.readouterr().out)
    argv = ["replay", str(log), "--method", "fb", "--set", "K=0.5", "-o", str(tmp_path / "w")]
    assert main([*argv, "--json"]) == 0
    w = json.loads(capsys.readouterr().out)
    assert w["changes"] == ["--method fb", "--set K=0.5"]
    assert w["logged"]["e_max_m"] == ran["e_max_m"] and w["logged"]["method"] == "drf"
    assert w["what_if"]["method"] == "fb"
    new_log = tmp_path / "w" / "pentagon_fb_3.00.mcap"
    assert w["log_written"] == str(new_log) and new_log.is_file()
    # the new log is itself a run log that re-executes exactly, with the new settings
    assert main(["replay", str(new_log)]) == 0
    assert "reproduced exactly" in capsys.readouterr().out
    assert main(["inspect", str(new_log), "--json"]) == 0
    meta = json.loads(capsys.readouterr().out)
    assert meta["metrics"]["cycles"] == w["what_if"]["cycles"]
    # the human form: the two columns
    assert main(["replay", str(log), "--method", "fb"]) == 0
    text = capsys.readouterr().out
    assert "what if --method fb" in text
    row = next(line for line in text.splitlines() if line.strip().startswith("method"))
    assert row.split()[1:] == ["drf", "fb"]
    # the same run again (nothing changed but --out): the same figures
    assert main(["replay", str(log), "--out", str(tmp_path / "same"), "--json"]) == 0
    same = json.loads(capsys.readouterr().out)
    assert same["what_if"]["e_max_m"] == ran["e_max_m"]
    assert same["what_if"]["cycles"] == ran["cycles"]


def test_an_interrupted_logs_replay_is_a_sentence(tmp_path):
    from drfctl.replay import Reproduction

    rep = Reproduction(
        "x.mcap",
        120,
        379,
        False,
        {"cycle": 120, "field": "(cycle count)", "logged": 120, "rerun": 379},
        "interrupted",
    )
    assert rep.message() == (
        "x.mcap: the log is interrupted after 120 cycles; those 120 cycles are reproduced "
        "exactly, and the re-run goes on to the end of the run (379 cycles)"
    )
    first = {"cycle": 200, "field": "gamma", "logged": 1.0, "rerun": 1.5}
    largest = {"field": "gamma", "cycle": 210, "difference": 0.6, "relative": 0.2}
    rep = Reproduction("x.mcap", 379, 379, False, first, "completed", largest)
    assert rep.message() == (
        "x.mcap: NOT reproduced: cycle 200 differs first, in field 'gamma'; largest "
        "difference 0.6 (2.0e-01 of the field's range) in 'gamma' at cycle 210"
    )


def test_view_spawn_without_a_display_fails_at_once(tmp_path, capsys, monkeypatch):
    import time

    log = tmp_path / "a.mcap"
    assert main(["run", *FAST, "-o", str(log)]) == 0
    capsys.readouterr()
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    t0 = time.monotonic()
    assert main(["view", str(log), "--spawn"]) == 2
    assert time.monotonic() - t0 < 2.0
    err = capsys.readouterr().err
    assert err.startswith("drfctl: error: --spawn: no display") and err.count("\n") == 1


def test_view_connect_sends_to_a_running_viewer_or_fails_at_once(tmp_path, capsys):
    import os
    import signal
    import socket
    import subprocess
    import time

    from conftest import rerun_cli

    log = tmp_path / "a.mcap"
    assert main(["run", *FAST, "-o", str(log)]) == 0
    capsys.readouterr()
    with socket.socket() as s:  # a free port, nothing listening on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["view", str(log), "--connect", f"127.0.0.1:{port}"]) == 2
    assert f"--connect: no Rerun viewer at 127.0.0.1:{port}" in capsys.readouterr().err
    assert main(["view", str(log), "--connect", "nonsense"]) == 2
    assert "expected HOST:PORT" in capsys.readouterr().err
    cli = rerun_cli()
    if cli is None:
        pytest.skip("rerun CLI not installed")
    env = {**os.environ, "RERUN_ANALYTICS": "0", "HOME": str(tmp_path)}
    server = subprocess.Popen(
        [cli, "--serve-grpc", "--port", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        for _ in range(100):  # until it listens
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.1).close()
                break
            except OSError:
                time.sleep(0.1)
        assert main(["view", str(log), "--connect", f"127.0.0.1:{port}"]) == 0
        out = capsys.readouterr().out
        assert out.startswith(f"rerun+http://127.0.0.1:{port}/proxy: 1 file(s)")
        assert not list(tmp_path.glob("*.rrd"))  # sent, not saved
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
