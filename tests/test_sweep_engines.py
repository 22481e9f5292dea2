"""drfctl sweep on its engines: the same figures local and on Ray, with 1 and 2 workers;
failures as rows; --resume after SIGTERM runs only the missing cases; paper stops on Ctrl-C."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from contextlib import redirect_stdout
from pathlib import Path

import pytest

from drfctl.cli import main
from drfctl.sweep.results import read_rows

# wall-clock and timing figures: the only ones that may differ between engines
TIMED = {"wall_s", "qp_solve_us_median", "envelope_build_s"}

# T = 8 ms keeps every run short (about 300 cycles); a broken task profile makes two
# failing cases, a t_end the period cannot resolve a third
SPEC = """
name = "tiny"
[fixed]
T = 0.008
[[grid]]
name = "ok"
task = ["circle", "broken.toml"]
method = ["fb", "drf"]
t_end = 2.4
[[grid]]
name = "short"
method = "fb"
t_end = 0.01
"""


@pytest.fixture(scope="module")
def ray_session():
    """One local Ray for these tests (the engine uses it rather than starting its own);
    shut down after them, so that no later test forks a process with Ray's threads."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    folder = tmp_path_factory.mktemp("spec")
    (folder / "broken.toml").write_text('name = "broken"\nposes = 3\n')
    path = folder / "tiny.toml"
    path.write_text(SPEC)
    return path


def sweep(spec, out, *args):
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(["sweep", str(spec), "-o", str(out), "--json", *args])
    return code, json.loads(buf.getvalue()) if code == 0 else None


def figures(rows):
    return [{k: v for k, v in r.items() if k not in TIMED} for r in rows]


@pytest.fixture(scope="module")
def local_1(spec, tmp_path_factory):
    code, rows = sweep(spec, tmp_path_factory.mktemp("w1") / "out", "--workers", "1")
    assert code == 0
    return rows


def test_failures_are_rows_with_their_error(local_1):
    assert [r["case"] for r in local_1] == [
        "ok_circle_fb",
        "ok_circle_drf",
        "ok_broken_fb",
        "ok_broken_drf",
        "short",
    ]
    ok, bad = local_1[:2], local_1[2:]
    assert all(r["status"] == "ok" and r["error"] is None for r in ok)
    assert all(r["t_end"] == 2.4 and r["sample_period"] == 0.008 and r["T"] == 0.008 for r in ok)
    assert ok[0]["e_max_m"] > 0 and ok[0]["t_real"] >= 2.4 and ok[0]["traversed"]
    assert all(r["status"] == "failed" and r["e_max_m"] is None for r in bad)
    assert "broken.toml: poses: must be a table" in bad[0]["error"]
    assert "--t-end: 0.01 s is 1.25 cycles of 8 ms" in bad[2]["error"]


def test_two_workers_and_ray_give_the_same_figures(spec, local_1, tmp_path, ray_session):
    code, local_2 = sweep(spec, tmp_path / "w2", "--workers", "2")
    assert code == 0
    code, on_ray = sweep(spec, tmp_path / "ray", "--workers", "2", "--engine", "ray", "--logs")
    assert code == 0
    assert figures(local_2) == figures(local_1)
    logs = [r.pop("log") for r in on_ray]  # the logs came back from the Ray tasks as bytes
    assert figures(on_ray) == figures(local_1)
    parquet = read_rows(tmp_path / "ray" / "results.parquet")
    assert [r.pop("log") for r in parquet] == logs
    assert figures(parquet) == figures(local_1)
    assert logs[0] == str(tmp_path / "ray" / "logs" / "ok_circle_fb.mcap") and logs[2] is None
    from drfctl.mcapio.runlog import open_run_log

    run = open_run_log(Path(logs[1]))
    assert run.method == "drf" and run.record.trace.cycles == on_ray[1]["cycles"]


def test_resume_after_sigterm_runs_only_the_missing_cases(spec, tmp_path, capsys):
    # runs 10 x as long (about 3000 cycles, 0.3 s each): SIGTERM lands while cases remain
    slow = spec.parent / "slow.toml"
    slow.write_text(SPEC.replace("t_end = 2.4", "t_end = 24.0").replace("tiny", "slow"))
    code, expected = sweep(slow, tmp_path / "reference", "--workers", "1")
    assert code == 0
    out = tmp_path / "out"
    argv = [
        sys.executable,
        "-m",
        "drfctl.cli",
        "sweep",
        str(slow),
        "-o",
        str(out),
        "--workers",
        "1",
        "--logs",
    ]
    env = os.environ | {"RERUN_ANALYTICS": "0"}
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 60
    while not (out / "results.parquet").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    lines = err.decode().strip().splitlines()
    assert len(lines) == 1 and "stopped by SIGTERM" in lines[0], lines
    first = read_rows(out / "results.parquet")
    assert 1 <= len(first) < 5 and f"{len(first)} of 5 cases done" in lines[0]
    assert not list(out.glob(".*partial*")) and not list((out / "logs").glob(".*partial*"))
    code, rows = sweep(slow, out, "--resume", "--workers", "1", "--logs")
    assert code == 0
    by_case = {r["case"]: r for r in rows}
    for r in first:  # kept as they were (the same wall time: not run again)
        assert by_case[r["case"]]["wall_s"] == r["wall_s"]
    assert [{k: v for k, v in r.items() if k != "log"} for r in figures(rows)] == figures(expected)
    assert len(list((out / "logs").glob("*.mcap"))) == 2  # the two runs that ran


def test_paper_stops_on_ctrl_c_with_its_logs_complete(tmp_path):
    from drfctl.mcapio.runlog import open_run_log

    out = tmp_path / "paper"
    argv = [
        sys.executable,
        "-m",
        "drfctl.cli",
        "paper",
        "--out-dir",
        str(out),
        "--workers",
        "1",
        "--no-rerun",
    ]
    env = os.environ | {"RERUN_ANALYTICS": "0"}
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 60
    while not list((out / "logs").glob("*.mcap")) and time.monotonic() < deadline:
        time.sleep(0.05)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10  # the worker is stopped, not waited for
    assert proc.returncode == 130, err
    lines = err.decode().strip().splitlines()
    assert len(lines) == 1 and "stopped by SIGINT" in lines[0], lines
    logs = sorted((out / "logs").glob("*.mcap"))
    assert 1 <= len(logs) < 48 and not (out / "tables.md").exists()
    assert open_run_log(logs[0]).record.trace.cycles > 0
