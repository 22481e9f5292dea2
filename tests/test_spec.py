"""What a run asks for is checked before any work: t_end, the task's size, the run budget,
the sample period's resolution of the task; and the budget follows the feasible duration."""

from __future__ import annotations

import json
import os
import time

import pytest

from drfctl.cli import main
from drfctl.profiles import load_task


def _fails(capsys, argv: list[str]) -> str:
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < 20.0  # refused up front, not after the work
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    return err.strip()


@pytest.mark.parametrize("value", ["inf", "1e309"])
def test_an_infinite_t_end_is_refused(capsys, value):
    assert (
        _fails(capsys, ["run", "--t-end", value])
        == "drfctl: error: --t-end: must be finite, got inf"
    )


def test_a_run_budget_above_the_cap_says_how_many_cycles(capsys, tmp_path):
    out = tmp_path / "x.mcap"
    assert _fails(capsys, ["run", "--t-end", "1e5", "--out", str(out)]) == (
        "drfctl: error: run budget of 5e+08 cycles (timeout_factor 10 x 100000 s + 1 s at "
        "T = 2 ms) is above the cap of 5000000 cycles; shorten t_end or raise T"
    )
    assert not out.exists()


def test_a_t_end_the_sample_period_does_not_resolve_is_refused(capsys):
    assert _fails(capsys, ["run", "--t-end", "0.003"]) == (
        "drfctl: error: --t-end: 0.003 s is 1.5 cycles of 2 ms for 2 move(s); the sample "
        "period must resolve the task: at least 4 cycles per move (t_end >= 0.016 s)"
    )
    assert _fails(capsys, ["record", "--t-end", "0.01", "--set", "T=0.004", "-o", "x"]) == (
        "drfctl: error: --t-end: 0.01 s is 2.5 cycles of 4 ms for 2 move(s); the sample "
        "period must resolve the task: at least 4 cycles per move (t_end >= 0.032 s)"
    )


def test_a_task_with_too_many_moves_is_refused(capsys, tmp_path):
    text = load_task("circle").text
    head, _, second = text.partition("[[moves]]")
    body = "[[moves]]" + second
    task = tmp_path / "long.toml"
    task.write_text(head + body * 101)  # 202 moves
    assert _fails(capsys, ["run", "--task", str(task)]) == (
        f"drfctl: error: {task}: 202 moves (a plan check of 80800 IK samples); at most 200 "
        "moves per task"
    )


def test_paper_workers_are_bounded_by_the_cpus(capsys, tmp_path):
    cpus = os.cpu_count() or 1
    n = 4 * cpus + 1
    assert _fails(capsys, ["paper", "--workers", str(n), "--out-dir", str(tmp_path / "p")]) == (
        f"drfctl: error: --workers: {n} worker processes asked (one robot model each); at "
        f"most 4 per CPU, {4 * cpus} on this machine's {cpus}"
    )
    assert not (tmp_path / "p").exists()


def test_a_fast_t_end_runs_at_the_limits_within_the_feasible_budget(capsys):
    # the budget of t_end alone (10 x 0.05 s + 1 s = 750 cycles) is too short; the budget of
    # t_plan = 2.351 s lets the run end at the robot's limits
    assert main(["run", "--t-end", "0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # 1252 cycles since the QP's exact optimum every cycle (a6bd1f5; 1255 before)
    assert out["cycles"] == 1252 and out["t_real"] == pytest.approx(2.504)
    assert out["peak_vel_ratio"] == pytest.approx(1.0) and out["peak_acc_ratio"] <= 1 + 1e-9
    assert out["t_plan"] == pytest.approx(2.351, abs=1e-3)
    assert out["traversed"] is True
    assert out["path_miss_m"] == pytest.approx(0.0208, abs=1e-3)
    assert out["path_miss_m"] < out["e_max_m"] == pytest.approx(0.0331, abs=1e-3)
