"""drfctl paper: the whole default sweep, checked for consistency and physics."""

import json

import pytest

from drfctl.cli import main
from drfctl.paper import PAPER_T_END, PAPER_TABLE_III, T_BASE, cases

KEYS = {
    "task",
    "method",
    "sweep",
    "t_end",
    "lambda",
    "e_max_m",
    "e_mean_m",
    "e_max_rad",
    "e_mean_rad",
    "t_ratio",
    "t_opt",
    "t_real_over_t_opt",
    "peak_vel_ratio",
    "peak_acc_ratio",
    "log",
}


def test_case_list_covers_both_sweeps():
    todo = cases({"circle": 2.0, "pentagon": 1.5})
    assert len(todo) == 3 * 2 * (5 + 3)  # methods x sweeps x cases
    rel = [c for c in todo if c.sweep == "relative" and c.task == "circle"]
    assert {c.t_end for c in rel} == {round(t / 1.45 * 2.0, 6) for t in PAPER_T_END["circle"]}
    assert T_BASE == {"circle": 1.45, "pentagon": 2.2}
    assert PAPER_TABLE_III[0.85] == {"drf": 1.368, "fb": 1.868}  # Table III


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["paper", "--out-dir", str(out), "--workers", "2", "--json"]) == 0
    return out, json.loads(buf.getvalue())


def test_json_rows_and_files(sweep):
    out, rows = sweep
    assert len(rows) == 48
    assert all(set(r) >= KEYS for r in rows)
    for name in ("tables.md", "results.csv", "paper_values.csv", "results.json"):
        assert (out / name).is_file()
    assert len(list((out / "logs").glob("*.mcap"))) == 48
    assert len(list((out / "rerun").glob("*.rrd"))) == 16
    assert len(list(out.glob("fig*.png"))) == 8
    assert all((out / "logs").joinpath(r["log"].split("/")[-1]).is_file() for r in rows)
    md = (out / "tables.md").read_text()
    assert "Table I" in md and "Table II" in md and "Table III" in md
    assert "2.70e-04" in md  # the paper's value beside ours


def test_a_second_sweep_into_the_same_folder_needs_force(sweep, capsys):
    out, _ = sweep
    assert main(["paper", "--out-dir", str(out)]) == 2
    assert "results.csv: exists; use --force" in capsys.readouterr().err


def test_no_run_beats_the_time_optimal_bound_nor_the_limits(sweep):
    _, rows = sweep
    for r in rows:
        assert r["t_real_over_t_opt"] >= 1.0, r
        assert r["peak_vel_ratio"] <= 1 + 1e-9 and r["peak_acc_ratio"] <= 1 + 1e-9


def test_the_unscaled_relative_cases_follow_the_path(sweep):
    _, rows = sweep
    for r in rows:
        if r["sweep"] == "relative" and r["paper_t_end"] == T_BASE[r["task"]]:
            assert r["lambda"] == pytest.approx(1.0)
            assert r["e_max_m"] < 1e-4 and r["t_ratio"] < 1.02


def test_the_envelope_keeps_the_path_near_the_time_optimal_bound(sweep):
    """Issue 12's acceptance on the relative sweep at the defaults: e_max within 3 x the
    base case (lambda = 1), angle within 3 x base + 1e-4 rad, t_real / t_opt <= 1.06 at
    lambda <= 0.6, and fewer than DRF's path errors everywhere the scaling acts."""
    _, rows = sweep
    rel = [r for r in rows if r["sweep"] == "relative"]
    for task in ("circle", "pentagon"):
        env = [r for r in rel if r["task"] == task and r["method"] == "envelope"]
        base = next(r for r in env if r["paper_t_end"] == T_BASE[task])
        for r in env:
            assert r["e_max_m"] <= 3 * base["e_max_m"], r
            assert r["e_max_rad"] <= 3 * base["e_max_rad"] + 1e-4, r
            if r["lambda"] <= 0.6:
                assert r["t_real_over_t_opt"] <= 1.06, r
            drf = next(
                x
                for x in rel
                if (x["task"], x["method"], x["paper_t_end"]) == (task, "drf", r["paper_t_end"])
            )
            if r["lambda"] < 0.95:
                assert r["e_max_m"] < drf["e_max_m"] / 10, (r, drf)
