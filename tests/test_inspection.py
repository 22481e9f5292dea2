"""drfctl inspect: the speed override and the jerk limits in what it reports."""

import json

import pytest

from drfctl.cli import main
from drfctl.inspection import format_report, inspect_file


@pytest.fixture(scope="module")
def panda_log(tmp_path_factory):
    log = tmp_path_factory.mktemp("inspect") / "panda.mcap"
    argv = ["run", "--task", "panda-circle", "--override", "step-0.3", "-o", str(log), "--json"]
    assert main(argv) == 0
    return log


def test_run_log_report_has_override_and_jerk(panda_log):
    report = inspect_file(panda_log)
    ov = report["override"]
    assert ov["cycles_capped"] == 500 and ov["time_capped_s"] == pytest.approx(1.0)
    assert ov["min_value"] == 0.3 and ov["gamma_dot_over_cap_max"] <= 1e-12
    assert ov["delay_at_lift_s"] > 0.5 and ov["delay_max_s"] >= ov["delay_at_lift_s"]
    m = report["metrics"]
    # the Panda's limits come from its URDF and profile, as resolved: jerk is checked too
    assert 0.99 < m["peak_jerk_ratio"] <= 1 + 1e-9 and m["cycles_exceeding_limits"] == 0
    text = format_report(report)
    assert "speed override: 500 cycles (1.000 s) capped, lowest 0.3" in text
    assert "peak |qdddot|/qdddot_max 1.0000" in text


def test_stream_report_lists_the_override_points(tmp_path, capsys):
    rec = tmp_path / "rec.mcap"
    assert main(["record", "--override", "stop-and-go", "-o", str(rec)]) == 0
    capsys.readouterr()
    assert main(["inspect", str(rec), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["override_points"] == [[0.4, 0.0], [0.9, 1.0]]
    assert {"topic": "/rp1/override", "schema": "drfctl.SpeedOverride", "messages": 2} in (
        report["channels"]
    )
