"""Re-running a run log: exact, to round-off, or not reproduced with its largest difference."""

from pathlib import Path

import pytest
from conftest import rewrite_cycles

from drfctl.cli import main
from drfctl.mcapio.framing import read_mcap
from drfctl.replay import REPRODUCED_REL, rerun_log

SMALL = ["--task", "pentagon", "--t-end", "3", "--set", "T=0.008", "--method", "fb"]


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    assert main(["run", *SMALL, "-o", str(path)]) == 0
    return path


def tampered(log: Path, out: Path, cycle: int, field: str, factor: float) -> Path:
    """``log`` with the first number of one field of one cycle scaled by (1 + factor)."""

    def change(i: int, m: dict) -> dict:
        if i != cycle:
            return m
        return m | {field: [m[field][0] * (1 + factor), *m[field][1:]]}

    return rewrite_cycles(read_mcap(log), out, change)


def test_an_unchanged_log_is_reproduced_exactly(log):
    rep = rerun_log(log)
    assert rep.identical and rep.reproduced and rep.largest is None
    assert "reproduced exactly" in rep.message()


def test_a_round_off_difference_is_reported_not_failed(log, tmp_path, capsys):
    rep = rerun_log(tampered(log, tmp_path / "a.mcap", 40, "q", 1e-13))
    assert not rep.identical and rep.reproduced
    assert rep.largest["field"] == "q" and rep.largest["cycle"] == 40
    assert 0.0 < rep.largest["relative"] <= REPRODUCED_REL
    assert "reproduced to round-off, not bit for bit" in rep.message()
    assert main(["replay", str(tmp_path / "a.mcap")]) == 0
    assert "largest difference" in capsys.readouterr().out


def test_a_real_difference_is_not_reproduced_and_named(log, tmp_path, capsys):
    rep = rerun_log(tampered(log, tmp_path / "b.mcap", 60, "qdot", 1e-3))
    assert not rep.reproduced
    assert rep.first_mismatch["cycle"] == 60 and rep.largest["field"] == "qdot"
    assert rep.largest["relative"] > REPRODUCED_REL
    assert main(["replay", str(tmp_path / "b.mcap")]) == 1
    out = capsys.readouterr().out
    assert "NOT reproduced" in out and "'qdot' at cycle 60" in out
